"""Gamma(k) = a k^p (reports/fits/dispersion.py): exact on noise-free rates, the error of p by hand for
two modes (independent and correlated), error against scatter on 400 synthetic sets, the verdict,
and the polarisations at matched frequency."""
from __future__ import annotations

import math

import numpy as np
import pytest

from reports.errors import ReportInputError
from reports.fits.dispersion import at_matched_frequency, fit_power_law, verdict


def test_noise_free_power_law_is_exact():
    k = np.array([500.0, 1000.0, 1500.0])
    fit = fit_power_law(k, 3.0 * k**1.5, 0.05 * 3.0 * k**1.5)
    assert fit.p == pytest.approx(1.5, abs=1e-12)
    assert fit.log_a == pytest.approx(math.log(3.0), abs=1e-10)
    assert fit.chi2 == pytest.approx(0.0, abs=1e-20) and fit.dof == 1
    np.testing.assert_allclose(fit.rate(k), 3.0 * k**1.5, rtol=1e-12)


def test_two_modes_error_by_hand():
    """Two modes: p = ln(G2/G1)/ln(k2/k1), var p = (s1^2 + s2^2 - 2 rho s1 s2)/ln^2(k2/k1) with s the
    relative errors."""
    k, g = np.array([500.0, 1000.0]), np.array([2000.0, 5000.0])
    se = np.array([100.0, 400.0])
    fit = fit_power_law(k, g, se)
    assert fit.p == pytest.approx(math.log(2.5) / math.log(2.0), rel=1e-12)
    s1, s2 = 0.05, 0.08
    assert fit.p_stderr == pytest.approx(math.hypot(s1, s2) / math.log(2.0), rel=1e-12)
    rho = 0.6
    cov = np.array([[se[0] ** 2, rho * se[0] * se[1]], [rho * se[0] * se[1], se[1] ** 2]])
    fc = fit_power_law(k, g, se, gamma_cov=cov)
    assert fc.p_stderr == pytest.approx(math.sqrt(s1**2 + s2**2 - 2 * rho * s1 * s2) / math.log(2.0), rel=1e-12)


@pytest.mark.parametrize("n_modes,rel", [(2, 0.05), (3, 0.08), (4, 0.03)])
def test_reported_error_matches_the_scatter(n_modes, rel):
    """400 synthetic sets, p = 1.5, rates with relative noise rel (the error reported as rel times the
    observed rate, as a fit reports it): the median reported error lies within 0.7-1.4 of the scatter
    of p, the bias is below a quarter of the error, and 2-sigma intervals cover about 95 %."""
    rng = np.random.default_rng(11 + n_modes)
    k = 500.0 * np.arange(1, n_modes + 1)
    true = 2.0 * k**1.5
    ps, errs, cover = [], [], 0
    for _ in range(400):
        g = true * (1 + rel * rng.normal(size=n_modes))
        fit = fit_power_law(k, g, rel * g)
        ps.append(fit.p)
        errs.append(fit.p_stderr)
        cover += abs(fit.p - 1.5) <= 2 * fit.p_stderr
    scatter, med = float(np.std(ps)), float(np.median(errs))
    assert 0.7 < med / scatter < 1.4, (med, scatter)
    assert abs(np.mean(ps) - 1.5) < 0.25 * med
    assert 0.9 < cover / 400 < 0.99


def test_verdict_names_viscosity_or_attenuation():
    k = np.array([500.0, 1000.0, 1500.0])
    visc = fit_power_law(k, 1e-3 * k**2, 0.05 * 1e-3 * k**2)
    assert verdict(visc).startswith("viscosity (p = 2 +- ")
    att = fit_power_law(k, 3.0 * k**1.3, 0.02 * 3.0 * k**1.3)
    text = verdict(att)
    assert text.startswith("attenuation (p = 1.3 +- ") and "not with a viscosity" in text
    # with errors too large to tell, 1.3 reads as a viscosity
    wide = fit_power_law(k, 3.0 * k**1.3, 0.45 * 3.0 * k**1.3)
    assert verdict(wide).startswith("viscosity")


def test_unusable_modes_are_left_out_with_the_reason():
    fit = fit_power_law([500.0, 1000.0, 1500.0], [2000.0, float("nan"), 9000.0], [100.0, 1.0, 6000.0])
    assert not fit.meaningful and set(fit.left_out) == {1, 2}
    assert "relative error" in fit.left_out[2] and verdict(fit).startswith("undetermined")
    with pytest.raises(ReportInputError, match="k_1_m"):
        fit_power_law([0.0, 1.0], [1.0, 2.0], [0.1, 0.1])


def test_polarisations_at_matched_frequency():
    kt, kl = np.array([500.0, 1000.0, 1500.0]), np.array([500.0, 1000.0, 1500.0])
    ft = fit_power_law(kt, 4.0 * kt**1.4, 0.03 * 4.0 * kt**1.4)
    fl = fit_power_law(kl, 0.5 * kl**1.8, 0.03 * 0.5 * kl**1.8)
    c_t, c_l = 8.5, 2.6 * 8.5
    omega = 20000.0
    res = at_matched_frequency(ft, c_t, fl, c_l, omega)
    g_t, g_l = 4.0 * (omega / c_t) ** 1.4, 0.5 * (omega / c_l) ** 1.8
    assert res["gamma_transverse_1_s"] == pytest.approx(g_t, rel=1e-10)
    assert res["gamma_longitudinal_1_s"] == pytest.approx(g_l, rel=1e-10)
    assert res["ratio_longitudinal_to_transverse"] == pytest.approx(g_l / g_t, rel=1e-10)
    # k_L = omega/c_L = 905/m lies inside the longitudinal modes, k_T = 2353/m outside the transverse ones
    assert res["extrapolated"] is True and res["ratio_se"] > 0


def test_combine_exponents_over_seeds():
    from reports.fits.dispersion import combine_exponents
    k = np.array([500.0, 1000.0])
    fits = [fit_power_law(k, a * k ** p, np.array([s, s]) * a * k ** p)
            for a, p, s in ((2.0, 1.4, 0.05), (3.0, 1.5, 0.05), (1.0, 1.3, 0.1))]
    errs = np.array([f.p_stderr for f in fits])
    w = 1 / errs**2
    mean = np.sum(w * np.array([1.4, 1.5, 1.3])) / np.sum(w)
    chi2 = np.sum(w * (np.array([1.4, 1.5, 1.3]) - mean) ** 2)
    res = combine_exponents(fits + [fit_power_law(k[:1], [1.0], [0.1])])
    assert res["p"] == pytest.approx(mean, rel=1e-12) and res["left_out"] == 1 and res["n_runs"] == 3
    # the seeds scatter (s = 0.1) beyond their propagated errors: the error is s / sqrt(3) times Student's
    # t for one standard error at 2 dof, 1.32128 (tables), not the propagated one
    assert math.sqrt(1 / np.sum(w)) < 0.1 / math.sqrt(3) * 1.32128
    assert res["p_stderr"] == pytest.approx(0.1 / math.sqrt(3) * 1.32128, rel=1e-5)
    assert res["chi2"] == pytest.approx(chi2, rel=1e-12)
    assert res["verdict"].startswith("attenuation")


def test_a_power_law_the_modes_reject_is_said_and_its_error_not_rescaled():
    from reports.fits.dispersion import verdict
    k = np.array([500.0, 1000.0, 1500.0])
    g = np.array([1000.0, 2600.0, 3000.0])  # a kink: no single exponent, 1 % errors
    fit = fit_power_law(k, g, 0.01 * g)
    # the propagated error by hand: weighted least squares of log g on log k with sigma_log = 0.01
    X = np.column_stack([np.ones(3), np.log(k)])
    assert fit.p_stderr == pytest.approx(0.01 * math.sqrt(np.linalg.inv(X.T @ X)[1, 1]), rel=1e-10)
    assert fit.chi2 / fit.dof > 100
    assert verdict(fit).startswith("no power law (p = ")


def test_seeds_whose_exponents_disagree_are_read_by_p_and_its_error_not_called_no_power_law():
    # three seeds at p = 1.76, 1.53, 1.62 with 0.03 errors: their chi2 about the mean is large, but the
    # seeds' scatter is already in the error (x Student's t); the reading is about p against 2
    from reports.fits.dispersion import combine_exponent_values
    res = combine_exponent_values([(1.76, 0.05, True), (1.53, 0.03, True), (1.62, 0.02, True)])
    assert res["chi2"] / res["dof"] > 5  # p ~ 3e-4: a rejected power law, were it one
    s = np.std([1.76, 1.53, 1.62], ddof=1)
    assert res["p_stderr"] == pytest.approx(s / math.sqrt(3) * 1.32128, rel=1e-4)
    assert res["reading"] == "attenuation" and "no power law" not in res["verdict"]
