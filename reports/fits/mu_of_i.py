"""mu(I) and phi(I) measured locally in steady DEM flows, and the three-parameter law fitted to them.

Per CG bin of a steady profile (a depth profile of the inclined plane, a radial profile of the
tube), from the time-averaged fields and their block errors (SI units):

    gamma_dot = du/dx                      central differences of the CG velocity (1/s)
    p         = the normal stress on the shear planes (sigma_zz on the plane, sigma_rr in the tube; Pa)
    mu        = |tau| / p                  tau the shear stress (sigma_xz, sigma_zr)
    I         = |gamma_dot| d / sqrt(p / rho_s),   phi = rho / rho_s

Errors, to first order: mu's from tau's and p's; I's from gamma_dot's and p's, gamma_dot's from the
velocity's with the bins' correlation (a difference of strongly correlated bins is far better
determined than two independent ones); mu and I share p, so they covary (cov = mu I s_p^2 / (2 p^2)).
tau's and p's errors within a bin are taken as independent.

The law ``mu(I) = mu_s + (mu_2 - mu_s)/(I_0/I + 1)`` (``continuum.rheology.MuILaw``) is fitted to the
(I, mu) pairs pooled over bins and cases (:func:`fit_mu_i`). Both coordinates are noisy: the fit
uses the effective variance s_eff^2 = s_mu^2 + mu'(I)^2 s_I^2 - 2 mu'(I) cov(mu, I) at the current
parameters (iterated). The bins of one profile are correlated as the CG kernel's overlap makes them
for white particle noise (``reports.fits.noise.kernel_bin_correlation``, a floor: grains that move
together correlate bins further), the cases are independent: the correlation is block-diagonal, and
``reports.fits.common.least_squares`` gives the weighted estimate with its sandwich covariance and
chi2 against its expectation (Satterthwaite). When chi2 rejects the law within those errors the
result says so (``verdict``); the errors are never rescaled by sqrt(chi2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from scipy import linalg

from reports.errors import ReportInputError
from reports.fits.common import (FitOptions, FitResult, as_1d, check_finite_abscissa, least_squares, linear_least_squares,
                                 not_meaningful, positive)
from reports.fits.noise import kernel_bin_correlation

#: A bin enters the fit only where its shear rate is resolved: |gamma_dot| above this many of its errors.
RATE_SIGNIFICANCE = 3.0
#: chi2 rejects a law below this p-value (under the bins' correlation).
REJECT_P = 1e-3
#: Effective-variance iterations (the weights depend on the slope mu'(I) at the current fit).
EV_ITERATIONS = 4
MU_NAMES, MU_UNITS = ("mu_s", "mu_2", "I_0"), ("", "", "")
MU_MODEL = "mu(I) = mu_s + (mu_2 - mu_s)/(I_0/I + 1)"


@dataclass(frozen=True)
class LocalMuI:
    """The local rheology of one steady profile (module doc), per bin (all arrays of the profile's
    length; NaN where undefined): ``coordinate_m`` (y above the base, or r), ``shear_rate_1_s``,
    ``pressure_pa``, ``mu``, ``inertial_number``, ``phi`` and their standard errors (``*_se``),
    ``cov_mu_I`` (their covariance), ``used`` the bins that enter a fit (selected by the caller and
    with a resolved shear rate), ``correlation`` the kernel-overlap correlation among the used bins
    (None: independent). ``label``/``scene`` name the case."""

    label: str
    scene: str
    coordinate_m: np.ndarray
    shear_rate_1_s: np.ndarray
    shear_rate_se_1_s: np.ndarray
    pressure_pa: np.ndarray
    pressure_se_pa: np.ndarray
    mu: np.ndarray
    mu_se: np.ndarray
    inertial_number: np.ndarray
    inertial_number_se: np.ndarray
    cov_mu_I: np.ndarray
    phi: np.ndarray
    phi_se: np.ndarray
    used: np.ndarray
    correlation: np.ndarray | None
    noise: str
    meaningful: bool = True
    reason: str = ""
    notes: tuple = field(default_factory=tuple)

    @property
    def n_used(self) -> int:
        return int(self.used.sum())

    def to_json(self) -> dict:
        def arr(a):
            return [float(v) if math.isfinite(v) else None for v in np.asarray(a, dtype=float)]
        return {"label": self.label, "scene": self.scene, "meaningful": self.meaningful, "reason": self.reason,
                "n_used": self.n_used, "noise": self.noise, "notes": list(self.notes),
                "coordinate_m": arr(self.coordinate_m), "used": [bool(u) for u in self.used],
                "inertial_number": arr(self.inertial_number), "inertial_number_se": arr(self.inertial_number_se),
                "mu": arr(self.mu), "mu_se": arr(self.mu_se), "phi": arr(self.phi), "phi_se": arr(self.phi_se),
                "shear_rate_1_s": arr(self.shear_rate_1_s), "pressure_pa": arr(self.pressure_pa)}


def _gradient_matrix(x: np.ndarray) -> np.ndarray:
    """G with G @ u = np.gradient(u, x) (second-order central differences, one-sided at the ends)."""
    n = len(x)
    G = np.zeros((n, n))
    eye = np.eye(n)
    for j in range(n):
        G[:, j] = np.gradient(eye[:, j], x)
    return G


def local_mu_i(coordinate_m, velocity_m_s, velocity_se_m_s, shear_stress_pa, shear_stress_se_pa, normal_stress_pa,
               normal_stress_se_pa, density_kg_m3, density_se_kg_m3, diameter_m: float, solid_density_kg_m3: float,
               select=None, *, kernel_cutoff_m: float | None = None, bin_width_m: float | None = None,
               kernel: str = "lucy", geometry: str = "cartesian", wall_radius_m: float | None = None,
               label: str = "", scene: str = "", steady: bool = True, shear_rate_1_s=None,
               shear_rate_se_1_s=None, mu_se=None, inertial_number_se=None, cov_mu_I=None,
               common_mode: float | None = None) -> LocalMuI:
    """mu, I and phi per bin of one steady profile, with their errors (module doc).

    ``coordinate_m``: uniform bin centres (m); ``velocity_m_s`` the flow component of the CG velocity
    (m/s); ``shear_stress_pa`` the shear stress and ``normal_stress_pa`` the normal stress on the shear
    planes (Pa, compression positive: the caller passes tau with the sign that makes mu = tau/p > 0 for
    the flow, e.g. -sigma_xz on the plane); ``density_kg_m3`` the bulk density; every ``*_se`` their
    block errors. ``select``: the bins the caller lets into a fit (e.g. away from the base, the surface,
    the wall); the bins with |gamma_dot| <= ``RATE_SIGNIFICANCE`` errors or p <= 0 are left out as
    well. ``kernel_cutoff_m`` and ``bin_width_m`` (m): the CG kernel and bins, for the bins'
    correlation (``geometry`` "cartesian" or "radial", ``wall_radius_m`` for radial); without them
    the bins are independent. ``steady`` False: not meaningful (the flow is not steady).
    ``shear_rate_1_s``, ``shear_rate_se_1_s``: the shear rate measured otherwise (e.g. the time mean
    of each frame's gradient with its block error, which sees the grains' collective motion: a
    fluctuation of the whole layer's speed is common to all bins and leaves the gradient alone,
    while the kernel-overlap floor would count it); the gradient of ``velocity_m_s`` otherwise.
    ``mu_se``, ``inertial_number_se``, ``cov_mu_I``: mu's and I's errors and covariance measured
    otherwise (e.g. from the frames' series linearised about the means, which sees that tau and p
    fluctuate together); the first-order propagation above otherwise. ``common_mode`` c in [0, 1):
    a correlation every pair of bins shares beyond the kernel's overlap (the layer's collective
    fluctuations, measured between bins the kernel does not connect): the bins' correlation is then
    (1 - c) R_kernel + c (a fit's errors on the profile's level do not average down over its bins).
    """
    x = as_1d("coordinate_m", coordinate_m)
    n = len(x)
    measured = (mu_se, inertial_number_se, cov_mu_I)  # before the names are reused below
    check_finite_abscissa("coordinate_m", x)
    if n < 3 or np.any(np.diff(x) <= 0):
        raise ReportInputError(f"coordinate_m: {n} bins; must be at least 3 increasing bin centres (m)")
    u, su = as_1d("velocity_m_s", velocity_m_s, n), as_1d("velocity_se_m_s", velocity_se_m_s, n)
    tau, st = as_1d("shear_stress_pa", shear_stress_pa, n), as_1d("shear_stress_se_pa", shear_stress_se_pa, n)
    p, sp = as_1d("normal_stress_pa", normal_stress_pa, n), as_1d("normal_stress_se_pa", normal_stress_se_pa, n)
    rho, srho = as_1d("density_kg_m3", density_kg_m3, n), as_1d("density_se_kg_m3", density_se_kg_m3, n)
    d = positive("diameter_m", diameter_m, "m")
    rs = positive("solid_density_kg_m3", solid_density_kg_m3, "kg/m^3")
    sel = np.ones(n, bool) if select is None else np.asarray(select, dtype=bool)
    if sel.shape != (n,):
        raise ReportInputError(f"select: shape {sel.shape}; must be ({n},) booleans")
    if (kernel_cutoff_m is None) != (bin_width_m is None):
        raise ReportInputError(f"kernel_cutoff_m = {kernel_cutoff_m!r}, bin_width_m = {bin_width_m!r}: give both (m) "
                               "for the bins' correlation, or neither")
    finite_u = np.isfinite(u) & np.isfinite(su)
    R_all, noise = _bin_correlation(x, finite_u, kernel_cutoff_m, bin_width_m, kernel, geometry, wall_radius_m)
    rate, rate_se = _velocity_gradient(x, u, su, finite_u, R_all)
    if (shear_rate_1_s is None) != (shear_rate_se_1_s is None):
        raise ReportInputError("shear_rate_1_s, shear_rate_se_1_s: give both (1/s) or neither")
    if shear_rate_1_s is not None:
        rate = as_1d("shear_rate_1_s", shear_rate_1_s, n)
        rate_se = as_1d("shear_rate_se_1_s", shear_rate_se_1_s, n)
        noise += "; shear rate and its error measured (given)"
    good_p, mu, mu_se, I, I_se, cov = _propagated_mu_i(tau, st, p, sp, rate, rate_se, d, rs)
    phi, phi_se = rho / rs, srho / rs
    given = [a is not None for a in measured]
    if any(given) and not all(given):
        raise ReportInputError("mu_se, inertial_number_se, cov_mu_I: give all three or none")
    if all(given):
        mu_se = as_1d("mu_se", measured[0], n)
        I_se = as_1d("inertial_number_se", measured[1], n)
        cov = as_1d("cov_mu_I", measured[2], n)
        noise += "; mu and I errors measured (given)"
    resolved = np.isfinite(rate) & (np.abs(rate) > RATE_SIGNIFICANCE * rate_se)
    used = sel & resolved & good_p & np.isfinite(mu) & np.isfinite(mu_se) & (mu_se > 0) & np.isfinite(I_se) & (I > 0)
    notes = (f"{int((sel & ~used).sum())} selected bins left out (shear rate within {RATE_SIGNIFICANCE:g} errors of 0, "
             "p <= 0 or missing data)",) if (sel & ~used).any() else ()
    R = R_all[np.ix_(used, used)] if R_all is not None else None
    R, noise = _with_common_mode(R, common_mode, noise)
    meaningful, reason = True, ""
    if not steady:
        meaningful, reason = False, "the flow is not steady (steady-state detector)"
    elif not used.any():
        meaningful, reason = False, "no selected bin with a resolved shear rate and p > 0"
    return LocalMuI(label, scene, x, rate, rate_se, p, sp, mu, mu_se, I, I_se, cov, phi, phi_se, used, R, noise,
                    meaningful, reason, notes)


def _bin_correlation(x, finite_u, kernel_cutoff_m, bin_width_m, kernel, geometry, wall_radius_m):
    """(the bins' correlation from the CG kernel's overlap, or None without a kernel; the noise in words)."""
    if kernel_cutoff_m is None:
        return None, "independent bins (no kernel given)"
    # among the bins that hold data (a radial grid reaches past the wall, where no particle is)
    R_all = np.eye(len(x))
    R_all[np.ix_(finite_u, finite_u)] = kernel_bin_correlation(x[finite_u], bin_width_m, kernel_cutoff_m, kernel,
                                                               geometry, wall_radius_m)
    return R_all, (f"CG kernel overlap between bins ({kernel}, cutoff {kernel_cutoff_m:.4g} m, bins {bin_width_m:.4g} m, "
                   f"{geometry}; white particle noise: a floor), cases independent")


def _velocity_gradient(x, u, su, finite_u, R_all):
    """gamma_dot = G u (1/s) and its error from G C_u G^T, C_u = D R D (NaN bins carried as zero
    weight; a rate that touches one is NaN)."""
    n = len(x)
    G = _gradient_matrix(x)
    rate = G @ np.nan_to_num(np.where(finite_u, u, np.nan))
    touches_nan = (np.abs(G) > 0) @ (~finite_u).astype(float) > 0
    D = np.diag(np.where(finite_u, su, 0.0))
    C = D @ (R_all if R_all is not None else np.eye(n)) @ D
    rate_se = np.sqrt(np.clip(np.diag(G @ C @ G.T), 0.0, None))
    return np.where(touches_nan, np.nan, rate), np.where(touches_nan, np.nan, rate_se)


def _propagated_mu_i(tau, st, p, sp, rate, rate_se, d, rs):
    """(p > 0 per bin, mu, its error, I, its error, cov(mu, I)) by first-order propagation."""
    with np.errstate(divide="ignore", invalid="ignore"):
        good_p = np.isfinite(p) & (p > 0)
        mu = np.where(good_p, tau / p, np.nan)
        mu_se = np.abs(mu) * np.hypot(st / tau, sp / p)
        mu_se = np.where(tau == 0, np.abs(st / p), mu_se)
        scale = np.sqrt(np.where(good_p, p, np.nan) / rs)
        I = np.abs(rate) * d / scale
        I_se = I * np.hypot(rate_se / rate, 0.5 * sp / p)
        cov = mu * I * 0.5 * (sp / p) ** 2
    return good_p, mu, mu_se, I, I_se, cov


def _with_common_mode(R, common_mode, noise: str):
    """(1 - c) R + c with a unit diagonal for a measured common mode c in [0, 1), and the noise in words."""
    if common_mode is None:
        return R, noise
    c = float(common_mode)
    if not (0.0 <= c < 1.0):
        raise ReportInputError(f"common_mode = {common_mode!r}: must be in [0, 1)")
    if R is None:
        return R, noise
    R = (1.0 - c) * R + c
    np.fill_diagonal(R, 1.0)
    return R, noise + f"; a common mode {c:.3g} measured between bins the kernel does not connect"


@dataclass(frozen=True)
class MuIFit:
    """The pooled fit: ``law`` a FitResult of mu_s, mu_2, I_0 (dimensionless) with covariance, chi2,
    chi2_expected and p_value under the block correlation; ``cases`` the labels that entered with
    their bin counts; ``verdict`` one sentence (the law fits within the errors, or chi2 rejects it);
    ``phi_law`` the linear phi(I) = phi_max - slope I fitted to the same bins (names phi_max, slope)."""

    law: FitResult
    phi_law: FitResult
    cases: tuple
    verdict: str
    rejected: bool | None
    #: mu_s + slope I, fitted when the three-parameter law is not determined (else None)
    linear: FitResult | None = None

    def to_json(self) -> dict:
        return {"law": self.law.to_json(), "phi_law": self.phi_law.to_json(), "cases": [list(c) for c in self.cases],
                "verdict": self.verdict, "rejected": self.rejected,
                "linear": None if self.linear is None else self.linear.to_json()}

    def law_for_prediction(self, inertial_number_max: float) -> tuple[float, float, float, str] | None:
        """(mu_s, mu_2, I_0, what it is) of the law a prediction uses: the three-parameter fit (mu_s < 0,
        allowed by the fit within 2 errors of 0, set to 0), or, when
        only its linear limit is determined, that limit as the law with I_0 = 1000 I_max (the largest
        I of the fit) and mu_2 = mu_s + slope I_0, which is the linear law to 0.1 % over the data (and
        has no finite mu_2 within reach: stated). None when neither is meaningful."""
        if self.law.meaningful:
            mu_s, mu_2, I_0 = law_from_fit(self.law)
            if mu_s < 0:  # within 2 of its errors of 0 (a fit further below is not meaningful)
                return (0.0, mu_2, I_0, f"the three-parameter fit with mu_s = {mu_s:.3g} +- "
                                        f"{self.law.error('mu_s'):.2g} set to 0, the edge of the physical range")
            return (mu_s, mu_2, I_0, "the three-parameter fit")
        if self.linear is not None and self.linear.meaningful and self.linear.value("slope") > 0:
            I0 = 1000.0 * float(inertial_number_max)
            mu_s, b = self.linear.value("mu_s"), self.linear.value("slope")
            return (mu_s, mu_s + b * I0, I0, f"the linear limit mu_s + slope I (as I_0 = {I0:.3g}, mu_2 = mu_s + slope I_0)")
        return None


def _pool(samples: Sequence[LocalMuI]):
    good = [s for s in samples if s.meaningful and s.n_used > 0]
    if not good:
        return None
    cat = lambda name: np.concatenate([getattr(s, name)[s.used] for s in good])  # noqa: E731
    blocks = [s.correlation if s.correlation is not None else np.eye(s.n_used) for s in good]
    return good, cat("inertial_number"), cat("inertial_number_se"), cat("mu"), cat("mu_se"), cat("cov_mu_I"), \
        cat("phi"), cat("phi_se"), linalg.block_diag(*blocks)


def _law(x, q):
    return q[0] + (q[1] - q[0]) / (1.0 + q[2] / x)


def _law_jac(x, q):
    f = 1.0 / (1.0 + q[2] / x)
    return np.column_stack([1.0 - f, f, -(q[1] - q[0]) * f * f / x])


def _profile_start(I: np.ndarray, m: np.ndarray, s: np.ndarray | None) -> np.ndarray:
    """A start at the minimum of chi2 profiled over I_0: for fixed I_0 the law is linear in (mu_s, mu_2),
    solved exactly by weighted least squares on a log grid of I_0 from I_min/10 to 100 I_max (variable
    projection); the grid point of least chi2 with mu_2 > mu_s >= 0 (the least chi2 overall if none)."""
    w = np.ones_like(m) if s is None else 1.0 / s
    best, best_ok = None, None
    for I0 in np.geomspace(float(I.min()) / 10.0, float(I.max()) * 100.0, 61):
        f = I / (I0 + I)
        X = np.column_stack([1.0 - f, f]) * w[:, None]
        q, *_ = np.linalg.lstsq(X, m * w, rcond=None)
        chi2 = float(np.sum((X @ q - m * w) ** 2))
        cand = (chi2, np.array([q[0], q[1], I0]))
        if best is None or chi2 < best[0]:
            best = cand
        if q[1] > q[0] >= 0 and (best_ok is None or chi2 < best_ok[0]):
            best_ok = cand
    return (best_ok or best)[1]


def _usable_pairs(inertial_number, mu, mu_se, inertial_number_se, cov_mu_I, correlation):
    """The (I, mu) pairs a law can be fitted to, with their errors, covariances and correlation
    restricted alike: I > 0 and every number finite. Returns (I, mu, mu_se, I_se, cov, R, dropped)."""
    I = as_1d("inertial_number", inertial_number)
    m = as_1d("mu", mu, len(I))
    n0 = len(I)
    s = None if mu_se is None else as_1d("mu_se", mu_se, n0)
    sI = None if inertial_number_se is None else as_1d("inertial_number_se", inertial_number_se, n0)
    cv = np.zeros(n0) if cov_mu_I is None else as_1d("cov_mu_I", cov_mu_I, n0)
    good = np.isfinite(I) & (I > 0) & np.isfinite(m)
    for a in (s, sI):
        if a is not None:
            good &= np.isfinite(a)
    good &= np.isfinite(cv)
    R = None if correlation is None else np.asarray(correlation, dtype=float)
    if R is not None and R.shape != (n0, n0):
        raise ReportInputError(f"correlation: shape {R.shape}; must be ({n0}, {n0})")
    return (I[good], m[good], None if s is None else s[good], None if sI is None else sI[good], cv[good],
            None if R is None else R[np.ix_(good, good)], int((~good).sum()))


def fit_mu_i_law(inertial_number, mu, mu_se=None, *, inertial_number_se=None, cov_mu_I=None, correlation=None,
                 noise: str = "independent", notes: Sequence[str] = ()) -> FitResult:
    """The law fitted to (I, mu) pairs (dimensionless; NaN or I <= 0 dropped and counted), four at least.

    ``mu_se``: mu's standard errors (None: unit weights, covariance scaled by the scatter);
    ``inertial_number_se`` and ``cov_mu_I``: I's errors and the (mu, I) covariance, folded into the
    weights by the effective variance (module doc; iterated); ``correlation``: the points' error
    correlation (sandwich covariance, chi2 against its expectation). Not meaningful when the curve's
    shape is not seen (a singular design, e.g. all I << I_0, or I_0 <= 0 at the optimum).
    """
    I, m, s, sI, cv, R, dropped = _usable_pairs(inertial_number, mu, mu_se, inertial_number_se, cov_mu_I, correlation)
    notes = tuple(notes) + ((f"{dropped} points with I <= 0 or NaN dropped",) if dropped else ())
    if len(I) < 4:
        return not_meaningful(MU_MODEL, MU_NAMES, MU_UNITS, len(I), f"too few points: {len(I)} (need 4)", notes)
    first = _profile_start(I, m, s)
    noise_text = noise + (", effective variance (errors in I)" if sI is not None else "")

    def physical(f):
        """mu_2 > mu_s, I_0 > 0, and mu_s not below 0 by more than 2 of its errors."""
        return (f is not None and f.meaningful and f.value("I_0") > 0 and f.value("mu_2") > f.value("mu_s")
                and f.value("mu_s") >= -2.0 * f.error("mu_s") and f.error("mu_s") < 1.0)

    def run(q):
        """The fit from q, its effective variances iterated; the last meaningful iterate is kept (an
        iteration that fails to converge leaves the one before)."""
        fit = last = None
        for _ in range(EV_ITERATIONS if sI is not None else 1):
            sigma = s
            if s is not None and sI is not None:
                slope = (q[1] - q[0]) * q[2] / (q[2] + I) ** 2  # mu'(I) at the current parameters
                sigma = np.sqrt(np.clip(s * s + (slope * sI) ** 2 - 2.0 * slope * cv, 1e-300, None))
            fit = least_squares(_law, _law_jac, I, m, q, MU_NAMES, MU_UNITS, sigma,
                                FitOptions(model_name=MU_MODEL, notes=notes, correlation=R, noise=noise_text, max_nfev=2000))
            if not physical(fit):
                break
            last = fit
            if np.allclose(fit.values, q, rtol=1e-6, atol=0.0):
                break
            q = fit.values
        return last if last is not None else fit

    fit = run(first)
    if not physical(fit):  # LM is local: start again from a grid spanning the data, keep the best
        lo, hi, med = float(m.min()), float(m.max()), float(np.median(I))
        starts = [(a, b, c) for a in (0.0, 0.5 * lo, lo - 0.02) for b in (hi + 0.05, 2.0 * hi + 0.1)
                  for c in (0.1 * med, med, 10.0 * med)]
        tried = [run(np.array(q)) for q in starts]
        good = [f for f in tried if physical(f)]
        if good:
            fit = min(good, key=lambda f: f.chi2)
            fit = replace(fit, notes=tuple(fit.notes) + (f"started from {len(starts)} points (the first start did "
                                                          "not converge to mu_2 > mu_s, I_0 > 0): the best of "
                                                          f"{len(good)} converged",))
        elif fit.meaningful:
            return not_meaningful(MU_MODEL, MU_NAMES, MU_UNITS, fit.n_points,
                                  "no start converges to mu_2 > mu_s, I_0 > 0: the data do not show the law's shape",
                                  notes)
        else:
            return not_meaningful(MU_MODEL, MU_NAMES, MU_UNITS, fit.n_points,
                                  f"the data do not determine the three parameters from any of {len(starts)} starts "
                                  f"(first start: {fit.reason})", notes)
    if fit.value("I_0") <= 0:
        return not_meaningful(MU_MODEL, MU_NAMES, MU_UNITS, fit.n_points,
                              f"I_0 = {fit.value('I_0'):.3g} <= 0: the data do not show the law's shape", notes)
    return fit


LINEAR_NAMES, LINEAR_UNITS = ("mu_s", "slope"), ("", "")
LINEAR_MODEL = "mu(I) = mu_s + slope I (the law's limit I << I_0, slope = (mu_2 - mu_s)/I_0)"


def fit_linear_mu_i(inertial_number, mu, mu_se, *, inertial_number_se=None, cov_mu_I=None, correlation=None,
                    noise: str = "independent") -> FitResult:
    """mu = mu_s + slope I, the three-parameter law's limit I_0 -> inf (what data that are not concave
    in I determine), with the same effective variance (iterated: mu'(I) = slope) and correlation."""
    I = as_1d("inertial_number", inertial_number)
    m = as_1d("mu", mu, len(I))
    s = as_1d("mu_se", mu_se, len(I))
    sI = np.zeros(len(I)) if inertial_number_se is None else as_1d("inertial_number_se", inertial_number_se, len(I))
    cv = np.zeros(len(I)) if cov_mu_I is None else as_1d("cov_mu_I", cov_mu_I, len(I))
    good = np.isfinite(I) & (I > 0) & np.isfinite(m) & np.isfinite(s) & (s > 0) & np.isfinite(sI) & np.isfinite(cv)
    if good.sum() < 3:
        return not_meaningful(LINEAR_MODEL, LINEAR_NAMES, LINEAR_UNITS, int(good.sum()), "too few points (need 3)")
    R = None if correlation is None else np.asarray(correlation, dtype=float)[np.ix_(good, good)]
    X = np.column_stack([np.ones(int(good.sum())), I[good]])
    b, fit = 0.0, None
    for _ in range(EV_ITERATIONS):
        sigma = np.sqrt(np.clip(s[good] ** 2 + (b * sI[good]) ** 2 - 2.0 * b * cv[good], 1e-300, None))
        fit = linear_least_squares(X, m[good], LINEAR_NAMES, LINEAR_UNITS, sigma=sigma, model_name=LINEAR_MODEL,
                                   correlation=R, noise=noise + ", effective variance (errors in I)")
        if not fit.meaningful or abs(fit.value("slope") - b) <= 1e-9 * max(abs(b), 1e-12):
            break
        b = fit.value("slope")
    return fit


def fit_phi_i_law(inertial_number, phi, phi_se, *, inertial_number_se=None, correlation=None,
                  noise: str = "independent") -> FitResult:
    """phi(I) = phi_max - slope I fitted to (I, phi) pairs (effective variance with I's errors, iterated)."""
    I = as_1d("inertial_number", inertial_number)
    f = as_1d("phi", phi, len(I))
    s = as_1d("phi_se", phi_se, len(I))
    sI = np.zeros(len(I)) if inertial_number_se is None else as_1d("inertial_number_se", inertial_number_se, len(I))
    names, units, model = ("phi_max", "slope"), ("", ""), "phi(I) = phi_max - slope I"
    good = np.isfinite(I) & np.isfinite(f) & np.isfinite(s) & (s > 0) & np.isfinite(sI)
    if good.sum() < 3:
        return not_meaningful(model, names, units, int(good.sum()), "too few points (need 3)")
    R = None if correlation is None else np.asarray(correlation, dtype=float)[np.ix_(good, good)]
    q = np.array([float(np.max(f[good])), 0.0])
    fit = None
    for _ in range(EV_ITERATIONS):
        sigma = np.sqrt(s[good] ** 2 + (q[1] * sI[good]) ** 2)
        fit = least_squares(lambda x, p: p[0] - p[1] * x, lambda x, p: np.column_stack([np.ones_like(x), -x]),
                            I[good], f[good], q, names, units, sigma,
                            FitOptions(model_name=model, correlation=R, noise=noise + ", effective variance (errors in I)"))
        if not fit.meaningful or np.allclose(fit.values, q, rtol=1e-8, atol=1e-12):
            break
        q = fit.values
    return fit


def verdict_of(fit: FitResult, what: str = "the mu(I) law") -> tuple[str, bool | None]:
    """One sentence on a fit's chi2 under its correlation, and whether it rejects the model."""
    if not fit.meaningful:
        return f"{what}: no fit ({fit.reason})", None
    ratio = fit.reduced_chi2
    pv = fit.p_value
    if pv is None:
        return f"{what}: chi2/expected = {ratio:.3g} (no absolute errors: no test)", None
    if pv < REJECT_P:
        return (f"{what}: chi2 = {fit.chi2:.4g} against an expected {fit.chi2_expected or fit.dof:.4g} "
                f"(p = {pv:.2g}): chi2 rejects the model within the bins' errors (those of the stated noise model, "
                "not rescaled)"), True
    return (f"{what}: chi2 = {fit.chi2:.4g} against an expected {fit.chi2_expected or fit.dof:.4g} (p = {pv:.2g}): "
            "consistent within the bins' errors"), False


def fit_mu_i(samples: Sequence[LocalMuI]) -> MuIFit:
    """mu(I) and phi(I) fitted to the used bins of several steady profiles, pooled (module doc)."""
    pooled = _pool(samples)
    cases = tuple((s.label, s.n_used) for s in samples if s.meaningful and s.n_used > 0)
    skipped = tuple(f"{s.label}: {s.reason}" for s in samples if not s.meaningful)
    if pooled is None:
        nm = not_meaningful(MU_MODEL, MU_NAMES, MU_UNITS, 0, "no case with usable bins", skipped)
        return MuIFit(nm, not_meaningful("phi(I)", ("phi_max", "slope"), ("", ""), 0, "no case"), (), nm.reason, None)
    good, I, sI, mu, smu, cov, phi, sphi, R = pooled
    noise = good[0].noise if all(s.noise == good[0].noise for s in good) else "mixed bin models"
    law = fit_mu_i_law(I, mu, smu, inertial_number_se=sI, cov_mu_I=cov, correlation=R, noise=noise,
                       notes=skipped)
    phi_fit = fit_phi_i_law(I, phi, sphi, inertial_number_se=sI, correlation=R, noise=noise)
    if law.meaningful:
        text, rejected = verdict_of(law)
        return MuIFit(law, phi_fit, cases, text, rejected)
    linear = fit_linear_mu_i(I, mu, smu, inertial_number_se=sI, cov_mu_I=cov, correlation=R, noise=noise)
    text, rejected = verdict_of(linear, "its linear limit mu_s + slope I")
    text = (f"the three-parameter law is not determined ({law.reason}); {text}" if linear.meaningful else
            f"the three-parameter law is not determined ({law.reason}); nor its linear limit ({linear.reason})")
    return MuIFit(law, phi_fit, cases, text, rejected, linear)


def law_from_fit(fit: FitResult) -> tuple[float, float, float]:
    """(mu_s, mu_2, I_0) of a meaningful fit (ReportInputError otherwise)."""
    if not fit.meaningful:
        raise ReportInputError(f"fit: not meaningful ({fit.reason}); no mu(I) law to use")
    return fit.value("mu_s"), fit.value("mu_2"), fit.value("I_0")

