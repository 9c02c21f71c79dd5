"""The case record: what one case of a campaign found, written by its scene's plug-in, read by the page.

One type for both sides (``dem_cases.pipeline`` writes ``record.json`` from it, ``reports.page``
reads it back), so that a key is named once. Every scene fills the same common sections; what is
its own goes into ``section`` (JSON, shown by the scene's page template) and ``figures`` (drawn by
kind, ``reports.figures``), so that adding a scene adds no field here. Fitted numbers are
``reports.estimate.Estimate`` values, units carried; the JSON form is made in one place
(:meth:`CaseRecord.to_json`).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

from reports.errors import ReportInputError
from reports.estimate import Estimate, jsonable


@dataclass
class CaseRecord:
    """One case's results.

    kernel: nu/lambda by closed form, cubature and measured contacts (``continuum.kernel`` report);
    fits: name -> :class:`Estimate`; nu_lambda_table: rows for the page; comparisons: continuum
    variant -> nu, lambda, error against the DEM, wall time; profiles: 1D figures (coordinate, DEM
    field with error, continuum curves); figures: the scene's other figures, ``{"kind", "data"}``
    (``reports.figures.FIGURES`` draws each kind); stability: integrator, grids, steps; dem:
    steady-state verdict, sizes, frames used; notes: a sentence on each disagreement; wall_time_s:
    per stage; dem_store: where the DEM run is and whether it was reused; verdict: the quantities
    (nu, nu + lambda) this case measures, DEM against kernel, for the verdict table; section: the
    scene's own results (JSON), which its page template shows.
    """

    kernel: dict = field(default_factory=dict)
    fits: dict = field(default_factory=dict)
    nu_lambda_table: list = field(default_factory=list)
    comparisons: list = field(default_factory=list)
    stability: dict = field(default_factory=dict)
    dem: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    dem_fit_error: float | None = None
    profiles: list | None = None
    figures: list = field(default_factory=list)
    scene: str = ""
    label: str = ""
    spec: dict = field(default_factory=dict)
    dem_store: dict = field(default_factory=dict)
    wall_time_s: dict = field(default_factory=dict)
    #: quantity -> the DEM value against the kernel's (``dem_cases.pipeline.verdict_entry``)
    verdict: list = field(default_factory=list)
    section: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """The record as ``record.json`` holds it (a section left at None is left out)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.default is None:
                continue
            out[f.name] = jsonable(value)
        return out

    @classmethod
    def from_json(cls, data: dict) -> "CaseRecord":
        """A record from ``record.json``; an unknown section is an error naming it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ReportInputError(f"case record: unknown section(s) {', '.join(unknown)}; "
                                   f"known: {', '.join(sorted(known))}")
        fits = {name: Estimate.from_json(e) for name, e in (data.get("fits") or {}).items()}
        return cls(**{**data, "fits": fits})
