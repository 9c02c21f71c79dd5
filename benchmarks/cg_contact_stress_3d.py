"""cg_contact_stress_3d: contact stress of ~3×10⁵ contacts on a 64³ grid, Lucy cutoff 2 d.

Ours: ``coarse.CoarseGrainer`` contact stress (the kernel's line integral along each branch
vector, Gauss–Legendre in s with 2 + ⌈2 |b_a|/h⌉ nodes), one core, reading and compile excluded,
two rows as in ``cg_fields_3d``: ``lucy`` with cell averages (support: the box of 2c + |b_a| per
axis around the branch) and ``lucy_radial`` at the nodes (support: the capsule of radius c around
the branch, ≈ π/6 of that box). The value is seconds per frame (the same-task figure); line
integrals per second are given beside it with the support they count. Baseline in the same run:
numpy binning of f⊗b at the contact midpoint (``np.bincount``, 9 components). MercuryCG's whole
runs with contacts, measured side by side (docs/performance.md), are carried as the stated
constants of :data:`benchmarks._cg_case.MERCURYCG`. Target: ≤ 1.5 s per frame on one core (CPU).
Tiny mode (``run(tiny=True)``): 2000 particles' contacts on a 16³ grid, one timed call.
"""
from __future__ import annotations

import math

import numpy as np

from benchmarks._cg_case import (CUTOFF_DIAMETERS, DIAMETER, GRID, N_PARTICLES, cell_index, make_case,
                                 row_fields)
from benchmarks.timing import measure, protocol, record
from coarse.fields import CoarseGrainer, Contacts, Particles
from coarse.grid import Domain, Grid
from coarse.kernels import Kernel

TARGET_S = 1.5
VARIANTS = (("lucy", "cell"), ("lucy_radial", "node"))


def _numpy_binning(case, grid_cells=GRID):
    n = grid_cells ** 3
    mid = case["position_i"] - 0.5 * case["branch"]
    idx = cell_index(mid, case["length"], grid_cells)
    fb = np.einsum("ni,nj->nij", case["force"], case["branch"]).reshape(-1, 9)
    return np.stack([np.bincount(idx, fb[:, k], n) for k in range(9)], axis=1)


def setup(n=None, grid_cells=GRID, seed=1, contact_distance=1.1, kernel="lucy", sampling="cell"):
    case = make_case(seed, n or N_PARTICLES, contact_distance=contact_distance)
    L = case["length"]
    dom = Domain((0, 0, 0), (L, L, L), (True, True, True))
    grid = Grid(dom, "volume", (0, 1, 2), (grid_cells,) * 3, sampling=sampling)
    cg = CoarseGrainer(grid, Kernel(kernel, CUTOFF_DIAMETERS * DIAMETER), fields=("contact_stress",))
    contacts = Contacts(case["position_i"], case["position_j"], case["force"])
    return case, cg, contacts


def line_integrals(case, cg) -> tuple[float, str]:
    """Contact–grid-point pairs a frame evaluates, and the name of the support counted."""
    h = case["length"] / cg.grid.shape[0]
    blen = np.abs(case["branch"]).mean(axis=0)
    box = float(np.prod([(2 * cg.kernel.cutoff + b) / h for b in blen]) * len(case["force"]))
    if cg.kernel.radial:
        return box * math.pi / 6, "capsule of radius c around the branch (~pi/6 of the box 2c + |b_a| per axis)"
    return box, "box of 2c + |b_a| per axis around the branch"


def run(tiny: bool = False) -> list[dict]:
    n, cells = (2000, 16) if tiny else (N_PARTICLES, GRID)
    rows = []
    base = None
    for kernel, sampling in VARIANTS:
        case, cg, contacts = setup(n, cells, kernel=kernel, sampling=sampling)
        if base is None:
            base = measure(lambda: _numpy_binning(case, cells), **protocol(tiny))
        ours = measure(lambda: cg._contact_stress(contacts, None), **protocol(tiny))
        cg2 = CoarseGrainer(cg.grid, cg.kernel, fields=("contact_stress",), threads=2)
        two = measure(lambda: cg2._contact_stress(contacts, None), **protocol(tiny))
        # the public path runs too (a handful of particles: their cost is not what is timed here)
        few = Particles(case["position"][:10], case["velocity"][:10], case["mass"][:10], case["radius"][:10])
        cg.compute(few, contacts)
        evals, support = line_integrals(case, cg)
        rows.append(record(
            f"cg_contact_stress_3d contact stress ({kernel}, {sampling})", "s/frame", ours["median_s"],
            "numpy bincount of f(x)b at midpoints (no kernel)", base["median_s"], higher_is_better=False,
            n_contacts=len(case["force"]), grid=f"{cells}^3", cutoff_m=cg.kernel.cutoff,
            **row_fields("contacts", kernel, sampling, ours, base, two, TARGET_S),
            support=support, line_integrals_per_frame=evals, line_integrals_per_cpu_s=evals / ours["cpu_median_s"],
            note="value: contact stress only, in-process; ratio = baseline time / ours (< 1: slower than binning, "
                 "which smooths nothing); whole runs against MercuryCG (all fields with contacts): "
                 "mercurycg_/dcw_whole_run_cpu_s_per_frame, docs/performance.md"))
    return rows
