"""Error against run time on a ladder of grids (and so of steps), per integrator, for the reports.

For every grid of the ladder and every integrator, the problem is solved with its default step
(0.9 x the integrator's limit, or the problem's own dt), and the relative max-norm error against the
exact solution and the wall time are recorded; observed orders are log2 of successive error ratios
(grids doubling). Only problems with an exact solution are meaningful here (shear_wave; tube and
inclined are exact to round-off on every grid, which the ladder then shows).
"""
from __future__ import annotations

import math

from continuum.errors import ContinuumInputError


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
