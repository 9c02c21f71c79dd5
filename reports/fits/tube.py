"""Vertical tube: nu and w_inf from the radial profile w(r) by (31), the wall-force balance, density waves.

(31): w(r) = g/(4 nu) (r^2 - R^2) - w_inf, axial velocity w positive upward (m/s), so a downward
flow has w < 0, the wall velocity is -w_inf (w_inf > 0 for downward slip at the wall), and the
centre is the fastest. The model is linear in a = g/(4 nu) (1/(m s)) and w_inf:
w = a (r^2 - R^2) - w_inf. nu = g/(4a) by the delta method (se_nu = nu se_a / a).

Errors: CG bins c/4 apart under a kernel of support 2c are not independent. Given the kernel's
cutoff and the bin width, the fit keeps the weighted least-squares estimate and takes its
covariance from the correlation the kernel's overlap induces between the bins
(``reports.fits.noise``; why not generalised least squares: see ``reports.fits.inclined``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from reports.errors import ReportInputError
from reports.fits.common import (FitResult, as_1d, check_finite_abscissa, derive, linear_least_squares, not_meaningful,
                                 positive)
from reports.fits.noise import profile_correlation

#: The curvature a must exceed this many standard errors for nu to be a number (else: plug flow,
#: only a lower bound on nu).
CURVATURE_SIGNIFICANCE = 2.0
#: Density waves: flagged when the axial density varies by more than this fraction (rms) ...
WAVE_RELATIVE_RMS = 0.05
#: ... and (with per-bin errors) the variation is inconsistent with noise at this p-value.
WAVE_P_VALUE = 1e-3


@dataclass(frozen=True)
class TubeResult:
    """``profile``: a_1_m_s (= g/(4 nu)) and w_inf_m_s; ``physical``: nu_m2_s and w_inf_m_s (31)."""

    radius_m: float
    g_m_s2: float
    profile: FitResult
    physical: FitResult

    @property
    def meaningful(self) -> bool:
        return self.physical.meaningful


def fit_tube(r_m, w_m_s, radius_m: float, g_m_s2: float = 9.81, sigma=None, steady: bool = True, *,
             kernel_cutoff_m: float | None = None, bin_width_m: float | None = None,
             kernel: str = "lucy") -> TubeResult:
    """nu (m^2/s) and w_inf (m/s) from w(r) (m/s) at radii r (m, 0 <= r <= R) by (31).

    ``sigma``: per-bin standard errors of w (m/s), e.g. block-averaged CG errors. Not meaningful if
    ``steady`` is False (the caller saw the flow accelerate or stop), with too few bins, or if the
    profile has no resolved curvature of the sign (31) needs (a > 2 se_a): a plug flow bounds nu
    from below only, and the reason says by how much.

    ``kernel_cutoff_m`` (the CG kernel's cutoff c, m) and ``bin_width_m`` (the radial bins' width
    h, m): the bins' errors are then correlated as the kernel's overlap makes them (radial geometry,
    particles up to the wall at ``radius_m``; ``reports.fits.noise``), and the covariance of the
    weighted fit is the sandwich under that correlation. Without them the bins count as independent,
    which with h = c/4 understates the errors about twofold.
    """
    r = as_1d("r_m", r_m)
    w = as_1d("w_m_s", w_m_s, len(r))
    check_finite_abscissa("r_m", r)
    R = positive("radius_m", radius_m, "m")
    g = positive("g_m_s2", g_m_s2, "m/s^2")
    if np.any(r < 0) or np.any(r > R * (1 + 1e-9)):
        raise ReportInputError(f"r_m: range [{r.min()!r}, {r.max()!r}]; radii must lie in [0, radius_m = {R!r}] m")
    corr, noise = profile_correlation(r, kernel_cutoff_m, bin_width_m, kernel, "radial", R)
    design = np.column_stack([r * r - R * R, -np.ones_like(r)])
    prof = linear_least_squares(design, w, ("a_1_m_s", "w_inf_m_s"), ("1/(m s)", "m/s"), sigma=sigma,
                                model_name="(31) w = a (r^2 - R^2) - w_inf", steady=steady,
                                correlation=corr, noise=noise)
    names, units = ("nu_m2_s", "w_inf_m_s"), ("m^2/s", "m/s")
    model = "(31) nu = g/(4a)"
    if prof.meaningful:
        a, sa = prof.value("a_1_m_s"), prof.error("a_1_m_s")
        if a <= CURVATURE_SIGNIFICANCE * sa:
            bound = g / (4 * (max(a, 0.0) + CURVATURE_SIGNIFICANCE * sa))
            why = (f"no resolved curvature of the sign (31) needs: a = {a:.3g} +- {sa:.3g} 1/(m s) "
                   f"(needs a > {CURVATURE_SIGNIFICANCE:g} se); plug-like flow, nu > {bound:.3g} m^2/s only")
            return TubeResult(R, g, prof, not_meaningful(model, names, units, prof.n_points, why))
    phys = derive(prof, lambda q: np.array([g / (4 * q[0]), q[1]]),
                  lambda q: np.array([[-g / (4 * q[0] ** 2), 0.0], [0.0, 1.0]]), names, units, model=model)
    return TubeResult(R, g, prof, phys)


# --------------------------------------------------------------------------------------------------
# Wall force against the weight
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ForceBalance:
    """ratio = F_wall / (M g) (1 at steady state in a periodic tube: the wall carries all the weight),
    its standard error, and whether it is within ``n_sigma`` (or ``rtol``) of 1."""

    wall_force_N: float
    weight_N: float
    ratio: float
    ratio_se: float
    consistent: bool
    criterion: str


def wall_force_check(wall_force_axial_N: float, total_mass_kg: float, g_m_s2: float = 9.81,
                     wall_force_se_N: float | None = None, n_sigma: float = 3.0, rtol: float = 0.05) -> ForceBalance:
    """The time-averaged upward axial force of the wall on the grains (N; e.g. the sum of
    ``wall/gran/local`` forces on the particles, not LIGGGHTS' force on the wall) against their weight M g.

    A steady flow in a periodic tube has no net momentum change, so F_wall = M g; a ratio below 1
    means the flow still accelerates, above 1 that it decelerates. ``consistent``: |ratio - 1| <=
    max(n_sigma * se, rtol) (rtol alone when no error is given).
    """
    M = positive("total_mass_kg", total_mass_kg, "kg")
    g = positive("g_m_s2", g_m_s2, "m/s^2")
    F = float(wall_force_axial_N)
    if not math.isfinite(F):
        raise ReportInputError(f"wall_force_axial_N = {wall_force_axial_N!r}: must be finite (N)")
    weight = M * g
    ratio = F / weight
    se = math.nan
    if wall_force_se_N is not None:
        se_n = float(wall_force_se_N)
        if not (math.isfinite(se_n) and se_n >= 0):
            raise ReportInputError(f"wall_force_se_N = {wall_force_se_N!r}: must be a finite number >= 0 (N)")
        se = se_n / weight
    tol = rtol if not math.isfinite(se) else max(n_sigma * se, rtol)
    crit = f"|F_wall/(M g) - 1| <= max({n_sigma:g} se, {rtol:g})"
    return ForceBalance(F, weight, ratio, se, abs(ratio - 1.0) <= tol, crit)


# --------------------------------------------------------------------------------------------------
# Density waves
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DensityWaves:
    """Axial density variation: per frame the relative rms deviation from the axial mean, its median
    over frames, the chi2 p-value against the per-bin errors (None without errors), the dominant
    wavelength (m, of the largest non-zero Fourier mode of the median-frame), and the flag."""

    flagged: bool
    relative_rms: float
    p_value: float | None
    dominant_wavelength_m: float | None
    n_frames: int
    criterion: str


def density_waves(z_m, density, density_se=None, relative_rms: float = WAVE_RELATIVE_RMS,
                  p_value: float = WAVE_P_VALUE) -> DensityWaves:
    """Flag density waves from an axial profile rho(z) (kg/m^3), one frame (n_z,) or several (n_t, n_z).

    Criterion: flagged when the median over frames of rms(rho - <rho>_z)/<rho>_z exceeds
    ``relative_rms`` and, if per-bin errors are given, the deviations are inconsistent with them
    (chi2 of the frame with the median deviation, dof n_z - 1, has p < ``p_value``). Waves travel, so
    frames are judged one by one (a time average would wash them out). Bins must be uniform.
    """
    z = as_1d("z_m", z_m)
    check_finite_abscissa("z_m", z)
    rho = np.atleast_2d(np.asarray(density, dtype=float))
    if rho.ndim != 2 or rho.shape[1] != len(z):
        raise ReportInputError(f"density: shape {np.shape(density)}; must be (n_z,) or (n_t, n_z) with n_z = {len(z)}")
    if len(z) < 4:
        raise ReportInputError(f"z_m: {len(z)} bins; need at least 4 to see a wave")
    se = None
    if density_se is not None:
        se = np.broadcast_to(np.asarray(density_se, dtype=float), rho.shape)
        if np.any(~(se > 0)):
            raise ReportInputError("density_se: must be > 0 everywhere (kg/m^3)")
    crit = (f"median over frames of rms(rho - mean)/mean > {relative_rms:g}"
            + (f" and chi2 p < {p_value:g} against the bin errors" if se is not None else ""))
    mean = rho.mean(axis=1, keepdims=True)
    if np.any(~np.isfinite(rho)) or np.any(mean <= 0):
        return DensityWaves(False, math.nan, None, None, rho.shape[0], crit + " (not evaluated: NaN or empty bins)")
    rel = np.sqrt(np.mean((rho - mean) ** 2, axis=1)) / mean[:, 0]
    i = int(np.argsort(rel)[len(rel) // 2])
    med = float(rel[i])
    p = None
    if se is not None:
        chi2 = float(np.sum(((rho[i] - mean[i]) / se[i]) ** 2))
        p = float(stats.chi2.sf(chi2, len(z) - 1))
    spec = np.abs(np.fft.rfft(rho[i] - mean[i]))
    dz = (z[-1] - z[0]) / (len(z) - 1)
    wl = None
    if len(spec) > 1 and spec[1:].max() > 0:
        m = 1 + int(np.argmax(spec[1:]))
        wl = float(len(z) * dz / m)
    flagged = med > relative_rms and (p is None or p < p_value)
    return DensityWaves(bool(flagged), med, p, wl, rho.shape[0], crit)
