"""`dcw solve`: solve a scene's continuum problem and report its error, wall time and verdict."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from continuum.convergence import error_vs_runtime
from continuum.errors import ContinuumInputError
from continuum.forcelaw import law_for_material
from continuum.integrators import check_integrator
from continuum.kernel import kappa_for, kernel_report
from continuum.problems import BYTES_PER_UNKNOWN, SCENES, problem
from continuum.stability import IllPosed, StepRefused
from continuum.tolerance import choose
from dem_cases.atomic import guard_output, write_text_atomic
from dem_cases.errors import DemInputError
from dem_cases.params import build, memory_limit_gb, parse_sets, positive_number
from dem_cases.scenes.base import resolve_material
from dem_cases.solution_io import jsonable, write_solution

NAME = "solve"
HELP = "solve a scene's continuum problem (27)/(22); error vs the exact solution, wall time, verdict"
DESCRIPTION = """\
Solves SCENE's continuum problem (``continuum.problems``), with parameters from --set key=value
(SI units; the vibrating bed in the paper's dimensionless units); every parameter not given takes
its default, and the output lists those defaults with their units:

  tube           (28) for w(r): nu, g, R, w_inf, k (Navier wall if set), t_end; exact (31)
  inclined       (32) for u(y): nu, g, theta_deg, k (the base's slip coefficient of (36), 1/m;
                 default 500), h, t_end; exact (37), (38)
  vibrating_bed  (49)-(50) as printed (form=paper) or (27)+(23)+(24) (form=consistent)
  shear_wave     (27) and the nonlocal (22) (model=nonlocal, material=PATH) for a decaying mode

Integrators: euler (the paper's), ssprk3, imex (diffusion implicit), steady (direct sparse solve,
tube and inclined; their default). An explicit step above a stability limit is refused unless
--adapt shrinks it. JSON keys: error_vs_exact (relative max norm, null without an exact solution),
wall_time_s, n_steps, dt (s), integrator, verdict (ok | grows | refused), message, params and the
problem's extras. --ladder 16,32,64: error vs exact and wall time per grid and integrator, with
the observed orders (for the reports). --tol 1e-4: the cheapest grid, step and integrator
predicted to meet that relative error (tube, inclined: the steady profile; shear_wave: the 1D
mode; continuum.tolerance states the rules), reported under "tolerance".

--set material=NAME (a shipped material or a TOML file): tube and inclined take nu, and the shear
wave's local model nu and lam, from the material's kernel (cubature, g = 1, as campaigns do); the
output says so. The vibrating bed is dimensionless and takes no material.

Before anything is allocated, the memory (grid unknowns x 1.5 kB) and the number of time steps
are estimated and a solve beyond --max-memory-gb (default 2) or --max-steps (default 1e7) is
refused with the estimate. Exit codes: 0 ok or grows (a finding), 2 refused or bad input,
1 blow-up."""


def add_arguments(parser):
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
    parser.add_argument("--force", action="store_true", help="no effect, kept so that older command lines run: an "
                        "existing --out file is replaced only if it is a dcw file of the same kind (a solution, a "
                        "ladder table), never a file of another kind or one dcw did not write")
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")
    add_limit_arguments(parser)


#: Scenes whose problem is in the paper's dimensionless units (no material, no seconds).
DIMENSIONLESS = ("vibrating_bed",)
#: Default bounds of one `dcw solve` (a ladder counts the steps of all its solves).
DEFAULT_MAX_STEPS = 10_000_000
DEFAULT_MAX_MEMORY_GB = 2.0
#: Magnitudes a given number may have (SI, or the bed's dimensionless units): far beyond any
#: granular flow, and small enough that the solvers' products stay finite doubles.
MIN_MAGNITUDE, MAX_MAGNITUDE = 1e-30, 1e30
#: Keys left to the step estimate instead (a long t_end is refused with its number of steps).
ESTIMATED = ("t_end",)
#: Units of the numbers the text output prints (SI; the vibrating bed's are dimensionless).
PRINTED_UNITS = {"u_inf": "m/s", "u_inf_exact": "m/s", "depth_from_38": "m", "w_wall": "m/s", "nu": "m^2/s",
                 "lam": "m^2/s", "wavenumber_per_m": "1/m", "decay_rate_measured_per_s": "1/s",
                 "decay_rate_exact_per_s": "1/s", "local_decay_rate_per_s": "1/s", "t_end": "s",
                 "growth_rate_measured": "1/time", "growth_rate_linear": "1/time",
                 "antislip_growth_rate_grid": "1/time", "dx": "length", "grid_points": "",
                 "antislip_growth_rate_continuum": "1/time", "sound_speed_max": "length/time",
                 # the problems' parameters (continuum.problems.<scene>.Params)
                 "g": "m/s^2", "theta_deg": "deg", "k": "1/m", "h": "m", "R": "m", "w_inf": "m/s", "dt": "s"}


def add_limit_arguments(parser):
    """--max-steps and --max-memory-gb (shared with `dcw stability`)."""
    parser.add_argument("--max-steps", type=positive_number, default=DEFAULT_MAX_STEPS, metavar="N",
                        help=f"refuse a solve estimated to take more time steps (default {DEFAULT_MAX_STEPS:.0e})")
    parser.add_argument("--max-memory-gb", type=memory_limit_gb, default=DEFAULT_MAX_MEMORY_GB, metavar="GB",
                        help=f"refuse a grid estimated to need more memory, GB (default {DEFAULT_MAX_MEMORY_GB:g})")


def unit_of(scene: str, key: str) -> str:
    """The unit a printed number carries: SI, or the paper's dimensionless units for the bed."""
    if scene in DIMENSIONLESS:
        return "(dimensionless)" if key not in ("grid_points",) else ""
    return PRINTED_UNITS.get(key, "")


def load_problem(args):
    """(module, params, extra inputs, grid, notes) for a scene from --set items (shared with
    `dcw stability`); ``notes`` say where coefficients came from."""
    mod = problem(args.scene)
    sets = parse_sets(args.set)
    if "grid" in sets:
        raise DemInputError(f"--set grid={sets['grid']}: the grid is an option, not a parameter; use --grid N")
    names = {f.name for f in dataclasses.fields(mod.Params)}
    notes = []
    if "material" in sets:
        _refuse_coefficients_twice(sets, [k for k in ("nu", "lam") if k in names])
        if "material" not in names:
            notes.append(_coefficients_from_material(args.scene, sets, names))
    params = build(mod.Params, sets, where=f"the {args.scene} problem")
    check_magnitudes(params, sets)
    plain = args.scene in DIMENSIONLESS  # one word for all of them
    defaults = [f"{k} = {getattr(params, k):g} {'' if plain else unit_of(args.scene, k)}".rstrip() for k in sorted(names)
                if k not in sets and isinstance(getattr(params, k), (int, float)) and not isinstance(getattr(params, k), bool)]
    if defaults:  # what the answer depends on that the user did not give (inclined: the base's k)
        notes.append(f"defaults (not given with --set{'; dimensionless' if plain else ''}): " + ", ".join(defaults))
    inputs = {}
    if getattr(params, "material", None):

        mat = resolve_material(params.material)
        inputs = {"law": law_for_material(mat), "kappa": kappa_for(mat)[0]}
        notes.append(f"nu, lam from the force law of material {params.material} (closed form, consistent)")
    grid = args.grid if args.grid is not None else mod.DEFAULT_GRID
    return mod, params, inputs, grid, notes


def check_magnitudes(params, given) -> None:
    """Refuse a given number whose magnitude lies outside [MIN_MAGNITUDE, MAX_MAGNITUDE] (0 is left to
    the problem's own range): the solvers multiply up to three such numbers (nu / h^2 * t_end,
    R^2 * g / nu, ...), which must stay inside double precision."""
    for key in given:
        if key in ESTIMATED:
            continue
        value = getattr(params, key, None)
        if isinstance(value, float) and value != 0 and not MIN_MAGNITUDE <= abs(value) <= MAX_MAGNITUDE:
            raise DemInputError(f"{key} = {value!r}: outside the range the solvers handle, |{key}| in "
                                f"[{MIN_MAGNITUDE:g}, {MAX_MAGNITUDE:g}] (or 0 where the problem allows it)")


def _refuse_coefficients_twice(sets: dict, keys: list) -> None:
    for key in keys:
        if key in sets:
            raise DemInputError(f"{key} given twice: --set {key}={sets[key]} and material = {sets['material']!r} "
                                f"(which sets {key} from its force law); give one of them")


def _coefficients_from_material(scene: str, sets: dict, names: set) -> str:
    """Replace sets['material'] by the material kernel's nu (and lam where the problem has it)."""
    name = sets.pop("material")
    if scene in DIMENSIONLESS:
        raise DemInputError(f"material = {name!r}: the {scene} problem is in the paper's dimensionless units, where a "
                            f"material's nu, lam (m^2/s) do not apply; give --set nu= and --set lam= instead")
    keys = [k for k in ("nu", "lam") if k in names]
    cub = kernel_report(resolve_material(name), 3).cubature
    values = {"nu": cub.nu, "lam": cub.lam}
    for key in keys:
        sets[key] = values[key]
    return (", ".join(f"{k} = {values[k]:.6g} m^2/s" for k in keys)
            + f" from the kernel of material {name} (cubature, g = 1)")


def check_size(mod, params, integrator: str, grid: int, adapt: bool, inputs: dict, args, what: str = "") -> int:
    """Refuse a solve whose estimated memory or step count exceeds the limits, before anything is
    allocated; return the estimated steps."""
    check_memory(mod, params, grid, args, what)
    n = estimated_steps(mod, params, integrator, grid, adapt, inputs)
    if n > args.max_steps:
        raise DemInputError(f"{what}{integrator} on grid = {grid}: {_count(n)} time steps, above --max-steps "
                            f"{args.max_steps:.3g}; shorten t_end, coarsen the grid"
                            f"{'' if integrator == 'imex' else ', use imex'} or raise --max-steps")
    return n


def estimated_steps(mod, params, integrator: str, grid: int, adapt: bool, inputs: dict) -> float:
    """The steps ``mod.solve`` would take (inf if t_end / dt exceeds the largest float)."""
    try:
        return mod.steps(params, integrator, grid, adapt, **inputs)
    except OverflowError:
        return math.inf


def _count(n: float) -> str:
    return "more than 1e308" if math.isinf(n) else f"about {n:.3g}"


def check_memory(mod, params, grid: int, args, what: str = "") -> None:
    """Refuse a grid whose estimated memory (unknowns x BYTES_PER_UNKNOWN) exceeds --max-memory-gb."""
    unknowns = mod.unknowns(params, grid)
    gb = unknowns * BYTES_PER_UNKNOWN / 1e9
    if gb > args.max_memory_gb:
        raise DemInputError(f"{what}grid = {grid}: about {gb:.3g} GB ({unknowns:.3g} unknowns x {BYTES_PER_UNKNOWN} "
                            f"bytes), above --max-memory-gb {args.max_memory_gb:g}; coarsen the grid or raise "
                            f"--max-memory-gb")


def run(args) -> int:
    if args.ladder:
        return run_ladder(args)
    try:
        mod, params, inputs, grid, notes = load_problem(args)
        integrator = args.integrator or mod.DEFAULT_INTEGRATOR
        chosen = None
        if args.tol is not None:
            params, integrator, grid, chosen = choose(args.scene, params, args.tol, args.integrator, args.grid)
        if integrator == "steady" and mod.DEFAULT_INTEGRATOR != "steady":
            raise ContinuumInputError(f"integrator = steady: {args.scene} has no steady state to solve for")
        if integrator != "steady":
            check_integrator(integrator)
        check_size(mod, params, integrator, grid, args.adapt, inputs, args)
        out = solution_path(args.out) if args.out else None  # checked before the work
        solution = mod.solve(params, integrator, grid, args.adapt, **inputs)
    except (IllPosed, StepRefused) as exc:
        if not args.json:
            raise
        print(json.dumps(jsonable({"scene": args.scene, "verdict": "refused", "message": str(exc),
                                   "error_vs_exact": None, "wall_time_s": 0.0, "n_steps": 0, "dt": None,
                                   "integrator": args.integrator}), indent=2))
        return 2
    if out is not None:
        write_solution(out, solution)
    summary = solution.summary()
    if notes:
        summary["notes"] = notes
    if chosen is not None:
        summary["tolerance"] = chosen
    if args.out:
        summary["out"] = args.out
    if args.json:
        print(json.dumps(jsonable(summary), indent=2))
    else:
        print(format_summary(summary))
    return 0


def solution_path(out) -> Path:
    """Where to write a solution given as ``out``: refused (before the work) unless it is new or a
    solution file of dcw's (:func:`dem_cases.atomic.guard_output`); written under the user's
    spelling unless it is a link. ``dcw solve`` and ``dcw.solve`` both ask here."""
    target = guard_output(out, [], kind="solution")
    return target if Path(out).is_symlink() else Path(out)


#: ``format`` of a ``--ladder --out`` table (what lets a later ladder replace it, and nothing else).
LADDER_FORMAT = "dcw-ladder 1"


def run_ladder(args) -> int:
    try:
        grids = [int(x) for x in args.ladder.split(",")]
    except ValueError:
        raise DemInputError(f"--ladder {args.ladder!r}: expected comma-separated grid sizes, e.g. 16,32,64") from None
    mod, params, inputs, _, notes = load_problem(args)
    integrators = (args.integrator,) if args.integrator else ("euler", "ssprk3", "imex")
    for g in grids:
        check_memory(mod, params, g, args, f"--ladder {args.ladder}: ")
    total = sum(estimated_steps(mod, params, integ, g, False, inputs) for integ in integrators for g in grids)
    if total > args.max_steps:
        raise DemInputError(f"--ladder {args.ladder}: {_count(total)} time steps over its {len(grids) * len(integrators)} "
                            f"solves, above --max-steps {args.max_steps:.3g}; use fewer or coarser grids or raise "
                            f"--max-steps")
    target = guard_output(args.out, [], kind="ladder") if args.out else None  # checked before the work
    table = {"format": LADDER_FORMAT, "scene": args.scene, **error_vs_runtime(mod, params, grids, integrators, **inputs)}
    if notes:
        table["notes"] = notes
    text = json.dumps(jsonable(table), indent=2)
    if target is not None:
        write_text_atomic(target, text + "\n")
    if args.json or not args.out:
        print(text)
    return 0


def format_summary(s: dict) -> str:
    err = s["error_vs_exact"]
    scene = s["scene"]
    rows = [f"{scene}: {s['verdict']}, {s['integrator']}, {s['n_steps']} steps"
            + (f" of dt = {s['dt']:.4g} {unit_of(scene, 't_end')}" if s.get("dt") else "")
            + f", wall {s['wall_time_s']:.3g} s",
            f"  error vs exact (relative max norm): {'-' if err is None else f'{err:.3e}'}"]
    for key in ("nu", "lam", "u_inf", "depth_from_38", "w_wall", "decay_rate_measured_per_s", "decay_rate_exact_per_s",
                "local_decay_rate_per_s", "growth_rate_measured", "growth_rate_linear", "antislip_growth_rate_grid"):
        if s.get(key) is not None:
            rows.append(f"  {key:34s} {s[key]:.6g} {unit_of(scene, key)}".rstrip())
    rows += [f"  {note}" for note in s.get("notes", ())]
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
