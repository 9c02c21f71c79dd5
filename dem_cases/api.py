"""The workbench from Python (``import dcw``): thin wrappers over what the ``dcw`` commands run.

``pyproject.toml`` maps the import name ``dcw`` to this file, so after ``make setup`` a notebook
can write::

    import dcw
    k = dcw.kernel("paper")                                    # nu, lambda of (27), m^2/s
    run = dcw.run_dem("inclined", size="small", out="runs/x")  # LIGGGHTS -> runs/x/run.h5
    cg = dcw.coarse_grain(run["store"], geometry="profile:z", fields=("density", "velocity"))
    cg["velocity"].values[:, 0], cg["velocity"].unit            # u_x(z) and "m/s"
    sol = dcw.solve("inclined", material="paper", theta_deg=14, h=0.008)

Every function takes and returns SI units. Bad input raises the workbench's own errors (subclasses
of ``ValueError``) with the message the command line would print; a failed run raises a
``RuntimeError`` subclass.

Coarse-grained fields come back as :class:`Fields`: a mapping of field name to :class:`Field`
(``values``, ``unit``, ``error``, ``components``), arrays in coordinate order (a profile along z
is indexed ``[iz]``, a plane ``xz`` ``[ix, iz]``; per-frame output has a leading frame axis, phase
averages a leading phase axis; vector and tensor components last).
"""
from __future__ import annotations

import types
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from coarse.fields import UNITS
from continuum.kernel import KernelReport, kernel_report
from continuum.problems import Solution
from dem_cases import coarse_graining as cgl
from dem_cases import fields_io
from dem_cases.commands import solve as solve_command
from dem_cases.contact_table import read_contact_table
from dem_cases.runner import run_dem as _run_dem
from dem_cases.scenes import get_scene
from dem_cases.scenes.base import resolve_material
from dem_cases.solution_io import write_solution
from dem_cases.store import RunStore

try:
    __version__ = version("dcw")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "unknown"

__all__ = ["Field", "Fields", "RunStore", "coarse_grain", "kernel", "load_fields", "run_dem", "solve"]


def __dir__():
    """What ``dir(dcw)`` and tab completion list: the API, not the modules it uses (np, Path, ...)."""
    return sorted(__all__ + ["__version__"])


# ------------------------------------------------------------------------------------ fields
@dataclass(frozen=True)
class Field:
    """One field: its values, their unit (SI, e.g. ``"kg/m^3"``), the standard error of an average
    (same shape and unit; None for per-frame output) and what the trailing axes hold, as FIELDS.h5
    states it (``"x y z"`` for a vector, ``"x y z x x y z (row: force/velocity, column:
    branch/velocity)"`` for a tensor, ``""`` for a scalar; cylindrical grids: ``"r theta z"``)."""

    values: np.ndarray
    unit: str
    error: np.ndarray | None = None
    components: str = ""

    def __repr__(self) -> str:
        return f"Field(shape={self.values.shape}, unit={self.unit!r}, components={self.components!r})"


@dataclass
class Fields:
    """Coarse-grained fields of one run.

    ``fields``: name -> :class:`Field`; ``coordinates``: cell centres per resolved coordinate
    (:class:`Field`, unit ``m``, ``rad`` for theta) and ``edges`` (m); ``axes``: the name of each
    array axis before the components (e.g. ``("z",)``, ``("frame", "x", "z")``); ``time_s``: the
    times of the frames used (s); ``report``: the checks (mass, momentum, Love-Weber, continuity,
    momentum balance) and the run's description, as ``dcw cg --json`` prints them;
    ``parameters``: everything needed to recompute (the command line's spelling)."""

    fields: dict
    coordinates: dict
    edges: dict
    axes: tuple
    time_s: np.ndarray
    report: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> Field:
        return self.fields[name]

    def __contains__(self, name: str) -> bool:
        return name in self.fields

    def __iter__(self):
        return iter(self.fields)

    def __len__(self) -> int:
        return len(self.fields)

    def __repr__(self) -> str:
        axes = [a for a in self.axes if a in self.coordinates]
        cells = " × ".join(str(len(self.coordinates[a].values)) for a in axes)
        grid = f"{cells} cells ({', '.join(axes)})" if axes else "one cell"
        names = ", ".join(f"{name} [{self.fields[name].unit}]" for name in sorted(self.fields))
        return (f"<Fields {self.parameters.get('geometry', '')} on {grid}, {len(np.atleast_1d(self.time_s))} "
                f"frames: {names}>")


def _spec(value) -> str | None:
    """An option in the command line's spelling: 40 -> "40", (32, 48) -> "32,48"."""
    if value is None or isinstance(value, str):
        return value
    if np.ndim(value) == 0:
        return str(value)
    return ",".join(str(v) for v in value)


def _frames_spec(frames) -> str:
    """None (all frames), an index, a slice, or the command line's "A:B[:S]"."""
    if frames is None:
        return ":"
    if isinstance(frames, slice):
        return ":".join("" if v is None else str(v) for v in (frames.start, frames.stop, frames.step))
    return str(frames)


def _region_spec(region) -> str | None:
    """((lo, hi), ...) per resolved coordinate (m) -> "lo:hi,lo:hi"."""
    if region is None or isinstance(region, str):
        return region
    return ",".join(f"{lo!r}:{hi!r}" for lo, hi in region)


def coarse_grain(run_path, geometry: str = "profile:z", fields=("density", "velocity"), width="1d", frames=None,
                 average: str = "time", *, out=None, **options) -> Fields:
    """Coarse-grain a stored run (``run.h5``; or a LIGGGHTS dump with ``contacts=``/``timestep=``)
    into continuum fields with their units: what ``dcw cg`` computes, in one call.

    ``geometry``: ``profile:AXIS``, ``plane:AXES``, ``volume``, ``radial:AXIS``, ``rz:AXIS``;
    ``fields``: names out of density, volume_fraction, momentum, velocity, kinetic_stress,
    contact_stress, boundary_force; ``width``: metres, or diameters with a ``d`` suffix (``"1d"``);
    ``frames``: None (all), an index, a ``slice`` or ``"A:B"``; ``average``: ``"time"``,
    ``"none"`` (per frame) or ``"phase:N"``. ``options`` are the other ``dcw cg`` options with
    underscores: ``bins`` (int or one per coordinate), ``region`` (((lo, hi), ...) m), ``center``
    ((c1, c2) m), ``kernel``, ``sampling``, ``truncation``, ``kinetic_velocity``, ``period`` (s),
    ``boundary_types``, ``gravity`` ((gx, gy, gz) m/s^2), ``contact_table``, ``rdf``, ``threads``.
    The store's base-particle type and gravity are used unless ``boundary_types``/``gravity`` are
    given; an unknown option is an error naming it. ``out``: also write FIELDS.h5 (and its XDMF
    sidecar) there, as ``dcw cg --out`` does, under the same guard: refused before the work if it
    is the input (however spelled) or an existing file that is not a dcw fields file.
    """
    given = dict(options)
    for key in ("bins", "center", "gravity", "boundary_types"):
        if key in given:
            given[key] = _spec(given[key])
    if "region" in given:
        given["region"] = _region_spec(given["region"])
    if given.get("contacts") is not None:
        given["contacts"] = str(Path(given["contacts"]).resolve())
    if isinstance(fields, str):
        fields = [f.strip() for f in fields.split(",") if f.strip()]
    p = cgl.parameters(input=str(Path(run_path).resolve()), geometry=geometry, fields=list(fields), width=width,
                       frames=_frames_spec(frames), average=average, **given)
    target, _ = cgl.output_paths(p, out)  # refused before the work, as dcw cg refuses it
    result = cgl.compute(p)
    if target is not None:
        cgl.write(p, result, target)
    return _from_result(p, result)


def _from_result(p: dict, result: cgl.CoarseGrained) -> Fields:
    f = result.fields
    out = {name: Field(arr, UNITS[name], f.errors.get(name), f.components.get(name, ""))
           for name, arr in f.fields.items()}
    coords = {c: Field(np.asarray(v), "rad" if c == "theta" else "m") for c, v in f.coords.items()}
    axes = ((f.lead,) if f.lead else ()) + tuple(f.coords)
    return Fields(out, coords, dict(f.edges), axes, np.asarray(f.times), result.report, p)


def load_fields(path) -> Fields:
    """A FIELDS.h5 (written by ``dcw cg --out`` or ``coarse_grain(..., out=)``) back as
    :class:`Fields`, each array with the unit stored beside it and in coordinate order."""
    data = fields_io.read_fields(path)
    attrs = data["attrs"]
    order = str(attrs["axes_order"]).split()
    lead = order[0] if order and order[0] in ("frame", "phase") else None
    names = (order[1:] if lead else order)[::-1]
    n_lead, n_sp = (1 if lead else 0), len(names)
    units, labels = data["units"], data["components"]
    out = {}
    for name, arr in data["fields"].items():
        if name.endswith("_error") or name not in labels:
            continue
        err = data["fields"].get(f"{name}_error")
        out[name] = Field(fields_io.spatial_reverse(arr, n_lead, n_sp), units[name],
                          None if err is None else fields_io.spatial_reverse(err, n_lead, n_sp), labels[name])
    coords = {c: Field(data["coordinates"][c], units.get(f"coordinates/{c}", "m")) for c in names}
    edges = {c: data["coordinates"][f"{c}_edges"] for c in names}
    params = attrs.get("parameters") if isinstance(attrs.get("parameters"), dict) else {}
    checks = attrs.get("checks") if isinstance(attrs.get("checks"), dict) else {}
    return Fields(out, coords, edges, ((lead,) if lead else ()) + tuple(names), data["time"], checks, params)


# ---------------------------------------------------------------------------- kernel, DEM, solve
def kernel(material, *, planar: bool = False, contacts=None) -> KernelReport:
    """nu and lambda of (27) (m^2/s) for a material (a shipped name such as ``"paper"`` or a TOML
    path): the printed and consistent closed forms, the cubature (``.cubature.nu``, ``.lam``,
    ``.error_estimate``) and, with ``contacts`` (a table from ``dcw cg --contact-table``), the
    kernel with measured contacts. ``planar``: the 2D kernel of a monolayer. ``.to_json()`` gives
    what ``dcw kernel --json`` prints."""
    table = read_contact_table(contacts) if contacts is not None else None
    return kernel_report(resolve_material(str(material)), 2 if planar else 3, table)


def run_dem(scene: str, *, out, size: str = "small", n_procs: int = 1, force: bool = False, progress: bool = False,
            **params) -> dict:
    """Run one scene with LIGGGHTS into ``out/run.h5`` (what ``dcw dem`` does); ``params`` are the
    scene's parameters (``dcw dem --list``; SI units, ``material`` a shipped name or a TOML path).
    Returns the summary ``dcw dem --json`` prints: ``store`` (the run.h5 path), ``n_frames``,
    ``n_atoms``, ``n_contacts``, ``wall_time_s``, ``loop_time_s``, ``steady_state``, ..."""
    sc = get_scene(scene)
    p, material = sc.make_params({k: str(v) for k, v in params.items()}, size)
    return _run_dem(sc, p, material, out, n_procs=n_procs, force=force, progress=progress)


def solve(scene: str, *, material=None, grid: int | None = None, integrator: str | None = None, adapt: bool = False,
          out=None, **params) -> Solution:
    """Solve a scene's continuum problem (what ``dcw solve`` does): ``params`` are the problem's
    parameters (``nu``, ``theta_deg``, ``h``, ``k``, ...; SI units, the vibrating bed dimensionless);
    ``material`` takes nu (and lambda) from that material's kernel (cubature, g = 1) where the
    problem has them. Returns the :class:`continuum.problems.Solution` (``coords``, ``fields``,
    ``error_vs_exact``, ``extras``; ``extras["notes"]`` says where the coefficients came from).
    The memory and step bounds of ``dcw solve`` apply. ``out``: also write the solution (HDF5),
    under the guard of ``dcw solve --out``: an existing file there must be a dcw solution."""
    sets = [f"{k}={v}" for k, v in params.items()] + ([f"material={material}"] if material is not None else [])
    args = types.SimpleNamespace(scene=scene, set=sets, grid=grid, max_steps=solve_command.DEFAULT_MAX_STEPS,
                                 max_memory_gb=solve_command.DEFAULT_MAX_MEMORY_GB)
    mod, prm, inputs, n, notes = solve_command.load_problem(args)
    chosen = integrator or mod.DEFAULT_INTEGRATOR
    solve_command.check_size(mod, prm, chosen, n, adapt, inputs, args)
    target = solve_command.solution_path(out) if out is not None else None  # refused before the work
    solution = mod.solve(prm, chosen, n, adapt, **inputs)
    if notes:
        solution.extras["notes"] = notes
    if target is not None:
        write_solution(target, solution)
    return solution
