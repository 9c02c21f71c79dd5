"""``model hertz``: Hertz normal force and Mindlin-type tangential stiffness from Y, nu and e."""
from __future__ import annotations

import math

import numpy as np

from continuum.laws import (MODULUS_KEYS, MODULUS_PROPERTIES, NormalLaw, effective_shear, effective_youngs,
                            hertz_collision_time, restitution_beta)


def coefficients(contact, other, rs, ms, delta, root, wall):
    e = other.restitution if wall else contact.restitution
    ystar = effective_youngs(contact.youngs_modulus, contact.poisson_ratio, other.youngs_modulus, other.poisson_ratio)
    beta = restitution_beta(e)
    gstar = effective_shear(contact.youngs_modulus, contact.poisson_ratio, other.youngs_modulus, other.poisson_ratio)
    kn = 4.0 / 3.0 * ystar * root
    kt = 8.0 * gstar * root
    sn, st = 2.0 * ystar * root, 8.0 * gstar * root
    gn = -2.0 * math.sqrt(5.0 / 6.0) * beta * np.sqrt(sn * ms)
    gt = -2.0 * math.sqrt(5.0 / 6.0) * beta * np.sqrt(st * ms)
    return kn, kt, gn, gt


def collision_time(contact, rs, ms, impact_speed):
    ystar = effective_youngs(contact.youngs_modulus, contact.poisson_ratio, contact.youngs_modulus, contact.poisson_ratio)
    return hertz_collision_time(ms, rs, ystar, impact_speed)


LAW = NormalLaw("hertz", dict(MODULUS_KEYS), MODULUS_PROPERTIES, coefficients, collision_time, 1.5,
                # gamma_n ~ sqrt(sqrt(R* delta)): the least regular coefficient
                regularity=0.25, elastic_modulus=True)
