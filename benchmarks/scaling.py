"""scaling: how the cost of each stage grows with the work, with the fitted exponent, and a figure.

Stages and sizes (each point: median of 5 timed calls after a warm-up, wall and CPU time):

- ``cg_fields_3d`` (density + momentum + kinetic stress) at 10³, 10⁴, 3×10⁴, 10⁵ particles at the
  benchmark's density (packing 0.55) and cell width (the 10⁵ case's 64³ grid: the box and the grid
  grow together, so the work per particle stays the same and linear cost is the expectation);
- ``cg_contact_stress_3d`` at the same sizes (~2.9 contacts per particle);
- contact stress against contacts per particle: 3×10⁴ particles, "contacts" = pairs closer than
  0.9 … 1.3 d (1.6 … 4.8 per particle; longer branches also reach more cells);
- ``fd_step_2d``: one explicit step of (49) through ``continuum.system2d.Field2DSystem`` (the public
  ``stage`` the explicit integrators call; the same set-up as ``benchmarks/fd_step_2d.py``), periodic,
  64² … 1024²; enough steps per timed call that a call lasts ≥ ~20 ms.

The exponent is the least-squares slope of log(CPU time) against log(size) over all sizes
(``exponent``); ``local_exponents`` are the slopes between neighbouring sizes, which show where the
cost departs from linear. Rows: one per stage, ``value`` = fitted exponent, no baseline (``ratio``
None; linear is exponent 1). The figure is written to ``benchmarks/scaling.png``.
Tiny mode (``run(tiny=True, out_dir=DIR)``): 500 and 2000 particles, contacts at 0.9 and 1.1 d,
16^2 and 32^2 grids, one timed call each; the figure goes to DIR/scaling.png.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from benchmarks.timing import measure, protocol, record, shown_path

HERE = Path(__file__).resolve().parent
PARTICLES = (1_000, 10_000, 30_000, 100_000)
CONTACT_DISTANCES = (0.9, 1.0, 1.1, 1.2, 1.3)
CONTACT_SWEEP_N = 30_000
GRIDS = (64, 128, 256, 512, 1024)
TINY = dict(particles=(500, 2_000), contact_distances=(0.9, 1.1), contact_sweep_n=2_000, grids=(16, 32))


def _grid_cells(n):
    """Cells per axis that keep the 10⁵/64³ cell width for n particles at the same density."""
    from benchmarks._cg_case import GRID, N_PARTICLES

    return max(8, int(round(GRID * (n / N_PARTICLES) ** (1 / 3))))


def _fit(sizes, times):
    x, y = np.log(np.asarray(sizes, float)), np.log(np.asarray(times, float))
    slope = float(np.polyfit(x, y, 1)[0])
    local = [float((y[k + 1] - y[k]) / (x[k + 1] - x[k])) for k in range(len(x) - 1)]
    return slope, local


def _line_integrals(cs, case, cg) -> float:
    """Contact-grid-point pairs a frame evaluates (``line_integrals`` gives the count, or the count
    and the name of the support it counted)."""
    n = cs.line_integrals(case, cg)
    return float(n[0] if isinstance(n, tuple) else n)


def _cg_sweeps(tiny=False):
    from benchmarks import cg_contact_stress_3d as cs
    from benchmarks import cg_fields_3d as cf

    sizes = TINY["particles"] if tiny else PARTICLES
    sweep_n = TINY["contact_sweep_n"] if tiny else CONTACT_SWEEP_N
    fields, contacts = [], []
    for n in sizes:
        g = _grid_cells(n)
        case, cg, particles = cf.setup(n, g)
        m = measure(lambda: cg.compute(particles), **protocol(tiny))
        fields.append(dict(size=n, grid=g, **m))
        case, cgc, con = cs.setup(n, g)
        m = measure(lambda: cgc._contact_stress(con, None), **protocol(tiny))
        contacts.append(dict(size=len(case["force"]), n_particles=n, grid=g,
                             line_integrals=_line_integrals(cs, case, cgc), **m))
    per = []
    g = _grid_cells(sweep_n)
    for r in TINY["contact_distances"] if tiny else CONTACT_DISTANCES:
        case, cgc, con = cs.setup(sweep_n, g, contact_distance=r)
        m = measure(lambda: cgc._contact_stress(con, None), **protocol(tiny))
        per.append(dict(size=len(case["force"]) / sweep_n, n_particles=sweep_n, contact_distance_d=r, n_contacts=len(case["force"]),
                        mean_branch_m=float(np.linalg.norm(case["branch"], axis=1).mean()),
                        line_integrals=_line_integrals(cs, case, cgc), **m))
    return fields, contacts, per


def _fd_sweep(tiny=False):
    from benchmarks.fd_step_2d import T0, _initial, _periodic_system

    dt = 1e-6
    out = []
    for n in TINY["grids"] if tiny else GRIDS:
        system = _periodic_system(n)
        u = system.state(_initial(n))
        tmp = np.empty_like(u)
        k = max(4, int(4e6 / (n * n)))

        def go():
            a, b = u, tmp
            for _ in range(k):
                system.stage(b, 0.0, a, 1.0, a, T0, dt)
                a, b = b, a

        m = measure(go, **protocol(tiny))
        per_step = {key: (v / k if key.endswith("_s") else v) for key, v in m.items()}
        out.append(dict(size=n * n, grid=f"{n}x{n}", steps_per_call=k,
                        point_updates_per_cpu_s=n * n / per_step["cpu_median_s"], **per_step))
    return out


def _figure(series, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    panels = [
        (axes[0], [("cg_fields_3d", "CG density+momentum+kinetic stress", "o"),
                   ("cg_contact_stress_3d", "CG contact stress (x: contacts)", "s")],
         "particles (or contacts)", "CPU s per frame"),
        (axes[1], [("fd_step_2d", "explicit step of (49)", "o")], "grid points", "CPU s per step"),
        (axes[2], [("contacts_per_particle", "contact stress, 3e4 particles", "s")], "contacts per particle",
         "CPU s per frame"),
    ]
    for ax, items, xl, yl in panels:
        for key, label, mk in items:
            s = series[key]
            x = np.array([p["size"] for p in s], float)
            y = np.array([p["cpu_median_s"] for p in s], float)
            lo = np.array([p["cpu_min_s"] for p in s], float)
            hi = np.array([p["cpu_max_s"] for p in s], float)
            slope, _ = _fit(x, y)
            ax.errorbar(x, y, yerr=[y - lo, hi - y], marker=mk, ls="-", capsize=3, label=f"{label}: exponent {slope:.2f}")
            ax.plot(x, y[-1] * x / x[-1], "k:", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_title("coarse-graining (dotted: linear)")
    axes[1].set_title("2D stencil (dotted: linear)")
    axes[2].set_title("contact stress vs coordination")
    from benchmarks.timing import machine

    fig.suptitle("Cost against size (median of 5 after warm-up, bars min-max); " + machine(), fontsize=9)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".partial.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


WHY = {
    "cg_fields_3d": "close to linear: every particle reaches the same ~290 cells; the smallest case costs ~10% more "
                    "per particle (the fixed part per frame - visiting order, grid allocation, finishing - and the "
                    "stencils that wrap a periodic face of its 14^3 grid, which take the slower non-contiguous path)",
    "cg_contact_stress_3d": "below linear at the small end: a contact costs ~4.1 us at 3e3 contacts and ~3.0 us from "
                            "3e4 on, because a branch's stencil (~8 cells per axis) wraps the periodic faces of the "
                            "14^3 grid far more often than of a 64^3 one, and wrapped rows take the slower scatter",
    "contacts_per_particle": "above linear in the number of contacts: a longer branch spans 2c + |b| cells per axis, "
                             "so the contact-cell line integrals grow faster than the contacts; the cost per line "
                             "integral stays flat (see cpu_s_per_line_integral)",
    "fd_step_2d": "per-call overhead (ghost fill, Python dispatch) flattens the small end (64^2); at 1024^2 the "
                  "arrays of the step (2 components x 3 arrays, 16 MB at 1024^2) no longer fit the cache and the "
                  "step becomes memory-bound: point-updates/s fall from their 256^2-512^2 peak",
}


def _per_unit(key, s):
    """Cost per unit of work at each size (what the exponent summarises)."""
    if key == "fd_step_2d":
        return {"point_updates_per_cpu_s": [p["point_updates_per_cpu_s"] for p in s]}
    if key == "cg_fields_3d":
        return {"cpu_s_per_particle": [p["cpu_median_s"] / p["size"] for p in s]}
    return {"cpu_s_per_contact": [p["cpu_median_s"] / (p["size"] * (p["n_particles"] if key == "contacts_per_particle" else 1))
                                  for p in s],
            "cpu_s_per_line_integral": [p["cpu_median_s"] / p["line_integrals"] for p in s]}


def run(tiny: bool = False, out_dir: Path = HERE) -> list[dict]:
    fields, contacts, per = _cg_sweeps(tiny)
    fd = _fd_sweep(tiny)
    series = {"cg_fields_3d": fields, "cg_contact_stress_3d": contacts, "contacts_per_particle": per, "fd_step_2d": fd}
    figure = Path(out_dir) / "scaling.png"
    _figure(series, figure)
    units = {"cg_fields_3d": "particles", "cg_contact_stress_3d": "contacts", "contacts_per_particle": "contacts/particle",
             "fd_step_2d": "grid points"}
    rows = []
    for key, s in series.items():
        sizes = [p["size"] for p in s]
        slope, local = _fit(sizes, [p["cpu_median_s"] for p in s])
        slope_wall, local_wall = _fit(sizes, [p["median_s"] for p in s])
        rows.append(record(f"scaling {key}", f"exponent (CPU s vs {units[key]})", slope, None, None, False,
                           linear_exponent=1.0, local_exponents=local, exponent_wall=slope_wall,
                           local_exponents_wall=local_wall, size_unit=units[key], points=s, repeat=min(p["repeat"] for p in s),
                           spread_s=max(p["spread_s"] for p in s), departure_from_linear=WHY[key], **_per_unit(key, s),
                           figure=shown_path(figure), load_average_1min=os.getloadavg()[0]))
    return rows
