"""`dcw solve`: solve a scene's continuum problem and report its error, wall time and verdict."""
from __future__ import annotations

import json

NAME = "solve"
HELP = "solve a scene's continuum problem (27)/(22); error vs the exact solution, wall time, verdict"
DESCRIPTION = """\
Solves SCENE's continuum problem (``continuum.problems``), with parameters from --set key=value
(SI units; the vibrating bed in the paper's dimensionless units):

  tube           (28) for w(r): nu, g, R, w_inf, k (Navier wall if set), t_end; exact (31)
  inclined       (32) for u(y): nu, g, theta_deg, k, h, t_end; exact (37), (38)
  vibrating_bed  (49)-(50) as printed (form=paper) or (27)+(23)+(24) (form=consistent)
  shear_wave     (27) and the nonlocal (22) (model=nonlocal, material=PATH) for a decaying mode

Integrators: euler (the paper's), ssprk3, imex (diffusion implicit), steady (direct sparse solve,
tube and inclined; their default). An explicit step above a stability limit is refused unless
--adapt shrinks it. JSON keys: error_vs_exact (relative max norm, null without an exact solution),
wall_time_s, n_steps, dt (s), integrator, verdict (ok | grows | refused), message, params and the
problem's extras. --ladder 16,32,64: error vs exact and wall time per grid and integrator, with
the observed orders (for the reports). Exit codes: 0 ok or grows (a finding), 2 refused or bad
input, 1 blow-up."""


def add_arguments(parser):
    from continuum.problems import SCENES

    parser.add_argument("scene", choices=SCENES, help="the scene whose continuum problem to solve")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a parameter (repeatable)")
    parser.add_argument("--integrator", choices=("euler", "ssprk3", "imex", "steady"),
                        help="time integrator (default: the scene's)")
    parser.add_argument("--grid", type=int, help="grid points per axis (default: the scene's)")
    parser.add_argument("--adapt", action="store_true", help="shrink a step above the stability limit instead of refusing")
    parser.add_argument("--tol", metavar="REL", help="relative max-norm error to meet: the cheapest grid, step and "
                        "integrator predicted to meet it (tube, inclined, shear_wave; continuum.tolerance)")
    parser.add_argument("--ladder", metavar="N1,N2,...",
                        help="error and wall time on this ladder of grids for euler, ssprk3 and imex (JSON)")
    parser.add_argument("--out", metavar="FILE", help="write the solution (FILE.h5), or with --ladder the table (FILE.json)")
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")


def load_problem(args):
    """(module, params, extra inputs) for a scene from --set items (shared with `dcw stability`)."""
    from continuum.problems import problem
    from dem_cases.params import build, parse_sets

    mod = problem(args.scene)
    params = build(mod.Params, parse_sets(args.set))
    inputs = {}
    if getattr(params, "material", None):
        from continuum.forcelaw import law_for_material
        from continuum.kernel import kappa_for
        from continuum.material import load_material

        mat = load_material(params.material)
        inputs = {"law": law_for_material(mat), "kappa": kappa_for(mat)[0]}
    grid = args.grid if args.grid is not None else mod.DEFAULT_GRID
    return mod, params, inputs, grid


def run(args) -> int:
    from continuum.errors import ContinuumInputError
    from continuum.integrators import check_integrator
    from continuum.stability import IllPosed, StepRefused
    from dem_cases.solution_io import jsonable, write_solution

    if args.ladder:
        return run_ladder(args)
    try:
        mod, params, inputs, grid = load_problem(args)
        integrator = args.integrator or mod.DEFAULT_INTEGRATOR
        chosen = None
        if args.tol is not None:
            from continuum.tolerance import choose
            params, integrator, grid, chosen = choose(args.scene, params, args.tol, args.integrator, args.grid)
        if integrator == "steady" and mod.DEFAULT_INTEGRATOR != "steady":
            raise ContinuumInputError(f"integrator = steady: {args.scene} has no steady state to solve for")
        if integrator != "steady":
            check_integrator(integrator)
        solution = mod.solve(params, integrator, grid, args.adapt, **inputs)
    except (IllPosed, StepRefused) as exc:
        if not args.json:
            raise
        print(json.dumps(jsonable({"scene": args.scene, "verdict": "refused", "message": str(exc),
                                   "error_vs_exact": None, "wall_time_s": 0.0, "n_steps": 0, "dt": None,
                                   "integrator": args.integrator}), indent=2))
        return 2
    if args.out:
        write_solution(args.out, solution)
    summary = solution.summary()
    if chosen is not None:
        summary["tolerance"] = chosen
    if args.out:
        summary["out"] = args.out
    if args.json:
        print(json.dumps(jsonable(summary), indent=2))
    else:
        print(format_summary(summary))
    return 0


def run_ladder(args) -> int:
    from continuum.convergence import error_vs_runtime
    from dem_cases.atomic import write_text_atomic
    from dem_cases.errors import DemInputError
    from dem_cases.solution_io import jsonable

    try:
        grids = [int(x) for x in args.ladder.split(",")]
    except ValueError:
        raise DemInputError(f"--ladder {args.ladder!r}: expected comma-separated grid sizes, e.g. 16,32,64") from None
    mod, params, inputs, _ = load_problem(args)
    integrators = (args.integrator,) if args.integrator else ("euler", "ssprk3", "imex")
    table = {"scene": args.scene, **error_vs_runtime(mod, params, grids, integrators, **inputs)}
    text = json.dumps(jsonable(table), indent=2)
    if args.out:
        write_text_atomic(args.out, text + "\n")
    if args.json or not args.out:
        print(text)
    return 0


def format_summary(s: dict) -> str:
    err = s["error_vs_exact"]
    rows = [f"{s['scene']}: {s['verdict']}, {s['integrator']}, {s['n_steps']} steps"
            + (f" of dt = {s['dt']:.4g} s" if s.get("dt") else "") + f", wall {s['wall_time_s']:.3g} s",
            f"  error vs exact (relative max norm): {'-' if err is None else f'{err:.3e}'}"]
    for key in ("u_inf", "depth_from_38", "w_wall", "decay_rate_measured_per_s", "decay_rate_exact_per_s",
                "local_decay_rate_per_s", "growth_rate_measured", "growth_rate_linear", "antislip_growth_rate_grid"):
        if s.get(key) is not None:
            rows.append(f"  {key:34s} {s[key]:.6g}")
    if s.get("decay_table"):
        rows.append(f"  {'k (1/m)':>10s} {'k d':>7s} {'sigma_T (22)':>13s} {'nu k^2':>11s} "
                    f"{'sigma_L (22)':>13s} {'(nu+lam)k^2':>12s}   (1/s)")
        for r in s["decay_table"]:
            rows.append(f"  {r['k_per_m']:10.4g} {r['k_d']:7.3g} {r['sigma_T_nonlocal_per_s']:13.5g} "
                        f"{r['nu_k2_per_s']:11.5g} {r['sigma_L_nonlocal_per_s']:13.5g} {r['nu_plus_lam_k2_per_s']:12.5g}")
    if s.get("tolerance"):
        t = s["tolerance"]
        rows.append(f"  --tol {t['tol']:g}: {t['integrator']} on {t['grid']} points, predicted error "
                    f"{t['predicted_error']:.3e} ({t['rule']})")
    if s.get("message"):
        rows.append("  " + s["message"])
    if s.get("out"):
        rows.append(f"  wrote {s['out']}")
    return "\n".join(rows)
