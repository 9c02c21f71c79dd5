"""Energy checks of every DEM run: the preparation came to rest, and the production gained no energy
that its driving cannot supply. A run that fails one is a failed run (``dem_cases.runner``).

The energy scale E_s of a production is its scene's ``ke_ref`` (J): the imposed mode energy of a
ring-down, 1/2 M A L of a body force, 1/2 M g d of the gravity scenes.

1. **At rest**: the kinetic energy at the end of the preparation must not exceed
   ``REST_FRACTION`` = 1e-2 x E_s for the shear wave (healthy packings measured end at
   2e-16-2e-7 of the mode energy, blown-up ones at 2e2-4e7), ``SETTLED_FRACTION`` = 1 x E_s for the
   gravity scenes (1/2 M g d: the grains hold less than a fall of half a diameter; healthy beds
   measured at 1e-4-8e-2), and ``MOVING_FRACTION`` = 1e2 x E_s where the preparation ends in motion
   by design (``Scene.preparation_ends_at_rest`` false: the tube's axial compression, healthy at
   1.1-11.7 x E_s).
2. **No unexplained gain**: on the checked frames, the mechanical energy
   E = kinetic (translation and rotation, spheres I = 2 m r^2/5; the 2D bed's discs spin with
   I = m r^2/2, so their rotational part is counted 20 % low) + elastic (normal springs of the
   flowing pairs, F delta/(p + 1), and the tangential springs of ``history`` while sticking,
   |F_t|^2/(2 k_t): ``coarse.stress_split``) + the driving's potential, against the first frame:

   * undriven (the ring-down): E(t) - E(0) <= ``GAIN_TOLERANCE`` x E_s;
   * gravity (tube, inclined plane): the same with the potential -sum m g.x over the flowing grains
     (unwrapped through the periodic images): gravity is the only driving and it is conservative;
   * a body force of amplitude A (m/s^2): its power sum m a.v <= A sqrt(2 M KE) <= A sqrt(2 M E),
     so sqrt(E(t)) <= sqrt(E(0)) + A t sqrt(M/2); E(t) may exceed that square by ``GAIN_TOLERANCE``
     x E_s. The thermo's kinetic energy (KE <= E), at every thermo row, is held to the same bound;
   * a container shaken as a sin(w t) (the vibrated bed), in the container's frame: there its walls
     do no work and the pseudo-force's power is <= a w^2 sqrt(2 M KE'), so E'' = KE' + elastic +
     M g (z'_cm - z'_low) (z'_low the lowest grain centre over the frames) obeys the body-force bound
     with A = a w^2.

   The frames checked are at most ``MAX_FRAMES`` = 50, evenly spaced with the first and the last.
   Not counted: the elastic energy of contacts with the base, walls and lids (static bodies; their
   overlaps are those of the grains' weight), which can only make a gain look smaller by that much.
   Frames are the samples: a blow-up between two frames that has died out by the next is not seen.

Thresholds: ``REST_FRACTION`` = 1e-2, ``SETTLED_FRACTION`` = 1, ``MOVING_FRACTION`` = 1e2,
``GAIN_TOLERANCE`` = 0.05 (5 % of the energy scale: the healthy ring-downs, tubes and inclined
planes measured never rose above their first frame; blown-up ones gained 1.5e6-3.7e6 of it,
``docs/dem-cases.md``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coarse.analysis import FrameData
from coarse.stress_split import frame_contact_data, split_forces
from continuum.forcelaw import PairLaw
from continuum.material import Material
from dem_cases.frame_sources import StoreSource

#: The preparation's final kinetic energy may be at most this fraction of the energy scale (the
#: mode energy or the body force's) ...
REST_FRACTION = 1e-2
#: ... of a gravity scene's, 1/2 M g d: a fall of half a diameter (healthy ends measured at
#: 1e-4-8e-2 of it) ...
SETTLED_FRACTION = 1.0
#: ... or of a preparation that ends in motion by design (the tube's axial compression: healthy
#: ends measured at 1.1-11.7 x).
MOVING_FRACTION = 1e2
#: The production's mechanical energy may exceed what its driving can supply by this fraction of
#: the energy scale.
GAIN_TOLERANCE = 0.05
#: The energies are evaluated on at most this many frames of a run (a blow-up grows for the rest of
#: the run, so the last frames show it; 50 keep a paper-size run's check to seconds).
MAX_FRAMES = 50
#: Rotational inertia of a sphere, in units of m r^2.
SPHERE_INERTIA = 0.4


@dataclass(frozen=True)
class Driving:
    """What supplies a production's energy: ``kind`` "undriven", "gravity", "body_force" or
    "container"; ``gravity`` (3,) m/s^2; ``body`` the body force's bound A (m/s^2) and its power
    bound applies; ``container`` (amplitude m, omega rad/s, axis) of a shaken container."""

    kind: str
    gravity: tuple = (0.0, 0.0, 0.0)
    body: float = 0.0
    container: tuple | None = None


def driving_of(scene: str, params: dict, scene_attrs: dict) -> Driving:
    """The production's driving from the store's record of it (parameters and scene attributes)."""
    gravity = tuple(float(g) for g in scene_attrs.get("gravity") or (0.0, 0.0, 0.0))
    if scene == "shear_wave" and params.get("driving") == "body_force":
        return Driving("body_force", body=float(params["body_amplitude"]))
    if "omega" in scene_attrs and "amplitude" in scene_attrs:
        a, w = float(scene_attrs["amplitude"]), float(scene_attrs["omega"])
        axis = 1 if scene_attrs.get("geometry") == "2d" else 2
        return Driving("container", gravity=gravity, body=a * w * w, container=(a, w, axis))
    return Driving("gravity" if any(gravity) else "undriven", gravity=gravity)


def frame_energy(data: FrameData, image, law: PairLaw, driving: Driving) -> tuple:
    """(kinetic J, elastic J, m|g| per grain kg m/s^2, height against gravity per grain m) of the
    flowing grains of one frame; ``image`` (N,3) the periodic wraps; in the container's frame for a
    shaken container (see the module)."""
    s, f = data.system, data.frame
    keep = s.flowing
    m, r = s.mass[keep], s.radius[keep]
    v = f.velocity[keep].copy()
    x = f.position[keep] + image[keep] * np.where(s.domain.periodic, s.domain.length, 0.0)
    if driving.container is not None:  # into the container's frame: z' = z - a sin(w t), v' = v - a w cos(w t)
        a, w, axis = driving.container
        x[:, axis] -= a * math.sin(w * f.time)
        v[:, axis] -= a * w * math.cos(w * f.time)
    kinetic = 0.5 * float(np.sum(m * np.sum(v * v, axis=1)))
    if f.omega is not None:
        kinetic += 0.5 * SPHERE_INERTIA * float(np.sum(m * r * r * np.sum(f.omega[keep] ** 2, axis=1)))
    contacts = frame_contact_data(data)
    elastic = 0.0
    if contacts is not None and contacts.n:
        elastic = float(split_forces(law, contacts, s.domain.length).elastic_energy_J.sum())
    g = float(np.linalg.norm(driving.gravity))
    height = -(x @ np.asarray(driving.gravity)) / (g or 1.0)
    return kinetic, elastic, g * m, height


def energies(source: StoreSource, law: PairLaw, driving: Driving) -> dict:
    """Per checked frame (at most ``MAX_FRAMES``, evenly spaced, the first and the last among them):
    time_s, kinetic_J, elastic_J, potential_J (for a shaken container the lowest grain over the
    frames at 0) and total_J, arrays."""
    rows = []
    for k in sorted(set(np.linspace(0, source.n_frames - 1, min(source.n_frames, MAX_FRAMES)).round().astype(int))):
        data = FrameData(source.system, source.frame(k))
        rows.append((data.frame.time, *frame_energy(data, source.store.frame(k).image, law, driving)))
    t, kinetic, elastic = (np.array([row[j] for row in rows]) for j in range(3))
    low = min(float(np.min(row[4])) for row in rows) if driving.container is not None and rows else 0.0
    potential = np.array([float(np.sum(row[3] * (row[4] - low))) for row in rows])
    return dict(time_s=t, kinetic_J=kinetic, elastic_J=elastic, potential_J=potential,
                total_J=kinetic + elastic + potential)


def rest_fraction(driving: Driving, at_rest: bool = True) -> float:
    """The bound on the preparation's final kinetic energy in units of the energy scale."""
    if not at_rest:
        return MOVING_FRACTION
    return SETTLED_FRACTION if any(driving.gravity) else REST_FRACTION


def rest_check(final_ke_J: float, scale_J: float, fraction: float) -> str | None:
    """Why the preparation did not come to rest: its final kinetic energy (J) above ``fraction`` x
    ``scale_J`` (None: it did, or it did not run: a continuation)."""
    if not math.isfinite(final_ke_J):
        return None
    if final_ke_J > fraction * scale_J:
        return (f"the preparation did not come to rest: its final kinetic energy {final_ke_J:.3g} J exceeds "
                f"{fraction:g} x the production's energy scale {scale_J:.3g} J (ratio {final_ke_J / scale_J:.3g}); "
                f"a time step too large for the contacts' damping, or a packing still rearranging")
    return None


def supply_bound(energy0_J: float, t_s, driving: Driving, mass_kg: float):
    """The most energy (J) the production can hold at times ``t_s`` (s): E(0) for an undriven or
    gravity-driven run (the potential is in E), (sqrt(E(0)) + A t sqrt(M/2))^2 for a body force or
    a shaken container of bound A (m/s^2) on a mass M (kg)."""
    t = np.asarray(t_s, float)
    if driving.body == 0.0:
        return np.full_like(t, energy0_J)
    return (math.sqrt(max(energy0_J, 0.0)) + driving.body * t * math.sqrt(0.5 * mass_kg)) ** 2


def gain_check(energy: dict, thermo: dict, driving: Driving, mass_kg: float, scale_J: float) -> str | None:
    """Why the production gained energy its driving cannot supply (None: it did not)."""
    t, e = energy["time_s"], energy["total_J"]
    if len(t) < 2:
        return None
    allowed = supply_bound(e[0], t, driving, mass_kg) + GAIN_TOLERANCE * scale_J
    excess = (e - allowed) / scale_J
    k = int(np.argmax(excess))
    what = {"undriven": "an undriven production", "gravity": "gravity",
            "body_force": "the body force", "container": "the shaken container"}[driving.kind]
    if excess[k] > 0:
        return (f"the production gained energy: kinetic + elastic{' + potential' if driving.kind != 'undriven' else ''} "
                f"energy {e[k]:.4g} J at t = {t[k]:.3g} s against {e[0]:.4g} J at t = 0 and at most "
                f"{allowed[k]:.4g} J that {what} can supply (tolerance {GAIN_TOLERANCE:g} x the energy scale "
                f"{scale_J:.3g} J); the time step is too large for the contacts (numerical instability)")
    if driving.kind == "body_force" and "ke" in thermo and "time" in thermo:
        tt, ke = np.asarray(thermo["time"], float), np.asarray(thermo["ke"], float)
        over = ke - (supply_bound(e[0], tt, driving, mass_kg) + GAIN_TOLERANCE * scale_J)
        j = int(np.argmax(over))
        if over[j] > 0:
            return (f"the production gained energy: kinetic energy {ke[j]:.4g} J at t = {tt[j]:.3g} s above the "
                    f"{over[j] + ke[j] - GAIN_TOLERANCE * scale_J:.4g} J the body force can supply (tolerance "
                    f"{GAIN_TOLERANCE:g} x {scale_J:.3g} J); the time step is too large for the contacts")
    return None


def check_store(path, material: Material, scale_J: float, preparation_final_ke_J: float,
                at_rest: bool = True) -> dict:
    """Both checks on a finished run store: {passed, reason (one line or None), the numbers}.
    ``at_rest``: the scene's preparation is meant to end at rest (see :func:`rest_check`)."""
    with StoreSource(path) as source:
        attrs, thermo = source.store.attrs, source.store.thermo()
        driving = driving_of(attrs["scene"], attrs.get("params") or {}, attrs.get("scene_attrs") or {})
        flowing_mass = float(np.sum(source.system.mass[source.system.flowing]))
        energy = energies(source, PairLaw(material.contact), driving)
    fraction = rest_fraction(driving, at_rest)
    rest = rest_check(preparation_final_ke_J, scale_J, fraction)
    gain = gain_check(energy, thermo, driving, flowing_mass, scale_J)
    e = energy["total_J"]
    return dict(passed=rest is None and gain is None, reason=rest or gain, driving=driving.kind,
                energy_scale_J=scale_J, preparation_final_ke_J=preparation_final_ke_J,
                rest_ratio=preparation_final_ke_J / scale_J, rest_fraction=fraction,
                gain_tolerance=GAIN_TOLERANCE,
                largest_gain_over_scale=float(np.max(e - e[0]) / scale_J) if len(e) else 0.0,
                initial_energy_J=float(e[0]) if len(e) else None, final_energy_J=float(e[-1]) if len(e) else None)
