"""Material files: the particles and their contact law, shared by the DEM input writer and the kernel.

A material file is TOML in SI units (see DESIGN.md and README.md)::

    [particles]   diameter (m), density (kg/m^3), packing_fraction, polydispersity (optional, 0),
                  areal_fraction (optional, 0.82: used only by the planar kernel)
    [contact]     normal, tangential, friction, rotation (optional, true), and the keys of the model
    [wall]        optional: overrides of [contact] keys for particle-wall and particle-base pairs

It names exactly the keys its contact model uses: a key the model does not use is an error, never
ignored. The keys of each normal model, with their units, are in its record in ``continuum.laws``
(LIGGGHTS 3.8 definitions):

    hertz             youngs_modulus (Pa), poisson_ratio, restitution
    hooke             youngs_modulus (Pa), poisson_ratio, restitution, characteristic_velocity (m/s)
    hertz/stiffness   kn, kt (N/m^1.5: kn*sqrt(R* delta) is N/m), gamman, gammat (1/(s m^0.5))
    hooke/stiffness   kn (N/m), kt (N/m), gamman (1/s), gammat (1/s)

The tangential models (``no_history``, ``history``, ``off``) are records in
``continuum.laws.tangential``; each names the tangential-only keys it uses: ``off`` uses no
``friction`` (and, for the stiffness models, no ``kt``/``gammat``).
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import os
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path

from continuum.errors import ContinuumInputError
from continuum.laws import LAWS, NormalLaw
from continuum.laws.tangential import MODELS, TANGENTIAL_ONLY_KEYS, TangentialModel

#: The normal models: one record each in ``continuum.laws``.
NORMAL_MODELS = tuple(LAWS)
#: The tangential models: one record each in ``continuum.laws.tangential``.
TANGENTIAL_MODELS = tuple(MODELS)
#: Densest packing of equal spheres, pi/sqrt(18): the upper bound of a packing fraction.
MAX_PACKING_FRACTION = 0.74048
#: Densest packing of equal discs, pi/sqrt(12).
MAX_AREAL_FRACTION = 0.9069

#: Model parameters each normal model needs, besides normal/tangential/friction/rotation.
MODEL_KEYS = {name: tuple(law.keys) for name, law in LAWS.items()}
#: Keys a [wall] table may override (when the model uses them).
WALL_KEYS = ("friction", "restitution", "youngs_modulus", "poisson_ratio", "kn", "kt", "gamman", "gammat")

# Ranges of the physical values (SI). Beyond them a value describes no granular material, and the
# derived numbers leave double precision: d = 1e308 m overflows the particle volume, d = 1e-300 m
# makes the mass 0.0 kg, Y = 1e-300 Pa divides by zero in the collision time. Inside them every
# derived number (mass, number density, kappa, collision time, nu, lambda) is a finite positive double.
#: m: a micrometre (finer powders are held by cohesion, which no model here has) to a metre.
DIAMETER_RANGE = (1e-6, 1.0)
#: kg/m^3: silica aerogel (about 1) to beyond osmium (22 590).
DENSITY_RANGE = (1.0, 1e5)
#: Pa: a soft gel (1 kPa) to ten times diamond.
YOUNGS_MODULUS_RANGE = (1e3, 1e13)
#: m/s, the hooke model's characteristic velocity.
CHARACTERISTIC_VELOCITY_RANGE = (1e-6, 1e4)
#: kn, kt (N/m, or N/m^1.5 for hertz/stiffness): kn at least this, both at most the upper value.
STIFFNESS_RANGE = (1e-6, 1e15)
#: gamman, gammat (1/s, or 1/(s m^0.5) for hertz/stiffness): at most this.
DAMPING_MAX = 1e18
#: bytes: a material file is a few hundred bytes; a larger one is not a material (e.g. /dev/zero).
MAX_MATERIAL_BYTES = 1 << 20


def _fail(key: str, value, allowed: str):
    raise ContinuumInputError(f"{key} = {value!r}: {allowed}")


def _bound(x: float) -> str:
    """A range bound as written in a material file: 0.74048, 1e+13 (not 10000000000000.0)."""
    return repr(x) if abs(x) < 1e6 else f"{x:g}"


def _number(key: str, value, lo=None, hi=None, lo_open=True, hi_open=False, unit="") -> float:
    """Validate a finite real number in (lo, hi] (openness per flags); return it as float."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(key, value, "must be a number" + (f" in {unit}" if unit else ""))
    value = float(value)
    if not math.isfinite(value):
        _fail(key, value, "must be finite")
    bad_lo = lo is not None and (value <= lo if lo_open else value < lo)
    bad_hi = hi is not None and (value >= hi if hi_open else value > hi)
    if bad_lo or bad_hi:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        rng = f"{left}{'-inf' if lo is None else _bound(lo)}, {'inf' if hi is None else _bound(hi)}{right}"
        _fail(key, value, f"must lie in {rng}" + (f" {unit}" if unit else ""))
    return value


#: The guard's accuracy limit is collision time / 20 (``dem_cases.timestep.COLLISION_FRACTION``): a
#: default below 20 steps per collision would be refused by the guard itself.
MIN_STEPS_PER_COLLISION = 20.0
#: A material file without ``[integration]`` gets this many steps per binary collision by default.
DEFAULT_STEPS_PER_COLLISION = 50.0


@dataclass(frozen=True)
class Integration:
    """How the DEM integrates this material by default (``[integration]``; not read by the continuum).

    ``steps_per_collision``: the default time step is the binary collision time / this (the scenes
    also keep the step at most half the integrator's stability limit and 0.1 of the Rayleigh time,
    ``dem_cases.timestep``). A material's value comes from its DEM work-precision ladder
    (``python -m benchmarks.work_precision_dem``, docs/performance.md): the largest step whose
    shear-wave nu agrees with the finest step's. ``--set timestep=`` still overrides it per case."""

    steps_per_collision: float = DEFAULT_STEPS_PER_COLLISION

    def __post_init__(self):
        _number("integration.steps_per_collision", self.steps_per_collision, MIN_STEPS_PER_COLLISION, 1e6,
                lo_open=False)


@dataclass(frozen=True)
class Particles:
    """Particle properties (SI). ``packing_fraction`` sets the number density of the kernel with g = 1."""

    diameter: float  # m
    density: float  # kg/m^3, solid density
    packing_fraction: float  # dimensionless, (0, 0.74]
    polydispersity: float = 0.0  # relative width of a uniform diameter distribution, [0, 1)
    areal_fraction: float = 0.82  # dimensionless, (0, 0.9069]; planar kernel only

    def __post_init__(self):
        _number("particles.diameter", self.diameter, *DIAMETER_RANGE, lo_open=False, unit="m")
        _number("particles.density", self.density, *DENSITY_RANGE, lo_open=False, unit="kg/m^3")
        _number("particles.packing_fraction", self.packing_fraction, 0.0, MAX_PACKING_FRACTION)
        _number("particles.polydispersity", self.polydispersity, 0.0, 1.0, lo_open=False, hi_open=True)
        _number("particles.areal_fraction", self.areal_fraction, 0.0, MAX_AREAL_FRACTION)

    @property
    def radius(self) -> float:
        """m"""
        return 0.5 * self.diameter

    @property
    def volume(self) -> float:
        """m^3, of one sphere of the nominal diameter."""
        return math.pi * self.diameter**3 / 6.0

    @property
    def mass(self) -> float:
        """kg, of one sphere of the nominal diameter."""
        return self.density * self.volume

    @property
    def number_density(self) -> float:
        """1/m^3: n = phi / (pi d^3 / 6)."""
        return self.packing_fraction / self.volume

    @property
    def areal_number_density(self) -> float:
        """1/m^2 of a monolayer: n_2 = phi_2 / (pi d^2 / 4)."""
        return self.areal_fraction / (math.pi * self.diameter**2 / 4.0)


@dataclass(frozen=True)
class Contact:
    """A LIGGGHTS granular contact law (``pair_style gran model NORMAL tangential TANGENTIAL``).

    Unused model parameters are ``None``; which ones a model uses is ``MODEL_KEYS``.
    """

    normal: str
    tangential: str
    friction: float | None = None  # Coulomb coefficient; None only without a tangential force
    rotation: bool = True  # False: translation only (fix nve), as the paper assumes
    youngs_modulus: float | None = None  # Pa
    poisson_ratio: float | None = None
    restitution: float | None = None
    characteristic_velocity: float | None = None  # m/s
    kn: float | None = None
    kt: float | None = None
    gamman: float | None = None
    gammat: float | None = None

    def __post_init__(self):
        if self.normal not in NORMAL_MODELS:
            _fail("contact.normal", self.normal, f"must be one of {', '.join(NORMAL_MODELS)}")
        if self.tangential not in TANGENTIAL_MODELS:
            _fail("contact.tangential", self.tangential, f"must be one of {', '.join(TANGENTIAL_MODELS)}")
        if not isinstance(self.rotation, bool):
            _fail("contact.rotation", self.rotation, "must be true or false")
        for key in self.required_keys():
            if getattr(self, key) is None:
                raise ContinuumInputError(
                    f"contact.{key}: missing; normal = {self.normal!r} with tangential = "
                    f"{self.tangential!r} needs {', '.join(self.required_keys())}")
        for f in dataclasses.fields(self):
            if f.name in ("normal", "tangential", "rotation"):
                continue
            if getattr(self, f.name) is not None and f.name not in self.required_keys():
                raise ContinuumInputError(
                    f"contact.{f.name} = {getattr(self, f.name)!r}: not used by normal = {self.normal!r} "
                    f"with tangential = {self.tangential!r}; remove it (used: {', '.join(self.required_keys())})")
        units = LAWS[self.normal].keys
        stiffness_unit, damping_unit = units.get("kn", "N/m"), units.get("gamman", "1/s")
        checks = {
            "friction": dict(lo=0.0, lo_open=False),
            "youngs_modulus": dict(lo=YOUNGS_MODULUS_RANGE[0], hi=YOUNGS_MODULUS_RANGE[1], lo_open=False, unit="Pa"),
            "poisson_ratio": dict(lo=-1.0, hi=0.5, hi_open=True),
            "restitution": dict(lo=0.0, hi=1.0),
            "characteristic_velocity": dict(lo=CHARACTERISTIC_VELOCITY_RANGE[0], hi=CHARACTERISTIC_VELOCITY_RANGE[1],
                                            lo_open=False, unit="m/s"),
            "kn": dict(lo=STIFFNESS_RANGE[0], hi=STIFFNESS_RANGE[1], lo_open=False, unit=stiffness_unit),
            "kt": dict(lo=0.0, hi=STIFFNESS_RANGE[1], lo_open=False, unit=stiffness_unit),
            "gamman": dict(lo=0.0, hi=DAMPING_MAX, lo_open=False, unit=damping_unit),
            "gammat": dict(lo=0.0, hi=DAMPING_MAX, lo_open=False, unit=damping_unit),
        }
        for key, kw in checks.items():
            if getattr(self, key) is not None:
                _number(f"contact.{key}", getattr(self, key), **kw)

    def required_keys(self) -> tuple[str, ...]:
        """The keys this law uses: the normal law's and friction, less the tangential-only keys
        (``TANGENTIAL_ONLY_KEYS``) its tangential model does not use."""
        keys = ("friction",) + MODEL_KEYS[self.normal]
        used = self.tangential_model.keys
        return tuple(k for k in keys if k not in TANGENTIAL_ONLY_KEYS or k in used)

    @property
    def normal_law(self) -> NormalLaw:
        """The record of the normal model (``continuum.laws``)."""
        return LAWS[self.normal]

    @property
    def tangential_model(self) -> TangentialModel:
        """The record of the tangential model (``continuum.laws.tangential``)."""
        return MODELS[self.tangential]

    @property
    def in_paper_family(self) -> bool:
        """True if the tangential force is the paper's viscous form (5) with delta = 1 (or absent)."""
        return self.tangential_model.paper_family


@dataclass(frozen=True)
class Material:
    """A material file, parsed and validated. ``wall`` is the full contact law of wall/base pairs."""

    particles: Particles
    contact: Contact
    wall: Contact
    source: str = ""
    integration: Integration = Integration()

    def to_dict(self) -> dict:
        """Plain dict (TOML-shaped) for stores and JSON; ``None`` entries dropped; ``integration``
        only where it is not the default (so a file without it keeps the content, and the run keys,
        it always had)."""
        def clean(obj):
            return {k: v for k, v in dataclasses.asdict(obj).items() if v is not None}
        wall = {k: v for k, v in clean(self.wall).items() if clean(self.contact).get(k) != v}
        out = {"particles": clean(self.particles), "contact": clean(self.contact)}
        if wall:
            out["wall"] = wall
        if self.integration != Integration():
            out["integration"] = clean(self.integration)
        return out


def material_from_dict(data: dict, source: str = "") -> Material:
    """Build a Material from a TOML-shaped dict; every problem is a one-line ContinuumInputError."""
    where = f"{source}: " if source else ""
    try:
        if not isinstance(data, dict):
            raise ContinuumInputError("material must be a table")
        unknown = set(data) - {"particles", "contact", "wall", "integration"}
        if unknown:
            key = sorted(unknown)[0]
            raise ContinuumInputError(f"{key}: unknown table; allowed: [particles], [contact], [wall], [integration]")
        for table in ("particles", "contact"):
            if table not in data:
                raise ContinuumInputError(f"[{table}]: missing table")
            if not isinstance(data[table], dict):
                raise ContinuumInputError(f"{table} = {data[table]!r}: must be a table")
        particles = _build(Particles, data["particles"], "particles")
        contact = _build(Contact, data["contact"], "contact")
        wall_overrides = data.get("wall", {})
        if not isinstance(wall_overrides, dict):
            raise ContinuumInputError(f"wall = {wall_overrides!r}: must be a table")
        for key in wall_overrides:
            if key not in WALL_KEYS:
                raise ContinuumInputError(f"wall.{key}: cannot be overridden for walls; allowed: {', '.join(WALL_KEYS)}")
            if key not in contact.required_keys():
                raise ContinuumInputError(
                    f"wall.{key} = {wall_overrides[key]!r}: not used by normal = {contact.normal!r} "
                    f"with tangential = {contact.tangential!r}; remove it")
        try:
            wall = dataclasses.replace(contact, **wall_overrides)
        except ContinuumInputError as exc:
            raise ContinuumInputError(str(exc).replace("contact.", "wall.", 1)) from None
        integration = data.get("integration", {})
        if not isinstance(integration, dict):
            raise ContinuumInputError(f"integration = {integration!r}: must be a table")
        return Material(particles=particles, contact=contact, wall=wall, source=source,
                        integration=_build(Integration, integration, "integration"))
    except ContinuumInputError as exc:
        raise ContinuumInputError(f"{where}{exc}") from None


def _build(cls, table: dict, prefix: str):
    names = [f.name for f in dataclasses.fields(cls)]
    for key in table:
        if key not in names:
            close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ContinuumInputError(f"{prefix}.{key}: unknown key{hint}; allowed: {', '.join(names)}")
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    for key in required:
        if key not in table:
            raise ContinuumInputError(f"{prefix}.{key}: missing key")
    return cls(**table)


def read_text_file(path: Path, what: str = "material file", max_bytes: int = MAX_MATERIAL_BYTES) -> str:
    """The UTF-8 text of a small input file (a material or a campaign), at most ``max_bytes``, with a
    leading byte-order mark dropped (editors on some systems write one); anything else a one-line
    error naming ``what``. Only a regular file is opened: a FIFO would block and a device such as
    /dev/zero never ends.
    """
    try:
        mode = os.stat(path).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError
        if not stat.S_ISREG(mode):
            raise ContinuumInputError(f"{what} {path}: not a regular file (a device, FIFO or socket); "
                                      f"give a TOML file")
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except FileNotFoundError:
        raise ContinuumInputError(f"{what} {path}: not found") from None
    except IsADirectoryError:
        raise ContinuumInputError(f"{what} {path}: is a directory, not a TOML file") from None
    except OSError as exc:  # permissions, I/O errors, a path through a file (ENOTDIR)
        raise ContinuumInputError(f"{what} {path}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    if len(data) > max_bytes:
        raise ContinuumInputError(f"{what} {path}: larger than {max_bytes} bytes, not a {what}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ContinuumInputError(f"{what} {path}: not UTF-8 text (a binary file?)") from None


def read_material_text(path: Path) -> str:
    """The text of a material file (:func:`read_text_file`)."""
    return read_text_file(path)


def load_material(path: str | Path) -> Material:
    """Read and validate a material TOML file (SI units).

    A text read before from the same path is not parsed and validated again: a campaign checks every
    case against its material, thousands of times (the file is still read each time, so an edit is
    seen however quickly it follows)."""
    path = Path(path)
    text = read_material_text(path)
    key = (str(path), text)
    if key not in _LOADED:
        if len(_LOADED) >= 64:
            _LOADED.clear()
        _LOADED[key] = _parse_material(path, text)
    return _LOADED[key]


#: materials already parsed, by (path as given, text); Material is frozen, so shared
_LOADED: dict = {}


def _parse_material(path: Path, text: str) -> Material:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ContinuumInputError(f"material file {path}: malformed TOML ({exc})") from None
    return material_from_dict(data, source=str(path))
