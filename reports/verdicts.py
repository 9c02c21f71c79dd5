"""The verdict table: do nu and lambda from the kernel integrals predict the DEM, and by how much?

From the ``verdict`` entries of the case records (``dem_cases.pipeline.verdict_entry``) alone.
Per scene and quantity (nu from the transverse ring-down, the inclined profile or the tube
profile; nu + lambda from the longitudinal ring-down, hence lambda = (nu + lambda) - nu, paired per seed: the
two polarizations of a seed ring down on one packing, so the difference is taken seed by seed and
its scatter over the seeds is the error):

- the kernel's value with g = 1 at the state the DEM ran at, and with the contacts the DEM measured
  (means over the seeds);
- the DEM value combined over the seeds of the headline size and CG width
  (``reports.fits.common.combine_seeds``: mean, scatter over seeds with Student's t factor for few
  seeds, propagated per-fit errors, the larger counts);
- the ratio DEM / kernel per seed, combined the same way;
- the trend with system size (the ratio at the other size relative to the headline's) and with the
  CG width (the headline width against the other), each with its error;
- when the data cannot say, a reason in words ("one seed: no scatter", "one size: no trend").

The headline is the largest system size present and the narrowest CG width; a case's size is its
particle count.
"""
from __future__ import annotations

import math
import re

import numpy as np

from reports.estimate import Estimate
from reports.fits.common import FitResult, combine_seeds
from reports.fits.dispersion import combine_exponent_values
from reports.quantities import RESOLVED_SIGMA, bound, material_name, resolved

QUANTITIES = ("nu", "lambda", "nu_plus_lambda")
SYMBOL = {"nu": "nu", "lambda": "lambda", "nu_plus_lambda": "nu + lambda"}


def all_seeds_label(label: str) -> str:
    """A case label without its seed, for a group of seeds: shear_wave[paper,small,seed=2,polarization=x]
    -> shear_wave[paper,small,polarization=x, all seeds]."""
    return re.sub(r",seed=[^,\]]*", "", label).rstrip("]") + ", all seeds]"


def as_fit(name: str, estimate: Estimate) -> FitResult:
    """An estimate as a one-parameter FitResult (what ``combine_seeds`` combines); no value without an error."""
    ok = estimate.meaningful and estimate.value is not None and estimate.error is not None
    v = float(estimate.value) if ok else math.nan
    e = float(estimate.error) if ok else math.nan
    return FitResult(model=name, names=(name,), units=(estimate.unit,), values=np.array([v]),
                     stderr=np.array([e]), covariance=np.array([[e * e]]), chi2=math.nan, dof=0, n_points=0,
                     rms_residual=math.nan, p_value=None, absolute_sigma=True, meaningful=ok,
                     reason=estimate.reason or ("" if ok else "no value"))


def _combined(name: str, entries: list[dict]) -> dict:
    """Mean over seeds with its error (the larger of seed scatter and propagated error), in words where absent."""
    if not entries:
        return {"value": None, "error": None, "n_seeds": 0, "reason": "no case"}
    comb = combine_seeds([as_fit(name, Estimate.from_json(e)) for e in entries], seeds=[e.get("seed", "?") for e in entries])
    par = comb.to_json()["parameters"][name]
    reason = comb.reason + (f" ({comb.excluded[0]})" if comb.excluded and not comb.meaningful else "")
    out = {"value": par["mean"], "error": par["stderr"], "se_seeds": par["se_seeds"],
           "se_propagated": par["se_propagated"], "n_seeds": comb.n_meaningful, "reason": reason}
    if comb.meaningful and comb.n_meaningful < 2:
        out["reason"] = "one seed: no scatter (the error is the fit's own)"
    return out


def _ratio_entries(entries: list[dict], kernel_key: str) -> list[dict]:
    out = []
    for e in entries:
        dem, k = e["dem"], e.get(kernel_key)
        ok = bool(dem.get("meaningful")) and dem.get("value") is not None and k
        out.append({"value": dem["value"] / k if ok else None,
                    "error": dem["error"] / abs(k) if ok and dem.get("error") is not None else None,
                    "meaningful": bool(ok and dem.get("error") is not None), "unit": "1",
                    "reason": dem.get("reason") or ("" if k else "no kernel value"), "seed": e.get("seed")})
    return out


def _relative_change(a: dict, b: dict) -> dict:
    """b / a - 1 with its error (first order), from two combined values."""
    if a.get("value") is None or b.get("value") is None or not a.get("error") or b.get("error") is None or not a["value"]:
        return {"value": None, "error": None, "reason": "a ratio is missing"}
    r = b["value"] / a["value"]
    err = abs(r) * math.hypot(a["error"] / a["value"], b["error"] / b["value"] if b["value"] else math.inf)
    return {"value": r - 1.0, "error": err, "reason": ""}


def _mean(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def _entries(cases: list) -> list[tuple]:
    """(scene, material, size_particles, spec size, cg width, seed, entry) for every verdict entry."""
    out = []
    for case in cases:
        rec = case.get("record")
        if rec is None:
            continue
        for e in rec.verdict:
            out.append((case["spec"]["scene"], case["spec"]["material"], case["spec"]["size"], e.get("cg_width_d"),
                        case["spec"].get("seed"), dict(e, seed=case["spec"].get("seed"))))
    return out


def _cell(entries: list[dict], name: str) -> dict:
    """Kernel values, DEM value and ratios of one (scene, quantity, size, width) cell."""
    return {"kernel_g1": _mean(e.get("kernel_g1") for e in entries),
            "kernel_measured": _mean(e.get("kernel_measured") for e in entries),
            "dem": _combined(name, [e["dem"] | {"unit": "m^2/s", "seed": e.get("seed")} for e in entries]),
            "ratio_g1": _combined("ratio", _ratio_entries(entries, "kernel_g1")),
            "ratio_measured": _combined("ratio", _ratio_entries(entries, "kernel_measured")),
            "n_particles": int(np.mean([e["n_particles"] for e in entries])), "how": entries[0].get("how", ""),
            "seeds": len(entries), **_exponent(entries)}


def _exponent(entries: list[dict]) -> dict:
    """The exponent p of Gamma = a k^p over the seeds of a cell whose entries carry one (the shear
    wave's): {"exponent": combine_exponent_values}, else nothing."""
    found = [e["exponent"] for e in entries if e.get("exponent")]
    if not found:
        return {}
    return {"exponent": combine_exponent_values([(x.get("p"), x.get("p_stderr"), x.get("meaningful")) for x in found])}


#: How lambda's DEM value is made (the row's "how").
LAMBDA_HOW = ("per seed, (nu + lambda) from the longitudinal ring-down minus nu from the transverse one on the "
              "same packing; the differences combined over the seeds")


def _paired_lambda(sums: list[dict], nus: list[dict]) -> list[dict]:
    """lambda_s = (nu + lambda)_s - nu_s for each seed with both polarizations (one packing per seed,
    so its realisation cancels), its error the two fits' in quadrature (independent ring-downs)."""
    by_seed = {e.get("seed"): e["dem"] for e in nus}
    out = []
    for e in sums:
        a, b = e["dem"], by_seed.get(e.get("seed"))
        if b is None:
            continue
        ok = all(x.get("meaningful") and x.get("value") is not None and x.get("error") is not None for x in (a, b))
        out.append({"value": a["value"] - b["value"] if ok else None,
                    "error": math.hypot(a["error"], b["error"]) if ok else None, "meaningful": ok, "unit": "m^2/s",
                    "reason": "" if ok else (a.get("reason") or b.get("reason") or "a polarization has no value"),
                    "seed": e.get("seed")})
    return out


def _difference(a: dict, b: dict, how: str, paired: list[dict]) -> dict:
    """The cell of lambda from the cells of nu + lambda (``a``) and nu (``b``): the kernel's values
    subtracted, the DEM's from the per-seed differences ``paired`` (:func:`_paired_lambda`)."""
    def sub(x, y):
        return None if x is None or y is None else x - y

    dem = (_combined("lambda", paired) if paired else
           {"value": None, "error": None, "n_seeds": 0, "reason": "no seed ran both polarizations"})
    out = {"kernel_g1": sub(a["kernel_g1"], b["kernel_g1"]), "kernel_measured": sub(a["kernel_measured"], b["kernel_measured"]),
           "dem": dem, "n_particles": a["n_particles"], "how": how, "seeds": min(a["seeds"], b["seeds"])}
    for key in ("g1", "measured"):
        k = out[f"kernel_{key}"]
        ok = dem["value"] is not None and dem["error"] is not None and k
        out[f"ratio_{key}"] = {"value": dem["value"] / k if ok else None, "error": dem["error"] / abs(k) if ok else None,
                               "n_seeds": dem["n_seeds"], "reason": "" if ok else (dem["reason"] or "no kernel value")}
    return out


def verdict_table(cases: list) -> list[dict]:
    """The verdict rows (module doc), in the campaign's scene order."""
    entries = _entries(cases)
    groups: dict = {}
    for scene, material, size, width, seed, e in entries:
        groups.setdefault((scene, material, e["quantity"]), {}).setdefault((size, width), []).append(e)
    # (scene, material file, quantity) -> (row, its cells by (size, width))
    built = {key: _row(*key, {k: _cell(v, key[2]) for k, v in cells.items()}) for key, cells in groups.items()}
    # lambda from the two polarizations of the same scene, material, size and width
    for (scene, material, quantity), (_, sum_cells) in list(built.items()):
        if quantity != "nu_plus_lambda" or (scene, material, "nu") not in built:
            continue
        nu_cells = built[(scene, material, "nu")][1]
        nu_groups, sum_groups = groups[(scene, material, "nu")], groups[(scene, material, "nu_plus_lambda")]
        cells = {k: _difference(c, nu_cells[k], LAMBDA_HOW, _paired_lambda(sum_groups[k], nu_groups[k]))
                 for k, c in sum_cells.items() if k in nu_cells}
        if cells:
            built[(scene, material, "lambda")] = _row(scene, material, "lambda", cells)
    order = {q: i for i, q in enumerate(QUANTITIES)}
    scenes = list(dict.fromkeys(c["spec"]["scene"] for c in cases))
    rows = sorted(built.values(), key=lambda rc: (scenes.index(rc[0]["scene"]) if rc[0]["scene"] in scenes else 99,
                                                  order[rc[0]["quantity"]]))
    # JSON-able: every (size, width) cell as a list entry
    return [dict(row, cells=[dict(size=k[0], cg_width_d=k[1], **c) for k, c in cells.items()]) for row, cells in rows]


def _unresolved(cell: dict, symbol: str) -> dict:
    """A cell whose DEM value lies within RESOLVED_SIGMA errors of zero: not resolved, its bound
    instead of a number (``resolved``, ``bound``), and no ratio to the kernel."""
    dem = cell["dem"]
    if resolved(dem.get("value"), dem.get("error")):
        return dict(cell, dem=dict(dem, resolved=True))
    limit = bound(dem["value"], dem["error"])
    why = f"not resolved: |{symbol}| < {RESOLVED_SIGMA:g} errors of zero, so |{symbol}| < {limit:.2g} m^2/s"
    out = dict(cell, dem=dict(dem, resolved=False, bound=limit, reason=why))
    for key in ("ratio_g1", "ratio_measured"):
        out[key] = dict(cell[key], value=None, error=None, reason=f"the DEM {symbol} is not resolved")
    return out


def _row(scene: str, material: str, quantity: str, cells: dict) -> tuple[dict, dict]:
    """One row: the headline cell (largest system, narrowest CG width) and the trends; and its cells
    as shown (an unresolved value replaced by its bound)."""
    def size_of(key):
        return cells[key]["n_particles"]

    cells = {k: _unresolved(c, SYMBOL[quantity]) for k, c in cells.items()}
    head = max(cells, key=lambda k: (size_of(k), -(k[1] if k[1] is not None else 0.0)))
    size, width = head
    row = {"scene": scene, "material": material_name(material), "material_file": material, "quantity": quantity,
           "symbol": SYMBOL[quantity], "unit": "m^2/s",
           "size": size, "cg_width_d": width, "headline": cells[head]}
    others = [k for k in cells if k[1] == width and k != head]
    if others:
        small = max(others, key=size_of)
        rel = _relative_change(cells[small]["ratio_g1"], cells[head]["ratio_g1"])
        factor = size_of(head) / max(size_of(small), 1)
        row["trend_size"] = dict(rel, from_size=small[0], to_size=size, text=rel["reason"] if rel["value"] is None
                                 else f"x{factor:.3g} particles: {rel['value'] * 100:+.2g} +- {rel['error'] * 100:.2g} %")
    else:
        row["trend_size"] = {"value": None, "error": None, "text": "one size: no trend"}
    widths = [k for k in cells if k[0] == size and k != head and k[1] is not None]
    if width is None:
        row["trend_width"] = {"value": None, "error": None, "text": "no CG enters this value: no width trend"}
    elif widths:
        other = min(widths, key=lambda k: k[1])
        rel = _relative_change(cells[head]["ratio_g1"], cells[other]["ratio_g1"])
        row["trend_width"] = dict(rel, text=rel["reason"] if rel["value"] is None else
                                  f"width {width:g} d -> {other[1]:g} d: {rel['value'] * 100:+.2g} +- "
                                  f"{rel['error'] * 100:.2g} %")
    else:
        row["trend_width"] = {"value": None, "error": None, "text": "one CG width: no trend"}
    return row, cells
