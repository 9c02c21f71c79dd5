"""Well-posedness and explicit time-step limits, computed from the parameters alone (no grid arrays).

Limits (each a maximum dt, s):

- ``diffusion``: dt <= R / rho(L), R the real-axis stability interval of the integrator (2 for
  forward Euler, 2.5127 for SSP-RK3) and rho(L) the spectral radius of the discrete operator
  nu Lap + lam grad div *actually used* (five-point Laplacian, four-point cross stencil for the
  mixed derivatives of (41)/(49)): the maximum over the Fourier symbol of its two eigenvalues
  nu (S_x + S_y) + lam mu_pm, S = 4 sin^2(theta/2)/h^2, mu_pm those of [[S_x, C], [C, S_y]],
  C = sin(theta_x) sin(theta_y)/(h_x h_y); for lam >= 0 this is (8 nu + 4 lam)/h^2 at h_x = h_y.
  Walls: a Navier wall (40) with coefficient k makes its rows stiffer (in 1D exactly by
  2 nu (sqrt(1 + h^2 k^2) - 1)/h^2, ~ 2 nu k / h for k h >> 1: ``wall_stiffening``), and in 2D
  the tangential/normal coupling of lam grad div at walls and corners adds a little more (3.6 %
  above the 1D formula at lam = -0.2, k h = 1.3). Wall modes are local (they decay within a few
  cells), so for 2D walls the radius is the larger of the symbol's and that of the same operator
  with the same conditions and spacing on a small PROXY x PROXY grid (one sparse eigenvalue of a
  ~1000-unknown matrix, whatever the real grid's size). One-dimensional and radial problems pass
  their operator's radius directly.
- ``advective CFL``: dt <= C h / V, V = sum |v_i| / h_i over the axes (the largest advecting speed,
  plus the sound speed for the compressible form); C = sqrt(3) for SSP-RK3, 1/2 for IMEX (SBDF2's
  extrapolated advection), and for forward Euler with central differences the condition
  dt <= 2 nu / V^2 (h = 1) as well, without which central advection grows at any dt.
- ``forcing period``: dt <= T / 20, T = 2 pi / omega: a period resolved by fewer than 20 steps is
  refused (or, with adapt, shrunk).

Ill-posed coefficients (nu <= 0, or nu + lam <= 0) are refused with the reason.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.sparse.linalg import eigs

from continuum.errors import ContinuumInputError
from continuum.grid import Grid2D
from continuum.integrators import IMAG_STABILITY, REAL_STABILITY, check_integrator
from continuum.operators import vector_operator

STEPS_PER_PERIOD = 20
PROXY = 24  # points per side of the wall-mode proxy grid
IMEX_CFL = 0.5
IMPLICIT_STEPS = 200  # steps over t_end when no stability limit applies


class IllPosed(ContinuumInputError):
    """Coefficients for which the problem is ill-posed (refused before anything runs)."""


class StepRefused(ContinuumInputError):
    """A time step above a stability limit (refused unless adapting)."""


def check_well_posed(nu: float, lam: float = 0.0) -> None:
    """Refuse coefficients for which (27) is ill-posed, saying why."""
    if not (math.isfinite(nu) and math.isfinite(lam)):
        raise IllPosed(f"nu = {nu!r}, lam = {lam!r}: must be finite (m^2/s)")
    if nu <= 0:
        raise IllPosed(
            f"nu = {nu!r}: ill-posed, must be > 0 (m^2/s). Transverse modes obey v_t = nu Lap v; for nu < 0 "
            f"that is the backward heat equation, a mode of wavenumber k grows like exp(|nu| k^2 t) without "
            f"bound in k, so the solution does not depend continuously on the data (Hadamard); nu = 0 "
            f"leaves them undamped and the model without its viscous term")
    if nu + lam <= 0:
        raise IllPosed(
            f"nu + lam = {nu + lam!r} (nu = {nu!r}, lam = {lam!r}): ill-posed, must be > 0 (m^2/s). "
            f"Longitudinal modes obey v_t = (nu + lam) Lap v; for nu + lam < 0 they grow like "
            f"exp(|nu + lam| k^2 t) without bound in k (backward heat equation). lam < 0 itself is "
            f"allowed while nu + lam > 0")


def symbol_radius(nu: float, lam: float, hx: float, hy: float | None = None, n_theta: int = 129) -> float:
    """Spectral radius (1/s) of the periodic discrete nu Lap + lam grad div (1D if hy is None)."""
    tx = np.linspace(0.0, math.pi, n_theta)
    if hy is None:
        return float(np.max((nu + lam) * 4.0 * np.sin(tx / 2) ** 2 / hx**2))
    TX, TY = np.meshgrid(tx, tx, indexing="ij")
    sx = 4.0 * np.sin(TX / 2) ** 2 / hx**2
    sy = 4.0 * np.sin(TY / 2) ** 2 / hy**2
    c = np.sin(TX) * np.sin(TY) / (hx * hy)
    mean, rad = 0.5 * (sx + sy), np.sqrt(0.25 * (sx - sy) ** 2 + c**2)
    eig = np.maximum(np.abs(nu * (sx + sy) + lam * (mean + rad)), np.abs(nu * (sx + sy) + lam * (mean - rad)))
    return float(eig.max())


def wall_stiffening(nu: float, h: float, k: float) -> float:
    """Extra spectral radius (1/s) of a Navier wall with coefficient k (1/m), see the module doc."""
    if not (k > 0) or math.isinf(k):
        return 0.0
    return 2.0 * nu * (math.sqrt(1.0 + (h * k) ** 2) - 1.0) / h**2


def wall_radius(nu: float, lam: float, h: float, bcs) -> float:
    """Spectral radius (1/s) of nu Lap + lam grad div with wall conditions ``bcs`` on a PROXY^2
    grid of spacing h (the wall and corner modes; see the module doc)."""


    L = vector_operator(Grid2D(PROXY, PROXY, h * (PROXY - 1), h * (PROXY - 1)), bcs, nu, lam)
    return float(np.max(np.abs(eigs(L, k=1, which="LM", tol=1e-10, return_eigenvectors=False))))


@dataclass(frozen=True)
class Limit:
    name: str
    dt_max: float  # s
    detail: str


@dataclass(frozen=True)
class StabilityReport:
    """The limits for a given step; ``margin`` = dt / dt_max (> 1: above the limit by that factor)."""

    integrator: str
    dt: float | None
    dt_max: float  # s, for ``integrator``
    dt_max_explicit: float  # s, for the explicit scheme (``integrator``, or forward Euler for imex)
    limiting_term: str
    ill_posed: bool
    stable: bool | None
    margin: float | None
    message: str
    limits: tuple = ()
    extras: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["limits"] = [asdict(x) for x in self.limits]
        return d


def analyse(nu: float, lam: float, hx: float, hy: float | None = None, *, integrator: str = "euler",
            dt: float | None = None, radius: float | None = None, k_slip: float = 0.0, speed: float = 0.0,
            omega: float | None = None, extras: dict | None = None, bcs=None,
            imex_limits: tuple = ()) -> StabilityReport:
    """Limits for the discrete problem (see the module doc). ``radius``: the operator's spectral
    radius if the caller has it (1D, radial); ``speed``: the largest advecting (+ sound) speed;
    ``omega``: the forcing frequency (rad/s) or None; ``bcs``: the 2D wall conditions (VectorBCs),
    None for periodic; ``k_slip``: a 1D Navier wall's coefficient; ``imex_limits``: further Limits
    that apply to the imex integrator only. Ill-posed coefficients raise."""
    check_integrator(integrator)
    check_well_posed(nu, lam)
    h_min = hx if hy is None else min(hx, hy)
    if radius is None:
        radius = symbol_radius(nu, lam, hx, hy)
        if hy is None:
            radius += wall_stiffening(nu, hx, k_slip)
        elif bcs is not None and not bcs.is_periodic:
            if abs(hx - hy) > 1e-12 * hx:
                raise ContinuumInputError(f"dx = {hx!r}, dy = {hy!r}: walls need equal spacings")
            radius = max(radius, wall_radius(nu, lam, hx, bcs))
    speed_h = speed / hx + (0.0 if hy is None else speed / hy)

    def limits_for(method: str) -> list[Limit]:
        out = []
        if method != "imex":
            out.append(Limit("diffusion", REAL_STABILITY[method] / radius,
                             f"spectral radius {radius:.4g} 1/s of nu Lap + lam grad div as discretised "
                             f"(nu = {nu:g}, lam = {lam:g}, h = {h_min:g}); {method} is stable for dt rho <= "
                             f"{REAL_STABILITY[method]:.4g}"))
        if speed_h > 0:
            if method == "euler":
                out.append(Limit("advective CFL", min(1.0 / speed_h, 2.0 * nu / speed**2),
                                 f"speed {speed:g}: dt <= h/V and, for central differences with forward "
                                 f"Euler, dt <= 2 nu / V^2"))
            else:
                c = IMAG_STABILITY[method] if method != "imex" else IMEX_CFL
                out.append(Limit("advective CFL", c / speed_h, f"speed {speed:g}: dt <= {c:.4g} h / V"))
        if method == "imex":
            out.extend(imex_limits)
        if omega:
            period = 2.0 * math.pi / omega
            out.append(Limit("forcing period", period / STEPS_PER_PERIOD,
                             f"period {period:.4g} s resolved by at least {STEPS_PER_PERIOD} steps"))
        return out

    limits = limits_for(integrator)
    explicit = integrator if integrator != "imex" else "euler"
    exp_limits = limits_for(explicit)
    dt_max_explicit = min(x.dt_max for x in exp_limits)
    if limits:
        worst = min(limits, key=lambda x: x.dt_max)
        dt_max, limiting = worst.dt_max, worst.name
    else:
        dt_max, limiting = math.inf, "none"
    if dt is None:
        stable, margin = None, None
        message = f"{integrator}: dt_max = {dt_max:.4g} s, limited by {limiting}"
    else:
        margin = dt / dt_max
        stable = margin <= 1.0
        if stable and margin == 0:
            message = f"{integrator}: dt = {dt:.4g} s is stable (no stability limit applies)"
        elif stable:
            message = (f"{integrator}: dt = {dt:.4g} s is stable, {1 / margin:.3g} x below the "
                       f"{limiting} limit {dt_max:.4g} s")
        else:
            message = (f"{integrator}: dt = {dt:.4g} s exceeds the {limiting} limit {dt_max:.4g} s "
                       f"by a factor {margin:.3g}")
    if integrator == "imex":
        message += f"; an explicit ({explicit}) step would need dt <= {dt_max_explicit:.4g} s"
    return StabilityReport(integrator, dt, dt_max, dt_max_explicit, limiting, False, stable, margin, message,
                           tuple(limits), dict(extras or {}))


def ill_posed_report(exc: ContinuumInputError, integrator: str, dt: float | None) -> StabilityReport:
    """The report for refused coefficients (for ``dcw stability --json``)."""
    return StabilityReport(integrator, dt, 0.0, 0.0, "ill-posed", True, False, None, str(exc))


def choose_dt(report: StabilityReport, dt: float | None, t_end: float, adapt: bool, safety: float = 0.9):
    """The step to run with: ``dt`` if stable; else refuse (ContinuumInputError naming the limit)
    or, with ``adapt``, the limit times ``safety``. ``dt`` None means ``safety`` x the limit.
    With no limit at all (imex on a purely diffusive problem) dt = t_end / 200.
    The step is then shortened so that t_end is a whole number of steps. Returns (dt, n_steps)."""
    if dt is not None and not (dt > 0 and math.isfinite(dt)):
        raise ContinuumInputError(f"dt = {dt!r}: must be a positive finite time step (s)")
    if not (t_end >= 0 and math.isfinite(t_end)):
        raise ContinuumInputError(f"t_end = {t_end!r}: must be >= 0 and finite (s)")
    if dt is None:
        dt = safety * report.dt_max
    elif dt > report.dt_max:
        if not adapt:
            raise StepRefused(f"dt refused: {report.message} (margin {report.margin:.3g}); "
                                      f"use a smaller dt, --adapt, or --integrator imex")
        dt = safety * report.dt_max
    if not math.isfinite(dt):  # no limit at all (implicit diffusion, nothing explicit): accuracy decides
        dt = t_end / IMPLICIT_STEPS if t_end > 0 else 1.0
    if t_end == 0:
        return dt, 0
    n = max(1, math.ceil(t_end / dt - 1e-9))
    return t_end / n, n
