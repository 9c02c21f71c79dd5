"""`dcw stability`: the explicit step limits of a scene's problem, before anything runs."""
from __future__ import annotations

import json

from continuum.errors import ContinuumInputError
from continuum.problems import SCENES
from continuum.stability import IllPosed, ill_posed_report
from dem_cases.commands.solve import DEFAULT_MAX_MEMORY_GB, check_memory, load_problem, unit_of
from dem_cases.params import memory_limit_gb, positive_number
from dem_cases.solution_io import jsonable

NAME = "stability"
HELP = "explicit time-step limits (diffusion, advective CFL, forcing period) and well-posedness, no run"
DESCRIPTION = """\
Computes, from the parameters alone (no grid is allocated, so the paper's 2001^2 vibrating bed can
be analysed), the largest stable time step of an explicit step, which term limits it (diffusion
with the discrete operator actually used, advective CFL, resolution of the forcing period) and by
how much the given dt exceeds it; refuses ill-posed coefficients (nu <= 0 or nu + lam <= 0) saying
why. JSON keys: dt_max_explicit (s), dt_max (s, for --integrator), limiting_term, ill_posed,
stable (for the given dt; null without one), margin (dt / dt_max), message, limits, extras.
Exit codes: 0 stable or no dt given, 1 the given dt is unstable, 2 ill-posed or bad input."""


def add_arguments(parser):
    parser.add_argument("scene", choices=SCENES)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a parameter (repeatable)")
    parser.add_argument("--integrator", choices=("euler", "ssprk3", "imex"), default="euler",
                        help="the integrator whose limits to report (default euler, the paper's)")
    parser.add_argument("--grid", type=int, help="grid points per axis (default: the scene's)")
    parser.add_argument("--dt", type=positive_number,
                        help="the step to check, > 0 (s); scenes with a dt parameter take --set dt=")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--max-memory-gb", type=memory_limit_gb, default=DEFAULT_MAX_MEMORY_GB, metavar="GB",
                        help="refuse a grid estimated to need more memory, for the problems whose analysis builds "
                             f"their operator (tube), GB (default {DEFAULT_MAX_MEMORY_GB:g})")


def run(args) -> int:
    try:
        mod, params, inputs, grid, notes = load_problem(args)
    except IllPosed as exc:
        if not args.json:
            raise
        print(json.dumps(jsonable(ill_posed_report(exc, args.integrator, args.dt).as_dict()), indent=2))
        return 2
    if args.dt is not None and getattr(params, "dt", None) is not None:
        raise ContinuumInputError("dt given twice: use either --dt or --set dt=")
    dt = args.dt if args.dt is not None else getattr(params, "dt", None)
    if getattr(mod, "STABILITY_BUILDS_OPERATOR", False):
        check_memory(mod, params, grid, args)
    report = mod.stability(params, args.integrator, grid, dt, **inputs)
    if args.json:
        out = report.as_dict()
        if notes:
            out["notes"] = notes
        print(json.dumps(jsonable(out), indent=2))
    else:
        rows = [report.message]
        time_unit = unit_of(args.scene, "t_end")
        for lim in report.limits:
            rows.append(f"  {lim.name:16s} dt <= {lim.dt_max:.4g} {time_unit}   {lim.detail}")
        for k, v in report.extras.items():
            text = f"{v:.6g}" if isinstance(v, float) else f"{v}"
            rows.append(f"  {k:32s} {text} {unit_of(args.scene, k)}".rstrip())
        rows += [f"  {note}" for note in notes]
        print("\n".join(rows))
    return 0 if report.stable in (True, None) else 1
