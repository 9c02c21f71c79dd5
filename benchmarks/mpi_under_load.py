"""MPI ranks on a machine that is not idle: one small shear wave on 1 rank, on 2 ranks polling (Open
MPI's default) and on 2 ranks yielding (``OMPI_MCA_mpi_yield_when_idle=1``), first with nothing
else started by the benchmark, then beside two busy processes (pure-Python loops, one per core of
the 2-core test machine: a stated background load).

Each point is one real LIGGGHTS run (``dem_cases.runner.run_dem``, the ``shear_wave`` scene, small,
seed 1, transverse) in a temporary directory; the three configurations alternate, twice each, and a
point is the median of the two (a run at 2 ranks polling under load costs minutes: not five).
The waiting mode is set explicitly in each run's environment (``0`` or ``1``), which the product
keeps as given, so the rule of ``dem_cases.runner.mpi_environment`` does not pick it here. Each row
also says the runnable processes seen before its runs (``busy_cores``): "idle" means that nothing
was started by the benchmark, and the row shows what else was running.

Rows: per load and configuration, the wall time of the run (s) against 1 rank's in the same load;
ratio > 1 means faster than one rank. Tiny: a 125-particle packing with a short ring-down, one run
per configuration and load.
"""
from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.timing import record
from dem_cases.runner import YIELD_VARIABLE, busy_cores, run_dem, usable_cores
from dem_cases.scenes import get_scene

HERE = Path(__file__).resolve().parent
#: configuration name -> (ranks, the waiting mode set in the environment)
CONFIGS = {"1 rank": (1, "0"), "2 ranks, polling": (2, "0"), "2 ranks, yielding": (2, "1")}
LOADS = {"idle": 0, "two busy processes": 2}
REPEAT = 2
TINY = dict(duration=0.005, n_frames=2, n_particles=125, modes="1", compress_time=0.01, relax_time=0.05)


@contextlib.contextmanager
def background_load(n: int):
    """``n`` busy pure-Python processes for the duration of the block (killed after it)."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        time.sleep(0.5 if n else 0.0)  # let them reach the run queue before a reading of it
        yield
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()


@contextlib.contextmanager
def waiting_mode(value: str):
    """Open MPI's waiting mode for the runs inside the block; the caller's own setting restored after."""
    before = os.environ.get(YIELD_VARIABLE)
    os.environ[YIELD_VARIABLE] = value
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(YIELD_VARIABLE, None)
        else:
            os.environ[YIELD_VARIABLE] = before


def one_run(n_procs: int, mode: str, tiny: bool) -> dict:
    """One small shear wave at ``n_procs`` ranks with the waiting mode ``mode``: wall and loop time (s)."""
    scene = get_scene("shear_wave")
    params, material = scene.make_params(TINY if tiny else {}, "small")
    with tempfile.TemporaryDirectory(prefix="dcw-mpi-load-") as d, waiting_mode(mode):
        t0 = time.perf_counter()
        summary = run_dem(scene, params, material, Path(d) / "case", n_procs=n_procs, progress=False,
                          allow_oversubscribe=n_procs > usable_cores())
        wall = time.perf_counter() - t0
    return {"wall_s": wall, "liggghts_loop_s": float(summary.get("loop_time_s") or 0.0)}


def run(tiny: bool = False, out_dir: Path = HERE) -> list[dict]:
    repeat = 1 if tiny else REPEAT
    rows = []
    for load, n_busy in LOADS.items():
        with background_load(n_busy):
            busy = busy_cores()
            runs = {name: [] for name in CONFIGS}
            for _ in range(repeat):  # alternated: a drift of the machine's load spreads over all three
                for name, (n_procs, mode) in CONFIGS.items():
                    runs[name].append(one_run(n_procs, mode, tiny))
        one_rank = statistics.median(r["wall_s"] for r in runs["1 rank"])
        for name, (n_procs, mode) in CONFIGS.items():
            walls = [r["wall_s"] for r in runs[name]]
            rows.append(record(f"mpi_under_load[{load},{name}]", "s", statistics.median(walls),
                               "1 rank, same load", one_rank, False, n_procs=n_procs,
                               waiting_mode=f"{YIELD_VARIABLE}={mode}", background_processes=n_busy,
                               busy_cores_seen=busy, cores=usable_cores(), walls_s=walls,
                               liggghts_loop_s=[r["liggghts_loop_s"] for r in runs[name]],
                               spread_s=max(walls) - min(walls), repeat=repeat,
                               repeat_note="one real DEM run per point, up to minutes under load"))
    return rows
