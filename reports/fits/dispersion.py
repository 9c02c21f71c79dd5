"""The wavenumber dependence of a ring-down's decay rate: Gamma(k) = a k^p, the exponent p with its
error, and what the number is called. SI units: k in 1/m, Gamma in 1/s, a in 1/s m^p.

A viscosity makes every mode decay at Gamma = nu k^2/2 (Kelvin-Voigt, ringing) or nu k^2 ((27),
overdamped): p = 2. Any other exponent means that nu(k) = 2 Gamma/k^2 is not a constant, and the
number a ring-down gives at one k is an attenuation of that mode (scattering, dephasing, damping of
a dispersive solid), not a material viscosity that the kernel's nu could be compared with.

Fit. log Gamma = log a + p log k by generalised least squares over the fitted modes, with the
rates' errors carried to log Gamma by the delta method, sigma_log = sigma_Gamma/Gamma (valid for
relative errors well below 1; modes with a relative error above ``MAX_RELATIVE_ERROR`` are left
out, and the result says so). The modes of one run are fitted one by one on projections onto
orthogonal shapes, so their rate errors are taken as independent unless a covariance is given
(``gamma_cov``); seeds are independent. ``p_stat_stderr`` is the error propagated from the rates;
with more modes than two the scatter about the power law is tested (chi2 with M - 2 dof): where
its probability is below ``REJECT_P`` the power law itself is rejected and the verdict says so (the
error is not rescaled by sqrt(chi2/dof): that would not repair a wrong model). ``p_stderr`` is the
propagated error. With two modes the power law goes through both rates.

Verdict (``verdict``): "viscosity" where |p - 2| <= ``VERDICT_SIGMAS`` p_stderr, else "attenuation
(p = ... +- ...)"; the text also says what the kernel's nu is then compared with.

Polarisations at matched frequency (``at_matched_frequency``): a transverse and a longitudinal
mode of the same frequency omega have k_T = omega/c_T and k_L = omega/c_L (c_L ~ 2.6 c_T in the
shear-wave packings); the two power laws are evaluated there, Gamma_X(omega) = a_X (omega/c_X)^p_X,
with errors from each fit's (log a, p) covariance (the two fits independent).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.stats

from reports.errors import ReportInputError
from reports.fits.common import as_1d, student_t_one_sigma

#: |p - 2| within this many standard errors reads as a viscosity.
VERDICT_SIGMAS = 2.0
#: Modes whose rate is known to worse than this relative error are left out (the log-linear fit's
#: delta method needs small relative errors).
MAX_RELATIVE_ERROR = 0.5
#: A power law whose chi2 about the modes has a smaller probability is rejected.
REJECT_P = 0.01


@dataclass(frozen=True)
class PowerLaw:
    """Gamma = a k^p over the modes used: ``p``, ``p_stderr`` (total), ``p_stat_stderr`` (from the
    rates' errors), ``log_a`` (ln of a in 1/s m^p) and ``covariance`` of (log_a, p) (total),
    ``chi2``, ``dof``, ``k_1_m``/``gamma_1_s``/``gamma_se_1_s`` of the modes used, ``left_out`` (mode
    index -> reason), ``meaningful`` and ``reason``."""

    p: float
    p_stderr: float
    p_stat_stderr: float
    log_a: float
    covariance: np.ndarray
    chi2: float | None
    dof: int
    k_1_m: np.ndarray
    gamma_1_s: np.ndarray
    gamma_se_1_s: np.ndarray
    left_out: dict
    meaningful: bool = True
    reason: str = ""

    def rate(self, k_1_m) -> np.ndarray:
        """Gamma(k) (1/s) of the fitted law."""
        return np.exp(self.log_a + self.p * np.log(np.asarray(k_1_m, float)))

    def to_json(self) -> dict:
        def f(x):
            return None if x is None or not math.isfinite(x) else float(x)
        return {"p": f(self.p), "p_stderr": f(self.p_stderr), "p_stat_stderr": f(self.p_stat_stderr),
                "log_a": f(self.log_a), "chi2": f(self.chi2), "dof": self.dof, "k_1_m": self.k_1_m.tolist(),
                "gamma_1_s": self.gamma_1_s.tolist(), "gamma_se_1_s": self.gamma_se_1_s.tolist(),
                "left_out": {str(k): v for k, v in self.left_out.items()}, "meaningful": self.meaningful,
                "reason": self.reason, "verdict": verdict(self)}


def fit_power_law(k_1_m, gamma_1_s, gamma_se_1_s, gamma_cov=None) -> PowerLaw:
    """Gamma(k) = a k^p over the modes (module doc). ``gamma_cov`` (M, M) 1/s^2: the rates' covariance
    (default diagonal, gamma_se^2)."""
    k = as_1d("k_1_m", k_1_m)
    g = as_1d("gamma_1_s", gamma_1_s, len(k))
    se = as_1d("gamma_se_1_s", gamma_se_1_s, len(k))
    if np.any(~np.isfinite(k)) or np.any(k <= 0):
        raise ReportInputError(f"k_1_m: {k.tolist()}; wavenumbers must be finite and > 0 (1/m)")
    cov = np.diag(se**2) if gamma_cov is None else np.asarray(gamma_cov, float)
    if cov.shape != (len(k), len(k)):
        raise ReportInputError(f"gamma_cov: shape {cov.shape}, expected ({len(k)}, {len(k)})")
    left = {}
    for n in range(len(k)):
        if not (math.isfinite(g[n]) and math.isfinite(se[n]) and g[n] > 0 and se[n] > 0):
            left[n] = f"rate {g[n]!r} +- {se[n]!r} 1/s: not a positive rate with a positive error"
        elif se[n] / g[n] > MAX_RELATIVE_ERROR:
            left[n] = f"relative error {se[n] / g[n]:.2g} > {MAX_RELATIVE_ERROR:g}"
    use = np.array([n for n in range(len(k)) if n not in left], int)
    empty = np.full((2, 2), math.nan)
    if len(use) < 2 or len(np.unique(k[use])) < 2:
        return PowerLaw(math.nan, math.nan, math.nan, math.nan, empty, None, 0, k[use], g[use], se[use], left, False,
                        f"{len(use)} usable mode(s) at distinct wavenumbers: an exponent needs two")
    ku, gu = k[use], g[use]
    jac = 1.0 / gu
    cov_y = cov[np.ix_(use, use)] * np.outer(jac, jac)
    X = np.column_stack([np.ones(len(use)), np.log(ku)])
    y = np.log(gu)
    w = np.linalg.inv(cov_y)
    a = np.linalg.inv(X.T @ w @ X)
    beta = a @ X.T @ w @ y
    r = y - X @ beta
    dof = len(use) - 2
    chi2 = float(r @ w @ r) if dof > 0 else None
    return PowerLaw(float(beta[1]), float(math.sqrt(a[1, 1])), float(math.sqrt(a[1, 1])), float(beta[0]), a,
                    chi2, dof, ku, gu, se[use], left)


def rejected(fit: PowerLaw) -> bool:
    """chi2 of the rates about the power law has a probability below ``REJECT_P`` (needs 3+ modes)."""
    return bool(fit.dof and fit.chi2 is not None and scipy.stats.chi2.sf(fit.chi2, fit.dof) < REJECT_P)


def verdict(fit: PowerLaw, sigmas: float = VERDICT_SIGMAS) -> str:
    """"viscosity" or "attenuation (p = ... +- ...)", with what the kernel is compared with (module doc)."""
    if not fit.meaningful:
        return f"undetermined: {fit.reason}"
    pe = f"p = {fit.p:.3g} +- {fit.p_stderr:.2g}"
    if rejected(fit):
        return (f"no power law ({pe} fitted, but chi2/dof = {fit.chi2 / fit.dof:.3g} rejects Gamma = a k^p): "
                f"the rates are compared mode by mode with the kernel's nu k^2/2")
    if abs(fit.p - 2.0) <= sigmas * fit.p_stderr:
        return (f"viscosity ({pe}, consistent with 2 within {sigmas:g} standard errors): one nu = 2 Gamma/k^2 for "
                f"all modes, compared with the kernel's nu")
    return (f"attenuation ({pe}, {abs(fit.p - 2.0) / fit.p_stderr:.1f} standard errors from 2): nu(k) = 2 Gamma/k^2 "
            f"depends on k, so the kernel's nu k^2/2 is compared with each mode's rate Gamma(k), not with a viscosity")


def _rate_at(fit: PowerLaw, k: float) -> tuple[float, float]:
    """Gamma(k) (1/s) and its error from the (log_a, p) covariance."""
    grad = np.array([1.0, math.log(k)])
    g = math.exp(fit.log_a + fit.p * math.log(k))
    return g, g * math.sqrt(float(grad @ fit.covariance @ grad))


def at_matched_frequency(transverse: PowerLaw, c_t_m_s: float, longitudinal: PowerLaw, c_l_m_s: float,
                         omega_rad_s: float) -> dict:
    """Both polarisations' rates at one frequency omega (rad/s): k_X = omega/c_X and Gamma_X = a_X k_X^p_X
    (1/s) with errors, and their ratio Gamma_L/Gamma_T with its error (independent fits)."""
    for name, v in (("c_t_m_s", c_t_m_s), ("c_l_m_s", c_l_m_s), ("omega_rad_s", omega_rad_s)):
        if not (math.isfinite(v) and v > 0):
            raise ReportInputError(f"{name} = {v!r}: must be finite and > 0")
    if not (transverse.meaningful and longitudinal.meaningful):
        return {"meaningful": False, "reason": "a polarisation has no power law"}
    kt, kl = omega_rad_s / c_t_m_s, omega_rad_s / c_l_m_s
    gt, st = _rate_at(transverse, kt)
    gl, sl = _rate_at(longitudinal, kl)
    ratio = gl / gt
    return {"meaningful": True, "omega_rad_s": omega_rad_s, "k_transverse_1_m": kt, "k_longitudinal_1_m": kl,
            "gamma_transverse_1_s": gt, "gamma_transverse_se_1_s": st, "gamma_longitudinal_1_s": gl,
            "gamma_longitudinal_se_1_s": sl, "ratio_longitudinal_to_transverse": ratio,
            "ratio_se": ratio * math.hypot(st / gt, sl / gl),
            "extrapolated": bool(not (transverse.k_1_m.min() <= kt <= transverse.k_1_m.max()
                                      and longitudinal.k_1_m.min() <= kl <= longitudinal.k_1_m.max()))}


def combine_exponents(fits) -> dict:
    """The exponent over independent runs (seeds: each its own packing, so its own a): the
    inverse-variance mean of their p, and chi2 of the p's about it (dof = runs - 1). Each seed is a
    packing of its own, whose realisation scatter its propagated error does not hold: the error is the
    larger of the propagated one and the seeds' own scatter, s / sqrt(n) times Student's t factor
    for one standard error with n - 1 dof (few seeds estimate s poorly).
    ``fits``: PowerLaw results; the not meaningful ones are left out (counted in ``left_out``)."""
    return combine_exponent_values([(f.p, f.p_stderr, f.meaningful) for f in fits])


def combine_exponent_values(values) -> dict:
    """:func:`combine_exponents` of (p, p_stderr, meaningful) triples (e.g. read back from JSON), with
    ``reading``: the verdict's first words (viscosity, attenuation, no power law, undetermined)."""
    use = [(p, se) for p, se, ok in values if ok and p is not None and se is not None and math.isfinite(se) and se > 0]
    if not use:
        return {"meaningful": False, "p": None, "p_stderr": None, "n_runs": 0, "left_out": len(values),
                "verdict": "undetermined: no run with an exponent", "reading": "undetermined"}
    p = np.array([u[0] for u in use])
    w = 1.0 / np.array([u[1] for u in use]) ** 2
    mean = float(np.sum(w * p) / np.sum(w))
    err = float(1.0 / math.sqrt(np.sum(w)))
    dof = len(use) - 1
    chi2 = float(np.sum(w * (p - mean) ** 2)) if dof else None
    if dof:
        err = max(err, student_t_one_sigma(dof) * float(np.std(p, ddof=1)) / math.sqrt(len(use)))
    # the verdict reads p against its error only: chi2 here is the seeds' p about their mean, not the
    # modes' about a power law, and their scatter is already in the error
    pseudo = PowerLaw(mean, err, err, math.nan, np.full((2, 2), math.nan), None, 0, np.array([]), np.array([]),
                      np.array([]), {})
    text = verdict(pseudo)
    return {"meaningful": True, "p": mean, "p_stderr": err, "chi2": chi2, "dof": dof, "n_runs": len(use),
            "left_out": len(values) - len(use), "verdict": text, "reading": text.split(" (")[0]}
