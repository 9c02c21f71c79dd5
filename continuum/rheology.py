"""The mu(I) rheology of dense granular flow (GDR MiDi 2004; Jop, Forterre & Pouliquen 2006), SI units.

A rate-dependent friction law: in simple shear at shear rate gamma_dot (1/s) under the normal
stress p (Pa), the shear stress is tau = mu(I) p with the inertial number

    I = |gamma_dot| d / sqrt(p / rho_s)                      (dimensionless; d grain diameter (m),
                                                              rho_s the grains' solid density (kg/m^3))
    mu(I) = mu_s + (mu_2 - mu_s) / (I_0 / I + 1),            mu_s <= mu < mu_2,

and, beside it, the packing fraction phi(I) = phi_max - b I (GDR MiDi's linear dilatancy law,
:class:`PhiLaw`). Below the yield ratio |tau|/p <= mu_s the material does not deform (a plug);
|tau|/p >= mu_2 has no steady shear rate (the flow accelerates).

The effective viscosity tau/gamma_dot = mu(I) p / |gamma_dot| diverges as gamma_dot -> 0. Where a
solver needs a finite viscosity the workbench regularises |gamma_dot| as

    |gamma_dot|_r = sqrt(gamma_dot^2 + gamma_dot_r^2)        (gamma_dot_r > 0, 1/s)

in both the viscosity and the inertial number: tau_r = mu(I(|gamma_dot|_r)) p gamma_dot / |gamma_dot|_r,
a smooth, strictly increasing function of gamma_dot for p > 0 (so its inverse is unique). A plug
then creeps at |gamma_dot| ~ gamma_dot_r |tau| / (mu_s p) instead of standing still; gamma_dot_r = 0
is the law itself (inverse: gamma_dot = 0 where |tau| <= mu_s p). The effect of gamma_dot_r on a
solution is of order gamma_dot_r and vanishes with it (``tests/continuum/test_mu_i.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from continuum.errors import ContinuumInputError

#: Bracketed Newton iterations of the regularised inverse (each at least halves the bracket, so 200
#: reach any double-precision root; it stops at 1e-14 relative).
INVERSE_ITERATIONS = 200


def _number(key: str, value, lo=None, hi=None, lo_open=True, unit="") -> float:
    """A finite number in (lo, hi) (``lo_open`` False: [lo, hi)); else a one-line error naming key, value, range."""
    rng = f"{'(' if lo_open else '['}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi})"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ContinuumInputError(f"{key} = {value!r}: must be a number in {rng} {unit}".rstrip()) from None
    ok = math.isfinite(v) and (lo is None or (v > lo if lo_open else v >= lo)) and (hi is None or v < hi)
    if not ok:
        raise ContinuumInputError(f"{key} = {value!r}: must be in {rng} {unit}".rstrip())
    return v


@dataclass(frozen=True)
class MuILaw:
    """mu(I) = mu_s + (mu_2 - mu_s)/(I_0/I + 1) for grains of diameter ``diameter_m`` (m) and solid
    density ``solid_density_kg_m3`` (kg/m^3). 0 <= mu_s < mu_2, I_0 > 0 (all dimensionless)."""

    mu_s: float
    mu_2: float
    I_0: float
    diameter_m: float = 0.002
    solid_density_kg_m3: float = 2500.0

    def __post_init__(self):
        _number("mu_s", self.mu_s, 0.0, None, lo_open=False)
        _number("mu_2", self.mu_2, None, None)
        if not self.mu_2 > self.mu_s:
            raise ContinuumInputError(f"mu_2 = {self.mu_2!r}: must be > mu_s = {self.mu_s!r} (the friction "
                                      "coefficient rises with I)")
        _number("I_0", self.I_0, 0.0, None)
        _number("diameter_m", self.diameter_m, 0.0, None, unit="m")
        _number("solid_density_kg_m3", self.solid_density_kg_m3, 0.0, None, unit="kg/m^3")

    # ---- the law ---------------------------------------------------------------------------------
    def mu(self, inertial_number):
        """mu(I) (dimensionless) at I >= 0 (array or scalar); mu(0) = mu_s."""
        I = np.asarray(inertial_number, dtype=float)
        return self.mu_s + (self.mu_2 - self.mu_s) * I / (self.I_0 + I)

    def dmu_dI(self, inertial_number):
        """d mu / d I = (mu_2 - mu_s) I_0 / (I_0 + I)^2."""
        I = np.asarray(inertial_number, dtype=float)
        return (self.mu_2 - self.mu_s) * self.I_0 / (self.I_0 + I) ** 2

    def inertial_number_of(self, mu):
        """The inverse of mu(I): I_0 (mu - mu_s)/(mu_2 - mu) for mu_s < mu < mu_2, 0 for mu <= mu_s
        (no deformation), inf for mu >= mu_2 (no steady shear rate)."""
        m = np.asarray(mu, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            I = self.I_0 * (m - self.mu_s) / (self.mu_2 - m)
        return np.where(m <= self.mu_s, 0.0, np.where(m >= self.mu_2, np.inf, I))

    def inertial_number(self, shear_rate_1_s, pressure_pa):
        """I = |gamma_dot| d / sqrt(p / rho_s) (p > 0, Pa; gamma_dot in 1/s)."""
        g = np.abs(np.asarray(shear_rate_1_s, dtype=float))
        return g * self.diameter_m / np.sqrt(np.asarray(pressure_pa, dtype=float) / self.solid_density_kg_m3)

    def rate_scale(self, pressure_pa):
        """sqrt(p / rho_s) / d (1/s): gamma_dot = I x this."""
        return np.sqrt(np.asarray(pressure_pa, dtype=float) / self.solid_density_kg_m3) / self.diameter_m

    # ---- the regularised stress and its inverse ------------------------------------------------
    def shear_stress(self, shear_rate_1_s, pressure_pa, regularisation_1_s: float = 0.0):
        """tau (Pa), the sign of gamma_dot: mu(I_r) p gamma_dot / |gamma_dot|_r with |gamma_dot|_r =
        sqrt(gamma_dot^2 + gamma_dot_r^2) (module doc). ``regularisation_1_s`` = 0 is the law itself,
        whose stress at gamma_dot = 0 is any value in [-mu_s p, mu_s p]; 0 is returned there."""
        g = np.asarray(shear_rate_1_s, dtype=float)
        p = np.asarray(pressure_pa, dtype=float)
        gr = np.sqrt(g * g + float(regularisation_1_s) ** 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(gr > 0, g / gr, 0.0)
        return self.mu(self.inertial_number(gr, p)) * p * ratio

    def shear_rate(self, shear_stress_pa, pressure_pa, regularisation_1_s: float = 0.0):
        """The inverse: gamma_dot (1/s) with shear_stress(gamma_dot, p, gamma_dot_r) = tau.

        Requires p > 0 and |tau| < mu_2 p (else no steady shear rate: ContinuumInputError naming
        the largest ratio). gamma_dot_r = 0: the law's own inverse, 0 in the plug |tau| <= mu_s p.
        gamma_dot_r > 0: the root of the strictly increasing regularised stress, by Newton's method
        kept inside a bracket (bisection when a step leaves it), to 1e-14 relative."""
        tau = np.asarray(shear_stress_pa, dtype=float)
        p = np.broadcast_to(np.asarray(pressure_pa, dtype=float), tau.shape)
        if np.any(~(p > 0)):
            raise ContinuumInputError(f"pressure_pa: min {float(np.min(p))!r}; the normal stress must be > 0 (Pa) "
                                      "wherever a shear rate is asked")
        ratio = np.abs(tau) / p
        if np.any(ratio >= self.mu_2):
            raise ContinuumInputError(f"|tau|/p = {float(ratio.max())!r}: must be < mu_2 = {self.mu_2!r}; at "
                                      "or above mu_2 the law has no steady shear rate (the flow accelerates)")
        scale = self.rate_scale(p)
        exact = self.inertial_number_of(ratio) * scale  # the unregularised inverse
        gr = float(regularisation_1_s)
        if gr < 0 or not math.isfinite(gr):
            raise ContinuumInputError(f"regularisation_1_s = {regularisation_1_s!r}: must be a finite number >= 0 (1/s)")
        if gr == 0.0:
            return np.sign(tau) * exact
        target = np.abs(tau)
        lo = np.zeros_like(target)
        hi = np.maximum(exact, gr) * 2.0 + gr
        for _ in range(2000):  # expand the bracket until the stress at hi reaches the target
            short = self.shear_stress(hi, p, gr) < target
            if not short.any():
                break
            hi = np.where(short, 2.0 * hi, hi)
        x = 0.5 * (lo + hi)
        for _ in range(INVERSE_ITERATIONS):
            f = self.shear_stress(x, p, gr) - target
            lo = np.where(f < 0, x, lo)
            hi = np.where(f >= 0, x, hi)
            df = self._dtau(x, p, gr)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = x - f / df
            inside = np.isfinite(step) & (step > lo) & (step < hi)
            new = np.where(inside, step, 0.5 * (lo + hi))
            done = np.abs(new - x) <= 1e-14 * np.maximum(np.abs(new), gr)
            x = new
            if done.all():
                break
        return np.sign(tau) * x

    def _dtau(self, g, p, gr):
        """d tau_r / d gamma_dot at gamma_dot = g >= 0 (Pa s)."""
        s = np.sqrt(g * g + gr * gr)
        I = self.inertial_number(s, p)
        mu = self.mu(I)
        ds_dg = np.where(s > 0, g / s, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(s > 0, g / s, 0.0)
            dratio = np.where(s > 0, gr * gr / s**3, np.inf)
        return p * (self.dmu_dI(I) * I / np.where(s > 0, s, 1.0) * ds_dg * ratio + mu * dratio)

    def to_dict(self) -> dict:
        return {"mu_s": self.mu_s, "mu_2": self.mu_2, "I_0": self.I_0, "diameter_m": self.diameter_m,
                "solid_density_kg_m3": self.solid_density_kg_m3}


@dataclass(frozen=True)
class PhiLaw:
    """phi(I) = phi_max - slope I (GDR MiDi's linear dilatancy), phi_max in (0, 1), slope >= 0."""

    phi_max: float
    slope: float

    def __post_init__(self):
        _number("phi_max", self.phi_max, 0.0, 1.0)
        _number("slope", self.slope, 0.0, None, lo_open=False)

    def phi(self, inertial_number):
        return self.phi_max - self.slope * np.asarray(inertial_number, dtype=float)
