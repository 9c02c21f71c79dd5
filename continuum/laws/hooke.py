"""``model hooke``: linear spring and dashpot whose stiffness LIGGGHTS derives from Y, nu, e and a
characteristic impact velocity."""
from __future__ import annotations

import math

import numpy as np

from continuum.laws import MODULUS_KEYS, MODULUS_PROPERTIES, NormalLaw, Property, effective_youngs


def coefficients(contact, other, rs, ms, delta, root, wall):
    e = other.restitution if wall else contact.restitution
    ystar = effective_youngs(contact.youngs_modulus, contact.poisson_ratio, other.youngs_modulus, other.poisson_ratio)
    v = contact.characteristic_velocity
    ones = np.ones_like(delta)
    kn = ones * 16.0 / 15.0 * np.sqrt(rs) * ystar * (15.0 * ms * v * v / (16.0 * np.sqrt(rs) * ystar)) ** 0.2
    le = math.log(e)
    gn = ones * np.sqrt(4.0 * ms * kn * le * le / (le * le + math.pi**2))
    return kn, kn.copy(), gn, gn.copy()


def collision_time(contact, rs, ms, impact_speed):
    # pi sqrt(m*/k_n): the undamped duration, shorter than the damped one (not a stability bound:
    # dem_cases.timestep derives that with the dashpot)
    delta = np.zeros_like(np.asarray(rs, dtype=float))
    kn = float(coefficients(contact, contact, np.asarray(rs, dtype=float), np.asarray(ms, dtype=float), delta,
                            np.sqrt(rs * delta), False)[0])
    return math.pi * math.sqrt(ms / kn)


LAW = NormalLaw("hooke", {**MODULUS_KEYS, "characteristic_velocity": "m/s"},
                MODULUS_PROPERTIES + (Property("m_v", "characteristicVelocity", "scalar", "characteristic_velocity"),),
                coefficients, collision_time, 1.0, regularity=0.0, elastic_modulus=True)
