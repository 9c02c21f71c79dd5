"""What every scene shares: validated parameters (SI), sizes, particle generation, the output block.

A scene module defines a frozen ``Params`` dataclass (a subclass of :class:`SceneParams`, every
field declared with :func:`param` so that ``dcw dem --list`` can show its unit, default and
allowed range) and a :class:`Scene` subclass whose :meth:`Scene.prepare` writes the data file /
meshes into the case's work directory and returns a :class:`Prepared` (template context, box,
step counts, what to monitor). The LIGGGHTS input itself is ``dem_cases/templates/<scene>.in``.

Conventions common to every template:

* type 1 = flowing particles; further types are walls/base (roles in ``Prepared.roles``);
* two stages, two LIGGGHTS processes (``{% if stage == "prepare" %}`` in the template): the
  preparation (settling, compression) ends with ``reset_timestep 0`` and ``write_restart``; the
  production starts from ``read_restart``, so time in the store is step x timestep from the start
  of production, and cases with the same preparation share it (:mod:`dem_cases.prepared_states`);
  a fix defined before the preparation's runs must be defined in both stages (it is outside the
  ``if``), one defined inside the preparation must be unfixed before ``write_restart``;
* one time step for all stages; per-atom dumps ``traj.dump`` (``%.17g``, sorted by id), contacts
  ``contacts.dump`` (``compute pair/gran/local``), mesh-wall contacts ``wall.dump``; thermo
  columns named in ``Prepared.thermo``.
"""
from __future__ import annotations

import dataclasses
import math
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path

import jinja2
import numpy as np

from continuum import forcelaw
from continuum.material import Material, load_material
from dem_cases.errors import DemInputError
from dem_cases.applied_forces import WALL_FORCE_PREFIX
from dem_cases.liggghts_input import check_material
from dem_cases.params import build, coerce_value, suggest, type_hints
from dem_cases.timestep import default_step, timestep_limits

SIZES = ("small", "demo", "paper")
MATERIALS_DIR = Path(__file__).resolve().parent.parent / "materials"
TEMPLATES_DIR = Path(__file__).resolve().parent.parent / "templates"
G = 9.81  # m/s^2
#: The two LIGGGHTS processes of a case (see dem_cases.prepared_states) and the file between them.
STAGES = ("prepare", "produce")
RESTART_FILE = "prepared.restart"
#: The state at the end of the production (scenes that can be continued write it).
FINAL_RESTART_FILE = "final.restart"


def param(default, unit: str = "", lo=None, hi=None, lo_open=False, hi_open=False, choices=None,
          help: str = ""):
    """A dataclass field with the metadata ``--list`` shows and ``__post_init__`` validates."""
    return field(default=default, metadata=dict(unit=unit, lo=lo, hi=hi, lo_open=lo_open,
                                                hi_open=hi_open, choices=choices, help=help))


def range_text(meta) -> str:
    if meta.get("choices"):
        return "one of " + ", ".join(map(str, meta["choices"]))
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is None and hi is None:
        return "any"
    left = "(" if meta.get("lo_open") else "["
    right = ")" if meta.get("hi_open") or hi is None else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


@dataclass(frozen=True)
class SceneParams:
    """Parameters every scene has (SI units)."""

    material: str = param("paper", help="material file, or 'paper' / 'glass' (the shipped ones)")
    timestep: float | None = param(None, "s", lo=0.0, lo_open=True,
                                   help="integration step; default: min(collision time / the material's "
                                        "integration.steps_per_collision (50 unless its file says otherwise), "
                                        "0.1 Rayleigh time, half the stability limit), smallest particle")
    seed: int = param(1, lo=1, hi=2**31 - 1, help="random seed (particle sizes, positions)")
    duration: float = param(0.05, "s", lo=0.0, lo_open=True, help="production time (after preparation)")
    n_frames: int = param(10, lo=1, hi=100000, help="stored frames over the production (plus t = 0)")

    def __post_init__(self):
        hints = type_hints(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            meta = f.metadata
            if value is None:
                if type(None) in typing.get_args(hints[f.name]):
                    continue
                raise DemInputError(f"{f.name}: required")
            if meta.get("choices") and value not in meta["choices"]:
                raise DemInputError(f"{f.name} = {value!r}: must be {range_text(meta)}")
            lo, hi = meta.get("lo"), meta.get("hi")
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                if not math.isfinite(value):
                    raise DemInputError(f"{f.name} = {value!r}: must be finite")
                bad = ((lo is not None and (value <= lo if meta.get("lo_open") else value < lo)) or
                       (hi is not None and (value >= hi if meta.get("hi_open") else value > hi)))
                if bad:
                    unit = f" {meta['unit']}" if meta.get("unit") else ""
                    raise DemInputError(f"{f.name} = {value!r}: must lie in {range_text(meta)}{unit}")
        self.check()

    def check(self):
        """Scene-specific cross-checks (override)."""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class Prepared:
    """What :meth:`Scene.prepare` hands to the runner."""

    context: dict  # template variables
    box_lo: np.ndarray  # m, exact (as written to the data file / deform target)
    box_hi: np.ndarray
    periodic: np.ndarray  # (3,) bool
    total_steps: int  # all runs, for the progress bar
    production_steps: int
    dump_every: int
    thermo: list  # [(liggghts keyword, store name, unit)] beyond step, atoms, ke, cpu
    steady_series: dict  # store name of series -> thermo name (must include "ke")
    ke_ref: float  # J, reference kinetic energy for the "stopped" verdict
    roles: tuple = ("particle", "wall")
    wall_contacts: bool = False
    attrs: dict = field(default_factory=dict)  # scene-specific root attributes (JSON-able)
    impact_speed: float = 1.0  # m/s, largest expected relative impact speed (time-step guard)
    profiles: dict | None = None  # name -> dict(axis, edges[, area]): number density per frame
    container: dict | None = None  # prescribed container motion: amplitude (m), omega (rad/s), axis


class Scene:
    """Base of the scene classes; subclasses set ``name``, ``Params``, ``summary`` and ``sizes``."""

    name: str = ""
    Params: type = SceneParams
    summary: str = ""
    #: size -> parameter defaults (may depend on the material through :meth:`material_defaults`)
    sizes: dict = {}
    #: a rough cost hint per size, shown by --list (measured, see README.md (DEM cases))
    cost: dict = {}
    #: parameters that act only in the production stage: cases differing only in them share a
    #: preparation. A scheduling hint for campaigns (the preparation's own key decides what is
    #: shared; tests/dem_cases/test_prepared_states.py checks the hint against it)
    after_preparation: frozenset = frozenset({"duration", "n_frames"})
    #: can a production start from the end of another run's (``dcw dem --continue-from``)? Its
    #: template then ends with :func:`final_state_block`
    continuable: bool = False
    #: does the preparation end at rest? (``dem_cases.energy_checks`` holds its final kinetic energy
    #: to a tighter bound then)
    preparation_ends_at_rest: bool = True
    #: the LIGGGHTS template; None: ``dem_cases/templates/<name>.in`` (a plug-in scene names its own
    #: file; the blocks its template includes are found beside it, then beside the shipped ones)
    template_file: Path | None = None

    # ---------------------------------------------------------------------------------- parameters
    def material_defaults(self, material: Material, size: str) -> dict:
        return {}

    def make_params(self, overrides: dict, size: str = "small") -> tuple[SceneParams, Material]:
        if size not in SIZES:
            raise DemInputError(f"size {size!r}: must be one of {', '.join(SIZES)}")
        defaults = dict(self.sizes.get(size, {}))
        names = [f.name for f in dataclasses.fields(self.Params)]
        mat_name = overrides.get("material", defaults.get("material", "paper"))
        material = resolve_material(mat_name) if "material" in names else None
        check_material(material)
        defaults.update(self.material_defaults(material, size))
        params = build(self.Params, overrides, defaults, where=f"scene {self.name}")
        material = self.adjust_material(params, material)
        if params.timestep is None:
            params = dataclasses.replace(params, timestep=self.default_timestep(params, material))
        check_step_counts(params)
        self.check_particle_count(params, material)
        return params, material

    def default_timestep(self, p, material: Material) -> float:
        """The default step (s): min(collision time / the material's ``integration.steps_per_collision``
        (50 unless its file says otherwise), 0.1 Rayleigh time, half the integrator's stability limit)
        at the scene's impact speed and overlap bound, to 3 significant digits."""
        lim = timestep_limits(material, self.impact_speed(p, material), self.max_overlap(p, material))
        return default_step(lim, 1.0 / material.integration.steps_per_collision, 0.1)

    def max_overlap(self, p, material: Material) -> float | None:
        """Bound (m) on the static overlaps the scene builds up (a compressed packing's), for the
        stability limit of stiffening (Hertz) laws; None: only collisions compress (override)."""
        return None

    def preparation_stage(self, p, material: Material) -> tuple:
        """(material, time step s) the preparation runs with, for the time-step guard (override where
        the step differs from the case's)."""
        return self.preparation_material(material), p.timestep

    def preparation_material(self, material: Material) -> Material:
        """The material the preparation runs with (default: the case's). A scene whose prepared state
        was shown not to depend on some property prepares with a fixed value of it, so that cases
        differing only in that property share one preparation."""
        return material

    def particle_count(self, p, material: Material) -> float | None:
        """The number of particles the scene will hold, estimated from the parameters before anything
        is allocated (override); None if the scene does not say."""
        return None

    def check_particle_count(self, p, material: Material) -> None:
        """Refuse a scene of more than MAX_PARTICLES particles (its lattice, data file and stored frames
        would not fit in memory), before anything is allocated or written."""
        n = self.particle_count(p, material)
        if n is not None and not n <= MAX_PARTICLES:
            raise DemInputError(f"scene {self.name}: about {n:.3g} particles of {material.particles.diameter:g} m, more "
                                f"than {MAX_PARTICLES:.0e}; make the box smaller or the particles larger")

    def adjust_material(self, p, material: Material) -> Material:
        """The material as the scene uses it (e.g. a polydispersity for dense packings); default as is."""
        return material

    def impact_speed(self, p, material: Material) -> float:
        """Largest expected relative impact speed (m/s) for the time-step guard (override)."""
        return 1.0

    # ---------------------------------------------------------------------------------- input
    def prepare(self, p, material: Material, workdir: Path) -> Prepared:  # pragma: no cover
        raise NotImplementedError

    def render(self, prepared: Prepared, stage: str = "produce") -> str:
        """The LIGGGHTS input of one stage: ``"prepare"`` (read the data file, prepare, write
        ``RESTART_FILE``) or ``"produce"`` (read ``RESTART_FILE``, drive, dump)."""
        if stage not in STAGES:
            raise ValueError(f"stage {stage!r}: one of {STAGES}")
        for key, value in prepared.context.items():
            check_template_value(key, value)
        path = Path(self.template_file) if self.template_file else TEMPLATES_DIR / f"{self.name}.in"
        env = jinja2.Environment(loader=jinja2.FileSystemLoader([str(path.parent), str(TEMPLATES_DIR)]),
                                 undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
        return env.get_template(path.name).render(**prepared.context, stage=stage, restart_file=RESTART_FILE)

    def list_params(self) -> list[dict]:
        """Every parameter with unit, default per size (with the default material, as a run without
        ``--set`` gets it) and allowed range (for ``--list``), and the default each shipped material
        sets where the scene takes it from the material."""
        per_material = {m: self.material_defaults(resolve_material(m), "demo") for m in shipped_materials()}
        fields = {f.name: f for f in dataclasses.fields(self.Params)}
        material = fields["material"].default if "material" in fields else None  # what a run without --set uses
        own = {s: self.material_defaults(resolve_material(material), s) if material else {} for s in SIZES}
        rows = []
        for f in fields.values():
            m = f.metadata
            defaults = {s: own[s].get(f.name, self.sizes.get(s, {}).get(f.name, f.default)) for s in SIZES}
            row = dict(name=f.name, unit=m.get("unit", ""), default=f.default, size_defaults=defaults,
                       range=range_text(m), help=m.get("help", ""))
            if any(f.name in d for d in per_material.values()):
                row["material_defaults"] = {mat: d[f.name] for mat, d in per_material.items() if f.name in d}
            rows.append(row)
        return rows


def shipped_materials() -> list[str]:
    """Names of the material files shipped in ``dem_cases/materials`` (``paper``, ``glass``, ...)."""
    return sorted(p.stem for p in MATERIALS_DIR.glob("*.toml"))


def material_path(name: str) -> Path:
    """The file a material name stands for: a shipped name (``paper``) or a path to a TOML file.

    The one resolver of every command (``dcw dem``, ``dcw kernel``, ``dcw solve``, campaigns). A path
    that exists wins over a shipped name; a missing one is refused naming the shipped materials.
    """
    text = coerce_value("material", name, str)
    if not text.strip():
        raise DemInputError(f"material = {text!r}: empty; give a path to a TOML file or a shipped material: "
                            f"{', '.join(shipped_materials())}")
    p = Path(text)
    if p.exists():
        return p
    if not p.suffix and "/" not in text and (MATERIALS_DIR / f"{text}.toml").is_file():
        return MATERIALS_DIR / f"{text}.toml"
    shipped = shipped_materials()
    hint = suggest(p.stem, shipped) if p.parent == Path(".") else ""
    raise DemInputError(f"material file {text}: not found{hint}; give a path to a TOML file or a shipped "
                        f"material: {', '.join(shipped)}")


#: Template variables holding LIGGGHTS command lines the workbench composed itself from parsed
#: values (``dem_cases.liggghts_input``, :func:`output_block`): they may span lines.
COMMAND_BLOCKS = frozenset(("contact", "prep_contact", "integrator", "model", "output", "prep_thermo", "restart", "final_state"))
#: A text value in a LIGGGHTS input: one word or a few (e.g. "f f p"); nothing that LIGGGHTS'
#: input parser gives a meaning ('#' comment, '$' variable, '&' continuation, quotes, a newline).
_WORDS = re.compile(r"[A-Za-z0-9_.,+\-/ ]*")


def check_template_value(key: str, value) -> None:
    """Refuse a template value that is not one typed value: a finite number, an integer, a list of
    them, or a plain word; so that nothing the user typed reaches the input except as parsed."""
    if key in COMMAND_BLOCKS and isinstance(value, str):
        return
    if isinstance(value, (list, tuple, np.ndarray)):
        for item in value:
            check_template_value(key, item)
        return
    if isinstance(value, (bool, np.bool_)):
        raise DemInputError(f"{key} = {value!r}: a LIGGGHTS input value must be a number or a word, not a boolean")
    if isinstance(value, (int, np.integer)):
        return
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise DemInputError(f"{key} = {value!r}: must be finite to be written into the LIGGGHTS input")
        return
    if isinstance(value, str) and _WORDS.fullmatch(value):
        return
    raise DemInputError(f"{key} = {value!r}: cannot be written into the LIGGGHTS input (allowed: numbers and "
                        f"words of letters, digits and _ . , + - /)")


def resolve_material(name: str) -> Material:
    """The validated Material for a shipped name or a path (see :func:`material_path`)."""
    return load_material(material_path(name))


def collision_time(material: Material, impact_speed: float) -> float:
    return forcelaw.collision_time(material.contact, material.particles, impact_speed)


# -------------------------------------------------------------------------------------- particles
def diameters(rng: np.random.Generator, n: int, material: Material) -> np.ndarray:
    """n diameters (m), uniform in d (1 +- polydispersity/2)."""
    d = material.particles.diameter
    w = material.particles.polydispersity
    if w == 0:
        return np.full(n, d)
    return d * (1.0 + w * (rng.random(n) - 0.5))


def require_diameters(key: str, value: float, n: float, dmax: float, why: str = "") -> None:
    """Refuse a length (m) shorter than ``n`` particle diameters ``dmax`` (m), naming the key."""
    if value < n * dmax:
        raise DemInputError(f"{key} = {value} m: must be at least {n:g} particle diameters ({n * dmax:g} m){why}")


def max_diameter(material: Material) -> float:
    return material.particles.diameter * (1.0 + 0.5 * material.particles.polydispersity)


#: Most particles a scene may hold (the memory of the preparation and of the stored frames grows
#: with it: 1e7 particles are 240 MB per stored frame of positions and velocities).
MAX_PARTICLES = 10_000_000
#: Most sites a particle lattice may have (each 24 bytes, before the particles are picked).
MAX_LATTICE_SITES = 4 * MAX_PARTICLES


def lattice(lo, hi, spacing: float, n: int | None = None, rng=None, jitter: float = 0.0,
            order: str = "zyx") -> np.ndarray:
    """Simple-cubic lattice points inside [lo + s/2, hi - s/2], filled bottom (low z) first.

    ``n`` points are returned (error if the region holds fewer); ``jitter`` (m) adds a uniform
    random offset in [-jitter, jitter] per coordinate.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    sites = np.floor((hi - lo) / spacing + 1e-9)
    if np.prod(sites) > MAX_LATTICE_SITES:
        raise DemInputError(f"region {lo}..{hi} m holds {np.prod(sites):.3g} lattice sites at spacing {spacing:g} m, "
                            f"more than {MAX_LATTICE_SITES:.0e} (at most {MAX_PARTICLES:.0e} particles): larger "
                            f"particles or a smaller region")
    counts = sites.astype(int)
    if np.any(counts < 1):
        raise DemInputError(f"region {lo}..{hi} m too small for particles of spacing {spacing:g} m")
    axes = [lo[k] + spacing * (np.arange(counts[k]) + 0.5) for k in range(3)]
    zz, yy, xx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    pts = np.stack([xx.ravel(), yy.ravel(), zz.ravel()], axis=1)
    if n is not None:
        if n > len(pts):
            raise DemInputError(f"cannot place {n} particles: the region holds {len(pts)} at spacing "
                                f"{spacing:g} m; enlarge the region or lower the particle count")
        pts = pts[:n]
    if jitter and rng is not None:
        pts = pts + rng.uniform(-jitter, jitter, pts.shape)
    return pts


def _r(x) -> str:
    """Shortest exact text of a float (17 significant digits at most)."""
    return repr(float(x))


def write_data(path: Path, box_lo, box_hi, n_types: int, types, diam, density, pos,
               title: str = "dcw") -> None:
    """LAMMPS data file for ``atom_style granular`` (id type diameter density x y z), SI.

    ``density`` (kg/m^3) is one value or one per atom (in 2D LIGGGHTS reads it as areal)."""
    f = _r
    lines = [f"{title}", "", f"{len(types)} atoms", f"{n_types} atom types",
             f"{f(box_lo[0])} {f(box_hi[0])} xlo xhi", f"{f(box_lo[1])} {f(box_hi[1])} ylo yhi",
             f"{f(box_lo[2])} {f(box_hi[2])} zlo zhi", "", "Atoms", ""]
    rho = np.broadcast_to(np.asarray(density, float), (len(types),))
    for i, (t, d, r, x) in enumerate(zip(types, diam, rho, pos), start=1):
        lines.append(f"{i} {int(t)} {f(d)} {f(r)} {f(x[0])} {f(x[1])} {f(x[2])}")
    path.write_text("\n".join(lines) + "\n")


def write_stl(path: Path, triangles, name: str = "mesh") -> None:
    """ASCII STL of triangles (T, 3, 3) (m); normals from the vertex order (right-hand rule)."""
    tri = np.asarray(triangles, float)
    out = [f"solid {name}"]
    for t in tri:
        n = np.cross(t[1] - t[0], t[2] - t[0])
        n = n / (np.linalg.norm(n) or 1.0)
        out.append(f" facet normal {_r(n[0])} {_r(n[1])} {_r(n[2])}")
        out.append("  outer loop")
        for v in t:
            out.append(f"   vertex {_r(v[0])} {_r(v[1])} {_r(v[2])}")
        out.append("  endloop")
        out.append(" endfacet")
    out.append(f"endsolid {name}")
    path.write_text("\n".join(out) + "\n")


# -------------------------------------------------------------------------------------- output
#: Per-atom columns; ``fx fy fz`` (and ``tqx tqy tqz`` with rotation) are the force and torque the
#: step applied, from which ``dem_cases.applied_forces`` rebuilds the contact forces that acted.
ATOM_COLUMNS = ("id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass", "ix", "iy", "iz", "fx", "fy", "fz")
OMEGA_COLUMNS = ("omegax", "omegay", "omegaz", "tqx", "tqy", "tqz")
#: ``history`` (e.g. the tangential spring, 3 columns) is added for a tangential model with history
#: columns (``continuum.laws.tangential``: its ``history_columns``).
CONTACT_KEYWORDS = ("pos", "id", "force", "force_normal", "force_tangential", "delta")
CONTACT_NCOLS = 19
WALL_KEYWORDS = ("pos", "id", "force", "force_normal", "force_tangential", "delta")
WALL_NCOLS = 19


def contact_keywords(material: Material) -> tuple[tuple[str, ...], int]:
    """(keywords of ``compute pair/gran/local``, number of history columns) for the material's law."""
    n_history = material.contact.tangential_model.history_columns
    if not n_history:
        return CONTACT_KEYWORDS, 0
    return CONTACT_KEYWORDS[:-1] + ("history",) + CONTACT_KEYWORDS[-1:], n_history


def output_block(material: Material, dump_every: int, thermo_every: int, thermo_keywords,
                 wall_contacts: bool, walls: tuple[str, ...] = (), body_axis: int | None = None) -> str:
    """The production stage's dumps and thermo (LIGGGHTS lines). ``walls``: the ids of the
    production's ``fix wall/gran`` (each with ``store_force yes``), ``body_axis``: the axis of a
    body force the template defines as the per-atom variable ``body_<x|y|z>`` (N): both are dumped
    for the force balance (``dem_cases.applied_forces``)."""
    cols = (list(ATOM_COLUMNS) + (list(OMEGA_COLUMNS) if material.contact.rotation else [])
            + [f"{WALL_FORCE_PREFIX}{w}[{k}]" for w in walls for k in (1, 2, 3)]
            + ([f"v_body_{'xyz'[body_axis]}"] if body_axis is not None else []))
    fmt = " ".join("%d" if c in ("id", "type", "ix", "iy", "iz") else "%.17g" for c in cols)
    keywords, n_history = contact_keywords(material)
    ncols = CONTACT_NCOLS + n_history
    lines = [
        f"dump d_atoms all custom {dump_every} traj.dump {' '.join(cols)}",
        f'dump_modify d_atoms sort id format "{fmt}"',
        f"compute cpl all pair/gran/local {' '.join(keywords)}",
        f"dump d_contacts all local {dump_every} contacts.dump "
        + " ".join(f"c_cpl[{k}]" for k in range(1, ncols + 1)),
        f'dump_modify d_contacts format "{" ".join(["%.17g"] * ncols)}"',
    ]
    if wall_contacts:
        lines += [
            f"compute cwl all wall/gran/local {' '.join(WALL_KEYWORDS)}",
            f"dump d_wall all local {dump_every} wall.dump "
            + " ".join(f"c_cwl[{k}]" for k in range(1, WALL_NCOLS + 1)),
            f'dump_modify d_wall format "{" ".join(["%.17g"] * WALL_NCOLS)}"',
        ]
    lines += thermo_lines(thermo_every, thermo_keywords)
    return "\n".join(lines)


def thermo_lines(thermo_every: int, thermo_keywords) -> list[str]:
    kw = " ".join(k for k, _, _ in thermo_keywords)
    return [f"thermo_style custom step atoms ke {kw} cpu".replace("  ", " "),
            "thermo_modify norm no lost error flush yes",
            f"thermo {thermo_every}"]


#: LIGGGHTS 3.8 refuses ``run N`` above this ("Invalid run command N value", src/run.cpp).
MAX_RUN_STEPS = 2**31 - 1


def check_step_counts(p: SceneParams) -> None:
    """Refuse a stage (every parameter in seconds is one LIGGGHTS ``run``) that LIGGGHTS cannot run
    in one command at this time step, before anything is written."""
    for f in dataclasses.fields(p):
        if f.metadata.get("unit") != "s" or f.name == "timestep":
            continue
        steps = getattr(p, f.name) / p.timestep
        if steps > MAX_RUN_STEPS:
            raise DemInputError(f"{f.name} = {getattr(p, f.name)!r} s at timestep = {p.timestep:g} s is {steps:.3g} "
                                f"steps; LIGGGHTS runs at most {MAX_RUN_STEPS} in one run: shorten it or "
                                f"raise the timestep")


def steps_for(time: float, dt: float) -> int:
    return max(1, int(round(time / dt)))


def dump_interval(production_steps: int, n_frames: int) -> tuple[int, int]:
    """(dump_every, production_steps rounded up to a multiple of it)."""
    every = max(1, math.ceil(production_steps / n_frames))
    return every, every * n_frames


def final_state_block(wall_contacts: bool, restart: str) -> str:
    """Lines after the production's run that write FINAL_RESTART_FILE at step 0, so that a production
    starting from it can define its pair/gran/local compute (LIGGGHTS refuses one after step 0
    unless a fix's restart data is pending) and needs no reset_timestep (refused after read_restart
    while one is). LAMMPS resets the step only once the dumps and restart files that wrote are off."""
    lines = ["undump d_atoms", "undump d_contacts"] + (["undump d_wall"] if wall_contacts else [])
    if restart:
        lines.append("restart 0")
    return "\n".join(lines + ["reset_timestep 0", f"write_restart {FINAL_RESTART_FILE}"])


def restart_line(production_steps: int, threshold: int = 200_000) -> str:
    """Restart files every production/10 steps for long cases (two alternating files)."""
    if production_steps < threshold:
        return ""
    return f"restart {production_steps // 10} restart.a restart.b"
