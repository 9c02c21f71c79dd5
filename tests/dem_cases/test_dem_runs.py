"""Real LIGGGHTS runs of the scenes' small cases: store shapes, units, metadata, failures (issue 3, item 7)."""
from __future__ import annotations

import json
import math
import re
import threading

import h5py
import numpy as np
import pytest

from dem_cases import cli
from dem_cases.errors import DemInputError, DemRunError
from dem_cases.runner import run_dem
from dem_cases.timestep import check_timestep, timestep_limits
from dem_cases.scenes import SCENES, get_scene
from dem_cases.scenes.base import resolve_material
from dem_cases.store import RunStore
from tests.dem_cases.conftest import needs_liggghts, run_small

pytestmark = [pytest.mark.liggghts, needs_liggghts]

BOX_TOL = 1e-5  # m: LIGGGHTS writes box bounds with %g; our box is exact, this is generous


def liggghts_schedule(out):
    """What LIGGGHTS was told and did, read from its own input and screen log (not from the store):
    the time step (s), the per-atom dump interval and the production steps it reports running."""
    production = inp = (out / "work" / "in.liggghts").read_text()  # the production process's input
    assert "read_restart prepared.restart" in inp and "read_data" not in inp
    dt = float(re.findall(r"^timestep (\S+)$", inp, re.M)[-1])
    every = int(re.search(r"^dump d_atoms all custom (\d+) ", production, re.M).group(1))
    screen = (out / "work" / "screen.txt").read_text()
    loops = re.findall(r"^Loop time of \S+ on (\d+) procs for (\d+) steps with (\d+) atoms", screen, re.M)
    procs, steps, atoms = (int(v) for v in loops[-1])
    assert int(re.findall(r"^run (\d+)", production, re.M)[-1]) == steps
    return dict(timestep_s=dt, dump_every=every, production_steps=steps, procs=procs, atoms=atoms,
                input=inp, screen=screen)


def _check_store(out, scene_name):
    path = out / "run.h5"
    assert path.exists() and not list(out.glob(".run.h5*"))
    # ParaView's sidecar next to the store where it ended up (checked in work/, then moved), naming it
    assert f"{path.resolve()}:/frames/position" in (out / "run.xdmf").read_text()
    assert not (out / "work" / "run.xdmf").exists()
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "complete" and not (out / "FAILED").exists()
    with RunStore(path) as rs:
        a = rs.attrs
        for key in ("scene", "params", "material", "timestep_s", "liggghts_version", "wall_time_s",
                    "loop_time_s", "steady_state", "format_version", "coulomb_cap", "timestep_guard"):
            assert key in a, key
        assert a["scene"] == scene_name and a["liggghts_version"].startswith("LIGGGHTS-PUBLIC 3.8")
        env = a["environment"]  # the set-up the run was made with, beside the code revision
        assert env["packages"]["numpy"] == np.__version__ and env["packages"]["h5py"] == h5py.__version__
        assert re.fullmatch(r"\d+\.\d+\.\d+", env["openmpi"]) and env["liggghts_package"].startswith("3.8")
        assert env["code_revision"] != "" and isinstance(env["matches_lock"], bool)
        balance = a["applied_forces"]["balance"]
        assert balance["imbalance"] < balance["tolerance"] and balance["atom_frames"] > 0
        assert a["wall_time_s"] > a["loop_time_s"] > 0
        assert a["steady_state"]["verdict"] in ("steady", "stopped", "accelerating", "not_reached")
        n, f = rs.n_atoms, rs.n_frames
        params = a["params"]
        assert f == params["n_frames"] + 1
        h = rs.h5
        assert h["frames/position"].shape == (f, n, 3) and h["frames/position"].dtype == np.float64
        assert h["frames/velocity"].shape == (f, n, 3)
        assert h["frames/position"].attrs["unit"] == "m" and h["frames/velocity"].attrs["unit"] == "m/s"
        assert h["frames/time"].attrs["unit"] == "s" and h["particles/mass"].attrs["unit"] == "kg"
        assert h["contacts/offsets"].shape == (f + 1,) and h["contacts/offsets"][-1] == h["contacts/delta"].shape[0]
        assert h["contacts/force"].shape[1:] == (3,) and h["contacts/force"].attrs["unit"] == "N"
        assert "layout" in h["contacts"].attrs
        # frame times against LIGGGHTS' own schedule: dumps every N steps from the production start
        sched = liggghts_schedule(out)
        np.testing.assert_array_equal(rs.steps, np.arange(f) * sched["dump_every"])
        assert rs.steps[-1] == sched["production_steps"] and sched["atoms"] == n
        np.testing.assert_allclose(rs.times, np.arange(f) * sched["dump_every"] * sched["timestep_s"], rtol=1e-12)
        assert rs.times[0] == 0.0
        np.testing.assert_allclose(rs.times[-1], params["duration"], rtol=0.05)
        assert np.all(np.diff(rs.ids) > 0)
        for k in (0, f - 1):
            fr = rs.frame(k)
            assert np.all(fr.position >= rs.box.lo - BOX_TOL) and np.all(fr.position <= rs.box.hi + BOX_TOL)
            c = rs.contacts(k)
            assert np.all(c["delta"] > 0)
            # force = normal + tangential, normal part along the branch vector
            np.testing.assert_allclose(c["force"], c["force_normal"] + c["force_tangential"], atol=1e-9)
            # contact positions are the particles' positions (float64, up to the periodic wrap)
            pos = dict(zip(fr.ids.tolist(), fr.position))
            if len(c["id_i"]):
                d = c["pos_i"][0] - pos[int(c["id_i"][0])]
                d -= rs.box.periodic * rs.box.length * np.round(d / rs.box.length)
                assert np.all(np.abs(d) < 1e-12)
            w = rs.wall_contacts(k)
            for i in range(min(len(w.get("id", [])), 20)):
                # the particle column of wall/gran/local is the particle's position, the contact
                # point lies one radius away on the wall
                d = w["pos"][i] - pos[int(w["id"][i])]
                d -= rs.box.periodic * rs.box.length * np.round(d / rs.box.length)
                assert np.all(np.abs(d) < 1e-12)
                r = fr.radius[np.searchsorted(fr.ids, int(w["id"][i]))]
                assert np.linalg.norm(w["contact_point"][i] - w["pos"][i]) == pytest.approx(r - w["delta"][i], rel=1e-6)
        th = rs.thermo()
        assert th["ke"].shape == th["time"].shape and np.all(np.isfinite(th["ke"]))
        return dict(a), rs.frame(0), rs.n_frames


@pytest.mark.parametrize("scene_name", sorted(SCENES))
def test_small_case_store(small_runs, scene_name):
    summary, params, material, out = small_runs(scene_name)
    assert summary["n_frames"] == params.n_frames + 1 and summary["n_contacts"] > 0
    assert summary["verification"]["mdanalysis_frames"] == summary["n_frames"]
    attrs, _, _ = _check_store(out, scene_name)
    assert not (out / "work" / "traj.dump").exists()  # deleted after the verified conversion


def test_tube_mesh_wall_contacts_and_axial_density(small_runs):
    _, params, material, out = small_runs("tube")
    with RunStore(out / "run.h5") as rs:
        h = rs.h5
        assert h["wall_contacts/offsets"][-1] > 0
        dens = h["profiles/axial_number_density"][()]
        edges = h["profiles/axial_edges"][()]
        assert dens.shape == (rs.n_frames, len(edges) - 1)
        # number density integrates to the particle count
        total = (dens * np.diff(edges)).sum(axis=1) * math.pi * params.radius**2
        np.testing.assert_allclose(total, rs.n_atoms, rtol=1e-9)
        assert "wall_force_z" in rs.thermo()
        r = np.hypot(*rs.frame(-1).position[:, :2].T)
        assert np.all(r <= params.radius)


def test_paper_material_no_rotation_and_cap_never_acted(small_runs):
    _, params, material, out = small_runs("inclined")
    assert params.material == "paper" and material.contact.rotation is False
    with RunStore(out / "run.h5") as rs:
        assert "omega" not in rs.h5["frames"]  # translation only: fix nve, no omega dumped
        cap = rs.attrs["coulomb_cap"]["contacts"]
        assert cap["particle_pairs"]["n"] > 0 and cap["particle_pairs"]["n_capped"] == 0
        inp = (out / "work" / "in.liggghts").read_text()
        assert "fix integr flow nve\n" in inp and "nve/sphere" not in inp
        assert "tangential no_history" in inp


@pytest.fixture(scope="module")
def glass_run(tmp_path_factory):
    """Glass beads (μ = 0.5, Hertz–Mindlin) flowing down the incline: ~2 s of LIGGGHTS."""
    return run_small(tmp_path_factory, "inclined", dict(material="glass", duration=0.01, settle_time=0.02),
                     name="glass")


def test_glass_cap_counts_recomputed_from_the_stored_forces(glass_run):
    """The Coulomb-cap bookkeeping against the stored (applied) forces, mu from the material file,
    base pairs (particles that never move) counted apart. A contact flagged capped took LIGGGHTS'
    sliding branch, so its applied |F_t| is mu |F_n| to round-off; an unflagged one had its spring
    below the limit and may exceed it only by its dashpot (the sum is not re-capped). The glass run
    has capped pairs of both kinds."""
    summary, params, material, out = glass_run
    with RunStore(out / "run.h5") as rs:
        frozen = np.all(rs.h5["frames/velocity"][()] == 0.0, axis=(0, 2))
        assert 0 < frozen.sum() < rs.n_atoms
        c = {k: rs.h5["contacts"][k][()] for k in ("id_i", "id_j", "force_normal", "force_tangential", "capped")}
        base = frozen[np.searchsorted(rs.ids, c["id_i"])] | frozen[np.searchsorted(rs.ids, c["id_j"])]
        mu = np.where(base, material.wall.friction, material.contact.friction)
        fn = np.linalg.norm(c["force_normal"], axis=1)
        ft = np.linalg.norm(c["force_tangential"], axis=1)
        capped = c["capped"]
        np.testing.assert_allclose(ft[capped], (mu * fn)[capped], rtol=1e-9)
        cap = rs.attrs["coulomb_cap"]["contacts"]
        pp, wp = cap["particle_pairs"], cap["wall_pairs"]
        assert (pp["n"], pp["n_capped"]) == (int((~base).sum()), int(capped[~base].sum()))
        assert (wp["n"], wp["n_capped"]) == (int(base.sum()), int(capped[base].sum()))
        assert pp["n_capped"] > 0.05 * pp["n"] and wp["n_capped"] > 0.05 * wp["n"]
        assert pp["fraction"] == pytest.approx(pp["n_capped"] / pp["n"], rel=1e-12)
        assert summary["coulomb_cap"] == rs.attrs["coulomb_cap"]
        balance = rs.attrs["applied_forces"]["balance"]
        assert balance["atom_frames"] >= (rs.n_atoms - frozen.sum()) * rs.n_frames
        assert balance["imbalance"] < 1e-12
        # the dump's re-evaluation was not the applied force: a dashpot on sliding contacts
        assert rs.attrs["applied_forces"]["dumped_reevaluation"]["tangential_excess_fraction"] > 1e-3


def test_glass_has_rotation(glass_run):
    summary, params, material, out = glass_run
    with RunStore(out / "run.h5") as rs:
        om = rs.h5["frames/omega"][-1]
        assert np.any(om != 0)
        assert rs.attrs["params"]["theta_deg"] == 22.0  # per-material default


def test_shear_wave_initial_mode_matches_formula(small_runs):
    _, params, material, out = small_runs("shear_wave")
    with RunStore(out / "run.h5") as rs:
        fr = rs.frame(0)
        lo, length = rs.box.lo[2], rs.box.length[2]
        assert lo < 0  # box lower bound not 0: the MDAnalysis shift was undone
        expect = params.amplitude * sum(np.sin(2 * np.pi * m * (fr.position[:, 2] - lo) / length)
                                        for m in params.mode_list)
        np.testing.assert_allclose(fr.velocity[:, 0], expect, atol=1e-12)
        np.testing.assert_array_equal(fr.velocity[:, 1:], 0.0)
        th = rs.thermo()
        assert th["mode1_sin"][0] == pytest.approx(params.amplitude, rel=0.1)
        # the packing is jammed: ~6 or more contacts per particle, persistent
        z0 = 2 * len(rs.contacts(0)["delta"]) / rs.n_atoms
        assert z0 > 5.5
        # and the mode rings down
        assert th["ke"][-1] < 0.1 * th["ke"][0]


def test_timestep_guard_refuses_ten_times_too_large():
    mat = resolve_material("glass")
    lim = timestep_limits(mat, 1.0)
    bad = 10 * min(lim["collision_limit_s"], lim["rayleigh_limit_s"], lim["stability_limit_s"])
    with pytest.raises(DemInputError, match=r"exceeds the limit .* ratio 10"):
        check_timestep(mat, bad, 1.0)
    ok = check_timestep(mat, bad, 1.0, force=True)
    assert ok["forced"] and not ok["passed"]
    paper = resolve_material("paper")
    lim = timestep_limits(paper, 1.0)
    assert "rayleigh_time_s" not in lim  # no modulus, no Rayleigh time
    with pytest.raises(DemInputError, match=r"collision_time/20 = .*hooke/stiffness binary collision time"):
        check_timestep(paper, 10 * lim["collision_limit_s"], 1.0)


def test_cli_refuses_large_step_and_bad_parameters(tmp_path, capsys):
    out = tmp_path / "x"
    cases = [
        (["inclined", "--set", "timestep=1e-4"], "exceeds the limit"),
        (["inclined", "--set", "theta_deg=90"], "theta_deg = 90.0: must lie in [0.0, 90.0)"),
        (["inclined", "--set", "depth=-0.01"], "depth = -0.01: must lie in (0.0, inf)"),
        (["shear_wave", "--set", "packing_fraction=0.75"], "packing_fraction = 0.75: must lie in [0.05, 0.74]"),
        (["inclined", "--set", "thetadeg=20"], "unknown parameter 'thetadeg'"),
        (["inclined", "--set", "material=/nonexistent.toml"], "not found"),
        (["tilted"], "unknown scene"),
    ]
    for argv, message in cases:
        rc = cli.main(["dem", *argv, "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2, argv
        assert err.startswith("error: ") and err.count("\n") == 1 and message in err, (argv, err)
    assert not (out / "run.h5").exists()


def test_cli_list_and_json(capsys, tmp_path):
    assert cli.main(["dem", "--list"]) == 0
    text = capsys.readouterr().out
    for name in SCENES:
        assert f"{name}:" in text
    assert "theta_deg" in text and "deg" in text and "[0.0, 90.0)" in text
    assert cli.main(["dem", "--list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    row = {r["name"]: r for r in data["inclined"]["params"]}["depth"]
    assert row["unit"] == "m" and row["range"] == "(0.0, inf)"
    # the inclination a run actually uses comes from the material: the listing says which
    theta = {r["name"]: r for r in data["inclined"]["params"]}["theta_deg"]
    assert theta["material_defaults"]["paper"] == 14.0 and theta["material_defaults"]["glass"] == 22.0
    assert "per material: chute 22, glass 22, paper 14" in text
    rc = cli.main(["dem", "inclined", "--set", "duration=0.004", "--set", "settle_time=0.004", "--set", "n_frames=2",
                   "--out", str(tmp_path / "j"), "--json"])
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    for key in ("store", "n_frames", "n_contacts", "wall_time_s", "loop_time_s", "steady_state"):
        assert key in js
    assert js["n_frames"] == 3


def test_liggghts_error_is_reported_and_leaves_no_store(tmp_path, monkeypatch):
    scene = get_scene("inclined")
    params, material = scene.make_params({"duration": "0.004", "settle_time": "0.004"})
    render = type(scene).render
    monkeypatch.setattr(type(scene), "render",
                        lambda self, prep, stage="produce": render(self, prep, stage).replace(
                            "run ", "bogus_command 1\nrun ", 1))
    with pytest.raises(DemRunError, match="ERROR: Unknown command: bogus_command"):
        run_dem(scene, params, material, tmp_path, progress=False)
    assert not (tmp_path / "run.h5").exists() and not list(tmp_path.glob(".run.h5*"))
    assert json.loads((tmp_path / "status.json").read_text())["state"] == "failed"
    assert "bogus_command" in (tmp_path / "FAILED").read_text()


def test_killed_run_keeps_the_earlier_store(tmp_path):
    scene = get_scene("shear_wave")
    # a tiny packing that comes to rest (the energy checks fail a run whose preparation does not)
    quick, material = scene.make_params({"duration": "0.002", "relax_time": "0.05", "compress_time": "0.01",
                                         "n_particles": "125", "modes": "1"})
    run_dem(scene, quick, material, tmp_path, progress=False)
    before = (tmp_path / "run.h5").read_bytes()
    params, material = scene.make_params({"duration": "0.5"})

    def kill_soon(proc):
        threading.Timer(1.0, proc.kill).start()

    with pytest.raises(DemRunError, match="killed by signal SIGKILL"):
        run_dem(scene, params, material, tmp_path, progress=False, on_start=kill_soon)
    assert (tmp_path / "run.h5").read_bytes() == before  # earlier result intact
    assert (tmp_path / "work.previous" / "screen.txt").exists()  # and its log
    assert not list(tmp_path.glob(".run.h5*"))
    status = json.loads((tmp_path / "status.json").read_text())
    assert status["state"] == "failed" and status["previous_store_intact"]
    assert (tmp_path / "FAILED").exists()


def test_two_ranks(tmp_path_factory):
    summary, params, material, out = run_small(tmp_path_factory, "inclined", dict(duration=0.01, settle_time=0.01),
                                               n_procs=2, name="np2")
    assert summary["n_procs"] == 2
    with RunStore(out / "run.h5") as rs:
        assert rs.attrs["n_procs"] == 2 and rs.n_frames == params.n_frames + 1
        sched = liggghts_schedule(out)
        assert sched["procs"] == 2  # "Loop time of ... on 2 procs", LIGGGHTS' own count
        grid = re.search(r"^\s*(\d+) by (\d+) by (\d+) MPI processor grid", sched["screen"], re.M)
        assert math.prod(int(v) for v in grid.groups()) == 2
        assert sched["atoms"] == rs.n_atoms


def test_forced_oversized_step_blows_up_cleanly(tmp_path, capsys):
    """--force lets a step 100x too large through; LIGGGHTS then loses atoms: one line, exit 1."""
    rc = cli.main(["dem", "inclined", "--set", "timestep=1e-3", "--force", "--no-progress", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("error: LIGGGHTS failed: ERROR: Lost atoms") and err.count("\n") == 1
    assert not (tmp_path / "run.h5").exists() and (tmp_path / "FAILED").exists()


def test_body_force_unjammed(tmp_path_factory):
    with pytest.raises(DemInputError, match="unjammed packings only"):
        get_scene("shear_wave").make_params({"driving": "body_force", "packing_fraction": "0.7", "modes": "1"})
    with pytest.raises(DemInputError, match="ringdown needs a jammed packing"):
        get_scene("shear_wave").make_params({"packing_fraction": "0.6"})
    summary, params, m, out = run_small(tmp_path_factory, "shear_wave",
                                        dict(driving="body_force", modes="1", body_amplitude=2.0, duration=0.01,
                                             relax_time=0.01, n_frames=2), name="body")
    assert params.packing_fraction == 0.5
    with RunStore(out / "run.h5") as rs:
        th = rs.thermo()
        # the force a_x = A cos(kz) drives the cos mode: its projection grows from 0 with A t at first
        assert th["mode1_cos"][0] == pytest.approx(0.0, abs=1e-3)
        assert th["mode1_cos"][-1] > 0
        assert "body force" in rs.attrs["scene_attrs"]["initial_mode"]
        # the body force is dumped (v_body_x) and closes every particle's force balance
        assert rs.attrs["applied_forces"]["balance"]["imbalance"] < 1e-9


def test_vibrating_bed_container_moves_as_prescribed(small_runs):
    _, params, material, out = small_runs("vibrating_bed")
    with RunStore(out / "run.h5") as rs:
        a = rs.attrs["scene_attrs"]
        assert a["gamma"] == params.gamma > 1
        # z_c = A sin(2π t/P) with A and P as LIGGGHTS' wiggle fix was given them, at the dump
        # times from LIGGGHTS' own schedule; and A = Γ g/(2π f)² from the case's parameters
        sched = liggghts_schedule(out)
        amp, period = (float(v) for v in re.search(
            r"^fix shake all move/mesh mesh box wiggle amplitude 0\.0 0\.0 (\S+) period (\S+)$",
            sched["input"], re.M).groups())
        assert amp == pytest.approx(params.gamma * 9.81 / (2 * np.pi * params.frequency) ** 2, rel=1e-6)
        assert period == pytest.approx(1 / params.frequency, rel=1e-12)
        t = np.arange(rs.n_frames) * sched["dump_every"] * sched["timestep_s"]
        disp = rs.h5["container/displacement"][()]
        np.testing.assert_allclose(disp, amp * np.sin(2 * np.pi * t / period), rtol=0, atol=1e-9 * amp)
        assert np.abs(disp).max() > 0.5 * amp
        # contacts with the mesh bottom lie at the container's (prescribed) height
        for k in range(rs.n_frames):
            w = rs.wall_contacts(k)
            bottom = np.abs(w["contact_point"][:, 0]) < 0.5 * params.width - 0.002 if len(w["id"]) else []
            if np.any(bottom):
                np.testing.assert_allclose(w["contact_point"][bottom, 2], disp[k], atol=1e-3 * a["amplitude"])
        # quasi-2D: one layer, sphere masses
        fr = rs.frame(-1)
        np.testing.assert_allclose(fr.mass, material.particles.density * np.pi * (2 * fr.radius) ** 3 / 6)
        assert np.all(np.abs(fr.position[:, 1]) < 0.55 * 2 * fr.radius.max())


def test_vibrating_bed_true_2d(tmp_path_factory):
    summary, params, material, out = run_small(tmp_path_factory, "vibrating_bed",
                                               dict(geometry="2d", duration=0.03, n_frames=3), name="bed2d")
    with RunStore(out / "run.h5") as rs:
        a = rs.attrs["scene_attrs"]
        assert a["vertical_axis"] == 1 and "sphere masses" in a["mass_convention"]
        fr = rs.frame(-1)
        np.testing.assert_allclose(fr.mass, material.particles.density * np.pi * (2 * fr.radius) ** 3 / 6)
        assert np.all(fr.position[:, 2] == 0.0) and np.all(fr.velocity[:, 2] == 0.0)
        wall = fr.types == 2
        # the frozen container follows a sin(w t) exactly (bottom row centred at y = -d/2)
        y_bottom = fr.position[wall, 1].min() + 0.5 * material.particles.diameter
        assert y_bottom == pytest.approx(rs.h5["container/displacement"][-1], abs=1e-12)
        assert "wall_contacts" not in rs.h5
