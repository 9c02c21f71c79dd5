"""Nothing lost under concurrency and partial failure (real LIGGGHTS, tiny cases): the campaign lock
between two real processes, damaged finished cases rerun, a pool worker killed mid-LIGGGHTS, a full
disk during `dcw dem`, progress lines in a log file, and a Dask cluster started as separate
commands losing a worker mid-case."""
from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dem_cases.atomic import LOCK_FILE
from dem_cases.campaign import code_version
from tests.hardening import procs
from tests.hardening.test_campaign_faults import ROOT, dcw_campaign, parse_json, write_campaign

pytestmark = [pytest.mark.liggghts,
              pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")]


def dcw(*args, timeout=600, **kw):
    return subprocess.run([sys.executable, "-m", "dem_cases.cli", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, **kw)


def error_line(proc) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def wait_for(predicate, timeout=120.0, every=0.05):
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s waiting for {predicate.__doc__ or predicate}")


def lock_info(directory: Path) -> dict:
    try:
        return json.loads((directory / LOCK_FILE).read_text())
    except (OSError, ValueError):
        return {}


def statuses(out: Path) -> dict:
    found = {}
    for p in out.glob("cases/*/status.json"):
        try:
            found[p.parent.name] = json.loads(p.read_text())
        except ValueError:  # pragma: no cover - never half-written (atomic), but be safe while polling
            pass
    return found


def no_partials(out: Path):
    assert not [p for p in out.rglob("*.partial")], "a temporary was left"


# ---------------------------------------------------------------------------------- lock
@pytest.mark.slow  # one campaign killed, one complete (about 30 s on 2 shared cores)
def test_second_campaign_is_refused_and_a_killed_holder_is_taken_over(tmp_path):
    path, out = write_campaign(tmp_path, "lock")
    first = dcw_campaign(path)
    try:
        info = wait_for(lambda: lock_info(out).get("pid") == first.pid and lock_info(out))
        meta = wait_for(lambda: (out / "campaign.json").is_file() and (out / "campaign.json").read_bytes())
        second = dcw("campaign", path)
        assert second.returncode == 2, second.stderr
        line = error_line(second)
        assert (f"campaign.output {out}: in use by another campaign (pid {first.pid} on host {socket.gethostname()}, "
                f"started {info['started_utc']})") in line and "wait for it to finish" in line
        assert (out / "campaign.json").read_bytes() == meta and lock_info(out) == info  # the second wrote nothing
        wait_for(lambda: procs.liggghts_under(out))  # the first is mid-case now: kill it, LIGGGHTS and all
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
    assert procs.wait_no_liggghts(out) == []
    assert lock_info(out)["pid"] == first.pid  # the dead holder's record is still there ...
    third = dcw("campaign", path, "--json")  # ... and its lock is taken over
    assert third.returncode == 0, third.stderr
    summary = parse_json(third.stdout)
    assert summary["done"] == 2 and summary["failed"] == 0
    assert lock_info(out)["pid"] not in (first.pid, None)
    no_partials(out)


def test_second_dem_run_into_the_same_directory_is_refused(tmp_path):
    """Also: with stderr in a file (not a terminal), LIGGGHTS' progress is two lines per process
    (preparation, production), not a bar."""
    out = tmp_path / "D"
    first = subprocess.Popen([sys.executable, "-m", "dem_cases.cli", "dem", "tube", "--out", str(out)], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    info = wait_for(lambda: lock_info(out).get("pid") == first.pid and lock_info(out))
    liggghts = wait_for(lambda: procs.liggghts_under(out))
    for pid in liggghts:  # the first run holds its lock, paused, while the second tries
        os.kill(pid, signal.SIGSTOP)
    try:
        second = dcw("dem", "tube", "--out", out, "--no-progress")
    finally:
        for pid in liggghts:
            os.kill(pid, signal.SIGCONT)
    stdout, stderr = first.communicate(timeout=600)
    assert second.returncode == 2, second.stderr
    assert (f"--out {out}: in use by another dcw dem run (pid {first.pid} on host {info['host']}, "
            f"started {info['started_utc']})") in error_line(second)
    assert first.returncode == 0, stderr
    guard, *lines = stderr.splitlines()  # the time-step guard's line first, then LIGGGHTS'
    assert guard.startswith("time step ") and " set by the " in guard, stderr
    assert len(lines) == 4 and "\r" not in stderr, stderr
    for stage, (start, end) in zip(("preparation", "production"), (lines[:2], lines[2:])):
        assert start.startswith(f"LIGGGHTS {stage}: ") and " steps on 1 rank(s) in " in start
        assert end.startswith(f"LIGGGHTS {stage}: ") and end.endswith("exit code 0")
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "complete" and len(status["store_sha256"]) == 64


# ---------------------------------------------------------------------------------- damaged cases
@pytest.mark.slow  # three campaign runs (about 40 s on 2 shared cores)
def test_damaged_record_and_store_are_rerun_and_said_so(tmp_path, monkeypatch):
    # Case keys hash the source code, and other edits in a shared tree would change them between the
    # runs (a rerun under new keys, not a damaged case): the code hash is pinned for this test. The
    # campaign runs in this process (its workers are forked from it and see the same pin).
    from dem_cases import campaign as campaign_mod
    from dem_cases import campaign_runner
    from dem_cases.pipeline import validate_case
    pinned = {None: code_version()}
    for only in (campaign_mod.DEM_CODE,):
        pinned[only] = code_version(only=only)
    monkeypatch.setattr(campaign_mod, "code_version", lambda root=None, only=None: pinned[only])
    monkeypatch.setattr(campaign_runner, "code_version", lambda root=None, only=None: pinned[only])

    path, out = write_campaign(tmp_path, "damage")

    def run():
        return campaign_runner.run_campaign(campaign_mod.load_campaign(path, validate_params=validate_case),
                                            progress=False)
    first = run()
    assert first["done"] == 2 and first["failed"] == 0 and first["rerun_damaged"] == []
    record = next(out.glob("cases/tube-*/record.json"))
    good_record = record.read_bytes()
    record.write_bytes(good_record[: len(good_record) // 2])  # truncated: the page would lack this case
    store = next(out.glob("dem/inclined-*/run.h5"))
    store.write_bytes(store.read_bytes()[:50000])  # truncated DEM store
    again = run()
    reasons = {r["label"]: r["reason"] for r in again["rerun_damaged"]}
    assert reasons == {
        "tube[paper,small,seed=1]": "record.json does not match the checksum recorded when it was written (damaged)",
        "inclined[paper,small,seed=1]":
            f"../../dem/{store.parent.name}/run.h5 does not match the checksum recorded when it was written (damaged)"}
    assert again["reused"] == 0 and again["done"] == 2 and again["failed"] == 0
    for case in statuses(out).values():
        assert case["state"] == "done" and case["rerun_reason"] == reasons[case["label"]]
    assert json.loads(record.read_text())["scene"] == "tube"  # whole again
    assert len(store.read_bytes()) > 50000
    page = json.loads((out / "report" / "summary.json").read_text())
    assert page["done"] == 2 and all("kernel" in e for cases in page["scenes"].values() for e in cases)
    third = run()  # and whole cases are reused
    assert third["reused"] == 2 and third["rerun_damaged"] == []
    no_partials(out)


# ---------------------------------------------------------------------------------- a worker killed
@pytest.mark.slow  # a campaign of two cases, one killed (about 40 s on 2 shared cores)
def test_pool_worker_killed_during_liggghts_fails_its_case_only(tmp_path):
    path, out = write_campaign(tmp_path, "worker")
    proc = subprocess.Popen([sys.executable, "-m", "dem_cases.cli", "campaign", str(path)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        def liggghts_of_a_worker():
            """LIGGGHTS running under a case's DEM directory, started by a pool worker"""
            for pid in procs.liggghts_under(out):
                worker = procs._stat(pid)
                if worker and worker != proc.pid and procs._stat(worker) == proc.pid:
                    return pid, worker
            return None
        liggghts, worker = wait_for(liggghts_of_a_worker)
        killed_case = next(name for name, st in statuses(out).items() if st.get("pid") == worker)
        os.kill(worker, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 1, stderr
    assert "Traceback" not in stderr and "BrokenProcessPool" not in stderr + stdout
    st = statuses(out)
    assert st[killed_case]["state"] == "failed"
    assert st[killed_case]["error"].startswith(f"WorkerDied: the worker process {worker} was killed by signal SIGKILL")
    (other,) = [name for name in st if name != killed_case]
    assert st[other]["state"] == "done"
    page = json.loads((out / "report" / "summary.json").read_text())
    assert page["done"] == 1 and page["failed"] == 1 and (out / "report" / "index.html").is_file()
    assert procs.wait_no_liggghts(out) == [] and not Path(f"/proc/{liggghts}").exists()
    dem_states = {p.parent.name: json.loads(p.read_text())["state"] for p in out.glob("dem/*/status.json")}
    assert sorted(dem_states.values()) == ["complete", "failed"]  # the killed run is not left "running"
    no_partials(out)


# ---------------------------------------------------------------------------------- disk full
@pytest.fixture
def tiny_tmpfs(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a 1 MB tmpfs needs root")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def test_disk_full_during_dem_is_one_line_and_a_failed_status(tiny_tmpfs):
    out = tiny_tmpfs / "D"
    proc = dcw("dem", "inclined", "--out", out, "--no-progress")
    assert proc.returncode == 1, proc.stderr
    line = error_line(proc)
    # LIGGGHTS and the store (written beside it) fill the disk together: either may fail first
    assert (f"the file system of {out} is full" in line or f"writing the store {out / 'run.h5'} failed" in line)
    assert "No space left on device" in line and "disk full" in line and "free space and rerun" in line
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "failed" and status["error"] == line.removeprefix("error: ")
    assert (out / "FAILED").read_text().strip() == status["error"]
    assert not (out / "run.h5").exists()
    no_partials(tiny_tmpfs)
    assert not list((out / "work").glob("*.dump"))  # this run's dumps deleted to make room for the status


def test_dem_into_a_read_only_file_system_is_refused(tmp_path):
    mnt = tmp_path / "ro"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a read-only tmpfs needs root")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    try:
        proc = dcw("dem", "tube", "--out", mnt / "D", "--no-progress")
        assert proc.returncode == 2, proc.stderr
        assert f"--out {mnt / 'D'}: cannot be created (Read-only file system)" in error_line(proc)
        assert list(mnt.iterdir()) == []
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


# ---------------------------------------------------------------------------------- Dask cluster
def _start(cmd, log: Path) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=ROOT, stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))


@pytest.mark.slow  # a local reference and the cluster run (about 110 s on 2 shared cores)
def test_dask_cluster_of_separate_processes_survives_a_killed_worker(tmp_path):
    pytest.importorskip("distributed")
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed")
    (tmp_path / "ref").mkdir()
    ref_path, ref_out = write_campaign(tmp_path / "ref", "cluster")
    local = dcw("campaign", ref_path, "--json")
    assert local.returncode == 0, local.stderr
    sched_file = tmp_path / "scheduler.json"
    started = [_start([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                       "--scheduler-file", str(sched_file)], tmp_path / "scheduler.log")]
    try:
        address = wait_for(lambda: sched_file.is_file() and json.loads(sched_file.read_text() or "{}").get("address"),
                           timeout=60)
        for n in range(2):  # no nanny: a killed worker stays dead, as a lost machine would
            started.append(_start([str(dask), "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                   "--name", f"w{n}"], tmp_path / f"worker{n}.log"))
        workers = {p.pid for p in started[1:]}
        path, out = write_campaign(tmp_path, "cluster")
        proc = subprocess.Popen([sys.executable, "-m", "dem_cases.cli", "campaign", str(path), "--executor", "dask",
                                 "--scheduler", address, "--json"], cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)

        def worker_running_liggghts():
            """a worker running LIGGGHTS"""
            for pid in procs.liggghts_under(out):
                if procs._stat(pid) in workers:
                    return procs._stat(pid)
            return None
        victim = wait_for(worker_running_liggghts)
        victim_case = next(name for name, st in statuses(out).items() if st.get("pid") == victim)
        os.kill(victim, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, stderr
        summary = parse_json(stdout)
        assert summary["done"] == 2 and summary["failed"] == 0
        rerun_by = statuses(out)[victim_case]["pid"]
        assert rerun_by in workers and rerun_by != victim  # the case ran again, on the other worker
        from reports.page import comparable
        from tests.dem_cases.test_campaign_run import same

        def page(o):
            data = json.loads((o / "report" / "summary.json").read_text().replace(str(o), "<out>"))
            return comparable({k: data[k] for k in ("n_cases", "done", "failed", "scenes", "over_seeds") if k in data})
        same(page(out), page(ref_out))  # the same results (every number of every case) as on the local pool
        assert procs.wait_no_liggghts(out) == []
        no_partials(out)
    finally:
        for p in reversed(started):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in started:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


REFERENCE_STORE = ROOT / "dem_cases/data/cg_reference/inclined_small.run.h5"


def _fill(mnt: Path, leave_bytes: int) -> None:
    """Fill the tmpfs at ``mnt`` until about ``leave_bytes`` are free."""
    free = shutil.disk_usage(mnt).free
    with open(mnt / "filler", "wb") as f:
        f.write(b"\0" * max(0, free - leave_bytes))


@pytest.mark.parametrize("command", ["cg", "solve"])
def test_disk_full_under_cg_and_solve_out_keeps_the_earlier_file(tiny_tmpfs, command):
    target = tiny_tmpfs / "out.h5"
    small, large = ((["cg", REFERENCE_STORE, "--bins", "20"], ["cg", REFERENCE_STORE, "--bins", "80"])
                    if command == "cg" else
                    (["solve", "tube", "--set", "nu=1e-4", "--grid", "400"],
                     ["solve", "tube", "--set", "nu=1e-4", "--grid", "4000"]))
    first = dcw(*small, "--out", target)
    assert first.returncode == 0, first.stderr
    before = target.read_bytes()
    _fill(tiny_tmpfs, 8 << 10)
    proc = dcw(*large, "--out", target)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip() == (f"error: output {target}: no space left on its device (or quota) while writing; "
                                   f"the earlier file there is kept; free space, or write elsewhere, and run again")
    assert target.read_bytes() == before
    no_partials(tiny_tmpfs)
