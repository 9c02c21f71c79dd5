"""Flow down a vertical tube: (28) reduced to the axial velocity w(r, t) with u = v = 0 (SI units).

    w_t = -g + nu (1/r) d/dr (r dw/dr),    0 <= r <= R,    dw/dr(0) = 0 (regularity),

with the wall condition (29) w(R) = -w_inf or, if ``k`` is given, the Navier slip (40)
dw/dr(R) = -k w(R) on a wall at rest. The steady exact solution is (31) (``continuum.exact``);
the discrete radial operator is exact for it, so the steady solve reproduces it to round-off.
Time marching starts from the plug w = -w_inf (Dirichlet) or w = 0 (Navier); the default t_end
(None) is the time for the slowest mode to decay by e^-30: 30 R^2 / (j_{0,1}^2 nu) (Dirichlet) or
30 / (nu mu_1^2 / R^2) with mu_1 the first root of mu J_1(mu) = k R J_0(mu) (Navier).
k = 0 (free slip) has no steady state: the column free-falls; it is refused for the steady solve.
With t_end given (and the wall condition (29)), the error is against the exact start-up flow
(``transient_exact``: (31) plus its Bessel series) at t_end; ``dt`` sets the step (s) of a time-marching run.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special
from scipy.sparse.linalg import eigs

from continuum import exact
from continuum.bc import BC, navier
from continuum.errors import ContinuumInputError
from continuum.grid import RadialGrid, check_points
from continuum.integrators import AffineSystem, integrate, steady_solve
from continuum.operators import radial_laplacian
from continuum.problems import Solution, check_number, march_1d, params_dict, relative_max_error, steps_1d
from continuum.stability import analyse, check_well_posed

NAME = "tube"
DEFAULT_INTEGRATOR = "steady"
DEFAULT_GRID = 64
#: ``continuum.tolerance``'s rule for ``--tol``: the steady profile's interpolation error (:func:`steady_parabola`)
TOLERANCE_RULE = "steady"


@dataclass(frozen=True)
class Params:
    nu: float = 0.01  # m^2/s
    g: float = 9.81  # m/s^2
    R: float = 0.01  # m
    w_inf: float = 0.1  # m/s, wall speed of (29) (downwards)
    k: float | None = None  # 1/m; None: Dirichlet (29); else Navier slip (40)
    t_end: float | None = None  # s, for time marching; None: until steady (see module doc)
    dt: float | None = None  # s, time step; None: 0.9 x the integrator's limit

    def __post_init__(self):
        check_well_posed(check_number("nu", self.nu, None, None, unit="m^2/s"))
        check_number("g", self.g, 0, None, lo_open=False, unit="m/s^2")
        check_number("R", self.R, 0, None, unit="m")
        check_number("w_inf", self.w_inf, None, None, unit="m/s")
        check_number("k", self.k, 0, None, lo_open=False, unit="1/m", allow_none=True)
        check_number("t_end", self.t_end, 0, None, lo_open=False, unit="s", allow_none=True)
        check_number("dt", self.dt, 0, None, unit="s", allow_none=True)

    @property
    def wall(self) -> BC:
        return BC("dirichlet", -self.w_inf) if self.k is None else navier(self.k)


def steady_parabola(p: Params) -> tuple[float, float, float]:
    """(L, u'', max|u|) of the steady profile (m, 1/(m s), m/s): L = R, w'' = g / (2 nu), and |w| is
    largest at the axis or at the wall (w = g (r^2 - R^2) / (4 nu) + the wall's velocity)."""
    wall = -p.w_inf if p.k is None else -p.g * p.R / (2.0 * p.nu * p.k)
    return p.R, p.g / (2.0 * p.nu), max(abs(wall - p.g * p.R**2 / (4.0 * p.nu)), abs(wall))


def _slowest_rate(p: Params) -> float:
    if p.k is None or math.isinf(p.k):
        mu = special.jn_zeros(0, 1)[0]
    elif p.k == 0:
        return 0.0
    else:
        kr = p.k * p.R
        mu = optimize.brentq(lambda m: m * special.j1(m) - kr * special.j0(m), 1e-9, special.jn_zeros(0, 1)[0])
    return p.nu * mu**2 / p.R**2


def transient_exact(p: Params, r, t: float, modes: int = 200):
    """w(r, t) (m/s) of the start-up flow from the plug w = -w_inf under the wall condition (29):
    (31) plus sum_n (g R^2 / 4 nu) 8 J0(j_n r/R) / (j_n^3 J1(j_n)) exp(-nu j_n^2 t / R^2), the Bessel
    series of (R^2 - r^2) (j_n the zeros of J0). None for a Navier wall (no closed form here)."""
    if p.k is not None:
        return None
    r = np.asarray(r, dtype=float)
    j = special.jn_zeros(0, modes)
    coef = 8.0 / (j**3 * special.j1(j)) * np.exp(-p.nu * j**2 * t / p.R**2)
    series = special.j0(np.outer(r / p.R, j)) @ coef
    return exact.tube_steady(r, p.nu, p.g, p.R, p.w_inf) + p.g * p.R**2 / (4.0 * p.nu) * series


def _system(p: Params, n: int):
    grid = RadialGrid(check_points("grid", n), p.R)
    A, b = radial_laplacian(grid, p.wall)
    A = p.nu * A
    b = p.nu * b
    held = np.zeros(n, dtype=bool)
    held[-1] = p.wall.held
    r = grid.r
    # 2 pi r dr; the axis node carries the disc of radius h/2: pi h^2/4 = 2 pi (h/8) h
    w = np.full(n, 2.0 * math.pi * grid.h) * np.maximum(r, grid.h / 8)
    sys_ = AffineSystem(A, b, held, w, forcing=lambda t: np.full(n, -p.g))
    return grid, sys_


#: The stability analysis builds the radial operator on the grid (its spectral radius by Arnoldi),
#: so its memory grows with the grid like a solve's.
STABILITY_BUILDS_OPERATOR = True


def stability(p: Params, integrator: str = "ssprk3", grid: int = DEFAULT_GRID, dt: float | None = None):
    g, sys_ = _system(p, grid)

    radius = float(abs(eigs(sys_.A, k=1, which="LM", return_eigenvectors=False)[0])) if grid > 3 else \
        float(np.max(np.abs(np.linalg.eigvals(sys_.A.toarray()))))
    return analyse(p.nu, 0.0, g.h, integrator=integrator, dt=dt, radius=radius)


def _march(p: Params, integrator: str, grid: int, adapt: bool):
    return march_1d(p, integrator, grid, adapt, stability, _slowest_rate(p), 1.0)


def unknowns(p: Params, grid: int = DEFAULT_GRID) -> int:
    """Grid unknowns of a solve (w at each node), without allocating them."""
    return check_points("grid", grid)


def steps(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False) -> int:
    """Time steps ``solve`` takes (0 for the steady solve)."""
    return steps_1d(_march, p, integrator or DEFAULT_INTEGRATOR, grid, adapt)


def solve(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False) -> Solution:
    integrator = integrator or DEFAULT_INTEGRATOR
    g, sys_ = _system(p, grid)
    r = g.r
    exact_w = exact.tube_steady(r, p.nu, p.g, p.R, p.w_inf, p.k) if p.k != 0 else None
    extras = {}
    if integrator == "steady":
        if p.k == 0:
            raise ContinuumInputError("k = 0 (free slip): the column free-falls, there is no steady state; "
                                      "give k > 0, leave k unset for (29), or time-march with --integrator")
        t0 = time.perf_counter()
        w = steady_solve(sys_.A, sys_.b - p.g * (~sys_.held), sys_.held, np.where(sys_.held, -p.w_inf, 0.0))
        wall, dt, n_steps, verdict, t_end = time.perf_counter() - t0, None, 0, "ok", None
    else:
        t_end, rep, dt, n = _march(p, integrator, grid, adapt)
        w0 = np.full(grid, -p.w_inf if p.k is None else 0.0)
        res = integrate(sys_, w0, dt, n, integrator)
        w, wall, n_steps, verdict = res.u, res.wall_time_s, res.n_steps, res.verdict
        extras["stability"] = rep.as_dict()
    err = relative_max_error(w, exact_w) if exact_w is not None and (integrator == "steady" or p.t_end is None) else None
    if integrator != "steady" and p.t_end is not None and p.k is None:
        exact_w = transient_exact(p, r, t_end)  # the start-up flow at t_end
        err = relative_max_error(w, exact_w)
    if exact_w is not None:
        extras["max_abs_difference_from_31"] = float(np.max(np.abs(w - exact_w)))
    extras["w_wall"] = float(w[-1])
    extras["t_end"] = t_end
    return Solution(NAME, params_dict(p), integrator, dt, n_steps, wall, verdict, err,
                    {"r": r}, {"w": w, **({"w_exact": exact_w} if exact_w is not None else {})}, extras)
