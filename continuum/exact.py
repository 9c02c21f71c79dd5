"""Exact solutions of (27) for the scenes that have one (SI units)."""
from __future__ import annotations

import math

import numpy as np


def tube_steady(r, nu: float, g: float, R: float, w_inf: float, k: float | None = None):
    """w(r) (m/s) of (30) regular at r = 0.

    k None: the wall condition (29) w(R) = -w_inf, giving (31) w = g (r^2 - R^2)/(4 nu) - w_inf.
    k given: Navier slip dw/dr(R) = -k w(R) of (40) on a wall at rest, giving
    w = g (r^2 - R^2)/(4 nu) - g R/(2 nu k): the wall velocity -g R/(2 nu k) is then an output
    (it tends to the no-slip w(R) = 0 as k -> inf; k = 0 has no steady state: free fall).
    """
    r = np.asarray(r, dtype=float)
    wall = -w_inf if k is None else -g * R / (2.0 * nu * k)
    return g / (4.0 * nu) * (r**2 - R**2) + wall


def inclined_u_inf(nu: float, g: float, theta_deg: float, k: float, h: float) -> float:
    """u_inf = u(0) = g sin(theta) h / (k nu) (m/s): (37) with (35) at the given depth h."""
    return g * math.sin(math.radians(theta_deg)) * h / (k * nu)


def inclined_steady(y, nu: float, g: float, theta_deg: float, k: float, h: float):
    """u(y) (m/s) of (37): -(g sin(theta)/(2 nu)) y^2 + u_inf (k y + 1), u_inf from ``inclined_u_inf``."""
    y = np.asarray(y, dtype=float)
    s = g * math.sin(math.radians(theta_deg))
    u_inf = inclined_u_inf(nu, g, theta_deg, k, h)
    return -(s / (2.0 * nu)) * y**2 + u_inf * (k * y + 1.0)


def inclined_depth(nu: float, g: float, theta_deg: float, k: float, u_inf: float) -> float:
    """h = k nu u_inf / (g sin theta) of (38) (m). Diverges as theta -> 0: returns math.inf when
    the quotient is not representable, never an overflow error."""
    s = g * math.sin(math.radians(theta_deg))
    num = k * nu * u_inf
    if s <= 0.0:
        return math.inf
    with np.errstate(over="ignore"):
        h = float(np.float64(num) / np.float64(s))
    return h


def mode_decay(nu: float, lam: float, wavenumber: float, polarization: str) -> float:
    """Decay rate (1/s) of a sinusoidal mode of (27) without pressure: nu k^2 (transverse) or
    (nu + lam) k^2 (longitudinal)."""
    return (nu if polarization == "transverse" else nu + lam) * wavenumber**2


def longitudinal_envelope_rate(nu_plus_lam: float, wavenumber: float, sound_speed: float | None) -> float:
    """Envelope decay rate (1/s) of a longitudinal mode of (27) linearised about rest, with its pressure.

    (27) as the paper prints it carries grad p(rho); with continuity, a mode e^{st} sin(kz) obeys
    s^2 + a s + c^2 k^2 = 0, a = (nu + lam) k^2, c the sound speed dp/drho^(1/2) (m/s). It oscillates
    when a < 2 c k and its envelope then decays at a/2; overdamped, the slower root decays at
    (a - sqrt(a^2 - 4 c^2 k^2))/2. ``sound_speed`` None: (27) without the pressure, as the project's
    shear-wave solve runs it (:func:`mode_decay`: a). A granular packing's pressure law is not given
    by the paper, so c is the one measured (the DEM's wave speed) where it is used."""
    a = nu_plus_lam * wavenumber**2
    if sound_speed is None:
        return a
    ck = sound_speed * wavenumber
    if a < 2 * ck:
        return 0.5 * a
    return 0.5 * (a - math.sqrt(a * a - 4 * ck * ck))
