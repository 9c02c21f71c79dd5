"""Timing shared by every benchmark: warm-up, then the median and spread of repeated runs.

Every call is timed twice, by the wall clock (``time.perf_counter``) and by the CPU time of this
process (``time.process_time``): the benchmark machine has 2 cores shared with other work, so the
wall clock also counts the time spent waiting for a core, and the CPU time is the steadier figure
of the two (it still grows somewhat under load: caches and memory bandwidth are shared too).
"""
from __future__ import annotations

import os
import platform
import statistics
import time

#: item 1 of the benchmark issue: the median of at least this many timed runs, after a warm-up
MIN_REPEAT = 5


def measure(fn, repeat: int = MIN_REPEAT, warmup: int = 1) -> dict:
    """Call ``fn()`` ``warmup`` times untimed, then ``repeat`` times; seconds per call.

    Returns the wall-clock ``median_s``, ``min_s``, ``max_s``, ``spread_s`` (max − min) and the
    same for the process CPU time (``cpu_median_s`` …), with ``repeat`` and ``warmup``.
    """
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeat):
        c0 = time.process_time()
        t0 = time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return {"median_s": statistics.median(wall), "min_s": min(wall), "max_s": max(wall),
            "spread_s": max(wall) - min(wall), "cpu_median_s": statistics.median(cpu), "cpu_min_s": min(cpu),
            "cpu_max_s": max(cpu), "cpu_spread_s": max(cpu) - min(cpu), "repeat": repeat, "warmup": warmup}


def protocol(tiny: bool, repeat: int = MIN_REPEAT, warmup: int = 1) -> dict:
    """The ``measure`` arguments of a module: its own protocol, or one untimed-warm-up-free call
    in tiny mode (``python -m benchmarks.run --tiny``: the rows are checked, not the numbers)."""
    return {"repeat": 1, "warmup": 0} if tiny else {"repeat": repeat, "warmup": warmup}


def timing_fields(m: dict, prefix: str = "") -> dict:
    """The fields of a :func:`measure` result that a results.json row carries (``prefix`` for a baseline)."""
    return {f"{prefix}{k}": m[k] for k in ("spread_s", "min_s", "max_s", "cpu_median_s", "cpu_spread_s", "repeat")}


def shown_path(path) -> str:
    """A written file's path as results.json names it: relative to the repository where it lies inside."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    try:
        return str(Path(path).resolve().relative_to(root))
    except ValueError:
        return str(path)


def machine() -> str:
    """One line naming the machine the numbers were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def record(name: str, unit: str, value: float, baseline_name: str | None, baseline_value: float | None,
           higher_is_better: bool, **extra) -> dict:
    """One benchmark result in the shared results.json schema; ratio = how many times better ours is."""
    ratio = None
    if baseline_value:
        ratio = value / baseline_value if higher_is_better else baseline_value / value
    return {"name": name, "unit": unit, "value": value, "baseline_name": baseline_name,
            "baseline_value": baseline_value, "ratio": ratio, "machine": machine(),
            "higher_is_better": bool(higher_is_better), **extra}


def memory_bandwidth_gb_s(nbytes: int = 1 << 29, repeat: int = 3) -> float:
    """This machine's memory bandwidth now, GB/s: a numpy copy of ``nbytes`` (far beyond the
    caches), counted as the bytes read plus the bytes written, median of ``repeat`` copies."""
    import numpy as np

    a = np.ones(nbytes // 8)
    b = np.empty_like(a)
    np.copyto(b, a)  # the pages touched once before timing
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.copyto(b, a)
        times.append(time.perf_counter() - t0)
    return 2 * a.nbytes / statistics.median(times) / 1e9
