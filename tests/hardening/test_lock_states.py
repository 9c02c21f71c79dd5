"""The directory lock, state by state: a live holder, a dead holder whose workers are still
exiting, a dead holder whose worker does not let go, a holder on another host, a zombie holder,
and the waiting lock of a shared preparation.

A campaign forks its workers with the lock's file open, so the kernel keeps the flock held until
the last of them has exited: a killed campaign leaves a lock that is still held for a while by a
dead process's children. The lock then waits (``DEAD_HOLDER_GRACE_S``) instead of refusing, but only
when the recorded holder is provably dead - on this host, not running (a zombie counts as dead) -
and it refuses a live holder at once.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from dem_cases import atomic
from dem_cases.atomic import LOCK_FILE, directory_lock, waiting_lock
from dem_cases.errors import DemInputError

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))

#: Holds the lock; forks a worker that inherits it and lives CHILD_S more seconds; the holder
#: itself then exits at once (killed, in effect: it never releases) or, with "live", stays.
HOLD = """
import os, sys, time
from dem_cases.atomic import directory_lock
directory, child_s, mode = sys.argv[1], float(sys.argv[2]), sys.argv[3]
with directory_lock(directory, "campaign", key="campaign.output"):
    if child_s > 0:
        pid = os.fork()
        if pid == 0:
            time.sleep(child_s)
            os._exit(0)
        print("worker", pid, flush=True)
    print("held", flush=True)
    if mode == "live":
        time.sleep(120)
    os._exit(0)
"""


def _start(directory, child_s=0.0, mode="live"):
    """(holder process, its worker's pid or None) once the lock is held."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(directory), str(child_s), mode],
                            stdout=subprocess.PIPE, text=True, env=ENV)
    worker = None
    line = proc.stdout.readline().split()
    if line and line[0] == "worker":
        worker = int(line[1])
        line = proc.stdout.readline().split()
    assert line == ["held"], line
    return proc, worker


def _stop(proc, worker=None):
    for pid in ([worker] if worker else []) + [proc.pid]:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait()
    if worker:  # reparented to init (or a subreaper): wait until it is gone
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and atomic._alive(worker):
            time.sleep(0.05)


def _refused_after(directory) -> tuple[float, str]:
    t0 = time.monotonic()
    with pytest.raises(DemInputError) as info:
        with directory_lock(directory, "campaign", key="campaign.output"):
            pass
    return time.monotonic() - t0, str(info.value)


def test_a_live_holder_is_refused_at_once(tmp_path):
    """Well under the 15 s grace: a live holder is not waited for, and the line names it."""
    assert atomic.DEAD_HOLDER_GRACE_S == 15.0
    proc, _ = _start(tmp_path)
    try:
        elapsed, msg = _refused_after(tmp_path)
        assert elapsed < 3.0, elapsed
        assert f"in use by another campaign (pid {proc.pid} on host" in msg
    finally:
        _stop(proc)


def test_a_dead_holders_exiting_worker_is_waited_for(tmp_path):
    """The holder is dead (and reaped); its worker keeps the flock 1.2 s more: the next process waits
    for it (about those 1.2 s, well inside the grace) and then holds the lock itself."""
    proc, worker = _start(tmp_path, child_s=1.2, mode="dead")
    try:
        proc.wait(timeout=30)
        t0 = time.monotonic()
        with directory_lock(tmp_path, "campaign", key="campaign.output") as path:
            elapsed = time.monotonic() - t0
            assert json.loads(path.read_text())["pid"] == os.getpid()
        assert 0.5 < elapsed < atomic.DEAD_HOLDER_GRACE_S, elapsed
    finally:
        _stop(proc, worker)


def test_a_dead_holders_worker_that_does_not_let_go_is_refused_after_the_grace(tmp_path, monkeypatch):
    """The grace is bounded: a worker still holding after it is refused, the line naming the holder."""
    monkeypatch.setattr(atomic, "DEAD_HOLDER_GRACE_S", 1.0)
    proc, worker = _start(tmp_path, child_s=60.0, mode="dead")
    try:
        proc.wait(timeout=30)
        elapsed, msg = _refused_after(tmp_path)
        assert 1.0 <= elapsed < 5.0, elapsed
        assert f"(pid {proc.pid} on host" in msg
    finally:
        _stop(proc, worker)


def test_a_zombie_holder_counts_as_dead(tmp_path):
    """The holder has exited but is not reaped yet (a zombie, as a campaign killed under a shell
    that has not waited is): it is dead, so its worker's last 2 s are waited for, not refused."""
    proc, worker = _start(tmp_path, child_s=2.0, mode="dead")
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:  # wait for the exit without reaping it
            state = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            if state == "Z":
                break
            time.sleep(0.02)
        assert state == "Z"
        t0 = time.monotonic()
        with directory_lock(tmp_path, "campaign", key="campaign.output") as path:
            elapsed = time.monotonic() - t0
            assert json.loads(path.read_text())["pid"] == os.getpid()
        assert elapsed > 0.2, elapsed  # it did wait for the worker (the lock was not simply free)
    finally:
        _stop(proc, worker)


def test_a_holder_on_another_host_is_refused_at_once(tmp_path):
    """A lock record naming another host cannot be judged dead from here (its pid means nothing on
    this host): refused at once, even though that pid does not run here."""
    gone = subprocess.Popen(["true"])
    gone.wait()  # a pid that does not run here
    proc, _ = _start(tmp_path)
    try:
        record = {"format": "dcw-lock 1", "pid": gone.pid, "host": "node-elsewhere", "started_utc": "2026-01-01T00:00:00Z",
                  "command": "dcw campaign c.toml"}
        (tmp_path / LOCK_FILE).write_text(json.dumps(record))  # what the other host's holder wrote
        elapsed, msg = _refused_after(tmp_path)
        assert elapsed < 3.0, elapsed
        assert f"(pid {gone.pid} on host node-elsewhere, started 2026-01-01T00:00:00Z)" in msg
    finally:
        _stop(proc)


def test_the_waiting_lock_waits_for_a_live_holder_and_says_so_once(tmp_path):
    """A shared preparation's lock waits (it does not refuse): ``on_wait`` is told once who holds it,
    and the lock is ours as soon as the holder is gone (killed 1 s into the wait)."""
    proc, _ = _start(tmp_path)
    told = []
    timer = threading.Timer(1.0, os.kill, (proc.pid, signal.SIGKILL))
    try:
        t0 = time.monotonic()
        timer.start()
        with waiting_lock(tmp_path, on_wait=told.append) as entry:
            elapsed = time.monotonic() - t0
            assert json.loads((entry / LOCK_FILE).read_text())["pid"] == os.getpid()
    finally:
        timer.cancel()
        _stop(proc)
    assert 0.9 < elapsed < 30, elapsed
    assert [t.get("pid") for t in told] == [proc.pid]
