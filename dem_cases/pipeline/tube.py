"""Tube: radial profile w(r) of the DEM against (28)->(30) with the wall condition (29) and (31).

CG: a radial profile about the tube axis (time average over the steady window, block errors) and
an axial density profile per frame (density waves). Fit: nu and w_inf by (31); the wall's axial
force against the weight. Continuum: the steady tube problem with w_inf from the fit (or, without
a meaningful fit, the DEM's outermost-bin velocity) for each nu variant.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from coarse.contact_analyses import ContactTableAnalysis, WallForceAnalysis
from coarse.field_analysis import FieldsAnalysis, FieldsOptions
from coarse.stress_budget import StressBudgetAnalysis
from continuum.forcelaw import PairLaw
from continuum.problems import tube as tube_problem
from coarse.analysis import Results
from dem_cases.pipeline import (CaseContext, fit_entry, frames_label, kernel_values, nu_lambda_rows, profile,
                                relative_rms, state_packing_fraction, steady_frames, steady_verdict, variants,
                                verdict_entry, WIDE_CG_D)
from dem_cases.pipeline.budget import budget_record
from dem_cases.pipeline.plugin import ScenePlugin
from reports.estimate import Estimate
from reports.fits.tube import density_waves, fit_tube, wall_force_check
from reports.record import CaseRecord



def _wall_force_z(totals: np.ndarray) -> tuple[float | None, float | None]:
    """Mean and standard error over frames of the wall's total axial force on the grains (N)."""
    if len(totals) < 2:
        return None, None
    fz = totals[:, 2]
    return float(fz.mean()), float(fz.std(ddof=1) / math.sqrt(len(fz)))


def _axial_velocity(radial, R: float):
    """r (m), w(r) and its error (m/s) of a radial CG profile, the bins inside the tube with a finite
    w, and their errors (None unless all are finite and positive)."""
    r = np.asarray(radial.coords["r"])
    w = np.asarray(radial.fields["velocity"])[:, 2]
    w_err = np.asarray(radial.errors["velocity"])[:, 2]
    ok = np.isfinite(w) & (r <= R)  # the CG box reaches past the wall; those bins hold no grains
    sigma = w_err[ok] if np.all(np.isfinite(w_err[ok])) and np.all(w_err[ok] > 0) else None
    return r, w, w_err, ok, sigma


def _nu_of(radial, R: float, G: float, steady: bool) -> Estimate:
    """nu (31) of a radial CG profile (a :func:`fit_entry`)."""
    r, w, _, ok, sigma = _axial_velocity(radial, R)
    return fit_entry(fit_tube(r[ok], w[ok], R, G, sigma=sigma, steady=steady, **_bins(radial)).physical, "nu_m2_s")


def _bins(radial) -> dict:
    """The CG kernel's cutoff and the bin width (m), for the bin-bin correlation of the profile fit."""
    r = np.asarray(radial.coords["r"])
    return {"kernel_cutoff_m": radial.kernel.cutoff, "bin_width_m": float(r[1] - r[0])}


def _budget(budget, r, w, w_err, rho, R: float, G: float, ctx: CaseContext, kernel: dict, nu_fit: dict) -> dict:
    """The stress budget of sigma_zr over the outer half of the tube (R/2 < r < R - d), where a
    sheared flow has its shear; not meaningful when the slope dw/dr there is within 3 standard
    errors of 0 (a plug)."""
    d = ctx.material.particles.diameter
    region = (r > 0.5 * R) & (r < R - d) & np.isfinite(w)
    if region.sum() < 3:
        return {"meaningful": False, "reason": "fewer than 3 bins between R/2 and R - d"}
    weights = 1.0 / np.where(np.isfinite(w_err[region]) & (w_err[region] > 0), w_err[region], np.nan)
    if not np.all(np.isfinite(weights)):
        weights = None
    (slope, _), cov = np.polyfit(r[region], w[region], 1, w=weights, cov="unscaled" if weights is not None else True)
    if not abs(slope) > 3.0 * math.sqrt(cov[0, 0]):
        return {"meaningful": False, "reason": f"no resolved shear between R/2 and R - d (dw/dr = {slope:.3g} "
                f"+- {math.sqrt(cov[0, 0]):.2g} 1/s): a plug flow"}
    inside = np.where(r <= R, np.nan_to_num(rho), 0.0)
    # the shear stress the weight requires: sigma_zr(r) = (1/r) Int_0^r rho g_z r' dr' (compression positive)
    dr = float(r[1] - r[0])
    weight = -G * np.cumsum(inside * r) * dr / np.where(r > 0, r, np.inf)
    rho_bulk = float(np.median(inside[region]))
    return budget_record(budget, region, (2, 0), float(slope), rho_bulk, kernel, ctx.material, nu_fit, weight,
                         shown=r <= R, coordinate="r", shear_rate_error_1_s=math.sqrt(cov[0, 0]))


class TubePlugin(ScenePlugin):
    scene = "tube"

    def analyses(self, ctx: CaseContext) -> dict:
        frames = steady_frames(ctx)
        options = FieldsOptions(geometry="radial:z", fields=("density", "velocity"), average="time")
        return {"radial": FieldsAnalysis(options, frames),
                "axial": FieldsAnalysis(FieldsOptions(geometry="profile:z", fields=("density",), average="none")),
                "table": ContactTableAnalysis(frames), "wall": WallForceAnalysis(frames),
                "wide": FieldsAnalysis(replace(options, width=f"{WIDE_CG_D}d"), frames),
                "budget": StressBudgetAnalysis(options, PairLaw(ctx.material.contact), frames)}

    def fit(self, ctx: CaseContext, cg: Results) -> Results:
        R = float(ctx.params.radius)
        verdict = steady_verdict(ctx)
        steady = verdict.get("verdict") == "steady"
        G = float(-ctx.system.gravity[2])  # m/s^2, the store's gravity (along -z)
        r, w, w_err, ok, sigma = _axial_velocity(cg.radial, R)
        rho = np.asarray(cg.radial.fields["density"])
        # the whole section (the first cylindrical cell's bias would skew a dense-cell selection)
        phi, phi_err = state_packing_fraction(rho[r <= R], ctx.material.particles.density, cell_volume=r[r <= R],
                                              dense_only=False,
                                              error_kg_m3=np.asarray(cg.radial.errors["density"])[r <= R])
        kernel = kernel_values(ctx, cg.table, packing_fraction=phi, packing_fraction_error=phi_err)
        with ctx.stage("fit"):
            fit = fit_tube(r[ok], w[ok], R, G, sigma=sigma, steady=steady, **_bins(cg.radial))
            waves = density_waves(cg.axial.coords["z"], cg.axial.fields["density"])
            fz, fz_se = _wall_force_z(cg.wall)
            total_mass = float(ctx.system.mass[ctx.system.flowing].sum())
            balance = wall_force_check(fz, total_mass, G, fz_se) if fz is not None else None
        nu_fit = fit_entry(fit.physical, "nu_m2_s")
        winf_fit = fit_entry(fit.physical, "w_inf_m_s")
        return Results(R=R, verdict=verdict, steady=steady, G=G, r=r, w=w, w_err=w_err, ok=ok, rho=rho,
                       kernel=kernel, waves=waves, balance=balance, nu=nu_fit, w_inf=winf_fit)

    def solve(self, ctx: CaseContext, cg: Results, f: Results) -> Results:
        w_inf = f.w_inf.value if f.w_inf.meaningful else float(-f.w[f.ok][-1])
        comparisons, curves = [], {}
        for name, nu, lam in variants(f.kernel, f.nu.value):
            with ctx.stage("solve"):
                sol = tube_problem.solve(tube_problem.Params(nu=nu, g=f.G, R=f.R, w_inf=w_inf))
            w_model = np.interp(f.r[f.ok], sol.coords["r"], sol.fields["w"])
            comparisons.append({"variant": name, "nu": nu, "lam": lam, "error_vs_dem": relative_rms(w_model, f.w[f.ok]),
                                "wall_time_s": sol.wall_time_s, "verdict": sol.verdict,
                                "w_inf_m_s": w_inf, "w_inf_source": "fit" if f.w_inf.meaningful else "DEM wall bin"})
            curves[name] = {"x": sol.coords["r"].tolist(), "y": sol.fields["w"].tolist()}
        return Results(comparisons=comparisons, curves=curves)

    def record(self, ctx: CaseContext, cg: Results, f: Results, s: Results) -> CaseRecord:
        kernel, nu_fit, waves, balance, r, w, w_err, ok = f.kernel, f.nu, f.waves, f.balance, f.r, f.w, f.w_err, f.ok
        fits = {"nu (31)": nu_fit, "w_inf (31)": f.w_inf}
        stress_budget = _budget(cg.budget, r, w, w_err, f.rho, f.R, f.G, ctx, kernel, nu_fit)
        notes = [kernel["message"]]
        if not stress_budget["meaningful"]:
            notes.append(f"No stress budget: {stress_budget['reason']}.")
        if not nu_fit.meaningful:
            notes.append(f"No DEM viscosity from (31): {nu_fit.reason}.")
        else:
            notes.append(f"DEM nu from (31) is {nu_fit.value / kernel['nu_cubature']:.3g} times the kernel's (g = 1).")
        notes.append(shear_sentence(r[ok], w[ok], w_err[ok], f.G, kernel["nu_cubature"]))
        if waves.flagged:
            notes.append(f"Density waves along the axis: relative rms {waves.relative_rms:.3g} ({waves.criterion}).")
        if balance is not None:
            fits["wall force / weight"] = Estimate.of(balance.ratio, balance.ratio_se if math.isfinite(balance.ratio_se)
                                                      else None, "1")
            if not balance.consistent:
                notes.append(f"The wall carries {balance.ratio:.3g} of the weight ({balance.criterion}): "
                             "the flow is not in a steady force balance.")
        radial, wide = cg.radial, cg.wide
        return CaseRecord(
            kernel=kernel,
            fits=fits,
            nu_lambda_table=nu_lambda_rows(kernel, {"DEM fit of (31)": (nu_fit.value, nu_fit.error, None, None)}),
            comparisons=s.comparisons,
            dem_fit_error=nu_fit.relative_error,
            profiles=[profile("axial velocity w(r), time average", r[ok], w[ok], w_err[ok], "r (m)", "w (m/s)",
                              s.curves)],
            figures=[{"kind": "stress_budget", "data": stress_budget}] if stress_budget["meaningful"] else [],
            section={"stress_budget": stress_budget,
                     "density_waves": {"flagged": waves.flagged, "relative_rms": waves.relative_rms,
                                       "criterion": waves.criterion,
                                       "dominant_wavelength_m": waves.dominant_wavelength_m}},
            stability={"integrator": "steady direct sparse solve", "grid": tube_problem.DEFAULT_GRID,
                       "cg": radial.report["width_convention"], "cg_grid": radial.report["grid"]},
            dem={"steady_state": f.verdict.get("verdict"), "n_particles": radial.report["n_particles"],
                 "frames_used": frames_label(steady_frames(ctx)),
                 "mass_rel_error_max": radial.report.get("mass_rel_error_max")},
            notes=notes,
            verdict=[verdict_entry("nu", entry, kernel, res.kernel.cutoff / ctx.material.particles.diameter,
                                   res.report["n_particles"],
                                   "(31) fitted to the CG radial profile w(r) of the steady window")
                     for entry, res in ((nu_fit, radial), (_nu_of(wide, f.R, f.G, f.steady), wide))],
        )


PLUGIN = TubePlugin()


def shear_sentence(r_m, w_m_s, w_err_m_s, g_m_s2: float, nu_kernel_m2_s: float) -> str:
    """What (27) with a constant nu predicts across the section against what the DEM does: the
    axial velocity's difference between the innermost and the outermost resolved bin (m/s), from
    the parabola g (r_b^2 - r_a^2) / (4 nu) at the kernel's nu, and measured with its error."""
    if len(r_m) < 2:
        return "Too few resolved bins to compare the shear across the section."
    ra, rb = float(r_m[0]), float(r_m[-1])
    predicted = g_m_s2 * (rb * rb - ra * ra) / (4.0 * nu_kernel_m2_s)
    measured = float(w_m_s[-1] - w_m_s[0])  # w < 0 downwards: positive when the centre moves faster
    error = float(np.hypot(w_err_m_s[-1], w_err_m_s[0]))
    kind = ("a plug: the section moves as one body within its errors" if abs(measured) <= 2 * error else
            "sheared across the section")
    return (f"Across the section (r = {ra:.3g} to {rb:.3g} m): (27) with the kernel's constant nu = "
            f"{nu_kernel_m2_s:.3g} m^2/s predicts the centre to move {predicted:.3g} m/s faster than the outer bin; "
            f"the DEM's difference is {measured:.3g} +- {error:.2g} m/s ({kind}).")
