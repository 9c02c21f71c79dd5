"""Fully developed flow down an inclined plane: u(y, t) of (32) on 0 <= y <= h (SI units).

    u_t = g sin(theta) + nu u_yy,   u'(h) = 0 (the free surface (35)),   u'(0) = k u(0) (base),

the base condition being (36) read with u_inf = u(0): the Navier slip (40) with the outward normal
-y of the base. The depth h is given, u_inf is an output, and (38) h = k nu u_inf/(g sin theta) then
holds identically. (Two Neumann conditions, i.e. (36) with u_inf a given constant, or k = 0, would
leave the steady solution undetermined up to a constant and the transient drifting at
du/dt = g sin(theta): refused for the steady solve.) The exact solution is (37)
(``continuum.exact``); the three-point stencil with ghost nodes reproduces it to round-off.

theta -> 0: at a given depth u_inf -> 0; the depth (38) for a given u_inf diverges (reported as
inf, never an overflow). theta must lie in (0, 90) degrees.
With t_end given, the error is against the exact start-up flow from rest (``transient_exact``:
(37) plus its series in the Robin-Neumann modes) at t_end; ``dt`` sets the step (s) of a time-marching run.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from continuum import exact
from continuum.bc import BC, navier
from continuum.errors import ContinuumInputError
from continuum.grid import Grid1D, check_points
from continuum.integrators import AffineSystem, integrate, steady_solve
from continuum.operators import second_derivative
from continuum.problems import Solution, check_number, march_1d, params_dict, relative_max_error, steps_1d
from continuum.stability import analyse, check_well_posed, wall_stiffening

NAME = "inclined"
DEFAULT_INTEGRATOR = "steady"
DEFAULT_GRID = 64
#: ``continuum.tolerance``'s rule for ``--tol``: the steady profile's interpolation error (:func:`steady_parabola`)
TOLERANCE_RULE = "steady"


@dataclass(frozen=True)
class Params:
    nu: float = 1e-3  # m^2/s
    g: float = 9.81  # m/s^2
    theta_deg: float = 25.0  # degrees, in (0, 90)
    k: float = 500.0  # 1/m, base slip coefficient of (36)/(40)
    h: float = 0.02  # m, depth of the flowing layer
    t_end: float | None = None  # s, time marching; None: until steady (slowest mode / e^30)
    dt: float | None = None  # s, time step; None: 0.9 x the integrator's limit

    def __post_init__(self):
        check_well_posed(check_number("nu", self.nu, None, None, unit="m^2/s"))
        check_number("g", self.g, 0, None, unit="m/s^2")
        check_number("theta_deg", self.theta_deg, 0, 90, unit="degrees")
        check_number("k", self.k, 0, None, lo_open=False, unit="1/m")
        check_number("h", self.h, 0, None, unit="m")
        check_number("t_end", self.t_end, 0, None, lo_open=False, unit="s", allow_none=True)
        check_number("dt", self.dt, 0, None, unit="s", allow_none=True)

    @property
    def base(self) -> BC:
        return navier(self.k)


def _system(p: Params, n: int):
    grid = Grid1D(check_points("grid", n), p.h)
    A, b = second_derivative(grid, p.base, BC("neumann"))
    held = np.zeros(n, dtype=bool)
    held[0] = p.base.held
    s = p.g * math.sin(math.radians(p.theta_deg))
    sys_ = AffineSystem(p.nu * A, p.nu * b, held, np.full(n, grid.h), forcing=lambda t: np.full(n, s))
    return grid, sys_


@functools.lru_cache(maxsize=16)  # a ladder of runs asks for the same roots each time
def _roots(p: Params, modes: int) -> np.ndarray:
    """mu_n, n = 1..modes: the roots of mu tan(mu) = k h, one in each ((n-1) pi, (n-1) pi + pi/2)."""
    kh = p.k * p.h
    return np.array([optimize.brentq(lambda m: m * math.sin(m) - kh * math.cos(m), (n - 1) * math.pi + 1e-12,
                                     (n - 1) * math.pi + math.pi / 2 - 1e-12) for n in range(1, modes + 1)])


@functools.lru_cache(maxsize=4)
def _gauss_legendre(n: int):
    """Nodes and weights on [-1, 1] (an eigenvalue problem of size n: made once)."""
    return np.polynomial.legendre.leggauss(n)


def transient_exact(p: Params, y, t: float, modes: int = 100):
    """u(y, t) (m/s) of the start-up flow from rest: (37) minus sum_n c_n cos(mu_n (h - y)/h)
    exp(-nu mu_n^2 t / h^2), the modes of the Neumann surface and the Robin base (mu tan mu = k h),
    c_n the projections of (37) on them (Gauss-Legendre, exact for these smooth integrands).
    None for k = 0 (no steady state)."""
    if p.k <= 0:
        return None
    y = np.asarray(y, dtype=float)
    mu = _roots(p, modes)
    xq, wq = _gauss_legendre(600)
    yq, wq = 0.5 * p.h * (xq + 1.0), 0.5 * p.h * wq
    phi_q = np.cos(np.outer((p.h - yq) / p.h, mu))
    steady_q = exact.inclined_steady(yq, p.nu, p.g, p.theta_deg, p.k, p.h)
    c = (wq * steady_q) @ phi_q / ((wq[:, None] * phi_q**2).sum(axis=0))
    decay = np.exp(-p.nu * mu**2 * t / p.h**2)
    return exact.inclined_steady(y, p.nu, p.g, p.theta_deg, p.k, p.h) - np.cos(np.outer((p.h - y) / p.h, mu)) @ (c * decay)


def steady_parabola(p: Params) -> tuple[float, float, float]:
    """(L, u'', max|u|) of the steady profile (m, 1/(m s), m/s): L = h, u'' = -g sin(theta) / nu, and
    u' = 0 at the surface, so the extremes of |u| lie at the ends."""
    s = p.g * math.sin(math.radians(p.theta_deg))
    ends = exact.inclined_steady(np.array([0.0, p.h]), p.nu, p.g, p.theta_deg, p.k, p.h)
    return p.h, -s / p.nu, float(np.max(np.abs(ends)))


def _slowest_rate(p: Params) -> float:
    """nu mu^2/h^2, mu the first root of mu tan(mu) = k h (Robin base, Neumann surface)."""
    kh = p.k * p.h
    if kh == 0:
        return 0.0
    if math.isinf(kh):
        return p.nu * (math.pi / 2) ** 2 / p.h**2
    mu = optimize.brentq(lambda m: m * math.sin(m) - kh * math.cos(m), 1e-12, math.pi / 2 - 1e-15)
    return p.nu * mu**2 / p.h**2


def stability(p: Params, integrator: str = "ssprk3", grid: int = DEFAULT_GRID, dt: float | None = None):
    h = Grid1D(check_points("grid", grid), p.h).h
    radius = p.nu * 4.0 / h**2 + wall_stiffening(p.nu, h, p.k)
    return analyse(p.nu, 0.0, h, integrator=integrator, dt=dt, radius=radius)


def _march(p: Params, integrator: str, grid: int, adapt: bool):
    return march_1d(p, integrator, grid, adapt, stability, _slowest_rate(p), p.h**2 / p.nu)


def unknowns(p: Params, grid: int = DEFAULT_GRID) -> int:
    """Grid unknowns of a solve (u at each node), without allocating them."""
    return check_points("grid", grid)


def steps(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False) -> int:
    """Time steps ``solve`` takes (0 for the steady solve)."""
    return steps_1d(_march, p, integrator or DEFAULT_INTEGRATOR, grid, adapt)


def solve(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False) -> Solution:
    integrator = integrator or DEFAULT_INTEGRATOR
    g, sys_ = _system(p, grid)
    y = g.x
    s = p.g * math.sin(math.radians(p.theta_deg))
    steady_exists = p.k > 0
    exact_u = exact.inclined_steady(y, p.nu, p.g, p.theta_deg, p.k, p.h) if steady_exists else None
    extras = {}
    if integrator == "steady":
        if not steady_exists:
            raise ContinuumInputError(
                "k = 0: both conditions are Neumann (u'(0) = 0, u'(h) = 0), so the steady problem has no "
                "solution (g sin(theta) is not balanced) and the transient drifts at du/dt = g sin(theta); "
                "give k > 0, or time-march with --integrator")
        t0 = time.perf_counter()
        u = steady_solve(sys_.A, sys_.b + s * (~sys_.held), sys_.held, np.zeros(grid))
        wall, dt, n_steps, verdict, t_end = time.perf_counter() - t0, None, 0, "ok", None
    else:
        t_end, rep, dt, n = _march(p, integrator, grid, adapt)
        res = integrate(sys_, np.zeros(grid), dt, n, integrator)
        u, wall, n_steps, verdict = res.u, res.wall_time_s, res.n_steps, res.verdict
        extras["stability"] = rep.as_dict()
        if not steady_exists:
            extras["mean_acceleration"] = float(np.mean(u) / t_end) if t_end > 0 else None
    err = relative_max_error(u, exact_u) if exact_u is not None and (integrator == "steady" or p.t_end is None) else None
    if integrator != "steady" and p.t_end is not None and steady_exists:
        exact_u = transient_exact(p, y, t_end)  # the start-up flow at t_end
        err = relative_max_error(u, exact_u)
    u_inf = float(u[0])
    extras.update({
        "u_inf": u_inf,
        "u_inf_exact": exact.inclined_u_inf(p.nu, p.g, p.theta_deg, p.k, p.h) if steady_exists else None,
        "depth_from_38": exact.inclined_depth(p.nu, p.g, p.theta_deg, p.k, u_inf) if steady_exists else None,
        "t_end": t_end,
    })
    return Solution(NAME, params_dict(p), integrator, dt, n_steps, wall, verdict, err,
                    {"y": y}, {"u": u, **({"u_exact": exact_u} if exact_u is not None else {})}, extras)
