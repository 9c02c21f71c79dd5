"""Steady flow down a vertical tube under the mu(I) rheology: the axial velocity w(r), 0 <= r <= R (SI units).

w is positive upward (a downward flow has w < 0), the wall at r = R moves at w(R) = -w_inf (given:
the grains' slip velocity there, as in the (27) problem ``continuum.problems.tube``). In a steady
flow of constant packing fraction phi (bulk density rho = phi rho_s), periodic along the axis,
the wall carries the weight and the momentum balance gives, exactly, the shear stress

    tau(r) = rho g r / 2        (tau = tau_rz, positive: w rises towards the wall),

whatever the rheology. The normal stress p on the shear planes (sigma_rr, Pa) is not set by the
weight in a periodic tube (it is the packing's): it is given, uniform (``p_pa``) or as a profile
(``solve(..., pressure_profile=(r_m, p_pa))``, e.g. measured in the DEM). Where mu = tau/p <= mu_s
the grains do not deform: a plug about the axis out to r_p = 2 mu_s p/(rho g) (uniform p). Beyond
it gamma_dot = I(mu) sqrt(p/rho_s)/d. tau/p >= mu_2 anywhere has no steady state (refused). For
uniform p the profile is exact (``exact``): with alpha = rho g/(2p), K = sqrt(p/rho_s)/d and
F(s) = -s - ((mu_2 - mu_s)/alpha) ln(mu_2 - alpha s),

    w(r) = -w_inf - K I_0 [F(R) - F(max(r, r_p))]      (w = w(r_p) in the plug).

Numerics and the regularisation: ``continuum.problems.mu_i`` and ``continuum.rheology``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from continuum.errors import ContinuumInputError
from continuum.grid import RadialGrid, check_points
from continuum.problems import Solution, check_number, params_dict, relative_max_error
from continuum.problems.mu_i import GrainParams, face_residual, velocity_from_faces
from continuum.problems.mu_i.inclined import DEFAULT_REGULARISATION_1_S

NAME = "mu_i_tube"
DEFAULT_GRID = 64


@dataclass(frozen=True)
class Params(GrainParams):
    phi: float = 0.59  # packing fraction (bulk density phi rho_s carries the weight)
    g: float = 9.81  # m/s^2
    R: float = 0.01  # m, tube radius
    w_inf: float = 0.0  # m/s, downward slip speed at the wall: w(R) = -w_inf
    p_pa: float = 100.0  # Pa, uniform normal stress sigma_rr (a profile may be given to solve instead)
    gamma_dot_reg: float = DEFAULT_REGULARISATION_1_S  # 1/s, regularisation (>= 0; 0: the law itself)

    def __post_init__(self):
        check_number("phi", self.phi, 0, 1)
        check_number("g", self.g, 0, None, unit="m/s^2")
        check_number("R", self.R, 0, None, unit="m")
        check_number("w_inf", self.w_inf, None, None, unit="m/s")
        check_number("p_pa", self.p_pa, 0, None, unit="Pa")
        check_number("gamma_dot_reg", self.gamma_dot_reg, 0, None, lo_open=False, unit="1/s")
        self.law  # validates mu_s, mu_2, I_0, d, rho_s


    @property
    def rho(self) -> float:
        return self.phi * self.solid_density_kg_m3


def plug_radius(p: Params) -> float:
    """r_p = 2 mu_s p / (rho g) (m) for the uniform p_pa, capped at R (a plug filling the tube)."""
    return min(p.R, 2.0 * p.mu_s * p.p_pa / (p.rho * p.g))


def exact(r_m, p: Params) -> np.ndarray:
    """w(r) (m/s) of the unregularised law at uniform p (module doc)."""
    r = np.asarray(r_m, dtype=float)
    alpha = p.rho * p.g / (2.0 * p.p_pa)
    if alpha * p.R >= p.mu_2:
        raise ContinuumInputError(f"p_pa = {p.p_pa!r}: the wall's stress ratio rho g R/(2p) = {alpha * p.R:.6g} must "
                                  f"be < mu_2 = {p.mu_2!r} (else no steady state)")
    rp = plug_radius(p)
    K = math.sqrt(p.p_pa / p.solid_density_kg_m3) / p.diameter_m
    dmu = p.mu_2 - p.mu_s

    def F(s):
        return -s - (dmu / alpha) * np.log(p.mu_2 - alpha * s)

    return -p.w_inf - K * p.I_0 * (F(p.R) - F(np.maximum(r, rp)))


def _pressure_at(rf: np.ndarray, p: Params, profile) -> np.ndarray:
    if profile is None:
        return np.full(rf.shape, p.p_pa)
    r_m, p_pa = (np.asarray(a, dtype=float) for a in profile)
    if r_m.ndim != 1 or r_m.shape != p_pa.shape or len(r_m) < 2 or np.any(np.diff(r_m) <= 0):
        raise ContinuumInputError("pressure_profile: must be (r_m, p_pa), two 1D arrays of one length >= 2 with "
                                  "increasing radii (m) and the normal stress (Pa)")
    if not (np.all(np.isfinite(p_pa)) and np.all(p_pa > 0)):
        raise ContinuumInputError(f"pressure_profile: min p {float(np.min(p_pa))!r}; must be finite and > 0 (Pa)")
    return np.interp(rf, r_m, p_pa)  # constant beyond the profile's ends


def unknowns(p: Params, grid: int = DEFAULT_GRID) -> int:
    return check_points("grid", grid)


def solve(p: Params, grid: int = DEFAULT_GRID, pressure_profile=None) -> Solution:
    """The steady profile on ``grid`` radial nodes (module doc); error against ``exact`` only for
    uniform p. extras: the plug radius (the outermost face with tau/p <= mu_s, m), the FV residual,
    the regularisation's effect, the wall's stress ratio."""
    t0 = time.perf_counter()
    g = RadialGrid(check_points("grid", grid), p.R)
    r = g.r
    rf = 0.5 * (r[1:] + r[:-1])
    tau = p.rho * p.g * rf / 2.0  # (1/r_f) Int_0^{r_f} rho g r dr: the weight inside each face
    pres = _pressure_at(rf, p, pressure_profile)
    law = p.law
    ratio = tau / pres
    if np.any(ratio >= p.mu_2):
        k = int(np.argmax(ratio >= p.mu_2))
        raise ContinuumInputError(f"{'pressure_profile' if pressure_profile is not None else 'p_pa'}: the stress ratio "
                                  f"tau/p = {ratio[k]:.6g} at r = {rf[k]:.4g} m must be < mu_2 = {p.mu_2!r} "
                                  "(rho g r/(2p) >= mu_2: no steady state, the column accelerates)")
    rate = law.shear_rate(tau, pres, p.gamma_dot_reg)
    w = velocity_from_faces(rate, g.h, -p.w_inf, from_end=True)
    wall = time.perf_counter() - t0
    residual = face_residual(law, rate, tau, pres, p.gamma_dot_reg)
    w0 = velocity_from_faces(law.shear_rate(tau, pres, 0.0), g.h, -p.w_inf, from_end=True)
    plug = tau / pres <= p.mu_s
    exact_w = exact(r, p) if pressure_profile is None else None
    err = None
    if exact_w is not None:
        scale = float(np.max(np.abs(exact_w)))
        err = relative_max_error(w, exact_w) if scale > 0 else float(np.max(np.abs(w - exact_w)))
    extras = {"plug_radius_m": float(rf[plug].max() + 0.5 * g.h) if plug.any() else 0.0,
              "plug_radius_exact_m": plug_radius(p) if pressure_profile is None else None,
              "wall_stress_ratio": float(tau[-1] / pres[-1]), "residual": residual,
              "regularisation": f"|gamma_dot|_r = sqrt(gamma_dot^2 + ({p.gamma_dot_reg:g} 1/s)^2)",
              "regularisation_effect_m_s": float(np.max(np.abs(w - w0))), "w_axis_m_s": float(w[0])}
    fields = {"w": w, **({"w_exact": exact_w} if exact_w is not None else {})}
    return Solution(NAME, params_dict(p), "steady (face inversion)", None, 0, wall, "ok", err, {"r": r}, fields, extras)
