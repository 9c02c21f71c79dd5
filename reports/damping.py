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
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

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
