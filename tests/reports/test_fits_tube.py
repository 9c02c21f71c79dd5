"""tube fits: (31), the wall-force balance, density waves."""
import numpy as np
import pytest

from reports.errors import ReportInputError
from reports.fits.tube import density_waves, fit_tube, wall_force_check
from tests.reports.helpers import assert_coverage, coverage

R, G = 0.01, 9.81          # m, m/s^2
NU, WINF = 4e-4, 0.05       # m^2/s, m/s
RB = np.linspace(0.0005, 0.0095, 10)  # bin centres (m)


def w31(r):
    return G / (4 * NU) * (r * r - R * R) - WINF


def test_exact():
    res = fit_tube(RB, w31(RB), R, G)
    assert res.meaningful
    assert res.physical.value("nu_m2_s") == pytest.approx(NU, rel=1e-10)
    assert res.physical.value("w_inf_m_s") == pytest.approx(WINF, rel=1e-10)


def test_coverage_with_bin_errors():
    sigma = 0.002 * (1 + 3 * (RB / R) ** 2)  # bins near the wall noisier, as in a CG profile

    def once(rng):
        return fit_tube(RB, w31(RB) + sigma * rng.normal(size=RB.size), R, G, sigma=sigma).physical

    assert_coverage(*coverage(once, [NU, WINF], ("nu_m2_s", "w_inf_m_s"), n_draws=400), n_draws=400)


def test_not_meaningful():
    plug = fit_tube(RB, np.full(RB.size, -0.3) + 1e-3 * np.sin(RB * 1e3), R, G, sigma=np.full(RB.size, 1e-3))
    assert not plug.meaningful and "plug" in plug.physical.reason and "nu >" in plug.physical.reason
    assert not fit_tube(RB, w31(RB), R, G, steady=False).meaningful
    assert not fit_tube(RB[:2], w31(RB[:2]), R, G).meaningful
    inverted = fit_tube(RB, -w31(RB), R, G)
    assert not inverted.meaningful


def test_bad_input():
    with pytest.raises(ReportInputError, match="r_m"):
        fit_tube(RB * 2, w31(RB), R)
    with pytest.raises(ReportInputError, match="radius_m"):
        fit_tube(RB, w31(RB), -R)
    with pytest.raises(ReportInputError, match="w_m_s: length"):
        fit_tube(RB, w31(RB)[:3], R)


def test_wall_force_balance():
    ok = wall_force_check(0.98 * 2.0 * G, 2.0, G, wall_force_se_N=0.2)
    assert ok.ratio == pytest.approx(0.98) and ok.ratio_se == pytest.approx(0.2 / (2 * G)) and ok.consistent
    bad = wall_force_check(0.5 * 2.0 * G, 2.0, G, wall_force_se_N=0.1)
    assert not bad.consistent
    assert wall_force_check(1.03 * 2.0 * G, 2.0, G).consistent  # rtol 5% when no error given
    with pytest.raises(ReportInputError, match="total_mass_kg"):
        wall_force_check(1.0, 0.0)
    exact = wall_force_check(2.0 * G, 2.0, G, wall_force_se_N=0.0)  # identical frames: se = 0 is allowed
    assert exact.consistent and exact.ratio_se == 0.0
    assert not wall_force_check(-2.0 * G, 2.0, G).consistent  # the force on the wall has the other sign


def test_density_waves():
    z = np.linspace(0.0, 0.1, 50, endpoint=False)
    rng = np.random.default_rng(0)
    se = 15.0
    flat = 1500.0 + se * rng.normal(size=(6, z.size))
    res = density_waves(z, flat, se)
    assert not res.flagged and res.relative_rms < 0.02
    wave = 1500.0 * (1 + 0.2 * np.sin(2 * np.pi * (z[None, :] / 0.025 - 0.3 * np.arange(6)[:, None]))) + flat - 1500.0
    res = density_waves(z, wave, se)
    assert res.flagged and res.p_value < 1e-10
    assert res.dominant_wavelength_m == pytest.approx(0.025, rel=1e-6)
    assert res.relative_rms == pytest.approx(0.2 / np.sqrt(2), rel=0.1)
    # Large variation but within huge bin errors: not flagged.
    assert not density_waves(z, wave, 1000.0).flagged
    with pytest.raises(ReportInputError, match="density"):
        density_waves(z, wave[:, :10])
