"""Extreme cases, run small and asserted (issue 3, item 8). Real LIGGGHTS."""
from __future__ import annotations

import tomllib

import numpy as np
import pytest

from dem_cases.errors import DemInputError
from dem_cases.timestep import check_timestep, timestep_limits
from dem_cases.scenes import get_scene
from dem_cases.scenes.base import MATERIALS_DIR, resolve_material
from dem_cases.store import RunStore
from tests.dem_cases.conftest import needs_liggghts, run_small

pytestmark = [pytest.mark.liggghts, needs_liggghts]


def _material(tmp_path, base="glass", contact=None, wall=None, particles=None, name="m"):
    data = tomllib.loads((MATERIALS_DIR / f"{base}.toml").read_text())
    data["contact"].update(contact or {})
    data["particles"].update(particles or {})
    if wall is not None:
        data["wall"] = wall
    lines = []
    for table, values in data.items():
        lines.append(f"[{table}]")
        for k, v in values.items():
            lines.append(f"{k} = {v!r}".replace("True", "true").replace("False", "false").replace("'", '"'))
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _ringdown(tmp_path_factory, material):
    sets = dict(material=material, duration=0.01, n_frames=2)
    summary, params, mat, out = run_small(tmp_path_factory, "shear_wave", sets)
    with RunStore(out / "run.h5") as rs:
        th = rs.thermo()
        return float(th["ke"][-1] / th["ke"][0]), rs.attrs


def test_restitution_near_one_and_near_zero(tmp_path_factory, tmp_path):
    elastic = _material(tmp_path, contact=dict(restitution=0.99), name="e99")
    plastic = _material(tmp_path, contact=dict(restitution=0.06), name="e06")  # LIGGGHTS: e > 0.05
    kept_hi, a_hi = _ringdown(tmp_path_factory, elastic)
    kept_lo, a_lo = _ringdown(tmp_path_factory, plastic)
    assert a_hi["material"]["contact"]["restitution"] == 0.99
    assert a_lo["material"]["contact"]["restitution"] == 0.06
    # the mode's energy is kept far better by an almost elastic packing
    assert kept_hi > 10 * kept_lo


def test_restitution_outside_liggghts_range_is_refused(tmp_path):
    mat = _material(tmp_path, contact=dict(restitution=0.02), name="e02")
    with pytest.raises(DemInputError, match=r"restitution = 0.02: LIGGGHTS requires 0.05 < e <= 1"):
        get_scene("inclined").make_params({"material": mat})


def test_friction_zero_applies_no_tangential_force(tmp_path_factory, tmp_path):
    """mu = 0 with tangential history: no torque acts during production, so omega stays constant.

    (LIGGGHTS applies F_t = -gamma_t v_t for one step at the setup of each run, where the shear
    history is not updated; and compute pair/gran/local, which evaluates the force law without
    updating the history, reports -gamma_t v_t for these contacts although 0 is applied.)
    """
    mat = _material(tmp_path, contact=dict(friction=0.0), name="mu0")
    summary, params, m, out = run_small(tmp_path_factory, "inclined",
                                        dict(material=mat, duration=0.01, settle_time=0.02, n_frames=2))
    with RunStore(out / "run.h5") as rs:
        assert len(rs.contacts(rs.n_frames - 1)["delta"]) > 0
        om = rs.h5["frames/omega"][()]
        np.testing.assert_array_equal(om[1], om[-1])
        assert rs.attrs["material"]["contact"]["friction"] == 0.0


def test_stiffest_modulus_needs_much_smaller_step(tmp_path_factory, tmp_path):
    stiff = _material(tmp_path, contact=dict(youngs_modulus=1.0e10), name="stiff")
    glass = resolve_material("glass")
    s = resolve_material(stiff)
    scene = get_scene("vibrating_bed")
    p_glass, _ = scene.make_params({})
    p_stiff, _ = scene.make_params({"material": stiff})
    assert p_stiff.timestep < p_glass.timestep / 10  # Rayleigh time scales as Y^-1/2: ~45x
    with pytest.raises(DemInputError, match="exceeds the limit"):
        check_timestep(s, p_glass.timestep, 1.0)
    lim = timestep_limits(s, 1.0)
    assert lim["rayleigh_time_s"] < timestep_limits(glass, 1.0)["rayleigh_time_s"] / 40
    summary, params, m, out = run_small(tmp_path_factory, "vibrating_bed",
                                        dict(material=stiff, duration=0.003, settle_time=0.004, n_frames=2))
    assert "hard_particles yes" in (out / "work" / "in.liggghts").read_text()
    assert summary["n_frames"] == 3


def test_softest_modulus(tmp_path_factory, tmp_path):
    soft = _material(tmp_path, contact=dict(youngs_modulus=2.0e5), name="soft")
    summary, params, m, out = run_small(tmp_path_factory, "vibrating_bed",
                                        dict(material=soft, duration=0.02, settle_time=0.03, n_frames=2))
    assert "soft_particles yes" in (out / "work" / "in.liggghts").read_text()
    p_glass, _ = get_scene("vibrating_bed").make_params({})
    assert params.timestep > 2 * p_glass.timestep
    with RunStore(out / "run.h5") as rs:
        assert 0 < np.max(rs.contacts(-1)["delta"]) < 0.05 * 0.002  # soft, yet physical overlaps
        assert np.all(np.isfinite(rs.frame(-1).velocity))


def test_inclination_below_window_stops(tmp_path_factory):
    summary, params, m, out = run_small(tmp_path_factory, "inclined",
                                        dict(material="glass", theta_deg=8, duration=0.3, settle_time=0.1))
    with RunStore(out / "run.h5") as rs:
        assert rs.attrs["steady_state"]["verdict"] == "stopped"
        assert rs.attrs["steady_state"]["reached"] is True


def test_steep_inclination_accelerates(tmp_path_factory):
    summary, params, m, out = run_small(tmp_path_factory, "inclined",
                                        dict(material="glass", theta_deg=45, duration=0.08, settle_time=0.04))
    with RunStore(out / "run.h5") as rs:
        ss = rs.attrs["steady_state"]
        assert ss["verdict"] == "accelerating" and ss["reached"] is False
        assert ss["series"]["ke"]["slope"] > 0


def _take_off_gap(out):
    with RunStore(out / "run.h5") as rs:
        th = rs.thermo()
        a = rs.attrs["scene_attrs"]
        zc = a["amplitude"] * np.sin(a["omega"] * th["time"])
        r = float(np.min(rs.radius))
        return float(np.max(th["bed_zmin"] - r - zc)) / (2 * r)


def test_vibrated_bed_below_gamma_one_does_not_take_off(tmp_path_factory, small_runs):
    summary, params, m, out = run_small(tmp_path_factory, "vibrating_bed", dict(gamma=0.5))
    assert params.gamma < 1
    assert _take_off_gap(out) < 0.05  # at most an overlap-sized gap (in diameters)
    _, p_default, _, out_default = small_runs("vibrating_bed")
    assert p_default.gamma > 1
    assert _take_off_gap(out_default) > 0.3  # the default Gamma = 2.5 does take off
