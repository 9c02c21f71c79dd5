"""Coarse-graining a stored run or a LIGGGHTS dump: parameters → one analysis pass → FIELDS.h5.

The library behind ``dcw cg`` and the Python API (``dcw.coarse_grain``). A run is described by its
*parameters*, a JSON-able dict in the command line's spelling (``geometry = "profile:z"``,
``bins = "40"``, ``frames = "10:"``, ``average = "phase:8"`` ...; :data:`DEFAULTS`): FIELDS.h5
stores them, so that :func:`check_reference` can recompute a file from them alone.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coarse.analysis import run as run_pass
from coarse.contact_analyses import ContactTableAnalysis, RadialDistributionAnalysis
from coarse.contacts import ContactTable
from coarse.errors import CoarseInputError, CoarseRunError
from coarse.field_analysis import FieldsAnalysis, FieldsOptions, FieldsResult
from coarse.fields import UNITS, check_fields
from dem_cases import fields_io
from dem_cases.atomic import guard_output
from dem_cases.frame_sources import DEFAULT_CONTACT_COLUMNS, is_hdf5, open_source
from dem_cases.errors import DemInputError
from dem_cases.params import check_memory_limit, suggest
from reports.environment import environment

_FIELD_DEFAULTS = FieldsOptions()
#: Every parameter of a coarse-graining run, with its default (the command line's spelling).
DEFAULTS = dict(input=None, contacts=None, contact_columns=list(DEFAULT_CONTACT_COLUMNS), timestep=None,
                geometry=_FIELD_DEFAULTS.geometry, bins=None, center=None, region=None,
                fields=list(_FIELD_DEFAULTS.fields), kernel=_FIELD_DEFAULTS.kernel, width=_FIELD_DEFAULTS.width,
                truncation=_FIELD_DEFAULTS.truncation_sigmas, sampling=_FIELD_DEFAULTS.sampling,
                kinetic_velocity=_FIELD_DEFAULTS.kinetic_velocity, frames=":", average="none", period=None,
                boundary_types=None, gravity=None, contact_table=False, rdf=None, threads=1,
                max_memory_gb=_FIELD_DEFAULTS.max_memory_gb)


#: Parameters that must be a finite number > 0 when given (True: an integer >= 1).
POSITIVE = {"timestep": False, "period": False, "threads": True, "max_memory_gb": False}


def _positive(key: str, value, integer: bool = False):
    number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if integer:
        number = number and isinstance(value, (int, np.integer))
    if value is not None and not (number and math.isfinite(value) and value > 0):
        kind = "an integer >= 1" if integer else "a finite number > 0"
        raise CoarseInputError(f"--{key.replace('_', '-')} = {value!r}: must be {kind}")
    return value


def parameters(**given) -> dict:
    """The full parameters of a run: :data:`DEFAULTS` updated by ``given``; an unknown key is an error
    naming it (with a suggestion), and so is a value of :data:`POSITIVE` that is not a finite
    number > 0 (an integer >= 1 for ``threads``): the one check of ``dcw cg`` and ``dcw.coarse_grain``."""
    for key in given:
        if key not in DEFAULTS:
            raise CoarseInputError(f"coarse-graining parameter {key!r}: unknown{suggest(key, sorted(DEFAULTS))}; "
                                   f"allowed: {', '.join(sorted(DEFAULTS))}")
    p = {**DEFAULTS, **given}
    for key, integer in POSITIVE.items():
        _positive(key, p[key], integer)
    try:
        check_memory_limit(float(p["max_memory_gb"]))
    except DemInputError as exc:
        raise CoarseInputError(str(exc)) from None
    return p


# ------------------------------------------------------------------------------ parsing parameters
def _floats(text, n, key):
    try:
        vals = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        raise CoarseInputError(f"{key} = {text!r}: expected {n} comma-separated numbers") from None
    if len(vals) != n:
        raise CoarseInputError(f"{key} = {text!r}: expected {n} comma-separated numbers")
    if not all(math.isfinite(v) for v in vals):
        raise CoarseInputError(f"{key} = {text!r}: every number must be finite")
    return vals


def frame_selection(spec) -> slice | list[int]:
    """``"A:B[:S]"`` (a Python slice of frame indices) or ``"K"`` (one frame) as a selection."""
    parts = str(spec).split(":")
    try:
        if len(parts) == 1:
            return [int(parts[0])]
        if len(parts) > 3:
            raise ValueError
        return slice(*[int(p) if p.strip() else None for p in parts])
    except ValueError:
        raise CoarseInputError(f"--frames = {spec!r}: expected A:B or A:B:S (Python slice of frame indices)") from None


def _average(spec: str) -> tuple[str, int]:
    if spec in ("none", "time"):
        return spec, 0
    kind, _, nb = str(spec).partition(":")
    if kind == "phase" and nb.isdigit() and int(nb) >= 1:
        return "phase", int(nb)
    raise CoarseInputError(f"--average = {spec!r}: allowed none, time, phase:N (N >= 1 bins)")


def fields_options(p: dict) -> FieldsOptions:
    """The :class:`FieldsOptions` of parameters ``p``."""
    region = None
    if p.get("region"):
        try:
            region = tuple(tuple(float(v) for v in part.split(":")) for part in str(p["region"]).split(","))
        except ValueError:
            raise CoarseInputError(f"--region = {p['region']!r}: expected LO:HI per resolved coordinate, m") from None
        if any(len(q) != 2 for q in region):
            raise CoarseInputError(f"--region = {p['region']!r}: expected LO:HI per resolved coordinate, m")
    bins = None
    if p.get("bins"):
        try:
            bins = tuple(int(b) for b in str(p["bins"]).split(","))
        except ValueError:
            raise CoarseInputError(f"--bins = {p['bins']!r}: expected integers, e.g. 40 or 32,48") from None
    average, n_phase = _average(p["average"])
    requested = check_fields(p["fields"], key="--fields")
    return FieldsOptions(geometry=p["geometry"], fields=requested, kernel=p["kernel"], width=p["width"],
                         truncation_sigmas=p["truncation"], sampling=p["sampling"],
                         kinetic_velocity=p["kinetic_velocity"], bins=bins, region_m=region,
                         center_m=_floats(p["center"], 2, "--center") if p.get("center") else None,
                         average=average, phase_bins=n_phase, period_s=p.get("period"),
                         gravity_m_s2=_floats(p["gravity"], 3, "--gravity") if p.get("gravity") else None,
                         threads=int(p.get("threads") or 1),
                         max_memory_gb=float(p.get("max_memory_gb") or _FIELD_DEFAULTS.max_memory_gb))


def boundary_types(p: dict) -> tuple | None:
    """The ``boundary_types`` parameter as integers (None: the source's own)."""
    if not p.get("boundary_types"):
        return None
    try:
        return tuple(int(t) for t in str(p["boundary_types"]).split(","))
    except ValueError:
        raise CoarseInputError(f"--boundary-types = {p['boundary_types']!r}: expected integers, e.g. 2 or 2,3") from None


# ------------------------------------------------------------------------------------- the run
@dataclass
class CoarseGrained:
    """What a coarse-graining run gives: the fields (:class:`coarse.field_analysis.FieldsResult`),
    the pooled contact table (None unless asked for, or without contacts), g(s) (None unless asked
    for), the source's kind and the wall time (s)."""

    fields: FieldsResult
    contact_table: ContactTable | None
    rdf: tuple | None
    source_kind: str
    wall_time_s: float

    @property
    def report(self) -> dict:
        """The checks and the run's description, JSON-able."""
        out = dict(self.fields.report, wall_time_s=self.wall_time_s)
        if self.contact_table is not None:
            t = self.contact_table
            over = t.overlap
            out["contact_table"] = dict(n_contacts=int(over.size), mean_coordination=float(t.contacts_per_particle.mean()),
                                        mean_overlap_m=float(over.mean()) if over.size else None,
                                        max_overlap_m=float(over.max()) if over.size else None)
        if self.rdf is not None:
            out["rdf"] = self.rdf[2]
        return out


def check_recorded_checksum(path) -> None:
    """Refuse a run store that its DEM run recorded as written with another content: the
    ``store_sha256`` of a complete ``status.json`` beside it (:func:`dem_cases.runner.verify_store`,
    the check a campaign makes before reusing a run), or a status marking it damaged. A store
    without a recorded checksum (copied elsewhere, an earlier version's) is read as it is."""
    path = Path(path)
    if not path.is_file() or not is_hdf5(path):
        # a dump (no recorded checksum, and no need of the runner: the scenes, scipy.spatial, ~0.8 s),
        # or no file at all, which the source then names
        return
    from dem_cases.runner import STORE, read_case_status, verify_store

    status = read_case_status(path.parent) if path.name == STORE else None
    if not status:
        return
    why = (verify_store(path.parent) if status.get("state") == "complete" and status.get("store_sha256")
           else status.get("error") if status.get("state") == "damaged" else None)
    if why:
        raise CoarseInputError(f"INPUT {path}: {why}; nothing was computed — run `dcw dem` (or the campaign) again "
                               f"to remake it")


def compute(p: dict, input_path=None) -> CoarseGrained:
    """Run the coarse-graining described by parameters ``p`` (one pass over the input), after
    :func:`check_recorded_checksum` of the input."""
    t_start = time.perf_counter()
    check_recorded_checksum(input_path or p["input"])
    src = open_source(input_path or p["input"], contacts=p.get("contacts"), contact_columns=p.get("contact_columns"),
                      timestep=p.get("timestep"))
    try:
        btypes = boundary_types(p)
        if btypes is not None:
            src.system = src.system.with_boundary_types(btypes, key="--boundary-types")
        frames = frame_selection(p["frames"])
        analyses = [FieldsAnalysis(fields_options(p), frames)]
        if p.get("contact_table"):
            analyses.append(ContactTableAnalysis(frames))
        if p.get("rdf"):
            analyses.append(RadialDistributionAnalysis(int(p["rdf"]), frames=frames,
                                                       max_memory_gb=float(p["max_memory_gb"])))
        results = iter(run_pass(src, analyses))
        fields = next(results)
        table = next(results) if p.get("contact_table") else None
        rdf = next(results) if p.get("rdf") else None
        kind = src.kind
    finally:
        src.close()
    return CoarseGrained(fields, table, rdf, kind, time.perf_counter() - t_start)


# ---------------------------------------------------------------------------------------- output
def output_paths(p: dict, out=None, contact_table=None) -> tuple[Path | None, Path | None]:
    """The FIELDS.h5 and contact-table paths to write (links resolved), refused before any work when
    writing them could destroy data (:func:`dem_cases.atomic.guard_output`): never an input (the
    run, its contacts), never a file of another kind or one dcw did not write. ``dcw cg`` and
    ``dcw.coarse_grain`` both ask here."""
    inputs = [p["input"]] + ([p["contacts"]] if p.get("contacts") else [])
    fields_path = table = None
    if out is not None:
        if Path(out).suffix.lower() == ".xdmf":
            raise CoarseInputError(f"--out {out}: give the HDF5 file (e.g. {Path(out).with_suffix('.h5')}); "
                                   "its XDMF sidecar is written beside it")
        fields_path = guard_output(out, inputs, kind="fields")
        guard_output(fields_path.with_suffix(".xdmf"), inputs + [fields_path], kind="xdmf",
                     key="--out (its XDMF sidecar)")
    if contact_table is not None:
        table = guard_output(contact_table, inputs + ([fields_path] if fields_path else []), kind="contact table",
                             key="--contact-table")
    return fields_path, table


def jsonable(obj):
    return json.loads(json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def write(p: dict, result: CoarseGrained, out: Path) -> None:
    """FIELDS.h5 (and its XDMF sidecar) of a run, with its parameters and options for a later check."""
    f = result.fields
    attrs = dict(parameters=p, options=fields_options(p).to_json(), kernel=f.kernel.name, width_m=f.kernel.width,
                 width_convention=f.kernel.convention, cutoff_m=f.kernel.cutoff, truncation=f.kernel.truncation,
                 sampling=f.grid.sampling, geometry=p["geometry"], component_basis=" ".join(f.grid.component_names),
                 average=p["average"], checks=jsonable(result.report), source=p["input"],
                 source_kind=result.source_kind, input_relative=os.path.relpath(p["input"], Path(out).resolve().parent),
                 created_utc=fields_io.now_utc(), wall_time_s=result.wall_time_s, environment=environment())
    for k, v in f.report.get("averaging", {}).items():
        attrs[f"averaging_{k}"] = v if not isinstance(v, list) else json.dumps(v)
    extra = dict(f.extra)
    if result.rdf is not None:
        extra["rdf_s"], extra["rdf_g"] = result.rdf[0], result.rdf[1]
    fields_io.write_fields(out, coords=f.coords, edges=f.edges, fields=f.fields, errors=f.errors, attrs=attrs,
                           times=f.times, n_lead=f.n_lead, lead_name=f.lead, units=UNITS, components=f.components,
                           extra=extra)


def write_table(p: dict, result: CoarseGrained, path) -> None:
    """The per-contact table ``dcw kernel --contacts`` reads (flowing pairs, pooled over the frames)."""
    # Imported here on purpose: the table's module pulls in the kernel and scipy.integrate, which a
    # coarse-graining without --contact-table never needs (start-up time).
    from dem_cases.contact_table import write_contact_table

    t = result.contact_table
    if t is None:
        raise CoarseInputError("--contact-table: the selected frames have no particle contacts")
    write_contact_table(path, t.id_i, t.id_j, t.radius_i, t.radius_j, t.mass_i, t.mass_j, t.distance,
                        len(t.contacts_per_particle), source=f"{p['input']} frames {p['frames']}")


# ---------------------------------------------------------------------------------- regression check
def check_reference(ref_path, tolerance: float) -> dict:
    """Recompute a reference FIELDS.h5 from its stored parameters; the largest difference per field,
    relative to the field's largest value, and whether all are within ``tolerance``."""
    ref_path = Path(ref_path)
    ref = fields_io.read_fields(ref_path)
    p = ref["attrs"].get("parameters")
    if not isinstance(p, dict):
        raise CoarseInputError(f"--check {ref_path}: no 'parameters' attribute; not written by dcw cg")
    candidate = (ref_path.parent / ref["attrs"].get("input_relative", "")).resolve()
    inp = candidate if candidate.is_file() else Path(p["input"])
    if not inp.is_file():
        raise CoarseInputError(f"--check {ref_path}: its input {ref['attrs'].get('input_relative')} (or {p['input']}) is missing")
    result = compute(parameters(**p), input_path=inp).fields
    n_sp = len(result.coords)
    diffs = {}
    for name, arr in result.fields.items():
        for key, new in ((name, arr), (f"{name}_error", result.errors.get(name))):
            if new is None:
                continue
            new = fields_io.spatial_reverse(new, result.n_lead, n_sp)
            old = ref["fields"].get(key)
            if old is None or old.shape != new.shape:
                raise CoarseRunError(f"--check {ref_path}: field {key} shape {None if old is None else old.shape} "
                                     f"in the reference, {new.shape} now")
            both = np.isfinite(old) & np.isfinite(new)
            if not np.array_equal(np.isfinite(old), np.isfinite(new)):
                diffs[key] = math.inf
                continue
            scale = np.abs(old[both]).max() if both.any() else 0.0
            diffs[key] = float(np.abs(new[both] - old[both]).max() / scale) if scale > 0 else float(np.abs(new[both]).max(initial=0.0))
    worst = max(diffs, key=diffs.get)
    return dict(reference=str(ref_path), passed=diffs[worst] <= tolerance, tolerance=tolerance,
                largest=diffs[worst], largest_field=worst, per_field=diffs)
