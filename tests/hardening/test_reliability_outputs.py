"""Nothing lost, nothing outside its directory — the refusals (no LIGGGHTS run needed).

Every refusal: exit 2, one line ``error: ...`` naming the key and what is allowed, and the directory
exactly as it was (``procs.snapshot``). Plus the output guard of ``dem_cases.atomic`` that every
writing command uses, and the directory lock with real processes.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from dem_cases.atomic import LOCK_FILE, directory_lock, guard_output, is_ours, remove_stale_partials
from dem_cases.errors import DemInputError
from dem_cases.runner import usable_cores
from tests.hardening.procs import snapshot

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "dem_cases" / "materials" / "paper.toml"


def dcw(args, cwd: Path, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "dem_cases.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def refused(proc, *words) -> str:
    """Assert exit 2 and exactly one ``error:`` line on stderr holding every one of ``words``."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# ---------------------------------------------------------------------------------- the output guard
def run_store(path: Path) -> Path:
    """A minimal file with a run store's signature (root attributes and the frames group)."""
    with h5py.File(path, "w") as h5:
        h5.attrs["format_version"] = 1
        h5.attrs["scene"] = "inclined"
        h5.create_group("frames")
    return path


@pytest.mark.parametrize("spelling", ["same", "dot", "dotdot", "symlink", "hardlink"])
def test_guard_refuses_an_output_that_is_the_input(tmp_path, spelling):
    (tmp_path / "sub").mkdir()
    inp = run_store(tmp_path / "s.h5")
    out = {"same": inp, "dot": tmp_path / "." / "s.h5", "dotdot": tmp_path / "sub" / ".." / "s.h5",
           "symlink": tmp_path / "link.h5", "hardlink": tmp_path / "hard.h5"}[spelling]
    if spelling == "symlink":
        out.symlink_to(inp)
    if spelling == "hardlink":
        os.link(inp, out)
    before = snapshot(tmp_path)
    with pytest.raises(DemInputError, match=r"is the input .*s\.h5 .*would destroy the input"):
        guard_output(out, [inp], kind="fields")
    assert snapshot(tmp_path) == before


def test_guard_replaces_only_its_own_kind(tmp_path):
    store = run_store(tmp_path / "a.run.h5")
    foreign = tmp_path / "notes.h5"
    foreign.write_text("my notes")
    assert is_ours(store, "run store") and not is_ours(store, "fields") and not is_ours(foreign, "run store")
    assert guard_output(store, [], kind="run store") == store.resolve()
    with pytest.raises(DemInputError, match=r"--out .*a\.run\.h5: is a run store file written by dcw, and a fields "
                                            r"file never replaces one of another kind"):
        guard_output(store, [], kind="fields")  # a DEM run is not replaced by a fields file
    with pytest.raises(DemInputError, match=r"notes\.h5: exists and is not a run store file written by dcw"):
        guard_output(foreign, [], kind="run store")
    link = tmp_path / "l.h5"
    link.symlink_to(store)
    assert guard_output(link, [], kind="run store") == store.resolve()  # the link's target is replaced, not the link
    with pytest.raises(DemInputError, match="is a directory"):
        guard_output(tmp_path, [], kind="json")
    assert foreign.read_text() == "my notes"
    table = tmp_path / "contacts.csv"
    table.write_text("# dcw contact table v1\n# n_particles = 2\n")
    assert guard_output(table, [], kind="contact table") == table.resolve()
    with pytest.raises(DemInputError, match="not a contact table file written by dcw"):
        guard_output(foreign, [], kind="contact table")


def test_stale_temporaries_of_dead_writers_only_are_removed(tmp_path):
    from dem_cases import atomic
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".run.h5.dcw@{dead.stdout.strip()}@{atomic._HOST}@abc.h5.partial"
    live = tmp_path / f".run.h5.dcw@{os.getpid()}@{atomic._HOST}@abc.h5.partial"
    users = tmp_path / ".mine.partial"  # not named by dcw: someone else's
    other_host = tmp_path / f".run.h5.dcw@{dead.stdout.strip()}@elsewhere-{atomic._HOST}@abc.partial"
    for p in (stale, live, users, other_host):
        p.write_text("x")
    assert remove_stale_partials(tmp_path) == [stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (live, users, other_host))


# ---------------------------------------------------------------------------------- dcw dem
def test_dem_refuses_a_directory_of_the_users(tmp_path):
    d = tmp_path / "D"
    (d / "work").mkdir(parents=True)
    (d / "work" / "t").write_text("x\n")
    before = snapshot(tmp_path)
    line = refused(dcw(["dem", "vibrating_bed", "--out", d, "--no-progress"], tmp_path),
                   f"--out {d}", "did not write", "holds work", "choose a new or empty directory")
    assert "nothing was changed" in line
    assert snapshot(tmp_path) == before and (d / "work" / "t").read_text() == "x\n"


def test_dem_refuses_a_foreign_run_h5_in_its_case_directory(tmp_path):
    d = tmp_path / "D"
    d.mkdir()
    (d / "status.json").write_text(json.dumps({"format": "dcw-dem-case 1", "state": "failed", "scene": "tube",
                                               "started_utc": "2026-01-01T00:00:00Z"}))
    (d / "run.h5").write_text("my data, not a store")
    before = snapshot(tmp_path)
    refused(dcw(["dem", "tube", "--out", d, "--no-progress"], tmp_path), "run.h5 exists and is not a run store")
    assert snapshot(tmp_path) == before


def test_dem_refuses_an_out_that_is_a_file(tmp_path):
    f = tmp_path / "F"
    f.write_text("keep")
    refused(dcw(["dem", "tube", "--out", f, "--no-progress"], tmp_path), f"--out {f}", "not a directory")
    assert f.read_text() == "keep"


def test_dem_ranks_bounded_by_the_cores(tmp_path):
    cores = usable_cores()
    out = tmp_path / "D"
    refused(dcw(["dem", "tube", "--np", cores + 1, "--out", out, "--no-progress"], tmp_path),
            f"--np = {cores + 1}", f"the {cores} cores", "--allow-oversubscribe")
    refused(dcw(["dem", "tube", "--np", 1000000, "--allow-oversubscribe", "--out", out, "--no-progress"], tmp_path),
            "--np = 1000000", f"above 4 ranks per core ({4 * cores} on {cores} cores)")
    refused(dcw(["dem", "tube", "--np", 0, "--out", out], tmp_path), "--np = 0", "positive integer")
    assert list(tmp_path.iterdir()) == []  # nothing created


def test_mpirun_oversubscribes_only_beyond_the_cores():
    from dem_cases.runner import check_ranks, liggghts_command
    cores = usable_cores()
    if not (__import__("shutil").which("mpirun") and __import__("shutil").which("liggghts")):
        pytest.skip("mpirun or liggghts not installed")
    assert "--oversubscribe" not in liggghts_command("in", cores)
    assert check_ranks(cores + 1, allow_oversubscribe=True) == cores + 1
    cmd = liggghts_command("in", cores + 1)
    assert "--oversubscribe" in cmd and cmd[cmd.index("-np") + 1] == str(cores + 1)


# ---------------------------------------------------------------------------------- campaign files
CASE = '[[case]]\nscene = "tube"\nsize = "small"\n'


def campaign_refused(tmp_path, text: str, *words, args=()) -> str:
    (tmp_path / "c.toml").write_text(text)
    (tmp_path / "keep.txt").write_text("the user's file\n")
    before = snapshot(tmp_path)
    line = refused(dcw(["campaign", "c.toml", *args], tmp_path), *words)
    assert snapshot(tmp_path) == before
    return line


@pytest.mark.parametrize("text, words", [
    ('[campaign]\nname = ".."\n' + CASE, ["campaign.name = '..'", "letters, digits"]),
    ('[campaign]\nname = "."\n' + CASE, ["campaign.name = '.'"]),
    ('[campaign]\nname = "a/b"\n' + CASE, ["campaign.name = 'a/b'"]),
    ('[campaign]\noutput = ""\n' + CASE, ["campaign.output = ''", "non-empty directory path"]),
    ('[campaign]\noutput = "  "\n' + CASE, ["campaign.output = ' '", "non-empty directory path"]),  # (spaces shown as one)
    ('[campaign]\noutput = 5\n' + CASE, ["campaign.output = 5", "must be a directory path (a string)"]),
    ('[campaign]\noutput = ["a"]\n' + CASE, ["campaign.output = ['a']", "must be a directory path (a string)"]),
    ('[campaign]\noutput = "."\n' + CASE, ["campaign.output = '", "not a campaign output", "keep.txt"]),
    ('[campaign]\nscheduler = 5\n' + CASE, ["campaign.scheduler = 5", "address"]),
    ('[campaign]\nallow_oversubscribe = "yes"\n' + CASE, ["campaign.allow_oversubscribe = 'yes'", "true or false"]),
    ('[campaign]\nmax_cases = 0\n' + CASE, ["campaign.max_cases = 0", "positive integer"]),
    (CASE + '[case.sweep]\nduration = [2, 2.0]\n', ["case[0].sweep.duration = [2, 2.0]", "2 and 2.0 are the same value"]),
    (CASE.replace('"small"', '["small", "small"]'), ["case[0].size", "'small' and 'small' are the same value"]),
    (CASE + 'seeds = [1, 1.0]\n', ["case[0].seeds = [1, 1.0]", "same value"]),
    (CASE + 'material = ""\n', ["case[0].material = ''", "a name or a path"]),
])
def test_bad_campaign_heads_are_refused_and_change_nothing(tmp_path, text, words):
    campaign_refused(tmp_path, text, *words)


def test_equal_numbers_across_case_tables_are_one_case(tmp_path):
    text = CASE + '[case.params]\nduration = 2\n' + CASE + '[case.params]\nduration = 2.0\n'
    campaign_refused(tmp_path, text, "duplicate case tube[paper,small,seed=1,duration=2", "remove one")


def test_a_sweep_above_the_limit_but_within_the_ceiling_says_how_to_raise_it(tmp_path):
    text = CASE + "[case.sweep]\n" + f"n_frames = {list(range(1, 51))}\n" + f"duration = {[i / 2000 for i in range(1, 41)]}\n"
    campaign_refused(tmp_path, text, "expands to 2,000 cases", "above the limit of 1,000",
                     "raise the limit with campaign.max_cases or --max-cases")


def test_a_million_case_sweep_is_refused_at_once_with_the_count(tmp_path):
    text = CASE + "[case.sweep]\n" + f"n_frames = {list(range(1, 1001))}\n" + f"duration = {[i / 2000 for i in range(1, 1001)]}\n"
    t0 = time.perf_counter()
    # beyond what one campaign holds at all: raising the limit would not help, splitting does
    line = campaign_refused(tmp_path, text, "expands to 1,000,000 cases", "above the limit of 1,000",
                            "split it (one campaign holds at most 100,000)")
    assert "days" in line  # the estimate of the run time (1e6 x 3 s = 34.7 days at least)
    assert time.perf_counter() - t0 < 60  # refused before anything is expanded (a generous bound, not a benchmark)


def test_the_case_limit_can_be_raised(tmp_path):
    text = CASE + "[case.sweep]\nduration = [0.01, 0.02, 0.03]\n"
    campaign_refused(tmp_path, text, "expands to 3 cases", "above the limit of 2", args=("--max-cases", "2"))
    proc = dcw(["campaign", "c.toml", "--max-cases", "3", "--check"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.splitlines()) == 3
    proc = dcw(["campaign", "c.toml", "--check"], tmp_path)  # the default limit (1000) holds 3
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("args, words", [
    (("--max-cases", "0"), ["--max-cases 0", "positive integer"]),
    (("--output", ""), ["--output ''", "non-empty directory path"]),
])
def test_bad_campaign_options_are_refused(tmp_path, args, words):
    campaign_refused(tmp_path, CASE, *words, args=args)


@pytest.mark.slow  # the connection times out after 30 s
def test_unreachable_scheduler_is_refused_before_anything_is_written(tmp_path):
    pytest.importorskip("distributed")
    campaign_refused(tmp_path, '[campaign]\noutput = "out"\n' + CASE,
                     "campaign.scheduler = 'tcp://127.0.0.1:9'", "cannot connect to the Dask scheduler",
                     args=("--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"))


def test_campaign_np_bounded_by_the_cores(tmp_path):
    cores = usable_cores()
    text = f"[campaign]\nnp = {cores + 1}\n" + CASE
    campaign_refused(tmp_path, text, f"np of tube[paper,small,seed=1] = {cores + 1}", f"the {cores} cores",
                     "--allow-oversubscribe")
    proc = dcw(["campaign", "c.toml", "--check", "--allow-oversubscribe"], tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_campaign_paths_are_relative_to_the_campaign_file(tmp_path):
    sub = tmp_path / "project"
    sub.mkdir()
    (sub / "mine.toml").write_text(PAPER.read_text())
    (sub / "c.toml").write_text('[campaign]\noutput = "out"\n' + CASE + 'material = "mine.toml"\n')
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    proc = dcw(["campaign", sub / "c.toml", "--check", "--json"], elsewhere)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert len(rows) == 1 and rows[0]["label"] == "tube[mine,small,seed=1]"
    assert Path(rows[0]["dir"]).parent.parent == sub / "out"
    from dem_cases.campaign import load_campaign
    spec = load_campaign(sub / "c.toml").cases[0]
    assert spec.material == str(sub / "mine.toml")
    assert list(elsewhere.iterdir()) == []  # nothing written where the command ran


def test_campaign_refuses_a_foreign_output_directory(tmp_path):
    out = tmp_path / "data"
    out.mkdir()
    (out / "results.csv").write_text("1,2\n")
    campaign_refused(tmp_path, f'[campaign]\noutput = "{out}"\n' + CASE, "not a campaign output", "results.csv",
                     "nothing was changed")


def test_report_refuses_a_foreign_campaign_json(tmp_path):
    (tmp_path / "campaign.json").write_text(json.dumps({"mine": True}))
    before = snapshot(tmp_path)
    refused(dcw(["report", tmp_path], tmp_path), "campaign.json is not one written by dcw campaign")
    assert snapshot(tmp_path) == before


# ---------------------------------------------------------------------------------- the lock
HOLD = """
import sys, time
from dem_cases.atomic import directory_lock
with directory_lock(sys.argv[1], "campaign", key="campaign.output"):
    print("held", flush=True)
    time.sleep(120)
"""


def test_lock_refuses_a_second_process_and_is_taken_over_after_a_kill(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert holder.stdout.readline().strip() == "held"
        second = subprocess.run([sys.executable, "-c", HOLD, str(tmp_path)], capture_output=True, text=True, env=env,
                                timeout=60)
        assert second.returncode == 1 and "DemInputError" in second.stderr
        msg = second.stderr.strip().splitlines()[-1]
        info = json.loads((tmp_path / LOCK_FILE).read_text())
        assert info["pid"] == holder.pid
        assert f"in use by another campaign (pid {holder.pid} on host {info['host']}, started {info['started_utc']})" in msg
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    with directory_lock(tmp_path, "campaign") as path:  # the dead holder's lock is taken over
        assert json.loads(path.read_text())["pid"] == os.getpid()


@pytest.mark.parametrize("file_name, name", [("my campaign.toml", "my_campaign"), ("...toml", "campaign"),
                                             ("..x.toml", "x")])
def test_a_name_taken_from_the_file_name_is_made_safe(tmp_path, file_name, name):
    (tmp_path / file_name).write_text(CASE)
    proc = dcw(["campaign", file_name, "--check", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads(proc.stdout)
    assert Path(row["dir"]).parent.parent == Path("runs") / name  # never runs/.. (the working directory)
    assert sorted(p.name for p in tmp_path.iterdir()) == [file_name]


@pytest.mark.parametrize("n_procs, load, cores, yields", [(1, 9.0, 2, False), (2, 0.3, 2, False), (2, 0.6, 2, True),
                                                           (2, 5.0, 2, True), (2, 1.4, 4, False), (4, 1.6, 4, True)])
def test_ranks_yield_when_the_cores_are_busy(monkeypatch, n_procs, load, cores, yields):
    from dem_cases.runner import YIELD_VARIABLE, mpi_environment
    monkeypatch.delenv(YIELD_VARIABLE, raising=False)
    env = mpi_environment(n_procs, load=load, cores=cores)
    assert (env.get(YIELD_VARIABLE) == "1") is yields
    monkeypatch.setenv(YIELD_VARIABLE, "0")  # the user's choice stands
    assert mpi_environment(n_procs, load=load, cores=cores)[YIELD_VARIABLE] == "0"


def test_busy_cores_sees_a_process_spinning_now():
    from dem_cases.runner import busy_cores
    spin = subprocess.Popen([sys.executable, "-c", "import time\nt = time.time()\nwhile time.time() - t < 3: pass"])
    try:
        time.sleep(0.3)
        assert busy_cores() >= 1.0
    finally:
        spin.wait(timeout=30)
