"""cg_contact_stress_3d: contact stress of ~3×10⁵ contacts on a 64³ grid, Lucy cutoff 2 d.

Ours: ``coarse.CoarseGrainer`` contact stress (line integral of the cell-averaged kernel along each
branch vector, Gauss–Legendre in s with 2 + ⌈2 |b_a|/h⌉ nodes), one core, reading and compile
excluded. Target (issue 4): ≤ 1.5 s per frame on one core (``meets_target_cpu`` judges the process
CPU time). Baseline in the same run: numpy binning of f⊗b at the contact midpoint
(``np.bincount``, 9 components) — the per-atom-virial binning of the built-ins. Line integrals:
contact–cell pairs (the cells of the box 2c + |b_a| wide per axis), against MercuryCG's ~1.2×10⁷
per second on one core.
"""
from __future__ import annotations

import os

import numpy as np

from benchmarks._cg_case import CUTOFF_DIAMETERS, DIAMETER, GRID, N_PARTICLES, cell_index, make_case
from benchmarks.timing import measure, record, timing_fields
from coarse.fields import CoarseGrainer, Contacts, Particles
from coarse.grid import Domain, Grid
from coarse.kernels import Kernel

TARGET_S = 1.5
MERCURY_PER_S = 1.2e7


def _numpy_binning(case):
    n = GRID ** 3
    mid = case["position_i"] - 0.5 * case["branch"]
    idx = cell_index(mid, case["length"])
    fb = np.einsum("ni,nj->nij", case["force"], case["branch"]).reshape(-1, 9)
    return np.stack([np.bincount(idx, fb[:, k], n) for k in range(9)], axis=1)


def setup(n=None, grid_cells=GRID, seed=1, contact_distance=1.1):
    case = make_case(seed, n or N_PARTICLES, contact_distance=contact_distance)
    L = case["length"]
    dom = Domain((0, 0, 0), (L, L, L), (True, True, True))
    grid = Grid(dom, "volume", (0, 1, 2), (grid_cells,) * 3)
    kernel = Kernel("lucy", CUTOFF_DIAMETERS * DIAMETER)
    cg = CoarseGrainer(grid, kernel, fields=("contact_stress",))
    contacts = Contacts(case["position_i"], case["position_j"], case["force"])
    return case, cg, contacts


def line_integrals(case, cg):
    """Contact–cell pairs a frame evaluates (mean box of 2c + |b_a| per axis)."""
    h = case["length"] / cg.grid.shape[0]
    blen = np.abs(case["branch"]).mean(axis=0)
    return float(np.prod([(2 * cg.kernel.cutoff + b) / h for b in blen]) * len(case["force"]))


def run() -> list[dict]:
    case, cg, contacts = setup()
    ours = measure(lambda: cg._contact_stress(contacts, None))
    base = measure(lambda: _numpy_binning(case))
    cg2 = CoarseGrainer(cg.grid, cg.kernel, fields=("contact_stress",), threads=2)
    two = measure(lambda: cg2._contact_stress(contacts, None))
    # the public path runs too (a handful of particles: their cost is not what is timed here)
    few = Particles(case["position"][:10], case["velocity"][:10], case["mass"][:10], case["radius"][:10])
    cg.compute(few, contacts)
    n_c = len(case["force"])
    evals = line_integrals(case, cg)
    return [record("cg_contact_stress_3d contact stress", "s/frame", ours["median_s"],
                   "numpy bincount of f(x)b at midpoints (no kernel)", base["median_s"], higher_is_better=False,
                   target_s=TARGET_S, meets_target=ours["median_s"] <= TARGET_S,
                   meets_target_cpu=ours["cpu_median_s"] <= TARGET_S, n_contacts=n_c, grid=f"{GRID}^3",
                   cutoff_m=cg.kernel.cutoff, **timing_fields(ours),
                   baseline_cpu_median_s=base["cpu_median_s"], ratio_cpu=base["cpu_median_s"] / ours["cpu_median_s"],
                   line_integrals_per_frame=evals, line_integrals_per_s=evals / ours["median_s"],
                   line_integrals_per_cpu_s=evals / ours["cpu_median_s"], mercurycg_per_s=MERCURY_PER_S,
                   ratio_vs_mercurycg_cpu=evals / ours["cpu_median_s"] / MERCURY_PER_S,
                   load_average_1min=os.getloadavg()[0], wall_s_2_threads=two["median_s"],
                   cpu_s_2_threads=two["cpu_median_s"],
                   note="ratio = baseline time / ours (< 1: ours is slower than binning, which smooths nothing)")]
