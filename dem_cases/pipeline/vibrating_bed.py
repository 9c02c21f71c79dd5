"""Vibrated bed: the DEM's mean flow against both continuum forms of Section 7, like with like.

DEM: per-frame plane CG (x by vertical) of density and momentum over the steady window, grouped
into blocks of whole forcing periods (``reports.fits.bed_flow``): the mean roll field with its
errors, whether it is resolved, its noise-corrected rms roll speed, its rolls' circulations.
Continuum: (49)-(50) as printed (``form = paper``) and the consistent compressible form, in the
paper's dimensionless units with the stated scales (length W, the container width; time sqrt(W/g);
so g = 1, omega* = omega sqrt(W/g), a* = a/W, nu* = nu sqrt(W/g)/W^2), in a box of width 1 by the
DEM's measured bed height H/W, at the DEM's Gamma, started from rest as the DEM bed is, and averaged
over its last ``AVERAGE_PERIODS`` forcing periods as the DEM is averaged over whole periods.
Compared: the rms roll speeds (the DEM's with its error, or its upper bound where no mean flow is
resolved) and, where both flows exist, the stream functions' correlation beside the DEM's own
split-half correlation. What the scene cannot test is said on the page: the DEM bed has a free
surface and leaves the plate (the continuum's box is closed at H), and the Navier coefficient k
and the equation of state are the problem's defaults, not measured.
"""
from __future__ import annotations

import math

import numpy as np

from coarse.contact_analyses import ContactTableAnalysis
from coarse.field_analysis import FieldsAnalysis, FieldsOptions
from continuum.problems import vibrating_bed as bed
from coarse.analysis import Results
from dem_cases.pipeline import CaseContext, frames_label, kernel_values, nu_lambda_rows, steady_frames, steady_verdict
from dem_cases.pipeline.plugin import ScenePlugin
from reports.errors import ReportInputError
from reports.estimate import Estimate
from reports.fits import bed_flow
from reports.record import CaseRecord

CONTINUUM_GRID = 33
#: The height (m) of the container's inner floor about which it oscillates: the bed's heights and the
#: continuum box's start there.
FLOOR_Y = 0.0
#: From rest, the slowest viscous mode of the box decays within about one forcing period at the
#: kernel's nu (rate nu* pi^2 (1 + (W/H)^2) ~ 1.8 per time unit at demo size): 10 periods, the
#: last 5 averaged, are periodic.
CONTINUUM_PERIODS = 10.0
AVERAGE_PERIODS = 5.0
CG_WIDTH = "2d"  # rolls are a few diameters across or more: smooth the CG noise at 2 d ...
CG_CELL_D = 1.0  # ... on cells one diameter wide
#: The bed's comparison is of rms roll speeds, kept off the error-versus-time figure.
ROLL_SPEED = "rms roll speed: (continuum - DEM) / DEM"
LIMITS = ("What this scene tests: whether a continuum form predicts the amplitude (and, where the DEM resolves one, "
          "the pattern) of the mean convective flow of a vibrated bed of the same height at the same Gamma. What it "
          "cannot test: the DEM bed has a free surface and leaves the plate once a period (Gamma > 1), while the "
          "continuum's box is closed at the bed height with a free-slip lid; the Navier coefficient k of the walls "
          "and the equation of state (A, exponent) are the problem's defaults, not measured in the DEM.")


def _verdict(dem_rms: dict, cont_rms: float) -> tuple[float | None, str]:
    """(relative difference, sentence) of a continuum's rms roll speed against the DEM's."""
    if dem_rms["resolved"]:
        rel = (cont_rms - dem_rms["value"]) / dem_rms["value"]
        z = abs(cont_rms - dem_rms["value"]) / dem_rms["error"]
        return rel, (f"{'agrees with' if z <= 2 else 'differs from'} the DEM's rms roll speed "
                     f"({z:.2g} DEM errors)")
    bound = dem_rms["upper_bound"]
    if bound is None:
        return None, f"not tested: the DEM's mean flow is not measured ({dem_rms['reason']})"
    if cont_rms > bound:
        return None, (f"refuted: its rms roll speed {cont_rms:.3g} m/s exceeds the DEM's upper bound {bound:.3g} m/s "
                      "(2 errors; the DEM resolves no mean flow)")
    return None, (f"not tested: its rms roll speed {cont_rms:.3g} m/s is below the DEM's upper bound {bound:.3g} m/s "
                  "(the DEM resolves no mean flow)")


def _dem_flow(flow, unmeasured: str, dem_rms: dict, circulations: list) -> dict:
    """The DEM's mean flow as the page shows it: measured or not, resolved or not, with its numbers."""
    resolved = flow is not None and flow.resolved
    dem_flow = {"measured": flow is not None, "reason": "" if flow is not None else unmeasured, "resolved": resolved,
                "rms_roll_speed": dem_rms, "limits": LIMITS, "rolls": circulations if resolved else []}
    if flow is not None:
        dem_flow.update(resolved_fraction=flow.resolved_fraction, criterion=flow.criterion(), n_blocks=flow.n_blocks,
                        periods_per_block=flow.periods_per_block, mean_square_roll_speed_m2_s2=flow.mean_square_m2_s2,
                        mean_square_roll_speed_error_m2_s2=flow.mean_square_error_m2_s2,
                        split_half_correlation=flow.split_half_correlation)
    return dem_flow


class VibratingBedPlugin(ScenePlugin):
    scene = "vibrating_bed"

    def analyses(self, ctx: CaseContext) -> dict:
        vertical = 1 if ctx.params.geometry == "2d" else 2
        d = ctx.material.particles.diameter
        extent = ctx.box.hi - ctx.box.lo
        bins = (max(3, int(extent[0] / (CG_CELL_D * d))), max(3, int(extent[vertical] / (CG_CELL_D * d))))
        frames = steady_frames(ctx)
        return {"plane": FieldsAnalysis(FieldsOptions(geometry="plane:xy" if vertical == 1 else "plane:xz",
                                                      fields=("density", "momentum"), average="none", width=CG_WIDTH,
                                                      bins=bins), frames),
                "table": ContactTableAnalysis(frames)}

    def fit(self, ctx: CaseContext, cg: Results) -> Results:
        p = ctx.params
        W = float(p.width)
        vertical = 1 if p.geometry == "2d" else 2
        res = cg.plane
        G = float(np.linalg.norm(ctx.system.gravity))  # m/s^2, the store's gravity
        names = list(res.coords)
        x, y = np.asarray(res.coords[names[0]]), np.asarray(res.coords[names[1]])
        rho, mom = np.asarray(res.fields["density"]), np.asarray(res.fields["momentum"])
        period = 2.0 * math.pi / float(p.omega)
        kernel = kernel_values(ctx, cg.table, dimension=2)
        unmeasured = ""
        with ctx.stage("fit"):
            try:
                flow = bed_flow.block_mean_flow(x, y, res.times, rho, mom[..., 0], mom[..., vertical], period)
            except ReportInputError as exc:  # too short a window: the DEM's mean flow is not measured
                flow, unmeasured = None, str(exc)
            if flow is not None:
                dem_rms = bed_flow.rms_speed(flow.mean_square_m2_s2, flow.mean_square_error_m2_s2)
                dem_rolls, circulations = bed_flow.roll_circulations(flow)
            else:
                dem_rms = {"value": None, "error": None, "upper_bound": None, "resolved": False, "reason": unmeasured}
                dem_rolls, circulations = None, []
        # bed height: the top of the highest row whose mean density is at least half the largest row's,
        # from the container's inner floor (its mean position: the floor oscillates about z = 0)
        row = rho.mean(axis=(0, 1))
        H = float(y[row >= 0.5 * np.max(row)].max() + 0.5 * (y[1] - y[0]) - FLOOR_Y) if np.max(row) > 0 else W
        T0 = math.sqrt(W / G)
        return Results(W=W, G=G, x=x, y=y, H=H, T0=T0, kernel=kernel, flow=flow, unmeasured=unmeasured,
                       dem_rms=dem_rms, dem_rolls=dem_rolls, circulations=circulations,
                       scale={"length_m": W, "time_s": T0, "velocity_m_s": W / T0, "nu_m2_s": W * W / T0})

    def solve(self, ctx: CaseContext, cg: Results, f: Results) -> Results:
        W, T0, scale, kernel, flow = f.W, f.T0, f.scale, f.kernel, f.flow
        x0, y0 = -0.5 * W, FLOOR_Y  # the container's inner lower left corner
        omega, a = float(ctx.params.omega), float(attrs_amplitude(ctx))
        nu_star, lam_star = kernel["nu_cubature"] / scale["nu_m2_s"], kernel["lambda_cubature"] / scale["nu_m2_s"]
        solutions, comparisons = {}, []
        # from the container's lower left corner, as the continuum's box: x/W in [0, 1], y/W from the floor
        fields2d = {} if flow is None else {"DEM (mean over whole periods)": {
            "x": ((f.x - x0) / W).tolist(), "y": ((f.y - y0) / W).tolist(), "u": flow.u.T.tolist(),
            "v": flow.v.T.tolist(), "x_label": "x / W", "y_label": "y / W", "speed_label": "speed (m/s)"}}
        h = 1.0 / (CONTINUUM_GRID - 1)
        height = max(4, round(f.H / W / h)) * h  # the grid needs a whole number of steps in the height
        for form in ("paper", "consistent"):
            params = bed.Params(nu=nu_star, lam=lam_star, omega=omega * T0, a=a / W, width=1.0, height=height,
                                form=form, t_end=CONTINUUM_PERIODS * 2 * math.pi / (omega * T0), g=1.0, v0=0.0)
            variant = f"{form} form, kernel g = 1"
            with ctx.stage("solve"):
                try:
                    # the linear prediction of a growth (an eigenvalue solve, ~0.2 s) only for a form that grows
                    sol = bed.solve(params, grid=CONTINUUM_GRID, adapt=True, average_periods=AVERAGE_PERIODS,
                                    predict=False)
                    if sol.verdict == "grows":
                        sol.extras["growth_rate_linear"] = bed.linear_growth_rate(params, CONTINUUM_GRID)
                except RuntimeError as exc:  # a blow-up of the consistent form is a result, not a crash
                    comparisons.append({"variant": variant, "nu": kernel["nu_cubature"],
                                        "lam": kernel["lambda_cubature"], "error_vs_dem": None, "wall_time_s": None,
                                        "error_kind": ROLL_SPEED, "verdict": f"failed: {exc}"})
                    continue
            mean_u, mean_v = sol.fields.get("v1_mean"), sol.fields.get("v2_mean")
            entry = {"message": sol.message, "verdict": sol.verdict, "dt": sol.dt, "n_steps": sol.n_steps,
                     "growth_rate_measured": sol.extras.get("growth_rate_measured"),
                     "growth_rate_linear": sol.extras.get("growth_rate_linear"),
                     "average_steps": sol.extras.get("average_steps")}
            comp = {"variant": variant, "nu": kernel["nu_cubature"], "lam": kernel["lambda_cubature"],
                    "error_kind": ROLL_SPEED, "wall_time_s": sol.wall_time_s}
            if mean_u is None or not (np.all(np.isfinite(mean_u)) and np.all(np.isfinite(mean_v))):
                comparisons.append({**comp, "error_vs_dem": None,
                                    "verdict": f"{sol.verdict}: no mean over the last {AVERAGE_PERIODS:g} periods"})
                solutions[form] = entry
                continue
            cu, cv = np.asarray(mean_u) * scale["velocity_m_s"], np.asarray(mean_v) * scale["velocity_m_s"]
            cx, cy = np.asarray(sol.coords["x"]) * W, np.asarray(sol.coords["y"]) * W
            rms = bed_flow.continuum_rms_speed(cu, cv)
            rel, sentence = _verdict(f.dem_rms, rms)
            pattern = (bed_flow.pattern_correlation(flow, cx + x0, cy + y0, cu, cv) if flow is not None else
                       {"correlation": None, "error": None, "dem_split_half": None})
            entry.update(rms_roll_speed_m_s=rms, pattern=pattern)
            solutions[form] = entry
            comparisons.append({**comp, "error_vs_dem": rel, "rms_roll_speed_m_s": rms,
                                "stream_correlation": pattern["correlation"],
                                "stream_correlation_error": pattern["error"],
                                "verdict": f"{sol.verdict}; {sentence}"})
            ru, rv = bed_flow.continuum_roll_field(cu, cv)
            fields2d[f"{form} form (mean over the last {AVERAGE_PERIODS:g} periods)"] = {
                "x": (cx / W).tolist(), "y": (cy / W).tolist(), "u": ru.T.tolist(), "v": rv.T.tolist(),
                "x_label": "x / W", "y_label": "y / W", "speed_label": "speed (m/s)"}
        return Results(solutions=solutions, comparisons=comparisons, fields2d=fields2d, omega=omega, a=a,
                       nu_star=nu_star, lam_star=lam_star)

    def record(self, ctx: CaseContext, cg: Results, f: Results, s: Results) -> CaseRecord:
        W, T0, H, flow, dem_rms, dem_rolls, kernel = f.W, f.T0, f.H, f.flow, f.dem_rms, f.dem_rolls, f.kernel
        omega, a = s.omega, s.a
        resolved = flow is not None and flow.resolved
        notes = [kernel["message"],
                 f"Scales: length W = {W:g} m, time sqrt(W/g) = {T0:.4g} s; nu* = {s.nu_star:.4g}, "
                 f"lambda* = {s.lam_star:.4g}, omega* = {omega * T0:.4g}, a* = {a / W:.4g}; the continuum box is the "
                 f"DEM's bed height H = {H:.4g} m; the Navier k is the problem's default (not measured).", LIMITS]
        if flow is None:
            notes.append(f"DEM mean flow not measured: {f.unmeasured}.")
        else:
            speed = (f"{dem_rms['value']:.3g} +- {dem_rms['error']:.2g} m/s" if dem_rms["resolved"] else
                     f"below {dem_rms['upper_bound']:.3g} m/s (2 errors)")
            notes.append(f"DEM mean flow: {flow.resolved_fraction:.0%} of the bed's cells resolved "
                         f"({flow.criterion()}); rms roll speed {speed}.")
        for form, sol in s.solutions.items():
            if sol["verdict"] == "grows":
                notes.append(f"The {form} form grows (measured rate {sol['growth_rate_measured']}, linear prediction "
                             f"{sol['growth_rate_linear']}): a property of the model as printed, not a numerical "
                             "failure.")
        gamma = a * omega**2 / f.G
        rms_fit = (Estimate.of(dem_rms["value"], dem_rms["error"], "m/s") if dem_rms["resolved"] else
                   Estimate.missing("m/s", f"no mean flow resolved: below {dem_rms['upper_bound']:.3g} m/s (2 errors)"
                                    if dem_rms["upper_bound"] is not None else f"not measured: {dem_rms['reason']}"))
        rolls_ok = bool(resolved and dem_rolls.meaningful)
        res = cg.plane
        return CaseRecord(
            kernel=kernel,
            fits={"DEM rms roll speed": rms_fit,
                  "DEM rolls": (Estimate.of(dem_rolls.n_rolls, None, "count") if rolls_ok else
                                Estimate(None, None, "count", False,
                                         "" if resolved else "the DEM's mean flow is not resolved")),
                  "Gamma = a omega^2 / g": Estimate.of(gamma, None, "1")},
            nu_lambda_table=nu_lambda_rows(kernel, {}),
            comparisons=s.comparisons,
            figures=[{"kind": "streamlines", "data": s.fields2d}] if s.fields2d else [],
            section={"rolls": {"dem": {**dem_rolls.to_json(), "circulations": f.circulations}}
                     if dem_rolls is not None else None,
                     "continuum": s.solutions, "bed_flow": _dem_flow(flow, f.unmeasured, dem_rms, f.circulations)},
            stability={"integrator": bed.DEFAULT_INTEGRATOR, "grid": CONTINUUM_GRID,
                       "simulated (forcing periods)": CONTINUUM_PERIODS,
                       "averaged over the last (forcing periods)": AVERAGE_PERIODS,
                       **{f"time step ({form} form), units of sqrt(W/g)": sol["dt"] for form, sol in s.solutions.items()},
                       "cg": res.report["width_convention"], "cg_grid": res.report["grid"]},
            dem={"steady_state": steady_verdict(ctx).get("verdict"), "n_particles": res.report["n_particles"],
                 "frames_used": frames_label(steady_frames(ctx)), "bed_height_m": H, "Gamma (a omega^2 / g, dimensionless)": gamma},
            notes=notes,
        )


PLUGIN = VibratingBedPlugin()


def attrs_amplitude(ctx: CaseContext) -> float:
    """The container's vibration amplitude a (m), as the scene recorded it."""
    return float(ctx.attrs["scene_attrs"]["amplitude"])
