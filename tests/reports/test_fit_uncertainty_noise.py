"""The noise models themselves: the kernel-overlap correlation against a Monte Carlo CG of white
particle noise, AR(1) whitening and phi, and the sandwich covariance against the core's own fit."""
import math
from dataclasses import replace

import numpy as np
import pytest

from reports.errors import ReportInputError
from reports.fits.common import fold_window_spread, linear_least_squares
from reports.fits.noise import (ar1_coefficient, ar1_whiten, kernel_bin_correlation, lag1_autocorrelation,
                                profile_correlation)
from reports.fits.units import container_scales, fit_in_scales
from tests.reports.uncertainty import ar1_noise, kernel_noise

C_M = 0.002
H_M = C_M / 4


@pytest.mark.parametrize("radial", [False, True])
def test_kernel_correlation_matches_monte_carlo(radial):
    edges = np.arange(0.0, 12 * C_M + 0.5 * H_M, H_M)
    centres = 0.5 * (edges[1:] + edges[:-1])
    rng = np.random.default_rng(8)
    sample = kernel_noise(rng, 3000, edges, C_M, particles_per_m=30 / C_M, radial=radial, wall_m=edges[-1])
    mc = np.corrcoef(sample, rowvar=False)
    R = kernel_bin_correlation(centres, H_M, C_M, geometry="radial" if radial else "cartesian",
                               wall_radius_m=edges[-1] if radial else None)
    # 3000 samples: a correlation's sampling error is (1 - r^2)/sqrt(3000) <= 0.018
    assert np.max(np.abs(mc - R)) < 0.08 and np.mean(np.abs(mc - R)) < 0.02
    mid = len(centres) // 2
    if not radial:
        # Bins one support (2c + h) apart do not share a particle: exactly uncorrelated.
        assert R[mid, mid + 9] == 0.0 and R[mid, mid + 8] > 0
        assert R[mid, mid + 1] == pytest.approx(0.866, abs=2e-3)
        np.testing.assert_allclose(R[0, :8], R[mid, mid:mid + 8], atol=1e-12)  # stationary


def test_profile_correlation_needs_both_or_neither():
    assert profile_correlation([0.1, 0.2], None, None)[0] is None
    with pytest.raises(ReportInputError, match="give both"):
        profile_correlation([0.1, 0.2], C_M, None)
    with pytest.raises(ReportInputError, match="bin_width_m"):
        kernel_bin_correlation([0.1, 0.2], -1.0, C_M)
    with pytest.raises(ReportInputError, match="radial bins"):
        kernel_bin_correlation([0.0, H_M], H_M, C_M, geometry="radial")


def test_ar1_whitening_and_phi():
    rng = np.random.default_rng(2)
    x = ar1_noise(rng, 1, 20000, 0.9, 3.0)[0]
    assert ar1_coefficient(x) == pytest.approx(0.9, abs=0.01)
    u = ar1_whiten(x, 0.9)
    assert u.std() == pytest.approx(3.0, rel=0.03)          # unit-variance scaling kept
    assert abs(lag1_autocorrelation(u)) < 3 / math.sqrt(len(u))
    # Whitening is linear and acts on Jacobian columns alike.
    J = rng.normal(size=(50, 3))
    np.testing.assert_allclose(ar1_whiten(J, 0.5)[:, 1], ar1_whiten(J[:, 1], 0.5))


def test_sandwich_with_identity_is_the_plain_fit():
    rng = np.random.default_rng(4)
    x = np.linspace(0, 1, 30)
    y = 1.0 + 2.0 * x + 0.1 * rng.normal(size=x.size)
    X = np.column_stack([np.ones_like(x), x])
    for sigma in (None, np.full(x.size, 0.1)):
        plain = linear_least_squares(X, y, ("a", "b"), ("", ""), sigma=sigma)
        same = linear_least_squares(X, y, ("a", "b"), ("", ""), sigma=sigma, correlation=np.eye(x.size))
        np.testing.assert_allclose(same.covariance, plain.covariance, rtol=1e-10)
        assert same.chi2_expected == pytest.approx(plain.dof) and same.effective_dof == pytest.approx(plain.dof)
        if sigma is not None:
            assert same.p_value == pytest.approx(plain.p_value, rel=1e-10)


def test_fold_window_spread_and_scales():
    X = np.column_stack([np.ones(20), np.linspace(0, 1, 20)])
    y = X @ np.array([1.0, 2.0])
    main = linear_least_squares(X, y, ("a_m_s", "b_m_s"), ("m/s", "m/s"), sigma=np.full(20, 0.1))
    se = main.stderr
    # The check window: errors 1.25x larger (spread's own error 0.75 se); a shifted by 3 of those, b by 1.
    other = replace(main, values=main.values + np.array([3.0, 1.0]) * 0.75 * se, stderr=1.25 * se)
    f = fold_window_spread(main, other, "test")
    np.testing.assert_allclose(f.window_spread_expected, 0.75 * se)
    assert list(f.window_folded) == [True, False]
    excess = math.sqrt((3 * 0.75) ** 2 - 0.75**2) * se[0]
    assert f.error("a_m_s") == pytest.approx(math.hypot(se[0], excess))
    assert f.error("b_m_s") == se[1] and np.all(f.stat_stderr == se)
    assert f.covariance[0, 0] == pytest.approx(f.error("a_m_s") ** 2)
    j = f.to_json()["parameters"]["a_m_s"]
    assert j["window_folded"] is True and j["stat_stderr"] == pytest.approx(se[0])
    sc = container_scales(0.002)
    out = fit_in_scales(f, sc)
    assert out["a_m_s"]["stat_stderr"] == pytest.approx(se[0] / sc.factor("m/s"))
    # A check window that failed leaves the fit as it was, with a note.
    none = fold_window_spread(main, replace(main, meaningful=False, reason="too short"), "test")
    assert none.stat_stderr is None and "too short" in none.notes[-1]
