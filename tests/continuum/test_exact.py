"""Exact steady solutions (31), (37), (38) to round-off, by the direct solve and by time marching."""
import math

import numpy as np
import pytest

from continuum import exact
from continuum.errors import ContinuumInputError
from continuum.problems import inclined, tube


def test_tube_steady_round_off():
    s = tube.solve(tube.Params(nu=0.01, R=0.01), "steady", grid=64)
    assert s.error_vs_exact < 1e-13
    assert s.extras["w_wall"] == pytest.approx(-0.1, abs=1e-14)


def test_tube_navier_steady_round_off_and_no_slip_limit():
    s = tube.solve(tube.Params(k=50.0), "steady", grid=64)
    assert s.error_vs_exact < 1e-12
    assert s.extras["w_wall"] == pytest.approx(-9.81 * 0.01 / (2 * 0.01 * 50.0), rel=1e-12)
    # k -> inf: the no-slip wall w(R) = 0, i.e. (31) with w_inf = 0
    big = tube.solve(tube.Params(k=1e9), "steady", grid=64)
    no_slip = exact.tube_steady(big.coords["r"], 0.01, 9.81, 0.01, 0.0)
    assert np.max(np.abs(big.fields["w"] - no_slip)) / np.max(np.abs(no_slip)) < 1e-6


@pytest.mark.parametrize("integrator", ["euler", "ssprk3", "imex"])
def test_tube_time_marched_to_steady(integrator):
    s = tube.solve(tube.Params(), integrator, grid=16)
    assert s.n_steps > 0 and s.verdict == "ok"
    assert s.error_vs_exact < (1e-9 if integrator != "imex" else 1e-8)


def test_tube_free_slip_has_no_steady_state():
    with pytest.raises(ContinuumInputError, match="free-falls"):
        tube.solve(tube.Params(k=0.0), "steady", grid=16)


def test_inclined_steady_round_off_and_38_identity():
    p = inclined.Params(nu=1e-3, theta_deg=25.0, k=500.0, h=0.02)
    s = inclined.solve(p, "steady", grid=64)
    assert s.error_vs_exact < 1e-13
    assert s.extras["u_inf"] == pytest.approx(s.extras["u_inf_exact"], rel=1e-13)
    assert s.extras["depth_from_38"] == pytest.approx(p.h, rel=1e-13)


@pytest.mark.parametrize("integrator", ["euler", "ssprk3", "imex"])
def test_inclined_time_marched(integrator):
    s = inclined.solve(inclined.Params(), integrator, grid=12)
    assert s.error_vs_exact < 1e-8


def test_inclined_k_zero_refused_for_steady_and_drifts_when_marched():
    with pytest.raises(ContinuumInputError, match="Neumann"):
        inclined.solve(inclined.Params(k=0.0), "steady", grid=16)
    p = inclined.Params(k=0.0, t_end=0.01)
    s = inclined.solve(p, "ssprk3", grid=16)
    # the uniform drift du/dt = g sin(theta), exactly (the Neumann operator annihilates constants)
    assert s.extras["mean_acceleration"] == pytest.approx(9.81 * math.sin(math.radians(25.0)), rel=1e-10)


def test_inclined_no_slip_limit():
    s = inclined.solve(inclined.Params(k=1e12), "steady", grid=32)
    assert abs(s.extras["u_inf"]) < 1e-8 * np.max(s.fields["u"])


def test_inclined_theta_to_zero_and_near_ninety():
    tiny = inclined.solve(inclined.Params(theta_deg=1e-300), "steady", grid=16)
    assert 0 < tiny.extras["u_inf"] < 1e-300 and np.all(np.isfinite(tiny.fields["u"]))
    # the depth (38) for a given u_inf diverges: reported as inf, not an overflow
    assert exact.inclined_depth(1e-3, 9.81, 1e-320, 500.0, 1.0) == math.inf
    assert exact.inclined_depth(1e-3, 9.81, 1e-300, 500.0, 1.0) > 1e299
    steep = inclined.solve(inclined.Params(theta_deg=89.999999), "steady", grid=16)
    assert steep.error_vs_exact < 1e-13


@pytest.mark.parametrize("key,value,match", [
    ("theta_deg", 0.0, "theta_deg"), ("theta_deg", 90.0, "theta_deg"), ("theta_deg", -5.0, "theta_deg"),
    ("k", -1.0, "k = -1.0"), ("h", 0.0, "h = 0.0"), ("t_end", -1.0, "t_end"), ("nu", 0.0, "ill-posed"),
])
def test_inclined_bad_inputs(key, value, match):
    with pytest.raises(ContinuumInputError, match=match):
        inclined.Params(**{key: value})


def test_tube_bad_inputs():
    with pytest.raises(ContinuumInputError, match="k = -2"):
        tube.Params(k=-2.0)
    with pytest.raises(ContinuumInputError, match="grid = -5"):
        tube.solve(tube.Params(), "steady", grid=-5)


def test_three_point_grids():
    s = inclined.solve(inclined.Params(), "steady", grid=3)
    assert s.error_vs_exact < 1e-13  # quadratic: exact even on one interior node
    s = tube.solve(tube.Params(), "steady", grid=3)
    assert s.error_vs_exact < 1e-13
    with pytest.raises(ContinuumInputError, match="grid = 2"):
        inclined.solve(inclined.Params(), "steady", grid=2)


def test_t_end_zero_returns_initial_data():
    s = inclined.solve(inclined.Params(t_end=0.0), "ssprk3", grid=16)
    assert s.n_steps == 0 and np.all(s.fields["u"] == 0.0)


@pytest.mark.parametrize("a_over_2ck", [0.0, 0.3, 0.999, 1.5, 20.0])
def test_longitudinal_envelope_rate_is_the_slowest_root_of_the_linearised_27(a_over_2ck):
    """Envelope rate = -max Re s over the roots of s^2 + a s + c^2 k^2 (numpy's polynomial roots), at
    the scale of a demo packing (k = 2 pi / 0.02 m, c = 30 m/s)."""
    k, c = 2 * np.pi / 0.02, 30.0
    a = a_over_2ck * 2 * c * k
    nu_plus_lam = a / k**2
    expected = -max(np.roots([1.0, a, (c * k) ** 2]).real)
    assert exact.longitudinal_envelope_rate(nu_plus_lam, k, c) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_longitudinal_envelope_rate_without_pressure_is_27_as_solved():
    k = 2 * np.pi / 0.02
    assert exact.longitudinal_envelope_rate(0.01, k, None) == pytest.approx(0.01 * k**2, rel=1e-15)
    # an oscillating mode's envelope decays at half the no-pressure rate
    assert exact.longitudinal_envelope_rate(0.01, k, 1e3) == pytest.approx(0.5 * 0.01 * k**2, rel=1e-15)
