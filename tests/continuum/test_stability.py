"""Stability limits against measured growth/no-growth runs of the actual scheme, refusals, blow-up."""
import math

import numpy as np
import pytest

from continuum.bc import VectorBCs, navier
from continuum.errors import ContinuumInputError, ContinuumRunError
from continuum.grid import Grid1D, Grid2D
from continuum.integrators import AffineSystem, integrate
from continuum.operators import second_derivative
from continuum.problems import inclined, vibrating_bed as vb
from continuum.stability import IllPosed, StepRefused, analyse, check_well_posed, choose_dt
from continuum.system2d import Field2DSystem


def _growth(system, u0, dt, steps, integrator):
    res = integrate(system, u0, dt, steps, integrator, on_growth="continue")
    return res.norms[-1] / res.norms[0]


@pytest.mark.parametrize("integrator", ["euler", "ssprk3"])
@pytest.mark.parametrize("case", ["periodic", "navier-walls", "negative-lam"])
def test_2d_limit_brackets_growth(integrator, case):
    nu, lam, k = 0.3, 1.0, 0.0
    if case == "periodic":
        g, bcs = Grid2D(24, 24, 1.0, 1.0, periodic=True), VectorBCs.periodic()
    else:
        k = 40.0  # h k ~ 1.3: the wall stiffening matters
        g = Grid2D(31, 31, 1.0, 1.0)
        bcs = VectorBCs.walls(navier(k), navier(k), navier(k), navier(k))
        if case == "negative-lam":
            lam = -0.2
    sys_ = Field2DSystem(g, bcs, nu, lam)
    rep = analyse(nu, lam, g.gx.h, g.gy.h, integrator=integrator, bcs=bcs)
    u0 = sys_.state(np.random.default_rng(0).standard_normal((2, g.nx, g.ny)))
    below = _growth(sys_, u0, 0.98 * rep.dt_max, 600, integrator)
    above = _growth(sys_, u0, 1.02 * rep.dt_max, 600, integrator)
    assert below < 1.0, below
    assert above > 1e3, above


@pytest.mark.parametrize("integrator", ["euler", "ssprk3"])
def test_1d_wall_limit_brackets_growth(integrator):
    p = inclined.Params(k=2000.0)  # h k ~ 0.6 at 64 points
    rep = inclined.stability(p, integrator, 64)
    g = Grid1D(64, p.h)
    A, b = second_derivative(g, p.base, inclined.BC("neumann"))
    sys_ = AffineSystem(p.nu * A, 0 * b, np.zeros(64, bool), np.full(64, g.h))
    u0 = np.random.default_rng(1).standard_normal(64)
    assert _growth(sys_, u0, 0.99 * rep.dt_max, 3000, integrator) < 1.0
    assert _growth(sys_, u0, 1.01 * rep.dt_max, 3000, integrator) > 1e3


def test_paper_resolution_is_analysed_without_a_grid():
    rep = vb.stability(vb.Params(dx=0.001, dt=1e-5), "euler", 0)
    assert rep.extras["grid_points"] == 2001 * 2001
    assert rep.limiting_term == "diffusion" and rep.stable is False
    # (8 nu + 4 lam)/h^2 with nu = 0.3, lam = 1 (k h = 0.005: the walls add 0.4 %)
    assert rep.dt_max_explicit == pytest.approx(2 * 0.001**2 / (8 * 0.3 + 4 * 1.0), rel=5e-3)
    assert rep.margin == pytest.approx(32.0, rel=5e-3)


def test_ill_posed_refused_with_reason():
    with pytest.raises(IllPosed, match="backward heat equation"):
        check_well_posed(-0.1, 0.0)
    with pytest.raises(IllPosed, match="Longitudinal"):
        vb.Params(nu=0.3, lam=-0.3)
    with pytest.raises(IllPosed, match="nu = 0"):
        vb.Params(nu=0.0)
    vb.Params(nu=0.3, lam=-0.2)  # lam < 0 with nu + lam > 0 is allowed


def test_step_above_limit_refused_or_adapted():
    p = vb.Params(dt=0.01, t_end=0.05)
    with pytest.raises(StepRefused, match="diffusion limit"):
        vb.solve(p, "euler", grid=17)
    s = vb.solve(p, "euler", grid=17, adapt=True)
    assert s.dt < s.extras["stability"]["dt_max"] and s.n_steps * s.dt == pytest.approx(0.05)


def test_forcing_period_shorter_than_20_steps_refused_or_adapted():
    # period 0.0314 s: 16 steps of 0.002 s; a = 1e-4 keeps the advective limit above 0.002 s
    p = vb.Params(form="consistent", omega=200.0, a=1e-4, v0=0.0, eos_A=0.01, dt=0.002, t_end=0.02)
    with pytest.raises(StepRefused, match="forcing period"):
        vb.solve(p, "imex", grid=17)
    s = vb.solve(p, "imex", grid=17, adapt=True)
    assert s.dt <= 2 * math.pi / 200.0 / 20


def test_blow_up_detected_with_step_and_time():
    g = Grid2D(16, 16, 1.0, 1.0, periodic=True)
    sys_ = Field2DSystem(g, VectorBCs.periodic(), 0.3, 1.0)
    rep = analyse(0.3, 1.0, g.gx.h, g.gy.h, integrator="euler")
    u0 = sys_.state(np.random.default_rng(2).standard_normal((2, 16, 16)))
    with pytest.raises(ContinuumRunError, match=r"blow-up: .* by step \d+ \(t = "):
        integrate(sys_, u0, 1.5 * rep.dt_max, 2000, "euler")
    with pytest.raises(ContinuumRunError, match="non-finite values at step"):
        integrate(sys_, u0, 50 * rep.dt_max, 2000, "euler", on_growth="continue")


def test_choose_dt_edge_cases():
    rep = analyse(1.0, 0.0, 0.1, integrator="euler")
    assert choose_dt(rep, None, 0.0, False)[1] == 0
    with pytest.raises(ContinuumInputError, match="t_end"):
        choose_dt(rep, None, -1.0, False)
    with pytest.raises(ContinuumInputError, match="dt"):
        choose_dt(rep, -1.0, 1.0, False)


@pytest.mark.parametrize("k", [None, 300.0])
def test_radial_limit_brackets_growth(k):
    from continuum.problems import tube

    p = tube.Params(k=k)
    rep = tube.stability(p, "euler", 40)
    _, sys_ = tube._system(p, 40)
    sys_.b[:] = 0.0
    sys_.forcing = None
    u0 = np.random.default_rng(5).standard_normal(40)
    u0[sys_.held] = 0.0
    assert _growth(sys_, u0, 0.99 * rep.dt_max, 3000, "euler") < 1.0
    assert _growth(sys_, u0, 1.01 * rep.dt_max, 3000, "euler") > 1e3
