"""The shear wave's ring-down predicted with no free parameter: the prepared packing's linear response
against the DEM, per case, mode and seed.

Each shear-wave case whose gap decomposition was made (``dem_cases.ringdown_gap``, the case
record's ``section["gap"]``) carries, per mode, the decay rate of the packing's linear response rung
down from the DEM's own initial velocities ("linear response, all modes": mass, stiffness with the
law's tangent stiffness and the prestress, dashpots, nothing fitted) and the DEM's ("DEM"), both
fitted by the same ring-down fit. Read as viscosities (Kelvin-Voigt, nu = 2 Gamma / k^2 transverse,
(nu + lambda) longitudinal, m^2/s), their ratio lin / DEM is the prediction's error; it is the same
packing on both sides, so no realisation scatter enters.

``ratio_error_bound`` combines the two fits' relative errors as if independent. It is a bound, not
a standard error: both series start from the same state and share what the fit cannot describe
(the other modes' ringing), so their fit errors are positively correlated and largely cancel in
the ratio. Measured on the damping campaign's 84 rated rows (demo size, 3 seeds, both
polarizations, modes 1-3), the ratios lie within 0.12 % of 1 at the median against a median bound
of 6 %. A row is within the tolerance when |lin / DEM - 1| <= ``TOLERANCE``: the value, not
the bound, decides.
"""
from __future__ import annotations

import math

from reports.gap import case_gaps

#: The prediction holds for a mode when the linear response's rate is within this of the DEM's.
TOLERANCE = 0.10
LINEAR_STEP, DEM_STEP = "linear response, all modes", "DEM"


def _nu(step: dict, k: float) -> tuple:
    """(nu, error) in m^2/s of a step's (Gamma, error) at wavenumber k (1/m); Nones without a fit."""
    g, se = step.get("gamma_1_s"), step.get("error_1_s")
    if g is None or not math.isfinite(g) or g <= 0:
        return None, None
    return 2 * g / k**2, (2 * se / k**2 if se is not None and math.isfinite(se) else None)


def _row(case: dict, rec, gap: dict, mode: dict) -> dict:
    steps = {s["name"]: s for s in mode["steps"]}
    k = mode["k_1_m"]
    (lin, lin_se), (dem, dem_se) = _nu(steps[LINEAR_STEP], k), _nu(steps[DEM_STEP], k)
    row = {"label": (case.get("status") or {}).get("label", case["spec"]["scene"]), "seed": case["spec"].get("seed"),
           "polarization": rec.dem.get("polarization"), "dashpots": gap.get("dashpots"),
           "mode": mode["mode"], "k_1_m": k, "nu_linear_m2_s": lin, "nu_linear_error_m2_s": lin_se,
           "nu_dem_m2_s": dem, "nu_dem_error_m2_s": dem_se, "ratio": None, "ratio_error_bound": None, "within": False,
           "contacts_opened": gap.get("contacts_opened_all_modes"), "reason": ""}
    if lin is None or dem is None:
        row["reason"] = (steps[LINEAR_STEP].get("reason") or "no linear-response rate") if lin is None else "no DEM rate"
        return row
    ratio = lin / dem
    row.update(ratio=ratio, within=bool(abs(ratio - 1) <= TOLERANCE),
               ratio_error_bound=ratio * math.hypot((lin_se or 0.0) / lin, (dem_se or 0.0) / dem))
    return row


def linear_vs_dem(cases: list) -> dict | None:
    """Per case and mode: nu_lin, nu_DEM (m^2/s), their ratio with its error and whether it is within
    ``TOLERANCE``; with the count within and the worst row. None when no case has a decomposition."""
    rows = [_row(case, rec, gap, mode) for case, rec, gap in case_gaps(cases) for mode in gap["modes"]]
    if not rows:
        return None
    rows.sort(key=lambda r: (r["polarization"] or "", (r["dashpots"] or {}).get("gamman") or 0.0,
                             (r["dashpots"] or {}).get("gammat") or 0.0, r["mode"], r["seed"] or 0))
    rated = [r for r in rows if r["ratio"] is not None]
    worst = max(rated, key=lambda r: abs(r["ratio"] - 1), default=None)
    return {"tolerance": TOLERANCE, "rows": rows, "n_rows": len(rows), "n_within": sum(r["within"] for r in rows),
            "n_without_rate": len(rows) - len(rated),
            "worst": {k: worst[k] for k in ("label", "mode", "ratio", "ratio_error_bound")} if worst else None}
