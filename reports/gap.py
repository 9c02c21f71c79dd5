"""The shear wave's gap from the kernel's decay rate to the DEM's ring-down (each case's record:
``section["gap"]``, written by ``dem_cases.ringdown_gap``), combined over the seeds of a group of
cases that differ only in their seed: per mode, every step's rate (1/s), every factor, DEM / kernel
and the shares of the mode's energy loss, each the mean over the seeds with the error of
``combine_seeds`` (the larger of the propagated error and the seeds' scatter times Student's t).
A step without a statistical error (the kernel with g = 1, the affine dashpots) enters with 0."""
from __future__ import annotations

from reports.estimate import Estimate
from reports.fits.common import combine_seeds
from reports.verdicts import all_seeds_label, as_fit

SHARES = ("affine_dissipated_share", "nonaffine_dissipated_share", "transferred_share")


def _combined(values: list, seeds: list, unit: str) -> dict:
    """{value, error, n_seeds} of (value, error) pairs over seeds; None values are no seed's."""
    fits = [as_fit("x", Estimate.of(v, e or 0.0, unit)) for v, e in values if v is not None]
    if not fits:
        return {"value": None, "error": None, "n_seeds": 0}
    c = combine_seeds(fits, seeds=[s for s, (v, _) in zip(seeds, values) if v is not None]).to_json()
    par = c["parameters"]["x"]
    return {"value": par["mean"], "error": par["stderr"], "n_seeds": c["n_meaningful"]}


def case_gaps(cases: list):
    """(case, record, gap section) of every case whose decomposition was made, in order."""
    for case in cases:
        rec = case.get("record")
        gap = (rec.section or {}).get("gap") if rec is not None else None
        if gap and gap.get("meaningful") and gap["modes"]:
            yield case, rec, gap


def _gaps(members: list) -> tuple[list, list, str | None]:
    found = list(case_gaps(members))
    polarization = next((rec.dem.get("polarization") for _, rec, _ in found if rec.dem), None)
    return [g for _, _, g in found], [c["spec"].get("seed") for c, _, _ in found], polarization


def gap_over_seeds(groups: list[list[dict]]) -> list[dict]:
    """Per group with at least two seeds' decompositions: its label and, per mode, the combined
    steps, factors, DEM / kernel and shares (module doc)."""
    out = []
    for members in groups:
        gaps, seeds, polarization = _gaps(members)
        if len(gaps) < 2:
            continue
        modes = []
        for i, row in enumerate(gaps[0]["modes"]):
            rows = [g["modes"][i] for g in gaps if len(g["modes"]) > i]
            steps = [{"name": st["name"], **_combined([(r["steps"][j]["gamma_1_s"], r["steps"][j]["error_1_s"])
                                                         for r in rows], seeds, "1/s")}
                     for j, st in enumerate(row["steps"])]
            factors = [{"name": fa["name"], **_combined([(r["factors"][j]["value"], r["factors"][j]["error"])
                                                         for r in rows], seeds, "1")}
                       for j, fa in enumerate(row["factors"])]
            shares = {n: _combined([(r["shares"]["parameters"][n]["value"], r["shares"]["parameters"][n]["stderr"])
                                    if r["shares"]["meaningful"] else (None, None) for r in rows], seeds, "1")
                      for n in SHARES}
            modes.append({"mode": row["mode"], "k_1_m": row["k_1_m"], "steps": steps, "factors": factors,
                          "dem_over_kernel": _combined([(r["dem_over_kernel"], r["dem_over_kernel_error"]) for r in rows],
                                                       seeds, "1"), "shares": shares})
        label = (members[0].get("status") or {}).get("label", members[0]["spec"]["scene"])
        out.append({"label": all_seeds_label(label), "seeds": seeds,
                    "polarization": polarization, "modes": modes})
    return out
