"""The AR(1) fit's errors when the residuals are not AR(1): error against scatter over many realisations.

A CG mode amplitude's residuals need not be AR(1): a slow component beside a fast one (an AR(2)
with two real roots), a spectral peak (an AR(2) with complex roots), or another mode of the packing
projecting onto sin kz as a spectral line. The AR(1) fit detects the left-over correlation in its
innovations and must then still report an honest error. Checked here as the AR(1) branch is (tests/
reports/test_fit_uncertainty_ringdown.py): the ring-down's own model (Gamma = 400 1/s, omega =
1800 rad/s, sampled every 20 us over 6 e-folding times) and a pure decay, with synthetic noise of
known structure, the median reported error within 0.7-1.4 of the true scatter of the fitted rate
over the realisations, no bias beyond a quarter of an error. The noise models are what a fit of
these series must handle; the numbers they must give come from the realisations, not from the
code. (A line inside the mode's own band, within ~Gamma of omega, is indistinguishable from the
mode in one record and is not claimed.)
"""
from __future__ import annotations


import numpy as np
import pytest
from scipy.signal import lfilter

from reports.fits.noise import ar1_whiten, ar_correlation, ar_sandwich, ar_yule_walker, least_squares_ar1
from tests.reports.uncertainty import ar1_noise, check_uncertainty

GAMMA_1_S, OMEGA_RAD_S, DT_S = 400.0, 1800.0, 2.0e-5
T_S = np.arange(0.0, 6.0 / GAMMA_1_S, DT_S)  # 750 samples
N_REALISATIONS = 120
SCALE = 1.0e-4


def _oscillator(t, q):
    g, w, a, b = q
    return np.exp(-g * t) * (a * np.cos(w * t) + b * np.sin(w * t))


def _oscillator_jac(t, q):
    g, w, a, b = q
    e, c, s = np.exp(-g * t), np.cos(w * t), np.sin(w * t)
    return np.column_stack([-t * e * (a * c + b * s), t * e * (b * c - a * s), e * c, e * s])


def _decay(t, q):
    return q[1] * np.exp(-q[0] * t)


def _decay_jac(t, q):
    e = np.exp(-q[0] * t)
    return np.column_stack([-t * q[1] * e, e])


MODELS = {"oscillator": (_oscillator, _oscillator_jac, np.array([GAMMA_1_S, OMEGA_RAD_S, 5e-3, 1e-3])),
          "decay": (_decay, _decay_jac, np.array([GAMMA_1_S, 4e-3]))}


def ar2_noise(rng, n, p1, p2):
    """Stationary AR(2) x_t = p1 x_{t-1} + p2 x_{t-2} + e_t (a burn-in of 3000 samples), std SCALE/... as given."""
    x = lfilter([1.0], [1.0, -p1, -p2], rng.normal(size=n + 3000))[3000:]
    return SCALE * x


def line_noise(rng, n, omega_rad_s):
    """AR(1) phi = 0.9 plus a line of half its variance at another mode's frequency, random phase."""
    line = np.cos(omega_rad_s * T_S[:n] + rng.uniform(0, 2 * np.pi))
    return ar1_noise(rng, 1, n, 0.9, SCALE)[0] + SCALE * line


NOISES = {
    # real roots 0.94 and -0.64: a slow component the AR(1) (phi ~ 0.75) misses; its errors were 0.5x
    "AR(2) 0.3, 0.6": lambda rng, n: ar2_noise(rng, n, 0.3, 0.6),
    # complex roots (modulus 0.77, 0.25 rad/sample): a spectral peak; its errors were 2.5-3x too large
    "AR(2) 1.5, -0.6": lambda rng, n: ar2_noise(rng, n, 1.5, -0.6),
    # an AR(2) with two real positive roots 0.85 and 0.35
    "AR(2) 1.2, -0.3": lambda rng, n: ar2_noise(rng, n, 1.2, -0.3),
    "line at 2 omega": lambda rng, n: line_noise(rng, n, 2.0 * OMEGA_RAD_S),
}
CASES = [("oscillator", "AR(2) 0.3, 0.6"), ("oscillator", "AR(2) 1.5, -0.6"), ("oscillator", "line at 2 omega"),
         ("decay", "AR(2) 0.3, 0.6"), ("decay", "AR(2) 1.2, -0.3")]


def _fits(model_name, noise_name, seed=1):
    model, jac, truth = MODELS[model_name]
    names = ("gamma_1_s",) + tuple(f"p{k}" for k in range(1, len(truth)))
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(N_REALISATIONS):
        y = model(T_S, truth) + NOISES[noise_name](rng, len(T_S))
        out.append(least_squares_ar1(model, jac, T_S, y, truth, names, ("1/s",) + ("",) * (len(truth) - 1)))
    return out


@pytest.mark.parametrize("model_name, noise_name", CASES, ids=[f"{m}-{n}" for m, n in CASES])
def test_error_matches_scatter_when_the_residuals_are_not_ar1(model_name, noise_name):
    fits = _fits(model_name, noise_name)
    assert all(f.meaningful for f in fits)
    check_uncertainty([f.value("gamma_1_s") for f in fits], [f.error("gamma_1_s") for f in fits], GAMMA_1_S,
                      f"{model_name}, {noise_name}")
    if noise_name.startswith("AR(2)"):
        # the AR(1) model is inadequate here, and the fit says so in (nearly) every realisation
        flagged = np.mean(["innovations correlated" in f.noise for f in fits])
        assert flagged > 0.9, flagged


# ------------------------------------------------------------------ the AR(p) pieces, by identities
def test_yule_walker_recovers_a_known_ar2():
    """200 000 samples of x_t = 1.5 x_{t-1} - 0.6 x_{t-2} + e_t: the order Akaike picks is 2 (or a
    negligible tail above it) and the coefficients are 1.5 and -0.6 to their sampling error (~0.002)."""
    x = lfilter([1.0], [1.0, -1.5, 0.6], np.random.default_rng(3).normal(size=200_000))
    a = ar_yule_walker(x)
    assert 2 <= len(a) <= 4
    np.testing.assert_allclose(a[:2], [1.5, -0.6], atol=0.01)
    assert np.all(np.abs(a[2:]) < 0.01)
    assert len(ar_yule_walker(np.random.default_rng(4).normal(size=5000))) <= 2  # white: (nearly) nothing


def test_ar_correlation_of_known_processes():
    """AR(1): rho(k) = phi^k; AR(2): rho(1) = a1 / (1 - a2), rho(k) = a1 rho(k-1) + a2 rho(k-2)."""
    np.testing.assert_allclose(ar_correlation(np.array([0.9]), 200), 0.9 ** np.arange(200), atol=1e-10)
    rho = ar_correlation(np.array([1.5, -0.6]), 50)
    assert rho[1] == pytest.approx(1.5 / 1.6, abs=1e-10)
    np.testing.assert_allclose(rho[2:], 1.5 * rho[1:-1] - 0.6 * rho[:-2], atol=1e-10)
    np.testing.assert_allclose(ar_correlation(np.zeros(0), 10), np.eye(10)[0], atol=1e-12)  # white


def test_sandwich_is_the_gls_covariance_when_the_residuals_are_the_assumed_ar1():
    """W whitens an AR(1) of the same phi exactly (W R W^T = I), so the sandwich is (J^T J)^-1; for
    white residuals it is A J^T W W^T J A, computed here with W as a dense matrix."""
    n, phi = 300, 0.8
    J0 = np.column_stack([np.ones(n), np.linspace(0, 1, n), np.sin(np.linspace(0, 20, n))])
    Jw = ar1_whiten(J0, phi)
    A = np.linalg.inv(Jw.T @ Jw)
    np.testing.assert_allclose(ar_sandwich(Jw, phi, phi ** np.arange(n)), A, rtol=1e-8)
    W = ar1_whiten(np.eye(n), phi)
    np.testing.assert_allclose(ar_sandwich(Jw, phi, np.eye(n)[0]), A @ Jw.T @ W @ W.T @ Jw @ A, rtol=1e-8)
