"""Is the DEM viscosity set by the dashpots? nu_DEM against the kernel's nu across a campaign's materials.

For each scene whose cases span at least three materials and three distinct kernel viscosities (a
damping sweep: the materials differ in gamma_n or gamma_t), the DEM's nu (the verdict entries at the narrowest CG width)
against the kernel's, g = 1 and with the measured contacts, on log-log axes. The fitted slope of
log nu_DEM on log nu_kernel (weighted by the DEM values' relative errors, its error theirs
propagated) reads: about 1, the viscosity is dashpot-controlled as the kernel says; about 0,
something else sets it; between, both. Where chi^2 of the points about the line has a probability
below ``REJECT_P``, no straight line describes the sweep (the gamma_n and gamma_t sweeps can follow
laws of their own) and the reading says so instead of a slope: scaling the error by sqrt(chi^2/dof)
would not make the line right.

``dashpot_coefficients``: the shear wave's sweep as a model with one coefficient per dashpot,
nu = nu0 + a_n gamma_n + a_t gamma_t, per seed and over seeds, for the DEM and its linear response.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from reports.fits.common import combine_seeds, linear_least_squares
from reports.gap import case_gaps

#: Below this many distinct kernel values a scene's cases are no sweep.
MIN_POINTS = 3
#: A straight line whose chi^2 has a smaller probability is rejected.
REJECT_P = 0.01


def _points(cases: list, scene: str, kernel_key: str) -> list[tuple]:
    out = []
    for case in cases:
        rec = case.get("record")
        if rec is None or case["spec"]["scene"] != scene:
            continue
        entries = [e for e in rec.verdict if e["quantity"] == "nu"]
        if not entries:
            continue
        e = min(entries, key=lambda e: e.get("cg_width_d") or 0.0)
        dem, k = e["dem"], e.get(kernel_key)
        if dem.get("meaningful") and dem.get("value") and dem.get("error") and k:
            out.append((float(k), float(dem["value"]), float(dem["error"]), case["spec"]["material"]))
    return out


def slope_fit(points: list[tuple]) -> dict:
    """Weighted straight line through (log nu_kernel, log nu_DEM): slope, its error, chi^2/dof."""
    x = np.log([p[0] for p in points])
    y = np.log([p[1] for p in points])
    s = np.array([p[2] / p[1] for p in points])
    if len(np.unique(x)) < MIN_POINTS:
        return {"meaningful": False, "reason": f"fewer than {MIN_POINTS} distinct kernel values", "chi2_per_dof": None,
                "n_points": len(x), "reading": "no sweep"}
    A = np.column_stack([x, np.ones_like(x)]) / s[:, None]
    coef, *_ = np.linalg.lstsq(A, y / s, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    dof = len(x) - 2
    chi2 = float(np.sum(((y - A @ coef * s) / s) ** 2)) if dof > 0 else math.nan
    slope, se = float(coef[0]), float(math.sqrt(cov[0, 0]))
    p_value = float(stats.chi2.sf(chi2, dof)) if dof > 0 else None
    reading = (f"no straight line: chi^2/dof = {chi2 / dof:.3g} rejects it (p = {p_value:.2g}); the sweeps follow "
               f"other laws" if p_value is not None and p_value < REJECT_P else
               "dashpot-controlled (slope consistent with 1)" if abs(slope - 1) <= 2 * se else
               "set by something other than the dashpots (slope consistent with 0)" if abs(slope) <= 2 * se else
               "partly dashpot-controlled (slope between 0 and 1)" if 0 < slope < 1 else
               f"neither: slope {slope:.3g}")
    return {"meaningful": True, "slope": slope, "slope_error": se, "intercept": float(coef[1]),
            "chi2_per_dof": chi2 / dof if dof > 0 else None, "p_value": p_value, "rejected": bool(
                p_value is not None and p_value < REJECT_P), "n_points": len(x), "reading": reading}


def damping_sweeps(cases: list) -> list[dict]:
    """Per scene with a sweep: the points and the slope against both kernels."""
    out = []
    for scene in dict.fromkeys(c["spec"]["scene"] for c in cases):
        rows = {}
        for key in ("kernel_g1", "kernel_measured"):
            pts = _points(cases, scene, key)
            # a sweep varies the material: one material's kernel values also differ from case to
            # case (the density each DEM ran at), which is no sweep of the damping
            if len({p[0] for p in pts}) >= MIN_POINTS and len({p[3] for p in pts}) >= MIN_POINTS:
                rows[key] = {"points": [{"kernel": p[0], "dem": p[1], "dem_error": p[2], "material": p[3]}
                                        for p in pts], "fit": slope_fit(pts)}
        if rows:
            out.append({"scene": scene, **rows})
    return out


#: The linear model of the dashpot coefficients: its parameters and units (nu per gamma: m^2/s per 1/s).
DASHPOT_NAMES = ("nu0_m2_s", "a_n_m2", "a_t_m2")
DASHPOT_UNITS = ("m^2/s", "m^2", "m^2")


def _mode1_points(cases: list, step: str) -> dict:
    """(polarization, seed) -> [(gamma_n, gamma_t, nu, error)]: mode 1's nu = 2 Gamma / k^2 (m^2/s) of
    each shear-wave case whose gap decomposition has ``step`` (``dem_cases.ringdown_gap``), with the
    dashpots of its material in 1/s."""
    out: dict = {}
    for case, rec, gap in case_gaps(cases):
        dash = gap.get("dashpots") or {}
        if dash.get("unit") != "1/s" or dash.get("gamman") is None or dash.get("gammat") is None:
            continue
        row = gap["modes"][0]
        st = {s["name"]: s for s in row["steps"]}[step]
        g, se, k = st["gamma_1_s"], st["error_1_s"], row["k_1_m"]
        if g is None or se is None or not (math.isfinite(g) and math.isfinite(se) and se > 0):
            continue
        key = (rec.dem.get("polarization"), case["spec"].get("seed"))
        out.setdefault(key, []).append((float(dash["gamman"]), float(dash["gammat"]), 2 * g / k**2, 2 * se / k**2))
    return out


def _seed_fit(points: list):
    """nu = nu0 + a_n gamma_n + a_t gamma_t through one seed's points (weighted by their errors)."""
    gn, gt, nu, se = (np.array([p[i] for p in points]) for i in range(4))
    design = np.column_stack([np.ones_like(gn), gn, gt])
    if len(points) < 4 or len(np.unique(gn)) < 2 or len(np.unique(gt)) < 2:
        return None
    return linear_least_squares(design, nu, DASHPOT_NAMES, DASHPOT_UNITS, sigma=se,
                                model_name="nu = nu0 + a_n gamma_n + a_t gamma_t")


def dashpot_coefficients(cases: list) -> list[dict]:
    """Per polarization of a shear-wave damping sweep: mode 1's nu (m^2/s) linear in the dashpots,
    nu = nu0 + a_n gamma_n + a_t gamma_t, fitted per seed (each seed rings all its materials down
    from one packing, so a seed's points share that packing and its intercept) and combined over
    the seeds (``combine_seeds``: the mean, its error the larger of the propagated and the seeds'
    scatter times Student's t); for the DEM and, beside it, for the packing's linear response
    from the DEM's start (``ringdown_gap``: step "linear response, all modes"). Each seed's chi^2/dof
    and p-value say whether the line holds within the fits' errors; it is never used to rescale them."""
    out = []
    dem_points = _mode1_points(cases, "DEM")
    lin_points = _mode1_points(cases, "linear response, all modes")
    for pol in sorted({key[0] for key in dem_points}, key=str):
        entry = {"scene": "shear_wave", "polarization": pol,
                 "quantity": "nu of mode 1 (2 Gamma/k^2)" + (" = nu + lambda" if pol == "longitudinal" else "")}
        for name, pts in (("dem", dem_points), ("linear", lin_points)):
            seeds = sorted(s for (p, s) in pts if p == pol)
            fits = {s: _seed_fit(pts[(pol, s)]) for s in seeds}
            fits = {s: f for s, f in fits.items() if f is not None}
            if not fits:
                continue
            comb = combine_seeds(list(fits.values()), seeds=list(fits))
            entry[name] = {"combined": comb.to_json(),
                           "per_seed": [{"seed": s, "n_points": f.n_points, "chi2_per_dof": f.reduced_chi2,
                                         "p_value": f.p_value, "rejected": bool(f.p_value is not None and
                                                                                f.p_value < REJECT_P),
                                         "fit": f.to_json()} for s, f in fits.items()]}
        if "dem" in entry:
            out.append(entry)
    return out
