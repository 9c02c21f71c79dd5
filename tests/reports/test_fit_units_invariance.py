"""The ring-down fit sees the mode, not the units: the same record on a time axis 100x faster or
up to 1000x slower, or in mm/s instead of m/s, gives the same kind, window and relative errors, with rates
scaled by exactly the time factor and amplitudes by the amplitude factor.

Every rule of the fit is stated in e-folding times, periods, samples or fractions of the record
(``reports/fits/ringdown.py``); a constant read as seconds (or as a count) instead passes on the
one time scale the other tests use and shows here as a window, a kind or an error that changes
with the unit. The rate that a faster clock would give is exactly Gamma / s, and the wavenumber is
scaled by 1/sqrt(s) so that nu = 2 Gamma / k^2 stays the same number.
"""
from __future__ import annotations

import numpy as np
import pytest

from reports.fits.ringdown import fit_ringdown
from tests.reports.uncertainty import ar1_noise

GAMMA_1_S, OMEGA_RAD_S, DT_S, K_1_M = 400.0, 1800.0, 2.0e-5, 218.6
N = 1000  # 8 e-folding times


def _record(model: str):
    rng = np.random.default_rng(17)
    t = np.arange(N) * DT_S
    env = np.exp(-GAMMA_1_S * t)
    y = 5e-3 * env * np.cos(OMEGA_RAD_S * t) + 1e-3 * env * np.sin(OMEGA_RAD_S * t) if model == "osc" else 4e-3 * env
    return t, y + ar1_noise(rng, 1, N, 0.9, 1e-4)[0]


@pytest.mark.parametrize("model", ["osc", "decay"])
def test_the_fit_is_the_same_in_every_unit_of_time_and_amplitude(model):
    t, y = _record(model)
    ref = fit_ringdown(t, y, K_1_M)
    assert ref.meaningful and ref.kind == ("oscillatory" if model == "osc" else "overdamped")
    # the clock (every time times s: a 0.2 ms record to a 20 s one (20 ms as the scene samples it)) with the amplitude's unit
    for s, a in ((0.01, 1e3), (100.0, 1.0), (1000.0, 1e-3)):
        out = fit_ringdown(s * t, a * y, K_1_M / np.sqrt(s))
        assert out.kind == ref.kind and out.meaningful, (s, a)
        assert out.window["n_samples"] == ref.window["n_samples"], (s, a)
        for edge in ("t_start_s", "t_end_s"):
            assert out.window[edge] == pytest.approx(s * ref.window[edge], rel=1e-9), (s, a, edge)
        assert out.raw.value("gamma_1_s") == pytest.approx(ref.raw.value("gamma_1_s") / s, rel=1e-7)
        assert out.raw.error("gamma_1_s") / out.raw.value("gamma_1_s") == pytest.approx(
            ref.raw.error("gamma_1_s") / ref.raw.value("gamma_1_s"), rel=1e-6)
        assert out.raw.value("A") == pytest.approx(a * ref.raw.value("A"), rel=1e-6)
        assert out.window["t_check_start_s"] == pytest.approx(s * ref.window["t_check_start_s"], rel=1e-9)
        name = out.physical.names[0]
        assert out.physical.value(name) == pytest.approx(ref.physical.value(name), rel=1e-6)
        assert out.raw.noise == ref.raw.noise
