"""Inclined plane: the depth profile u(y) of the DEM against (32)-(36) and the exact solution (37)-(38).

CG: a profile along the plane's normal z (time average over the steady window, base particles as
boundary). y is the height above the base's surface (mean base-centre height + d/2); the free surface
h is the highest bin whose density is at least half the bulk density. Fits: (37) for nu, k, u_inf
with the vertex (38) against h; the Bagnold profile; mu(I). The stress budget of the layer
(``dem_cases.pipeline.budget``): which part of the stress carries the momentum, against the weight,
with the non-affinity factors and the decomposition of DEM / kernel into factors.
Continuum: the steady inclined problem with k and h from the DEM for each nu variant.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from coarse.analysis import Analysis
from coarse.contact_analyses import ContactTableAnalysis
from coarse.field_analysis import FieldsAnalysis, FieldsOptions
from coarse.stress_budget import StressBudgetAnalysis
from continuum.forcelaw import PairLaw
from continuum.problems import inclined as inclined_problem
from coarse.analysis import Results
from dem_cases.pipeline import (CaseContext, fit_entry, frames_label, kernel_values, nu_lambda_rows, profile,
                                relative_rms, state_packing_fraction, steady_frames, steady_verdict, time_to_steady,
                                variants, verdict_entry, WIDE_CG_D)
from dem_cases.pipeline.budget import budget_record
from dem_cases.pipeline.plugin import ScenePlugin
from reports.estimate import Estimate
from reports.fits.inclined import fit_bagnold, fit_inclined, mu_of_i
from reports.record import CaseRecord

SURFACE_FRACTION = 0.5  # the free surface: density falls below this fraction of the bulk density
BULK_MARGIN_D = 2.0  # mu(I) leaves out this many diameters above the base and below the surface


class _BaseSurface(Analysis):
    """Mean height (m) of the frozen base particles' centres in the run's first frame (for stores
    that do not record the base's surface)."""

    frames = [0]

    def prepare(self, system, frames):
        self.base = system.is_boundary

    def single_frame(self, data):
        self.z = float(np.mean(data.frame.position[self.base, 2]))

    def conclude(self) -> float:
        return self.z


def _layer(prof, z_base: float):
    """The flowing layer of a CG depth profile: z, y = z - z_base (m), density, u and its error,
    the bins above the base, the bulk density, the dense bins, the free surface h (m), the bins to
    fit and their errors (None unless all are finite and positive)."""
    z = np.asarray(prof.coords["z"])
    rho = np.asarray(prof.fields["density"])
    u = np.asarray(prof.fields["velocity"])[:, 0]
    u_err = np.asarray(prof.errors["velocity"])[:, 0]
    y = z - z_base
    inside = (y > 0) & np.isfinite(rho)
    rho_bulk = float(np.median(rho[inside & (rho > 0.1 * np.nanmax(rho))])) if inside.any() else float("nan")
    dense = inside & (rho >= SURFACE_FRACTION * rho_bulk)
    h = float(y[dense].max()) if dense.any() else float("nan")
    ok = dense & np.isfinite(u)
    sigma = u_err[ok] if np.all(np.isfinite(u_err[ok])) and np.all(u_err[ok] > 0) else None
    return z, y, rho, u, u_err, inside, rho_bulk, dense, h, ok, sigma


def _bins(prof) -> dict:
    """The CG kernel's cutoff and the bin width (m): the profile fits take the correlation the
    kernel's overlap induces between bins from them."""
    z = np.asarray(prof.coords["z"])
    return {"kernel_cutoff_m": prof.kernel.cutoff, "bin_width_m": float(z[1] - z[0])}


def _nu_of(prof, z_base: float, theta: float, G: float, steady: bool) -> Estimate:
    """nu (37) of a CG profile (a :func:`fit_entry`)."""
    z, y, _, u, _, _, _, _, h, ok, sigma = _layer(prof, z_base)
    fit = fit_inclined(y[ok], u[ok], theta, G, sigma=sigma, h_m=h if h > 0 else None, h_se_m=0.5 * (z[1] - z[0]),
                       steady=steady, **_bins(prof))
    return fit_entry(fit.physical, "nu_m2_s")


def _stress_budget(ctx: CaseContext, budget, layer: Results, theta: float, G: float, kernel: dict,
                   nu_fit: Estimate) -> dict:
    """The stress budget of sigma_xz over the middle half of the layer (``dem_cases.pipeline.budget``),
    with the shear stress the weight requires beside it."""
    z, y, rho, u, inside, rho_bulk, h, ok = (layer[k] for k in ("z", "y", "rho", "u", "inside", "rho_bulk", "h", "ok"))
    d = ctx.material.particles.diameter
    if not (h > 0 and ok.sum() >= 3):
        return {"meaningful": False, "reason": "no free surface"}
    mid = ok & (y > 0.25 * h) & (y < 0.75 * h)
    rate, rate_err = float("nan"), None
    if mid.sum() >= 4:  # the slope's error scaled by the residuals (the bins' errors are correlated)
        (rate, _), cov = np.polyfit(y[mid], u[mid], 1, cov=True)
        rate, rate_err = float(rate), math.sqrt(cov[0, 0])
    elif mid.sum() >= 2:
        rate = float(np.polyfit(y[mid], u[mid], 1)[0])
    # the shear stress the weight requires: sigma_xz(y) = -Int_y^h rho g sin(theta) dy' (compression positive)
    dz = float(z[1] - z[0])
    above = np.where(inside, np.nan_to_num(rho), 0.0)
    weight = -G * math.sin(math.radians(theta)) * (np.cumsum(above[::-1])[::-1] - 0.5 * above) * dz
    return budget_record(budget, mid, (0, 2), rate, rho_bulk, kernel, ctx.material, nu_fit, weight,
                         x_m=y, shown=(y > -2 * d) & (y < h + 3 * d), coordinate="z above the base",
                         shear_rate_error_1_s=rate_err)


def _budget_sentence(stress_budget: dict) -> str:
    f = stress_budget["decomposition"]["factors"]
    na = stress_budget["non_affinity"]
    return ("Where the viscosity lives (middle half of the layer): " + ", ".join(
        f"{k} {v:.2g}" for k, v in stress_budget["shares_of_total"].items() if v is not None and abs(v) > 0.01)
        + " of the shear stress; non-affinity of the normal dashpots "
        + (f"{na['normal']['value']:.3g}" if na["normal"]["value"] is not None else "n/a")
        + ", of the tangential " + (f"{na['tangential']['value']:.3g}" if na["tangential"]["value"] is not None
                                    else "n/a") + "; DEM / kernel(g = 1) = "
        + " x ".join(f"{k} {v['value']:.3g}" for k, v in f.items() if v["value"] is not None) + ".")


class InclinedPlugin(ScenePlugin):
    scene = "inclined"

    def analyses(self, ctx: CaseContext) -> dict:
        frames = steady_frames(ctx)
        options = FieldsOptions(geometry="profile:z",
                                fields=("density", "velocity", "kinetic_stress", "contact_stress"), average="time")
        out = {"profile": FieldsAnalysis(options, frames), "table": ContactTableAnalysis(frames),
               "budget": StressBudgetAnalysis(options, PairLaw(ctx.material.contact), frames),
               "wide": FieldsAnalysis(replace(options, fields=("density", "velocity"), width=f"{WIDE_CG_D}d"), frames)}
        if "base_surface_z" not in (ctx.attrs.get("scene_attrs") or {}):
            out["base"] = _BaseSurface()
        return out

    def fit(self, ctx: CaseContext, cg: Results) -> Results:
        p = ctx.params
        theta = float(p.theta_deg)
        d = ctx.material.particles.diameter
        verdict = steady_verdict(ctx)
        steady = verdict.get("verdict") == "steady"
        # the base's surface as the scene built it; older stores: the mean base-centre height (of the
        # first frame, then read in the same pass) + d/2
        scene_attrs = ctx.attrs.get("scene_attrs") or {}
        z_base = float(scene_attrs["base_surface_z"]) if "base" not in cg else cg.base + 0.5 * d
        G = float(np.linalg.norm(ctx.system.gravity))  # m/s^2: the magnitude of the store's tilted gravity
        prof = cg.profile
        z, y, rho, u, u_err, inside, rho_bulk, dense, h, ok, sigma = _layer(prof, z_base)
        layer = Results(z=z, y=y, rho=rho, u=u, u_err=u_err, inside=inside, rho_bulk=rho_bulk, h=h, ok=ok)
        phi, phi_err = state_packing_fraction(rho[inside], ctx.material.particles.density,
                                              error_kg_m3=np.asarray(prof.errors["density"])[inside])
        kernel = kernel_values(ctx, cg.table, packing_fraction=phi, packing_fraction_error=phi_err)
        with ctx.stage("fit"):
            fit = fit_inclined(y[ok], u[ok], theta, G, sigma=sigma, h_m=h if h > 0 else None,
                               h_se_m=0.5 * (z[1] - z[0]), steady=steady, **_bins(prof))
            bag = fit_bagnold(y[ok], u[ok], h, sigma=sigma, slip=True, steady=steady, **_bins(prof)) if h > 0 else None
            stress = np.asarray(prof.fields["kinetic_stress"]) + np.asarray(prof.fields["contact_stress"])
            shear_rate = np.gradient(u, z)
            # CG stresses are positive in compression (sigma = sum f (x) b): a down-slope shear then has
            # sigma_xz < 0 < sigma_zz, so the friction coefficient is -sigma_xz / sigma_zz.
            # mu(I) of the bulk: the base's and the surface's layers (2 d each) are left out
            bulk = ok & (y >= BULK_MARGIN_D * d) & (y <= h - BULK_MARGIN_D * d)
            mui = mu_of_i(y[bulk], shear_rate[bulk], -stress[bulk, 0, 2], stress[bulk, 2, 2], d,
                          ctx.material.particles.density, theta, **_bins(prof))
        if not steady:
            mui = replace(mui, meaningful=False, reason=f"the flow is not steady ({verdict.get('verdict')})")
        elif not bulk.any():
            mui = replace(mui, meaningful=False, reason=f"no bin {BULK_MARGIN_D:g} d above the base and below the "
                          f"surface (layer {h / d:.3g} d deep)")
        fits = {"nu (37)": fit_entry(fit.physical, "nu_m2_s"), "u_inf (37)": fit_entry(fit.physical, "u_inf_m_s"),
                "k (36)": fit_entry(fit.physical, "k_1_m"), "vertex (38)": fit_entry(fit.physical, "vertex_m"),
                "free surface h (density)": Estimate(h, 0.5 * float(z[1] - z[0]), "m", bool(h > 0),
                                                     "" if h > 0 else "no dense layer")}
        if bag is not None:
            fits["Bagnold A"] = fit_entry(bag, bag.names[0])
        return Results(theta=theta, verdict=verdict, steady=steady, z_base=z_base, G=G, layer=layer, kernel=kernel,
                       fit=fit, bag=bag, mui=mui, fits=fits)

    def solve(self, ctx: CaseContext, cg: Results, f: Results) -> Results:
        k_fit, layer = f.fits["k (36)"], f.layer
        k_value = k_fit.value if k_fit.meaningful and k_fit.value > 0 else None
        comparisons, curves, why = [], {}, None
        if not f.steady:
            why = (f"No continuum solve: the DEM flow is not steady (detector: {f.verdict.get('verdict')}); "
                   "(37) describes a steady flow.")
        elif k_value is None:
            why = (f"No continuum solve: the slip coefficient k of (36) is undetermined by the fit "
                   f"({k_fit.reason or 'not positive'}); no value is assumed.")
        elif layer.h > 0:
            y, u, ok = layer.y, layer.u, layer.ok
            for name, nu, lam in variants(f.kernel, f.fits["nu (37)"].value):
                with ctx.stage("solve"):
                    sol = inclined_problem.solve(inclined_problem.Params(nu=nu, g=f.G, theta_deg=f.theta, k=k_value,
                                                                         h=layer.h))
                model = np.interp(y[ok], sol.coords["y"], sol.fields["u"])
                comparisons.append({"variant": name, "nu": nu, "lam": lam, "error_vs_dem": relative_rms(model, u[ok]),
                                    "wall_time_s": sol.wall_time_s, "verdict": sol.verdict, "k_1_m": k_value,
                                    "k_source": "fit of (37)", "u_inf_model_m_s": float(sol.fields["u"][0])})
                curves[name] = {"x": sol.coords["y"].tolist(), "y": sol.fields["u"].tolist()}
        return Results(comparisons=comparisons, curves=curves, why_not=why)

    def record(self, ctx: CaseContext, cg: Results, f: Results, s: Results) -> CaseRecord:
        fit, bag, mui, fits, kernel, layer, theta = f.fit, f.bag, f.mui, f.fits, f.kernel, f.layer, f.theta
        d = ctx.material.particles.diameter
        nu_fit = fits["nu (37)"]
        notes = [kernel["message"]]
        if fit.vertex_consistent is not None:
            notes.append(f"The vertex of the fitted parabola (38) lies {fit.vertex_minus_h_m:.3g} m from the measured "
                         f"free surface ({fit.vertex_check_sigma:.2g} sigma): "
                         + ("consistent." if fit.vertex_consistent else
                            "(38) does not place the surface where the DEM has it."))
        if not nu_fit.meaningful:
            notes.append(f"No DEM viscosity from (37): {nu_fit.reason}.")
        misfit = {"parabola (37)": fit.profile.rms_residual, "Bagnold": bag.rms_residual if bag is not None else None}
        fitted = {k: v for k, v in misfit.items() if v is not None and math.isfinite(v)}
        if fitted:
            notes.append("Misfit (rms residual): " + ", ".join(f"{k} {v:.3g} m/s" for k, v in fitted.items()) + ".")
        if mui.meaningful:
            notes.append(f"mu(I): mean sigma_xz/sigma_zz = {mui.mu_mean:.3g} +- {mui.mu_mean_se:.2g} against "
                         f"tan(theta) = {mui.tan_theta:.3g} ({mui.deviation_sigma:.2g} sigma).")
        if s.why_not:
            notes.append(s.why_not)
        stress_budget = _stress_budget(ctx, cg.budget, layer, theta, f.G, kernel, nu_fit)
        if stress_budget.get("meaningful"):
            notes.append(_budget_sentence(stress_budget))
        prof, wide, verdict = cg.profile, cg.wide, f.verdict
        y, u, u_err, ok, inside, rho = layer.y, layer.u, layer.u_err, layer.ok, layer.inside, layer.rho
        return CaseRecord(
            kernel=kernel,
            fits=fits,
            nu_lambda_table=nu_lambda_rows(kernel, {"DEM fit of (37)": (nu_fit.value, nu_fit.error, None, None)}),
            comparisons=s.comparisons,
            dem_fit_error=nu_fit.relative_error,
            profiles=[profile(f"downslope velocity u(z) (the paper's u(y)), theta = {theta:g} deg", y[ok], u[ok],
                              u_err[ok], "z above the base (m)", "u (m/s)", s.curves),
                      profile(f"packing fraction phi(z), theta = {theta:g} deg", y[inside],
                              rho[inside] / ctx.material.particles.density, np.full(int(inside.sum()), np.nan),
                              "z above the base (m)", "phi", {})],
            figures=[{"kind": "stress_budget", "data": stress_budget}] if stress_budget.get("meaningful") else [],
            section={"mu_of_i": {"meaningful": mui.meaningful, "mu_mean": mui.mu_mean, "mu_mean_se": mui.mu_mean_se,
                                 "tan_theta": mui.tan_theta, "reason": mui.reason,
                                 "inertial_number": np.where(np.isfinite(mui.inertial_number), mui.inertial_number,
                                                             None).tolist()},
                     "stress_budget": stress_budget},
            stability={"integrator": "steady direct sparse solve", "grid": inclined_problem.DEFAULT_GRID,
                       "cg": prof.report["width_convention"], "cg_grid": prof.report["grid"]},
            dem={"steady_state": verdict.get("verdict"), "n_particles": prof.report["n_particles"],
                 "frames_used": frames_label(steady_frames(ctx)), "theta_deg": theta,
                 "steady_evidence": {k: {q: st.get(q) for q in ("mean", "drift", "fluctuation", "flat")}
                                     for k, st in (verdict.get("series") or {}).items()},
                 **time_to_steady(ctx, verdict),
                 "packing_fraction_bulk": layer.rho_bulk / ctx.material.particles.density,
                 "momentum_balance_rel_rms": (prof.report.get("momentum_balance") or {}).get("relative_rms")},
            notes=notes,
            verdict=[verdict_entry("nu", entry, kernel, res.kernel.cutoff / d, res.report["n_particles"],
                                   "parabola (37) fitted to the CG velocity profile u(y) of the steady window")
                     for entry, res in ((nu_fit, prof), (_nu_of(wide, f.z_base, theta, f.G, f.steady), wide))],
        )


PLUGIN = InclinedPlugin()
