"""The vibrated bed: the printed form's growth against linear analysis, the consistent form, stiffness."""
import numpy as np
import pytest

from continuum.errors import ContinuumInputError
from continuum.problems import vibrating_bed as vb
from continuum.stability import StepRefused


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_printed_form_growth_rate_matches_linear_prediction():
    """Without forcing and convection (a = 0, alpha = 0) the printed (49)-(50) is linear and
    autonomous: the measured rate must be the leading eigenvalue of its operator."""
    p = vb.Params(a=0.0, alpha_conv=0.0, t_end=4.0)
    s = vb.solve(p, "ssprk3", grid=33, on_growth="continue")
    assert s.verdict == "grows"
    predicted = s.extras["growth_rate_linear"]
    assert predicted > 0
    assert s.extras["growth_rate_measured"] == pytest.approx(predicted, rel=1e-3)
    # the anti-slip boundary layer's rate on the grid bounds it from above (the wall-tangential
    # variation the side walls impose costs some of it)
    assert predicted < s.extras["antislip_growth_rate_grid"]


def test_printed_form_with_forcing_grows_and_is_reported_not_crashed():
    """With the forcing (linear, periodic coefficients) the rate is the Floquet exponent: within 7%
    of the autonomous operator's leading eigenvalue and below it (measured 5.620 against 5.849;
    the same 5.625 over twice the time, so it is the asymptotic rate, not a transient)."""
    s = vb.solve(vb.Params(alpha_conv=0.0, t_end=4.0), "ssprk3", grid=33)  # as printed, linear
    assert s.verdict == "grows"
    ratio = s.extras["growth_rate_measured"] / s.extras["growth_rate_linear"]
    assert 0.93 < ratio < 0.99
    assert s.extras["growth_rate_linear"] == pytest.approx(5.8489, rel=1e-4)
    assert "grew from" in s.message
    # with the convective term the growth is detected too, then the run stops with the finding
    s = vb.solve(vb.Params(a=0.0, t_end=4.0), "ssprk3", grid=33, predict=False)
    assert s.verdict == "grows" and s.extras["t_reached"] < 4.0


def test_free_slip_vortex_decays_as_the_exact_solution():
    """k = 0 makes every wall free slip (the anti-slip sign no longer matters); without forcing and
    convection the divergence-free vortex ψ = sin(πx) sin(πy) is an exact mode of ν Lap:
    v(t) = v(0) e^{−2νπ²t}. The measured decay rate is within 2% of 2νπ² = 5.9218 on 33² (measured
    +1.1%) and its error falls by more than 2.5 from 17² to 33² (measured 0.201 → 0.064)."""
    exact = 2 * 0.3 * np.pi ** 2
    errs = []
    for grid in (17, 33):
        p = vb.Params(a=0.0, alpha_conv=0.0, k=0.0, t_end=0.2)
        s = vb.solve(p, "ssprk3", grid=grid, predict=False)
        assert s.verdict == "ok"
        v0 = vb.initial_velocity(p, vb.grid_for(p, grid))
        ok = np.abs(v0[0]) > 1e-3 * np.abs(v0[0]).max()
        rate = -np.log(np.mean(s.fields["v1"][ok] / v0[0][ok])) / s.extras["t_reached"]
        errs.append(abs(rate - exact))
    assert errs[1] < 0.02 * exact
    assert errs[0] > 2.5 * errs[1]


def test_consistent_form_navier_walls_do_not_grow():
    """Navier slip on every wall dissipates: over t = 3 the norm falls by more than 10⁴ (measured
    4.7e4) and its late decay rate exceeds the free-slip box's slowest viscous rate νπ²(1/W² + 1/H²)
    = 1.48 (Navier only adds wall friction; measured 1.92)."""
    s = vb.solve(vb.Params(form="consistent", a=0.0, alpha_conv=0.0, t_end=3.0), "ssprk3", grid=17)
    assert s.verdict == "ok"
    n, t = s.fields["norm"], s.fields["norm_t"]
    assert n[-1] < 1e-4 * n[0]
    late = t >= 0.5 * t[-1]
    rate = -np.polyfit(t[late], np.log(n[late]), 1)[0]
    assert rate > 0.3 * np.pi ** 2 * (1 / 4 + 1 / 4)


def test_consistent_hydrostatic_rest_is_exact():
    s = vb.solve(vb.Params(form="consistent", a=0.0, v0=0.0), "ssprk3", grid=17)
    assert np.max(np.abs(s.fields["v1"])) < 1e-13 and np.max(np.abs(s.fields["v2"])) < 1e-13


def test_integrators_agree_over_one_period():
    ref = vb.solve(vb.Params(form="consistent", dt=2e-4), "ssprk3", grid=33)
    imex = vb.solve(vb.Params(form="consistent"), "imex", grid=33)
    euler = vb.solve(vb.Params(form="consistent"), "euler", grid=33)
    assert rel(imex.fields["v1"], ref.fields["v1"]) < 1e-4
    assert rel(euler.fields["v1"], ref.fields["v1"]) < 5e-3


def test_stiff_case_explicit_refused_implicit_stable_and_accurate():
    p = vb.Params(form="consistent", nu=2.0, lam=20.0, t_end=0.5, dt=1e-3)
    with pytest.raises(StepRefused, match="diffusion limit"):
        vb.solve(p, "ssprk3", grid=33)
    ex = vb.solve(p, "ssprk3", grid=33, adapt=True)
    im = vb.solve(vb.Params(form="consistent", nu=2.0, lam=20.0, t_end=0.5), "imex", grid=33)
    assert im.dt > 10 * ex.dt and im.verdict == "ok"
    assert rel(im.fields["v1"], ex.fields["v1"]) < 2e-3


def test_three_point_grid_keeps_the_mirror_symmetry():
    """3 × 3 nodes, consistent form, starting at rest (v0 = 0) in the vibrating frame: the forcing is
    vertical and uniform, the walls left and right alike, so v1 stays 0 (round-off) and v2 is
    mirror-symmetric in x, zero on the top and bottom walls and moved by the forcing at the centre."""
    s = vb.solve(vb.Params(form="consistent", v0=0.0), "ssprk3", grid=3)
    v1, v2, rho = s.fields["v1"], s.fields["v2"], s.fields["rho"]
    assert v1.shape == v2.shape == rho.shape == (3, 3) and s.n_steps > 0
    assert np.abs(v1).max() < 1e-15
    np.testing.assert_array_equal(v2, v2[::-1])
    np.testing.assert_array_equal(rho, rho[::-1])
    assert np.all(v2[:, [0, -1]] == 0.0) and abs(v2[1, 1]) > 0.1


def test_three_point_grid_holds_no_vortex():
    """sin(m π x/W) vanishes at x = 0, 1, 2: the initial field on 3 × 3 nodes is zero."""
    p = vb.Params(form="consistent", t_end=0.0)
    v = vb.initial_velocity(p, vb.grid_for(p, 3))
    s = vb.solve(p, "ssprk3", grid=3)
    assert np.abs(v).max() < 1e-12
    assert np.abs(s.fields["v1"]).max() < 1e-12 and np.abs(s.fields["v2"]).max() < 1e-12


def test_zero_t_end_returns_the_initial_field():
    p = vb.Params(t_end=0.0)
    s = vb.solve(p, "ssprk3", grid=9)
    assert s.n_steps == 0 and s.verdict == "ok"
    v = vb.initial_velocity(p, vb.grid_for(p, 9))
    # the solver's state holds the wall conditions exactly: sin(π x) is 1e-16, not 0, at x = 2
    np.testing.assert_allclose(s.fields["v1"], v[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.fields["v2"], v[1], rtol=0, atol=1e-15)
    assert np.all(s.fields["v1"][[0, -1], :] == 0.0) and np.all(s.fields["v2"][:, [0, -1]] == 0.0)
    assert np.hypot(v[0], v[1]).max() == pytest.approx(p.v0, rel=1e-12)


@pytest.mark.parametrize("kw,match", [
    (dict(form="printed"), "form = 'printed'"), (dict(k=-1.0), "k = -1.0"), (dict(t_end=-1.0), "t_end = -1.0"),
    (dict(init="vortex:4"), "init"), (dict(eos_exponent=1.0), "eos_exponent"), (dict(omega=0.0), "omega"),
])
def test_bad_inputs(kw, match):
    with pytest.raises(ContinuumInputError, match=match):
        vb.Params(**kw)


def test_bad_grid():
    with pytest.raises(ContinuumInputError, match="grid = -4"):
        vb.stability(vb.Params(), "euler", -4)
    with pytest.raises(ContinuumInputError, match="grid = -4"):
        vb.solve(vb.Params(), "euler", grid=-4)


def test_mean_over_the_last_periods_is_the_mean_of_every_step():
    """``average_periods``: the mean of the states of every step after t_end - n periods, against the
    same steps integrated by hand; refused beyond the run's length."""
    import math

    from continuum.integrators import integrate

    p = vb.Params(form="consistent", t_end=2 * 2 * math.pi / 2.0, v0=0.1, nu=0.3, lam=0.3)
    sol = vb.solve(p, grid=9, average_periods=1.0)
    rep, dt, n = vb._march(p, vb.DEFAULT_INTEGRATOR, 9, False)
    _, sys_, u0 = vb.build(p, 9)
    states = []
    integrate(sys_, u0, dt, n, vb.DEFAULT_INTEGRATOR,
              observer=lambda u, t: states.append(u[:, 1:-1, 1:-1].copy()) if t > p.t_stop - p.period else None)
    assert sol.extras["average_steps"] == len(states) > 0
    np.testing.assert_allclose(sol.fields["v1_mean"], np.mean(states, axis=0)[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(sol.fields["rho_mean"], np.mean(states, axis=0)[2], rtol=0, atol=1e-15)
    with pytest.raises(ContinuumInputError, match=r"average_periods = 3.0: must lie in \[0, t_end / period\] = \[0, 2\]"):
        vb.solve(p, grid=9, average_periods=3.0)
