"""The mu(I) rheology's problems for the steady dense-flow scenes, one module per scene.

``inclined``: the steady uniform layer on the inclined plane (Bagnold's profile, exact);
``tube``: the steady flow down the vertical tube, with its plug where |tau|/p <= mu_s (exact for a
uniform normal stress). The law and its regularisation: ``continuum.rheology``.

Numerics, shared by both: a node-centred grid with a finite-volume cell around each node. In a
steady 1D flow the momentum balance fixes the shear stress at every cell face from the weight
(the source summed over the cells beyond the face, exactly, with the free surface's / the axis'
zero flux), so the discrete equations reduce to one monotone scalar equation per face,
tau_r(gamma_dot_f; p_f) = tau_f, solved to 1e-14 (``MuILaw.shear_rate``), and the velocity is the
sum of the face gradients from the node where it is given. The discrete equations are then met to
round-off (``extras['residual']``). The velocity's discretisation error is the midpoint rule's on
the exact shear rate: second order where gamma_dot is smooth (the tube, whose gamma_dot has a kink
at the plug's edge), order 3/2 on the inclined plane, where gamma_dot ~ sqrt(h - y) at the free
surface. Every solve also solves the unregularised law on the same grid and reports the
regularisation's effect (``extras['regularisation_effect_m_s']``, max |u_r - u_0|).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from continuum.rheology import MuILaw


@dataclass(frozen=True)
class GrainParams:
    """What both problems' parameters start with: the law's mu_s, mu_2, I_0 and the grains' d, rho_s
    (SI); ``law`` builds (and so validates) the :class:`continuum.rheology.MuILaw`."""

    mu_s: float = 0.2  # static friction coefficient
    mu_2: float = 0.5  # limiting friction coefficient at I -> inf
    I_0: float = 0.3  # inertial number scale
    diameter_m: float = 0.002  # m, grain diameter d
    solid_density_kg_m3: float = 2500.0  # kg/m^3, the grains' solid density rho_s

    @property
    def law(self) -> MuILaw:
        return MuILaw(self.mu_s, self.mu_2, self.I_0, self.diameter_m, self.solid_density_kg_m3)


def velocity_from_faces(face_rate_1_s: np.ndarray, spacing_m: float, start_m_s: float, from_end: bool) -> np.ndarray:
    """Node values u_j from face gradients g_f (u_{j+1} - u_j = g_f h): from node 0 given
    (``from_end`` False) or from the last node given (True)."""
    steps = np.asarray(face_rate_1_s, dtype=float) * spacing_m
    if not from_end:
        return start_m_s + np.concatenate([[0.0], np.cumsum(steps)])
    return start_m_s - np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])


def face_residual(law, rate_1_s: np.ndarray, tau_pa: np.ndarray, pressure_pa: np.ndarray, regularisation_1_s: float) -> float:
    """max over faces of |tau_r(gamma_dot_f) - tau_f| / max |tau_f|: how well the discrete equations are
    met. Unregularised, a face at rest holds any |tau| <= mu_s p: its residual is the excess over it."""
    stress = law.shear_stress(rate_1_s, pressure_pa, regularisation_1_s)
    gap = np.abs(stress - tau_pa)
    if regularisation_1_s == 0.0:
        rest = rate_1_s == 0.0
        gap = np.where(rest, np.clip(np.abs(tau_pa) - law.mu_s * pressure_pa, 0.0, None), gap)
    scale = float(np.max(np.abs(tau_pa)))
    return float(np.max(gap)) / scale if scale > 0 else float(np.max(gap))
