"""Prepared states shared between cases (dem_cases.prepared_states), with real LIGGGHTS runs.

The claims: the production from the preparation's restart file is the production a single
LIGGGHTS process would run after preparing (bit for bit, every scene); a case that reuses a
preparation writes the same store as the one that prepared it; only cases with the same
preparation inputs share one; an interrupted or damaged preparation is never used.
"""
from __future__ import annotations

import json
from pathlib import Path
import threading

import h5py
import numpy as np
import pytest

from dem_cases.errors import DemInputError, DemRunError
from dem_cases.prepared_states import STATE, PreparedStates, files_read, preparation_key, significant_lines
from dem_cases.runner import liggghts_executable, run_dem, run_liggghts
from dem_cases.scenes import get_scene
from tests.dem_cases.conftest import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts]

#: Short preparations and productions per scene (a few seconds of LIGGGHTS each).
QUICK = {
    # a tiny packing relaxed long enough to come to rest (the energy checks fail one that does not)
    "shear_wave": dict(n_particles="125", compress_time="0.01", relax_time="0.05", duration="0.003", n_frames="3"),
    "inclined": dict(settle_time="0.01", duration="0.004", n_frames="3", material="chute"),
    "tube": dict(settle_time="0.005", duration="0.004", n_frames="3"),
    "vibrating_bed": dict(settle_time="0.01", duration="0.004", n_frames="3"),
}


def _atom_frames(path):
    text = path.read_text()
    assert text.count("ITEM: TIMESTEP") >= 3
    return text


@pytest.mark.parametrize("name", sorted(QUICK))
def test_production_from_the_restart_is_the_single_process_run(name, tmp_path):
    """One process preparing and producing against a preparation process and a production
    process reading its restart file: the same atom dumps, byte for byte (positions, velocities
    to 17 digits), also for the frictional chute material whose tangential springs the restart
    file must carry."""
    scene = get_scene(name)
    params, material = scene.make_params(dict(QUICK[name]), "small")
    single, split = tmp_path / "single", tmp_path / "split"
    for d in (single, split):
        d.mkdir()
        prepared = scene.prepare(params, material, d)
    prep_text = scene.render(prepared, "prepare")
    prod_text = scene.render(prepared, "produce")
    assert "read_restart" in prod_text and "read_data" not in prod_text and "write_restart" in prep_text
    # the one-process input: the preparation, then the production's commands in the same process
    (single / "in.single").write_text(prep_text + prod_text[prod_text.index("# --- production"):])
    run_liggghts(single, "in.single", total_steps=prepared.total_steps, progress=False)
    (split / "in.prepare").write_text(prep_text)
    (split / "in.liggghts").write_text(prod_text)
    run_liggghts(split, "in.prepare", total_steps=prepared.total_steps - prepared.production_steps, progress=False)
    run_liggghts(split, "in.liggghts", total_steps=prepared.production_steps, progress=False)
    assert _atom_frames(split / "traj.dump") == _atom_frames(single / "traj.dump")


def _frames(store):
    with h5py.File(store) as h:
        return {k: h["frames"][k][()] for k in h["frames"] if isinstance(h["frames"][k], h5py.Dataset)}


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    """Three shear-wave cases through one root: transverse (prepares), longitudinal (reuses), and
    transverse again in a new case directory (reuses)."""
    base = tmp_path_factory.mktemp("shared")
    scene = get_scene("shear_wave")
    runs = {}
    for label, pol in (("first", "transverse"), ("other_polarization", "longitudinal"), ("again", "transverse")):
        params, material = scene.make_params(dict(QUICK["shear_wave"], polarization=pol), "small")
        runs[label] = run_dem(scene, params, material, base / label, progress=False, prepared_root=base / "prepared")
    return base, runs


def test_the_first_case_prepares_the_others_reuse(shared):
    base, runs = shared
    assert [runs[k]["preparation"]["reused"] for k in ("first", "other_polarization", "again")] == [False, True, True]
    keys = {r["preparation"]["key"] for r in runs.values()}
    assert len(keys) == 1  # the polarization acts after the preparation: not in the key
    entries = [p for p in (base / "prepared").iterdir() if p.is_dir()]
    assert len(entries) == 1 and json.loads((entries[0] / STATE).read_text())["key"] in keys
    # a reusing case spent only its production in LIGGGHTS; the preparing one both stages
    first, again = runs["first"], runs["again"]
    assert first["wall_time_s"] == pytest.approx(first["production_wall_time_s"] + first["preparation"]["wall_time_s"])
    assert again["wall_time_s"] == pytest.approx(again["production_wall_time_s"])
    # its preparation input is written (the key is computed from it) but was not run
    assert (base / "again" / "work" / "in.prepare").is_file() and not (base / "again" / "work" / "log.prepare").exists()


def test_a_reusing_case_writes_the_store_of_the_preparing_one(shared):
    base, runs = shared
    a, b = _frames(base / "first" / "run.h5"), _frames(base / "again" / "run.h5")
    assert set(a) == {"image", "position", "step", "time", "velocity"} == set(b)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    with h5py.File(base / "again" / "run.h5") as h, h5py.File(base / "first" / "run.h5") as g:
        assert h.attrs["preparation_final_ke_J"] == g.attrs["preparation_final_ke_J"]
        assert json.loads(h.attrs["preparation"])["reused"] is True


def test_other_preparation_inputs_get_their_own_state(shared, tmp_path):
    """Seed, packing fraction, damping and ranks change the preparation: a new key each."""
    base, runs = shared
    scene = get_scene("shear_wave")
    params, material = scene.make_params(dict(QUICK["shear_wave"]), "small")
    prepared = scene.prepare(params, material, tmp_path)
    text = scene.render(prepared, "prepare")
    exe = liggghts_executable()
    key = preparation_key(text, tmp_path, 1, exe)
    assert key == runs["first"]["preparation"]["key"]
    assert preparation_key(text, tmp_path, 2, exe) != key
    for change in (dict(seed="2"), dict(packing_fraction="0.7")):
        d = tmp_path / next(iter(change))
        d.mkdir()
        p2, m2 = scene.make_params(dict(QUICK["shear_wave"], **change), "small")
        prep2 = scene.prepare(p2, m2, d)
        assert preparation_key(scene.render(prep2, "prepare"), d, 1, exe) != key
    damped = text.replace("gamman peratomtypepair 1 5000.0", "gamman peratomtypepair 1 2500.0")
    assert damped != text and preparation_key(damped, tmp_path, 1, exe) != key
    # comments do not count, the data file's bytes do
    assert preparation_key("# a comment\n" + text, tmp_path, 1, exe) == key
    assert files_read(text) == ["particles.data"]
    (tmp_path / "particles.data").write_text((tmp_path / "particles.data").read_text() + "\n")
    assert preparation_key(text, tmp_path, 1, exe) != key
    assert significant_lines("a # b\n\n  # c\nd") == "a\nd"


def test_an_interrupted_preparation_is_never_used(tmp_path):
    scene = get_scene("shear_wave")
    params, material = scene.make_params(dict(QUICK["shear_wave"], relax_time="0.5"), "small")
    root = tmp_path / "prepared"

    def kill_soon(proc):
        threading.Timer(1.0, proc.kill).start()

    with pytest.raises(DemRunError, match="killed by signal SIGKILL"):
        run_dem(scene, params, material, tmp_path / "killed", progress=False, prepared_root=root, on_start=kill_soon)
    assert not list(root.glob(f"*/{STATE}")) and not list(root.glob("*/prepared.restart"))
    params, material = scene.make_params(dict(QUICK["shear_wave"]), "small")
    summary = run_dem(scene, params, material, tmp_path / "next", progress=False, prepared_root=root)
    assert summary["preparation"]["reused"] is False


def test_a_damaged_state_is_prepared_again(shared, tmp_path, capsys):
    base, runs = shared
    root = tmp_path / "prepared"
    scene = get_scene("shear_wave")
    params, material = scene.make_params(dict(QUICK["shear_wave"]), "small")
    run_dem(scene, params, material, tmp_path / "a", progress=False, prepared_root=root)
    entry = next(p for p in root.iterdir() if p.is_dir())
    restart = entry / "prepared.restart"
    good = restart.read_bytes()
    restart.write_bytes(good[: len(good) // 2])  # truncated
    states = PreparedStates(root)
    key = runs["first"]["preparation"]["key"]
    state, why = states.lookup("shear_wave", key)
    assert state is None and "does not match its recorded checksum (damaged)" in why
    summary = run_dem(scene, params, material, tmp_path / "b", progress=True, prepared_root=root)
    assert summary["preparation"]["reused"] is False
    assert "damaged): prepared again" in capsys.readouterr().err
    assert states.lookup("shear_wave", key)[0] is not None and restart.read_bytes() == good
    assert np.array_equal(_frames(tmp_path / "b" / "run.h5")["position"], _frames(base / "first" / "run.h5")["position"])


def test_two_cases_at_once_prepare_once(tmp_path):
    """The second case waits for the first's preparation instead of running it again."""
    scene = get_scene("shear_wave")
    root = tmp_path / "prepared"
    out, errors = {}, {}

    def case(pol):
        params, material = scene.make_params(dict(QUICK["shear_wave"], polarization=pol), "small")
        try:
            out[pol] = run_dem(scene, params, material, tmp_path / pol, progress=False, prepared_root=root)
        except Exception as exc:  # a thread's exception is otherwise only a warning: say which and why
            errors[pol] = f"{type(exc).__name__}: {exc}"

    threads = [threading.Thread(target=case, args=(p,)) for p in ("transverse", "longitudinal")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert sorted(r["preparation"]["reused"] for r in out.values()) == [False, True]


def test_a_foreign_directory_is_not_a_prepared_root(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    scene = get_scene("shear_wave")
    params, material = scene.make_params(dict(QUICK["shear_wave"]), "small")
    with pytest.raises(DemInputError, match=r"^--prepared .*: an existing directory that holds no prepared states"):
        run_dem(scene, params, material, tmp_path / "case", progress=False, prepared_root=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


#: A different value for every parameter a scene declares to act after the preparation.
AFTER = {
    "shear_wave": dict(polarization="longitudinal", modes="1", amplitude="0.01", body_amplitude="2.0"),
    "inclined": dict(theta_deg="20.0"),
    "tube": {},  # the wall's kind and facets set the preparation's inscribed cylinder
    "vibrating_bed": {},  # the amplitude sets the container's and the lid's heights
}


@pytest.mark.parametrize("name", sorted(AFTER))
def test_parameters_declared_after_the_preparation_leave_its_key(name, tmp_path):
    """``Scene.after_preparation`` (the campaigns' scheduling hint) against the real key: changing
    any of those parameters leaves the preparation input and files, hence the key, as they were."""
    scene = get_scene(name)
    exe = liggghts_executable()
    assert set(AFTER[name]) | {"duration", "n_frames"} == set(scene.after_preparation)

    def key(changes, sub):
        d = tmp_path / sub
        d.mkdir()
        params, material = scene.make_params({**QUICK[name], **changes}, "small")
        return preparation_key(scene.render(scene.prepare(params, material, d), "prepare"), d, 1, exe)

    base = key({}, "base")
    for k, v in {**AFTER[name], "duration": "0.006", "n_frames": "5"}.items():
        assert key({k: v}, k) == base, k
    assert key({"seed": "5"}, "seed") != base


DAMPING = Path(__file__).resolve().parents[2] / "dem_cases" / "materials" / "damping"


def test_a_damping_sweep_of_shear_waves_shares_one_preparation(tmp_path):
    """The shear wave prepares with fixed dashpots (its packing does not depend on them): the
    damping sweep's materials give the paper material's key and the same scheduling group, while
    their productions keep their own dashpots; the inclined plane's preparation keeps the damping."""
    from dem_cases.campaign import CaseSpec
    from dem_cases.campaign_runner import preparation_group
    exe = liggghts_executable()

    def key(name, material, sub):
        scene = get_scene(name)
        d = tmp_path / sub
        d.mkdir()
        params, mat = scene.make_params({**QUICK[name], "material": material}, "small")
        prepared = scene.prepare(params, mat, d)
        return preparation_key(scene.render(prepared, "prepare"), d, 1, exe), scene.render(prepared, "produce")

    base, base_production = key("shear_wave", "paper", "paper")
    for m in ("gamman_1250", "gamman_20000", "gammat_250", "gammat_4000"):
        k, production = key("shear_wave", str(DAMPING / f"{m}.toml"), m)
        assert k == base, m
        value = m.split("_")[1] + ".0"
        assert f" {value}" in production and f" {value}" not in base_production, m
        assert preparation_group(CaseSpec("shear_wave", str(DAMPING / f"{m}.toml"), "small", 1)) == \
            preparation_group(CaseSpec("shear_wave", "paper", "small", 1))
    assert key("inclined", str(DAMPING / "gamman_1250.toml"), "inc_1250")[0] != key("inclined", "paper", "inc")[0]


def test_a_stronger_dashpot_rings_down_faster_from_the_shared_packing(shared, tmp_path):
    """A gamman = 20000 1/s case reuses the paper material's prepared packing (bit for bit the same
    positions at the production's start) and rings down with its own dashpots: its mode energy
    falls faster than the paper material's, in the same packing."""
    base, runs = shared
    scene = get_scene("shear_wave")
    params, material = scene.make_params(dict(QUICK["shear_wave"], material=str(DAMPING / "gamman_20000.toml")), "small")
    strong = run_dem(scene, params, material, tmp_path / "strong", progress=False, prepared_root=base / "prepared")
    assert strong["preparation"]["reused"] and strong["preparation"]["key"] == runs["first"]["preparation"]["key"]
    with h5py.File(base / "first" / "run.h5") as a, h5py.File(tmp_path / "strong" / "run.h5") as b:
        np.testing.assert_array_equal(a["frames/position"][0], b["frames/position"][0])
        assert json.loads(b.attrs["material"])["contact"]["gamman"] == 20000.0
        kept = [float(h["thermo/ke"][-1] / h["thermo/ke"][0]) for h in (a, b)]
    assert kept[1] < 0.75 * kept[0]  # measured: 0.65 against 1.20 (kinetic energy, which the mode trades with elastic)


def test_campaign_order_keeps_a_group_apart():
    from dem_cases.campaign import CaseSpec
    from dem_cases.campaign_runner import interleave_groups, next_case, preparation_group
    specs = [CaseSpec("shear_wave", "paper", "small", seed, {"polarization": pol})
             for seed in (1, 2) for pol in ("transverse", "longitudinal")]
    todo = [(s, s.label(), None) for s in specs]
    assert preparation_group(specs[0]) == preparation_group(specs[1]) != preparation_group(specs[2])
    order = [s.label() for s, _, _ in interleave_groups(todo)]
    assert [order.index(s.label()) for s in specs] == [0, 2, 1, 3]  # seed 1, seed 2, then their partners
    # with seed 1's transverse running, the next case is seed 2's, not seed 1's longitudinal
    assert next_case(todo[1:], [preparation_group(specs[0])]) == 1
    assert next_case(todo[1:2], [preparation_group(specs[0])]) == 0  # nothing else: it waits


# ------------------------------------------------------------------------------------ continuation
@pytest.fixture(scope="module")
def continued(tmp_path_factory):
    """A small incline (paper material, 14 deg) run for 0.45 s in one go, for 0.3 s (steady by then),
    and a continuation of the latter for 0.15 s: the continuation is the last third of the long run."""
    base = tmp_path_factory.mktemp("continued")
    scene = get_scene("inclined")
    runs = {}
    for label, extra, start in (("long", dict(duration="0.45", n_frames="9"), None),
                                ("first", dict(duration="0.3", n_frames="6"), None),
                                ("second", dict(duration="0.15", n_frames="3"), "first")):
        params, material = scene.make_params(dict(theta_deg="14", **extra), "small")
        runs[label] = run_dem(scene, params, material, base / label, progress=False,
                              continue_from=None if start is None else base / start)
    return base, runs


def test_a_continuation_is_the_rest_of_one_long_run(continued):
    """The continued run starts, bit for bit, where the run it continues ended, and its frames are
    the long run's last ones to round-off: LIGGGHTS rebuilds its neighbour lists at the restart,
    which reorders the force sums (measured: 2.3e-12 m = 1.1e-9 d after 46 731 steps)."""
    base, runs = continued
    long, first, second = (_frames(base / k / "run.h5") for k in ("long", "first", "second"))
    d = 0.002
    for k in ("position", "velocity", "image"):
        assert np.array_equal(second[k][0], first[k][-1]) and np.array_equal(second[k][0], long[k][6]), k
    assert np.array_equal(second["image"], long["image"][6:])
    assert np.abs(second["position"] - long["position"][6:]).max() < 1e-8 * d
    assert np.abs(second["velocity"] - long["velocity"][6:]).max() < 1e-6 * np.abs(long["velocity"]).max()
    prep = runs["second"]["preparation"]
    assert prep["continued_from"] == str(base / "first") and prep["continued_from_params"]["theta_deg"] == 14.0
    assert prep["key"] == runs["first"]["preparation"]["key"] and prep["reused"] is True


def test_continuation_refused_unless_sound(continued, tmp_path):
    base, runs = continued
    scene = get_scene("inclined")
    params, material = scene.make_params(dict(theta_deg="16", seed="2", duration="0.01"), "small")
    with pytest.raises(DemInputError, match=r"^--continue-from .*first: prepared differently from this case"):
        run_dem(scene, params, material, tmp_path / "a", progress=False, continue_from=base / "first")
    with pytest.raises(DemInputError, match=r"^--continue-from .*: not a case directory of dcw dem"):
        run_dem(scene, params, material, tmp_path / "b", progress=False, continue_from=tmp_path)
    tube = get_scene("tube")
    tp, tm = tube.make_params({}, "small")
    with pytest.raises(DemInputError, match=r"^--continue-from: scene tube cannot continue another run"):
        run_dem(tube, tp, tm, tmp_path / "c", progress=False, continue_from=base / "first")
    # a run whose flow is not steady is no state to continue from
    status = json.loads((base / "first" / "status.json").read_text())
    status["steady_state"] = "accelerating"
    (tmp_path / "unsteady").mkdir()
    (tmp_path / "unsteady" / "status.json").write_text(json.dumps(status))
    import shutil
    shutil.copy(base / "first" / "run.h5", tmp_path / "unsteady" / "run.h5")
    with pytest.raises(DemInputError, match=r"its flow is 'accelerating', not steady"):
        run_dem(scene, params, material, tmp_path / "d", progress=False, continue_from=tmp_path / "unsteady")
