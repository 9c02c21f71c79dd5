"""``model hertz/stiffness``: Hertz-like spring and dashpot with given kn, kt (N/m^1.5) and gamman,
gammat (1/(s m^0.5)), each multiplied by sqrt(R* delta) (and the dashpots by the reduced mass)."""
from __future__ import annotations

from continuum.laws import STIFFNESS_PROPERTIES, NormalLaw, hertz_collision_time
from continuum.laws.hooke_stiffness import scaled_coefficients


def coefficients(contact, other, rs, ms, delta, root, wall):
    return scaled_coefficients(other, ms, delta, root)


def collision_time(contact, rs, ms, impact_speed):
    return hertz_collision_time(ms, rs, 0.75 * contact.kn, impact_speed)  # Y* = 3 kn / 4


LAW = NormalLaw("hertz/stiffness", {"kn": "N/m^1.5", "kt": "N/m^1.5", "gamman": "1/(s m^0.5)",
                                    "gammat": "1/(s m^0.5)"}, STIFFNESS_PROPERTIES, coefficients, collision_time, 1.5,
                regularity=0.5, elastic_modulus=False)  # every coefficient ~ sqrt(R* delta)
