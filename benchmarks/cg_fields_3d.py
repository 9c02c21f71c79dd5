"""cg_fields_3d: density + momentum + kinetic stress of 10⁵ particles on a 64³ grid, Lucy cutoff 2 d.

Ours: ``coarse.CoarseGrainer`` (compiled tensor-product kernel, exact cell averages, two-pass
kinetic stress with V at the grid point), one core, reading excluded, compile excluded (warm-up).
Target (issue 4): ≤ 0.25 s per frame on one core; ``meets_target_cpu`` judges the process CPU time
(the wall clock of a shared 2-core machine also counts waiting for a core). Baseline, timed in the
same run: a straightforward numpy binning of the same data (``np.bincount`` of mass, momentum and,
in a second pass, m(v−V)⊗(v−V) into the cell holding each particle centre) — what the built-in
binning tools compute. Kernel evaluations: the particle–cell weights of both passes (a particle's
support is 2c wide per axis), to compare with MercuryCG's ~4×10⁷ per second on one core.
"""
from __future__ import annotations

import os

import numpy as np

from benchmarks._cg_case import CUTOFF_DIAMETERS, DIAMETER, GRID, N_PARTICLES, cell_index, make_case
from benchmarks.timing import measure, record, timing_fields
from coarse.fields import CoarseGrainer, Particles
from coarse.grid import Domain, Grid
from coarse.kernels import Kernel

TARGET_S = 0.25
MERCURY_EVALS_PER_S = 4e7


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


def setup(n=None, grid_cells=GRID, seed=1):
    """The grainer and particles of the benchmark (``n`` particles at the same density; the grid
    keeps the cell width of the 10⁵/64³ case when ``grid_cells`` is None)."""
    case = make_case(seed, n or N_PARTICLES)
    L = case["length"]
    dom = Domain((0, 0, 0), (L, L, L), (True, True, True))
    grid = Grid(dom, "volume", (0, 1, 2), (grid_cells,) * 3)
    kernel = Kernel("lucy", CUTOFF_DIAMETERS * DIAMETER)
    cg = CoarseGrainer(grid, kernel, fields=("density", "momentum", "velocity", "kinetic_stress"))
    particles = Particles(case["position"], case["velocity"], case["mass"], case["radius"])
    return case, cg, particles


def run() -> list[dict]:
    case, cg, particles = setup()
    L = case["length"]
    ours = measure(lambda: cg.compute(particles))
    base = measure(lambda: _numpy_binning(case))
    cg2 = CoarseGrainer(cg.grid, cg.kernel, fields=cg.fields, threads=2)
    two = measure(lambda: cg2.compute(particles))
    # cells a particle's kernel reaches (support 2c wide per axis): each is one kernel value,
    # evaluated in both passes
    h = L / GRID
    per_particle = (2 * cg.kernel.cutoff / h) ** 3
    evals = 2 * per_particle * len(case["mass"])
    return [record("cg_fields_3d density+momentum+kinetic_stress", "s/frame", ours["median_s"],
                   "numpy bincount binning (no kernel)", base["median_s"], higher_is_better=False,
                   target_s=TARGET_S, meets_target=ours["median_s"] <= TARGET_S,
                   meets_target_cpu=ours["cpu_median_s"] <= TARGET_S, n_particles=len(case["mass"]),
                   grid=f"{GRID}^3", cutoff_m=cg.kernel.cutoff, **timing_fields(ours),
                   baseline_cpu_median_s=base["cpu_median_s"], ratio_cpu=base["cpu_median_s"] / ours["cpu_median_s"],
                   kernel_values_per_frame=evals, kernel_values_per_s=evals / ours["median_s"],
                   kernel_values_per_cpu_s=evals / ours["cpu_median_s"], mercurycg_values_per_s=MERCURY_EVALS_PER_S,
                   ratio_vs_mercurycg_cpu=evals / ours["cpu_median_s"] / MERCURY_EVALS_PER_S,
                   load_average_1min=os.getloadavg()[0], wall_s_2_threads=two["median_s"],
                   cpu_s_2_threads=two["cpu_median_s"],
                   note="ratio = baseline time / ours (< 1: ours is slower than binning, which smooths nothing)")]
