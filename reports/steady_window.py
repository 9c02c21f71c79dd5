"""The steady window of an inclination sweep: per material, which angles give a steady flow, and
whether those flows carry the weight as a steady uniform flow must.

A steady, uniform flow down a plane inclined at theta balances its weight exactly:
-sigma_xz / sigma_zz = tan(theta) at every depth (compression positive). The bulk stress ratio
(``mu_of_i.mu_mean``, the base's and the surface's layers left out, its error from the correlated
bins) against tan(theta) is therefore a check of the DEM and of the coarse-graining, not a model:
agreement within ``TOLERANCE`` (2 %) with an honest error is required. Rows are built only from
records of the ``inclined`` scene; a material enters when its cases span at least two angles.
"""
from __future__ import annotations

import math

from reports.quantities import material_name

#: Required agreement of the bulk stress ratio with tan(theta) (relative).
TOLERANCE = 0.02


def _row(case: dict) -> dict:
    rec = case["record"]
    dem = rec.dem or {}
    mui = rec.section.get("mu_of_i") or {}
    theta = float(dem.get("theta_deg", case["spec"]["params"].get("theta_deg", math.nan)))
    tan = math.tan(math.radians(theta))
    row = {"theta_deg": theta, "tan_theta": tan, "steady_state": dem.get("steady_state"),
           "evidence": dem.get("steady_evidence") or {}, "steady_since_s": dem.get("steady_since_s"),
           "wall_time_to_steady_s": dem.get("wall_time_to_steady_s"),
           "packing_fraction_bulk": dem.get("packing_fraction_bulk"), "seed": case["spec"].get("seed"),
           "case_key": case.get("key"),
           "stress_ratio": None, "stress_ratio_error": None, "deviation": None, "deviation_error": None,
           "within_tolerance": None, "reason": mui.get("reason") or ""}
    if mui.get("meaningful"):
        mu, se = float(mui["mu_mean"]), float(mui["mu_mean_se"])
        dev, dev_se = mu / tan - 1.0, se / tan
        row.update(stress_ratio=mu, stress_ratio_error=se, deviation=dev, deviation_error=dev_se,
                   within_tolerance=bool(abs(dev) <= TOLERANCE))
    bag = (rec.fits or {}).get("Bagnold A")
    row["bagnold_A"] = bag.value if bag and bag.meaningful else None
    row["bagnold_A_error"] = bag.error if bag and bag.meaningful else None
    row["bagnold_reason"] = "" if bag and bag.meaningful else ((bag.reason if bag else "") or "no fit")
    cont = (rec.dem_store or {}).get("continuation") or {}
    row["continued_from_deg"] = cont.get("from") if cont.get("continued") else None
    row["start"] = (f"from the steady flow at {cont['from']:g} deg" if cont.get("continued")
                    else "poured bed (no steady flow below)" if cont else "poured bed")
    return row


def steady_windows(cases: list) -> list[dict]:
    """Per material of the ``inclined`` cases spanning >= 2 angles: rows by angle (``_row``), the
    steady angles and their range."""
    by_material: dict = {}
    for case in cases:
        if case.get("record") is None or case["spec"]["scene"] != "inclined":
            continue
        by_material.setdefault(material_name(case["spec"]["material"]), []).append(case)
    out = []
    for material, group in by_material.items():
        rows = sorted((_row(c) for c in group), key=lambda r: (r["theta_deg"], r["seed"] or 0))
        if len({r["theta_deg"] for r in rows}) < 2:
            continue
        steady = sorted({r["theta_deg"] for r in rows if r["steady_state"] == "steady"})
        continued = any(r["continued_from_deg"] is not None for r in rows)
        window = f"{steady[0]:g}-{steady[-1]:g} deg" if steady else "no steady angle"
        if continued and steady:
            # a continued case keeps flowing where a poured bed might not start (hysteresis)
            window += " (some angles continued from a steady flow below: the flowing branch, not a poured bed's window)"
        out.append({"material": material, "rows": rows, "steady_angles_deg": steady, "window": window,
                    "continued": continued,
                    "checked": sum(1 for r in rows if r["within_tolerance"] is not None),
                    "passed": sum(1 for r in rows if r["within_tolerance"])})
    return out


def evidence_text(evidence: dict) -> str:
    """The detector's numbers in one line: per series, drift against fluctuation over the window."""
    parts = []
    for name, s in evidence.items():
        drift, fl = s.get("drift"), s.get("fluctuation")
        if drift is None or fl is None or not (math.isfinite(drift) and math.isfinite(fl)):
            continue
        parts.append(f"{name} drift {drift:.2g} / fluct. {fl:.2g}{'' if s.get('flat') else ' (not flat)'}")
    return "; ".join(parts)
