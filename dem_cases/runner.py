"""Run one DEM case: time-step guard, input rendering, LIGGGHTS with a progress bar, failure
detection, conversion to the run store, steady-state verdict. A run cannot fail silently.

Case directory ``OUT``::

    OUT/run.h5          the store (only ever replaced atomically by a complete, verified one)
    OUT/status.json     {"state": "running" | "complete" | "failed", "error": ..., ...}
    OUT/FAILED          present (with the one-line error) after a failed run, removed on success
    OUT/work.previous/  the earlier run's work directory while a new run is under way (removed
                        when the new run succeeds, kept when it fails)
    OUT/work/           particles.data, meshes; the preparation's in.prepare, log.prepare,
                        screen.prepare.txt (absent when a shared preparation was reused);
                        prepared.restart (the state after preparation, the production's start);
                        the production's in.liggghts, log.liggghts, screen.txt, restart.a/b (long
                        cases) and raw dumps (deleted after a verified conversion unless keep_dumps)
    OUT/.dcw.lock       held while a run is under way (a second run into OUT is refused)

``OUT`` must be new, empty, or a case directory of ours (its ``status.json`` says so, see
:func:`is_case_dir`): a directory holding anything else is refused (exit 2) and left as it is —
``work/`` and ``work.previous/`` are only ever removed inside a case directory of ours.
The complete status records the store's SHA-256, so a damaged store is never reused as complete
(:func:`verify_store`).

Failures detected: ``ERROR`` lines (LIGGGHTS' own, incl. ``Lost atoms`` with
``thermo_modify lost error``), a non-zero exit or a signal, NaN/inf in thermo output, a change of
the atom count, NaN in the dumps, a full file system (named as such; the run's raw dumps are
deleted to make room for the failed status), and the energy checks of
:mod:`dem_cases.energy_checks` (a preparation not at rest, a production that gained energy its
driving cannot supply: the store is converted into ``work/`` and moved to ``OUT`` only if it
passes them). Each raises :class:`DemRunError` with the last log
lines; the earlier ``run.h5`` (if any) is left untouched.
"""
from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from continuum.material import Material
from dem_cases import steady, store as store_mod
from dem_cases.applied_forces import AppliedForces
from dem_cases.atomic import (LOCK_FILE, atomic_path, directory_lock, disk_full, free_bytes, is_ours, refuse_links,
                              remove_stale_partials, sha256_file, write_text_atomic)
from dem_cases.conversion import Conversion
from dem_cases.energy_checks import check_store as check_energies
from dem_cases.errors import DemInputError, DemRunError
from dem_cases.prepared_states import PreparedStates, preparation_key
from dem_cases.scenes.base import FINAL_RESTART_FILE, RESTART_FILE
from dem_cases.timestep import check_timestep, describe
from reports.environment import environment

#: With --allow-oversubscribe, at most this many MPI ranks per core (beyond it a typo, not a wish).
OVERSUBSCRIBE_LIMIT = 4
#: ``status.json`` of a case directory written by this module.
STATUS_FORMAT = "dcw-dem-case 1"
#: Below this many free bytes on the output's file system a failed run is reported as a full disk.
DISK_FULL_BYTES = 256 * 1024

_LOOP = re.compile(r"Loop time of\s+([0-9.eE+-]+)\s+on\s+(\d+)\s+procs\s+for\s+(\d+)\s+steps")
_VERSION = re.compile(r"LIGGGHTS \(Version ([^,)]+)")
_NUM = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^[-+]?(nan|inf)$", re.I)


# ------------------------------------------------------------------------------------------ LIGGGHTS
@dataclass
class LiggghtsResult:
    version: str = ""
    wall_time_s: float = 0.0
    loop_time_s: float = 0.0
    n_procs: int = 1
    thermo: list = field(default_factory=list)  # [(header tuple, rows list)] one per run
    steps_run: int = 0


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity, which containers and batch systems set)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def check_ranks(n_procs, allow_oversubscribe: bool = False, key: str = "--np") -> int:
    """Refuse a rank count below 1 or above the usable cores (``OVERSUBSCRIBE_LIMIT`` x cores when
    oversubscription is allowed): a million ranks would fork a million LIGGGHTS processes."""
    cores = usable_cores()
    if isinstance(n_procs, bool) or not isinstance(n_procs, int) or n_procs < 1:
        raise DemInputError(f"{key} = {n_procs!r}: must be a positive integer (MPI ranks)")
    if n_procs > cores and not allow_oversubscribe:
        raise DemInputError(f"{key} = {n_procs}: more MPI ranks than the {cores} cores this process may use; "
                            f"give at most {cores}, or pass --allow-oversubscribe")
    if n_procs > OVERSUBSCRIBE_LIMIT * cores:
        raise DemInputError(f"{key} = {n_procs}: above {OVERSUBSCRIBE_LIMIT} ranks per core "
                            f"({OVERSUBSCRIBE_LIMIT * cores} on {cores} cores), even with --allow-oversubscribe")
    return n_procs


def liggghts_executable() -> str:
    exe = shutil.which("liggghts")
    if exe is None:
        raise DemRunError("liggghts not found on PATH; run `make setup` (installs it with apt-get)")
    return exe


#: Open MPI's switch that makes a waiting rank yield its core instead of polling.
YIELD_VARIABLE = "OMPI_MCA_mpi_yield_when_idle"


def mpi_environment(n_procs: int, load: float | None = None, cores: int | None = None) -> dict[str, str]:
    """The environment of a LIGGGHTS run: on several ranks with the cores already busy (the processes
    running now, :func:`busy_cores`, plus the ranks above the usable cores plus one half), Open MPI's
    ranks yield while they wait.

    Measured on 2 cores at load 5-6, one small shear wave: 1 rank 22-29 s; 2 ranks polling 129-176 s;
    2 ranks yielding 52-68 s: a polling rank spins on a core its partner needs. The results are the
    same either way (yielding changes when a rank waits, not what it computes). A value the user set
    is kept."""
    env = dict(os.environ)
    if n_procs > 1 and YIELD_VARIABLE not in env:
        load = busy_cores() if load is None else load
        # half a core of slack: an idle machine's load average is rarely 0
        if load + n_procs > (usable_cores() if cores is None else cores) + 0.5:
            env[YIELD_VARIABLE] = "1"
    return env


def busy_cores(samples: int = 5, every_s: float = 0.05) -> float:
    """Processes running on the cores now, other than this one: the median of ``samples`` readings of
    the kernel's runnable count (/proc/loadavg's fourth field), ``every_s`` apart. Not the load
    average: a minute's average still holds the ranks of the case that has just ended, and a campaign
    would see its own last case as other work."""
    counts = []
    for k in range(samples):
        try:
            with open("/proc/loadavg") as f:
                counts.append(int(f.read().split()[3].split("/")[0]) - 1)
        except (OSError, ValueError, IndexError):
            return os.getloadavg()[0]  # not Linux: the minute's average is what there is
        if k + 1 < samples:
            time.sleep(every_s)
    return float(statistics.median(counts))


def _run_environment(n_procs: int, progress: bool, what: str) -> dict[str, str]:
    """:func:`mpi_environment` from one reading of the busy cores, and its one line when the ranks yield."""
    busy = busy_cores() if n_procs > 1 and YIELD_VARIABLE not in os.environ else 0.0
    env = mpi_environment(n_procs, load=busy)
    if progress and env.get(YIELD_VARIABLE) == "1" and YIELD_VARIABLE not in os.environ:
        print(f"{what}: the cores are busy ({busy:.0f} other processes running on {usable_cores()}): {n_procs} ranks "
              f"yield while they wait ({YIELD_VARIABLE}=1); on a loaded machine 1 rank a case is faster",
              file=sys.stderr, flush=True)
    return env


def liggghts_command(input_name: str, n_procs: int = 1, log: str = "log.liggghts") -> list[str]:
    cmd = [liggghts_executable(), "-in", input_name, "-log", log, "-echo", "none"]
    # LIGGGHTS' error->one() prints its ERROR line and calls MPI_Abort, which does not flush stdio: into
    # a pipe (block-buffered) the one line that says why is lost. Line buffering keeps it (coreutils).
    stdbuf = shutil.which("stdbuf")
    if stdbuf is not None:
        cmd = [stdbuf, "-oL", "-eL", *cmd]
    if n_procs > 1:
        mpirun = shutil.which("mpirun")
        if mpirun is None:
            raise DemRunError("mpirun not found on PATH; run `make setup` (installs openmpi-bin) or use --np 1")
        # ranks beyond the cores were allowed explicitly (check_ranks); mpirun refuses them otherwise
        extra = ["--oversubscribe"] if n_procs > usable_cores() else []
        cmd = [mpirun, "--allow-run-as-root", *extra, "-np", str(n_procs)] + cmd
    return cmd


# loaded here, not in the forked child (no imports between fork and exec)
try:
    import ctypes
    _LIBC = ctypes.CDLL(None, use_errno=True)
    _LIBC.prctl  # noqa: B018 - fails where there is no prctl
except (OSError, AttributeError):  # pragma: no cover - not Linux
    _LIBC = None


def _die_with_parent(sig=signal.SIGTERM, parent: int | None = None):
    """Ask Linux to send ``sig`` to this process when its parent dies (PR_SET_PDEATHSIG).

    Used as the ``preexec_fn`` of LIGGGHTS (and in the campaign pool's workers), so a SIGKILLed
    campaign or worker leaves no LIGGGHTS behind. Best effort: a no-op where prctl is missing.
    """
    if _LIBC is None:  # pragma: no cover - not Linux
        return
    parent = os.getppid() if parent is None else parent
    _LIBC.prctl(1, int(sig), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    if os.getppid() != parent:  # the parent died before prctl took effect
        os.kill(os.getpid(), int(sig))


def _tail(lines) -> str:
    keep = [ln.strip() for ln in lines if ln.strip()][-6:]
    return " | ".join(keep)


class _Progress:
    """The progress of one LIGGGHTS process: a bar on a terminal; in a log file one line at the start
    and one at the end (a bar there is hundreds of carriage-return updates). ``timestep`` (s) shows
    the simulated time beside the bar."""

    def __init__(self, what: str, total_steps: int | None, timestep: float | None, progress: bool):
        self.what, self.total_steps, self.timestep, self.progress = what, total_steps, timestep, progress
        self.on_terminal = progress and sys.stderr.isatty()
        self.bar = tqdm(total=total_steps, unit="step", disable=not self.on_terminal, file=sys.stderr,
                        dynamic_ncols=True, desc=what, mininterval=0.5)

    def started(self, n_procs: int, workdir: Path, expected_atoms: int | None) -> None:
        if self.progress and not self.on_terminal:
            atoms = f", {expected_atoms:,} atoms" if expected_atoms is not None else ""
            steps = self.total_steps if self.total_steps is not None else "?"
            print(f"{self.what}: {steps} steps on {n_procs} rank(s) in {workdir}{atoms}", file=sys.stderr, flush=True)

    def at(self, steps_done: int, step: float | None = None) -> None:
        """``steps_done`` so far; ``step``: the thermo row's step, whose time is shown."""
        self.bar.n = steps_done
        if step is not None and self.timestep:
            self.bar.set_postfix_str(f"t={step * self.timestep:.4g} s", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()

    def finished(self, steps_done: int, wall_time_s: float, rc) -> None:
        if self.progress and not self.on_terminal:
            print(f"{self.what}: {steps_done} steps, {wall_time_s:.1f} s, exit code {rc}", file=sys.stderr, flush=True)


class _Screen:
    """LIGGGHTS' screen output read line by line into ``res`` (version, thermo blocks, loop times,
    steps run), with the last lines (``tail``) and the first error: an ERROR line (``on_error_line()``
    is then called), NaN in thermo, or an atom count other than ``expected_atoms``."""

    def __init__(self, res: LiggghtsResult, progress: _Progress, expected_atoms: int | None, on_error_line):
        self.res, self.progress, self.expected_atoms, self.on_error_line = res, progress, expected_atoms, on_error_line
        self.tail = deque(maxlen=40)
        self.error = None
        self.completed = 0  # steps of the finished run commands
        self.header = None  # the thermo block's columns, while one is printed
        self.rows: list = []
        self.block_start = None

    def read(self, line: str) -> bool:
        """Take one line; True when an error of ours (not LIGGGHTS' own ERROR, after which it exits)
        asks for LIGGGHTS to be stopped."""
        res = self.res
        self.tail.append(line)
        if self.error is None and "ERROR" in line:
            self.error = line.strip()
            self.on_error_line()
        m = _VERSION.search(line)
        if m and not res.version:
            res.version = m.group(1).strip()
        toks = line.split()
        if toks and toks[0] == "Step":
            self.header = tuple(toks)
            self.rows = []
            res.thermo.append((self.header, self.rows))
            self.block_start = None
            return False
        m = _LOOP.search(line)
        if m:
            res.loop_time_s += float(m.group(1))
            self.completed += int(m.group(3))
            res.steps_run = self.completed
            self.header = None
            self.progress.at(self.completed)
            return False
        if self.header and len(toks) == len(self.header) and all(_NUM.match(t) for t in toks):
            self._thermo_row(line, [float(t) for t in toks])
        # NaN/atom-count errors: LIGGGHTS would continue
        return self.error is not None and "ERROR" not in line and not self.error.startswith("ERROR")

    def _thermo_row(self, line: str, vals: list) -> None:
        header = self.header
        self.rows.append(vals)
        if any(not math.isfinite(v) for v in vals):
            self.error = self.error or f"NaN/inf in thermo output at step {int(vals[0])}: {line.strip()}"
        if self.expected_atoms is not None and "Atoms" in header:
            na = int(vals[header.index("Atoms")])
            if na != self.expected_atoms:
                self.error = self.error or f"atom count {na} != {self.expected_atoms} at step {int(vals[0])} (lost atoms)"
        if self.block_start is None:
            self.block_start = vals[0]
        self.progress.at(self.completed + int(vals[0] - self.block_start), vals[0])


def _start_liggghts(cmd: list, workdir: Path, n_procs: int, progress: bool, what: str) -> subprocess.Popen:
    """LIGGGHTS started in its own session (so that it is stopped as a group), ended with this
    process (PR_SET_PDEATHSIG), its pid in ``workdir/liggghts.pid``."""
    env = _run_environment(n_procs, progress, what)
    proc = subprocess.Popen(cmd, cwd=workdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            errors="replace", bufsize=1, start_new_session=True,
                            preexec_fn=functools.partial(_die_with_parent, signal.SIGTERM, os.getpid()))
    (workdir / "liggghts.pid").write_text(str(proc.pid))
    return proc


def _stop_after_an_error(proc) -> None:
    """LIGGGHTS exits after an ERROR; should an MPI rank hang, stop it after 15 s."""
    watchdog = threading.Timer(15.0, _terminate, (proc,))
    watchdog.daemon = True
    watchdog.start()


def _check_outcome(screen: _Screen, rc: int, total_steps: int | None, log_path: Path) -> None:
    """DemRunError for an error seen on the screen, a non-zero exit or a signal, or fewer steps than asked."""
    if screen.error is not None:
        raise DemRunError(f"LIGGGHTS failed: {screen.error} (log: {_tail(screen.tail)}; see {log_path})")
    if rc != 0:
        why = f"killed by signal {signal.Signals(-rc).name}" if rc < 0 else f"exited with code {rc}"
        raise DemRunError(f"LIGGGHTS {why} after {screen.completed} steps (log: {_tail(screen.tail)}; see "
                          f"{log_path})")
    if total_steps is not None and screen.completed < total_steps:
        raise DemRunError(f"LIGGGHTS stopped after {screen.completed} of {total_steps} steps without an error "
                          f"(log: {_tail(screen.tail)})")


def run_liggghts(workdir: Path, input_name: str = "in.liggghts", n_procs: int = 1, total_steps: int | None = None,
                 timestep: float | None = None, progress: bool = True, on_start=None,
                 expected_atoms: int | None = None, log: str = "log.liggghts", screen_name: str = "screen.txt",
                 what: str = "LIGGGHTS") -> LiggghtsResult:
    """Run LIGGGHTS in ``workdir``, streaming its screen output to ``screen_name`` and a progress bar.

    Raises DemRunError on an ERROR line, NaN in thermo, a change of the atom count, a non-zero
    exit or a signal. ``on_start(popen)`` is called once the process runs (tests use it to kill).
    ``what`` names the stage on the progress bar.
    """
    workdir = Path(workdir)
    cmd = liggghts_command(input_name, n_procs, log)
    res = LiggghtsResult(n_procs=n_procs)
    t0 = time.perf_counter()
    bar = _Progress(what, total_steps, timestep, progress)
    bar.started(n_procs, workdir, expected_atoms)
    with open(workdir / screen_name, "w") as screen_file:
        proc = _start_liggghts(cmd, workdir, n_procs, progress, what)
        screen = _Screen(res, bar, expected_atoms, lambda: _stop_after_an_error(proc))
        if on_start is not None:
            on_start(proc)
        try:
            for line in proc.stdout:
                screen_file.write(line)
                if screen.read(line) and proc.poll() is None:
                    _terminate(proc)
            proc.wait()
        except BaseException:
            _terminate(proc)
            raise
        finally:
            bar.close()
    res.wall_time_s = time.perf_counter() - t0
    bar.finished(screen.completed, res.wall_time_s, proc.returncode)
    _check_outcome(screen, proc.returncode, total_steps, workdir / screen_name)
    return res


def _terminate(proc):
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=5)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()


# ------------------------------------------------------------------------------------------ case
STORE = "run.h5"
STATUS = "status.json"
#: Names a run writes in its case directory (besides the lock).
_OWN_NAMES = (STORE, STATUS, "FAILED", "work", "work.previous")


def _status(out: Path, **kw):
    write_text_atomic(out / STATUS, json.dumps({"format": STATUS_FORMAT, **kw}, indent=1, default=str) + "\n")


def read_case_status(out: Path) -> dict | None:
    """The case directory's status.json if it is one of ours, else None."""
    try:
        data = json.loads((Path(out) / STATUS).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict):
        return None
    # earlier versions wrote no "format": their status has a state and a start time
    if data.get("format") == STATUS_FORMAT or ("format" not in data and data.get("state") in
                                               ("running", "complete", "failed") and "started_utc" in data):
        return data
    return None


def is_case_dir(out: Path) -> bool:
    """Is ``out`` a case directory written by :func:`run_dem` (its status.json says so)?"""
    return read_case_status(out) is not None


def check_case_dir(out: Path, key: str = "--out"):
    """Refuse an ``out`` that is a file, or an existing non-empty directory that is not a case of ours.

    Nothing in a directory of the user's is replaced or deleted: a run there would move its
    ``work/`` aside and delete it. In a case of ours, a ``run.h5`` that is not a run store is refused too.
    """
    if out.exists() and not out.is_dir():
        raise DemInputError(f"{key} {out}: exists and is not a directory")
    if not out.is_dir():
        return
    refuse_links(out, _OWN_NAMES + (LOCK_FILE,), key)  # its files are written, moved and deleted
    entries = sorted(p.name for p in out.iterdir() if p.name != LOCK_FILE)
    if not entries:
        return
    status = read_case_status(out)
    if status is None:
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise DemInputError(f"{key} {out}: an existing directory that dcw dem did not write (it holds {shown}; no "
                            f"status.json of a case); nothing was changed — choose a new or empty directory")
    # a store this directory's status recorded writing is ours even when damaged (it is replaced)
    if (out / STORE).exists() and "store_sha256" not in status and not is_ours(out / STORE, "run store"):
        raise DemInputError(f"{key} {out}: {out / STORE} exists and is not a run store written by dcw; nothing "
                            f"was changed — move it away or choose another directory")


def verify_store(out: Path) -> str | None:
    """Why the complete run in ``out`` must not be reused (None: it is whole).

    A complete status records the store's SHA-256 when it was written; a store that no longer
    matches (truncated, overwritten) or is missing is damaged.
    """
    status = read_case_status(out)
    if not status or status.get("state") != "complete":
        return "not complete"
    store = Path(out) / STORE
    if not store.is_file():
        return f"{STORE} is missing"
    recorded = status.get("store_sha256")
    if not recorded:
        return "no checksum recorded for run.h5 (written by an earlier version)"
    if sha256_file(store) != recorded:
        return f"{STORE} does not match the checksum recorded when it was written (damaged)"
    return None


def mark_not_complete(out: Path, state: str, reason: str):
    """Record that the run in ``out`` is not to be reused (``state`` "damaged" or "failed", and why)."""
    status = read_case_status(out) or {}
    status.update(state=state, error=reason)
    _status(out, **{k: v for k, v in status.items() if k != "format"})


def _failure_message(exc: BaseException, out: Path, free_before: int | None) -> str:
    msg = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    full = disk_full(exc, free_before, DISK_FULL_BYTES)
    if full and "disk full" not in msg:
        free = "?" if free_before is None else f"{free_before} bytes"
        msg = f"the file system of {out} is full ({free} free; disk full): {msg}; free space and rerun"
    return msg


def run_dem(scene, params, material: Material, out_dir: str | Path, n_procs: int = 1, force: bool = False,
             keep_dumps: bool = False, progress: bool = True, on_start=None,
             allow_oversubscribe: bool = False, prepared_root: str | Path | None = None,
             continue_from: str | Path | None = None) -> dict:
    """Run one case end to end; return the JSON summary (store path, counts, times, verdict).

    ``force``: run even if the time-step guard refuses. ``allow_oversubscribe``: more ranks than cores.
    ``prepared_root``: where prepared states are shared between cases (None: the preparation runs
    in the case's work directory and is not shared); see :mod:`dem_cases.prepared_states`.
    ``continue_from``: a complete, steady run of the same scene and preparation (another angle of
    an incline, say) whose end state starts this production instead of a preparation
    (:func:`continuation_source`).
    """
    out = Path(out_dir)
    check_case_dir(out)
    check_ranks(n_procs, allow_oversubscribe)
    if prepared_root is not None:
        PreparedStates(prepared_root).ensure_root()
    source = None
    if continue_from is not None:
        continue_from = Path(continue_from)
        if continue_from.resolve() == out.resolve():
            raise DemInputError(f"--continue-from {continue_from}: is --out itself; give the run to continue")
        source = (continue_from, continuation_source(scene, continue_from))
    impact = scene.impact_speed(params, material)
    guard = check_timestep(material, params.timestep, impact, force, scene.max_overlap(params, material),
                           scene.preparation_stage(params, material))
    if progress:
        print(f"time step {params.timestep:.3g} s: {describe(guard)}", file=sys.stderr, flush=True)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a read-only file system (EROFS), a path under a file, no permission
        raise DemInputError(f"--out {out}: cannot be created ({exc.strerror or type(exc).__name__})") from None
    if not os.access(out, os.W_OK):
        raise DemInputError(f"--out {out}: not writable (a read-only file system or no permission)")
    with directory_lock(out, "dcw dem run", key="--out"):
        check_case_dir(out)  # (again, now that no one else writes it)
        remove_stale_partials(out)  # temporaries of a killed earlier run into this directory
        return _run_locked(scene, params, material, out, n_procs, guard, keep_dumps, progress, on_start,
                           prepared_root, source)


def _preparation_input(scene, prepared, work: Path, n_procs: int) -> str:
    """Write the preparation's input (``work/in.prepare``) and return its key: it says which
    preparation a case has, whether it runs it, reuses it or continues another run."""
    text = scene.render(prepared, "prepare")
    (work / "in.prepare").write_text(text)
    return preparation_key(text, work, n_procs, liggghts_executable())


def _prepare_stage(scene, prepared, work: Path, n_procs: int, timestep: float, progress: bool, on_start,
                   n_atoms: int | None, states: PreparedStates | None) -> dict:
    """Put the state after the scene's preparation at ``work/prepared.restart``: copied from
    ``states`` when a finished preparation with the same key is there, else run here (and
    published to ``states``). Returns what the case records of it (times, key, reused or not)."""
    key = _preparation_input(scene, prepared, work, n_procs)
    steps = prepared.total_steps - prepared.production_steps

    def run_here() -> dict:
        res = run_liggghts(work, "in.prepare", n_procs, steps, timestep, progress, on_start=on_start,
                           expected_atoms=n_atoms, log="log.prepare", screen_name="screen.prepare.txt",
                           what="LIGGGHTS preparation")
        if not (work / RESTART_FILE).is_file():
            raise DemRunError(f"LIGGGHTS preparation wrote no {RESTART_FILE} (see {work / 'screen.prepare.txt'})")
        return dict(wall_time_s=res.wall_time_s, loop_time_s=res.loop_time_s, steps=res.steps_run,
                    liggghts_version=res.version, preparation_final_ke_J=_final_ke(res.thermo))

    if states is None:
        return dict(key=key, reused=False, ran_here=True, shared_in=None, **run_here())
    def say_waiting(holder):
        if progress:
            print(f"LIGGGHTS preparation: waiting for the same preparation under way (pid {holder.get('pid', '?')}) "
                  f"in {states.directory(scene.name, key)}", file=sys.stderr, flush=True)

    with states.hold(scene.name, key, say_waiting) as entry:
        state, why = states.lookup(scene.name, key)
        if state is not None:
            states.copy_to(scene.name, key, work / RESTART_FILE)
            if progress:
                print(f"LIGGGHTS preparation: reused {entry} (prepared {state['created_utc']}, "
                      f"{state['wall_time_s']:.1f} s then)", file=sys.stderr, flush=True)
            info = {k: state[k] for k in ("wall_time_s", "loop_time_s", "steps", "liggghts_version",
                                          "preparation_final_ke_J")}
            return dict(key=key, reused=True, ran_here=False, shared_in=str(entry), **info)
        if why != "none yet" and progress:
            print(f"LIGGGHTS preparation: {why}", file=sys.stderr, flush=True)
        info = run_here()
        states.publish(scene.name, key, work / RESTART_FILE, info)
        return dict(key=key, reused=False, ran_here=True, shared_in=str(entry), **info)


def continuation_source(scene, source: Path) -> dict:
    """The status of the run ``source`` if a production of ``scene`` may start from its end state:
    the scene can be continued, ``source`` is a complete, verified run of it, its flow was steady
    and it kept its end state. Raises DemInputError naming what is wrong."""
    key = "--continue-from"
    if not scene.continuable:
        raise DemInputError(f"{key}: scene {scene.name} cannot continue another run (only inclined can)")
    status = read_case_status(source)
    why = verify_store(source) if status else "not a case directory of dcw dem"
    if why:
        raise DemInputError(f"{key} {source}: {why}; give a complete run of dcw dem")
    if status.get("scene") != scene.name:
        raise DemInputError(f"{key} {source}: a run of scene {status.get('scene')!r}, not {scene.name!r}")
    if status.get("steady_state") != "steady":
        raise DemInputError(f"{key} {source}: its flow is {status.get('steady_state')!r}, not steady; a "
                            f"continuation starts from a steady flow")
    if not (source / "work" / FINAL_RESTART_FILE).is_file():
        raise DemInputError(f"{key} {source}: holds no work/{FINAL_RESTART_FILE} (written by an earlier version?); "
                            f"run it again")
    return status


def _continue_stage(scene, prepared, work: Path, n_procs: int, source: Path, status: dict) -> dict:
    """Start the production from ``source``'s end state (``status``: its status, checked by
    :func:`continuation_source`); it must share this case's preparation (the same particles, base,
    box, material, time step, seed and ranks: only the production differs)."""
    key = _preparation_input(scene, prepared, work, n_procs)  # written, not run
    theirs = (status.get("preparation") or {}).get("key")
    if theirs != key:
        raise DemInputError(f"--continue-from {source}: prepared differently from this case (particles, base, box, "
                            f"material, time step, seed or ranks differ); only the production may differ")
    with atomic_path(work / RESTART_FILE) as tmp:
        shutil.copyfile(source / "work" / FINAL_RESTART_FILE, tmp)
    with store_mod.RunStore(source / STORE) as rs:
        source_params = rs.attrs.get("params") or {}
    return dict(key=key, reused=True, ran_here=False, shared_in=None, continued_from=str(source),
                continued_from_params=source_params, wall_time_s=0.0, loop_time_s=0.0, steps=0,
                liggghts_version=status.get("liggghts_version"), preparation_final_ke_J=float("nan"))


def _run_locked(scene, params, material, out: Path, n_procs, guard, keep_dumps, progress, on_start,
                prepared_root, source=None) -> dict:
    work = out / "work"
    previous = out / "work.previous"
    if work.exists():
        # keep the earlier run's logs (and kept dumps) until this run has succeeded
        if previous.exists():
            shutil.rmtree(previous)
        work.rename(previous)
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    try:
        work.mkdir()
        _status(out, state="running", scene=scene.name, started_utc=started, pid=os.getpid())
        prepared = scene.prepare(params, material, work)
        n_atoms = sum(1 for _ in open(work / "particles.data") if re.match(r"^\d+ \d+ ", _)) or None
        if source is None:
            preparation = _prepare_stage(scene, prepared, work, n_procs, params.timestep, progress, on_start, n_atoms,
                                         None if prepared_root is None else PreparedStates(prepared_root))
        else:
            preparation = _continue_stage(scene, prepared, work, n_procs, *source)
        (work / "in.liggghts").write_text(scene.render(prepared, "produce"))
        conversion = Conversion(_store_writer(scene, params, material, prepared, out, work, work / STORE),
                                beside=usable_cores() > n_procs).start()
        try:
            res = run_liggghts(work, "in.liggghts", n_procs, prepared.production_steps, params.timestep, progress,
                               on_start=None if preparation["ran_here"] else on_start, expected_atoms=n_atoms,
                               what="LIGGGHTS production")
            summary = _convert(scene, params, material, prepared, res, guard, out, work, preparation, conversion)
        except BaseException as exc:
            conversion.abandon()  # a no-op after a finished conversion
            # an unreadable dump of this run is a failed run, not bad input
            err = DemRunError(f"LIGGGHTS output unreadable: {exc}") if isinstance(exc, DemInputError) else exc
            if conversion.left_open or disk_full(exc, free_bytes(out), DISK_FULL_BYTES):
                # HDF5 cannot close the conversion's file on a full disk and crashes in its finalisers
                err.exit_immediately = True
            if err is exc:
                raise
            raise err from exc
        # the store is checked in work/ and takes OUT/run.h5's place only if it passes
        summary["energy_checks"] = check_energies(work / STORE, material, prepared.ke_ref,
                                                  preparation["preparation_final_ke_J"], scene.preparation_ends_at_rest)
        if not summary["energy_checks"]["passed"]:
            raise DemRunError(f"{summary['energy_checks']['reason']} (its store: {work / STORE})")
        os.replace(work / STORE, out / STORE)
        store_mod.write_sidecar(out / STORE)
        if not keep_dumps:
            for name in ("traj.dump", "contacts.dump", "wall.dump"):
                (work / name).unlink(missing_ok=True)
        (out / "FAILED").unlink(missing_ok=True)
        if previous.exists():
            shutil.rmtree(previous)
        _status(out, state="complete", started_utc=started, store_sha256=sha256_file(out / STORE), **summary)
    except BaseException as exc:
        msg = _record_failure(exc, scene, out, work, started)
        if isinstance(exc, (DemRunError, DemInputError, KeyboardInterrupt)):
            raise
        raise _as_project_error(exc, msg) from exc
    return summary


def _record_failure(exc: BaseException, scene, out: Path, work: Path, started: str):
    """Write the failed status and OUT/FAILED (on a full disk after deleting this run's raw dumps);
    return the one-line message (a project error's own message is amended to name a full disk)."""
    free = free_bytes(out)
    msg = _failure_message(exc, out, free)
    if msg != (" ".join(str(exc).split()) or type(exc).__name__) and isinstance(exc, (DemRunError, DemInputError)):
        exc.args = (msg,)  # the one line the CLI prints names the full disk
    if "disk full" in msg:
        for name in ("traj.dump", "contacts.dump", "wall.dump"):  # this run's, useless after the failure
            with contextlib.suppress(OSError):
                (work / name).unlink()
    try:
        _status(out, state="failed", scene=scene.name, started_utc=started, error=msg,
                previous_store_intact=(out / STORE).exists())
        (out / "FAILED").write_text(msg + "\n")
    except OSError:
        pass  # the original error is what the user must see; the status stays as it was
    return msg


def _as_project_error(exc: BaseException, msg: str) -> BaseException:
    if isinstance(exc, ValueError):
        return DemInputError(msg)
    err = DemRunError(msg if "disk full" in msg else f"{type(exc).__name__}: {msg}")
    if getattr(exc, "exit_immediately", False):
        err.exit_immediately = True
    return err


def _thermo_table(prepared, res: LiggghtsResult) -> dict:
    if not res.thermo:
        return {}
    header, rows = res.thermo[-1]  # production is the last run
    arr = np.asarray(rows, float).reshape(-1, len(header))
    names = {"Step": ("step", ""), "Atoms": ("atoms", ""), "KinEng": ("ke", "J"), "CPU": ("cpu", "s")}
    out = {}
    extra = iter(prepared.thermo)
    for j, h in enumerate(header):
        if h in names:
            name, unit = names[h]
        else:
            _, name, unit = next(extra)
        out[name] = (arr[:, j].astype(np.int64) if name in ("step", "atoms") else arr[:, j], unit)
    return out


def _final_ke(thermo: list) -> float:
    """Kinetic energy (J) at the last thermo line of a run (NaN without one): the preparation's."""
    if not thermo or not thermo[-1][1]:
        return float("nan")
    header, rows = thermo[-1]
    return float(rows[-1][header.index("KinEng")]) if "KinEng" in header else float("nan")


def _store_writer(scene, params, material, prepared, out: Path, work: Path, target: Path | None = None):
    """``write(finished, late)`` of the case's run store (``target``, default ``OUT/run.h5``) from
    its production dumps (see :class:`dem_cases.conversion.Conversion`)."""
    wall_types = [k + 1 for k, r in enumerate(prepared.roles) if r != "particle"]
    tangential_force = material.contact.tangential_model.force
    friction = dict(particle=material.contact.friction if tangential_force else 0.0,
                    wall=material.wall.friction if tangential_force else 0.0,
                    wall_types=wall_types)

    def write(finished, late):
        return store_mod.write_store(
            target or out / STORE, scene=scene.name, attrs={}, box_lo=prepared.box_lo, box_hi=prepared.box_hi,
            periodic=prepared.periodic, timestep=params.timestep, atoms_dump=work / "traj.dump",
            contacts_dump=work / "contacts.dump",
            wall_dump=(work / "wall.dump") if prepared.wall_contacts else None,
            friction=friction, profiles=prepared.profiles, container=prepared.container,
            finished=finished, late=late, sidecar=target is None,  # a store checked in work/ gets them once moved
            forces=AppliedForces(material, params.timestep, np.asarray(prepared.box_hi) - np.asarray(prepared.box_lo),
                                 prepared.periodic, gravity=prepared.attrs.get("gravity")))
    return write


def _convert(scene, params, material, prepared, res, guard, out: Path, work: Path, preparation: dict,
             conversion: Conversion) -> dict:
    thermo = _thermo_table(prepared, res)
    # LIGGGHTS time this case spent: its production, and its preparation unless it reused one
    wall = res.wall_time_s + (preparation["wall_time_s"] if preparation["ran_here"] else 0.0)
    loop = res.loop_time_s + (preparation["loop_time_s"] if preparation["ran_here"] else 0.0)
    prep_record = {k: preparation[k] for k in ("key", "reused", "shared_in", "wall_time_s", "loop_time_s", "steps",
                                               "continued_from", "continued_from_params") if k in preparation}
    if thermo:
        t = thermo["step"][0] * params.timestep
        series = {k: thermo[v][0] for k, v in prepared.steady_series.items()}
        verdict = steady.assess(t, series, prepared.ke_ref)
        if verdict["verdict"] == "steady":
            verdict["steady_since_s"] = steady.steady_since(t, series, prepared.ke_ref, verdict=verdict)
    else:
        verdict = dict(verdict="not_reached", reached=False, reason="no thermo output")
    attrs = dict(
        params=json.dumps(params.to_dict(), default=float), material=json.dumps(material.to_dict()),
        material_source=material.source, liggghts_version=res.version, wall_time_s=wall, loop_time_s=loop,
        n_procs=res.n_procs, preparation=json.dumps(prep_record, default=float), steady_state=json.dumps(verdict, default=float),
        timestep_guard=json.dumps(guard, default=float), scene_attrs=json.dumps(prepared.attrs, default=float),
        production_steps=prepared.production_steps, dump_every=prepared.dump_every,
        preparation_final_ke_J=preparation["preparation_final_ke_J"],
        environment=json.dumps(environment()),
    )
    target = work / STORE  # checked there first (dem_cases.energy_checks), then moved to OUT
    # the conversion's time on the case's path: all of it after LIGGGHTS, or what was left of it
    t0 = time.perf_counter()
    summary = conversion.finish(attrs, thermo)
    check = store_mod.verify_with_mdanalysis(target, work / "traj.dump", params.timestep)
    convert_s = time.perf_counter() - t0
    return dict(store=str(out / STORE), scene=scene.name, n_frames=summary["n_frames"], n_atoms=summary["n_atoms"],
                n_contacts=summary["n_contacts"], n_wall_contacts=summary["n_wall_contacts"],
                wall_time_s=wall, loop_time_s=loop, convert_time_s=convert_s,
                convert_beside_liggghts=conversion.beside, convert_thread_cpu_s=conversion.thread_cpu_s,
                production_wall_time_s=res.wall_time_s, preparation=prep_record,
                timestep_s=params.timestep, steps=res.steps_run, n_procs=res.n_procs,
                steady_state=verdict["verdict"], steady_state_reached=verdict["reached"],
                coulomb_cap=summary["coulomb_cap"], verification=check,
                store_bytes=target.stat().st_size)
