"""cg_fields_3d: density + momentum + kinetic stress of 10⁵ particles on a 64³ grid, Lucy cutoff 2 d.

Ours: ``coarse.CoarseGrainer``, one core, reading and compile excluded (warm-up), two rows:

- ``lucy`` with ``cell`` sampling: the tensor-product Lucy kernel, exact cell averages; its support
  is the cube of side 2c, (2c/h)³ grid points per particle;
- ``lucy_radial`` with ``node`` sampling: the spherical Lucy kernel at the nodes (MercuryCG's Lucy);
  its support is the ball of radius c, (4/3)π(c/h)³ grid points per particle (π/6 of the cube).

The value is seconds per frame for the same fields, grid and smoothing (cutoff) — the same-task
figure. Kernel values per second are given beside it with the support they count (a larger support
counts more values for the same smoothing, so rates of different supports do not compare).
Baseline, timed in the same run: numpy binning of the same data (``np.bincount`` of mass,
momentum and, in a second pass, m(v−V)⊗(v−V) into the cell holding each particle centre).
MercuryCG (whole runs: reading, computing, writing) was measured side by side on this machine on
the date in :data:`benchmarks._cg_case.MERCURYCG`; the commands and the table are in docs/performance.md (make bench
cannot build MercuryCG: it keeps that figure as a stated constant, never as a measurement of its own).
Target: ≤ 0.25 s per frame on one core (``meets_target_cpu`` judges the process CPU time).
Tiny mode (``run(tiny=True)``): 2000 particles on a 16³ grid, one timed call.
"""
from __future__ import annotations

import math

import numpy as np

from benchmarks._cg_case import (CUTOFF_DIAMETERS, DIAMETER, GRID, N_PARTICLES, cell_index, make_case,
                                 row_fields)
from benchmarks.timing import measure, memory_bandwidth_gb_s, protocol, record
from coarse.fields import CoarseGrainer, Particles
from coarse.grid import Domain, Grid
from coarse.kernels import Kernel

TARGET_S = 0.25
FIELDS = ("density", "momentum", "velocity", "kinetic_stress")
VARIANTS = (("lucy", "cell"), ("lucy_radial", "node"))


def _numpy_binning(case, grid_cells=GRID):
    n = grid_cells ** 3
    idx = cell_index(case["position"], case["length"], grid_cells)
    m, v = case["mass"], case["velocity"]
    rho = np.bincount(idx, m, n)
    j = np.stack([np.bincount(idx, m * v[:, a], n) for a in range(3)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        V = np.where(rho[:, None] > 0, j / rho[:, None], 0.0)
    dv = v - V[idx]
    sk = np.stack([np.bincount(idx, m * dv[:, a] * dv[:, b], n) for a, b in
                   ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))], axis=1)
    return rho, j, sk


def support_points(kernel: Kernel, h: float) -> tuple[float, str]:
    """Grid points one particle's kernel reaches (cell width h, m) and the name of its support."""
    c = kernel.cutoff / h
    if kernel.radial:
        return 4.0 / 3.0 * math.pi * c ** 3, "ball of radius c: (4/3) pi (c/h)^3 points"
    return (2.0 * c) ** 3, "cube of side 2c: (2c/h)^3 points"


def setup(n=None, grid_cells=GRID, seed=1, kernel="lucy", sampling="cell"):
    """The grainer and particles of the benchmark (``n`` particles at the same density)."""
    case = make_case(seed, n or N_PARTICLES)
    L = case["length"]
    dom = Domain((0, 0, 0), (L, L, L), (True, True, True))
    grid = Grid(dom, "volume", (0, 1, 2), (grid_cells,) * 3, sampling=sampling)
    cg = CoarseGrainer(grid, Kernel(kernel, CUTOFF_DIAMETERS * DIAMETER), fields=FIELDS)
    particles = Particles(case["position"], case["velocity"], case["mass"], case["radius"])
    return case, cg, particles


def run(tiny: bool = False) -> list[dict]:
    n, cells = (2000, 16) if tiny else (N_PARTICLES, GRID)
    rows = []
    base = None
    bandwidth = memory_bandwidth_gb_s(1 << 24 if tiny else 1 << 29)
    for kernel, sampling in VARIANTS:
        case, cg, particles = setup(n, cells, kernel=kernel, sampling=sampling)
        if base is None:
            base = measure(lambda: _numpy_binning(case, cells), **protocol(tiny))
        ours = measure(lambda: cg.compute(particles), **protocol(tiny))
        two = measure(lambda: CoarseGrainer(cg.grid, cg.kernel, fields=FIELDS, threads=2).compute(particles),
                      **protocol(tiny))
        per_particle, support = support_points(cg.kernel, case["length"] / cells)
        evals = 2 * per_particle * len(case["mass"])  # both passes
        # a node update: one grid value += weight x particle value (4 of density + momentum, 6 of the
        # kinetic stress per node); from memory it would read and write 8 bytes each
        updates = per_particle * len(case["mass"]) * (4 + 6)
        memory_bound_s = 16 * updates / (bandwidth * 1e9)
        rows.append(record(
            f"cg_fields_3d density+momentum+kinetic_stress ({kernel}, {sampling})", "s/frame", ours["median_s"],
            "numpy bincount binning (no kernel)", base["median_s"], higher_is_better=False,
            n_particles=len(case["mass"]), grid=f"{cells}^3", cutoff_m=cg.kernel.cutoff,
            **row_fields("particles", kernel, sampling, ours, base, two, TARGET_S),
            support=support, kernel_values_per_frame=evals, kernel_values_per_cpu_s=evals / ours["cpu_median_s"],
            node_updates_per_frame=updates, node_updates_per_cpu_s=updates / ours["cpu_median_s"],
            memory_bandwidth_gb_s=bandwidth, memory_bound_s_per_frame=memory_bound_s,
            cpu_over_memory_bound=ours["cpu_median_s"] / memory_bound_s,
            note="value: compute only, in-process (no reading, start-up or writing); ratio = baseline time / ours "
                 "(< 1: slower than binning, which smooths nothing); whole runs against MercuryCG: "
                 "mercurycg_/dcw_whole_run_cpu_s_per_frame, docs/performance.md"))
    return rows
