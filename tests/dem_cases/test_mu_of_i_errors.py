"""The frame-by-frame errors of mu = <tau>/<p> and I, and the common mode of a profile's errors."""
import numpy as np
import pytest

from dem_cases.mu_of_i import ratio_errors


def test_ratio_errors_see_shared_fluctuations_and_the_common_mode():
    rng = np.random.default_rng(5)
    F, n = 4000, 30
    x = 0.0005 * np.arange(n)
    load = 1.0 + 0.05 * rng.normal(size=(F, 1))  # the whole layer's load: common to every bin, to tau and p
    own = 0.01 * rng.normal(size=(F, n))
    p = 100.0 * load * (1 + own)
    tau = 0.4 * p + 0.5 * rng.normal(size=(F, n))  # mu fluctuates only by the last term
    rate = np.full((F, n), 5.0) + 0.2 * rng.normal(size=(F, n))
    out = ratio_errors(tau, p, rate, 0.002, 2500.0, x, support_m=0.0045)
    # mu' = (tau - mu p)/<p>: only the independent 0.5 Pa noise is left, 0.5/100/sqrt(F) per bin
    assert np.median(out["mu_se"]) == pytest.approx(0.005 / np.sqrt(F), rel=0.15)
    # the naive propagation from tau's and p's own errors would be ~7x larger (they share the load)
    naive = 0.4 * np.hypot(tau.std(axis=0) / tau.mean(axis=0), p.std(axis=0) / p.mean(axis=0)) / np.sqrt(F)
    assert np.median(naive) > 5 * np.median(out["mu_se"])
    # I = |rate| d / sqrt(p/rho_s): I' = I (rate/<rate> - p/(2<p>)), its scatter
    I = 5.0 * 0.002 / np.sqrt(100.0 / 2500.0)
    expected = I * np.sqrt((0.2 / 5.0) ** 2 + (0.5 * 0.05) ** 2 + (0.5 * 0.01) ** 2) / np.sqrt(F)
    assert np.median(out["inertial_number_se"]) == pytest.approx(expected, rel=0.15)
    # mu's noise is independent between bins: no common mode
    assert out["common_mode"] < 0.2
    # a mu fluctuation common to every bin is found as such
    tau2 = tau + 0.5 * rng.normal(size=(F, 1)) * 10
    assert ratio_errors(tau2, p, rate, 0.002, 2500.0, x, support_m=0.0045)["common_mode"] > 0.8
