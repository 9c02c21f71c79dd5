"""Steady uniform flow down an inclined plane under the mu(I) rheology: u(y) on 0 <= y <= h (SI units).

y is the height above the base, u the down-slope velocity. In a steady uniform layer of constant
packing fraction phi (bulk density rho = phi rho_s) the momentum balance gives, exactly,

    tau(y) = rho g sin(theta) (h - y),   p(y) = rho g cos(theta) (h - y),   so  mu = tau/p = tan(theta)

at every depth: I is the constant I_theta = I_0 (tan(theta) - mu_s)/(mu_2 - tan(theta)) and
gamma_dot = I_theta sqrt(p/rho_s)/d, whose integral is Bagnold's profile

    u(y) = u_b + (2/3) (I_theta / d) sqrt(phi g cos(theta)) [h^{3/2} - (h - y)^{3/2}]   (``bagnold``),

u_b = u(0) the base's slip velocity (given; 0 = no slip). The free surface y = h is stress-free.
tan(theta) >= mu_2 has no steady state (refused); tan(theta) <= mu_s is a layer at rest (u = u_b;
the regularised law creeps there, by an amount that vanishes with gamma_dot_r). The layer is taken
as uniform in phi: phi(I) is then constant too (I is), so a phi(I) law changes nothing but the
value of phi. Numerics and the regularisation: ``continuum.problems.mu_i`` and ``continuum.rheology``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from continuum.errors import ContinuumInputError
from continuum.grid import Grid1D, check_points
from continuum.problems import Solution, check_number, params_dict, relative_max_error
from continuum.problems.mu_i import GrainParams, face_residual, velocity_from_faces

NAME = "mu_i_inclined"
DEFAULT_GRID = 64
#: The default regularisation gamma_dot_r (1/s): small against the shear rates of the creeping DEM
#: flows (0.3-60 1/s); its effect on the solution is reported with every solve (refine it where that
#: effect is not small).
DEFAULT_REGULARISATION_1_S = 1e-3


@dataclass(frozen=True)
class Params(GrainParams):
    phi: float = 0.58  # packing fraction of the layer (bulk density phi rho_s)
    g: float = 9.81  # m/s^2
    theta_deg: float = 20.0  # degrees, in (0, 90), with tan(theta) < mu_2
    h: float = 0.02  # m, depth of the layer
    u_base: float = 0.0  # m/s, slip velocity at the base (u(0))
    gamma_dot_reg: float = DEFAULT_REGULARISATION_1_S  # 1/s, regularisation (>= 0; 0: the law itself)

    def __post_init__(self):
        check_number("phi", self.phi, 0, 1)
        check_number("g", self.g, 0, None, unit="m/s^2")
        check_number("theta_deg", self.theta_deg, 0, 90, unit="degrees")
        check_number("h", self.h, 0, None, unit="m")
        check_number("u_base", self.u_base, None, None, unit="m/s")
        check_number("gamma_dot_reg", self.gamma_dot_reg, 0, None, lo_open=False, unit="1/s")
        law = self.law  # validates mu_s, mu_2, I_0, d, rho_s
        tan = math.tan(math.radians(self.theta_deg))
        if tan >= law.mu_2:
            raise ContinuumInputError(f"theta_deg = {self.theta_deg!r}: tan(theta) = {tan:.6g} must be < mu_2 = "
                                      f"{law.mu_2!r}; at or above it the layer has no steady state (it accelerates)")

def inertial_number(p: Params) -> float:
    """I_theta (dimensionless): the layer's uniform inertial number, 0 when tan(theta) <= mu_s."""
    return float(p.law.inertial_number_of(math.tan(math.radians(p.theta_deg))))


def bagnold(y_m, p: Params) -> np.ndarray:
    """The exact steady profile u(y) (m/s) of the unregularised law (module doc)."""
    y = np.asarray(y_m, dtype=float)
    c = (2.0 / 3.0) * inertial_number(p) / p.diameter_m * math.sqrt(p.phi * p.g * math.cos(math.radians(p.theta_deg)))
    return p.u_base + c * (p.h**1.5 - np.clip(p.h - y, 0.0, None) ** 1.5)


def _faces(p: Params, n: int):
    grid = Grid1D(check_points("grid", n), p.h)
    y = grid.x
    yf = 0.5 * (y[1:] + y[:-1])
    rho = p.phi * p.solid_density_kg_m3
    th = math.radians(p.theta_deg)
    # the weight of the cells above each face (node n-1's half cell up to the stress-free surface)
    beyond = p.h - yf
    return grid, y, yf, rho * p.g * math.sin(th) * beyond, rho * p.g * math.cos(th) * beyond


def unknowns(p: Params, grid: int = DEFAULT_GRID) -> int:
    return check_points("grid", grid)


def solve(p: Params, grid: int = DEFAULT_GRID) -> Solution:
    """The steady profile on ``grid`` nodes (module doc); extras: I_theta, the FV residual, the
    regularisation's effect, and u at the surface."""
    t0 = time.perf_counter()
    g, y, yf, tau, pres = _faces(p, grid)
    law = p.law
    rate = law.shear_rate(tau, pres, p.gamma_dot_reg)
    u = velocity_from_faces(rate, g.h, p.u_base, from_end=False)
    wall = time.perf_counter() - t0
    residual = face_residual(law, rate, tau, pres, p.gamma_dot_reg)
    u0 = velocity_from_faces(law.shear_rate(tau, pres, 0.0), g.h, p.u_base, from_end=False)
    exact_u = bagnold(y, p)
    err = relative_max_error(u, exact_u) if np.max(np.abs(exact_u)) > 0 else float(np.max(np.abs(u - exact_u)))
    extras = {"inertial_number": inertial_number(p), "mu": math.tan(math.radians(p.theta_deg)),
              "plug": bool(inertial_number(p) == 0.0), "residual": residual,
              "regularisation": f"|gamma_dot|_r = sqrt(gamma_dot^2 + ({p.gamma_dot_reg:g} 1/s)^2)",
              "regularisation_effect_m_s": float(np.max(np.abs(u - u0))), "u_surface_m_s": float(u[-1])}
    return Solution(NAME, params_dict(p), "steady (face inversion)", None, 0, wall, "ok", err,
                    {"y": y}, {"u": u, "u_exact": exact_u}, extras)
