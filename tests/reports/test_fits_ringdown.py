"""shear_wave fits: ring-down (oscillatory and overdamped), rates per wavenumber, body-force viscosity."""
import math

import numpy as np
import pytest

from reports.errors import ReportInputError
from reports.fits.ringdown import (body_force_viscosity, effective_viscosity_table, fit_ringdown,
                                   rates_vs_wavenumber)
from tests.reports.helpers import assert_coverage, coverage

K = 2 * math.pi / 0.04          # 1/m: one wavelength across a 4 cm box
T = np.linspace(0.0, 0.5, 300)  # s
GAMMA, OMEGA, A, B = 6.0, 90.0, 1.0e-3, -3.0e-4  # 1/s, rad/s, m/s, m/s


def ringing(t):
    return np.exp(-GAMMA * t) * (A * np.cos(OMEGA * t) + B * np.sin(OMEGA * t))


def test_oscillatory_exact():
    r = fit_ringdown(T, ringing(T), K)
    assert r.kind == "oscillatory" and r.meaningful
    np.testing.assert_allclose(r.raw.values, [GAMMA, OMEGA, A, B], rtol=1e-10)
    assert r.physical.value("nu_m2_s") == pytest.approx(2 * GAMMA / K**2, rel=1e-10)
    assert r.physical.value("phase_speed_m_s") == pytest.approx(OMEGA / K, rel=1e-10)
    assert r.physical.value("elastic_speed_m_s") == pytest.approx(math.hypot(OMEGA, GAMMA) / K, rel=1e-10)
    assert any("no counterpart" in n for n in r.physical.notes)
    lon = fit_ringdown(T + 1.0, ringing(T), K, polarisation="longitudinal")  # t_0 shift does not matter
    assert lon.physical.names[0] == "nu_plus_lambda_m2_s"
    assert lon.physical.values[0] == pytest.approx(2 * GAMMA / K**2, rel=1e-10)


def test_oscillatory_coverage():
    s = 5e-5
    sigma = np.full(T.size, s)
    once = lambda rng: fit_ringdown(T, ringing(T) + s * rng.normal(size=T.size), K, sigma=sigma).raw  # noqa: E731
    ratio, within, worst = coverage(once, [GAMMA, OMEGA], ("gamma_1_s", "omega_rad_s"))
    assert_coverage(ratio, within, worst)


def test_overdamped_exact_and_coverage():
    y = 2e-3 * np.exp(-15.0 * T)
    r = fit_ringdown(T, y, K)
    assert r.kind == "overdamped" and not r.oscillator.meaningful
    assert r.physical.value("nu_m2_s") == pytest.approx(15.0 / K**2, rel=1e-10)
    s = 2e-5
    sigma = np.full(T.size, s)

    def once(rng):
        res = fit_ringdown(T, y + s * rng.normal(size=T.size), K, sigma=sigma)
        assert res.kind == "overdamped", res.oscillator.to_json()
        return res.raw

    assert_coverage(*coverage(once, [15.0, 2e-3], ("gamma_1_s", "A"), n_draws=200))


def test_slow_oscillation_not_resolved_falls_back():
    # Less than half a period in the record: the criterion refuses the oscillator.
    y = np.exp(-3.0 * T) * np.cos(4.0 * T)
    r = fit_ringdown(T, y, K)
    assert r.kind == "overdamped" and "half a period" in r.criterion


def test_not_meaningful():
    assert not fit_ringdown(T, ringing(T), K, steady=False).meaningful
    y = ringing(T)
    y[10] = np.nan
    r = fit_ringdown(T, y, K)
    assert not r.meaningful and "NaN" in r.physical.reason
    grow = fit_ringdown(T, 1e-3 * np.exp(2.0 * T), K)
    assert not grow.meaningful and "does not decay" in grow.physical.reason
    assert not fit_ringdown(T[:2], ringing(T[:2]), K).meaningful
    ringing_up = fit_ringdown(T, np.exp(1.0 * T) * np.cos(OMEGA * T), K)
    assert ringing_up.kind == "oscillatory" and not ringing_up.meaningful and "does not decay" in ringing_up.physical.reason
    fast = fit_ringdown(T, np.exp(-2000.0 * T), K)  # gone by the second sample
    assert not fast.meaningful and "faster than it is sampled" in fast.physical.reason
    rng = np.random.default_rng(1)
    flat = fit_ringdown(T, 1e-3 * (1 + 0.01 * rng.normal(size=T.size)) * np.exp(-0.001 * T), K)
    assert not flat.meaningful and "not resolved" in flat.physical.reason


def test_bad_input():
    with pytest.raises(ReportInputError, match="k_1_m"):
        fit_ringdown(T, ringing(T), -1.0)
    with pytest.raises(ReportInputError, match="amplitude: length"):
        fit_ringdown(T, ringing(T)[:-1], K)
    with pytest.raises(ReportInputError, match="polarisation"):
        fit_ringdown(T, ringing(T), K, polarisation="diagonal")
    with pytest.raises(ReportInputError, match="increasing"):
        fit_ringdown(T[::-1], ringing(T), K)


def test_rates_vs_wavenumber():
    nu = 2e-3
    k = K * np.arange(1, 5)
    rates = 0.5 * nu * k**2
    se = 0.02 * rates
    # the nonlocal model's own rates sigma(k) (first order, like (27)): the reading's 1/2 is applied to them
    cmp = rates_vs_wavenumber(k, rates, se, nu_kernel_m2_s=nu, nonlocal_rates_1_s=nu * k**2 * (1 - 0.1 * (k / K) ** 2))
    assert cmp.fit.value("nu_m2_s") == pytest.approx(nu, rel=1e-10)
    np.testing.assert_allclose(cmp.ratio_local, 1.0, rtol=1e-12)
    assert cmp.chi2_local == pytest.approx(0.0, abs=1e-20)
    np.testing.assert_allclose(cmp.ratio_nonlocal, 1 / (1 - 0.1 * np.arange(1, 5) ** 2), rtol=1e-12)
    over = rates_vs_wavenumber(k, nu * k**2, se, reading="overdamped")
    assert over.fit.value("nu_m2_s") == pytest.approx(nu, rel=1e-10)
    with pytest.raises(ReportInputError, match="reading"):
        rates_vs_wavenumber(k, rates, se, reading="maxwell")


def test_body_force_viscosity():
    z = np.linspace(0.0, 0.04, 20, endpoint=False)
    nu_eff, F = 5e-3, 0.5
    U = F / (nu_eff * K**2)
    u = U * np.cos(K * z)
    r = body_force_viscosity(z, u, K, F)
    assert r.physical.value("nu_eff_m2_s") == pytest.approx(nu_eff, rel=1e-10)
    assert r.physical.value("strain_rate_amplitude_1_s") == pytest.approx(U * K, rel=1e-10)
    assert abs(r.physical.value("phase_ratio")) < 1e-10
    s = 0.03 * U
    sigma = np.full(z.size, s)
    once = lambda rng: body_force_viscosity(z, u + s * rng.normal(size=z.size), K, F, sigma=sigma).physical  # noqa: E731
    assert_coverage(*coverage(once, [nu_eff], ("nu_eff_m2_s",), n_draws=1000), n_draws=1000)
    weak = body_force_viscosity(z, 0.1 * s * np.cos(K * z), K, F, sigma=sigma)
    assert not weak.meaningful and "not resolved" in weak.physical.reason
    assert not body_force_viscosity(z, -u, K, F).meaningful
    assert not body_force_viscosity(z, u, K, F, steady=False).meaningful
    table = effective_viscosity_table([r, weak])
    assert [row["meaningful"] for row in table] == [True, False]
    with pytest.raises(ReportInputError, match="force_amplitude_m_s2"):
        body_force_viscosity(z, u, K, 0.0)
