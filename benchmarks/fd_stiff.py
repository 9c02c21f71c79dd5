"""fd_stiff: the vibrating bed over one forcing period, implicit (IMEX SBDF2) against explicit wall time
at the same accuracy.

Explicit: forward Euler (the paper's scheme) at 0.9 x its stability limit (``continuum.stability``).
Implicit: ``imex`` (SBDF2, mu Lap implicit by fast diagonalisation, the rest explicit) at 0.9 x its
advective-CFL limit; if that is less accurate than the explicit run, once more at the step that
second order predicts for the explicit run's error (the error reached is recorded either way).
Accuracy: relative max-norm difference of (v1, v2) at t = 2 pi/omega from a reference run (SSP-RK3
at 0.9 x its limit: third order at a step below Euler's, its error is far below both).
Rows: the printed parameters of Figure 7 (form=paper, nu = 0.3, lam = 1, omega = 2, a = 1) at
256^2 as the issue asks, and the stiff case of item 8 (nu = 2, lam = 20) at 128^2 in the consistent
form (Navier walls: the printed form's anti-slip mode, which the implicit mu Lap carries at
~(nu + lam) k^2, caps the imex step there), where explicit needs ~700 000 steps. ratio = explicit wall time / implicit wall time (> 1: implicit faster).
The explicit steps run on one core; for a one-core comparison run with OPENBLAS_NUM_THREADS=1 (the
setting is recorded as ``blas_threads``).
Tiny mode (``run(tiny=True)``): the same two rows on 16^2 grids.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from benchmarks.timing import record
from continuum.integrators import integrate
from continuum.problems import vibrating_bed as vb
from continuum.stability import choose_dt


def _run(p: vb.Params, grid: int, integrator: str, dt: float | None = None):
    rep = vb.stability(p, integrator, grid)
    dt, n = choose_dt(rep, dt, p.t_stop, adapt=False)
    g, sys_, u0 = vb.build(p, grid)
    t0 = time.perf_counter()
    res = integrate(sys_, u0, dt, n, integrator, on_growth="continue")
    return res.u[:2, 1:-1, 1:-1].copy(), time.perf_counter() - t0, dt, n


def _error(u, ref):
    return float(np.max(np.abs(u - ref)) / np.max(np.abs(ref)))


def case(name: str, p: vb.Params, grid: int) -> dict:
    ref, t_ref, dt_ref, n_ref = _run(p, grid, "ssprk3")
    ue, t_e, dt_e, n_e = _run(p, grid, "euler")
    err_e = _error(ue, ref)
    ui, t_i, dt_i, n_i = _run(p, grid, "imex")
    err_i = _error(ui, ref)
    tries = [(dt_i, n_i, t_i, err_i)]
    if err_i > err_e:  # second order: dt for the explicit error
        dt2 = dt_i * math.sqrt(err_e / err_i) * 0.95
        ui, t_i, dt_i, n_i = _run(p, grid, "imex", dt2)
        err_i = _error(ui, ref)
        tries.append((dt_i, n_i, t_i, err_i))
    return record(name, "s", t_i, "explicit forward Euler", t_e, False,
                  grid=f"{grid}x{grid}", form=p.form, nu=p.nu, lam=p.lam, omega=p.omega, a=p.a, t_end=p.t_stop,
                  explicit_dt=dt_e, explicit_steps=n_e, explicit_error=err_e,
                  implicit_dt=dt_i, implicit_steps=n_i, implicit_error=err_i,
                  implicit_tries=[dict(dt=a, steps=b, wall_s=c, error=d) for a, b, c, d in tries],
                  same_accuracy=bool(err_i <= err_e * 1.05),
                  blas_threads=os.environ.get("OPENBLAS_NUM_THREADS", "default"), reference="ssprk3", reference_dt=dt_ref, reference_steps=n_ref, reference_wall_s=t_ref)


def run(tiny: bool = False) -> list[dict]:
    printed, stiff = (16, 16) if tiny else (256, 128)
    return [case("fd_stiff vibrating bed, printed parameters", vb.Params(), printed),
            case("fd_stiff vibrating bed, stiff nu + lam = 22", vb.Params(nu=2.0, lam=20.0, form="consistent"), stiff)]
