"""The time-step guard: time scales of a material's contact laws and the limits a run's step must keep.

A scene picks its default step from these (``dem_cases.scenes.base``) and the runner refuses a
step beyond them (``dem_cases.runner``) unless forced.
"""
from __future__ import annotations

import dataclasses

from continuum import forcelaw
from continuum.material import Material
from dem_cases.errors import DemInputError

#: The guard refuses a time step above this fraction of the binary collision time ...
COLLISION_FRACTION = 1.0 / 20.0
#: ... or above this fraction of the Rayleigh time (where a Young's modulus is given).
RAYLEIGH_FRACTION = 0.2


def timestep_limits(material: Material, impact_speed: float) -> dict:
    """Time scales (s) of the material for the guard, for the smallest particle of the size range.

    Collision time at ``impact_speed`` (m/s) for particle-particle and particle-wall laws (the
    shorter counts); Rayleigh time where a Young's modulus is given.
    """
    p = material.particles
    d_min = p.diameter * (1.0 - 0.5 * p.polydispersity)
    small = dataclasses.replace(p, diameter=d_min, polydispersity=0.0)  # the smallest particle itself
    tc = min(forcelaw.collision_time(material.contact, small, impact_speed),
             forcelaw.collision_time(material.wall, small, impact_speed))
    out = dict(impact_speed_m_s=float(impact_speed), diameter_m=d_min, collision_time_s=tc,
               collision_limit_s=COLLISION_FRACTION * tc, model=material.contact.normal)
    tr = forcelaw.rayleigh_time(material.contact, small)
    if tr is not None:
        out.update(rayleigh_time_s=tr, rayleigh_limit_s=RAYLEIGH_FRACTION * tr)
    return out


def check_timestep(material: Material, timestep: float, impact_speed: float, force: bool = False) -> dict:
    """Refuse ``timestep`` (s) above collision_time/20 or 0.2 x Rayleigh time unless ``force``.

    Returns the limits with the ratios (recorded in the store as ``timestep_guard``).
    """
    lim = timestep_limits(material, impact_speed)
    lim["timestep_s"] = float(timestep)
    lim["collision_ratio"] = timestep / lim["collision_limit_s"]
    checks = [("collision_time/20", lim["collision_limit_s"], lim["collision_ratio"],
               f"{lim['model']} binary collision time {lim['collision_time_s']:.3g} s at impact speed "
               f"{impact_speed:.3g} m/s, diameter {lim['diameter_m']:.3g} m")]
    if "rayleigh_limit_s" in lim:
        lim["rayleigh_ratio"] = timestep / lim["rayleigh_limit_s"]
        checks.append((f"{RAYLEIGH_FRACTION:g} x Rayleigh time", lim["rayleigh_limit_s"], lim["rayleigh_ratio"],
                       f"Rayleigh time {lim['rayleigh_time_s']:.3g} s"))
    lim["forced"] = bool(force)
    lim["passed"] = all(r <= 1.0 for _, _, r, _ in checks)
    if not lim["passed"] and not force:
        name, value, ratio, why = max(checks, key=lambda c: c[2])
        raise DemInputError(f"timestep = {timestep:.3g} s exceeds the limit {name} = {value:.3g} s "
                            f"({why}); ratio {ratio:.3g}; lower --set timestep or pass --force")
    return lim
