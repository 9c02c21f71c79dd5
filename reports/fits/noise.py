"""Noise models of the fitted data: AR(1) in time, and the bin-bin correlation a CG kernel induces in space.

Time series (a mode amplitude sampled every dt). The residuals of a coarse-grained amplitude are
correlated over many samples; they are modelled as a stationary AR(1) process in the sample index,
e_t = phi e_{t-1} + innovation, whose correlation is phi^|i - j|. Its exact whitening (Prais-Winsten)

    u_0 = e_0,   u_t = (e_t - phi e_{t-1}) / sqrt(1 - phi^2)

turns e into independent unit-variance-scaled innovations, so a least-squares fit of the whitened
residuals is generalised least squares (GLS) with the AR(1) covariance, at O(n) cost.

Profiles (a CG field in bins of width h along one coordinate). A CG value is the cell average
of the kernel-smoothed particle sum, F_j = sum_i xi_i psi_j(s_i), psi_j(s) the fraction of the
kernel of a particle at s that falls in cell j (the difference of the kernel's antiderivative W at
the cell's edges). For particle noise xi_i independent between particles (white) and particles
spread uniformly with a density n(s) per unit of the coordinate,

    Cov(F_j, F_l) ∝ Int psi_j(s) psi_l(s) n(s) ds,

which is the bin-bin covariance this module evaluates (normalised to a correlation matrix; the
per-bin variances come from the data's own errors). Cartesian profiles: n uniform, psi_j(s) =
W(e_{j+1} - s) - W(e_j - s). Radial profiles about a cylinder axis: the CG adds the mirror image at
-s (psi_j gains W(e_{j+1} + s) - W(e_j + s)), n(s) ∝ s (uniform in the cross-section) up to the
wall radius, and a field value is divided by its shell volume (a constant factor per bin, which
the normalisation removes). Bins one support (2c + h) apart do not overlap and are uncorrelated;
with the default h = c/4 neighbouring bins are correlated at ~0.99. Correlations between the
particles themselves (collective motion) add to this: the matrix is the floor the kernel alone
imposes, stated as such wherever it is used.
"""
from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from coarse.kernels import Kernel
from reports.errors import ReportInputError
from reports.fits.common import FitOptions, as_1d, least_squares, positive

#: phi is kept inside (-PHI_MAX, PHI_MAX): at |phi| -> 1 the process is not stationary.
PHI_MAX = 0.995
#: Gauss-Legendre points per sub-interval and sub-intervals per bin width in the overlap integrals:
#: the integrands are piecewise polynomials (degree <= 10 for Lucy), so this is exact to ~1e-12.
_GL_POINTS = 8
_SUBINTERVALS_PER_BIN = 8


# --------------------------------------------------------------------------------------------------
# AR(1) in time
# --------------------------------------------------------------------------------------------------
def ar1_whiten(v: np.ndarray, phi: float) -> np.ndarray:
    """Prais-Winsten whitening of residuals ``v`` (n,) or Jacobian columns (n, p) along axis 0 for an
    AR(1) correlation phi^|i-j| (unit marginal variance in, unit innovation variance out)."""
    v = np.asarray(v, dtype=float)
    out = np.empty_like(v)
    out[0] = v[0]
    out[1:] = (v[1:] - phi * v[:-1]) / math.sqrt(1.0 - phi * phi)
    return out


def ar1_coefficient(residuals: np.ndarray) -> float:
    """phi of an AR(1) fitted to residuals: conditional least squares, sum e_t e_{t-1} / sum e_{t-1}^2,
    with Kendall's first-order bias correction + (1 + 3 phi)/n (the estimate is biased low by that
    much, 0.5 % at phi = 0.9 and n = 800, which understates the error of a strongly correlated
    series), clipped to (-PHI_MAX, PHI_MAX)."""
    e = np.asarray(residuals, dtype=float)
    n = len(e)
    den = float(e[:-1] @ e[:-1])
    if n < 3 or den <= 0:
        return 0.0
    phi = float((e[1:] @ e[:-1]) / den)
    return float(np.clip(phi + (1.0 + 3.0 * phi) / n, -PHI_MAX, PHI_MAX))


def lag1_autocorrelation(e: np.ndarray) -> float:
    """Sample lag-1 autocorrelation of ``e`` (about its mean); 0 for fewer than 3 values."""
    e = np.asarray(e, dtype=float)
    if len(e) < 3:
        return 0.0
    e = e - e.mean()
    den = float(e @ e)
    return float((e[1:] @ e[:-1]) / den) if den > 0 else 0.0


# --------------------------------------------------------------------------------------------------
# Kernel overlap in space
# --------------------------------------------------------------------------------------------------
def _cell_edges(centres_m: np.ndarray, bin_width_m: float) -> tuple[np.ndarray, np.ndarray]:
    return centres_m - 0.5 * bin_width_m, centres_m + 0.5 * bin_width_m


def _quadrature(lo: float, hi: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    n = max(1, int(math.ceil((hi - lo) / step)))
    x, w = np.polynomial.legendre.leggauss(_GL_POINTS)
    edges = np.linspace(lo, hi, n + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    return (mid[:, None] + half[:, None] * x).ravel(), (half[:, None] * w).ravel()


def kernel_bin_correlation(centres_m, bin_width_m: float, kernel_cutoff_m: float, kernel: str = "lucy",
                           geometry: str = "cartesian", wall_radius_m: float | None = None) -> np.ndarray:
    """Correlation matrix (n, n) between CG bins of white particle noise (module doc).

    ``centres_m``: the bin centres (m) of the bins that are fitted (any subset of a uniform grid);
    ``bin_width_m`` h (m); ``kernel_cutoff_m`` the kernel's cutoff c (m; for ``gauss`` the standard
    deviation, as in ``coarse.kernels.Kernel``); ``geometry``: ``"cartesian"`` (a profile along an
    axis) or ``"radial"`` (about a cylinder axis; particles up to ``wall_radius_m``, default the outer
    edge of the last bin plus c). A pure function of its arguments: repeated calls are cached.
    """
    x = as_1d("centres_m", centres_m)
    h = positive("bin_width_m", bin_width_m, "m")
    c = positive("kernel_cutoff_m", kernel_cutoff_m, "m")
    if geometry not in ("cartesian", "radial"):
        raise ReportInputError(f"geometry = {geometry!r}: must be cartesian or radial")
    if len(x) == 0 or not np.all(np.isfinite(x)):
        raise ReportInputError("centres_m: must be a non-empty array of finite bin centres (m)")
    if geometry == "radial":
        if np.any(x - 0.5 * h < -1e-9 * h):
            raise ReportInputError(f"centres_m: min {x.min()!r}; radial bins must lie at r >= h/2 = {h / 2!r} m")
        wall = None if wall_radius_m is None else positive("wall_radius_m", wall_radius_m, "m")
        return _radial_correlation(tuple(x.tolist()), h, c, kernel, wall).copy()
    return _cartesian_correlation(tuple(x.tolist()), h, c, kernel).copy()


@functools.lru_cache(maxsize=32)
def _cartesian_correlation(x: tuple, h: float, c: float, kernel: str) -> np.ndarray:
    """Stationary along the axis: Cov depends on the centres' distance D only, Int psi_0(s) psi_0(s - D) ds."""
    x = np.asarray(x)
    k = Kernel(kernel, c)
    reach = k.cutoff + 0.5 * h
    dist = np.abs(x[:, None] - x[None, :])
    # Distances as integers of 1e-6 h: a uniform grid's bins give a few distinct ones, evaluated once each.
    key = np.round(dist / h * 1e6).astype(np.int64)
    uniq, inv = np.unique(key, return_inverse=True)
    lags = uniq * h * 1e-6
    s, w = _quadrature(-reach, reach, h / _SUBINTERVALS_PER_BIN)

    def psi(shift):  # the cell-averaged kernel mass of bin [shift - h/2, shift + h/2] from a particle at s
        return k.cdf(shift + 0.5 * h - s) - k.cdf(shift - 0.5 * h - s)

    p0 = psi(0.0)
    near = lags < 2 * reach
    cov = np.zeros(len(lags))
    cov[near] = np.einsum("ls,s->l", np.array([psi(d) for d in lags[near]]).reshape(-1, len(s)), p0 * w)
    return (cov / cov[0])[inv].reshape(dist.shape)  # lags[0] = 0: the diagonal, the variance


@functools.lru_cache(maxsize=32)
def _radial_correlation(x: tuple, h: float, c: float, kernel: str, wall: float | None) -> np.ndarray:
    x = np.asarray(x)
    k = Kernel(kernel, c)
    lo_e, hi_e = _cell_edges(x, h)
    r_wall = float(hi_e.max()) + k.cutoff if wall is None else wall
    s, w = _quadrature(0.0, r_wall, h / _SUBINTERVALS_PER_BIN)
    # The kernel's mass in the cell from a particle at s, plus its mirror image at -s.
    psi = (k.cdf(hi_e[:, None] - s[None, :]) - k.cdf(lo_e[:, None] - s[None, :])
           + k.cdf(hi_e[:, None] + s[None, :]) - k.cdf(lo_e[:, None] + s[None, :]))
    return _normalised(np.einsum("is,js,s->ij", psi, psi, w * s))


def _normalised(cov: np.ndarray) -> np.ndarray:
    d = np.sqrt(np.diag(cov))
    if np.any(d <= 0):
        raise ReportInputError("centres_m: a bin receives no kernel mass from any particle position; "
                               "check the bin centres, bin_width_m and wall_radius_m")
    r = cov / np.outer(d, d)
    np.fill_diagonal(r, 1.0)
    return r


# --------------------------------------------------------------------------------------------------
# Fitting with AR(1) errors
# --------------------------------------------------------------------------------------------------
#: Iterations of the (phi, parameters) alternation at most, and its tolerance on phi (phi's own
#: standard error is sqrt((1 - phi^2)/n), 0.025 at phi = 0.9 and n = 300).
AR1_ITERATIONS = 8
AR1_TOLERANCE = 1e-3
#: The innovations of an adequate AR(1) model are white: a lag-1 autocorrelation above this many
#: standard errors (1/sqrt(n)) says more correlation is left, and the covariance is then the exact one
#: of the same estimate under an AR(p) model of the residuals (:func:`ar_yule_walker`,
#: :func:`ar_sandwich`). (A factor 2 tau_int of the innovations, the spectrum at zero frequency,
#: was off by 0.46-2.6x against the scatter for AR(2) residuals: an AR(1)-whitened series has a
#: notch at zero frequency, its tau_int stops at the first negative correlation, and an oscillating
#: mode's rate is set by the spectrum near its frequency.)
INNOVATION_LAG1_SIGMAS = 3.0
#: Largest order of the residuals' AR(p) model (chosen by Akaike's criterion).
AR_MAX_ORDER = 10


def ar_yule_walker(e: np.ndarray, max_order: int = AR_MAX_ORDER) -> np.ndarray:
    """Coefficients a_1..a_p of an AR(p), e_t = sum a_k e_{t-k} + innovation, fitted to ``e`` by
    Yule-Walker (Levinson-Durbin on the sample autocovariance), the order p <= ``max_order`` that
    minimises Akaike's n ln(sigma_p^2) + 2 p (p = 0: white, no coefficient)."""
    e = np.asarray(e, dtype=float) - np.mean(e)
    n = len(e)
    order = min(int(max_order), n - 2)
    r = np.array([e[:n - k] @ e[k:] / n for k in range(order + 1)])
    if order < 1 or not r[0] > 0:
        return np.zeros(0)
    a, err = np.zeros(0), r[0]
    best, best_aic = a, n * math.log(err)
    for k in range(1, order + 1):
        lam = (r[k] - a @ r[k - 1:0:-1]) / err
        a = np.concatenate([a - lam * a[::-1], [lam]])
        err *= 1.0 - lam * lam
        if not err > 0:
            break
        aic = n * math.log(err) + 2 * k
        if aic < best_aic:
            best, best_aic = a.copy(), aic
    return best


def ar_correlation(a: np.ndarray, n: int) -> np.ndarray:
    """rho(0), ..., rho(n-1) of the stationary AR process with coefficients ``a``, from its spectrum
    1/|1 - sum_k a_k e^{-i w k}|^2 on a grid of at least 8 n frequencies."""
    size = 1 << int(math.ceil(math.log2(max(8 * n, 16, 2 * len(a) + 2))))
    denom = np.abs(np.fft.rfft(np.concatenate([[1.0], -np.asarray(a, dtype=float)]), size)) ** 2
    gamma = np.fft.irfft(1.0 / denom, size)[:n]
    return gamma / gamma[0]


def _ar1_whiten_transpose(v: np.ndarray, phi: float) -> np.ndarray:
    """W^T v for the Prais-Winsten matrix W of :func:`ar1_whiten` (along axis 0)."""
    v = np.asarray(v, dtype=float)
    s = math.sqrt(1.0 - phi * phi)
    out = v / s
    out[0] = v[0]
    out[:-1] -= phi / s * v[1:]
    return out


def ar_sandwich(jacobian_w: np.ndarray, phi: float, rho: np.ndarray) -> np.ndarray:
    """A J^T W R W^T J A, A = (J^T J)^-1, for the AR(1)-whitened (weighted) Jacobian J = W J_0 of
    a GLS fit whose residuals have the (Toeplitz) correlation ``rho``: the covariance of its
    estimate in units of the residuals' marginal variance. The Toeplitz form by FFT."""
    J = np.asarray(jacobian_w, dtype=float)
    n = J.shape[0]
    V = _ar1_whiten_transpose(J, phi)
    F = np.fft.rfft(V, 2 * n, axis=0)
    cross = np.fft.irfft(F[:, :, None].conj() * F[:, None, :], 2 * n, axis=0)[:n]  # sum_t V_t V_{t+k}^T
    middle = rho[0] * cross[0] + np.einsum("k,kab->ab", rho[1:n], cross[1:] + np.swapaxes(cross[1:], 1, 2))
    A = np.linalg.inv(J.T @ J)
    return A @ middle @ A


#: The options of an AR(1) fit unless the caller gives its own (the noise model is the fit's own).
AR1_OPTIONS = FitOptions(reason_if_unsteady="the data are not usable (not steady)")


def least_squares_ar1(model, jacobian, x, y, p0, names, units, sigma=None, options: FitOptions = AR1_OPTIONS):
    """``common.least_squares`` of a time series whose errors are AR(1) in the sample index
    (``options``: :class:`~reports.fits.common.FitOptions` without a noise model, which this sets).

    Iterated Prais-Winsten GLS: phi from the (weighted) residuals at ``p0`` (:func:`ar1_coefficient`;
    ``p0`` should be a fit with independent errors, e.g. over a longer record), a GLS fit with that
    phi started at the previous parameters, phi again from the new residuals, until phi changes by
    less than ``AR1_TOLERANCE`` (at most ``AR1_ITERATIONS``). phi counts as a fitted parameter in
    dof. The innovations are then checked for left-over correlation (``INNOVATION_LAG1_SIGMAS``)
    and, if they are, the covariance is that of the same estimate under an AR(p) model of the residuals.
    """
    w = 1.0 if sigma is None else 1.0 / np.asarray(sigma, dtype=float)
    y = np.asarray(y, dtype=float)
    q = np.asarray(p0, dtype=float)
    fit, phi_prev = None, math.inf
    with np.errstate(all="ignore"):
        finite = np.all(np.isfinite(w * (y - model(x, q))))
    if not finite:  # no residuals at p0 (NaN data or start): the core states why
        return least_squares(model, jacobian, x, y, q, names, units, sigma, options)
    for _ in range(AR1_ITERATIONS):
        phi = ar1_coefficient(w * (y - model(x, q)))
        if abs(phi - phi_prev) < AR1_TOLERANCE:
            break
        gls = replace(options, whiten=lambda v, f=phi: ar1_whiten(v, f), n_noise_parameters=1,
                      noise=f"AR(1) in the sample index, phi = {phi:.4g} per sample")
        fit = least_squares(model, jacobian, x, y, q, names, units, sigma, gls)
        if not fit.meaningful:
            return fit
        q, phi_prev = fit.values, phi
    residuals = w * (y - model(x, fit.values))
    innovations = ar1_whiten(residuals, phi_prev)
    n = len(y)
    r1 = lag1_autocorrelation(innovations)
    if abs(r1) <= INNOVATION_LAG1_SIGMAS / math.sqrt(n):
        return fit
    # The same estimate's covariance under an AR(p) model of the residuals (in the fit's own scale:
    # RSS/dof without sigma, 1 with absolute sigma).
    q = fit.values
    J0 = jacobian(x, q) if jacobian is not None else _forward_jacobian(model, x, q, fit.stderr)
    J = ar1_whiten(np.broadcast_to(w, (n,))[:, None] * np.asarray(J0, dtype=float), phi_prev)
    a = ar_yule_walker(residuals)
    scale = fit.chi2 / fit.dof if sigma is None else 1.0
    cov = scale * ar_sandwich(J, phi_prev, ar_correlation(a, n))
    stderr = np.sqrt(np.diag(cov))
    ratio = float(np.max(stderr / fit.stderr))
    note = (f"the AR(1) innovations are still correlated (lag-1 {r1:.2f} > {INNOVATION_LAG1_SIGMAS:g}/sqrt(n)): "
            f"covariance of the estimate under an AR({len(a)}) model of the residuals (errors up to x{ratio:.3g})",)
    return replace(fit, covariance=cov, stderr=stderr, notes=tuple(fit.notes) + note,
                   noise=fit.noise + f", covariance from AR({len(a)}) residuals (innovations correlated)")


def _forward_jacobian(model, x, q, stderr) -> np.ndarray:
    """(n, p) forward differences of ``model`` at ``q``, steps 1e-6 of |q| (of the error where q = 0)."""
    q = np.asarray(q, dtype=float)
    step = 1e-6 * np.where(q != 0, np.abs(q), np.maximum(np.abs(stderr), 1e-300))
    f0 = np.asarray(model(x, q), dtype=float)
    return np.column_stack([(np.asarray(model(x, q + np.eye(len(q))[k] * step[k]), dtype=float) - f0) / step[k]
                            for k in range(len(q))])


def profile_correlation(centres_m, kernel_cutoff_m: float | None, bin_width_m: float | None, kernel: str = "lucy",
                        geometry: str = "cartesian", wall_radius_m: float | None = None):
    """(correlation matrix or None, noise description) for a profile fit's bins.

    Both ``kernel_cutoff_m`` and ``bin_width_m`` None: the bins are taken as independent (the
    caller did not say how they were made); both given: :func:`kernel_bin_correlation`; one alone
    is bad input.
    """
    if kernel_cutoff_m is None and bin_width_m is None:
        return None, "independent bins (no kernel given)"
    if kernel_cutoff_m is None or bin_width_m is None:
        raise ReportInputError(f"kernel_cutoff_m = {kernel_cutoff_m!r}, bin_width_m = {bin_width_m!r}: give both "
                               "(m) for the bins' kernel-overlap correlation, or neither")
    R = kernel_bin_correlation(centres_m, bin_width_m, kernel_cutoff_m, kernel, geometry, wall_radius_m)
    return R, (f"CG kernel overlap between bins ({kernel}, cutoff {float(kernel_cutoff_m):.4g} m, bins "
               f"{float(bin_width_m):.4g} m, {geometry}; white particle noise: a floor on the correlation)")
