"""Which continuum model predicts the steady DEM flows: (27) with the kernel's nu, (27) with the best
constant nu, and the mu(I) rheology; and the power balance of each flow. Arrays in, numbers out
(SI units); the reading of run stores is ``dem_cases.mu_of_i``'s.

A :class:`SteadyProfile` is one steady DEM flow's time-averaged CG profile (a depth profile of the
inclined plane, a radial profile of the tube) with its block errors, its stress budget's
dissipation density and the geometry. From it:

* :func:`local_rheology`: mu, I, phi per bin (``reports.fits.mu_of_i.local_mu_i``) on the bins a
  mu(I) fit may use: 2 d clear of the base and the free surface (inclined), or of the axis and the
  wall (tube), with a resolved shear rate;
* :func:`compare_models`: the three models solved for the scene with the same boundary data, all
  taken from the DEM: the flow's velocity at the base (y = 0) or at the wall's outermost bin, the
  measured free surface h or the radius R, the bulk packing fraction, and for mu(I) in the tube the
  measured normal stress sigma_rr(r) (a periodic tube's pressure is set by its packing, not by the
  weight). (27) with the kernel's nu has no free parameter; the best constant nu is fitted to the DEM
  profile (one parameter, the bins' correlation in its error); mu(I) takes mu_s, mu_2, I_0 from a fit
  to the inclined flows (in-sample for an inclined flow, a prediction for the tube). Per model: the
  relative rms error against the DEM over the compared bins, beside the DEM profile's own relative
  error, chi2 with the DEM's errors against its expectation under the bins' correlation, the solve's
  wall time, and a verdict (:data:`VERDICTS`);
* :func:`power_balance`: the mean flow's power -sigma:grad V = tau gamma_dot per bin (W/m^3) against
  the dissipation the stress budget measures in the flowing pairs (dashpots + sliding, W/m^3),
  integrated over the bulk and over the whole layer, and the gravity's power input.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from continuum.bc import BC
from continuum.grid import Grid1D
from continuum.integrators import steady_solve
from continuum.operators import second_derivative
from continuum.problems import tube as tube27
from continuum.problems.mu_i import inclined as mui_inclined, tube as mui_tube
from continuum.rheology import MuILaw
from reports.errors import ReportInputError
from reports.fits.common import FitResult, linear_least_squares, not_meaningful
from reports.fits.mu_of_i import LocalMuI, local_mu_i
from reports.fits.noise import kernel_bin_correlation

#: mu(I) bins and the bulk of the power balance: this many grain diameters clear of the base and
#: the free surface (inclined), of the axis and the wall (tube).
MARGIN_D = 2.0
#: A model is consistent with the DEM when chi2 (DEM errors, bins' correlation) has p >= this.
CONSISTENT_P = 1e-3
#: Beyond consistency, a model is "close" when its relative rms error is at most this.
CLOSE_REL = 0.05
VERDICTS = ("consistent with the DEM within its errors", f"close (rel. rms <= {CLOSE_REL:.0%}), beyond the DEM errors",
            "fails")
GRID = 64
MODELS = ("(27), kernel nu", "(27), best constant nu", "mu(I), fitted on the inclined flows")


@dataclass
class SteadyProfile:
    """One steady DEM flow's time-averaged profile (module doc), SI units.

    ``coordinate_m``: y above the base's surface (inclined) or r (tube), uniform bins; ``velocity_m_s``
    the flow component (u_x down-slope; w axial, positive up) and errors; ``shear_stress_pa`` tau, the
    shear stress with the sign of the shear (-sigma_xz, -sigma_zr of the compression-positive CG
    stress, so that tau gamma_dot is the mean flow's power); ``normal_stress_pa`` the normal stress on
    the shear planes (sigma_zz, sigma_rr); ``density_kg_m3`` the bulk density; ``dissipation_w_m3``
    the flowing pairs' dissipation density (dashpots + sliding, from ``coarse.stress_budget``) and its
    block errors; ``gravity_m_s2`` |g|; ``theta_deg`` (inclined), ``surface_m`` the free surface h
    (inclined) or ``radius_m`` R (tube); ``cross_section_m2`` the box's area normal to the profile
    (inclined: L_x L_y) or ``length_m`` the tube's periodic length; ``nu_kernel_m2_s`` the kernel's nu
    (g = 1 cubature at the DEM's packing fraction); ``steady`` the detector's verdict."""

    scene: str
    label: str
    material: str
    coordinate_m: np.ndarray
    velocity_m_s: np.ndarray
    velocity_se_m_s: np.ndarray
    shear_stress_pa: np.ndarray
    shear_stress_se_pa: np.ndarray
    normal_stress_pa: np.ndarray
    normal_stress_se_pa: np.ndarray
    density_kg_m3: np.ndarray
    density_se_kg_m3: np.ndarray
    dissipation_w_m3: np.ndarray
    dissipation_se_w_m3: np.ndarray
    diameter_m: float
    solid_density_kg_m3: float
    gravity_m_s2: float
    kernel_cutoff_m: float
    bin_width_m: float
    nu_kernel_m2_s: float
    steady: bool
    theta_deg: float | None = None
    #: the shear rate (1/s) and its error measured frame by frame (None: the gradient of the mean profile)
    shear_rate_1_s: np.ndarray | None = None
    shear_rate_se_1_s: np.ndarray | None = None
    #: mu's and I's errors and covariance measured frame by frame (None: propagated from the means' errors)
    mu_se: np.ndarray | None = None
    inertial_number_se: np.ndarray | None = None
    cov_mu_I: np.ndarray | None = None
    #: correlation the whole profile's bins share beyond the kernel's overlap (collective motion), in
    #: [0, 1); None: the kernel-overlap floor alone
    common_mode: float | None = None
    #: the same for the velocity profile's errors (the layer's speed fluctuating as a whole); the
    #: comparisons' chi2 and the best constant nu's error take it (None: the kernel-overlap floor alone)
    velocity_common_mode: float | None = None
    #: the errors (m/s) of the profile relative to its boundary value (u - u(0) on the plane, w - w of the
    #: outermost bin in the tube), frame by frame, and their common mode: what a model that takes its
    #: boundary value from the same profile is compared with (None: ``velocity_se_m_s``)
    velocity_shape_se_m_s: np.ndarray | None = None
    velocity_shape_common_mode: float | None = None
    surface_m: float | None = None
    cross_section_m2: float | None = None
    radius_m: float | None = None
    length_m: float | None = None
    notes: list = field(default_factory=list)

    def __post_init__(self):
        if self.scene not in ("inclined", "tube"):
            raise ReportInputError(f"scene = {self.scene!r}: must be inclined or tube")
        need = ("theta_deg", "surface_m", "cross_section_m2") if self.scene == "inclined" else ("radius_m", "length_m")
        for key in need:
            v = getattr(self, key)
            if v is None or not (math.isfinite(float(v)) and float(v) > 0):
                raise ReportInputError(f"{key} = {v!r}: a {self.scene} profile needs a finite value > 0")
        for key in ("coordinate_m", "velocity_m_s", "velocity_se_m_s", "shear_stress_pa", "shear_stress_se_pa",
                    "normal_stress_pa", "normal_stress_se_pa", "density_kg_m3", "density_se_kg_m3",
                    "dissipation_w_m3", "dissipation_se_w_m3"):
            setattr(self, key, np.asarray(getattr(self, key), dtype=float))
            if getattr(self, key).shape != self.coordinate_m.shape:
                raise ReportInputError(f"{key}: shape {getattr(self, key).shape}; must be {self.coordinate_m.shape}")

    # ---- the bins ----------------------------------------------------------------------------
    @property
    def geometry(self) -> str:
        return "cartesian" if self.scene == "inclined" else "radial"

    def flowing(self) -> np.ndarray:
        """The bins compared with the models: inside the layer (0 <= y <= h) or the tube (r <= R), finite u."""
        x = self.coordinate_m
        inside = (x >= 0) & (x <= self.surface_m) if self.scene == "inclined" else (x <= self.radius_m)
        return inside & np.isfinite(self.velocity_m_s) & np.isfinite(self.velocity_se_m_s) & (self.velocity_se_m_s > 0)

    def bulk(self) -> np.ndarray:
        """The flowing bins ``MARGIN_D`` diameters clear of the boundaries."""
        x, m = self.coordinate_m, MARGIN_D * self.diameter_m
        hi = (self.surface_m if self.scene == "inclined" else self.radius_m) - m
        return self.flowing() & (x >= m) & (x <= hi)

    def correlation(self, mask, common_mode: float | None = None) -> np.ndarray:
        """The bins' correlation among ``mask``: the kernel overlap, plus ``common_mode`` c as
        (1 - c) R_kernel + c when given."""
        R = kernel_bin_correlation(self.coordinate_m[mask], self.bin_width_m, self.kernel_cutoff_m, "lucy",
                                   self.geometry, self.radius_m)
        if common_mode:
            R = (1.0 - common_mode) * R + common_mode
            np.fill_diagonal(R, 1.0)
        return R

    def cell_volumes_m3(self) -> np.ndarray:
        """Volume of each bin (m^3): L_x L_y dy on the plane; 2 pi r dr L in the tube (exact for cells
        centred at r, the first one [0, dr]'s centre at dr/2)."""
        if self.scene == "inclined":
            return np.full(self.coordinate_m.shape, self.cross_section_m2 * self.bin_width_m)
        return 2.0 * math.pi * np.maximum(self.coordinate_m, 0.125 * self.bin_width_m) * self.bin_width_m * self.length_m

    def boundary_velocity(self) -> tuple[float, float]:
        """The flow's velocity where the models take their boundary value (m/s) and its error: at y = 0
        (interpolated between the bins astride the base's surface), or in the tube's outermost bin."""
        ok = np.isfinite(self.velocity_m_s)
        x, u, su = self.coordinate_m[ok], self.velocity_m_s[ok], self.velocity_se_m_s[ok]
        if self.scene == "inclined":
            return float(np.interp(0.0, x, u)), float(np.interp(0.0, x, su))
        inside = x <= self.radius_m
        return float(u[inside][-1]), float(su[inside][-1])

    def bulk_phi(self) -> float:
        m = self.bulk()
        return float(np.mean(self.density_kg_m3[m]) / self.solid_density_kg_m3)


def local_rheology(prof: SteadyProfile) -> LocalMuI:
    """mu, I, phi per bin of a steady profile, with the bulk bins selected for a fit."""
    return local_mu_i(prof.coordinate_m, prof.velocity_m_s, prof.velocity_se_m_s, prof.shear_stress_pa,
                      prof.shear_stress_se_pa, prof.normal_stress_pa, prof.normal_stress_se_pa, prof.density_kg_m3,
                      prof.density_se_kg_m3, prof.diameter_m, prof.solid_density_kg_m3, select=prof.bulk(),
                      kernel_cutoff_m=prof.kernel_cutoff_m, bin_width_m=prof.bin_width_m, geometry=prof.geometry,
                      wall_radius_m=prof.radius_m, label=prof.label, scene=prof.scene, steady=prof.steady,
                      shear_rate_1_s=prof.shear_rate_1_s, shear_rate_se_1_s=prof.shear_rate_se_1_s,
                      mu_se=prof.mu_se, inertial_number_se=prof.inertial_number_se, cov_mu_I=prof.cov_mu_I,
                      common_mode=prof.common_mode)


# --------------------------------------------------------------------------------------------------
# The models
# --------------------------------------------------------------------------------------------------
def solve_27_inclined(nu_m2_s: float, g_m_s2: float, theta_deg: float, h_m: float, u_base_m_s: float,
                      grid: int = GRID) -> tuple[np.ndarray, np.ndarray, float]:
    """(27) on the inclined plane, steady: nu u'' = -g sin(theta), u(0) = u_base (the DEM's), u'(h) = 0
    (the free surface (35)); the three-point operator of ``continuum.operators`` and the direct solve
    of ``continuum.integrators`` (exact for this parabola). Returns (y, u, wall time s)."""
    t0 = time.perf_counter()
    g = Grid1D(grid, h_m)
    A, b = second_derivative(g, BC("dirichlet", u_base_m_s), BC("neumann"))
    held = np.zeros(grid, dtype=bool)
    held[0] = True
    s = g_m_s2 * math.sin(math.radians(theta_deg))
    u = steady_solve(nu_m2_s * A, nu_m2_s * b + s * (~held), held, np.where(held, u_base_m_s, 0.0))
    return g.x, u, time.perf_counter() - t0


def _comparison_errors(prof: SteadyProfile, mask) -> tuple[np.ndarray, np.ndarray, str]:
    """The DEM errors (m/s) a model with the DEM's boundary value is compared with, their correlation and
    what they are: the profile's errors relative to its boundary value where measured (finite and > 0
    on every bin), else the profile's own block errors."""
    sh = prof.velocity_shape_se_m_s
    if sh is not None and np.all(np.isfinite(sh[mask])) and np.all(sh[mask] > 0):
        return sh[mask], prof.correlation(mask, prof.velocity_shape_common_mode), "relative to the boundary value"
    return prof.velocity_se_m_s[mask], prof.correlation(mask, prof.velocity_common_mode), "of the profile"


def _profile_stats(model_at_bins, prof: SteadyProfile, mask, n_fitted: int) -> dict:
    u = prof.velocity_m_s[mask]
    su, R, which = _comparison_errors(prof, mask)
    r = model_at_bins - u
    rel = float(np.sqrt(np.mean(r * r)) / np.sqrt(np.mean(u * u)))
    dem_rel = float(np.sqrt(np.mean(su * su)) / np.sqrt(np.mean(u * u)))
    chi2 = float(np.sum((r / su) ** 2))
    # E[chi2] = tr(R) for a model with no parameter fitted to these bins; each fitted one takes about
    # one (an approximation for the one-parameter fit); Satterthwaite dof n^2/tr(R^2) scaled alike
    expected = float(np.trace(R)) - n_fitted
    nu = expected**2 / float(np.sum(R * R.T)) if expected > 0 else math.nan
    p = float(stats.chi2.sf(chi2 * nu / expected, nu)) if expected > 0 else math.nan
    return {"rel_rms_error": rel, "dem_rel_error": dem_rel, "chi2": chi2, "chi2_expected": expected,
            "effective_dof": nu, "p_value": p, "n_bins": int(mask.sum()),
            "max_abs_error_m_s": float(np.max(np.abs(r))), "dem_errors": which}


def _verdict(st: dict) -> str:
    if not math.isfinite(st["rel_rms_error"]):
        return VERDICTS[2]
    if math.isfinite(st["p_value"]) and st["p_value"] >= CONSISTENT_P:
        return VERDICTS[0]
    if st["rel_rms_error"] <= CLOSE_REL:
        return VERDICTS[1]
    return VERDICTS[2] + f": rel. rms error {st['rel_rms_error']:.3g} against the DEM's {st['dem_rel_error']:.2g}"


def best_constant_nu(prof: SteadyProfile, mask=None, boundary=None) -> FitResult:
    """The constant nu of (27) closest to the DEM profile with the models' boundary data (one parameter,
    weighted least squares, covariance under the bins' correlation): u - u_b = A (h y - y^2/2),
    nu = g sin(theta)/A on the plane; w - w_b = a (r^2 - R^2), nu = g/(4a) in the tube. ``mask`` and
    ``boundary`` = (R_b, w_b) (tube): fitted on those bins with w(R_b) = w_b instead."""
    m = prof.flowing() if mask is None else mask
    x, u = prof.coordinate_m[m], prof.velocity_m_s[m]
    su, R, which = _comparison_errors(prof, m)
    ub, _ = prof.boundary_velocity()
    R_fit = prof.radius_m
    if boundary is not None:
        R_fit, ub = boundary
    noise = f"DEM errors {which}; CG kernel overlap between bins (floor) with the profile's measured common mode"
    if prof.scene == "inclined":
        col = prof.surface_m * x - 0.5 * x * x
        fit = linear_least_squares(col[:, None], u - ub, ("A_1_m_s",), ("1/(m s)",), sigma=su,
                                   model_name="(27) u - u_b = A (h y - y^2/2)", correlation=R, noise=noise)
        s = prof.gravity_m_s2 * math.sin(math.radians(prof.theta_deg))
    else:
        col = x * x - R_fit**2
        fit = linear_least_squares(col[:, None], u - ub, ("a_1_m_s",), ("1/(m s)",), sigma=su,
                                   model_name="(27) w - w_b = a (r^2 - R^2)", correlation=R, noise=noise)
        s = prof.gravity_m_s2 / 4.0
    if not fit.meaningful:
        return not_meaningful(fit.model + " -> nu", ("nu_m2_s",), ("m^2/s",), fit.n_points, fit.reason)
    a, se = float(fit.values[0]), float(fit.stderr[0])
    if not a > 0:  # a plug or a reversed shear: no positive constant nu gives this curvature
        return not_meaningful(fit.model + " -> nu", ("nu_m2_s",), ("m^2/s",), fit.n_points,
                              f"the profile's curvature {a:.3g} 1/(m s) has the sign no positive nu gives")
    return FitResult(model=fit.model + " -> nu", names=("nu_m2_s",), units=("m^2/s",), values=np.array([s / a]),
                     stderr=np.array([s * se / a**2]), covariance=np.array([[(s * se / a**2) ** 2]]), chi2=fit.chi2,
                     dof=fit.dof, n_points=fit.n_points, rms_residual=fit.rms_residual, p_value=fit.p_value,
                     absolute_sigma=True, meaningful=True, notes=fit.notes, noise=fit.noise,
                     chi2_expected=fit.chi2_expected, effective_dof=fit.effective_dof)


def _solve_27(prof: SteadyProfile, nu: float, ub: float):
    if prof.scene == "inclined":
        x, u, wall = solve_27_inclined(nu, prof.gravity_m_s2, prof.theta_deg, prof.surface_m, ub)
        return x, u, wall
    sol = tube27.solve(tube27.Params(nu=nu, g=prof.gravity_m_s2, R=prof.radius_m, w_inf=-ub))
    return sol.coords["r"], sol.fields["w"], sol.wall_time_s


def _solve_mu_i(prof: SteadyProfile, law: MuILaw, ub: float, regularisation_1_s: float, radius_m: float | None = None):
    phi = prof.bulk_phi()
    common = dict(mu_s=law.mu_s, mu_2=law.mu_2, I_0=law.I_0, diameter_m=prof.diameter_m,
                  solid_density_kg_m3=prof.solid_density_kg_m3, phi=phi, g=prof.gravity_m_s2,
                  gamma_dot_reg=regularisation_1_s)
    if prof.scene == "inclined":
        sol = mui_inclined.solve(mui_inclined.Params(**common, theta_deg=prof.theta_deg, h=prof.surface_m,
                                                     u_base=ub), grid=GRID)
        return sol.coords["y"], sol.fields["u"], sol.wall_time_s, sol.extras
    # sigma_rr from the bins at least a kernel cutoff from the axis (the cells nearest the axis carry the
    # radial CG's normalisation bias), held constant inwards of them
    R = prof.radius_m if radius_m is None else radius_m
    ok = (np.isfinite(prof.normal_stress_pa) & (prof.normal_stress_pa > 0) & (prof.coordinate_m <= R)
          & (prof.coordinate_m >= prof.kernel_cutoff_m))
    r, p = prof.coordinate_m[ok], prof.normal_stress_pa[ok]
    sol = mui_tube.solve(mui_tube.Params(**common, R=R, w_inf=-ub, p_pa=float(np.mean(p))), grid=GRID,
                         pressure_profile=(r, p))
    return sol.coords["r"], sol.fields["w"], sol.wall_time_s, sol.extras


def compare_models(prof: SteadyProfile, law: MuILaw | None, law_source: str = "",
                   regularisation_1_s: float = mui_inclined.DEFAULT_REGULARISATION_1_S,
                   models: tuple = MODELS, wall_layer_d: float = 0.0) -> list[dict]:
    """The three models on one steady flow (module doc): one row per model with ``model``, ``parameters``,
    the profile statistics (``rel_rms_error``, ``dem_rel_error``, ``chi2``, ``chi2_expected``,
    ``p_value``, ...), ``wall_time_s`` of the solve, ``verdict``, and the model's curve (``x_m``, ``u_m_s``).
    ``law``: the mu(I) law (None: no mu(I) row, e.g. no meaningful fit), ``law_source`` what it was
    fitted to (e.g. "inclined flows of paper: 14, 16 deg"). A model that has no steady solution
    for the flow (mu(I) at a stress ratio >= mu_2) is a row with the reason and verdict "fails".
    ``models``: the rows wanted, by their names in ``MODELS``; the last one may be renamed (e.g. a
    sensitivity row of mu(I) with another law). ``wall_layer_d`` > 0 (tube): mu(I) is solved on the
    bulk r <= R_b = R - wall_layer_d d only, with the DEM's velocity at R_b as its boundary value (the
    wall layer as a boundary condition, not as bulk rheology), and compared over the bins r <= R_b."""
    m = prof.flowing()
    x = prof.coordinate_m[m]
    ub, ub_se = prof.boundary_velocity()
    rows = []
    base = {"scene": prof.scene, "label": prof.label, "boundary_velocity_m_s": ub, "boundary_velocity_se_m_s": ub_se}

    def row(name, params, curve_x, curve_u, wall, n_fitted, extra=None, mask=None):
        mm = m if mask is None else mask
        st = _profile_stats(np.interp(prof.coordinate_m[mm], curve_x, curve_u), prof, mm, n_fitted)
        rows.append({**base, "model": name, "parameters": params, **st, "wall_time_s": wall,
                     "verdict": _verdict(st), "x_m": np.asarray(curve_x).tolist(), "u_m_s": np.asarray(curve_u).tolist(),
                     **(extra or {})})

    nu_k = prof.nu_kernel_m2_s
    if MODELS[0] in models:
        cx, cu, wall = _solve_27(prof, nu_k, ub)
        row(MODELS[0], {"nu_m2_s": nu_k}, cx, cu, wall, 0)
    best = best_constant_nu(prof) if MODELS[1] in models and not wall_layer_d > 0 else None
    if best is None:
        pass
    elif best.meaningful:
        cx, cu, wall = _solve_27(prof, best.value("nu_m2_s"), ub)
        row(MODELS[1], {"nu_m2_s": best.value("nu_m2_s"), "nu_se_m2_s": best.error("nu_m2_s")}, cx, cu, wall, 1,
            {"fit": best.to_json()})
    else:
        rows.append({**base, "model": MODELS[1], "parameters": {}, "rel_rms_error": math.nan, "wall_time_s": None,
                     "verdict": f"no fit: {best.reason}"})
    name = models[-1] if models[-1] not in MODELS[:2] else None
    if law is not None and name is not None:
        params = {**law.to_dict(), "fitted_on": law_source, "regularisation_1_s": regularisation_1_s,
                  "phi": prof.bulk_phi()}
        mask, rb, ubb = None, None, ub
        if wall_layer_d > 0 and prof.scene == "tube":
            rb = prof.radius_m - wall_layer_d * prof.diameter_m
            mask = m & (prof.coordinate_m <= rb)
            ok = np.isfinite(prof.velocity_m_s)
            ubb = float(np.interp(rb, prof.coordinate_m[ok], prof.velocity_m_s[ok]))
            params.update(boundary_radius_m=rb, boundary_velocity_m_s=ubb)
        if mask is not None and MODELS[1] in models:
            # (27)'s best constant nu on the same bulk with the same boundary value, for a like comparison
            bfit = best_constant_nu(prof, mask, (rb, ubb))
            if bfit.meaningful:
                sol = tube27.solve(tube27.Params(nu=bfit.value("nu_m2_s"), g=prof.gravity_m_s2, R=rb, w_inf=-ubb))
                row(MODELS[1] + f", bulk r <= R - {wall_layer_d:g} d",
                    {"nu_m2_s": bfit.value("nu_m2_s"), "nu_se_m2_s": bfit.error("nu_m2_s"), "boundary_radius_m": rb,
                     "boundary_velocity_m_s": ubb}, sol.coords["r"], sol.fields["w"], sol.wall_time_s, 1,
                    {"fit": bfit.to_json(), "compared": f"r <= R - {wall_layer_d:g} d"}, mask)
            else:
                rows.append({**base, "model": MODELS[1] + f", bulk r <= R - {wall_layer_d:g} d", "parameters": {},
                             "rel_rms_error": math.nan, "wall_time_s": None, "verdict": f"no fit: {bfit.reason}"})
        try:
            cx, cu, wall, extras = _solve_mu_i(prof, law, ubb, regularisation_1_s, rb)
        except ValueError as exc:  # ContinuumInputError: no steady state for this law and flow
            rows.append({**base, "model": name, "parameters": params, "rel_rms_error": math.nan,
                         "wall_time_s": None, "verdict": f"fails: no steady solution ({exc})"})
        else:
            held_out = prof.scene == "tube"
            row(name, params, cx, cu, wall, 0 if held_out else 3,
                {"prediction": "held out (not in the fit)" if held_out else "in-sample (the flows of the fit)",
                 "solver": {k: extras[k] for k in extras if k in ("residual", "regularisation", "regularisation_effect_m_s",
                                                                  "plug_radius_m", "wall_stress_ratio",
                                                                  "inertial_number", "plug")},
                 **({"compared": f"r <= R - {wall_layer_d:g} d"} if mask is not None else {})}, mask)
    return rows


# --------------------------------------------------------------------------------------------------
# Power balance
# --------------------------------------------------------------------------------------------------
def _sum_with_error(values, errors, volumes, R) -> tuple[float, float]:
    e = errors * volumes
    return float(np.sum(values * volumes)), float(math.sqrt(max(float(e @ R @ e), 0.0)))


def power_balance(prof: SteadyProfile) -> dict:
    """The mean flow's power tau gamma_dot (W/m^3, gamma_dot the CG velocity's central differences)
    against the flowing pairs' dissipation (dashpots + sliding), per bin and integrated (W) over the
    bulk (``MARGIN_D`` clear of the boundaries) and over the flowing layer, with errors from the bins'
    block errors under their kernel correlation; ``closure_bulk`` = dissipation / mean-flow power.
    Also the gravity's power input, Int rho g.v dV (W), and the same integrals per volume.

    What the closure tests: in a steady flow the mean flow's power goes into the grains' fluctuations
    and is dissipated in the contacts; in the bulk, where the fluctuation energy's flux is small,
    the two agree bin by bin if both the CG stress and the split of the contact forces are right.
    Over the whole layer the base's (the wall's) contacts, not in the pairs' dissipation, take what
    the slip at the boundary dissipates: the gravity input minus the pairs' dissipation."""
    x, u = prof.coordinate_m, prof.velocity_m_s
    local = local_rheology(prof)  # gamma_dot and its error, with the bins' correlation
    rate, rate_se = local.shear_rate_1_s, local.shear_rate_se_1_s
    tau, st = prof.shear_stress_pa, prof.shear_stress_se_pa
    power = tau * rate
    power_se = np.hypot(st * rate, tau * rate_se)
    dis, dis_se = prof.dissipation_w_m3, prof.dissipation_se_w_m3
    vol = prof.cell_volumes_m3()
    out = {"scene": prof.scene, "label": prof.label, "x_m": x.tolist(),
           "mean_flow_power_w_m3": np.nan_to_num(power).tolist(), "dissipation_w_m3": np.nan_to_num(dis).tolist()}
    for name, mask in (("bulk", prof.bulk()), ("layer", prof.flowing())):
        mask = mask & np.isfinite(power) & np.isfinite(dis) & np.isfinite(power_se) & np.isfinite(dis_se)
        if mask.sum() < 2:
            out[name] = {"meaningful": False, "reason": "fewer than 2 bins"}
            continue
        R = prof.correlation(mask)
        P, Pe = _sum_with_error(power[mask], power_se[mask], vol[mask], R)
        Dv, De = _sum_with_error(dis[mask], dis_se[mask], vol[mask], R)
        V = float(vol[mask].sum())
        ratio = Dv / P if P else math.nan
        ratio_se = abs(ratio) * math.hypot(De / Dv if Dv else 0.0, Pe / P if P else 0.0)
        out[name] = {"meaningful": True, "volume_m3": V, "mean_flow_power_W": P, "mean_flow_power_se_W": Pe,
                     "dissipation_W": Dv, "dissipation_se_W": De, "mean_flow_power_w_m3": P / V,
                     "dissipation_w_m3": Dv / V, "closure": ratio, "closure_se": ratio_se,
                     "n_bins": int(mask.sum())}
    inside = prof.flowing()
    g_along = prof.gravity_m_s2 * (math.sin(math.radians(prof.theta_deg)) if prof.scene == "inclined" else -1.0)
    rho = np.nan_to_num(prof.density_kg_m3)
    out["gravity_power_W"] = float(np.sum((rho * g_along * np.nan_to_num(u) * vol)[inside]))
    out["dissipation_all_bins_W"] = float(np.nansum(dis * vol))
    if out["bulk"].get("meaningful"):
        out["closure_bulk"], out["closure_bulk_se"] = out["bulk"]["closure"], out["bulk"]["closure_se"]
    return out


# --------------------------------------------------------------------------------------------------
# Text
# --------------------------------------------------------------------------------------------------
def format_fit(name: str, fit, cases) -> str:
    law = fit.law
    lines = [f"mu(I) fitted on {name}: " + ", ".join(f"{c} ({n} bins)" for c, n in cases)]
    if law.meaningful:
        lines.append("  " + ", ".join(f"{k} = {law.value(k):.4g} +- {law.error(k):.2g}" for k in law.names)
                     + f"   chi2 = {law.chi2:.4g}, expected {law.chi2_expected:.4g} (eff. dof {law.effective_dof:.3g}),"
                       f" chi2/expected = {law.reduced_chi2:.3g}, p = {law.p_value:.2g}")
    lines.append("  " + fit.verdict)
    lin = fit.linear
    if lin is not None and lin.meaningful:
        lines.append("  linear limit: " + ", ".join(f"{k} = {lin.value(k):.4g} +- {lin.error(k):.2g}" for k in lin.names)
                     + f"   chi2 = {lin.chi2:.4g}, expected {lin.chi2_expected:.4g}, p = {lin.p_value:.2g}")
    ph = fit.phi_law
    if ph.meaningful:
        lines.append(f"  phi(I) = phi_max - slope I: phi_max = {ph.value('phi_max'):.4g} +- {ph.error('phi_max'):.2g}, "
                     f"slope = {ph.value('slope'):.3g} +- {ph.error('slope'):.2g} (chi2/expected {ph.reduced_chi2:.3g})")
    return "\n".join(lines)


def format_table(rows: list[dict]) -> str:
    head = (f"{'case':<34} {'model':<38} {'rel. rms error':>14} {'DEM error':>10} {'chi2/E':>9} "
            f"{'solve (s)':>10}  verdict")
    out = [head, "-" * len(head)]
    for r in rows:
        rel = r.get("rel_rms_error")
        dem = r.get("dem_rel_error")
        ce = (r["chi2"] / r["chi2_expected"]) if r.get("chi2_expected") else math.nan
        wall = r.get("wall_time_s")
        out.append(f"{r['label'][:34]:<34} {r['model']:<38} "
                   f"{(f'{rel:.3g}' if rel is not None and math.isfinite(rel) else '-'):>14} "
                   f"{(f'{dem:.2g}' if dem is not None else '-'):>10} "
                   f"{(f'{ce:.3g}' if math.isfinite(ce) else '-'):>9} "
                   f"{(f'{wall:.2g}' if wall is not None else '-'):>10}  {r['verdict']}")
    return "\n".join(out)


def format_power(pb: dict) -> str:
    b, layer = pb.get("bulk", {}), pb.get("layer", {})
    if not b.get("meaningful"):
        return f"{pb['label']}: no power balance ({b.get('reason')})"
    return (f"{pb['label']}: bulk: mean-flow power {b['mean_flow_power_W']:.4g} +- {b['mean_flow_power_se_W']:.2g} W, "
            f"pair dissipation {b['dissipation_W']:.4g} +- {b['dissipation_se_W']:.2g} W, closure "
            f"{b['closure']:.3f} +- {b['closure_se']:.3f} ({b['dissipation_w_m3']:.4g} vs {b['mean_flow_power_w_m3']:.4g} W/m^3)"
            + (f"; layer: closure {layer['closure']:.3f} +- {layer['closure_se']:.3f}" if layer.get("meaningful") else "")
            + f"; gravity input {pb['gravity_power_W']:.4g} W, pairs' dissipation (all bins) "
              f"{pb['dissipation_all_bins_W']:.4g} W")


def figure(samples: list[LocalMuI], laws: dict, path) -> None:
    """mu against I of every case's used bins (a colour per case, a marker per scene) and the fitted
    laws (``laws``: name -> MuILaw), on log I; written to ``path`` (PNG or SVG by its suffix)."""
    import matplotlib  # only the figure needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    for s in samples:
        if not s.meaningful or not s.n_used:
            continue
        u = s.used
        ax.errorbar(s.inertial_number[u], s.mu[u], xerr=s.inertial_number_se[u], yerr=s.mu_se[u],
                    fmt="o" if s.scene == "inclined" else "s", ms=3, lw=0.6, label=s.label)
    all_I = np.concatenate([s.inertial_number[s.used] for s in samples if s.meaningful and s.n_used] or [np.array([1e-3, 1])])
    grid = np.geomspace(max(all_I.min() / 3, 1e-6), all_I.max() * 3, 200)
    for name, law in laws.items():
        ax.plot(grid, law.mu(grid), "-", lw=1.2, label=f"fit: {name}")
    ax.set_xscale("log")
    ax.set_xlabel("inertial number I = |du/dx| d / sqrt(p/rho_s)")
    ax.set_ylabel("mu = |tau| / p")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
