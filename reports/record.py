"""The case record: what one case of a campaign found, written by its pipeline, read by the page.

One type for both sides (``dem_cases.pipeline`` writes ``record.json`` from it, ``reports.page``
reads it back), so that a key is named once. SI units are in the names of the quantities inside.
The sections every scene fills come first; the scene-specific ones are None where a scene has none
and are then left out of ``record.json``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

from reports.errors import ReportInputError


@dataclass
class CaseRecord:
    """One case's results.

    kernel: nu/lambda by closed form, cubature and measured contacts (``continuum.kernel`` report);
    fits: name -> {value, error, unit, meaningful, reason}; nu_lambda_table: rows for the page;
    comparisons: continuum variant -> nu, lambda, error against the DEM, wall time; profiles: 1D
    figures (coordinate, DEM field with error, continuum curves); stability: integrator, grids,
    steps; dem: steady-state verdict, sizes, frames used; notes: a sentence on each disagreement;
    wall_time_s: per stage; dem_store: where the DEM run is and whether it was reused; verdict: the
    quantities (nu, nu + lambda) this case measures, DEM against kernel, for the verdict table.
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
    scene: str = ""
    label: str = ""
    spec: dict = field(default_factory=dict)
    dem_store: dict = field(default_factory=dict)
    wall_time_s: dict = field(default_factory=dict)
    #: quantity -> the DEM value against the kernel's (``dem_cases.pipeline.verdict_entry``)
    verdict: list = field(default_factory=list)
    # shear wave
    rates: dict | None = None
    ringdowns: list | None = None
    cg_initial_mode_error: float | None = None
    width_sweep: dict | None = None
    decay_table: list | None = None
    dissipation_budget: dict | None = None
    # inclined
    mu_of_i: dict | None = None
    stress_budget: dict | None = None
    misfit_rms_m_s: dict | None = None
    # tube
    density_waves: dict | None = None
    # vibrated bed
    rolls: dict | None = None
    continuum: dict | None = None
    fields2d: dict | None = None
    bed_flow: dict | None = None
    scales: dict | None = None

    def to_json(self) -> dict:
        """The record as ``record.json`` holds it (scene-specific sections only where present)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.default is None:
                continue
            out[f.name] = value
        return out

    @classmethod
    def from_json(cls, data: dict) -> "CaseRecord":
        """A record from ``record.json``; an unknown section is an error naming it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ReportInputError(f"case record: unknown section(s) {', '.join(unknown)}; "
                                   f"known: {', '.join(sorted(known))}")
        return cls(**data)
