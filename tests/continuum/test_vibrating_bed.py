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
    s = vb.solve(vb.Params(alpha_conv=0.0, t_end=4.0), "ssprk3", grid=33)  # as printed, linear
    assert s.verdict == "grows"
    assert s.extras["growth_rate_measured"] > 0.5 * s.extras["growth_rate_linear"]
    assert "grew from" in s.message
    # with the convective term the growth is detected too, then the run stops with the finding
    s = vb.solve(vb.Params(a=0.0, t_end=4.0), "ssprk3", grid=33, predict=False)
    assert s.verdict == "grows" and s.extras["t_reached"] < 4.0


def test_consistent_form_navier_walls_do_not_grow():
    s = vb.solve(vb.Params(form="consistent", a=0.0, alpha_conv=0.0, t_end=3.0), "ssprk3", grid=17)
    assert s.verdict == "ok"
    assert s.fields["norm"][-1] < s.fields["norm"][0]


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


def test_three_point_grid_and_zero_t_end():
    s = vb.solve(vb.Params(form="consistent"), "ssprk3", grid=3)
    assert s.fields["v1"].shape == (3, 3) and np.all(np.isfinite(s.fields["v2"]))
    s = vb.solve(vb.Params(t_end=0.0), "ssprk3", grid=9)
    assert s.n_steps == 0 and s.verdict == "ok"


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
