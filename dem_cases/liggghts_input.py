"""The one place where a Material becomes LIGGGHTS contact-law input lines (LIGGGHTS-PUBLIC 3.8).

Atom types have roles: ``"particle"`` (the flowing grains, the material's ``[contact]`` law),
``"wall"`` (mesh walls, container, frozen base particles: particle-wall pairs use the material's
``[wall]`` law) and ``"frictionless"`` (front/back planes of a slab, lids: the wall law with
friction 0). Type 1 is always the particles. Pairs between two non-particle types never interact
in practice (walls are meshes or frozen), they get the wall law.

What this module writes (see ``../shared/notes/liggghts-3.8.md``):

* ``pair_style gran model M tangential T`` (the tangential model's ``pair_style`` words: none for
  ``off``, no tangential force at all), ``pair_coeff * *``;
* ``fix property/global`` entries the model needs: ``youngsModulus``/``poissonsRatio`` (per type),
  ``coefficientRestitution``, ``coefficientFriction`` (per type pair), ``characteristicVelocity``
  (hooke), ``kn``/``kt``/``gamman``/``gammat`` (per type pair, */stiffness models);
* ``hard_particles yes`` / ``soft_particles yes`` when a Young's modulus lies outside LIGGGHTS'
  SI range [5e6, 1e9] Pa;
* the integrator: ``fix nve/sphere`` with rotation, ``fix nve`` (translation only) without.
"""
from __future__ import annotations

from continuum.laws.tangential import TANGENTIAL_ONLY_KEYS
from continuum.material import Contact, Material
from dem_cases.errors import DemInputError

ROLES = ("particle", "wall", "frictionless")
YOUNG_MIN, YOUNG_MAX = 5e6, 1e9  # Pa, LIGGGHTS' SI range without soft/hard_particles


def _law(material: Material, role_i: str, role_j: str) -> Contact:
    if role_i == "particle" and role_j == "particle":
        return material.contact
    return material.wall


def _friction(material: Material, role_i: str, role_j: str) -> float:
    if "frictionless" in (role_i, role_j):
        return 0.0
    return _law(material, role_i, role_j).friction


def model_args(material: Material) -> str:
    """``model M tangential T`` as used by ``pair_style gran`` and ``fix wall/gran``."""
    c = material.contact
    return " ".join(w for w in (f"model {c.normal}", c.tangential_model.pair_style) if w)


def _g(x: float) -> str:
    return repr(float(x))


def check_material(material: Material) -> None:
    """Refuse what LIGGGHTS 3.8 itself would refuse (restitution outside (0.05, 1])."""
    for law, where in ((material.contact, "contact"), (material.wall, "wall")):
        if law.restitution is not None and not 0.05 < law.restitution <= 1.0:
            raise DemInputError(f"{where}.restitution = {law.restitution}: LIGGGHTS requires 0.05 < e <= 1 "
                                f"(global_properties.cpp)")


def contact_lines(material: Material, roles: tuple[str, ...] = ("particle", "wall")) -> str:
    """LIGGGHTS input lines for the contact law; ``roles[k]`` is the role of atom type k+1."""
    if not roles or roles[0] != "particle" or any(r not in ROLES for r in roles):
        raise ValueError(f"roles {roles!r}: type 1 must be 'particle', others in {ROLES}")
    c = material.contact
    n = len(roles)
    lines = [f"pair_style gran {model_args(material)}", "pair_coeff * *"]

    def pertype(attr):
        # wall types carry the [wall] table's value (a wall "atom type" property in LIGGGHTS)
        return " ".join(_g(getattr(material.contact if r == "particle" else material.wall, attr)) for r in roles)

    def pair(fn):
        return " ".join(_g(fn(roles[i], roles[j])) for i in range(n) for j in range(n))

    check_material(material)
    law, tangential = c.normal_law, c.tangential_model
    if law.elastic_modulus:
        youngs = [material.contact.youngs_modulus, material.wall.youngs_modulus]
        if any(y is not None and y < YOUNG_MIN for y in youngs):
            lines.append("soft_particles yes")
        if any(y is not None and y > YOUNG_MAX for y in youngs):
            lines.append("hard_particles yes")
    for prop in law.properties:
        head = f"fix {prop.fix_id} all property/global {prop.keyword} {prop.style}"
        if prop.style == "scalar":
            lines.append(f"{head} {_g(getattr(c, prop.key))}")
        elif prop.style == "peratomtype":
            lines.append(f"{head} {pertype(prop.key)}")
        elif prop.key in TANGENTIAL_ONLY_KEYS and prop.key not in tangential.keys:
            # LIGGGHTS still asks for them; zero since no tangential force is computed
            lines.append(f"{head} {n} {' '.join(['0.0'] * n * n)}")
        else:
            lines.append(f"{head} {n} {pair(lambda a, b, k=prop.key: getattr(_law(material, a, b), k))}")
    if tangential.force:
        lines.append(f"fix m_mu all property/global coefficientFriction peratomtypepair {n} "
                     f"{pair(lambda a, b: _friction(material, a, b))}")
    return "\n".join(lines)


def integrator(material: Material, group: str = "all", fix_id: str = "integr") -> str:
    """``fix nve/sphere`` (rotation on) or ``fix nve`` (translation only, omega stays 0)."""
    style = "nve/sphere" if material.contact.rotation else "nve"
    return f"fix {fix_id} {group} {style}"
