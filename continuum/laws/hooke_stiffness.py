"""``model hooke/stiffness``: linear spring and dashpot with given kn, kt (N/m) and gamman, gammat
(1/s, multiplied by the reduced mass)."""
from __future__ import annotations

import math

import numpy as np

from continuum.laws import STIFFNESS_PROPERTIES, NormalLaw


def scaled_coefficients(other, ms, delta, scale):
    """(kn, kt, gamman m*, gammat m*) times ``scale``; kt and gammat are None with tangential = "off"
    (the material forbids unused keys): 0 then."""
    kn = other.kn * scale
    kt = (other.kt or 0.0) * scale
    gn = other.gamman * ms * scale
    gt = (other.gammat or 0.0) * ms * scale
    return tuple(np.broadcast_to(a, delta.shape).copy() for a in (kn, kt, gn, gt))


def coefficients(contact, other, rs, ms, delta, root, wall):
    return scaled_coefficients(other, ms, delta, np.ones_like(delta))


def collision_time(contact, rs, ms, impact_speed):
    # pi sqrt(m*/k_n): the undamped duration, shorter than the damped one (not a stability bound:
    # dem_cases.timestep derives that with the dashpot)
    return math.pi * math.sqrt(ms / contact.kn)


LAW = NormalLaw("hooke/stiffness", {"kn": "N/m", "kt": "N/m", "gamman": "1/s", "gammat": "1/s"},
                STIFFNESS_PROPERTIES, coefficients, collision_time, 1.0, regularity=0.0, elastic_modulus=False)
