"""Decay of a sinusoidal mode: (27) against e^{-nu k^2 t}, e^{-(nu+lam) k^2 t}; the nonlocal (22)."""
import math

import numpy as np
import pytest

from continuum.errors import ContinuumInputError
from continuum.forcelaw import ForceLaw
from continuum.kernel import closed_form
from continuum.nonlocal_model import decay_rates
from continuum.problems import shear_wave as sw


def orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


@pytest.mark.parametrize("kw", [dict(), dict(polarization="longitudinal"), dict(dim=2, mode_y=1),
                                dict(dim=2, mode=2, mode_y=1, polarization="longitudinal")],
                         ids=["1d-T", "1d-L", "2d-T", "2d-L"])
def test_local_decay_order_two(kw):
    errs = [sw.solve(sw.Params(**kw), "ssprk3", grid=n).error_vs_exact for n in (16, 32, 64)]
    assert np.all(np.abs(orders(errs) - 2.0) < 0.15), (errs, orders(errs))


def test_measured_decay_rates_approach_nu_k2_and_nu_plus_lam_k2():
    t = sw.solve(sw.Params(), "ssprk3", grid=128)
    lo = sw.solve(sw.Params(polarization="longitudinal", lam=-4e-4), "ssprk3", grid=128)  # lam < 0 allowed
    k = 2 * math.pi / 0.05
    # the five-point symbol 4 sin^2(kh/2)/h^2 is k^2 (1 - (kh)^2/12): 2.0e-4 low at 128 points
    assert t.extras["decay_rate_measured_per_s"] == pytest.approx(1e-3 * k**2, rel=2.5e-4)
    assert lo.extras["decay_rate_measured_per_s"] == pytest.approx(6e-4 * k**2, rel=2.5e-4)


@pytest.mark.parametrize("integrator,order", [("euler", 1), ("ssprk3", 3), ("imex", 2)])
def test_time_orders(integrator, order):
    """Against the semi-discrete exact decay e^{-nu (4/h^2) sin^2(kh/2) t}: only the time error."""
    n, L, nu = 32, 0.05, 1e-3
    h, k = L / n, 2 * math.pi / L
    sigma_h = nu * 4 / h**2 * math.sin(k * h / 2) ** 2
    errs = []
    for dt in (8e-4, 4e-4, 2e-4):
        s = sw.solve(sw.Params(dt=dt, t_end=0.064), integrator, grid=n)
        semi_discrete = s.fields["v_exact"] * math.exp((s.extras["decay_rate_exact_per_s"] - sigma_h) * 0.064)
        errs.append(np.max(np.abs(s.fields["v"] - semi_discrete)))
    assert np.all(np.abs(orders(errs) - order) < 0.15), (errs, orders(errs))


def _test_law(d=0.002, m=1e-5):
    """A test-local force law of the family: linear dashpots c_n = 2 c0 (1 - s/d), c_t = c0 (1 - s/d)."""
    c0 = 0.05
    return ForceLaw(elastic=lambda s: 0.0 * s, normal_damping=lambda s: 2 * c0 * (1 - s / d),
                    tangential_damping=lambda s: c0 * (1 - s / d), support=d, mass=m)


def test_nonlocal_symbol_small_k_limit_is_nu_and_lam():
    law, kappa = _test_law(), 1e11
    c = closed_form(law, kappa)
    k = np.array([0.1, 1.0])  # k d = 2e-4, 2e-3: the O((kd)^2) correction is below 1e-6
    sl, st = decay_rates(law, kappa, k)
    assert st / (c.nu * k**2) == pytest.approx(1.0, abs=1e-6)
    assert sl / ((c.nu + c.lam) * k**2) == pytest.approx(1.0, abs=1e-6)
    # and it departs at k d ~ 1: the nonlocal decay is slower than nu k^2
    sl, st = decay_rates(law, kappa, [1.0 / law.support, 5.0 / law.support])
    assert np.all(st < c.nu * (np.array([1.0, 5.0]) / law.support) ** 2)


def test_nonlocal_symbol_against_direct_cubature():
    """sigma_T(k) by the radial transform against a brute-force 3D sum of (22) for one mode."""
    law, kappa, kk = _test_law(), 1e11, 1500.0
    n = 60
    s = (np.arange(n) + 0.5) / n * law.support
    mu = np.polynomial.legendre.leggauss(40)
    phi = (np.arange(48) + 0.5) / 48 * 2 * np.pi
    S, MU, PHI = np.meshgrid(s, mu[0], phi, indexing="ij")
    W = (law.support / n) * mu[1][None, :, None] * (2 * np.pi / 48) * S**2
    y = np.stack([S * MU, S * np.sqrt(1 - MU**2) * np.cos(PHI), S * np.sqrt(1 - MU**2) * np.sin(PHI)], -1)
    yhat = y / S[..., None]
    # transverse mode v = e_y cos(k x): Dv_y = cos(k y_x) - 1 at x = 0
    dv = np.zeros_like(y)
    dv[..., 1] = np.cos(kk * y[..., 0]) - 1.0
    proj = np.sum(dv * yhat, -1)
    acc = law.c_n(S) * proj * yhat[..., 1] + law.c_t(S) * (dv[..., 1] - proj * yhat[..., 1])
    direct = -kappa * np.sum(W * acc)
    assert decay_rates(law, kappa, [kk])[1][0] == pytest.approx(direct, rel=2e-3)


def test_nonlocal_run_decays_at_its_symbol():
    law, kappa = _test_law(), 1e11
    s = sw.solve(sw.Params(model="nonlocal", L=0.02, mode=3, dt=1e-4), "ssprk3", grid=32, law=law, kappa=kappa)
    assert s.error_vs_exact < 1e-9
    assert s.extras["decay_rate_measured_per_s"] == pytest.approx(s.extras["decay_rate_exact_per_s"], rel=1e-4)
    table = s.extras["decay_table"]
    assert all(r["sigma_T_nonlocal_per_s"] <= r["nu_k2_per_s"] * (1 + 1e-9) for r in table)
    s2 = sw.solve(sw.Params(model="nonlocal", L=0.02, mode=1, mode_y=1, dim=2, polarization="longitudinal",
                            dt=1e-4),
                  "ssprk3", grid=16, law=law, kappa=kappa)
    assert s2.error_vs_exact < 1e-9


def test_nonlocal_refusals():
    with pytest.raises(ContinuumInputError, match="force law"):
        sw.solve(sw.Params(model="nonlocal"), "ssprk3", grid=16)
    with pytest.raises(ContinuumInputError, match="not stiff"):
        sw.solve(sw.Params(model="nonlocal"), "imex", grid=16, law=_test_law(), kappa=1e11)


@pytest.mark.parametrize("kw,match", [(dict(polarization="diagonal"), "polarization"), (dict(dim=3), "dim"),
                                      (dict(mode=0), "mode"), (dict(t_end=-1.0), "t_end"),
                                      (dict(nu=0.001, lam=-0.002), "ill-posed")])
def test_bad_inputs(kw, match):
    with pytest.raises(ContinuumInputError, match=match):
        sw.Params(**kw)
