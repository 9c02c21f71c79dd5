"""Timing shared by every benchmark: warm-up, then the median and spread of repeated runs."""
from __future__ import annotations

import os
import platform
import statistics
import time


def measure(fn, repeat: int = 5, warmup: int = 1) -> dict:
    """Call ``fn()`` ``warmup`` times untimed, then ``repeat`` times; wall seconds per call."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "spread_s": max(times) - min(times), "repeat": repeat}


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
            "baseline_value": baseline_value, "ratio": ratio, "machine": machine(), **extra}
