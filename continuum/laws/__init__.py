"""Contact laws: one module per LIGGGHTS normal model, each a :class:`NormalLaw` record.

A record holds everything the workbench knows of a law: the material keys it uses with their SI
units, the LIGGGHTS ``fix property/global`` entries it needs, its pair coefficients (the
LIGGGHTS-PUBLIC 3.8 formulas) and its binary collision time. A law registers by its file, as a
LAMMPS style does: adding ``continuum/laws/<name>.py`` defining ``LAW`` makes ``normal = "<name>"``
valid in material files, in the kernel integrals and in the DEM input (``LAWS`` maps the LIGGGHTS
model name to its record). Every law here composes with every tangential model
(``continuum.laws.tangential``, the subpackage, which registers its own records): the tangential
coefficients of a model without a tangential force are zeroed by the caller.
"""
from __future__ import annotations

import importlib
import math
import pkgutil
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Property:
    """One LIGGGHTS ``fix <fix_id> all property/global <keyword> <style> ...`` entry from the
    material key ``key``: ``style`` is ``peratomtype`` (one value per atom type), ``peratomtypepair``
    (per pair of types) or ``scalar``."""

    fix_id: str
    keyword: str
    style: str
    key: str


@dataclass(frozen=True)
class NormalLaw:
    """A normal contact model of LIGGGHTS (``pair_style gran model <name>``).

    ``keys``: material key -> SI unit, the model parameters besides friction and rotation.
    ``properties``: the ``fix property/global`` entries, in the order they are written.
    ``coefficients(contact, other, r_eff, m_eff, delta, root, wall)``: (k_n N/m, k_t N/m, gamma_n
    N s/m, gamma_t N s/m), arrays broadcast; ``other`` is the law of the second body (the wall's
    for a wall pair, whose restitution then counts: ``wall``), ``root`` = sqrt(r_eff delta) (m).
    ``collision_time(contact, r_eff, m_eff, impact_speed)``: duration of an undamped binary
    collision of two nominal spheres (s). ``force_exponent`` p: the elastic normal force grows as
    delta^p, so the energy stored at overlap delta is F delta / (p + 1). ``regularity`` q: the
    pair coefficients behave like delta^q (at least) as a contact closes (0: a constant one), which
    chooses the kernel integrals' quadrature substitution. ``elastic_modulus``: the stiffness
    follows from Young's modulus and Poisson's ratio and the dashpot from the restitution
    (LIGGGHTS' beta formula); False: they are given as kn, kt, gamman, gammat.
    """

    name: str
    keys: dict
    properties: tuple
    coefficients: Callable
    collision_time: Callable
    force_exponent: float
    regularity: float
    elastic_modulus: bool


# LIGGGHTS' pair definitions shared by the laws with a Young's modulus.
def effective_youngs(y_i: float, nu_i: float, y_j: float, nu_j: float) -> float:
    """Y* = 1/[(1-nu_i^2)/Y_i + (1-nu_j^2)/Y_j] (Pa)."""
    return 1.0 / ((1.0 - nu_i**2) / y_i + (1.0 - nu_j**2) / y_j)


def effective_shear(y_i: float, nu_i: float, y_j: float, nu_j: float) -> float:
    """G* = 1/[2(2-nu_i)(1+nu_i)/Y_i + 2(2-nu_j)(1+nu_j)/Y_j] (Pa)."""
    return 1.0 / (2.0 * (2.0 - nu_i) * (1.0 + nu_i) / y_i + 2.0 * (2.0 - nu_j) * (1.0 + nu_j) / y_j)


def restitution_beta(e: float) -> float:
    """beta = ln e / sqrt(ln^2 e + pi^2) (<= 0; 0 for e = 1)."""
    le = math.log(e)
    return le / math.sqrt(le * le + math.pi**2)


def hertz_collision_time(m_eff: float, r_eff: float, ystar: float, impact_speed: float) -> float:
    """2.87 (m*^2 / (R* Y*^2 v))^(1/5) (s): the Hertzian binary collision time."""
    return 2.87 * (m_eff * m_eff / (r_eff * ystar * ystar * impact_speed)) ** 0.2


#: Material keys of the elastic-modulus laws and their LIGGGHTS properties.
MODULUS_KEYS = {"youngs_modulus": "Pa", "poisson_ratio": "1", "restitution": "1"}
MODULUS_PROPERTIES = (Property("m_Y", "youngsModulus", "peratomtype", "youngs_modulus"),
                      Property("m_nu", "poissonsRatio", "peratomtype", "poisson_ratio"),
                      Property("m_e", "coefficientRestitution", "peratomtypepair", "restitution"))
#: LIGGGHTS properties of the stiffness laws.
STIFFNESS_PROPERTIES = tuple(Property(f"m_{k}", k, "peratomtypepair", k) for k in ("kn", "kt", "gamman", "gammat"))

LAWS: dict = {}
for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    # subpackages hold other parts of a contact model (the tangential models), not normal laws
    if not _info.name.startswith("_") and not _info.ispkg:
        _law = importlib.import_module(f"{__name__}.{_info.name}").LAW
        LAWS[_law.name] = _law
