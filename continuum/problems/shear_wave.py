"""A sinusoidal mode ringing down in a periodic box: (27) and the nonlocal (22), 1D and 2D (SI units).

Local model (27) without pressure, gravity or walls, and without the convective term (the
transverse mode v = e_T sin(k.x) is an exact solution of the nonlinear (27) too, since
(v.grad) v = 0 for it; the longitudinal one is exact for the linear equation only):

    v_t = nu Lap v + lam grad div v,   exact: transverse e^{-nu k^2 t},  longitudinal e^{-(nu+lam) k^2 t}.

1D: the fields depend on x only, components (parallel, transverse) to the wave vector along x.
2D: the wave vector is 2 pi (mode, mode_y)/L on an L x L periodic grid, through the compiled 2D stencil.
Nonlocal model (22), delta = 1 (``continuum.nonlocal_model``): the same mode decays at sigma(k) of
the exact kernel symbol; its table against nu k^2 and (nu + lam) k^2 is in ``extras['decay_table']``.
With a force law, nu and lam are those of ``continuum.kernel.closed_form`` (consistent) and the
given nu, lam are ignored; the local model can be run with them too (pass ``law`` and ``kappa``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from continuum import exact
from continuum.bc import PERIODIC, VectorBCs
from continuum.errors import ContinuumInputError
from continuum.grid import Grid1D, Grid2D, check_points
from continuum.integrators import AffineSystem, integrate
from continuum.kernel import closed_form
from continuum.nonlocal_model import NonlocalSystem, decay_rates
from continuum.operators import second_derivative
from continuum.problems import Solution, check_choice, check_number, params_dict, relative_max_error
from continuum.stability import analyse, check_well_posed, choose_dt
from continuum.system2d import Field2DSystem

NAME = "shear_wave"
DEFAULT_INTEGRATOR = "ssprk3"
DEFAULT_GRID = 64
#: ``continuum.tolerance``'s rule for ``--tol``: the discrete mode's amplitude against exp(-sigma t)
TOLERANCE_RULE = "mode"
TABLE_ROWS = 16


@dataclass(frozen=True)
class Params:
    nu: float = 1e-3  # m^2/s
    lam: float = 5e-4  # m^2/s
    L: float = 0.05  # m, box side
    mode: int = 1  # wavenumber index along x: k_x = 2 pi mode / L
    mode_y: int = 0  # along y (dim = 2 only)
    amplitude: float = 1e-3  # m/s
    polarization: str = "transverse"  # transverse | longitudinal
    dim: int = 1  # 1 | 2
    model: str = "local"  # local (27) | nonlocal (22)
    t_end: float | None = None  # s; None: one e-folding time of the mode
    dt: float | None = None  # s; None: 0.9 x the explicit limit
    material: str | None = None  # material TOML (required for model = nonlocal; read by the caller)

    def __post_init__(self):
        check_number("nu", self.nu, None, None, unit="m^2/s")
        check_number("lam", self.lam, None, None, unit="m^2/s")
        check_well_posed(self.nu, self.lam)
        check_number("L", self.L, 0, None, unit="m")
        for key in ("mode", "mode_y"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ContinuumInputError(f"{key} = {v!r}: must be an integer >= 0")
        if self.mode == 0 and self.mode_y == 0:
            raise ContinuumInputError("mode = mode_y = 0: the uniform mode does not decay; give mode >= 1")
        check_number("amplitude", self.amplitude, 0, None, unit="m/s")
        check_choice("polarization", self.polarization, ("transverse", "longitudinal"))
        if self.dim not in (1, 2):
            raise ContinuumInputError(f"dim = {self.dim!r}: must be 1 or 2")
        if self.dim == 1 and self.mode_y:
            raise ContinuumInputError(f"mode_y = {self.mode_y!r}: only with dim = 2")
        check_choice("model", self.model, ("local", "nonlocal"))
        check_number("t_end", self.t_end, 0, None, lo_open=False, unit="s", allow_none=True)
        check_number("dt", self.dt, 0, None, unit="s", allow_none=True)

    @property
    def wavevector(self) -> np.ndarray:
        return 2.0 * math.pi * np.array([self.mode, self.mode_y], dtype=float) / self.L


def _coefficients(p: Params, law, kappa):
    if law is None:
        if p.model == "nonlocal":
            raise ContinuumInputError("model = nonlocal needs a force law: set material=PATH (a material TOML)")
        return p.nu, p.lam

    c = closed_form(law, kappa)
    check_well_posed(c.nu, c.lam)
    return c.nu, c.lam


def _initial(p: Params, grid_n: int):
    kvec = p.wavevector
    khat = kvec / np.linalg.norm(kvec)
    pol = khat if p.polarization == "longitudinal" else np.array([-khat[1], khat[0]])
    if p.dim == 1:
        x = Grid1D(grid_n, p.L, periodic=True).x
        phase = np.sin(kvec[0] * x)
        u = np.zeros((2, grid_n))
        u[0 if p.polarization == "longitudinal" else 1] = p.amplitude * phase
        return u, {"x": x}
    g = Grid2D(grid_n, grid_n, p.L, p.L, periodic=True)
    X, Y = g.mesh()
    phase = np.sin(kvec[0] * X + kvec[1] * Y)
    return p.amplitude * pol[:, None, None] * phase, {"x": g.gx.x, "y": g.gy.x}


def _system(p: Params, grid_n: int, nu: float, lam: float, law, kappa):
    if p.model == "nonlocal":
        shape = (2, grid_n) if p.dim == 1 else (2, grid_n, grid_n)
        return NonlocalSystem(law, kappa, shape, (p.L,) if p.dim == 1 else (p.L, p.L))
    if p.dim == 1:
        g = Grid1D(grid_n, p.L, periodic=True)
        D2, _ = second_derivative(g, PERIODIC, PERIODIC)
        A = sp.block_diag([(nu + lam) * D2, nu * D2], format="csr")
        return _Flat1D(AffineSystem(A, np.zeros(2 * grid_n), np.zeros(2 * grid_n, bool), np.full(2 * grid_n, g.h)),
                       grid_n)
    g = Grid2D(grid_n, grid_n, p.L, p.L, periodic=True)
    return Field2DSystem(g, VectorBCs.periodic(), nu, lam)


class _Flat1D:
    """(2, n) state over a flat AffineSystem."""

    def __init__(self, inner: AffineSystem, n: int):
        self.inner, self.n = inner, n

    def stage(self, out, c0, u0, c1, u, t, dt):
        o = out.reshape(-1)
        self.inner.stage(o, c0, u0.reshape(-1), c1, u.reshape(-1), t, dt)

    def imex_split(self):
        return self.inner.imex_split()

    def flat(self, u):
        return u.reshape(-1).copy()

    def unflat(self, x, out):
        out[:] = x.reshape(out.shape)

    def norm(self, u):
        return self.inner.norm(u.reshape(-1))

    def forcing_norm(self, t):
        return 0.0


def decay_table(law, kappa: float, nu: float, lam: float, L: float, rows: int = TABLE_ROWS) -> list[dict]:
    """sigma_T, sigma_L of (22) next to nu k^2, (nu + lam) k^2 for k = 2 pi j / L, j = 1..rows, and
    at a few multiples of 1/d (d the support) where the models part."""
    k = 2 * math.pi * np.arange(1, rows + 1) / L
    k = np.unique(np.concatenate([k, np.array([0.25, 0.5, 1.0, 2.0, 4.0]) / law.support]))
    sl, st = decay_rates(law, kappa, k)
    return [{"k_per_m": float(kk), "k_d": float(kk * law.support), "sigma_T_nonlocal_per_s": float(a),
             "nu_k2_per_s": float(nu * kk**2), "sigma_L_nonlocal_per_s": float(b),
             "nu_plus_lam_k2_per_s": float((nu + lam) * kk**2)} for kk, a, b in zip(k, st, sl)]


def _rates(p: Params, nu, lam, law, kappa, grid_n):
    kmag = float(np.linalg.norm(p.wavevector))
    if p.model == "local":
        return exact.mode_decay(nu, lam, kmag, p.polarization)
    sl, st = decay_rates(law, kappa, [kmag])
    return float((sl if p.polarization == "longitudinal" else st)[0])


def stability(p: Params, integrator: str = DEFAULT_INTEGRATOR, grid: int = DEFAULT_GRID, dt: float | None = None,
              law=None, kappa=None):
    check_points("grid", grid, periodic=True)
    nu, lam = _coefficients(p, law, kappa)
    h = p.L / grid
    if p.model == "nonlocal":
        if integrator == "imex":
            raise ContinuumInputError("integrator = imex: the nonlocal operator (22) is bounded, not stiff; "
                                      "use euler or ssprk3")
        radius = _system(p, grid, nu, lam, law, kappa).radius
        return analyse(nu, lam, h, None if p.dim == 1 else h, integrator=integrator, dt=dt, radius=radius)
    return analyse(nu, lam, h, None if p.dim == 1 else h, integrator=integrator, dt=dt)


def _march(p: Params, integrator: str, grid: int, adapt: bool, law, kappa):
    """(nu, lam, stability report, decay rate, t_end, dt, n_steps) of a solve."""
    nu, lam = _coefficients(p, law, kappa)
    rep = stability(p, integrator, grid, p.dt, law, kappa)
    sigma = _rates(p, nu, lam, law, kappa, grid)
    t_end = p.t_end if p.t_end is not None else 1.0 / sigma
    dt, n = choose_dt(rep, p.dt, t_end, adapt)
    return nu, lam, rep, sigma, t_end, dt, n


def unknowns(p: Params, grid: int = DEFAULT_GRID) -> int:
    """Grid unknowns of a solve (two velocity components per node), without allocating them."""
    n = check_points("grid", grid, periodic=True)
    return 2 * n ** p.dim


def steps(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False,
          law=None, kappa=None) -> int:
    """Time steps ``solve`` takes."""
    return _march(p, integrator or DEFAULT_INTEGRATOR, grid, adapt, law, kappa)[-1]


def solve(p: Params, integrator: str | None = None, grid: int = DEFAULT_GRID, adapt: bool = False,
          law=None, kappa=None) -> Solution:
    integrator = integrator or DEFAULT_INTEGRATOR
    check_points("grid", grid, periodic=True)
    if max(p.mode, p.mode_y) > grid // 2 - 1:
        raise ContinuumInputError(f"mode = {max(p.mode, p.mode_y)}: must be < grid/2 = {grid // 2} "
                                  f"(at least two points per half-wavelength)")
    nu, lam, rep, sigma, t_end, dt, n = _march(p, integrator, grid, adapt, law, kappa)
    u0, coords = _initial(p, grid)
    sys_ = _system(p, grid, nu, lam, law, kappa)
    state = sys_.state(u0) if isinstance(sys_, Field2DSystem) else u0
    res = integrate(sys_, state, dt, n, integrator)
    u = res.u[:, 1:-1, 1:-1] if isinstance(sys_, Field2DSystem) else res.u
    ex = u0 * math.exp(-sigma * t_end)
    # measured decay rate from the projection on the initial mode
    proj = float(np.sum(u * u0) / np.sum(u0 * u0))
    measured = -math.log(proj) / t_end if t_end > 0 and proj > 0 else None
    extras = {"nu": nu, "lam": lam, "wavenumber_per_m": float(np.linalg.norm(p.wavevector)),
              "decay_rate_exact_per_s": sigma, "decay_rate_measured_per_s": measured, "t_end": t_end,
              "stability": rep.as_dict()}
    if p.model == "nonlocal":
        kmag = extras["wavenumber_per_m"]
        extras["local_decay_rate_per_s"] = exact.mode_decay(nu, lam, kmag, p.polarization)
        extras["decay_table"] = decay_table(law, kappa, nu, lam, p.L)
    return Solution(NAME, params_dict(p), integrator, dt, res.n_steps, res.wall_time_s, res.verdict,
                    relative_max_error(u, ex), coords, {"v": u, "v_exact": ex}, extras)
