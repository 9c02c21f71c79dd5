"""The steady-state detector sees the flow, not the units: the same verdict for t and 0.01 t, for J
and mJ, on the 0.015-0.25 s windows real runs have, with the drift computed by hand.

The criterion (``dem_cases/steady.py``) is dimensionless: drift = |slope| x window length and the
fluctuation carry the unit of the series, the tolerance is relative to its mean. A units slip in any
of them is invisible on series of order one over a second, the only data the detector was first
tested on; here every number is checked at the time spans and energies of a real run.
"""
from __future__ import annotations

import numpy as np
import pytest

from dem_cases import steady

#: Production spans of real runs (s): a small shear-wave box to a demo chute.
SPANS_S = (1.0, 0.25, 0.05, 0.015)
#: Factors on the series' unit: J, mJ (a mass scaled by 1e-3), kJ (by 1000).
UNITS = (1.0, 1e-3, 1e3)


def _times(span_s, n=400):
    return np.linspace(0.0, span_s, n)


def _window(t):
    """The second half of the samples, by hand: the first sample at or after t_end / 2."""
    return t[t >= t[-1] - 0.5 * (t[-1] - t[0])]


@pytest.mark.parametrize("span_s", SPANS_S)
def test_drift_of_a_ramp_is_its_rise_over_the_window(span_s):
    """y = 2 + 0.8 t / span (no noise): the window is the second half, the fitted slope 0.8 / span,
    the drift that slope x the window's length (0.4 J give or take one sample), the fluctuation 0;
    0.4 J is above the 5 % tolerance of the ~2.6 J mean, so the flow accelerates at every span."""
    t = _times(span_s)
    y = 2.0 + 0.8 * t / span_s
    w = _window(t)
    out = steady.assess(t, {"ke": y}, ke_ref=1.0)
    ev = out["series"]["ke"]
    assert out["window"] == [pytest.approx(w[0], rel=1e-12), pytest.approx(span_s, rel=1e-12)]
    assert ev["n"] == len(w)
    assert ev["slope"] == pytest.approx(0.8 / span_s, rel=1e-9)
    assert ev["drift"] == pytest.approx(0.8 * (w[-1] - w[0]) / span_s, rel=1e-9)
    assert ev["drift"] == pytest.approx(0.4, abs=0.8 / 399)
    assert ev["fluctuation"] < 1e-12
    assert ev["mean"] == pytest.approx(2.0 + 0.8 * w.mean() / span_s, rel=1e-12)
    assert not ev["flat"] and out["verdict"] == "accelerating"


def _series(kind, t, rng):
    """Energies (J) of a run of length t[-1] in shapes whose verdict is known (the comment of each)."""
    x = t / t[-1]  # the run's progress, 0..1: each shape is the same at every time unit
    noise = rng.normal(size=t.size)
    if kind == "flat":          # 1 % noise about 1 J: steady
        return 1.0 + 0.01 * noise, "steady"
    if kind == "settling":      # a transient over the first third, flat after: steady in the second half
        return 1.0 + 2.0 * np.exp(-x / 0.03) + 0.01 * noise, "steady"
    if kind == "ramp":          # +30 % over the window, 1 % noise: accelerating
        return 1.0 + 0.6 * x + 0.01 * noise, "accelerating"
    if kind == "decay":         # e-folds 3 times over the run: neither steady nor growing
        return np.exp(-3.0 * x) * (1.0 + 0.01 * noise), "not_reached"
    if kind == "rest":          # 1e-9 of the reference energy: stopped
        return 1e-9 * (1.0 + 0.01 * noise), "stopped"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["flat", "settling", "ramp", "decay", "rest"])
def test_verdict_is_the_same_in_every_unit_of_time_and_energy(kind):
    """One shape, seeded once, judged at each real span and energy unit: the expected verdict each
    time; drift and fluctuation scale with the energy unit exactly, the slope with energy / time."""
    rng = np.random.default_rng(31)
    t1 = _times(1.0)
    y1, expected = _series(kind, t1, rng)
    ref = steady.assess(t1, {"ke": y1}, ke_ref=1.0)
    assert ref["verdict"] == expected
    for span_s in SPANS_S:
        for unit in UNITS:
            t = t1 * span_s
            out = steady.assess(t, {"ke": unit * y1}, ke_ref=unit * 1.0)
            assert out["verdict"] == expected, (span_s, unit)
            ev, ev1 = out["series"]["ke"], ref["series"]["ke"]
            assert ev["drift"] == pytest.approx(unit * ev1["drift"], rel=1e-9)
            assert ev["fluctuation"] == pytest.approx(unit * ev1["fluctuation"], rel=1e-9)
            assert ev["slope"] == pytest.approx(unit / span_s * ev1["slope"], rel=1e-9)


@pytest.mark.parametrize("span_s", SPANS_S)
def test_a_second_series_drifting_in_small_units_spoils_steady(span_s):
    """A mean flux of 2e-4 m/s rising 20 % over the window beside a flat energy: not steady. Its
    drift, 4e-5 m/s, is far below one in any unit of order one; only the relative tolerance
    (5 % of 2.2e-4) and the fluctuation (1e-6) judge it."""
    rng = np.random.default_rng(5)
    t = _times(span_s)
    ke = 1e-6 * (1.0 + 0.01 * rng.normal(size=t.size))
    flux = 2e-4 * (1.0 + 0.4 * t / span_s) + 1e-6 * rng.normal(size=t.size)
    out = steady.assess(t, {"ke": ke, "flux": flux}, ke_ref=1e-6)
    assert out["series"]["ke"]["flat"]
    assert out["series"]["flux"]["drift"] == pytest.approx(4e-5, rel=0.05)
    assert not out["series"]["flux"]["flat"] and out["verdict"] == "not_reached"


def test_steady_since_scales_with_the_time_unit():
    """The start of the steady state is a time: at 0.01 t it is 0.01 of it, exactly (the blocks are
    fractions of the run), and for a settling of e-folding time tau it lies 2-4.5 tau in."""
    rng = np.random.default_rng(11)
    t = _times(1.0, 2000)
    tau = 0.08
    u = 1.0 - np.exp(-t / tau) + 0.01 * rng.normal(size=t.size)
    since = steady.steady_since(t, {"ke": u * u, "u": u}, 1.0)
    assert 2.0 * tau <= since <= 4.5 * tau
    for span_s in SPANS_S[1:]:
        for unit in UNITS:
            scaled = steady.steady_since(span_s * t, {"ke": unit * u * u, "u": u}, unit)
            assert scaled == pytest.approx(span_s * since, rel=1e-9), (span_s, unit)
