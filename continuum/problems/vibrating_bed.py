"""The vibrated bed of Section 7 in the paper's dimensionless units (as Figures 7-8 use them).

Units: lengths in units of the box (the paper's 0 <= x, y <= 2), times such that omega = 2 and
a = 1 are the Figure-7 values, velocities in length/time, g in length/time^2 (g = 1 by default:
the acceleration unit). k is in 1/length (the paper's k made dimensionless with the space step is
k * dx). Two forms (``form``):

``paper``: (49) with (50) exactly as printed, in the container frame (47)-(48):
    v_t = nu Lap v + lam grad div v + a omega cos(omega t) v_y - alpha (v.grad) v + a omega^2 sin(omega t) e_y,
    bottom: v2 = 0, dv1/dy + k v1 = 0;  top: v2 = 0, dv1/dy = 0;
    left:   v1 = 0, dv2/dx + k v2 = 0;  right: v1 = 0, dv2/dx + k v2 = 0.
  Read against (40) (dv_T/dn = -k v_T, n the outward normal), the bottom and left conditions are
  anti-slip, dv_T/dn = +k v_T, and the right one Navier slip; the top is free slip. An anti-slip
  wall admits the boundary-layer mode v_T ~ e^{-k d} (d the distance to the wall) that grows at
  nu k^2 in the continuum and at 2 nu (sqrt(1 + dx^2 k^2) - 1)/dx^2 on the grid, so this form
  grows: the run detects it, measures the rate and compares it with the leading eigenvalue of the
  linear operator nu Lap + lam grad div with these conditions (``linear_growth_rate``). That is a
  property of the printed model, reported with verdict ``grows``, not a crash.

``consistent``: the paper's full system (27) with continuity (23) and the equation of state (24),
  in the container frame (relative velocity; every wall at rest in that frame):
    v_t = nu Lap v + lam grad div v - alpha (v.grad) v - (1/rho) grad p + (-g + a omega^2 sin(omega t)) e_y,
    rho_t = -div(rho v),   p = A rho^gamma (A = eos_A, gamma = eos_exponent > 1),
    Navier slip (40) with outward normals on the bottom, left and right walls (coefficient k), free
    slip on the top (as (50) prints it), zero normal velocity on all four;
    initial density hydrostatic under g with rho = 1 at the top.

Every difference between the forms, by equation number:
  1. (49) keeps the frame-velocity term a omega cos(omega t) v_y from (48) *and* adds the inertial
     force a omega^2 sin(omega t): the first belongs to the absolute velocity written in moving
     coordinates, the second to the relative velocity; using both counts the frame twice.
     consistent: relative velocity, inertial force only.
  2. (49) has no gravity although Section 7 names it the only body force; consistent: -g e_y.
  3. (50) bottom and left walls: anti-slip sign (above); consistent: Navier slip (40) everywhere.
  4. (50) prints v2 = 0 on the bottom, which with the frame term of (49) (absolute velocity)
     should be a omega cos(omega t); consistent: 0 is right for the relative velocity.
  5. (49) has no pressure at all; (27) prints "+(1/rho) grad p", which with (23)-(24) linearises
     to rho_tt = -c^2 Lap rho (c^2 = A gamma rho^(gamma-1)): a mode of wavenumber k grows like
     e^{c k t}, without bound in k, so that system is ill-posed (Hadamard). consistent: the
     pressure force -(1/rho) grad p, giving sound waves of speed c.
  6. (49) has the coefficient alpha on the convective terms; (27) has 1. ``alpha_conv`` applies
     to both forms (default 1, which is (27)).
Defaults the paper does not give: k = 5 (the anti-slip boundary layer then outgrows the damping
along the wall: the printed form grows), alpha_conv = 1, t_end = one forcing period 2 pi/omega,
eos_A = 10, eos_exponent = 2, g = 1, v0 = 0.5 (the initial speed scale), init = multi_vortex:4.
The paper's resolution (dx = 0.001, dt = 1e-5, a 2001^2 grid) is analysed with ``stability`` only.
Initial conditions: ``multi_vortex:N`` is the stream function sin(m pi x/W) sin(n pi y/H) with
m n = N cells (the most nearly square factorisation); ``random:SEED`` a divergence-free field from
random coefficients of those modes with m, n <= 6. Both vanish in the normal direction at walls.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import eigs

from continuum.bc import BC, VectorBCs, navier
from continuum.errors import ContinuumInputError
from continuum.grid import Grid1D, Grid2D, check_points
from continuum.integrators import integrate
from continuum.operators import vector_operator
from continuum.problems import Solution, check_choice, check_number, params_dict
from continuum.stability import Limit, analyse, check_well_posed, choose_dt
from continuum.system2d import Field2DSystem

NAME = "vibrating_bed"
DEFAULT_INTEGRATOR = "imex"
DEFAULT_GRID = 65
FORMS = ("paper", "consistent")


@dataclass(frozen=True)
class Params:
    nu: float = 0.3
    lam: float = 1.0
    omega: float = 2.0
    a: float = 1.0
    alpha_conv: float = 1.0
    k: float = 5.0
    width: float = 2.0
    height: float = 2.0
    dx: float | None = None  # None: width / (grid - 1)
    dt: float | None = None  # None: 0.9 x the limit of the integrator
    t_end: float | None = None  # None: one forcing period
    form: str = "paper"
    eos_A: float = 10.0
    eos_exponent: float = 2.0
    g: float = 1.0
    init: str = "multi_vortex:4"
    v0: float = 0.5

    def __post_init__(self):
        check_number("nu", self.nu, None, None)
        check_number("lam", self.lam, None, None)
        check_well_posed(self.nu, self.lam)
        check_number("omega", self.omega, 0, None, unit="(dimensionless, 1/time)")
        check_number("a", self.a, 0, None, lo_open=False)
        check_number("alpha_conv", self.alpha_conv, 0, None, lo_open=False)
        check_number("k", self.k, 0, None, lo_open=False, unit="(1/length; 0 is free slip)")
        check_number("width", self.width, 0, None)
        check_number("height", self.height, 0, None)
        check_number("dx", self.dx, 0, None, allow_none=True)
        check_number("dt", self.dt, 0, None, allow_none=True)
        check_number("t_end", self.t_end, 0, None, lo_open=False, allow_none=True)
        check_choice("form", self.form, FORMS)
        check_number("eos_A", self.eos_A, 0, None)
        check_number("eos_exponent", self.eos_exponent, 1, None, unit="(the omega > 1 of (24))")
        check_number("g", self.g, 0, None, lo_open=False)
        check_number("v0", self.v0, 0, None, lo_open=False)
        parse_init(self.init)

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega

    @property
    def t_stop(self) -> float:
        return self.period if self.t_end is None else self.t_end


def parse_init(spec: str) -> tuple[str, int]:
    kind, _, arg = str(spec).partition(":")
    if kind not in ("multi_vortex", "random") or not arg.strip().isdigit():
        raise ContinuumInputError(f"init = {spec!r}: must be multi_vortex:N (N >= 1) or random:SEED (SEED >= 0)")
    n = int(arg)
    if kind == "multi_vortex" and n < 1:
        raise ContinuumInputError(f"init = {spec!r}: multi_vortex needs N >= 1")
    return kind, n


def grid_for(p: Params, grid: int) -> Grid2D:
    """The grid: spacing dx if given, else ``grid`` points across the width; height a whole number of dx."""
    gx = Grid1D.with_spacing(p.width, p.dx) if p.dx is not None else Grid1D(check_points("grid", grid), p.width)
    gy = Grid1D.with_spacing(p.height, gx.h)
    return Grid2D(gx.n, gy.n, p.width, p.height)


def spacing(p: Params, grid: int) -> float:
    """dx without building anything (for the stability analysis of huge grids)."""
    if p.dx is not None:
        return p.dx
    return p.width / (check_points("grid", grid) - 1)


def wall_conditions(p: Params) -> VectorBCs:
    if p.form == "paper":
        return VectorBCs.walls(left=BC("antislip", k=p.k), right=navier(p.k), bottom=BC("antislip", k=p.k),
                               top=navier(0.0))
    return VectorBCs.walls(left=navier(p.k), right=navier(p.k), bottom=navier(p.k), top=navier(0.0))


def hydrostatic_density(p: Params, y):
    """rho(y) with dp/dy = -rho g, p = A rho^gamma, rho(height) = 1."""
    gam = p.eos_exponent
    return (1.0 + (gam - 1.0) * p.g * (p.height - np.asarray(y)) / (gam * p.eos_A)) ** (1.0 / (gam - 1.0))


def sound_speed_max(p: Params) -> float:
    rho = float(hydrostatic_density(p, 0.0))
    return math.sqrt(p.eos_A * p.eos_exponent * rho ** (p.eos_exponent - 1.0))


def antislip_rates(p: Params, h: float) -> dict:
    """Growth rate of the anti-slip boundary-layer mode: continuum nu k^2 and on the grid."""
    return {"antislip_growth_rate_continuum": p.nu * p.k**2,
            "antislip_growth_rate_grid": 2.0 * p.nu * (math.sqrt(1.0 + (h * p.k) ** 2) - 1.0) / h**2}


def stability(p: Params, integrator: str = DEFAULT_INTEGRATOR, grid: int = DEFAULT_GRID, dt: float | None = None):
    h = spacing(p, grid)
    speed = p.alpha_conv * (p.v0 + p.a * p.omega)
    extras = {"dx": h, "grid_points": (round(p.width / h) + 1) * (round(p.height / h) + 1)}
    imex_limits = ()
    if p.form == "paper":
        speed += p.a * p.omega
        extras.update(antislip_rates(p, h))
        # the implicit mu Lap (mu = max(nu, nu + lam), ``continuum.system2d``) carries the anti-slip
        # mode at the rate 2 mu (sqrt(1 + h^2 k^2) - 1)/h^2; the explicit remainder takes it back.
        # SBDF2 then needs dt times that rate small: 0.25 (0.93 failed, 0.6 ran, at nu = 2, lam = 20, 33^2)
        mu = max(p.nu, p.nu + p.lam)
        rate = 2.0 * mu * (math.sqrt(1.0 + (h * p.k) ** 2) - 1.0) / h**2
        if rate > 0:
            imex_limits = (Limit("implicit anti-slip mode", 0.25 / rate,
                                 f"the implicit Laplacian (mu = {mu:g}) grows the anti-slip mode at {rate:.4g}; "
                                 f"dt <= 0.25 / rate"),)
    else:
        c = sound_speed_max(p)
        speed += c
        extras["sound_speed_max"] = c
    return analyse(p.nu, p.lam, h, h, integrator=integrator, dt=dt if dt is not None else p.dt,
                   speed=speed, omega=p.omega, extras=extras, bcs=wall_conditions(p), imex_limits=imex_limits)


def initial_velocity(p: Params, g: Grid2D) -> np.ndarray:
    X, Y = g.mesh()
    W, H = p.width, p.height
    kind, n = parse_init(p.init)

    def mode(m, q):
        sx, cx = np.sin(m * math.pi * X / W), np.cos(m * math.pi * X / W)
        sy, cy = np.sin(q * math.pi * Y / H), np.cos(q * math.pi * Y / H)
        return np.stack([(q * math.pi / H) * sx * cy, -(m * math.pi / W) * cx * sy])

    if kind == "multi_vortex":
        m = max(d for d in range(1, int(math.isqrt(n)) + 1) if n % d == 0)
        v = mode(n // m, m)
    else:
        rng = np.random.default_rng(n)
        v = sum(rng.standard_normal() * mode(m, q) / (m * m + q * q) for m in range(1, 7) for q in range(1, 7))
    vmax = float(np.max(np.hypot(v[0], v[1])))
    # the continuum modes' own scale: a grid whose nodes are all zeros of the modes samples only the
    # round-off of sin(k pi) (1e-16 of it), which must stay zero, not be blown up to v0
    scale = math.pi * max(1.0 / W, 1.0 / H) * (1.0 if kind == "multi_vortex" else 6.0)
    return v * (p.v0 / vmax if vmax > 1e-12 * scale else 0.0)


def build(p: Params, grid: int = DEFAULT_GRID, upwind: bool = False):
    """(grid, system, initial padded state)."""
    g = grid_for(p, grid)
    bcs = wall_conditions(p)
    a, w = p.a, p.omega
    if p.form == "paper":
        sys_ = Field2DSystem(g, bcs, p.nu, p.lam, p.alpha_conv, frame=lambda t: a * w * math.cos(w * t),
                             body=lambda t: (0.0, a * w * w * math.sin(w * t)), upwind=upwind)
        fields = initial_velocity(p, g)
    else:
        sys_ = Field2DSystem(g, bcs, p.nu, p.lam, p.alpha_conv,
                             body=lambda t: (0.0, -p.g + a * w * w * math.sin(w * t)),
                             eos=(p.eos_A, p.eos_exponent), upwind=upwind)
        rho = hydrostatic_density(p, g.mesh()[1])
        fields = np.concatenate([initial_velocity(p, g), rho[None]])
    return g, sys_, sys_.state(fields)


def linear_growth_rate(p: Params, grid: int = DEFAULT_GRID) -> float:
    """Leading eigenvalue (real part, 1/time) of nu Lap + lam grad div with the form's wall
    conditions on the grid: the growth rate linear analysis predicts once the forcing and the
    convective terms are left out (shift-invert Arnoldi near the anti-slip half-space rate)."""
    g = grid_for(p, grid)
    L = vector_operator(g, wall_conditions(p), p.nu, p.lam)
    guess = antislip_rates(p, g.gx.h)["antislip_growth_rate_grid"] if p.form == "paper" else 0.0
    vals = eigs(L.tocsc(), k=6, sigma=guess + 1e-3, which="LM", return_eigenvectors=False)
    return float(np.max(vals.real))


def _march(p: Params, integrator: str, grid: int, adapt: bool):
    """(stability report, dt, n_steps) of a solve."""
    rep = stability(p, integrator, grid, p.dt)
    dt, n = choose_dt(rep, p.dt, p.t_stop, adapt)
    return rep, dt, n


def unknowns(p: Params, grid: int = DEFAULT_GRID) -> int:
    """Grid unknowns of a solve (v1, v2 and, for the consistent form, rho per node), no arrays."""
    g = grid_for(p, grid)
    return (2 if p.form == "paper" else 3) * g.nx * g.ny


def steps(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False) -> int:
    """Time steps ``solve`` takes (fewer if the printed form's growth stops it early)."""
    return _march(p, integrator or DEFAULT_INTEGRATOR, grid, adapt)[2]


class _PeriodAverage:
    """Running mean of the node values over the steps with t > t_from (an observer of ``integrate``):
    over whole forcing periods it is the phase average over every phase, i.e. the mean flow."""

    def __init__(self, t_from: float):
        self.t_from, self.total, self.n, self.t_first = t_from, None, 0, None

    def __call__(self, u, t):
        if t <= self.t_from:
            return
        nodes = u[:, 1:-1, 1:-1]
        if self.total is None:
            self.total, self.t_first = np.zeros_like(nodes), t
        self.total += nodes
        self.n += 1

    def mean(self):
        return None if not self.n else self.total / self.n


def solve(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False,
          upwind: bool = False, predict: bool = True, on_growth: str | None = None,
          average_periods: float = 0.0) -> Solution:
    """Integrate to ``p.t_stop``. ``average_periods`` > 0: also the mean over the last that many
    forcing periods (every step's state; fields ``v1_mean``, ``v2_mean``, and ``rho_mean`` for the
    consistent form), the mean flow a time average of the DEM is compared with."""
    if not 0.0 <= average_periods * p.period <= p.t_stop:
        raise ContinuumInputError(f"average_periods = {average_periods!r}: must lie in [0, t_end / period] = "
                                  f"[0, {p.t_stop / p.period:.4g}]")
    integrator = integrator or DEFAULT_INTEGRATOR
    rep, dt, n = _march(p, integrator, grid, adapt)
    g, sys_, u0 = build(p, grid, upwind)
    growth = on_growth or ("report" if p.form == "paper" else "raise")
    avg = _PeriodAverage(p.t_stop - average_periods * p.period) if average_periods > 0 else None
    res = integrate(sys_, u0, dt, n, integrator, on_growth=growth, observer=avg)
    nodes = res.u[:, 1:-1, 1:-1]
    extras = {"stability": rep.as_dict(), "t_end": p.t_stop, "t_reached": res.t,
              "growth_rate_measured": res.growth_rate, "growth_message": res.message}
    if p.form == "paper":
        extras.update(antislip_rates(p, g.gx.h))
        if predict:
            extras["growth_rate_linear"] = linear_growth_rate(p, grid)
    fields = {"v1": nodes[0].copy(), "v2": nodes[1].copy(), "norm_t": res.times, "norm": res.norms}
    if sys_.nc == 3:
        fields["rho"] = nodes[2].copy()
    mean = avg.mean() if avg is not None else None
    if mean is not None:
        fields.update({"v1_mean": mean[0], "v2_mean": mean[1], **({"rho_mean": mean[2]} if sys_.nc == 3 else {})})
        extras.update(average_from_t=avg.t_first, average_steps=avg.n, average_periods=average_periods)
    msg = res.message or rep.message
    if p.form == "paper" and extras.get("growth_rate_linear") is not None:
        msg += (f"; printed model: its anti-slip walls (50) admit modes growing at "
                f"{extras['growth_rate_linear']:.4g} per time unit (leading eigenvalue without forcing and "
                f"convection), measured rate over the run {res.growth_rate if res.growth_rate is not None else float('nan'):.4g}")
    return Solution(NAME, params_dict(p), integrator, dt, res.n_steps, res.wall_time_s, res.verdict, None,
                    {"x": g.gx.x, "y": g.gy.x}, fields, extras, msg)
