"""fd_step_2d: point-updates per second of the explicit step of (49) at 512^2, one core.

Ours: ``continuum.system2d.Field2DSystem`` (ghost fill + the fused compiled stage of
``continuum.stencil``), one forward-Euler step of (49) as printed (nu = 0.3, lam = 1, the frame
term a omega cos(omega t) v_y, alpha (v.grad) v, the inertial force), on a periodic 512^2 grid and
on the 512^2 walled box of (50). Baselines, the same run, the same equations and grid:
- py-pde 0.5x: ``pde.PDE`` with the same right-hand side as expressions (laplace, d2_dx2,
  d_dx(d_dy(.)) — the same five-point, three-point and four-point cross stencils), periodic,
  stepped by its own numba-compiled explicit (Euler) stepper. Its compile time and per-call
  overhead are excluded from the rate and reported separately: one step costs
  (t(400 steps) - t(1 step)) / 399 (best of 5 and 10 calls); overhead = t(1 step) - that (it can
  come out near zero or negative within the timing noise of a shared machine).
  Its right-hand side is checked against ours on the same data (``rhs_max_rel_diff``).
- plain numpy: the same formula with array slices on the padded arrays.
Point-update: one grid node's full update (both velocity components).
Targets: >= 2e8 point-updates/s, >= 6x py-pde.
Tiny mode (``run(tiny=True)``): a 32^2 grid, one timed call each; py-pde only where installed
(it is a ``bench`` extra: the row then has no baseline and says so).
"""
from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.timing import measure, protocol, record
from continuum.bc import VectorBCs
from continuum.grid import Grid2D
from continuum.problems import vibrating_bed as vb
from continuum.system2d import Field2DSystem

N = 512
N_TINY = 32
NU, LAM, A, OMEGA, ALPHA = 0.3, 1.0, 1.0, 2.0, 1.0
T0 = 0.3  # a time at which both the frame term and the forcing are non-zero


def _frame(t):
    return A * OMEGA * math.cos(OMEGA * t)


def _body(t):
    return (0.0, A * OMEGA**2 * math.sin(OMEGA * t))


def _periodic_system(n):
    g = Grid2D(n, n, 2.0, 2.0, periodic=True)
    return Field2DSystem(g, VectorBCs.periodic(), NU, LAM, ALPHA, frame=_frame, body=_body)


def _initial(n):
    x = (np.arange(n) + 0.5) * 2.0 / n  # cell centres, as py-pde's grid
    X, Y = np.meshgrid(x, x, indexing="ij")
    return np.stack([0.5 * np.sin(math.pi * X) * np.cos(math.pi * Y), -0.5 * np.cos(math.pi * X) * np.sin(math.pi * Y)])


def numpy_euler_step(u, dt, h, t):
    """One Euler step of (49) on padded periodic arrays (2, n+2, n+2), in plain numpy."""
    u[:, 0, :], u[:, -1, :] = u[:, -2, :], u[:, 1, :]
    u[:, :, 0], u[:, :, -1] = u[:, :, -2], u[:, :, 1]
    c = u[:, 1:-1, 1:-1]
    e, w_, n_, s_ = u[:, 2:, 1:-1], u[:, :-2, 1:-1], u[:, 1:-1, 2:], u[:, 1:-1, :-2]
    xx = (e - 2 * c + w_) / h**2
    yy = (n_ - 2 * c + s_) / h**2
    xy = (u[:, 2:, 2:] - u[:, 2:, :-2] - u[:, :-2, 2:] + u[:, :-2, :-2]) / (4 * h * h)
    dx, dy = (e - w_) / (2 * h), (n_ - s_) / (2 * h)
    vx, vy = ALPHA * c[0], ALPHA * c[1] - _frame(t)
    f2 = _body(t)[1]
    r1 = (NU + LAM) * xx[0] + NU * yy[0] + LAM * xy[1] - vx * dx[0] - vy * dy[0]
    r2 = NU * xx[1] + (NU + LAM) * yy[1] + LAM * xy[0] - vx * dx[1] - vy * dy[1] + f2
    out = np.empty_like(u)
    out[0, 1:-1, 1:-1] = c[0] + dt * r1
    out[1, 1:-1, 1:-1] = c[1] + dt * r2
    return out


def _pypde(n, dt, steps):
    import pde

    g = pde.CartesianGrid([[0, 2], [0, 2]], [n, n], periodic=True)
    v = _initial(n)
    state = pde.FieldCollection([pde.ScalarField(g, v[0]), pde.ScalarField(g, v[1])], labels=["u", "w"])
    consts = dict(nu=NU, lam=LAM, A=A, om=OMEGA, al=ALPHA)
    eq = pde.PDE({"u": "nu*laplace(u) + lam*(d2_dx2(u) + d_dx(d_dy(w))) + A*om*cos(om*t)*d_dy(u)"
                       " - al*(u*d_dx(u) + w*d_dy(u))",
                  "w": "A*om*om*sin(om*t) + nu*laplace(w) + lam*(d_dx(d_dy(u)) + d2_dy2(w))"
                       " + A*om*cos(om*t)*d_dy(w) - al*(u*d_dx(w) + w*d_dy(w))"},
                 consts=consts, bc="periodic")
    t0 = time.perf_counter()
    rhs = eq.make_pde_rhs(state, backend="numba")
    rate = rhs(state.data, T0)
    compile_rhs = time.perf_counter() - t0
    solver = pde.solvers.EulerSolver(eq, backend="numba", adaptive=False)
    t0 = time.perf_counter()
    stepper = solver.make_stepper(state, dt=dt)
    work = state.copy()
    stepper(work, 0.0, dt)  # first call compiles
    compile_stepper = time.perf_counter() - t0

    def run(k):
        s = state.copy()
        t = time.perf_counter()
        stepper(s, 0.0, k * dt * (1 - 1e-9))
        return time.perf_counter() - t

    one = min(run(1) for _ in range(10))
    many = min(run(steps) for _ in range(5))
    step = (many - one) / (steps - 1)
    return {"rate": n * n / step, "compile_s": compile_rhs + compile_stepper, "one_step_call_s": one,
            "step_s": step, "per_call_overhead_s": one - step, "rhs": rate}


def _pypde_or_none(n, dt, steps, tiny):
    """py-pde's rate; in tiny mode None where py-pde is not installed (full runs need it)."""
    if tiny:
        try:
            import pde  # noqa: F401
        except ImportError:
            return None
    return _pypde(n, dt, steps)


def run(tiny: bool = False) -> list[dict]:
    n = N_TINY if tiny else N
    dt = 1e-6
    sys_p = _periodic_system(n)
    u = sys_p.state(_initial(n))
    ours_rhs = sys_p.rate(T0, u)  # before the timing loops overwrite u
    out = np.empty_like(u)

    def ours_steps(system, state, k=20):
        def go():
            a, b = state, out
            for i in range(k):
                system.stage(b, 0.0, a, 1.0, a, T0, dt)
                a, b = b, a
        return go

    k = 2 if tiny else 20
    ours = measure(ours_steps(sys_p, u, k), **protocol(tiny, 7, 2))
    ours_rate = k * n * n / ours["median_s"]
    # walls of (50), as printed
    g_w, sys_w, u_w = vb.build(vb.Params(), n)
    out = np.empty_like(u_w)
    walls = measure(ours_steps(sys_w, u_w, k), **protocol(tiny))
    walls_rate = k * g_w.points / walls["median_s"]
    out = np.empty_like(u)
    # numpy
    h = 2.0 / n
    npm = measure(lambda: numpy_euler_step(u.copy(), dt, h, T0), **protocol(tiny))
    numpy_rate = n * n / npm["median_s"]
    # py-pde
    py = _pypde_or_none(n, dt, 20 if tiny else 400, tiny)
    common = dict(grid=f"{n}x{n}", threads=1, equations="(49) as printed, forward Euler")
    if py is None:
        pypde = dict(pypde_note="py-pde not installed (pip install -e '.[bench]'): no baseline in this tiny run")
        py = {"rate": None}
    else:
        rhs_diff = float(np.max(np.abs(ours_rhs - py["rhs"])) / np.max(np.abs(py["rhs"])))
        pypde = dict(pypde_compile_s=py["compile_s"], pypde_per_call_overhead_s=py["per_call_overhead_s"],
                     pypde_one_step_call_s=py["one_step_call_s"], pypde_step_s=py["step_s"], rhs_max_rel_diff=rhs_diff)
    return [
        record("fd_step_2d explicit (49) vs py-pde", "point-updates/s", ours_rate, "py-pde 0.59 numba explicit",
               py["rate"], True, target_value=2e8, target_ratio=6.0, ours_spread_s=ours["spread_s"],
               repeat=ours["repeat"], **pypde, **common),
        record("fd_step_2d explicit (49) vs numpy", "point-updates/s", ours_rate, "plain numpy slices", numpy_rate,
               True, **common),
        record("fd_step_2d explicit (49), walls of (50)", "point-updates/s", walls_rate, None, None, True,
               grid=f"{g_w.nx}x{g_w.ny}", threads=1, equations="(49)-(50) as printed, forward Euler"),
    ]
