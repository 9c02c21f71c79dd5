"""Error against run time on a ladder of grids (and so of steps), per integrator, for the reports,
and the pieces of the work-precision diagrams (``benchmarks/work_precision_continuum.py``).

For every grid of the ladder and every integrator, the problem is solved with its default step
(0.9 x the integrator's limit, or the problem's own dt), and the relative max-norm error against the
exact solution and the wall time are recorded; observed orders are log2 of successive error ratios
(grids doubling). Only problems with an exact solution are meaningful here (shear_wave; tube and
inclined are exact to round-off on every grid, which the ladder then shows).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from continuum.errors import ContinuumInputError, ContinuumRunError


def error_vs_runtime(module, params, grids, integrators=("euler", "ssprk3", "imex"), **inputs) -> dict:
    """{'rows': [{grid, integrator, dt, n_steps, error_vs_exact, wall_time_s}], 'orders': {integrator: [...]}}."""
    grids = [int(g) for g in grids]
    if len(grids) < 2 or any(b <= a for a, b in zip(grids, grids[1:])):
        raise ContinuumInputError(f"ladder = {grids!r}: give at least two increasing grid sizes")
    rows, orders = [], {}
    for integ in integrators:
        errs = []
        for g in grids:
            s = module.solve(params, integ, g, False, **inputs)
            rows.append({"grid": g, "integrator": integ, "dt": s.dt, "n_steps": s.n_steps,
                         "error_vs_exact": s.error_vs_exact, "wall_time_s": s.wall_time_s})
            errs.append(s.error_vs_exact)
        if all(e is not None and e > 0 for e in errs):
            orders[integ] = [math.log(a / b) / math.log(gb / ga)
                             for a, b, ga, gb in zip(errs, errs[1:], grids, grids[1:])]
    return {"rows": rows, "orders": orders}


def reconstruction_error(x, u, exact_u, samples: int = 4097) -> float:
    """Relative max-norm error of the profile a 1D solution draws: the piecewise-linear interpolant of
    the nodal values ``u`` at ``x`` against ``exact_u`` (a function of position) on ``samples``
    points, over max |exact|. On the tube and the inclined plane the steady nodal values are exact to
    round-off, so this is what the grid costs: h^2 max|u''| / 8 for their parabolas."""
    xs = np.linspace(float(x[0]), float(x[-1]), samples)
    ref = np.asarray(exact_u(xs), dtype=float)
    return float(np.max(np.abs(np.interp(xs, x, u) - ref)) / np.max(np.abs(ref)))


def step_ladder(module, params, integrator: str, grid: int, t_end: float, fractions=(0.9, 0.45, 0.225),
                implicit_steps=(8, 32, 128), **inputs) -> list[tuple[str, float]]:
    """The steps (label, dt in s) of one rung: fractions of the integrator's step limit, or, where
    nothing limits the step (imex on pure diffusion), t_end over a ladder of step counts."""
    limit = module.stability(params, integrator, grid, None, **inputs).dt_max
    if math.isfinite(limit):
        return [(f"{f:g} x limit", f * limit) for f in fractions]
    return [(f"{n} steps", t_end / n) for n in implicit_steps]


def work_precision(module, params, grids, integrators, error, t_end: float, **ladder) -> list[dict]:
    """One row per (integrator, grid, step): solve ``params`` to ``t_end`` with that step and
    measure ``error(solution)``; a blow-up is a row with verdict ``unstable`` and no error.
    ``params`` must have ``dt`` and ``t_end`` fields; ``ladder`` goes to :func:`step_ladder`."""
    rows = []
    for integ in integrators:
        for g in grids:
            for label, dt in step_ladder(module, params, integ, g, t_end, **ladder):
                q = replace(params, dt=dt, t_end=t_end)
                try:
                    s = module.solve(q, integ, g, False)
                except ContinuumRunError as exc:
                    rows.append(dict(integrator=integ, grid=g, step=label, dt=dt, n_steps=None, error=None,
                                     wall_time_s=None, verdict="unstable", message=str(exc)))
                    continue
                rows.append(dict(integrator=integ, grid=g, step=label, dt=s.dt, n_steps=s.n_steps, error=error(s),
                                 wall_time_s=s.wall_time_s, verdict=s.verdict))
    return rows


def cheapest(rows, tol: float) -> dict | None:
    """The row of least wall time whose error is at most ``tol`` (None if no row reaches it)."""
    ok = [r for r in rows if r.get("error") is not None and r["error"] <= tol]
    return min(ok, key=lambda r: r["wall_time_s"]) if ok else None
