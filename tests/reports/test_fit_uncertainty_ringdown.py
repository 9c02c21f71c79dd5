"""Ring-down errors under AR(1) noise: the reported error matches the true scatter of the fitted rate.

A mode like the shear-wave box's (Gamma = 400 1/s, omega = 1800 rad/s, sampled every 20 us, as the
scene's thermo) plus stationary AR(1) noise with phi = 0.9 per sample (correlated over ~10 samples,
as a CG mode amplitude's residuals), 200 realisations. The fit with independent errors is checked
to fail the same criterion: the test can tell honest errors from optimistic ones.
"""
import math

import numpy as np
import pytest

from reports.fits.ringdown import fit_ringdown
from tests.reports.uncertainty import N_REALISATIONS, ar1_noise, check_fits

PHI = 0.9
DT_S = 2.0e-5
GAMMA_1_S, OMEGA_RAD_S, A0, B0 = 400.0, 1800.0, 5.0e-3, 1.0e-3
K_1_M = 218.6
T_S = np.arange(0.0, 8.0 / GAMMA_1_S, DT_S)   # the record runs 8 e-folding times: the window cuts it


def _signal(t):
    return np.exp(-GAMMA_1_S * t) * (A0 * np.cos(OMEGA_RAD_S * t) + B0 * np.sin(OMEGA_RAD_S * t))


def _fits(noise: str, scale: float, model=_signal, seed: int = 7):
    rng = np.random.default_rng(seed)
    data = model(T_S)[None, :] + ar1_noise(rng, N_REALISATIONS, len(T_S), PHI, scale)
    return [fit_ringdown(T_S, y, K_1_M, noise=noise) for y in data]


def test_oscillatory_ar1_error_matches_scatter():
    fits = _fits("ar1", 2.0e-4)
    assert all(f.kind == "oscillatory" and f.meaningful for f in fits)
    check_fits([f.physical for f in fits], "nu_m2_s", 2 * GAMMA_1_S / K_1_M**2, "nu (Kelvin-Voigt), AR(1) phi = 0.9")
    # Every fit reports the breakdown, and the noise model found the correlation.
    f = fits[0].physical
    assert f.stat_stderr is not None and f.window_spread is not None and f.window_spread_expected is not None
    phis = [float(r.raw.noise.split("phi = ")[1].split()[0]) for r in fits]
    assert np.median(phis) == pytest.approx(PHI, abs=0.05)
    # Without a window effect the spread is folded in rarely (|D| > 2 of its errors: 5 % with exact
    # errors; phi estimated per window makes it ~12 %), and the median error stays honest (above).
    assert np.mean([r.raw.window_folded[0] for r in fits]) < 0.2


def test_independent_errors_fail_the_same_check():
    fits = _fits("independent", 2.0e-4)
    gam = np.array([f.raw.stat_stderr[0] if f.raw.stat_stderr is not None else f.raw.error("gamma_1_s")
                    for f in fits])
    scatter = np.std([f.raw.value("gamma_1_s") for f in fits], ddof=1)
    assert np.median(gam) / scatter < 0.6  # the statistical error alone is several times too small


def test_overdamped_ar1_error_matches_scatter():
    decay = lambda t: 4.0e-3 * np.exp(-GAMMA_1_S * t)  # noqa: E731
    fits = _fits("ar1", 1.0e-4, model=decay, seed=11)
    assert all(f.kind == "overdamped" and f.meaningful for f in fits)
    check_fits([f.physical for f in fits], "nu_m2_s", GAMMA_1_S / K_1_M**2, "nu (27 reading), AR(1) phi = 0.9")


def test_window_effect_is_folded_in():
    # A transient the model does not have (a component decaying 10x faster, 40 % of the amplitude,
    # at a tenth of the frequency) moves the fit with the start: the check window sees it.
    rng = np.random.default_rng(3)
    t = T_S
    y = _signal(t) + 0.4 * A0 * np.exp(-10 * GAMMA_1_S * t) * np.cos(0.1 * OMEGA_RAD_S * t)
    y = y + ar1_noise(rng, 1, len(t), PHI, 2.0e-5)[0]
    early = fit_ringdown(t, y, K_1_M, transient_s=0.0)
    raw = early.raw
    assert raw.window_spread is not None
    g = raw.index("gamma_1_s")
    assert abs(raw.window_spread[g]) > 2 * raw.window_spread_expected[g]
    assert raw.window_folded[g] and raw.error("gamma_1_s") > raw.stat_stderr[g]
    assert raw.error("gamma_1_s") == pytest.approx(
        math.hypot(raw.stat_stderr[g], math.sqrt(raw.window_spread[g] ** 2 - raw.window_spread_expected[g] ** 2)))
    # Skipping the transient (the caller's transient_s: five of its e-folding times) removes it.
    late = fit_ringdown(t, y, K_1_M, transient_s=5 / (10 * GAMMA_1_S))
    assert late.window["t_start_s"] >= 5 / (10 * GAMMA_1_S)
    assert abs(late.raw.value("gamma_1_s") - GAMMA_1_S) < abs(raw.value("gamma_1_s") - GAMMA_1_S)
    j = late.to_json()["physical"]["parameters"]["nu_m2_s"]
    assert set(j) >= {"value", "stderr", "stat_stderr", "window_spread", "window_spread_expected", "window_folded"}
