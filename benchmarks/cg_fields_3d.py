"""cg_fields_3d: density + momentum + kinetic stress of 10⁵ particles on a 64³ grid, Lucy cutoff 2 d.

Ours: ``coarse.CoarseGrainer`` (compiled tensor-product kernel, exact cell averages, two-pass
kinetic stress with V at the grid point), one core, reading excluded, compile excluded (warm-up).
Target (issue 4): ≤ 0.25 s per frame. Baseline, timed in the same run: a straightforward numpy
binning of the same data (``np.bincount`` of mass, momentum and, in a second pass, m(v−V)⊗(v−V)
into the cell holding each particle centre) — what the built-in binning tools compute.
"""
from __future__ import annotations

import os
import time

import numpy as np

from benchmarks._cg_case import CUTOFF_DIAMETERS, DIAMETER, GRID, cell_index, make_case
from benchmarks.timing import measure, record


def _cpu(fn, repeat=3):
    """Least CPU time of one call (s): on a shared machine the wall clock also counts waiting."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best
from coarse.fields import CoarseGrainer, Particles
from coarse.grid import Domain, Grid
from coarse.kernels import Kernel

TARGET_S = 0.25


def _numpy_binning(case):
    n = GRID ** 3
    idx = cell_index(case["position"], case["length"])
    m, v = case["mass"], case["velocity"]
    rho = np.bincount(idx, m, n)
    j = np.stack([np.bincount(idx, m * v[:, a], n) for a in range(3)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        V = np.where(rho[:, None] > 0, j / rho[:, None], 0.0)
    dv = v - V[idx]
    sk = np.stack([np.bincount(idx, m * dv[:, a] * dv[:, b], n) for a, b in
                   ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))], axis=1)
    return rho, j, sk


def run() -> list[dict]:
    case = make_case()
    L = case["length"]
    dom = Domain((0, 0, 0), (L, L, L), (True, True, True))
    grid = Grid(dom, "volume", (0, 1, 2), (GRID, GRID, GRID))
    kernel = Kernel("lucy", CUTOFF_DIAMETERS * DIAMETER)
    cg = CoarseGrainer(grid, kernel, fields=("density", "momentum", "velocity", "kinetic_stress"))
    particles = Particles(case["position"], case["velocity"], case["mass"], case["radius"])
    ours = measure(lambda: cg.compute(particles), repeat=3, warmup=1)
    base = measure(lambda: _numpy_binning(case), repeat=3, warmup=1)
    ours_cpu = _cpu(lambda: cg.compute(particles))
    cg2 = CoarseGrainer(grid, kernel, fields=cg.fields, threads=2)
    two = measure(lambda: cg2.compute(particles), repeat=3, warmup=1)
    base_cpu = _cpu(lambda: _numpy_binning(case))
    # cells a particle's kernel reaches (support 2c wide per axis): each is one kernel value,
    # evaluated in both passes
    h = L / GRID
    per_particle = (2 * kernel.cutoff / h) ** 3
    evals = 2 * per_particle * len(case["mass"])
    return [record("cg_fields_3d density+momentum+kinetic_stress", "s/frame", ours["median_s"],
                   "numpy bincount binning (no kernel)", base["median_s"], higher_is_better=False,
                   target_s=TARGET_S, meets_target=ours["median_s"] <= TARGET_S, n_particles=len(case["mass"]),
                   grid=f"{GRID}^3", cutoff_m=kernel.cutoff, spread_s=ours["spread_s"],
                   kernel_values_per_s=evals / ours["median_s"], cpu_s=ours_cpu, baseline_cpu_s=base_cpu,
                   meets_target_cpu=ours_cpu <= TARGET_S, kernel_values_per_cpu_s=evals / ours_cpu,
                   load_average_1min=os.getloadavg()[0], wall_s_2_threads=two["median_s"],
                   note="ratio = baseline time / ours (< 1: ours is slower than binning, which smooths nothing)")]
