"""Inclined plane: nu, k, u_inf from u(y) by (37), the vertex check, Bagnold's profile, mu(I).

(37): u(y) = -(g sin(theta)/(2 nu)) y^2 + u_inf (k y + 1), y (m) normal to the base into the layer,
u (m/s) down-slope. It is the parabola u = a y^2 + b y + c with

    nu = -g sin(theta)/(2a),   u_inf = c,   k = b/c (1/m),

and (38), h = k nu u_inf/(g sin theta) = -b/(2a), is the parabola's vertex: (37) and (38) are one
statement, so the independent check is the vertex against the free surface h measured in the DEM
(e.g. where the CG density falls to half its bulk value). k needs a resolved slip velocity:
with u_inf within 3 standard errors of 0 (no slip) k = b/c is not a number and is not reported.

Bagnold (the alternative a granular physicist asks for): u = A [h^{3/2} - (h - y)^{3/2}] (+ u_s with
``slip=True``), with h the measured surface, fitted to the bins with y <= h. Both misfits are given
with the same point errors, with their parameter counts (3 for (37), 1 or 2 for Bagnold).

mu(I): I(y) = gamma_dot d / sqrt(P/rho_s) and mu(y) = sigma_xy/sigma_yy, against tan(theta) (a
steady uniform layer has mu = tan(theta) at every depth, from the momentum balance alone); pooled
over bins or a tilt sweep, ``fit_mu_i_law`` (``reports.fits.mu_of_i``) fits mu(I) = mu_s + (mu_2 - mu_s)/(1 + I_0/I).

Errors of profile fits ((37), Bagnold, the mean mu). CG bins c/4 apart under a kernel of support 2c
are not independent: the errors of neighbouring bins are correlated at 0.87 (Lucy, h = c/4), and
a fit that counts them as independent understates its errors about twofold. Given the kernel's
cutoff c and the bin width h (m), the fits use the correlation the kernel's overlap induces between
bins for white particle noise (``reports.fits.noise.kernel_bin_correlation``): the estimate is the
weighted least-squares one (unchanged), its covariance the exact sandwich under that correlation,
and chi2 is judged against its expectation (Satterthwaite dof). Not generalised least squares: the
correlation matrix of 40 bins at h = c/4 has condition number 2.7e4, so GLS would weight the
profile's bin-to-bin differences up to ~160 times more than its shape, and any departure from the
model (or any correlation beyond the kernel's, e.g. collective motion of the grains) would steer
the estimate; the weighted estimate's errors are only 1.18x the GLS ones for a parabola, and it
stays the fit a reader sees on the plot. Not thinning to bins one support apart: that keeps one bin
in nine and depends on which nine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reports.errors import ReportInputError
from reports.fits.common import (FitResult, as_1d, check_finite_abscissa, derive, least_squares,
                                 linear_least_squares, not_meaningful, positive, significance)
from reports.fits.mu_of_i import fit_mu_i_law  # noqa: F401  (the law's fit lives with the local measurement)
from reports.fits.noise import profile_correlation

#: The curvature must be negative by this many standard errors for nu to be a number.
CURVATURE_SIGNIFICANCE = 2.0
#: k = b/c needs |u_inf| above this many standard errors.
SLIP_SIGNIFICANCE = 3.0


@dataclass(frozen=True)
class InclinedResult:
    """``profile``: a_1_m_s, b_1_s, c_m_s of u = a y^2 + b y + c; ``physical``: nu_m2_s, u_inf_m_s,
    vertex_m, and k_1_m when the slip is resolved (``k_reason`` says why not otherwise).
    ``vertex_minus_h_m`` and ``vertex_check_sigma`` (|vertex - h| over the combined error) compare
    (38) with the measured surface ``h_m``; ``vertex_consistent`` is |.| <= 3 sigma."""

    theta_deg: float
    profile: FitResult
    physical: FitResult
    k_reason: str
    h_m: float | None
    vertex_minus_h_m: float | None
    vertex_check_sigma: float | None
    vertex_consistent: bool | None

    @property
    def meaningful(self) -> bool:
        return self.physical.meaningful


def _theta(theta_deg) -> float:
    th = float(theta_deg)
    if not (0 < th < 90):
        raise ReportInputError(f"theta_deg = {theta_deg!r}: must lie in (0, 90) degrees")
    return th


def fit_inclined(y_m, u_m_s, theta_deg: float, g_m_s2: float = 9.81, sigma=None, h_m: float | None = None,
                 h_se_m: float = 0.0, steady: bool = True, *, kernel_cutoff_m: float | None = None,
                 bin_width_m: float | None = None, kernel: str = "lucy") -> InclinedResult:
    """(37) fitted to u(y); (38) checked as the vertex against the measured surface ``h_m`` (m, +- h_se_m).

    ``sigma``: per-bin errors of u (m/s). Not meaningful when ``steady`` is False (flow stopped or
    still accelerating, as flagged by the caller), with fewer than 4 bins, or without a resolved
    negative curvature (a < -2 se_a). ``kernel_cutoff_m``, ``bin_width_m`` (m): the CG kernel's
    cutoff and the bins' width, for the bins' correlation (module doc); without them the bins count
    as independent.
    """
    y = as_1d("y_m", y_m)
    u = as_1d("u_m_s", u_m_s, len(y))
    check_finite_abscissa("y_m", y)
    th = _theta(theta_deg)
    g = positive("g_m_s2", g_m_s2, "m/s^2")
    if np.any(y < 0):
        raise ReportInputError(f"y_m: min {y.min()!r}; heights above the base must be >= 0 (m)")
    if h_m is not None:
        positive("h_m", h_m, "m")
    if h_se_m < 0 or not math.isfinite(h_se_m):
        raise ReportInputError(f"h_se_m = {h_se_m!r}: must be a finite number >= 0 (m)")
    gs = g * math.sin(math.radians(th))
    corr, noise = profile_correlation(y, kernel_cutoff_m, bin_width_m, kernel)
    prof = linear_least_squares(np.column_stack([y * y, y, np.ones_like(y)]), u,
                                ("a_1_m_s", "b_1_s", "c_m_s"), ("1/(m s)", "1/s", "m/s"), sigma=sigma,
                                model_name="(37) u = a y^2 + b y + c", steady=steady, correlation=corr, noise=noise)
    names, units = ("nu_m2_s", "u_inf_m_s", "vertex_m"), ("m^2/s", "m/s", "m")
    model = "(37)-(38): nu = -g sin(theta)/(2a), u_inf = c, k = b/c, h = -b/(2a)"
    none = (None, None, None)
    if prof.meaningful and prof.value("a_1_m_s") >= -CURVATURE_SIGNIFICANCE * prof.error("a_1_m_s"):
        why = (f"no resolved negative curvature: a = {prof.value('a_1_m_s'):.3g} +- {prof.error('a_1_m_s'):.3g} "
               f"1/(m s) (needs a < -{CURVATURE_SIGNIFICANCE:g} se)")
        return InclinedResult(th, prof, not_meaningful(model, names, units, prof.n_points, why), "", h_m, *none)
    slip_ok = prof.meaningful and significance(prof, "c_m_s") >= SLIP_SIGNIFICANCE
    k_reason = "" if slip_ok or not prof.meaningful else (
        f"u_inf = {prof.value('c_m_s'):.3g} +- {prof.error('c_m_s'):.3g} m/s is within "
        f"{SLIP_SIGNIFICANCE:g} se of 0: k = b/u_inf is not determined")

    def func(q):
        a, b, c = q
        out = [-gs / (2 * a), c, -b / (2 * a)]
        return np.array(out + [b / c] if slip_ok else out)

    def jac(q):
        a, b, c = q
        rows = [[gs / (2 * a * a), 0, 0], [0, 0, 1], [b / (2 * a * a), -1 / (2 * a), 0]]
        if slip_ok:
            rows.append([0, 1 / c, -b / (c * c)])
        return np.array(rows)

    phys = derive(prof, func, jac, names + (("k_1_m",) if slip_ok else ()), units + (("1/m",) if slip_ok else ()),
                  model=model)
    if not phys.meaningful or h_m is None:
        return InclinedResult(th, prof, phys, k_reason, h_m, *none)
    diff = phys.value("vertex_m") - float(h_m)
    err = math.hypot(phys.error("vertex_m"), h_se_m)
    nsig = abs(diff) / err if err > 0 else (0.0 if diff == 0 else math.inf)
    return InclinedResult(th, prof, phys, k_reason, float(h_m), diff, nsig, bool(nsig <= 3.0))


def fit_bagnold(y_m, u_m_s, h_m: float, sigma=None, slip: bool = False, steady: bool = True, *,
                kernel_cutoff_m: float | None = None, bin_width_m: float | None = None,
                kernel: str = "lucy") -> FitResult:
    """Bagnold profile u = A [h^{3/2} - (h - y)^{3/2}] (+ u_s), h (m) the measured free surface.

    Only bins with y <= h enter (the profile is not defined above the surface); A in m^{-1/2}/s.
    Compare its ``chi2``/``rms_residual`` with (37)'s from ``fit_inclined`` on the same data.
    ``kernel_cutoff_m``, ``bin_width_m`` (m): the bins' correlation, as in :func:`fit_inclined`.
    """
    y = as_1d("y_m", y_m)
    u = as_1d("u_m_s", u_m_s, len(y))
    check_finite_abscissa("y_m", y)
    h = positive("h_m", h_m, "m")
    inside = (y >= 0) & (y <= h)
    s = None if sigma is None else as_1d("sigma", sigma, len(y))[inside]
    cols = [h**1.5 - (h - y[inside]) ** 1.5]
    names, units = ["A_1_sqrt_m_s"], ["m^-0.5/s"]
    if slip:
        cols.append(np.ones(int(inside.sum())))
        names.append("u_s_m_s")
        units.append("m/s")
    note = (f"{int((~inside).sum())} bins above h (or below 0) excluded",) if (~inside).any() else ()
    corr, noise = profile_correlation(y[inside], kernel_cutoff_m, bin_width_m, kernel) if inside.any() else (None, "")
    return linear_least_squares(np.column_stack(cols), u[inside], names, units, sigma=s,
                                model_name="Bagnold u = A[h^1.5 - (h-y)^1.5]" + (" + u_s" if slip else ""),
                                steady=steady, notes=note, correlation=corr, noise=noise)


# --------------------------------------------------------------------------------------------------
# mu(I)
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MuIResult:
    """Per bin: inertial number I (dimensionless), mu = sigma_xy/sigma_yy and its error (NaN where
    P <= 0 or data are missing); ``mu_mean`` the error-weighted (or plain) mean over valid bins with
    ``mu_mean_se``; ``deviation_sigma`` = (mu_mean - tan theta)/mu_mean_se."""

    y_m: np.ndarray
    inertial_number: np.ndarray
    mu: np.ndarray
    mu_se: np.ndarray | None
    tan_theta: float
    mu_mean: float
    mu_mean_se: float
    deviation_sigma: float
    n_valid: int
    meaningful: bool
    reason: str = ""


def mu_of_i(y_m, shear_rate_1_s, shear_stress_pa, normal_stress_pa, diameter_m: float, solid_density_kg_m3: float,
            theta_deg: float, shear_stress_se_pa=None, normal_stress_se_pa=None, *,
            kernel_cutoff_m: float | None = None, bin_width_m: float | None = None,
            kernel: str = "lucy") -> MuIResult:
    """The mu(I) diagnostics on a depth profile.

    ``shear_rate_1_s``: du/dy (1/s; |.| enters I); ``shear_stress_pa`` sigma_xy and
    ``normal_stress_pa`` sigma_yy (Pa) in one sign convention (either: P = |sigma_yy| and mu is their
    ratio, positive for a down-slope flow in either); ``diameter_m`` d, ``solid_density_kg_m3`` rho_s
    (the grain material's density, not the bulk density). mu's error by first-order propagation.
    ``kernel_cutoff_m``, ``bin_width_m`` (m): the mean mu and its error then account for the bins'
    correlation (module doc): the (weighted) mean with its sandwich error, instead of the
    independent-bin formula.
    """
    y = as_1d("y_m", y_m)
    n = len(y)
    gd = as_1d("shear_rate_1_s", shear_rate_1_s, n)
    sxy = as_1d("shear_stress_pa", shear_stress_pa, n)
    syy = as_1d("normal_stress_pa", normal_stress_pa, n)
    d = positive("diameter_m", diameter_m, "m")
    rs = positive("solid_density_kg_m3", solid_density_kg_m3, "kg/m^3")
    th = _theta(theta_deg)
    P = np.abs(syy)
    valid = np.isfinite(gd) & np.isfinite(sxy) & np.isfinite(syy) & (P > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        I = np.where(valid, np.abs(gd) * d / np.sqrt(P / rs), np.nan)
        mu = np.where(valid, sxy / syy, np.nan)
    mu_se = None
    if shear_stress_se_pa is not None and normal_stress_se_pa is not None:
        exy = as_1d("shear_stress_se_pa", shear_stress_se_pa, n)
        eyy = as_1d("normal_stress_se_pa", normal_stress_se_pa, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            mu_se = np.where(valid, np.abs(mu) * np.hypot(exy / sxy, eyy / syy), np.nan)
            # sigma_xy = 0 makes the relative form undefined: use the absolute one there.
            mu_se = np.where(valid & (sxy == 0), np.abs(exy / syy), mu_se)
        valid &= np.isfinite(mu_se) & (mu_se > 0)
    tan = math.tan(math.radians(th))
    k = int(valid.sum())
    if k == 0:
        return MuIResult(y, I, mu, mu_se, tan, math.nan, math.nan, math.nan, 0, False,
                         "no bin with finite stresses and P > 0")
    corr, noise = profile_correlation(y[valid], kernel_cutoff_m, bin_width_m, kernel)
    if corr is not None:
        fit = linear_least_squares(np.ones((k, 1)), mu[valid], ("mu",), ("",),
                                   sigma=None if mu_se is None else mu_se[valid], model_name="mean mu",
                                   correlation=corr, noise=noise)
        if not fit.meaningful:
            return MuIResult(y, I, mu, mu_se, tan, math.nan, math.nan, math.nan, k, False, fit.reason)
        mean, se = fit.value("mu"), fit.error("mu")
        dev = (mean - tan) / se if se > 0 else math.nan
        return MuIResult(y, I, mu, mu_se, tan, mean, se, dev, k, True)
    if mu_se is not None:
        wts = 1.0 / mu_se[valid] ** 2
        mean = float(np.sum(wts * mu[valid]) / np.sum(wts))
        se = float(1.0 / math.sqrt(np.sum(wts)))
    else:
        if k < 2:
            return MuIResult(y, I, mu, mu_se, tan, math.nan, math.nan, math.nan, k, False,
                             "one valid bin and no stress errors: no error on mean mu")
        mean = float(np.mean(mu[valid]))
        se = float(np.std(mu[valid], ddof=1) / math.sqrt(k))
    dev = (mean - tan) / se if se > 0 else math.nan
    return MuIResult(y, I, mu, mu_se, tan, mean, se, dev, k, True)
