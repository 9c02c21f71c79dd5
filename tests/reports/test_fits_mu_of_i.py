"""The local mu(I) measurement and the pooled three-parameter fit: per-bin values against formulas
written here, the shear rate's error against the scatter of correlated noise, and the fit's
recovery of known parameters from correlated synthetic profiles with an error that matches the
scatter over realisations."""
import math

import numpy as np
import pytest

from reports.fits.mu_of_i import fit_mu_i, fit_mu_i_law, local_mu_i, verdict_of
from reports.fits.noise import kernel_bin_correlation
from tests.reports.helpers import assert_coverage, coverage

D, RHO_S = 0.002, 2500.0
C, H = 0.002, 0.0005  # Lucy cutoff 1 d, bins c/4
TRUE = (0.30, 0.60, 0.30)


def _law(I):  # written out independently of the code under test
    mu_s, mu_2, i0 = TRUE
    return mu_s + (mu_2 - mu_s) * I / (i0 + I)


def _profile(n=30):
    y = H * (np.arange(n) + 0.5)
    return y, kernel_bin_correlation(y, H, C)


def test_local_values_and_errors():
    y, R = _profile()
    u = 0.3 * (1 - (1 - y / y[-1]) ** 1.5) + 0.01
    p = 150.0 * (1.1 - y / y[-1])
    tau = 0.4 * p
    rho = np.full(y.size, 1450.0)
    su = np.full(y.size, 2e-3)
    loc = local_mu_i(y, u, su, tau, 0.01 * tau, p, 0.01 * p, rho, np.full(y.size, 5.0), D, RHO_S,
                     kernel_cutoff_m=C, bin_width_m=H)
    rate = np.gradient(u, y)
    np.testing.assert_allclose(loc.shear_rate_1_s, rate, rtol=1e-12)
    np.testing.assert_allclose(loc.inertial_number, np.abs(rate) * D / np.sqrt(p / RHO_S), rtol=1e-12)
    np.testing.assert_allclose(loc.mu, 0.4, rtol=1e-14)
    np.testing.assert_allclose(loc.mu_se, 0.4 * math.sqrt(2) * 0.01, rtol=1e-12)
    np.testing.assert_allclose(loc.phi, 1450.0 / RHO_S)
    assert loc.correlation.shape == (loc.n_used, loc.n_used)
    # the shear rate's error is the scatter of the gradient of correlated noise
    L = np.linalg.cholesky(R + 1e-12 * np.eye(y.size))
    rng = np.random.default_rng(3)
    draws = np.array([np.gradient(u + su * (L @ rng.normal(size=y.size)), y) for _ in range(4000)])
    np.testing.assert_allclose(draws.std(axis=0), loc.shear_rate_se_1_s, rtol=0.06)
    # independent bins: the error of a central difference is sqrt(2) s / (2 h)
    ind = local_mu_i(y, u, su, tau, 0.01 * tau, p, 0.01 * p, rho, np.full(y.size, 5.0), D, RHO_S)
    assert ind.shear_rate_se_1_s[5] == pytest.approx(math.sqrt(2) * 2e-3 / (2 * H), rel=1e-12)
    assert ind.correlation is None and "independent" in ind.noise
    # an unresolved shear rate (a plug) keeps the bin out of a fit
    flat = local_mu_i(y, np.full(y.size, 0.1), su, tau, 0.01 * tau, p, 0.01 * p, rho, rho * 0 + 5, D, RHO_S,
                      kernel_cutoff_m=C, bin_width_m=H)
    assert flat.n_used == 0 and not flat.meaningful


def _synthetic_case(rng, lo, hi, R, y):
    """A profile whose true I spans [lo, hi], mu on the law, both with correlated noise."""
    I_true = np.geomspace(lo, hi, y.size)
    L = np.linalg.cholesky(R + 1e-12 * np.eye(y.size))
    s_mu = 0.01 * np.ones(y.size)
    s_I = 0.03 * I_true
    mu = _law(I_true) + s_mu * (L @ rng.normal(size=y.size))
    I = I_true + s_I * rng.normal(size=y.size)
    return I, s_I, mu, s_mu


def test_fit_recovers_known_law_with_honest_errors():
    y, R = _profile()
    ranges = ((0.005, 0.02), (0.03, 0.1), (0.15, 0.5), (0.6, 2.0))
    blocks = np.kron(np.eye(len(ranges)), R)

    def once(rng):
        parts = [_synthetic_case(rng, lo, hi, R, y) for lo, hi in ranges]
        I, sI, mu, smu = (np.concatenate([p[k] for p in parts]) for k in range(4))
        return fit_mu_i_law(I, mu, smu, inertial_number_se=sI, correlation=blocks, noise="test")

    exact = fit_mu_i_law(np.geomspace(0.005, 2, 40), _law(np.geomspace(0.005, 2, 40)))
    np.testing.assert_allclose(exact.values, TRUE, rtol=1e-9)
    assert_coverage(*coverage(once, TRUE, ("mu_s", "mu_2", "I_0")))
    # chi2 under the correlation has the expectation the fit states
    rng = np.random.default_rng(7)
    fits = [once(rng) for _ in range(60)]
    assert np.mean([f.chi2 for f in fits]) == pytest.approx(np.mean([f.chi2_expected for f in fits]), rel=0.15)
    assert verdict_of(fits[0])[1] in (False, True)


def test_fit_through_local_profiles_and_rejection():
    """Profiles built from fields: mu(I) recovered; a profile off the law makes chi2 reject it, and the
    errors are not rescaled."""
    y, _ = _profile(40)
    samples = []
    for k, (amp, p0) in enumerate(((0.05, 300.0), (0.3, 150.0), (1.5, 60.0))):
        u = amp * (y / y[-1]) ** 1.2 + 0.02
        rate = np.gradient(u, y)
        p = np.full(y.size, p0)
        I = np.abs(rate) * D / np.sqrt(p / RHO_S)
        tau = _law(I) * p
        samples.append(local_mu_i(y, u, np.full(y.size, 1e-5), tau, 1e-3 * tau, p, 1e-3 * p, np.full(y.size, 1450.0),
                                  np.full(y.size, 2.0), D, RHO_S, kernel_cutoff_m=C, bin_width_m=H, label=f"c{k}"))
    res = fit_mu_i(samples)
    assert res.law.meaningful, res.law.reason
    np.testing.assert_allclose(res.law.values, TRUE, rtol=1e-3)
    assert [c[0] for c in res.cases] == ["c0", "c1", "c2"]
    assert res.phi_law.value("phi_max") == pytest.approx(0.58, rel=1e-6)
    assert res.rejected is False
    # shift one profile's mu by 20 errors: rejected, and the stated errors are the unscaled ones
    bad = samples[1]
    shifted = type(bad)(**{**bad.__dict__, "mu": bad.mu + 20 * bad.mu_se})
    res2 = fit_mu_i([samples[0], shifted, samples[2]])
    assert res2.rejected is True and "rejects" in res2.verdict
    free = fit_mu_i_law(np.concatenate([s.inertial_number[s.used] for s in (samples[0], shifted, samples[2])]),
                        np.concatenate([s.mu[s.used] for s in (samples[0], shifted, samples[2])]))
    assert free.meaningful  # unit weights scale by the scatter; the pooled fit keeps its absolute errors
    assert res2.law.error("mu_s") < free.error("mu_s")


def test_linear_data_give_the_linear_limit_and_its_law_for_predictions():
    """mu = 0.3 + 2 I exactly (the law's I_0 -> inf limit): the three-parameter law is not determined,
    the linear limit is fitted instead, and a prediction uses it as the law with I_0 = 1000 I_max."""
    y, _ = _profile(40)
    samples = []
    for k, (amp, p0) in enumerate(((0.05, 300.0), (0.3, 150.0), (1.5, 60.0))):
        u = amp * (y / y[-1]) ** 1.2 + 0.02
        p = np.full(y.size, p0)
        I = np.abs(np.gradient(u, y)) * D / np.sqrt(p / RHO_S)
        tau = (0.3 + 2.0 * I) * p
        samples.append(local_mu_i(y, u, np.full(y.size, 1e-5), tau, 1e-3 * tau, p, 1e-3 * p, np.full(y.size, 1450.0),
                                  np.full(y.size, 2.0), D, RHO_S, kernel_cutoff_m=C, bin_width_m=H, label=f"c{k}"))
    res = fit_mu_i(samples)
    assert not res.law.meaningful and "not determine" in res.law.reason
    assert res.linear.meaningful and "not determined" in res.verdict
    np.testing.assert_allclose(res.linear.values, [0.3, 2.0], rtol=1e-6)
    imax = max(float(np.max(s.inertial_number[s.used])) for s in samples)
    mu_s, mu_2, i0, what = res.law_for_prediction(imax)
    assert i0 == pytest.approx(1000 * imax) and mu_2 == pytest.approx(0.3 + 2.0 * i0) and "linear" in what


def test_a_slightly_negative_mu_s_is_set_to_zero_for_predictions():
    from reports.fits.common import FitResult
    from reports.fits.mu_of_i import MuIFit

    law = FitResult(model="m", names=("mu_s", "mu_2", "I_0"), units=("", "", ""), values=np.array([-0.01, 0.36, 0.003]),
                    stderr=np.array([0.2, 0.02, 0.003]), covariance=np.diag([0.04, 4e-4, 9e-6]), chi2=1.0, dof=5,
                    n_points=8, rms_residual=0.0, p_value=0.9, absolute_sigma=True, meaningful=True)
    fit = MuIFit(law, law, (("c", 8),), "", False)
    mu_s, mu_2, i0, what = fit.law_for_prediction(0.02)
    assert (mu_s, mu_2, i0) == (0.0, 0.36, 0.003) and "set to 0" in what
