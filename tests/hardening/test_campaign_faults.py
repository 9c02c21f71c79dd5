"""Campaigns under faults and load (real LIGGGHTS): SIGINT/SIGKILL at seeded random points and resume,
determinism of stores and summaries, many tiny cases on the local pool and on Dask, orphans, memory.

``make test`` runs 3 kill points and a 10-case load; ``make test-all`` adds 30 kill points and a 50-case
load on each executor (``slow``)."""
from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem_cases.campaign import code_version
from reports.page import NONDETERMINISTIC_KEYS, comparable
from tests.dem_cases.test_campaign_run import same
from tests.hardening import procs

pytestmark = [pytest.mark.liggghts,
              pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")]
ROOT = Path(__file__).resolve().parents[2]

CAMPAIGN = """
[campaign]
name = "{name}"
output = "{out}"
np = 1

[[case]]
scene = [{scenes}]
material = "paper"
size = "small"
seeds = [{seeds}]
"""


def write_campaign(tmp: Path, name: str, scenes=("tube", "inclined"), seeds=(1,)) -> tuple[Path, Path]:
    out = tmp / name
    path = tmp / f"{name}.toml"
    path.write_text(CAMPAIGN.format(name=name, out=out, scenes=", ".join(f'"{s}"' for s in scenes),
                                    seeds=", ".join(map(str, seeds))))
    return path, out


def dcw_campaign(path: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dem_cases.cli", "campaign", str(path)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


def report(out: Path) -> dict:
    return json.loads((out / "report" / "summary.json").read_text())


def parse_json(stdout: str) -> dict:
    return json.loads(stdout[stdout.index("{"):])


def leftovers(path: Path) -> list[int]:
    """Processes (campaign, pool workers) still running the campaign file ``path``."""
    found = []
    for pid in procs.pids():
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if str(path).encode() in cmd and pid != os.getpid():
            found.append(pid)
    return found


class Reference:
    """The uninterrupted two-case campaign, run as the user runs it; its wall time bounds the kill points.

    Case keys hash the code: other engineers editing the tree change them, so the reference is rerun
    whenever ``code_version()`` changed since it was made."""

    def __init__(self, tmp: Path):
        self.tmp, self.code, self.out, self.wall = tmp, None, None, None

    def current(self) -> tuple[Path, float]:
        code = code_version()
        if code != self.code:
            sub = self.tmp / code
            sub.mkdir(exist_ok=True)
            path, out = write_campaign(sub, "ref")
            t0 = time.perf_counter()
            proc = dcw_campaign(path)
            _, err = proc.communicate(timeout=600)
            assert proc.returncode == 0, err
            self.code, self.out, self.wall = code, out, time.perf_counter() - t0
        return self.out, self.wall


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return Reference(tmp_path_factory.mktemp("ref"))


# ---------------------------------------------------------------------------------- determinism
def h5_contents(path: Path) -> dict:
    """name -> array (datasets) or decoded attribute dicts, NONDETERMINISTIC_KEYS removed."""
    out = {}

    def attrs(obj):
        d = {}
        for k, v in obj.attrs.items():
            if k in NONDETERMINISTIC_KEYS:
                continue
            if isinstance(v, bytes):
                v = v.decode()
            if isinstance(v, str):
                try:
                    v = json.loads(v)
                except ValueError:
                    pass
            d[k] = comparable(v.tolist() if isinstance(v, np.ndarray) else v)
        return d

    with h5py.File(path, "r") as h5:
        out["/"] = attrs(h5)

        def visit(name, obj):
            if name.rsplit("/", 1)[-1] in NONDETERMINISTIC_KEYS:  # e.g. thermo/cpu: a timing
                return
            out[name + "@attrs"] = attrs(obj)
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
        h5.visititems(visit)
    return out


def compare_stores(a: Path, b: Path) -> int:
    """Assert every .h5 under output directory ``a`` equals its twin under ``b``, bit for bit; return count."""
    files = sorted(p.relative_to(a) for p in a.rglob("*.h5"))
    assert files == sorted(p.relative_to(b) for p in b.rglob("*.h5"))
    for rel in files:
        ca, cb = h5_contents(a / rel), h5_contents(b / rel)
        assert set(ca) == set(cb), rel
        for k in ca:
            if isinstance(ca[k], np.ndarray):
                x, y = ca[k], cb[k]
                assert x.dtype == y.dtype and x.shape == y.shape, f"{rel}:{k}"
                if x.dtype.kind == "f":
                    assert np.array_equal(x, y, equal_nan=True), f"{rel}:{k} differs"
                else:
                    assert np.array_equal(x, y), f"{rel}:{k} differs"
            else:
                same(ca[k], cb[k], f"{rel}:{k}", rtol=0)
    return len(files)


def relative_json(path: Path, root: Path):
    """A JSON file with its output directory ``root`` written as ``<out>`` (the run's location is no result)."""
    return json.loads(path.read_text().replace(str(root), "<out>"))


def test_same_seeds_give_identical_stores_and_summaries(reference, tmp_path):
    ref_out, _ = reference.current()
    path, out = write_campaign(tmp_path, "ref")  # same name and cases -> same keys and directories
    proc = dcw_campaign(path)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    same(comparable(relative_json(out / "report" / "summary.json", out)),
         comparable(relative_json(ref_out / "report" / "summary.json", ref_out)), rtol=0)
    records = sorted(p.relative_to(ref_out) for p in ref_out.rglob("record.json"))
    assert len(records) == 2
    for rel in records:
        same(comparable(relative_json(ref_out / rel, ref_out)), comparable(relative_json(out / rel, out)), rtol=0)
    assert compare_stores(ref_out, out) >= 2  # every .h5 of the campaign (DEM stores, CG fields, solutions)


# ---------------------------------------------------------------------------------- kill points
MODES = ("SIGINT to the group", "SIGKILL to the group", "SIGKILL to the campaign only")


def kill_and_resume(reference, tmp: Path, n: int, rng: random.Random) -> dict:
    ref_out, ref_wall = reference.current()
    code = code_version()
    path, out = write_campaign(tmp, "ref")
    mode = MODES[n % len(MODES)]
    delay = rng.uniform(0.5, 0.9 * ref_wall)
    proc = dcw_campaign(path)
    time.sleep(delay)
    killed = proc.poll() is None
    states_at_kill = sorted(json.loads(p.read_text()).get("state", "?") for p in out.glob("cases/*/status.json")
                            if p.stat().st_size)
    if killed:
        if mode.startswith("SIGINT"):
            os.killpg(proc.pid, signal.SIGINT)
        elif mode.endswith("group"):
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            os.kill(proc.pid, signal.SIGKILL)
    try:
        proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:  # pragma: no cover - a hang after SIGINT is a failure
        os.killpg(proc.pid, signal.SIGKILL)
        raise AssertionError(f"campaign did not exit within 60 s of {mode}")
    if killed and mode.startswith("SIGINT"):
        assert proc.returncode in (130, -signal.SIGINT, 0, 1), proc.returncode
    assert procs.wait_no_liggghts(out) == [], f"orphaned LIGGGHTS after {mode}"
    deadline = time.time() + 10
    while leftovers(path) and time.time() < deadline:
        time.sleep(0.1)
    assert leftovers(path) == [], f"orphaned campaign workers after {mode}"
    done = {p.parent.name: p.read_bytes() for p in out.glob("cases/*/record.json")}
    resume = dcw_campaign(path)
    _, err = resume.communicate(timeout=600)
    assert resume.returncode == 0, err
    if code_version() == code:  # (unless someone edited the code meanwhile: then the keys changed)
        for name, data in done.items():  # what was finished is kept, byte for byte
            assert (out / "cases" / name / "record.json").read_bytes() == data
    ref_out, _ = reference.current()
    same(comparable(relative_json(out / "report" / "summary.json", out)),
         comparable(relative_json(ref_out / "report" / "summary.json", ref_out)))
    assert not list(out.rglob(".*.partial")), "a temporary was left after the resume"
    shutil.rmtree(out)
    return dict(mode=mode, delay_s=round(delay, 2), killed=killed, states=states_at_kill)


def kill_sweep(reference, tmp_path, count, seed):
    rng = random.Random(seed)
    results = []
    for n in range(count):
        results.append(kill_and_resume(reference, tmp_path, n, rng))
        print(f"kill point {n + 1}/{count}: {results[-1]}", flush=True)
    survived = [r for r in results if r["killed"]]
    print(f"\nkill points: {len(survived)} killed mid-run and resumed of {count} "
          f"(seed {seed}): {json.dumps(results)}")
    assert len(survived) >= max(1, count * 2 // 3)


def test_kill_points_resume_to_the_same_summary(reference, tmp_path):
    kill_sweep(reference, tmp_path, 3, seed=7)


@pytest.mark.slow
def test_kill_points_full_sweep(reference, tmp_path):
    kill_sweep(reference, tmp_path, 30, seed=2026)


# ---------------------------------------------------------------------------------- load
def run_load(tmp: Path, n_cases: int, executor: str) -> dict:
    scenes = ("inclined", "tube")
    seeds = range(1, (n_cases + 1) // 2 + 1)
    path, out = write_campaign(tmp, f"load_{executor}", scenes=scenes, seeds=seeds)
    if executor == "dask":
        cmd = [sys.executable, "-m", "tests.hardening.dask_campaign", str(path)]
    else:
        cmd = [sys.executable, "-m", "dem_cases.cli", "campaign", str(path), "--json"]
    code = code_version()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    with procs.PeakRSS(proc.pid) as rss:
        stdout, stderr = proc.communicate(timeout=1800)
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, stderr[-2000:]
    summary = parse_json(stdout)
    n = len(scenes) * len(seeds)
    assert summary["n_cases"] == n and len(summary["cases"]) == n
    failed = [row for row in summary["cases"] if row["state"] != "done"]
    assert failed == [] and summary["failed"] == 0 and summary["done"] == n, failed  # every case ran
    assert procs.wait_no_liggghts(out) == []
    peak_mb = rss.peak_kb / 1024
    print(f"\nload {executor}: {n} cases, {summary['done']} done, {summary['failed']} failed, {wall:.1f} s, "
          f"peak RSS of the process tree {peak_mb:.0f} MB (largest process {rss.peak_single_kb / 1024:.0f} MB)")
    assert peak_mb < 4096, "memory not bounded"
    # a second run reuses everything
    again = subprocess.run([sys.executable, "-m", "dem_cases.cli", "campaign", str(path), "--json"], cwd=ROOT,
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    if code_version() == code:  # keys hash the code: an edit in the tree meanwhile means a rerun
        assert parse_json(again.stdout)["reused"] == summary["done"]
    return dict(summary=summary, peak_mb=peak_mb, wall_s=wall)


# Four cases each in make test (two at a time on two cores: the pool still queues); the 50-case runs
# below are the load test proper (make test-all).
def test_load_local_pool(tmp_path):
    run_load(tmp_path, 4, "local")


def test_load_dask_local_cluster(tmp_path):
    pytest.importorskip("distributed")
    run_load(tmp_path, 4, "dask")


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["local", "dask"])
def test_load_50_cases(tmp_path, executor):
    if executor == "dask":
        pytest.importorskip("distributed")
    run_load(tmp_path, 50, executor)


# ---------------------------------------------------------------------------------- MPI ranks
def dem_store(tmp: Path, scene: str, n_procs: int, tag: str) -> Path:
    out = tmp / f"{scene}-np{n_procs}-{tag}"
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "dem", scene, "--size", "small", "--np",
                           str(n_procs), "--out", str(out), "--no-progress"], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out / "run.h5"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not installed")
def test_mpi_two_ranks_repeat_bit_for_bit_but_not_across_rank_counts(tmp_path):
    """Same rank count: bit for bit. 1 vs 2 ranks: the trajectory of the chaotic tube flow differs
    (summation order across the domain split, amplified) — only statistics agree (see README-reliability)."""
    a, b = dem_store(tmp_path, "tube", 2, "a"), dem_store(tmp_path, "tube", 2, "b")
    ca, cb = h5_contents(a), h5_contents(b)
    for name in ("frames/position", "frames/velocity", "thermo/ke"):
        assert np.array_equal(ca[name], cb[name]), name
    one = h5_contents(dem_store(tmp_path, "tube", 1, "a"))
    assert one["frames/position"].shape == ca["frames/position"].shape
    assert not np.array_equal(one["frames/position"], ca["frames/position"])
