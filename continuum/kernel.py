"""The kernel integrals nu and lambda of (27), two independent ways, and the general kernel of (26).

Normalisation (explicit, because the paper leaves c and kappa loose): neighbours at number density
n (1/m^3) with pair distribution g(s) give the mean-field acceleration

    Gamma(x) = (n/m) Int g(|y|) P*(y; v(x), v(x+y)) dy,      kappa = n/m  (1/(kg m^3)),

with g = 1 for the paper's uniform assumption, P* the pair force (21) (N) and m the particle mass.
For delta = 1 the force is linear in Dv = v(x+y) - v(x): P* = -chi s^alpha yhat + M(y) Dv with
M = c_n(s) yhat yhat + c_t(s) (I - yhat yhat) (``continuum.forcelaw``: c_n = eta s^2, c_t = psi).

The second-order (m = 2) expansion of (26) is nu Lap v + lambda grad div v. Isotropic angular
averages give, per neighbour at distance s (3D: <yhat^4> = (1/15)(3 pairings)),

    w_nu(s) = s^2 [c_n/30 + 2 c_t/15],      w_lambda(s) = s^2 [c_n - c_t]/15       (N s m),

so that with g = 1, nu = kappa Int 4 pi s^2 w_nu ds:

    nu     = (2 pi kappa/15) Int [eta s^2 + 4 psi] s^4 ds          (consistent)
    lambda = (4 pi kappa/15) Int [eta s^2 -   psi] s^4 ds          (as printed)

The paper prints nu with ``- 4 psi``. The intermediate integrand it prints just above (27),
psi Dv + <Dv, y>(eta - psi/s^2) y, integrates to ``+ 4 psi``: the psi Dv term contributes
+(2 pi/3) Int psi s^4 ds to the coefficient of Lap v and the projection removes (2 pi/15) of it.
Friction that lowered the viscosity would be unphysical. So the printed nu is off by
-(16 pi kappa/15) Int psi s^4 ds whenever psi != 0; lambda as printed is right. Both are offered
(``closed_form(..., printed=True|False)``); the workbench uses the cubature (b), which evaluates
the paper's own integral directly, downstream.

Planar (2D: discs, or one layer of spheres, areal number density n_2, kappa_2 = n_2/m in
1/(kg m^2)): <yhat^4>_2D = (1/8)(3 pairings), <yhat yhat> = I/2, hence per neighbour
w_nu = s^2 [c_n/16 + 3 c_t/16], w_lambda = s^2 [c_n - c_t]/8 and with g = 1
nu_2 = kappa_2 (pi/8) Int [c_n + 3 c_t] s^3 ds, lambda_2 = kappa_2 (pi/4) Int [c_n - c_t] s^3 ds.

Fourth order (the k = 4 terms of (26); odd k vanish by symmetry), 3D with g = 1:
Gamma_4 = a_4 Lap^2 v + b_4 grad Lap div v, a_4 = kappa Int [(pi/210) c_n + (pi/35) c_t] s^6 ds,
b_4 = kappa (2 pi/105) Int [c_n - c_t] s^6 ds  (from <yhat^6> = (1/105)(15 pairings)).

Measured contacts: the force laws vanish outside the thin overlap shell, so the "measured" variant
replaces n g(s) dy by the contact list itself: nu = (1/N) sum_contacts (1/m_i + 1/m_j) w_nu(s_c)
with each contact's own reduced radius, mass and overlap (LIGGGHTS coefficients), N the number of
particles. Contact orientations are taken as isotropic (the fabric tensor is not used).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from continuum.errors import ContinuumInputError
from continuum.forcelaw import ForceLaw, Pair, pair_coefficients
from continuum.forcelaw import family_report, law_for_material
from continuum.material import Contact, Material

#: Relative tolerance of "agree": closed form and cubature must match to this, or within 10x the
#: cubature's own error estimate, whichever is larger.
AGREE_RTOL = 1e-7


# --------------------------------------------------------------------------------------------------
# Per-neighbour weights: the one place where the angular averages live
# --------------------------------------------------------------------------------------------------
def neighbour_weights(c_n, c_t, s, dimension: int = 3):
    """(w_nu, w_lambda) per neighbour at distance s (N s m), isotropic orientation average."""
    s2 = np.asarray(s, dtype=float) ** 2
    if dimension == 3:
        return s2 * (c_n / 30.0 + 2.0 * c_t / 15.0), s2 * (c_n - c_t) / 15.0
    if dimension == 2:
        return s2 * (c_n / 16.0 + 3.0 * c_t / 16.0), s2 * (c_n - c_t) / 8.0
    raise ContinuumInputError(f"dimension = {dimension!r}: must be 2 or 3")


def _shell(s, dimension):
    """Measure of the sphere (4 pi s^2) or circle (2 pi s) of radius s."""
    return 4.0 * math.pi * s**2 if dimension == 3 else 2.0 * math.pi * s


def _radial_integral(f, law: ForceLaw) -> float:
    """Int_0^d f(s) ds by adaptive Gauss-Kronrod (scipy.integrate.quad), to ~1e-12 relative."""
    value, _ = integrate.quad(lambda s: float(f(s)), 0.0, law.support, epsabs=0.0, epsrel=1e-12, limit=400)
    return value


def equivalent_coordination(law: ForceLaw, number_density: float, s_ref: float | None = None,
                            dimension: int = 3) -> tuple[float, float]:
    """Z_eff for nu and for lambda: the contacts per particle, all at centre distance ``s_ref`` (m;
    default the support d, zero overlap), that give the measured-contact kernel the g = 1 kernel's
    values at ``number_density`` (1/m^3, or 1/m^2 planar).

    With Z contacts per particle at s_ref the measured kernel is nu = Z w_nu(s_ref)/m (each contact
    shared by two particles of mass m); g = 1 gives nu = (n/m) Int shell(s) w_nu(s) ds. Hence
    Z_eff = n Int shell(s) w(s) ds / w(s_ref). For coefficients independent of the overlap (the
    */stiffness laws, hooke) w = C s^2 and, in 3D at s_ref = d, Z_eff = (4 pi/5) n d^3 = 24 phi/5.
    Laws whose dashpots vanish at zero overlap (hertz) need s_ref < d (e.g. d minus the mean overlap).
    """
    s_ref = law.support if s_ref is None else float(s_ref)
    w_ref = neighbour_weights(law.c_n(s_ref), law.c_t(s_ref), s_ref, dimension)
    out = []
    for k in (0, 1):
        total = _radial_integral(lambda s, k=k: _shell(s, dimension) * neighbour_weights(law.c_n(s), law.c_t(s), s,
                                                                                           dimension)[k], law)
        ref = float(w_ref[k])
        if not ref:
            raise ContinuumInputError(f"s_ref = {s_ref!r} m: the kernel weight vanishes there (no dashpot at zero "
                                      "overlap); take s_ref below the contact distance")
        out.append(number_density * total / ref)
    return out[0], out[1]


@dataclass(frozen=True)
class Coefficients:
    """nu and lambda (m^2/s) with how they were obtained."""

    nu: float
    lam: float
    method: str
    error_estimate: float = 0.0  # m^2/s, absolute; 0 for closed forms evaluated by adaptive quadrature


def kappa_for(material: Material, dimension: int = 3) -> tuple[float, float]:
    """(kappa, number density): (1/(kg m^3), 1/m^3) in 3D, (1/(kg m^2), 1/m^2) planar."""
    p = material.particles
    n = p.number_density if dimension == 3 else p.areal_number_density
    return n / p.mass, n


def closed_form(law: ForceLaw, kappa: float, dimension: int = 3, printed: bool = False) -> Coefficients:
    """nu, lambda by the closed forms: printed (the paper's, 3D only) or consistent (see module doc)."""
    if printed:
        if dimension != 3:
            raise ContinuumInputError("printed = True: the paper prints 3D closed forms only")
        i_n = _radial_integral(lambda s: law.c_n(s) * s**4, law)
        i_t = _radial_integral(lambda s: law.c_t(s) * s**4, law)
        nu = 2.0 * math.pi * kappa / 15.0 * (i_n - 4.0 * i_t)
        lam = 4.0 * math.pi * kappa / 15.0 * (i_n - i_t)
        return Coefficients(nu, lam, "closed form as printed under (27)")
    # The weights are linear in (c_n, c_t) times s^2: integrate the two non-negative moments apart
    # (no cancellation inside the quadrature) and combine them with the weights at s = 1.
    m_n = _radial_integral(lambda s: _shell(s, dimension) * s**2 * law.c_n(s), law)
    m_t = _radial_integral(lambda s: _shell(s, dimension) * s**2 * law.c_t(s), law)
    w_nu, w_lam = neighbour_weights(m_n, m_t, 1.0, dimension)
    nu, lam = kappa * float(w_nu), kappa * float(w_lam)
    return Coefficients(nu, lam, f"closed form, consistent ({dimension}D)")


def fourth_order(law: ForceLaw, kappa: float) -> tuple[float, float]:
    """(a_4, b_4) of Gamma_4 = a_4 Lap^2 v + b_4 grad Lap div v (m^4/s), 3D, g = 1."""
    i_n = _radial_integral(lambda s: law.c_n(s) * s**6, law)
    i_t = _radial_integral(lambda s: law.c_t(s) * s**6, law)
    return kappa * (math.pi / 210.0 * i_n + math.pi / 35.0 * i_t), kappa * 2.0 * math.pi / 105.0 * (i_n - i_t)


# --------------------------------------------------------------------------------------------------
# Direct cubature of the kernel integral over the ball |y| <= d
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Cubature:
    """A product rule over the ball (3D) or disc (2D) of radius d: nodes y (P, dim), weights (P,) in m^dim.

    Radius: Gauss-Legendre in u with s = d (1 - u^q), q chosen so that c(s) ~ (d - s)^p becomes a
    polynomial in u (q = 1/p for p = 1/4, 1/2), which restores spectral convergence for Hertz laws.
    Directions (3D): Gauss-Legendre in cos(theta) x the trapezoid rule in phi, exact for polynomials
    in yhat of degree < 2 n_polar and < n_azimuth; (2D): the trapezoid rule in the angle.
    """

    nodes: np.ndarray
    weights: np.ndarray

    @classmethod
    def ball(cls, radius: float, n_radial: int, n_polar: int = 6, n_azimuth: int = 12,
             dimension: int = 3, regularity: float = 0.0) -> "Cubature":
        for key, value, low in (("n_radial", n_radial, 2), ("n_polar", n_polar, 2), ("n_azimuth", n_azimuth, 3)):
            if int(value) != value or value < low:
                raise ContinuumInputError(f"{key} = {value!r}: must be an integer >= {low}")
        q = 1.0 / regularity if regularity > 0 else 1.0
        u, wu = np.polynomial.legendre.leggauss(n_radial)
        u, wu = 0.5 * (u + 1.0), 0.5 * wu
        s = radius * (1.0 - u**q)
        ws = wu * radius * q * u ** (q - 1.0)
        phi = 2.0 * math.pi * np.arange(n_azimuth) / n_azimuth
        wphi = np.full(n_azimuth, 2.0 * math.pi / n_azimuth)
        if dimension == 3:
            mu, wmu = np.polynomial.legendre.leggauss(n_polar)
            sin = np.sqrt(1.0 - mu**2)
            dirs = np.stack([np.outer(sin, np.cos(phi)), np.outer(sin, np.sin(phi)),
                             np.outer(mu, np.ones_like(phi))], axis=-1).reshape(-1, 3)
            wdir = np.outer(wmu, wphi).ravel()
            jac = s**2
        elif dimension == 2:
            dirs = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
            wdir = wphi
            jac = s
        else:
            raise ContinuumInputError(f"dimension = {dimension!r}: must be 2 or 3")
        nodes = (s[:, None, None] * dirs[None, :, :]).reshape(-1, dimension)
        weights = ((ws * jac)[:, None] * wdir[None, :]).ravel()
        return cls(nodes=nodes, weights=weights)


def mean_field_acceleration(law: ForceLaw, kappa: float, delta_v, cubature: Cubature,
                            elastic: bool = False) -> np.ndarray:
    """kappa Int P*(y; Dv(y)) dy (m/s^2) for delta = 1, by cubature; ``delta_v(y)`` maps (P, dim) -> (P, dim).

    ``elastic=True`` adds the chi term (which integrates to zero for g = 1 by symmetry).
    The force is embedded in 3D for the planar case by padding (the in-plane part is what counts).
    """
    y = cubature.nodes
    dim = y.shape[1]
    dv = np.asarray(delta_v(y), dtype=float)
    pad = (lambda a: a) if dim == 3 else (lambda a: np.concatenate([a, np.zeros((a.shape[0], 1))], axis=1))
    force = law.pair_force(pad(y), pad(dv)) if elastic else law.dissipative_force(pad(y), pad(dv))
    return kappa * np.einsum("p,pi->i", cubature.weights, force)[:dim]


def _quadratic_fields(dim):
    """Two quadratic fields whose x-accelerations read off nu and nu + lambda at y = 0.

    A: v = (z^2/2, 0, 0) (y^2/2 in 2D): Lap v = e_x, div v = 0           -> Gamma_x = nu
    B: v = (x^2/2, 0, 0):                Lap v = e_x, grad div v = e_x    -> Gamma_x = nu + lambda
    """
    def field_a(y):
        out = np.zeros_like(y)
        out[:, 0] = 0.5 * y[:, dim - 1] ** 2
        return out

    def field_b(y):
        out = np.zeros_like(y)
        out[:, 0] = 0.5 * y[:, 0] ** 2
        return out

    return field_a, field_b


def cubature_coefficients(law: ForceLaw, kappa: float, dimension: int = 3, n_radial: int = 24,
                          n_polar: int = 6, n_azimuth: int = 12) -> Coefficients:
    """nu, lambda by direct cubature of (26) with m = 2 on quadratic fields (exact for them).

    The error estimate is the change when every node count is doubled (the finer value is returned).
    """
    field_a, field_b = _quadratic_fields(dimension)

    def evaluate(nr, np_, na):
        cub = Cubature.ball(law.support, nr, np_, na, dimension, law.regularity)
        nu = mean_field_acceleration(law, kappa, field_a, cub)[0]
        nu_lam = mean_field_acceleration(law, kappa, field_b, cub)[0]
        return nu, nu_lam - nu

    coarse = evaluate(n_radial, n_polar, n_azimuth)
    fine = evaluate(2 * n_radial, 2 * n_polar, 2 * n_azimuth)
    err = max(abs(fine[0] - coarse[0]), abs(fine[1] - coarse[1]))
    return Coefficients(float(fine[0]), float(fine[1]), f"direct cubature of (26), m = 2 ({dimension}D)", float(err))


def zero_integrals(law: ForceLaw, kappa: float, dimension: int = 3, n_radial: int = 32, seed: int = 0):
    """Relative size of the chi term and of the k = 1 terms of (26), which must vanish (odd in y).

    Returns (chi_relative, first_order_relative): |Int f dy| / Int |f| dy for each integrand f.
    """
    cub = Cubature.ball(law.support, n_radial, 8, 16, dimension, law.regularity)
    pad = (lambda a: a) if dimension == 3 else (lambda a: np.concatenate([a, np.zeros((a.shape[0], 1))], axis=1))
    y = pad(cub.nodes)
    elastic = law.pair_force(y, np.zeros_like(y))
    chi_rel = np.linalg.norm(cub.weights @ elastic) / (cub.weights @ np.linalg.norm(elastic, axis=1) + 1e-300)
    grad = np.random.default_rng(seed).normal(size=(dimension, dimension))
    first = law.dissipative_force(y, pad(cub.nodes @ grad.T))
    first_rel = np.linalg.norm(cub.weights @ first) / (cub.weights @ np.linalg.norm(first, axis=1) + 1e-300)
    return float(chi_rel), float(first_rel)


# --------------------------------------------------------------------------------------------------
# Measured contacts
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MeasuredContacts:
    """Particle-particle contacts of one or more frames (walls and base excluded). SI units.

    ``n_particles`` is the number of particles the contacts belong to (times the frame count when
    several frames are pooled), particles without contacts included.
    """

    radius_i: np.ndarray
    radius_j: np.ndarray
    mass_i: np.ndarray
    mass_j: np.ndarray
    distance: np.ndarray  # centre distance s (m)
    n_particles: int

    def __post_init__(self):
        n = len(self.distance)
        for key in ("radius_i", "radius_j", "mass_i", "mass_j", "distance"):
            a = np.asarray(getattr(self, key))
            if a.shape != (n,):
                raise ContinuumInputError(f"contact table column {key}: length {a.shape} differs from {n}")
            if not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ContinuumInputError(f"contact table column {key}: values must be finite and > 0")
        if int(self.n_particles) != self.n_particles or self.n_particles < 1:
            raise ContinuumInputError(f"contact table n_particles = {self.n_particles!r}: must be a positive integer")

    @property
    def overlap(self) -> np.ndarray:
        """m"""
        return self.radius_i + self.radius_j - self.distance

    @property
    def coordination(self) -> float:
        """Mean contacts per particle, Z = 2 C / N."""
        return 2.0 * len(self.distance) / self.n_particles


def measured_coefficients(contact: Contact, table: MeasuredContacts, dimension: int = 3) -> Coefficients:
    """nu, lambda (m^2/s) from the measured contact list (see module doc), LIGGGHTS coefficients per contact."""
    if len(table.distance) == 0:
        return Coefficients(0.0, 0.0, "measured contacts (none)")
    # Reduced radius and mass vary per contact when the packing is polydisperse: one vectorised call.
    pair = Pair(np.asarray(table.radius_i, float), np.asarray(table.mass_i, float),
                np.asarray(table.radius_j, float), np.asarray(table.mass_j, float))
    _, _, gn, gt = pair_coefficients(contact, pair, table.overlap)
    w_nu, w_lam = neighbour_weights(gn, gt, table.distance, dimension)
    inv_m = 1.0 / table.mass_i + 1.0 / table.mass_j
    nu = float(np.sum(inv_m * w_nu) / table.n_particles)
    lam = float(np.sum(inv_m * w_lam) / table.n_particles)
    return Coefficients(nu, lam, f"measured contacts ({len(table.distance)} contacts, Z = {table.coordination:.3g})")


# --------------------------------------------------------------------------------------------------
# The report `dcw kernel` prints
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class KernelReport:
    material: str
    law: str
    dimension: int
    kappa: float
    number_density: float
    printed: Coefficients | None
    consistent: Coefficients
    cubature: Coefficients
    measured: Coefficients | None
    agree: bool
    in_paper_family: bool
    conditions: tuple  # (condition, holds, remark) of (6)-(9), forcelaw.family_report
    notes: tuple
    message: str

    def to_json(self) -> dict:
        ref = self.printed or self.consistent
        out = {
            "material": self.material,
            "contact_law": self.law,
            "dimension": self.dimension,
            "nu_closed_form": ref.nu,
            "lambda_closed_form": ref.lam,
            "closed_form_kind": "printed" if self.printed else "consistent (planar; the paper prints 3D only)",
            "nu_consistent_closed_form": self.consistent.nu,
            "lambda_consistent_closed_form": self.consistent.lam,
            "nu_cubature": self.cubature.nu,
            "lambda_cubature": self.cubature.lam,
            "cubature_error_estimate": self.cubature.error_estimate,
            "kappa": self.kappa,
            "number_density": self.number_density,
            "agree": self.agree,
            "in_paper_family": self.in_paper_family,
            "paper_conditions": [{"condition": c, "holds": h, "remark": r} for c, h, r in self.conditions],
            "used_downstream": "cubature",
            "notes": list(self.notes),
            "message": self.message,
            "units": {"nu": "m^2/s", "lambda": "m^2/s", "kappa": "1/(kg m^3)" if self.dimension == 3 else "1/(kg m^2)",
                      "number_density": "1/m^3" if self.dimension == 3 else "1/m^2"},
        }
        if self.measured is not None:
            out["nu_measured_contacts"] = self.measured.nu
            out["lambda_measured_contacts"] = self.measured.lam
            out["measured_contacts_method"] = self.measured.method
        return out


def _close(a: float, b: float, err: float) -> bool:
    return abs(a - b) <= max(10.0 * err, AGREE_RTOL * max(abs(a), abs(b)), 1e-300)


def kernel_report(material: Material, dimension: int = 3, table: MeasuredContacts | None = None) -> KernelReport:
    """Everything `dcw kernel` prints for a material."""
    law = law_for_material(material)
    kappa, n = kappa_for(material, dimension)
    printed = closed_form(law, kappa, 3, printed=True) if dimension == 3 else None
    consistent = closed_form(law, kappa, dimension)
    cub = cubature_coefficients(law, kappa, dimension)
    measured = measured_coefficients(material.contact, table, dimension) if table is not None else None
    ref = printed or consistent
    agree = bool(_close(ref.nu, cub.nu, cub.error_estimate) and _close(ref.lam, cub.lam, cub.error_estimate))
    if agree:
        message = ("The closed forms under (27) agree with the direct cubature of the kernel integral "
                   f"(to {max(cub.error_estimate, AGREE_RTOL * abs(cub.nu)):.1e} m^2/s); the cubature values are used downstream.")
    else:
        parts = []
        if not _close(ref.nu, cub.nu, cub.error_estimate):
            parts.append(f"nu: closed form {ref.nu:.6g} vs cubature {cub.nu:.6g} m^2/s")
        if not _close(ref.lam, cub.lam, cub.error_estimate):
            parts.append(f"lambda: closed form {ref.lam:.6g} vs cubature {cub.lam:.6g} m^2/s")
        why = (" The printed nu has -4 psi where the paper's own integrand gives +4 psi (the tangential "
               "force raises the viscosity); the consistent closed form "
               f"({consistent.nu:.6g} m^2/s) matches the cubature.") if printed else ""
        if printed and printed.nu <= 0:
            why += " With the printed nu <= 0, (27) would be ill-posed (backward diffusion)."
        message = ("The paper's closed forms do NOT hold for this law: " + "; ".join(parts) + "." + why
                   + " The workbench uses the cubature values downstream.")
    notes = tuple(law.notes)
    if dimension == 2:
        notes += (f"planar kernel: areal number density from areal_fraction = {material.particles.areal_fraction}",)
    return KernelReport(
        material=material.source or "material",
        law=law.name,
        dimension=dimension,
        kappa=kappa,
        number_density=n,
        printed=printed,
        consistent=consistent,
        cubature=cub,
        measured=measured,
        agree=agree,
        in_paper_family=material.contact.in_paper_family,
        conditions=tuple(family_report(law)),
        notes=notes,
        message=message,
    )
