"""cg_contact_stress_3d: contact stress of ~3×10⁵ contacts on a 64³ grid, Lucy cutoff 2 d.

Ours: ``coarse.CoarseGrainer`` contact stress (line integral of the cell-averaged kernel along each
branch vector, Gauss–Legendre in s with 2 + ⌈2 |b_a|/h⌉ nodes), one core, reading and compile
excluded. Target (issue 4): ≤ 1.5 s per frame. Baseline in the same run: numpy binning of f⊗b at
the contact midpoint (``np.bincount``, 9 components) — the per-atom-virial binning of the built-ins.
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
from coarse.fields import CoarseGrainer, Contacts, Particles
from coarse.grid import Domain, Grid
from coarse.kernels import Kernel

TARGET_S = 1.5


def _numpy_binning(case):
    n = GRID ** 3
    mid = case["position_i"] - 0.5 * case["branch"]
    idx = cell_index(mid, case["length"])
    fb = np.einsum("ni,nj->nij", case["force"], case["branch"]).reshape(-1, 9)
    return np.stack([np.bincount(idx, fb[:, k], n) for k in range(9)], axis=1)


def run() -> list[dict]:
    case = make_case()
    L = case["length"]
    dom = Domain((0, 0, 0), (L, L, L), (True, True, True))
    grid = Grid(dom, "volume", (0, 1, 2), (GRID, GRID, GRID))
    kernel = Kernel("lucy", CUTOFF_DIAMETERS * DIAMETER)
    cg = CoarseGrainer(grid, kernel, fields=("contact_stress",))
    contacts = Contacts(case["position_i"], case["position_j"], case["force"])
    # a handful of particles only: the frame needs some, their cost is not what is timed here
    few = Particles(case["position"][:10], case["velocity"][:10], case["mass"][:10], case["radius"][:10])
    ours = measure(lambda: cg._contact_stress(contacts, None), repeat=3, warmup=1)
    base = measure(lambda: _numpy_binning(case), repeat=3, warmup=1)
    ours_cpu = _cpu(lambda: cg._contact_stress(contacts, None))
    cg2 = CoarseGrainer(grid, kernel, fields=("contact_stress",), threads=2)
    two = measure(lambda: cg2._contact_stress(contacts, None), repeat=2, warmup=1)
    base_cpu = _cpu(lambda: _numpy_binning(case))
    cg.compute(few, contacts)  # the public path runs too
    h = L / GRID
    blen = np.abs(case["branch"]).mean(axis=0)
    per_contact = np.prod([(2 * kernel.cutoff + b) / h for b in blen])
    n_c = len(case["force"])
    return [record("cg_contact_stress_3d contact stress", "s/frame", ours["median_s"],
                   "numpy bincount of f(x)b at midpoints (no kernel)", base["median_s"], higher_is_better=False,
                   target_s=TARGET_S, meets_target=ours["median_s"] <= TARGET_S, n_contacts=n_c, grid=f"{GRID}^3",
                   cutoff_m=kernel.cutoff, spread_s=ours["spread_s"],
                   line_integrals_per_s=float(per_contact * n_c / ours["median_s"]), cpu_s=ours_cpu,
                   baseline_cpu_s=base_cpu, meets_target_cpu=ours_cpu <= TARGET_S,
                   line_integrals_per_cpu_s=float(per_contact * n_c / ours_cpu), load_average_1min=os.getloadavg()[0],
                   wall_s_2_threads=two["median_s"],
                   note="ratio = baseline time / ours (< 1: ours is slower than binning, which smooths nothing)")]
