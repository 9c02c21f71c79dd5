"""Vibrated bed: convection rolls of the DEM against both continuum forms of Section 7.

CG: a plane x-(vertical) field of the velocity, time-averaged over the steady window (whole forcing
periods average the container's own motion out). Rolls: number, sense and circulation of the sign
regions of the stream function (``reports.fits.rolls``), empty bins above the bed taken as no flow.
Continuum: (49)-(50) as printed (``form = paper``) and the consistent compressible form, in the
paper's dimensionless units with the stated scales: length W (the container width), time
sqrt(W/g), so g = 1, omega* = omega sqrt(W/g), a* = a/W, nu* = nu sqrt(W/g)/W^2; the box is
width 1 by the bed height H/W. The Navier coefficient k is not measured by the DEM: the problem's
default (k = 5 per unit length W) is used and stated.
"""
from __future__ import annotations

import math

import numpy as np

from coarse.contact_analyses import ContactTableAnalysis
from coarse.field_analysis import FieldsAnalysis, FieldsOptions
from continuum.problems import vibrating_bed as bed
from dem_cases.pipeline import (CaseContext, analyse_store, frames_label, kernel_values, nu_lambda_rows,
                                steady_frames, steady_verdict)
from reports.fits.rolls import compare_rolls, find_rolls
from reports.record import CaseRecord

CONTINUUM_GRID = 33
CONTINUUM_PERIODS = 3.0
CG_WIDTH = "2d"  # rolls are a few diameters across or more: smooth the CG noise at 2 d ...
CG_CELL_D = 1.0  # ... on cells one diameter wide
#: The bed's comparison is a score, not a relative error: kept off the error-versus-time figure.
ROLL_SCORE = "roll mismatch (0: same number and senses of rolls, 1: not)"


def roll_field(u, v):
    """(u, v - <v>_x): the rolls are what is left when the horizontally uniform (breathing) vertical
    motion is taken out, row by row; the same for DEM and continuum fields (x is the first axis)."""
    v = np.asarray(v, float)
    return np.asarray(u, float), v - np.nanmean(v, axis=0, keepdims=True)


def _rolls_json(r):
    out = r.to_json()
    out["n_rolls"] = r.n_rolls if r.meaningful else None
    return out


def analyse(ctx: CaseContext) -> dict:
    p = ctx.params
    W = float(p.width)
    vertical = 1 if p.geometry == "2d" else 2
    plane = "plane:xy" if vertical == 1 else "plane:xz"
    verdict = steady_verdict(ctx)
    frames = steady_frames(ctx)
    d = ctx.material.particles.diameter
    extent = ctx.box.hi - ctx.box.lo
    bins = (max(3, int(extent[0] / (CG_CELL_D * d))), max(3, int(extent[vertical] / (CG_CELL_D * d))))
    res, table = analyse_store(ctx, [
        FieldsAnalysis(FieldsOptions(geometry=plane, fields=("density", "velocity"), average="time", width=CG_WIDTH,
                                     bins=bins), frames), ContactTableAnalysis(frames)])
    G = float(np.linalg.norm(ctx.system.gravity))  # m/s^2, the store's gravity
    names = list(res.coords)
    x, y = np.asarray(res.coords[names[0]]), np.asarray(res.coords[names[1]])
    vel = np.asarray(res.fields["velocity"])
    rho = np.asarray(res.fields["density"])
    u, v = vel[..., 0], vel[..., vertical]
    kernel = kernel_values(ctx, table, dimension=2)
    with ctx.stage("fit"):
        dem_rolls = find_rolls(x, y, *roll_field(u, v), nan_as_zero=True)
    filled = np.nanmax(rho) > 0
    # bed height: the highest row whose mean density is at least half the bulk density
    row = np.nanmean(np.where(np.isfinite(rho), rho, 0.0), axis=0)
    H = float(y[row >= 0.5 * np.max(row)].max() - y.min()) if filled else W
    T0 = math.sqrt(W / G)
    scale = {"length_m": W, "time_s": T0, "velocity_m_s": W / T0, "nu_m2_s": W * W / T0}
    omega, a = float(p.omega), float(attrs_amplitude(ctx))
    nu_star, lam_star = kernel["nu_cubature"] / scale["nu_m2_s"], kernel["lambda_cubature"] / scale["nu_m2_s"]
    solutions, comparisons, fields2d = {}, [], {}
    ru, rv = roll_field(u, v)  # the figures show what the roll count sees
    # from the container's lower left corner, as the continuum's box: x/W in [0, 1], y/W from the floor
    x0, y0 = x[0] - 0.5 * (x[1] - x[0]), y[0] - 0.5 * (y[1] - y[0])
    fields2d["DEM (time average)"] = {"x": ((x - x0) / W).tolist(), "y": ((y - y0) / W).tolist(),
                                      "u": np.nan_to_num(ru).T.tolist(), "v": np.nan_to_num(rv).T.tolist(),
                                      "x_label": "x / W", "y_label": "y / W", "speed_label": "speed (m/s)"}
    h = 1.0 / (CONTINUUM_GRID - 1)
    height = max(4, round(H / W / h)) * h  # the grid needs a whole number of steps in the height
    for form in ("paper", "consistent"):
        params = bed.Params(nu=nu_star, lam=lam_star, omega=omega * T0, a=a / W, width=1.0, height=height,
                            form=form, t_end=CONTINUUM_PERIODS * 2 * math.pi / (omega * T0), g=1.0)
        with ctx.stage("solve"):
            try:
                sol = bed.solve(params, grid=CONTINUUM_GRID, adapt=True)
            except RuntimeError as exc:  # a blow-up of the consistent form is a result, not a crash
                comparisons.append({"variant": f"{form} form, kernel g = 1", "nu": kernel["nu_cubature"],
                                    "lam": kernel["lambda_cubature"], "error_vs_dem": None, "wall_time_s": None,
                                    "error_kind": ROLL_SCORE,
                                    "verdict": f"failed: {exc}"})
                continue
        cx, cy = np.asarray(sol.coords["x"]), np.asarray(sol.coords["y"])
        v1, v2 = np.asarray(sol.fields["v1"]), np.asarray(sol.fields["v2"])
        rolls = find_rolls(cx, cy, *roll_field(v1, v2), nan_as_zero=True) if np.all(np.isfinite(v1)) else None
        cmp_ = compare_rolls(dem_rolls, rolls) if rolls is not None else None
        solutions[form] = {"rolls": _rolls_json(rolls) if rolls is not None else None,
                           "growth_rate_measured": sol.extras.get("growth_rate_measured"),
                           "growth_rate_linear": sol.extras.get("growth_rate_linear"),
                           "message": sol.message, "verdict": sol.verdict, "dt": sol.dt, "n_steps": sol.n_steps}
        comparisons.append({"variant": f"{form} form, kernel g = 1", "nu": kernel["nu_cubature"],
                            "lam": kernel["lambda_cubature"],
                            "error_vs_dem": None if cmp_ is None else float(not (cmp_.same_number and cmp_.same_senses)),
                            "error_kind": ROLL_SCORE,
                            "wall_time_s": sol.wall_time_s, "verdict": sol.verdict,
                            "same_number_of_rolls": None if cmp_ is None else cmp_.same_number,
                            "same_senses": None if cmp_ is None else cmp_.same_senses})
        if np.all(np.isfinite(v1)):
            cu, cv = roll_field(v1, v2)
            fields2d[f"{form} form"] = {"x": cx.tolist(), "y": cy.tolist(), "u": cu.T.tolist(), "v": cv.T.tolist(),
                                        "x_label": "x / W", "y_label": "y / W",
                                        "speed_label": "speed (units of sqrt(g W))"}
    notes = [kernel["message"],
             f"Scales: length W = {W:g} m, time sqrt(W/g) = {T0:.4g} s; nu* = {nu_star:.4g}, lambda* = {lam_star:.4g}, "
             f"omega* = {omega * T0:.4g}, a* = {a / W:.4g}; the Navier k is the problem's default (not measured).",
             "error_vs_dem for the bed is 0 when the continuum form has the DEM's number and senses of rolls, 1 otherwise.",
             "Rolls are counted in (u, v - <v>_x): the horizontally uniform vertical (breathing) motion is taken out "
             "row by row, for the DEM's time average and the continuum's final state alike."]
    if dem_rolls.meaningful:
        notes.append(f"DEM: {dem_rolls.n_rolls} roll(s), senses {', '.join(dem_rolls.senses) or '-'}.")
    else:
        notes.append(f"DEM rolls not meaningful: {dem_rolls.reason}.")
    for form, s in solutions.items():
        if s["verdict"] == "grows":
            notes.append(f"The {form} form grows (measured rate {s['growth_rate_measured']}, linear prediction "
                         f"{s['growth_rate_linear']}): a property of the model as printed, not a numerical failure.")
    gamma = a * omega**2 / G
    return CaseRecord(
        kernel=kernel,
        fits={"DEM rolls": {"value": dem_rolls.n_rolls if dem_rolls.meaningful else None, "error": None, "unit": "count",
                               "meaningful": dem_rolls.meaningful, "reason": dem_rolls.reason},
                 "Gamma = a omega^2 / g": {"value": gamma, "error": None, "unit": "1", "meaningful": True, "reason": ""}},
        nu_lambda_table=nu_lambda_rows(kernel, {}),
        comparisons=comparisons,
        rolls={"dem": _rolls_json(dem_rolls), **{f: s["rolls"] for f, s in solutions.items()}},
        continuum=solutions,
        fields2d=fields2d,
        scales=scale,
        stability={"integrator": bed.DEFAULT_INTEGRATOR, "grid": CONTINUUM_GRID, "periods": CONTINUUM_PERIODS,
                      **{f"time step ({f} form), units of sqrt(W/g)": s["dt"] for f, s in solutions.items()},
                      "cg": res.report["width_convention"], "cg_grid": res.report["grid"]},
        dem={"steady_state": verdict.get("verdict"), "n_particles": res.report["n_particles"],
                "frames_used": frames_label(frames), "bed_height_m": H, "Gamma": gamma},
        notes=notes,
    )


def attrs_amplitude(ctx: CaseContext) -> float:
    """The container's vibration amplitude a (m), as the scene recorded it."""
    return float(ctx.attrs["scene_attrs"]["amplitude"])
