"""The one least-squares core every fit uses, its result type, the delta method, and seed averaging.

Conventions (every fit in ``reports.fits``):

* A fit returns a :class:`FitResult`. Parameter names carry their SI unit (``gamma_1_s``,
  ``nu_m2_s``); ``units`` repeats the unit as text.
* ``sigma`` is the one-standard-error of each data point (e.g. the block-averaged error of a CG
  bin). With ``sigma`` given the covariance is the absolute one, (J^T W J)^-1 with W = 1/sigma^2,
  so the errors are the propagated field errors and chi2 tests whether the model fits within them.
  Without ``sigma`` the points are weighted equally and the covariance is scaled by RSS/dof (the
  scatter about the fit estimates the noise).
* Correlated point errors (``reports.fits.noise``): ``whiten`` makes the fit generalised least
  squares (the time series' AR(1) model), ``correlation`` keeps the weighted least-squares
  estimate and gives its exact (sandwich) covariance under a known bin-bin correlation (the CG
  kernel's overlap in a profile); chi2 is then compared with its expectation ``chi2_expected``
  (effective dof by Satterthwaite's moment match).
* ``stderr`` is the total error. When a fit was repeated on a second window, ``stat_stderr`` is
  the statistical error alone, ``window_spread`` the difference between the two windows' values,
  ``window_spread_expected`` its statistical error, and ``window_folded`` says where the spread
  was significant and its excess over the noise was added in quadrature (:func:`fold_window_spread`).
* A fit that cannot give a number (too few points, NaN in the data, a singular design, no
  convergence, or a flow the caller flagged as not steady) returns ``meaningful=False`` with the
  reason and NaN values; ``to_json`` writes those as null. It never returns a made-up number.
* Bad input (shapes, signs, non-finite abscissae) raises :class:`ReportInputError` naming the
  argument, its value and the allowed range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np
from scipy import optimize, stats

from reports.errors import ReportInputError

#: Relative singular-value floor of the column-scaled Jacobian below which a design is singular:
#: the parameters are then not all determined by the data.
SINGULAR_RCOND = 1e-10


@dataclass(frozen=True)
class FitResult:
    """One least-squares fit (or quantities derived from one), SI units.

    ``values``, ``stderr`` (one standard error) and ``covariance`` follow ``names``/``units``.
    ``chi2`` is sum((residual/sigma)^2) (with unit weights when no sigma was given; of the whitened
    residuals under a noise model), ``dof`` = n_points - n_parameters (- noise parameters),
    ``p_value`` the chi2 tail probability (only with absolute sigma), ``rms_residual`` the
    unweighted root-mean-square residual in the data's unit. ``chi2_expected`` and ``effective_dof``:
    the mean of chi2 and its dof under a stated correlation (None: dof). ``noise``: the noise model
    in words. ``stat_stderr``, ``window_spread``, ``window_spread_expected`` (same unit as the
    parameter) and ``window_folded`` (bool per parameter): see the module doc (None: one window).
    """

    model: str
    names: tuple
    units: tuple
    values: np.ndarray
    stderr: np.ndarray
    covariance: np.ndarray
    chi2: float
    dof: int
    n_points: int
    rms_residual: float
    p_value: float | None
    absolute_sigma: bool
    meaningful: bool
    reason: str = ""
    notes: tuple = field(default_factory=tuple)
    noise: str = "independent"
    chi2_expected: float | None = None
    effective_dof: float | None = None
    stat_stderr: np.ndarray | None = None
    window_spread: np.ndarray | None = None
    window_spread_expected: np.ndarray | None = None
    window_folded: np.ndarray | None = None

    @property
    def reduced_chi2(self) -> float:
        """chi2 over its expectation (dof, or ``chi2_expected`` under correlated errors)."""
        if self.chi2_expected is not None:
            return self.chi2 / self.chi2_expected if self.chi2_expected > 0 else math.nan
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ReportInputError(f"parameter {name!r}: not in this fit ({', '.join(self.names)})") from None

    def value(self, name: str) -> float:
        """The parameter's value (NaN when the fit is not meaningful)."""
        return float(self.values[self.index(name)])

    def error(self, name: str) -> float:
        """The parameter's standard error (NaN when the fit is not meaningful)."""
        return float(self.stderr[self.index(name)])

    def to_json(self) -> dict:
        def num(x):
            x = float(x)
            return x if (self.meaningful and math.isfinite(x)) else None
        params = {}
        for i, (n, u, v, e) in enumerate(zip(self.names, self.units, self.values, self.stderr)):
            entry = {"value": num(v), "stderr": num(e), "unit": u}
            if self.stat_stderr is not None:
                entry.update(stat_stderr=num(self.stat_stderr[i]), window_spread=num(self.window_spread[i]),
                             window_spread_expected=num(self.window_spread_expected[i]),
                             window_folded=bool(self.window_folded[i]) if self.meaningful else None)
            params[n] = entry
        return {
            "model": self.model,
            "meaningful": self.meaningful,
            "reason": self.reason,
            "parameters": params,
            "chi2": num(self.chi2), "dof": self.dof, "n_points": self.n_points,
            "reduced_chi2": num(self.reduced_chi2) if self.dof > 0 else None,
            "chi2_expected": num(self.chi2_expected) if self.chi2_expected is not None else None,
            "effective_dof": num(self.effective_dof) if self.effective_dof is not None else None,
            "p_value": num(self.p_value) if self.p_value is not None else None,
            "rms_residual": num(self.rms_residual),
            "absolute_sigma": self.absolute_sigma,
            "noise": self.noise,
            "notes": list(self.notes),
        }


def not_meaningful(model: str, names: Sequence[str], units: Sequence[str], n_points: int, reason: str,
                   notes: Sequence[str] = ()) -> FitResult:
    """A FitResult that states why no number can be given (values NaN)."""
    p = len(names)
    nan = np.full(p, math.nan)
    return FitResult(model=model, names=tuple(names), units=tuple(units), values=nan, stderr=nan.copy(),
                     covariance=np.full((p, p), math.nan), chi2=math.nan, dof=int(n_points) - p,
                     n_points=int(n_points), rms_residual=math.nan, p_value=None, absolute_sigma=False,
                     meaningful=False, reason=reason, notes=tuple(notes))


# --------------------------------------------------------------------------------------------------
# Input checks shared by every fit
# --------------------------------------------------------------------------------------------------
def as_1d(name: str, a, n: int | None = None) -> np.ndarray:
    """``a`` as a 1D float array (of length n if given), else ReportInputError naming ``name``."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 1:
        raise ReportInputError(f"{name}: shape {arr.shape}; must be one-dimensional")
    if n is not None and arr.shape[0] != n:
        raise ReportInputError(f"{name}: length {arr.shape[0]}; must match the data length {n}")
    return arr


def check_finite_abscissa(name: str, x: np.ndarray) -> None:
    """Abscissae (times, radii, heights) are the experiment's design: NaN there is bad input."""
    if not np.all(np.isfinite(x)):
        raise ReportInputError(f"{name}: contains non-finite values; must be finite")


def check_sigma(sigma, n: int) -> np.ndarray | None:
    """Point errors: None, or n positive numbers (NaN allowed: it makes the fit not meaningful)."""
    if sigma is None:
        return None
    s = as_1d("sigma", sigma, n)
    if np.any(s[np.isfinite(s)] <= 0):
        raise ReportInputError(f"sigma: min {np.nanmin(s)!r}; point errors must be > 0")
    return s


def positive(name: str, value, unit: str = "") -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ReportInputError(f"{name} = {value!r}: must be a finite number > 0" + (f" ({unit})" if unit else ""))
    return v


# --------------------------------------------------------------------------------------------------
# The least-squares core
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FitOptions:
    """How :func:`least_squares` runs a fit and labels its result: everything but the model, the data
    and the point errors.

    ``model_name`` and ``notes`` go into the result. ``steady=False`` (the caller's flag: no steady
    state, flow stopped or accelerating) returns not meaningful with ``reason_if_unsteady`` without
    fitting. ``max_nfev``: model evaluations allowed (None: 200 (p + 1)); a fit that needs more is
    reported as not converged.

    Correlated errors (one of the two): ``whiten``, a linear map applied along axis 0 to the weighted
    residuals (n,) and Jacobian (n, p) that makes them independent with unit variance (generalised
    least squares; ``n_noise_parameters`` noise parameters estimated beside the fit reduce dof), or
    ``correlation`` (n, n), the correlation matrix of the weighted errors: the estimate stays the
    weighted one and its covariance is the sandwich A J^T R J A (A = (J^T J)^-1), the scale (without
    sigma) chi2 / tr((I - H) R) and the p-value from chi2 / (E/nu) ~ chi2(nu), E = tr((I - H) R),
    nu = 2 E^2 / (2 tr(((I - H) R)^2)) (Satterthwaite). ``noise`` names the model in the result.
    """

    model_name: str = ""
    notes: tuple = ()
    steady: bool = True
    reason_if_unsteady: str = "the DEM flow is not steady (steady-state detector)"
    max_nfev: int | None = None
    whiten: Callable | None = None
    n_noise_parameters: int = 0
    correlation: np.ndarray | None = field(default=None, compare=False)
    noise: str = "independent"


class _NoFit(Exception):
    """Raised inside the core where the data give no number; the message is the reason."""


@dataclass(frozen=True)
class _Weighted:
    """The problem as the solver sees it: data ``y``, absolute point errors ``sigma`` (None: unit
    weights), the weights ``w`` = 1/sigma, the start ``p0``, the correlation ``R`` of the weighted
    errors (None: independent), the residual dof and the whitening map."""

    y: np.ndarray
    sigma: np.ndarray | None
    w: np.ndarray
    p0: np.ndarray
    R: np.ndarray | None
    dof: int
    whiten: Callable


def least_squares(model: Callable, jacobian: Callable | None, x, y, p0, names: Sequence[str],
                  units: Sequence[str], sigma=None, options: FitOptions = FitOptions()) -> FitResult:
    """Weighted (non)linear least squares of y ~ model(x, p), with the parameter covariance.

    ``model(x, p)`` returns an array like y; ``jacobian(x, p)`` (or None for finite differences)
    its (n, p) derivative. ``sigma``: per-point standard errors (absolute) or None (unit weights,
    covariance scaled by RSS/dof). ``options``: :class:`FitOptions` (noise model, labels, steadiness,
    evaluation budget). Three jobs, one function each: the weighted problem (:func:`_weighted`), the
    solve (:func:`_solve`), the covariance and statistics (:func:`_fit_result`).

    Levenberg-Marquardt (scipy.optimize.least_squares) from ``p0``, to machine tolerance, so that
    noiseless data are recovered to ~1e-10 and a linear model started at its solution stays there.
    """
    try:
        problem = _weighted(y, p0, names, units, sigma, options)
        q, r, J = _solve(model, jacobian, x, problem, options.max_nfev or 200 * (len(names) + 1))
        cov = _unscaled_covariance(J)
    except _NoFit as why:
        return not_meaningful(options.model_name, names, units, np.asarray(y).shape[0], str(why), options.notes)
    return _fit_result(model, x, problem, q, r, J, cov, names, units, options)


def _weighted(y, p0, names, units, sigma, options: FitOptions) -> _Weighted:
    """The checked data and noise model; bad input raises ReportInputError, data that give no number
    :class:`_NoFit` (in this order: the caller's flag, NaN points, too few points, no start, dof)."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 1:
        raise ReportInputError(f"y: shape {y.shape}; must be one-dimensional")
    n, p = y.shape[0], len(names)
    if len(units) != p:
        raise ReportInputError(f"units: {len(units)} entries for {p} parameters")
    s = check_sigma(sigma, n)
    if not options.steady:
        raise _NoFit(options.reason_if_unsteady)
    bad = ~np.isfinite(y) if s is None else ~(np.isfinite(y) & np.isfinite(s))
    if bad.any():
        raise _NoFit(f"{int(bad.sum())} of {n} data points are NaN (e.g. too few particles in a bin)")
    if n <= p:
        raise _NoFit(f"too few points: {n} for {p} parameters (need at least {p + 1})")
    w = np.ones(n) if s is None else 1.0 / s
    p0 = np.asarray(p0, dtype=float)
    if not np.all(np.isfinite(p0)):
        raise _NoFit("no finite starting point for the fit")
    if options.whiten is not None and options.correlation is not None:
        raise ReportInputError("whiten and correlation: give one noise model, not both")
    R = None
    if options.correlation is not None:
        R = np.asarray(options.correlation, dtype=float)
        if R.shape != (n, n) or not np.all(np.isfinite(R)) or not np.allclose(np.diag(R), 1.0):
            raise ReportInputError(f"correlation: shape {R.shape}; must be a finite ({n}, {n}) correlation "
                                   "matrix (ones on the diagonal)")
    dof = n - p - int(options.n_noise_parameters)
    if dof <= 0:
        raise _NoFit(f"too few points: {n} for {p} parameters and {options.n_noise_parameters} noise parameters")
    wh = options.whiten if options.whiten is not None else (lambda v: v)
    return _Weighted(y, s, w, p0, R, dof, wh)


def _solve(model, jacobian, x, problem: _Weighted, max_nfev: int):
    """Levenberg-Marquardt on the weighted (whitened) residuals, at most ``max_nfev`` model
    evaluations: the parameters, the residuals at them and the weighted Jacobian there;
    :class:`_NoFit` when the solver fails or does not converge."""
    y, w, wh = problem.y, problem.w, problem.whiten

    def resid(q):
        return wh(w * (model(x, q) - y))

    jac = (lambda q: wh(w[:, None] * jacobian(x, q))) if jacobian is not None else "2-point"
    try:
        sol = optimize.least_squares(resid, problem.p0, jac=jac, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                     max_nfev=max_nfev, x_scale="jac")
    except (ValueError, np.linalg.LinAlgError) as exc:  # e.g. a model that returns NaN everywhere
        raise _NoFit(f"the least-squares solver failed: {exc}") from None
    q = sol.x
    r = sol.fun
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(r))):
        raise _NoFit("the fit diverged (non-finite parameters or residuals)")
    if sol.status <= 0:
        raise _NoFit(f"the fit did not converge: {sol.message}")
    J = wh(w[:, None] * jacobian(x, q)) if jacobian is not None else sol.jac
    return q, r, J


def _unscaled_covariance(J: np.ndarray) -> np.ndarray:
    """(J^T J)^-1 from the SVD of the column-scaled Jacobian; :class:`_NoFit` for a singular design.
    Column scaling makes the singular-value test independent of the parameters' units."""
    norms = np.linalg.norm(J, axis=0)
    if np.any(norms == 0) or not np.all(np.isfinite(norms)):
        raise _NoFit("singular design: a parameter does not affect the model at the solution")
    u_, sv, vt = np.linalg.svd(J / norms, full_matrices=False)
    if sv[-1] < SINGULAR_RCOND * sv[0]:
        raise _NoFit(f"singular design: condition number {sv[0] / sv[-1]:.3g} of the scaled Jacobian "
                     f"exceeds {1 / SINGULAR_RCOND:.0e}; the parameters are not all determined by the data")
    vs = vt.T / sv
    return (vs @ vs.T) / np.outer(norms, norms)


def _fit_result(model, x, problem: _Weighted, q, r, J, cov, names, units, options: FitOptions) -> FitResult:
    """The statistics of a solved fit: chi2, its p-value (absolute sigma only), the covariance under
    the noise model (scaled by the scatter without sigma) and the unweighted rms residual."""
    s, R, dof = problem.sigma, problem.R, problem.dof
    chi2 = float(r @ r)
    expected = nu = None
    if R is not None:
        cov, expected, nu = _sandwich(J, cov, R)
        scale = chi2 / expected
        p_value = None if s is None else float(stats.chi2.sf(chi2 * nu / expected, nu))
    else:
        scale = chi2 / dof
        p_value = None if s is None else float(stats.chi2.sf(chi2, dof))
    if s is None:
        cov = cov * scale
    raw = model(x, q) - problem.y
    return FitResult(model=options.model_name, names=tuple(names), units=tuple(units), values=q,
                     stderr=np.sqrt(np.diag(cov)), covariance=cov, chi2=chi2, dof=dof, n_points=len(problem.y),
                     rms_residual=float(np.sqrt(np.mean(raw * raw))), p_value=p_value,
                     absolute_sigma=s is not None, meaningful=True, notes=tuple(options.notes), noise=options.noise,
                     chi2_expected=expected, effective_dof=nu)


def _sandwich(J: np.ndarray, A: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Covariance A J^T R J A of a weighted least-squares estimate whose weighted errors have the
    correlation R, with the mean E and Satterthwaite dof of its chi2 = |r|^2 (module doc)."""
    cov = A @ (J.T @ R @ J) @ A
    M = R - J @ (A @ (J.T @ R))  # (I - H) R, H = J A J^T the hat matrix
    expected = float(np.trace(M))
    nu = expected**2 / float(np.sum(M * M.T))
    return cov, expected, nu


def linear_least_squares(design, y, names: Sequence[str], units: Sequence[str], sigma=None,
                         model_name: str = "", steady: bool = True, notes: Sequence[str] = (),
                         reason_if_unsteady: str = "the DEM flow is not steady (steady-state detector)", *,
                         correlation=None, noise: str = "independent") -> FitResult:
    """y ~ design @ p: the same core, started at the weighted normal-equation solution
    (``correlation``, ``noise``: as in :func:`least_squares`)."""
    X = np.asarray(design, dtype=float)
    y = np.asarray(y, dtype=float)
    if X.ndim != 2 or X.shape[0] != y.shape[0]:
        raise ReportInputError(f"design: shape {X.shape}; must be (n, p) with n = len(y) = {y.shape[0]}")
    sigma = check_sigma(sigma, y.shape[0])
    p0 = np.zeros(X.shape[1])
    good = np.isfinite(y) & np.all(np.isfinite(X), axis=1)
    if sigma is not None:
        good &= np.isfinite(sigma)
    if good.sum() >= X.shape[1]:
        w = 1.0 if sigma is None else 1.0 / sigma[good]
        w = np.broadcast_to(w, (int(good.sum()),))
        p0 = np.linalg.lstsq(X[good] * w[:, None], y[good] * w, rcond=None)[0]
    options = FitOptions(model_name=model_name, notes=tuple(notes), steady=steady, reason_if_unsteady=reason_if_unsteady,
                         correlation=correlation, noise=noise)
    return least_squares(lambda _x, q: X @ q, lambda _x, q: X, None, y, p0, names, units, sigma, options)


def derive(fit: FitResult, func: Callable, jac: Callable, names: Sequence[str], units: Sequence[str],
           model: str | None = None, notes: Sequence[str] = ()) -> FitResult:
    """Quantities g(p) derived from a fit, covariance by the delta method J C J^T.

    ``func(p)`` returns the derived values, ``jac(p)`` their (m, p) Jacobian. chi2, dof and the
    meaningful flag are those of the underlying fit.
    """
    name = model or fit.model
    if not fit.meaningful:
        return not_meaningful(name, names, units, fit.n_points, fit.reason, tuple(fit.notes) + tuple(notes))
    p = np.asarray(fit.values, dtype=float)
    vals = np.asarray(func(p), dtype=float)
    J = np.atleast_2d(np.asarray(jac(p), dtype=float))
    if not (np.all(np.isfinite(vals)) and np.all(np.isfinite(J))):
        return not_meaningful(name, names, units, fit.n_points, "a derived quantity is not finite",
                              tuple(fit.notes) + tuple(notes))
    cov = J @ fit.covariance @ J.T
    return FitResult(model=name, names=tuple(names), units=tuple(units), values=vals,
                     stderr=np.sqrt(np.clip(np.diag(cov), 0.0, None)), covariance=cov, chi2=fit.chi2,
                     dof=fit.dof, n_points=fit.n_points, rms_residual=fit.rms_residual, p_value=fit.p_value,
                     absolute_sigma=fit.absolute_sigma, meaningful=True,
                     notes=tuple(fit.notes) + tuple(notes), noise=fit.noise, chi2_expected=fit.chi2_expected,
                     effective_dof=fit.effective_dof)


#: A window spread counts (is folded into the error) beyond this many of its statistical errors.
WINDOW_SIGNIFICANCE = 2.0


def fold_window_spread(main: FitResult, other: FitResult, label: str) -> FitResult:
    """``main`` (the fit on the chosen window) with the sensitivity to a second window folded in.

    ``other`` is the same fit on a window nested in the main one (a later start, the same data
    after it). Per parameter: the spread D = other - main; its statistical error, for nested
    windows of an efficient estimator, s_D = sqrt(se_other^2 - se_main^2) (the two estimates share
    the main window's later data; Hausman's variance of the difference); the excess
    sqrt(D^2 - s_D^2), the part of the spread the noise does not explain. The spread counts when it
    is significant, |D| > ``WINDOW_SIGNIFICANCE`` s_D: then the excess is added to the statistical
    error in quadrature, total = sqrt(se_main^2 + excess^2) (``window_folded``); else total =
    se_main. (Folding whenever |D| > se_main would inflate the error of a fit with no window
    effect at all: s_D is often larger than se_main, the check window holding less information.)
    The total is ``stderr`` (and the covariance's diagonal); ``stat_stderr`` keeps se_main.
    ``other`` not meaningful: main unchanged but for a note (no window check).
    """
    if not main.meaningful:
        return main
    if not other.meaningful or other.names != main.names:
        why = other.reason if not other.meaningful else "a different model"
        return replace(main, notes=tuple(main.notes) + (f"window check ({label}) not available: {why}",))
    se = np.asarray(main.stderr, dtype=float)
    spread = np.asarray(other.values, dtype=float) - np.asarray(main.values, dtype=float)
    expected = np.sqrt(np.clip(np.asarray(other.stderr, dtype=float) ** 2 - se**2, 0.0, None))
    excess = np.sqrt(np.clip(spread**2 - expected**2, 0.0, None))
    folded = np.abs(spread) > WINDOW_SIGNIFICANCE * expected
    total = np.where(folded, np.hypot(se, excess), se)
    cov = np.array(main.covariance, dtype=float, copy=True)
    cov[np.diag_indices_from(cov)] += total**2 - se**2
    note = (f"window check ({label}): " + ", ".join(
        f"{n} {'folded in' if f else 'within noise'} (spread {d:.3g}, noise {e:.3g})"
        for n, f, d, e in zip(main.names, folded, spread, expected)),)
    return replace(main, stderr=total, covariance=cov, stat_stderr=se, window_spread=spread,
                   window_spread_expected=expected, window_folded=folded, notes=tuple(main.notes) + note)


def significance(fit: FitResult, name: str) -> float:
    """|value| / stderr of a parameter (0 if the fit is not meaningful)."""
    if not fit.meaningful:
        return 0.0
    v, e = fit.value(name), fit.error(name)
    return abs(v) / e if e > 0 else math.inf


# --------------------------------------------------------------------------------------------------
# Several seeds of one case
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SeedCombination:
    """One quantity (or several) over the seeds of a case, SI units as in ``units``.

    ``mean``: plain mean over the meaningful seeds (replicas of equal quality); ``se_seeds``: the
    standard error of that mean from the scatter over seeds, std(ddof=1)/sqrt(n) (NaN for n < 2);
    ``se_propagated``: the per-fit errors propagated to the mean, sqrt(sum se_i^2)/n. ``stderr``
    is the larger of ``t_factor`` x se_seeds and se_propagated (the scatter can reveal what per-fit
    errors miss, e.g. correlated noise or each seed's own packing; with one seed only the propagated
    error exists). ``t_factor``: Student's t for one standard error (68.3 %) with n - 1 dof, 1.84
    for 2 seeds, 1.32 for 3, 1.14 for 5: n seeds estimate their scatter poorly. ``scatter_ratio`` =
    se_seeds / se_propagated: near 1 when the per-fit errors are honest.
    """

    names: tuple
    units: tuple
    mean: np.ndarray
    se_seeds: np.ndarray
    se_propagated: np.ndarray
    stderr: np.ndarray
    scatter_ratio: np.ndarray
    n_seeds: int
    n_meaningful: int
    meaningful: bool
    reason: str = ""
    excluded: tuple = field(default_factory=tuple)
    t_factor: float = math.nan

    def to_json(self) -> dict:
        def num(x):
            x = float(x)
            return x if (self.meaningful and math.isfinite(x)) else None
        return {"meaningful": self.meaningful, "reason": self.reason, "n_seeds": self.n_seeds,
                "n_meaningful": self.n_meaningful, "excluded": list(self.excluded),
                "t_factor": self.t_factor if math.isfinite(self.t_factor) else None,
                "parameters": {n: {"mean": num(m), "stderr": num(s), "se_seeds": num(a), "se_propagated": num(b),
                                   "scatter_ratio": num(c), "unit": u}
                               for n, u, m, s, a, b, c in zip(self.names, self.units, self.mean, self.stderr,
                                                              self.se_seeds, self.se_propagated,
                                                              self.scatter_ratio)}}


def combine_seeds(fits: Sequence[FitResult], names: Sequence[str] | None = None,
                  seeds: Sequence | None = None) -> SeedCombination:
    """Mean of the named parameters over the meaningful fits, with both error estimates.

    Seeds whose fit is not meaningful are excluded and listed with their reason ("seed S: why",
    S from ``seeds``, the fits' random seeds; their position in ``fits`` when not given); if none is
    meaningful the combination is not meaningful.
    """
    fits = list(fits)
    if not fits:
        raise ReportInputError("fits: empty; need at least one seed's fit")
    names = tuple(names) if names is not None else fits[0].names
    for f in fits:
        missing = [n for n in names if n not in f.names]
        if missing:
            raise ReportInputError(f"fits: a seed's fit lacks {missing} (has {list(f.names)})")
    units = tuple(fits[0].units[fits[0].index(n)] for n in names)
    good = [f for f in fits if f.meaningful]
    seeds = list(seeds) if seeds is not None else list(range(len(fits)))
    excluded = tuple(f"seed {s}: {f.reason}" for s, f in zip(seeds, fits) if not f.meaningful)
    m = len(names)
    nan = np.full(m, math.nan)
    if not good:
        return SeedCombination(names, units, nan, nan, nan, nan, nan, len(fits), 0, False,
                               "no seed gave a meaningful fit", excluded)
    v = np.array([[f.value(n) for n in names] for f in good])
    e = np.array([[f.error(n) for n in names] for f in good])
    k = len(good)
    mean = v.mean(axis=0)
    se_prop = np.sqrt(np.sum(e * e, axis=0)) / k
    se_seeds = v.std(axis=0, ddof=1) / math.sqrt(k) if k >= 2 else nan.copy()
    t_factor = student_t_one_sigma(k - 1) if k >= 2 else math.nan
    stderr = np.fmax(t_factor * se_seeds, se_prop) if k >= 2 else se_prop
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = se_seeds / se_prop
    return SeedCombination(names, units, mean, se_seeds, se_prop, stderr, ratio, len(fits), k, True, "", excluded,
                           t_factor)


def student_t_one_sigma(dof: int) -> float:
    """Student's t quantile that covers what one standard error covers for a normal (68.27 %), dof >= 1."""
    return float(stats.t.ppf(stats.norm.cdf(1.0), dof))


# --------------------------------------------------------------------------------------------------
# A DEM number against a reference (the kernel's nu, a continuum prediction)
# --------------------------------------------------------------------------------------------------
#: A DEM value agrees with a reference when they differ by at most this many combined standard errors.
AGREE_SIGMA = 3.0


@dataclass(frozen=True)
class Agreement:
    """value +- stderr against reference +- reference_stderr (same unit): ``ratio`` value/reference
    with ``ratio_se`` (first order), ``n_sigma`` = (value - reference)/combined error, ``agrees`` =
    |n_sigma| <= AGREE_SIGMA, and one ``sentence`` for the page. Not meaningful (NaN, ``agrees``
    None) when the value is not a number or the reference is zero."""

    label: str
    unit: str
    value: float
    stderr: float
    reference: float
    reference_stderr: float
    ratio: float
    ratio_se: float
    n_sigma: float
    agrees: bool | None
    meaningful: bool
    sentence: str


def compare_to_reference(value: float, stderr: float, reference: float, reference_stderr: float = 0.0,
                         label: str = "", unit: str = "", reason: str = "") -> Agreement:
    """Compare a DEM estimate with a reference value (e.g. nu_m2_s against the kernel's nu)."""
    v, e, r, er = (float(a) if a is not None else math.nan for a in (value, stderr, reference, reference_stderr))
    if (math.isfinite(e) and e < 0) or (math.isfinite(er) and er < 0):
        raise ReportInputError(f"stderr = {stderr!r}, reference_stderr = {reference_stderr!r}: must be >= 0")
    if not (math.isfinite(v) and math.isfinite(e) and math.isfinite(r) and r != 0):
        why = reason or ("the DEM value is not a number" if not math.isfinite(v) else "no usable reference")
        return Agreement(label, unit, v, e, r, er, math.nan, math.nan, math.nan, None, False,
                         f"{label}: no comparison ({why}).")
    ratio = v / r
    ratio_se = abs(ratio) * math.hypot(e / v if v else 0.0, er / r)
    comb = math.hypot(e, er)
    n_sig = (v - r) / comb if comb > 0 else (0.0 if v == r else math.copysign(math.inf, v - r))
    agrees = abs(n_sig) <= AGREE_SIGMA
    verdict = "consistent" if agrees else ("higher" if v > r else "lower") + f" beyond {AGREE_SIGMA:g} sigma"
    sentence = (f"{label}: {v:.4g} +- {e:.2g} {unit} is {ratio:.3g} +- {ratio_se:.2g} times the reference "
                f"{r:.4g} {unit} ({n_sig:+.2g} sigma): {verdict}.")
    return Agreement(label, unit, v, e, r, er, ratio, ratio_se, n_sig, agrees, True, sentence)
