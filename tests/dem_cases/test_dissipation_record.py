"""The frame-based dissipation budget of a ring-down says when its frames cannot resolve the power.

A mode's energy decays as e^(-2 Gamma t) and, while the mode oscillates, its kinetic/elastic split
and the dashpot power oscillate at 2 omega. The budget integrates the power over the frames by the
trapezoid; sampled too sparsely it aliases. An exact budget (E(t) and P = -dE/dt in closed form)
is integrated at fine and coarse frame spacings: fine, it closes to the trapezoid's error and is
marked resolved; coarse (as a demo ring-down's 1 ms frames against omega ~ 3000 rad/s), it is
marked unresolved whatever its closure happens to be."""
from types import SimpleNamespace

import numpy as np
import pytest

from dem_cases.pipeline.budget import RESOLVED_ERROR, dissipation_record

GAMMA, OMEGA = 350.0, 3000.0  # 1/s, rad/s: a demo transverse mode 1


def _budget(dt, t_end=4e-3):
    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    env = np.exp(-2 * GAMMA * t)
    energy = 1e-6 * env * (1 + 0.5 * np.cos(2 * OMEGA * t))        # J
    power = 1e-6 * env * (2 * GAMMA * (1 + 0.5 * np.cos(2 * OMEGA * t)) + OMEGA * np.sin(2 * OMEGA * t))  # -dE/dt, W
    zero = np.zeros_like(t)
    powers = {"kinetic_energy_J": 0.5 * energy, "elastic_energy_J": 0.5 * energy, "power_normal_W": power,
              "power_tangential_W": zero, "power_sliding_W": zero, "affine_power_normal_W": 0.5 * power,
              "affine_power_tangential_W": zero}
    return SimpleNamespace(times_s=t, powers=powers)


def test_fine_frames_close_the_budget_and_are_marked_resolved():
    dt = 1e-5  # r dt = 0.06: trapezoid error ~ 3e-4
    rec = dissipation_record(_budget(dt), GAMMA, OMEGA)
    assert rec["resolved"] is True
    assert rec["closure"] == pytest.approx(1.0, abs=2 * (2 * OMEGA * dt) ** 2 / 12)
    assert "errs by about" in rec["resolution"]


@pytest.mark.parametrize("dt", [1e-3, 2e-4])
def test_coarse_frames_are_marked_unresolved(dt):
    assert (2 * OMEGA * dt) ** 2 / 12 > RESOLVED_ERROR
    rec = dissipation_record(_budget(dt), GAMMA, OMEGA)
    assert rec["resolved"] is False
    assert "do not resolve a power oscillating at 2 omega = 6e+03 rad/s" in rec["resolution"]


def test_without_a_frequency_the_envelope_sets_the_resolution():
    # no oscillation known: only the envelope's rate 2 Gamma is checked (1 ms frames resolve 700 1/s to ~4 %)
    rec = dissipation_record(_budget(1e-3), GAMMA, None)
    assert rec["resolved"] is True
    assert "envelope decay time" in rec["resolution"]
