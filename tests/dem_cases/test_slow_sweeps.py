"""Longer runs behind @slow (``make test-all``): the inclination window per material, demo-like.

Measured when written (README.md (DEM cases)): paper material, small box, 0.6 s: steady at 12 and
16 deg; glass stops at <= 21 deg and accelerates at >= 22 deg.
"""
from __future__ import annotations

import numpy as np
import pytest

from dem_cases.store import RunStore
from tests.dem_cases.conftest import needs_liggghts, run_small

pytestmark = [pytest.mark.liggghts, pytest.mark.slow, needs_liggghts]


@pytest.mark.parametrize("material, theta, verdicts", [
    ("paper", 14.0, {"steady"}),
    ("glass", 16.0, {"stopped"}),
    ("glass", 30.0, {"accelerating"}),
])
def test_inclination_window(tmp_path_factory, material, theta, verdicts):
    summary, params, m, out = run_small(tmp_path_factory, "inclined",
                                        dict(material=material, theta_deg=theta, duration=0.6, settle_time=0.08,
                                             n_frames=4))
    with RunStore(out / "run.h5") as rs:
        assert rs.attrs["steady_state"]["verdict"] in verdicts


def test_tube_terminal_velocity(tmp_path_factory):
    """Steady flow down the tube (0.3 s, 893 grains): the wall carries the weight, Σ m g within 2%
    (measured 0.09178 N against 0.09174 N), and LIGGGHTS' flux velocity is the mean axial velocity
    of the stored grains over the steady window within 3% (measured −0.02121 against −0.02129 m/s)."""
    summary, params, m, out = run_small(tmp_path_factory, "tube",
                                        dict(radius=0.008, length=0.03, duration=0.3, n_frames=4))
    with RunStore(out / "run.h5") as rs:
        ss = rs.attrs["steady_state"]
        assert ss["verdict"] == "steady"
        weight = rs.mass[rs.types == 1].sum() * 9.81
        assert ss["series"]["wall_force_z"]["mean"] == pytest.approx(-weight, rel=0.02)
        t0, t1 = ss["window"]
        frames = [k for k in range(rs.n_frames) if t0 <= rs.times[k] <= t1]
        assert len(frames) >= 2
        w = np.mean([rs.frame(k).velocity[rs.types == 1, 2].mean() for k in frames])
        flux = ss["series"]["flux_velocity"]["mean"]
        assert flux == pytest.approx(w, rel=0.03) and flux < -0.005
