"""The paper's force laws (3)-(13) and their LIGGGHTS realisations (LIGGGHTS-PUBLIC 3.8 formulas).

Two views of one contact law:

* ``pair_coefficients`` / ``pair_force``: what LIGGGHTS computes for one pair (sphere-sphere or
  sphere-wall), as functions of the overlap delta (m) and the relative velocity (m/s). Conventions are
  LIGGGHTS': e_n = (x_i - x_j)/|x_i - x_j|, v_n = (v_i - v_j).e_n (negative when approaching),
  F_i = (k_n delta - gamma_n v_n) e_n + F_t.
* ``ForceLaw``: the same law for two identical spheres as functions of the centre distance s
  (overlap delta = d - s), in the paper's notation. With y = x_j - x_i and Dv = v_j - v_i the force
  on i is (3)-(5):

      N = [-chi(s^2) s^alpha + eta(s^2) <Dv, y> s^beta] y/s,   T = psi(s^2) s^gamma |theta(Dv)|^delta theta^,

  so that, for the paper's simple choice alpha = beta = 1, gamma = 0, delta = 1 (the one that leads to
  (27)), chi(s^2) s = k_n delta is the elastic force (N), eta(s^2) s^2 = gamma_n is the normal dashpot
  coefficient (N s/m) and psi(s^2) = gamma_t the tangential one (N s/m).

``tangential = "history"`` (LIGGGHTS' Mindlin-like spring) is not a member of the paper's family:
its elastic tangential spring has no counterpart in (5). Only its dashpot part -gamma_t v_t enters
the kernel integrals; ``ForceLaw.notes`` says so wherever such a law is used.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from continuum.errors import ContinuumInputError
from continuum.material import Contact, Material, Particles

#: The paper's simple-model exponents (alpha, beta, gamma, delta), Section 4.
PAPER_EXPONENTS = (1.0, 1.0, 0.0, 1.0)


@dataclass(frozen=True)
class Pair:
    """The two bodies of a contact: radii (m) and masses (kg); ``wall=True`` for sphere-wall pairs.

    Against a wall LIGGGHTS takes R* = r_i and m* = m_i. Against a frozen particle (``fix freeze``) R*
    stays the pair's and m* is the moving particle's mass (``pair_gran_base.h``); that is what
    ``dem_cases.applied_forces`` uses, and every run's force balance holds it to LIGGGHTS.
    """

    r_i: float
    m_i: float
    r_j: float = 0.0
    m_j: float = 0.0
    wall: bool = False

    @property
    def r_eff(self) -> float:
        return self.r_i if self.wall else self.r_i * self.r_j / (self.r_i + self.r_j)

    @property
    def m_eff(self) -> float:
        return self.m_i if self.wall else self.m_i * self.m_j / (self.m_i + self.m_j)


def pair_coefficients(contact: Contact, pair: Pair, delta, wall_contact: Contact | None = None):
    """(k_n, k_t, gamma_n, gamma_t) of LIGGGHTS for overlap ``delta`` (m), arrays broadcast.

    The radii and masses of ``pair`` may be arrays too (one entry per contact of a polydisperse
    packing), broadcast against ``delta``. Units: k in N/m, gamma in N s/m. For a wall pair, ``wall_contact`` holds the wall's own
    Young's modulus / Poisson ratio (the wall atom type's properties) and the pair's restitution;
    it defaults to ``contact``.
    """
    other = wall_contact or contact
    rs, ms = np.asarray(pair.r_eff, dtype=float), np.asarray(pair.m_eff, dtype=float)
    delta = np.asarray(delta, dtype=float) + np.zeros_like(rs)  # broadcast to every contact
    root = np.sqrt(rs * np.clip(delta, 0.0, None))
    kn, kt, gn, gt = contact.normal_law.coefficients(contact, other, rs, ms, delta, root, pair.wall)
    if not contact.tangential_model.force:
        kt = np.zeros_like(delta)
        gt = np.zeros_like(delta)
    return kn, kt, gn, gt


def pair_force(contact: Contact, pair: Pair, delta: float, v_rel_normal: float, v_rel_tangential,
               friction: float | None = None, wall_contact: Contact | None = None):
    """Force on i for a ``no_history``/``off`` contact: (F_n scalar along e_n, F_t vector), N.

    ``v_rel_normal`` = (v_i - v_j).e_n (m/s), ``v_rel_tangential`` the tangential relative velocity
    of i with respect to j at the contact (m/s, 3-vector). F_t = -min(gamma_t, mu |F_n| / |v_t|) v_t.
    The ``history`` law depends on the contact's past and is not a function of this state.
    """
    if contact.tangential_model.history:
        raise ContinuumInputError(f"contact.tangential = {contact.tangential!r}: the spring force depends on the "
                                  "contact history; pair_force covers no_history and off only")
    kn, _, gn, gt = pair_coefficients(contact, pair, delta, wall_contact)
    fn = float(kn * delta - gn * v_rel_normal)
    vt = np.asarray(v_rel_tangential, dtype=float)
    speed = float(np.linalg.norm(vt))
    mu = (wall_contact or contact).friction if friction is None else friction
    gamma = float(gt)
    if speed > 0.0 and mu is not None:
        gamma = min(gamma, mu * abs(fn) / speed)
    return fn, -gamma * vt


# --------------------------------------------------------------------------------------------------
# The paper's family for identical spheres, as functions of the centre distance s
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ForceLaw:
    """A pair force law of the family (3)-(5) for identical spheres, as functions of s (m).

    ``elastic(s)``: repulsive normal force magnitude (N); ``normal_damping(s)``: c_n, the coefficient of
    the normal relative velocity (N s/m); ``tangential_damping(s)``: c_t, the coefficient of the
    tangential relative velocity (N s/m, delta = 1). All vanish for s > ``support`` (= d = 2r, (8)).
    ``mass`` (kg) is the particle mass m of (14). ``regularity`` is the exponent p with which the
    coefficients behave like (d - s)^p at contact (0 for constant, 1/4 for hertz, 1/2 for hertz/
    stiffness: the normal law's ``regularity``), used only to choose a quadrature substitution.
    """

    elastic: Callable
    normal_damping: Callable
    tangential_damping: Callable
    support: float
    mass: float
    name: str = "custom"
    exponents: tuple = PAPER_EXPONENTS
    regularity: float = 0.0
    notes: tuple = field(default_factory=tuple)

    def __post_init__(self):
        if not (self.support > 0 and math.isfinite(self.support)):
            raise ContinuumInputError(f"support = {self.support!r}: must be a positive length (m)")
        if not (self.mass > 0 and math.isfinite(self.mass)):
            raise ContinuumInputError(f"mass = {self.mass!r}: must be a positive mass (kg)")

    def _inside(self, s):
        s = np.asarray(s, dtype=float)
        return s, (s >= 0.0) & (s <= self.support)

    def c_n(self, s):
        """Normal dashpot coefficient c_n(s) (N s/m), zero outside the support."""
        s, inside = self._inside(s)
        return np.where(inside, self.normal_damping(np.clip(s, 0.0, self.support)), 0.0)

    def c_t(self, s):
        """Tangential dashpot coefficient c_t(s) (N s/m), zero outside the support."""
        s, inside = self._inside(s)
        return np.where(inside, self.tangential_damping(np.clip(s, 0.0, self.support)), 0.0)

    def f_el(self, s):
        """Elastic repulsion (N), zero outside the support."""
        s, inside = self._inside(s)
        return np.where(inside, self.elastic(np.clip(s, 0.0, self.support)), 0.0)

    # The paper's chi, eta, psi of tau = s^2 for the exponents in ``self.exponents``.
    def chi(self, tau):
        s = np.sqrt(np.asarray(tau, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.f_el(s) / s ** self.exponents[0]

    def eta(self, tau):
        s = np.sqrt(np.asarray(tau, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.c_n(s) / s ** (self.exponents[1] + 1.0)

    def psi(self, tau):
        s = np.sqrt(np.asarray(tau, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.c_t(s) / s ** self.exponents[2]

    def dissipative_force(self, y, dv):
        """The velocity-dependent part M(y) Dv of the force on i (N), M = c_n yhat yhat + c_t (I - yhat yhat).

        y = x_j - x_i and Dv = v_j - v_i, arrays (..., 3); delta = 1.
        """
        y = np.asarray(y, dtype=float)
        dv = np.asarray(dv, dtype=float)
        s = np.linalg.norm(y, axis=-1)
        yhat = _unit(y, s)
        dvn = np.sum(dv * yhat, axis=-1)
        return (self.c_n(s) * dvn)[..., None] * yhat + self.c_t(s)[..., None] * (dv - dvn[..., None] * yhat)

    def pair_force(self, y, dv):
        """Force on i (N) for separation y = x_j - x_i and Dv = v_j - v_i, (4)-(5) with delta = 1."""
        y = np.asarray(y, dtype=float)
        s = np.linalg.norm(y, axis=-1)
        return -self.f_el(s)[..., None] * _unit(y, s) + self.dissipative_force(y, dv)


def _unit(y, s):
    """y/|y|, zero where y = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s[..., None] > 0, y / s[..., None], 0.0)


def law_for_material(material: Material, diameter: float | None = None) -> ForceLaw:
    """The ForceLaw of two identical spheres of the material (nominal diameter unless given)."""
    p: Particles = material.particles
    d = p.diameter if diameter is None else float(diameter)
    r = 0.5 * d
    m = p.density * math.pi * d**3 / 6.0
    return law_for_contact(material.contact, Pair(r_i=r, m_i=m, r_j=r, m_j=m), d, m)


def law_for_contact(contact: Contact, pair: Pair, support: float, mass: float) -> ForceLaw:
    """ForceLaw of one LIGGGHTS contact model for the given pair, as functions of s = support - delta."""
    def coeff(index):
        return lambda s: pair_coefficients(contact, pair, support - np.asarray(s, dtype=float))[index]

    kn = coeff(0)
    notes = [contact.tangential_model.kernel_note] if contact.tangential_model.kernel_note else []
    if contact.normal_law.elastic_modulus:
        notes.append(f"restitution {contact.restitution} gives the dashpot through LIGGGHTS' beta formula")
    notes.append("the LIGGGHTS laws satisfy (3)-(8) but not the flat core (9): with alpha = beta = 1 "
                 "chi and eta are singular as tau -> 0; nu and lambda (s^4-weighted) are finite")
    return ForceLaw(
        elastic=lambda s: kn(s) * (support - np.asarray(s, dtype=float)),
        normal_damping=coeff(2),
        tangential_damping=coeff(3),
        support=support,
        mass=mass,
        name=f"{contact.normal} + tangential {contact.tangential}",
        regularity=contact.normal_law.regularity,
        notes=tuple(notes),
    )


def family_report(law: ForceLaw, n: int = 2001) -> list[tuple[str, bool, str]]:
    """Which of the paper's conditions (6)-(9) hold for ``law`` (checked on a grid of n points in tau).

    (10)-(11) compare chi (N/m) with eta (N s/m^3), quantities of different units: they are not
    checked. Returns (condition, holds, remark) triples.
    """
    d = law.support
    tau = np.linspace(1e-6 * d * d, d * d, n)
    rows = []
    funcs = {"chi": law.chi(tau), "eta": law.eta(tau), "psi": law.psi(tau)}
    nonneg = all(np.all(v >= 0) for v in funcs.values())
    rows.append(("(6) chi, eta, psi >= 0", bool(nonneg), ""))
    monotone = all(np.all(np.diff(v) <= 1e-12 * np.max(np.abs(v))) for v in funcs.values())
    rows.append(("(7) chi, eta, psi non-increasing in tau", bool(monotone), ""))
    outside = np.array([1.01, 1.5, 2.0]) ** 2 * d * d
    support = all(np.all(getattr(law, k)(outside) == 0) for k in ("chi", "eta", "psi"))
    rows.append(("(8) support tau <= 4 r^2", bool(support), ""))
    core = tau[: n // 20]
    flat = all(np.ptp(getattr(law, k)(core)) <= 1e-12 * (np.max(np.abs(getattr(law, k)(core))) + 1e-300)
               for k in ("chi", "eta", "psi"))
    rows.append(("(9) flat core tau <= q^2", bool(flat), "" if flat else "chi, eta vary down to tau = 0"))
    return rows


# --------------------------------------------------------------------------------------------------
# Time scales for the DEM time-step guard
# --------------------------------------------------------------------------------------------------
def collision_time(contact: Contact, particles: Particles, impact_speed: float) -> float:
    """Duration (s) of an undamped binary collision of two nominal spheres at relative speed (m/s).

    Hooke laws: pi sqrt(m*/k_n) (a dashpot lengthens the contact, so this is the shorter duration;
    it is an accuracy scale, not a stability bound: an explicit integrator with a strong dashpot
    goes unstable far below it, see ``dem_cases.timestep``). Hertz laws: 2.87 (m*^2 / (R* Y*^2
    v))^(1/5), with Y* = 3 kn/4 for hertz/stiffness.
    """
    if not (impact_speed > 0 and math.isfinite(impact_speed)):
        raise ContinuumInputError(f"impact_speed = {impact_speed!r}: must be a positive speed (m/s)")
    r, m = particles.radius, particles.mass
    pair = Pair(r_i=r, m_i=m, r_j=r, m_j=m)
    return contact.normal_law.collision_time(contact, pair.r_eff, pair.m_eff, impact_speed)


def rayleigh_time(contact: Contact, particles: Particles) -> float | None:
    """Rayleigh-wave crossing time pi r sqrt(rho/G) / (0.1631 nu + 0.8766) (s); None without a modulus."""
    if contact.youngs_modulus is None:
        return None
    nu = contact.poisson_ratio
    g = contact.youngs_modulus / (2.0 * (1.0 + nu))
    return math.pi * particles.radius * math.sqrt(particles.density / g) / (0.1631 * nu + 0.8766)


@dataclass(frozen=True)
class PairLaw:
    """A material's particle-particle law as per-contact analyses use it (``coarse.stress_split``):
    the tangential model's name and traits, the Coulomb coefficient and :func:`pair_coefficients`
    per contact."""

    contact: Contact

    @property
    def tangential(self) -> str:
        return self.contact.tangential

    @property
    def tangential_force(self) -> bool:
        """Is there a tangential force at all (``continuum.laws.tangential``)?"""
        return self.contact.tangential_model.force

    @property
    def tangential_history(self) -> bool:
        """Does the tangential force depend on the contact's past (a spring), so that it must be measured?"""
        return self.contact.tangential_model.history

    @property
    def friction(self) -> float:
        return self.contact.friction

    def coefficients(self, r_i, m_i, r_j, m_j, delta):
        """(k_n N/m, k_t N/m, gamma_n N s/m, gamma_t N s/m) per contact (arrays broadcast)."""
        return pair_coefficients(self.contact, Pair(r_i, m_i, r_j, m_j), delta)

    @property
    def elastic_energy_factor(self) -> float:
        """E = factor x |F_elastic, normal| x delta: 1/(p + 1) for a normal force growing as delta^p."""
        return 1.0 / (self.contact.normal_law.force_exponent + 1.0)
