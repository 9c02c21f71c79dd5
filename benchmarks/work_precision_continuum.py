"""work_precision_continuum: error against wall time for every continuum problem with a reference.

Work-precision diagrams, as ODE/PDE solver benchmarks draw them: for each problem, a ladder of
grids and, per grid, a ladder of steps (0.9, 0.45, 0.225 x the integrator's stability limit; where
nothing limits the step, t_end over 8, 32, 128 steps), for each integrator of
``continuum.integrators`` (explicit ``euler`` and ``ssprk3``, ``imex`` SBDF2 with the diffusion
implicit) and, where the problem is steady, the direct ``steady`` solve. Errors are relative max
norms:

- ``tube steady`` / ``inclined steady``: the steady profile against (31) / (37), measured on the
  profile the solution draws (piecewise-linear between nodes, ``continuum.convergence.
  reconstruction_error``): the nodal values are exact to round-off on every grid, the grid's cost is
  h^2 max|u''| / 8. Time-marching runs go to their default t_end (the slowest mode down by e^-30),
  one point per grid at 0.9 x the limit (imex: 200 steps).
- ``tube start-up`` / ``inclined start-up``: the start-up flow (plug, resp. rest) at t = one
  e-folding time of the slowest mode against the exact series (``transient_exact``), measured the same way.
- ``shear_wave``: the transverse mode (27) at one e-folding time against e^{-nu k^2 t}, at the nodes.
- ``vibrating_bed``: the printed (49)-(50) (Figure 7's parameters) over one forcing period against a
  fine reference (SSP-RK3 at 0.9 x its limit on a grid twice as fine as the finest rung; nodes
  nested), at the coarse nodes. The explicit integrators also run at 1.05 x their limit: there they
  are unstable (rows with verdict ``unstable`` or an error above 1).

Rows (one per problem and integrator): ``value`` = wall time (s) of the cheapest point of that
integrator whose error is at most the problem's common accuracy (5 % above the finest error every
integrator of the problem reaches); baseline = forward Euler's at the same accuracy, so ``ratio`` > 1 means
faster than the paper's scheme. Each row carries all its points and, per decade of error, which
integrator is cheapest (``winners``). Each point is one timed run (the ladder itself is the
repetition: a work-precision diagram is read across decades, not at the few-percent level).
The figure: ``benchmarks/work_precision_continuum.png``. Tiny mode: two or three small grids per
problem, the bed against a 33^2 reference.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from benchmarks.timing import record, shown_path
from continuum.convergence import cheapest, reconstruction_error, work_precision
from continuum.errors import ContinuumRunError
from continuum.integrators import integrate
from continuum.problems import inclined, shear_wave, tube
from continuum.problems import vibrating_bed as vb
from continuum.stability import choose_dt

HERE = Path(__file__).resolve().parent
EXPLICIT = ("euler", "ssprk3")
MARCHING = ("euler", "ssprk3", "imex")
LADDERS = {  # grids per problem: (full, tiny)
    "steady": ((9, 17, 33, 65, 129), (9, 17)),
    "marching_to_steady": ((9, 17, 33), (9,)),
    "startup": ((9, 17, 33, 65), (9, 17)),
    "shear_wave": ((16, 32, 64, 128), (16, 32)),
    "vibrating_bed": ((17, 33, 65), (9, 17)),
}


def _grids(key, tiny):
    return LADDERS[key][1 if tiny else 0]


def _coordinate(s):
    return s.coords["r"] if "r" in s.coords else s.coords["y"]


def _profile(s):
    return s.fields["w"] if "w" in s.fields else s.fields["u"]


def _steady_exact(mod, p):
    if mod is tube:
        from continuum.exact import tube_steady
        return lambda r: tube_steady(r, p.nu, p.g, p.R, p.w_inf, p.k)
    from continuum.exact import inclined_steady
    return lambda y: inclined_steady(y, p.nu, p.g, p.theta_deg, p.k, p.h)


def steady_points(mod, p, tiny) -> list[dict]:
    """The steady problem: the direct solve on every grid, time marching to steady on the smaller ones."""
    exact_fn = _steady_exact(mod, p)
    rows = []
    for g in _grids("steady", tiny):
        s = mod.solve(p, "steady", g)
        rows.append(dict(integrator="steady", grid=g, step="direct", dt=None, n_steps=0,
                         error=reconstruction_error(_coordinate(s), _profile(s), exact_fn), wall_time_s=s.wall_time_s,
                         verdict=s.verdict))
    for integ in MARCHING:
        for g in _grids("marching_to_steady", tiny):
            s = mod.solve(p, integ, g)
            rows.append(dict(integrator=integ, grid=g, step="default (to steady)", dt=s.dt, n_steps=s.n_steps,
                             error=reconstruction_error(_coordinate(s), _profile(s), exact_fn),
                             wall_time_s=s.wall_time_s, verdict=s.verdict))
    return rows


def startup_points(mod, p, tiny) -> list[dict]:
    """The start-up flow at one e-folding time of its slowest mode, against the exact series."""
    t_star = 1.0 / mod._slowest_rate(p)

    def error(s):
        return reconstruction_error(_coordinate(s), _profile(s), lambda x: mod.transient_exact(p, x, t_star))

    return work_precision(mod, p, _grids("startup", tiny), MARCHING, error, t_star)


def shear_wave_points(tiny) -> list[dict]:
    p = shear_wave.Params()
    t_star = 1.0 / (p.nu * (2 * math.pi * p.mode / p.L) ** 2)
    return work_precision(shear_wave, p, _grids("shear_wave", tiny), MARCHING, lambda s: s.error_vs_exact, t_star)


def _bed_run(p, grid, integrator, dt):
    """The printed bed over one period at step dt (refused limits bypassed on purpose: the point
    is to show where an explicit step stops being stable); (nodes (2, nx, ny), wall s, n)."""
    g, sys_, u0 = vb.build(p, grid)
    n = max(1, math.ceil(p.t_stop / dt - 1e-9))
    t0 = time.perf_counter()
    res = integrate(sys_, u0, p.t_stop / n, n, integrator, on_growth="continue")
    return res.u[:2, 1:-1, 1:-1].copy(), time.perf_counter() - t0, n


def bed_points(tiny) -> tuple[list[dict], dict]:
    p = vb.Params()
    grids = _grids("vibrating_bed", tiny)
    fine = 2 * (grids[-1] - 1) + 1
    rep = vb.stability(p, "ssprk3", fine)
    dt_ref, _ = choose_dt(rep, None, p.t_stop, False)
    ref, t_ref, n_ref = _bed_run(p, fine, "ssprk3", dt_ref)
    rows = []
    for integ in MARCHING:
        for g in grids:
            stride = (fine - 1) // (g - 1)
            coarse_ref = ref[:, ::stride, ::stride]
            limit = vb.stability(p, integ, g).dt_max
            fractions = ((1.05,) if integ in EXPLICIT else ()) + (0.9, 0.45, 0.225)
            for f in fractions:
                row = dict(integrator=integ, grid=g, step=f"{f:g} x limit", dt=f * limit)
                t0 = time.perf_counter()
                try:
                    u, wall, n = _bed_run(p, g, integ, f * limit)
                    err = float(np.max(np.abs(u - coarse_ref)) / np.max(np.abs(coarse_ref)))
                    row.update(n_steps=n, wall_time_s=wall, error=err if err <= 1.0 else None,
                               verdict="ok" if err <= 1.0 else "unstable", error_if_unstable=err if err > 1 else None)
                except ContinuumRunError as exc:  # non-finite values: the time until the blow-up was found
                    row.update(n_steps=None, wall_time_s=time.perf_counter() - t0, error=None, verdict="unstable",
                               message=str(exc))
                rows.append(row)
    return rows, dict(reference_grid=fine, reference_integrator="ssprk3", reference_dt=dt_ref, reference_steps=n_ref,
                      reference_wall_s=t_ref)


SLACK = 1.05
DECADES = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10)


def winners(points) -> dict:
    """Per error decade, the integrator of the cheapest point reaching it (and its wall time)."""
    out = {}
    for tol in DECADES:
        best = cheapest(points, tol)
        if best is not None:
            out[f"{tol:g}"] = {"integrator": best["integrator"], "grid": best["grid"], "wall_time_s": best["wall_time_s"]}
    return out


def problem_rows(problem: str, points: list[dict], extra: dict | None = None) -> list[dict]:
    integs = sorted({p["integrator"] for p in points})
    reached = [min((p["error"] for p in points if p["integrator"] == i and p["error"] is not None), default=None)
               for i in integs]
    # 5 % above the finest error every integrator reaches: on a grid whose spatial error dominates,
    # the steps' points differ in the fourth digit only and all of them count as reaching it
    common = SLACK * max(e for e in reached if e is not None)
    euler = cheapest([p for p in points if p["integrator"] == "euler"], common)
    win = winners(points)
    rows = []
    for integ in integs:
        mine = [p for p in points if p["integrator"] == integ]
        best = cheapest(mine, common)
        rows.append(record(f"work_precision_continuum[{problem},{integ}]", "s", best["wall_time_s"] if best else None,
                           "forward Euler at the same accuracy", euler["wall_time_s"] if euler else None, False,
                           accuracy=common, accuracy_note="relative max-norm error every integrator here reaches (+5 %)",
                           grid=best["grid"] if best else None, step=best["step"] if best else None,
                           best_error=min((p["error"] for p in mine if p["error"] is not None), default=None),
                           unstable_points=sum(p["verdict"] == "unstable" for p in mine),
                           points=mine, winners=win, repeat=1, **(extra or {}),
                           repeat_note="one timed run per point: the ladder of grids and steps is read across "
                                       "decades, not at the few-percent level"))
    return rows


def _figure(panels: dict, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    from benchmarks.timing import machine

    style = {"euler": ("tab:red", "o"), "ssprk3": ("tab:orange", "s"), "imex": ("tab:blue", "^"),
             "steady": ("tab:green", "D")}
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    for ax, (title, points) in zip(axes.ravel(), panels.items()):
        good = [p for p in points if p["error"] is not None and p["wall_time_s"]]
        top = max(p["error"] for p in good) * 3
        for integ, (colour, marker) in style.items():
            mine = sorted((p for p in good if p["integrator"] == integ), key=lambda p: p["wall_time_s"])
            if mine:
                ax.plot([p["wall_time_s"] for p in mine], [p["error"] for p in mine], marker=marker, color=colour,
                        ls="", label=integ, alpha=0.85)
                # the front: the least error reached for at most this much time
                front, best = [], math.inf
                for p in mine:
                    if p["error"] < best:
                        best = p["error"]
                        front.append(p)
                ax.plot([p["wall_time_s"] for p in front], [p["error"] for p in front], color=colour, lw=1)
            bad = [p for p in points if p["integrator"] == integ and p["verdict"] == "unstable"]
            if bad:  # at the time they ran (until the blow-up was found), one row per integrator
                lift = {"euler": 1.0, "ssprk3": 1.6, "imex": 2.6}[integ]
                ax.plot([p["wall_time_s"] for p in bad], [top * lift] * len(bad),
                        marker="x", color=colour, ls="", ms=9, label=f"{integ} unstable (drawn at the top)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("relative max-norm error")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
    fig.suptitle("Continuum work-precision: error against wall time over grids and steps; lines: the "
                 "front of each integrator. " + machine(), fontsize=9)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".partial.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)


def run(tiny: bool = False, out_dir: Path = HERE) -> list[dict]:
    panels = {
        "tube steady: profile vs (31)": steady_points(tube, tube.Params(), tiny),
        "inclined steady: profile vs (37)": steady_points(inclined, inclined.Params(), tiny),
        "tube start-up at 1/sigma_1 vs Bessel series": startup_points(tube, tube.Params(), tiny),
        "inclined start-up at 1/sigma_1 vs mode series": startup_points(inclined, inclined.Params(), tiny),
        "shear wave (27), transverse mode at 1/(nu k^2)": shear_wave_points(tiny),
    }
    bed, ref = bed_points(tiny)
    panels[f"vibrated bed (49)-(50) printed, one period vs {ref['reference_grid']}^2 reference"] = bed
    figure = Path(out_dir) / "work_precision_continuum.png"
    _figure(panels, figure)
    names = ["tube steady", "inclined steady", "tube start-up", "inclined start-up", "shear_wave", "vibrating_bed printed"]
    rows = []
    for name, points in zip(names, panels.values()):
        rows += problem_rows(name, points, ref if name.startswith("vibrating_bed") else None)
    for r in rows:
        r["figure"] = shown_path(figure)
    return rows
