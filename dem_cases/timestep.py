"""The time-step guard: time scales of a material's contact laws and the limits a run's step must keep.

A scene picks its default step from these (``dem_cases.scenes.base``) and the runner refuses a
step beyond them (``dem_cases.runner``) unless forced. Three limits, the smallest counts:

* accuracy: 1/20 of the binary collision time (``COLLISION_FRACTION``) and 0.2 of the Rayleigh
  time (``RAYLEIGH_FRACTION``, where a Young's modulus is given);
* stability: the limit of LIGGGHTS' integrator with the contact dashpots, derived below, for every
  contact channel, at the largest overlap, with ``CONTACTS_PER_GRAIN`` simultaneous contacts.

The collision time says nothing about stability: a dashpot lengthens the contact, but an explicit
integrator with a strong dashpot goes unstable at a step well below t_c/20 (a Hertz packing with
e = 0.06 blew up at t_c/23).

The integrator (LIGGGHTS 3.8, ``Verlet::run`` and ``FixNVESphere``/``FixNVE``)
------------------------------------------------------------------------------
One step of length h is ``initial_integrate`` (v += h/2 f/m; x += h v; omega += h/2 T/I), then the
pair forces and the wall fixes (``post_force``) are evaluated with the new positions and the
*half-step* velocities, then ``final_integrate`` (v += h/2 f/m). The dashpot therefore sees
v_{n+1/2}, not v_{n+1}. Eliminating the full-step velocity, the scheme is the leapfrog

    v_{n+1/2} = v_{n-1/2} + h a_n,   a_n = -omega^2 x_n - 2 zeta omega v_{n-1/2},
    x_{n+1}   = x_n + h v_{n+1/2},

for one contact channel m_eff x'' = -k x - gamma x', omega = sqrt(k/m_eff),
zeta = gamma / (2 sqrt(k m_eff)). With W = omega h and u = h v, the state (x_n, u_{n-1/2}) is
mapped by the amplification matrix

    A = [[1 - W^2, 1 - 2 zeta W],
         [  -W^2,  1 - 2 zeta W]],   trace T = 2 - W^2 - 2 zeta W,  det D = 1 - 2 zeta W.

Both eigenvalues lie in the unit disc (Jury) iff |D| <= 1 and |T| <= 1 + D, i.e. zeta W <= 1 and
W^2 + 4 zeta W - 4 <= 0:

    omega h <= 2 (sqrt(1 + zeta^2) - zeta) = 2 / (sqrt(1 + zeta^2) + zeta)

(the second condition implies the first). Undamped it is the familiar omega h <= 2; overdamped it
tends to 1/zeta, i.e. h <= 2 m_eff / gamma. In terms of b = gamma / (2 m_eff) it reads
h <= 2 / (sqrt(omega^2 + b^2) + b), which also covers a pure dashpot (k = 0: h <= 2 m_eff/gamma).
At the limit an eigenvalue crosses -1: the blow-up is a step-to-step sign flip.
``tests/dem_cases/test_timestep_stability.py`` checks the limit against one-contact LIGGGHTS runs
stepped 2 % below and above it.

The channels (``contact_channels``)
-----------------------------------
Every contact of the smallest particle (diameter d (1 - p/2)) with another smallest one
(R* = r/2, m* = m/2; the stiffest pair per mass) and with a wall or base grain (R* = r, m* = m,
the ``[wall]`` law):

* normal: k = p k_n(delta), the tangent stiffness dF/d delta of a force growing as delta^p (Hooke
  p = 1, Hertz p = 3/2), gamma = gamma_n(delta), m_eff = m*;
* tangential (not with ``tangential = "off"``): ``history`` k = k_t(delta) (the spring is linear
  in its displacement), ``no_history`` k = 0 (a pure dashpot; the Coulomb cap only lowers
  gamma), gamma = gamma_t(delta); m_eff = m* without rotation and 2 m*/7 with it (a tangential
  force F at the contact accelerates the contact points apart by F (1/m + r^2/I) per sphere,
  I = 2 m r^2 / 5: 7/(2 m) each; discs, I = m r^2/2, give m*/3, so 2/7 is the safe side).

Hertz laws stiffen as they compress (k and gamma grow as delta^(1/2) and delta^(1/4), the limit
shrinks as delta^(-1/4)): delta is the larger of the overlap of a head-on collision at the scene's
impact speed, ((p + 1) m* v^2 / (2 C))^(1/(p + 1)) with F = C delta^p, and the scene's own bound
on static overlaps (``Scene.max_overlap``: a compressed packing's).

A grain with Z contacts: for the linearised network M x'' = -K x - C x', the fastest mode's
omega^2 is the largest eigenvalue of M^-1 K, and for dashpots proportional to the springs (a
stiffness law, or Hertz at one overlap) its damping rate b is the pair's times the same factor.
Gershgorin's theorem bounds that factor by Z (each contact puts k on the diagonal and -k off it,
and 2 k / m_i = k / m*): h <= 2 / (sqrt(Z omega^2 + Z^2 b^2) + Z b). The rigorous Z = 12 (the most
equal spheres can touch one at once) lies 2-10x below the measured blow-up of small shear-wave
packings (343 grains, coordination 6-9; along a row of the dynamical matrix the contact directions
average the bound down to about 0.6 Z). The guard takes Z = ``CONTACTS_PER_GRAIN`` = 4: the onset
of blow-up, measured by stepping those packings up until the energy checks failed, lies 1.14-3.4x
above its limit (the step that passed - the one that failed, against the limit):

    paper  (hooke/stiffness, no rotation)        7.0e-5 - 8.0e-5 s  vs 3.29e-5 s  (2.13-2.43x)
    chute  (hooke/stiffness, history, rotation)   1.9e-5 - 2.0e-5 s  vs 1.66e-5 s  (1.14-1.20x)
    glass  (hertz, e = 0.5)                      2.25e-5 - 2.5e-5 s  vs 1.56e-5 s  (1.44-1.60x)
    glass  with e = 0.06                          2.0e-5 - 2.2e-5 s  vs 6.48e-6 s  (3.09-3.40x)

so a step at the limit holds with a margin, and the default step (``DEFAULT_STABILITY_FRACTION``
of it) with twice that.

The fixes' own viscous forces (``fix viscous`` in a preparation, gamma/m = 1/(0.2 relax_time)) are
orders of magnitude below the contacts' and are not counted.
"""
from __future__ import annotations

import dataclasses
import math

from continuum import forcelaw
from continuum.material import Contact, Material, Particles
from dem_cases.errors import DemInputError

#: The guard refuses a time step above this fraction of the binary collision time ...
COLLISION_FRACTION = 1.0 / 20.0
#: ... or above this fraction of the Rayleigh time (where a Young's modulus is given) ...
RAYLEIGH_FRACTION = 0.2
#: ... or above this fraction of the integrator's stability limit (the limit itself: it assumes
#: CONTACTS_PER_GRAIN contacts on the smallest grain at the largest overlap, and lies 1.14-3.4x below
#: the measured blow-up).
STABILITY_FRACTION = 1.0
#: The default step is at most this fraction of the stability limit.
DEFAULT_STABILITY_FRACTION = 0.5
#: Simultaneous contacts of one grain, Z, in the stability limit (see the module: measured).
CONTACTS_PER_GRAIN = 4
#: Effective tangential mass of two rotating spheres, in units of the reduced mass m*.
ROTATING_TANGENTIAL_MASS = 2.0 / 7.0


def verlet_limit(stiffness, damping, mass, contacts: int = 1) -> float:
    """Largest stable step (s) of LIGGGHTS' velocity Verlet for one contact channel.

    ``stiffness`` k (N/m, >= 0), ``damping`` gamma (N s/m, >= 0), ``mass`` m_eff (kg), ``contacts``
    Z: h = 2 / (sqrt(Z k/m + (Z gamma / 2m)^2) + Z gamma / 2m), i.e. omega h <= 2 (sqrt(1 + zeta^2)
    - zeta) for one contact (derivation in the module docstring); inf for a channel with neither.
    """
    w2 = contacts * stiffness / mass
    b = contacts * damping / (2.0 * mass)
    denom = math.sqrt(w2 + b * b) + b
    return math.inf if denom == 0.0 else 2.0 / denom


def smallest_particle(particles: Particles) -> Particles:
    """The smallest particle of the size range, d (1 - p/2), as a monodisperse Particles."""
    d_min = particles.diameter * (1.0 - 0.5 * particles.polydispersity)
    return dataclasses.replace(particles, diameter=d_min, polydispersity=0.0)


def impact_overlap(contact: Contact, pair: forcelaw.Pair, impact_speed: float, wall_contact=None) -> float:
    """Largest overlap (m) of a head-on undamped collision at ``impact_speed`` (m/s):
    ((p + 1) m* v^2 / (2 C))^(1/(p + 1)) for an elastic force C delta^p."""
    p = contact.normal_law.force_exponent
    kn_at_1m = float(forcelaw.pair_coefficients(contact, pair, 1.0, wall_contact)[0])  # C = k_n(1 m) x 1 m^(1-p)
    return ((p + 1.0) * pair.m_eff * impact_speed**2 / (2.0 * kn_at_1m)) ** (1.0 / (p + 1.0))


def contact_channels(material: Material, impact_speed: float, overlap: float | None = None) -> list[dict]:
    """Every contact channel of the smallest particle with its stability limit (see the module).

    ``overlap`` (m): the scene's bound on static overlaps (None: collisions only). Each channel:
    name, stiffness_N_m, damping_N_s_m, mass_kg (m_eff), mass_factor (m_eff/m*), overlap_m,
    omega_rad_s, zeta (None for a pure dashpot), limit_one_contact_s, limit_s (with
    ``CONTACTS_PER_GRAIN``).
    """
    small = smallest_particle(material.particles)
    r, m = small.radius, small.mass
    rotating = material.contact.rotation
    p = material.contact.normal_law.force_exponent
    tangential = material.contact.tangential_model
    out = []
    for body, pair, law in (("particle", forcelaw.Pair(r, m, r, m), material.contact),
                            ("wall", forcelaw.Pair(r, m, wall=True), material.wall)):
        wall_law = material.wall if pair.wall else None
        delta = max(impact_overlap(material.contact, pair, impact_speed, wall_law), overlap or 0.0)
        kn, kt, gn, gt = (float(c) for c in forcelaw.pair_coefficients(material.contact, pair, delta, wall_law))
        channels = [("normal", p * kn, gn, 1.0)]
        if tangential.force:
            spring = kt if tangential.history else 0.0
            channels.append(("tangential", spring, gt, ROTATING_TANGENTIAL_MASS if rotating else 1.0))
        for direction, k, gamma, factor in channels:
            m_eff = factor * pair.m_eff
            omega = math.sqrt(k / m_eff)
            out.append(dict(name=f"{body} {direction}", stiffness_N_m=k, damping_N_s_m=gamma, mass_kg=m_eff,
                            mass_factor=factor, overlap_m=delta, omega_rad_s=omega,
                            zeta=gamma / (2.0 * math.sqrt(k * m_eff)) if k > 0 else None,  # a pure dashpot
                            limit_one_contact_s=verlet_limit(k, gamma, m_eff),
                            limit_s=verlet_limit(k, gamma, m_eff, CONTACTS_PER_GRAIN)))
    return out


def timestep_limits(material: Material, impact_speed: float, overlap: float | None = None) -> dict:
    """Time scales (s) of the material for the guard, for the smallest particle of the size range.

    Collision time at ``impact_speed`` (m/s) for particle-particle and particle-wall laws (the
    shorter counts); Rayleigh time where a Young's modulus is given; the integrator's stability
    limit over every contact channel (``overlap``: the scene's static overlap bound, m).
    """
    small = smallest_particle(material.particles)
    tc = min(forcelaw.collision_time(material.contact, small, impact_speed),
             forcelaw.collision_time(material.wall, small, impact_speed))
    out = dict(impact_speed_m_s=float(impact_speed), diameter_m=small.diameter, collision_time_s=tc,
               collision_limit_s=COLLISION_FRACTION * tc, model=material.contact.normal)
    tr = forcelaw.rayleigh_time(material.contact, small)
    if tr is not None:
        out.update(rayleigh_time_s=tr, rayleigh_limit_s=RAYLEIGH_FRACTION * tr)
    channels = contact_channels(material, impact_speed, overlap)
    worst = min(channels, key=lambda c: c["limit_s"])
    out.update(channels=channels, stability_channel=worst["name"], stability_time_s=worst["limit_s"],
               stability_limit_s=STABILITY_FRACTION * worst["limit_s"], contacts_per_grain=CONTACTS_PER_GRAIN,
               static_overlap_m=overlap)
    return out


def default_step(lim: dict, collision_fraction: float, rayleigh_fraction: float) -> float:
    """The default step (s) from :func:`timestep_limits`: the smallest of ``collision_fraction`` x
    collision time, ``rayleigh_fraction`` x Rayleigh time and DEFAULT_STABILITY_FRACTION x the
    stability limit, to 3 significant digits."""
    dt = min(collision_fraction * lim["collision_time_s"], rayleigh_fraction * lim.get("rayleigh_time_s", math.inf),
             DEFAULT_STABILITY_FRACTION * lim["stability_time_s"])
    return float(f"{dt:.3g}")


def describe(lim: dict) -> str:
    """One line with the stability formula's numbers for the channel that sets the limit."""
    c = next(ch for ch in lim["channels"] if ch["name"] == lim["stability_channel"])
    mass = "m*" if c["mass_factor"] == 1.0 else f"{c['mass_factor']:.3g} m*"
    zeta = "none (a pure dashpot)" if c["zeta"] is None else f"{c['zeta']:.3g}"
    return (f"stability limit {lim['stability_time_s']:.3g} s set by the {c['name']} channel: k = "
            f"{c['stiffness_N_m']:.4g} N/m, gamma = {c['damping_N_s_m']:.4g} N s/m, m_eff = {mass} = "
            f"{c['mass_kg']:.4g} kg, omega = {c['omega_rad_s']:.4g} rad/s, zeta = {zeta} at overlap "
            f"{c['overlap_m']:.3g} m; one contact {c['limit_one_contact_s']:.3g} s, {lim['contacts_per_grain']} "
            f"contacts: h <= 2/(sqrt(Z omega^2 + (Z gamma/2m)^2) + Z gamma/2m)")


def _checks(lim: dict, timestep: float, stage: str) -> list[tuple]:
    """(timestep s, limit name, value s, ratio, why) of every limit at ``timestep``; ratios recorded in ``lim``."""
    lim["timestep_s"] = float(timestep)
    lim["collision_ratio"] = timestep / lim["collision_limit_s"]
    lim["stability_ratio"] = timestep / lim["stability_limit_s"]
    where = f"{stage}: " if stage else ""
    checks = [(timestep, "collision_time/20", lim["collision_limit_s"], lim["collision_ratio"],
               f"{where}{lim['model']} binary collision time {lim['collision_time_s']:.3g} s at impact speed "
               f"{lim['impact_speed_m_s']:.3g} m/s, diameter {lim['diameter_m']:.3g} m"),
              (timestep, "for stability", lim["stability_limit_s"], lim["stability_ratio"],
               f"{where}{describe(lim)}")]
    if "rayleigh_limit_s" in lim:
        lim["rayleigh_ratio"] = timestep / lim["rayleigh_limit_s"]
        checks.append((timestep, f"{RAYLEIGH_FRACTION:g} x Rayleigh time", lim["rayleigh_limit_s"], lim["rayleigh_ratio"],
                       f"{where}Rayleigh time {lim['rayleigh_time_s']:.3g} s"))
    return checks


def check_timestep(material: Material, timestep: float, impact_speed: float, force: bool = False,
                   overlap: float | None = None, preparation: tuple | None = None) -> dict:
    """Refuse ``timestep`` (s) above collision_time/20, 0.2 x Rayleigh time or the integrator's
    stability limit unless ``force``.

    ``overlap``: the scene's static overlap bound (m). ``preparation``: (material, timestep) of a
    preparation that runs with other contact properties or another step; checked the same way and
    recorded under ``"preparation"``. Returns the limits with the ratios (recorded in the store as
    ``timestep_guard``).
    """
    lim = timestep_limits(material, impact_speed, overlap)
    differs = preparation is not None and (preparation[0] != material or preparation[1] != timestep)
    checks = _checks(lim, timestep, "production" if differs else "")
    if differs:
        prep = timestep_limits(preparation[0], impact_speed, overlap)
        checks += _checks(prep, preparation[1], "preparation")
        lim["preparation"] = prep
    lim["forced"] = bool(force)
    lim["passed"] = all(c[3] <= 1.0 for c in checks)
    if not lim["passed"] and not force:
        dt, name, value, ratio, why = max(checks, key=lambda c: c[3])
        raise DemInputError(f"timestep = {dt:.3g} s exceeds the limit {name} = {value:.3g} s "
                            f"({why}); ratio {ratio:.3g}; lower --set timestep or pass --force")
    return lim
