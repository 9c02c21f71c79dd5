"""The mu(I) rheology and its steady problems: the law and its inverse, the exact Bagnold and tube
profiles (computed here by quadrature of the law as written in the literature, not by the code
under test), the observed orders of convergence, the regularisation's effect vanishing as it is
refined, and the refusals."""
import math

import numpy as np
import pytest
from scipy import integrate

from continuum.errors import ContinuumInputError
from continuum.problems import SCENES
from continuum.problems.mu_i import inclined, tube
from continuum.rheology import MuILaw, PhiLaw

LAW = dict(mu_s=0.38, mu_2=0.64, I_0=0.279, diameter_m=0.002, solid_density_kg_m3=2500.0)  # glass, JFP 2006


def _mu(I):  # GDR MiDi / Jop et al. (2006), written out independently of continuum.rheology
    return LAW["mu_s"] + (LAW["mu_2"] - LAW["mu_s"]) / (LAW["I_0"] / I + 1.0)


def test_law_and_inverse():
    law = MuILaw(**LAW)
    I = np.array([1e-4, 0.01, 0.1, 0.279, 1.0, 10.0])
    assert np.allclose(law.mu(I), _mu(I), rtol=1e-14)
    assert np.allclose(law.inertial_number_of(_mu(I)), I, rtol=1e-12)
    assert law.inertial_number_of(0.3) == 0.0 and np.isinf(law.inertial_number_of(0.64))
    p, gd = 150.0, 12.0
    assert law.inertial_number(gd, p) == pytest.approx(gd * 0.002 / math.sqrt(p / 2500.0), rel=1e-14)
    # the regularised inverse inverts the regularised stress, also in the plug and at gamma_dot_r = 0
    tau = np.array([-0.5, -0.2, 0.0, 0.1, 0.3, 0.5, 0.6]) * p
    for reg in (0.0, 1e-3, 1.0):
        rate = law.shear_rate(tau, p, reg)
        if reg:
            assert np.allclose(law.shear_stress(rate, p, reg), tau, rtol=1e-12, atol=1e-12 * p)
    assert np.all(law.shear_rate(tau[np.abs(tau) <= 0.38 * p], p, 0.0) == 0.0)
    assert PhiLaw(0.6, 0.2).phi(0.1) == pytest.approx(0.58)


@pytest.mark.parametrize("kw, key", [(dict(mu_2=0.3), "mu_2"), (dict(I_0=0.0), "I_0"), (dict(mu_s=-0.1), "mu_s"),
                                     (dict(diameter_m=0.0), "diameter_m")])
def test_law_refuses_ill_posed(kw, key):
    with pytest.raises(ContinuumInputError, match=key):
        MuILaw(**{**LAW, **kw})


def test_subpackage_is_no_scene():
    assert "mu_i" not in SCENES and "inclined" in SCENES


def _incl(**kw):
    return inclined.Params(**{**LAW, "phi": 0.6, "theta_deg": 25.0, "h": 0.02, "u_base": 0.01, **kw})


def test_bagnold_exact_by_quadrature():
    p = _incl(gamma_dot_reg=0.0)
    tan = math.tan(math.radians(25.0))
    I_theta = LAW["I_0"] * (tan - LAW["mu_s"]) / (LAW["mu_2"] - tan)
    rho = 0.6 * 2500.0

    def rate(y):  # gamma_dot = I sqrt(p/rho_s)/d with p = rho g cos(theta)(h - y)
        return I_theta * math.sqrt(rho * 9.81 * math.cos(math.radians(25.0)) * (0.02 - y) / 2500.0) / 0.002

    y = np.linspace(0.0, 0.02, 9)
    expected = [0.01 + integrate.quad(rate, 0.0, yy)[0] for yy in y]
    assert np.allclose(inclined.bagnold(y, p), expected, rtol=1e-10)
    sol = inclined.solve(p, grid=2049)
    assert sol.extras["residual"] < 1e-13
    assert sol.extras["inertial_number"] == pytest.approx(I_theta, rel=1e-13)
    assert np.interp(y, sol.coords["y"], sol.fields["u"]) == pytest.approx(expected, rel=2e-6)


def _orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def test_orders_of_convergence():
    grids = (33, 65, 129, 257, 513)
    # inclined: the midpoint rule on gamma_dot ~ sqrt(h - y) at the free surface: order 3/2
    e_inc = [inclined.solve(_incl(gamma_dot_reg=0.0), grid=n).error_vs_exact for n in grids]
    assert np.allclose(_orders(e_inc), 1.5, atol=0.05)
    # tube with a plug (gamma_dot continuous, kinked at r_p): order 2 over the ladder; step by step it
    # wanders (1.6-2.5), the cell holding the kink erring by O(h^2) with a constant set by where r_p falls
    pt = tube.Params(**LAW, phi=0.6, R=0.01, w_inf=0.005, p_pa=135.0, gamma_dot_reg=0.0)
    assert 0.5 * pt.R < tube.plug_radius(pt) < 0.8 * pt.R
    e_tube = [tube.solve(pt, grid=n).error_vs_exact for n in grids]
    slope = -np.polyfit(np.log2(np.array(grids) - 1.0), np.log2(e_tube), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.15)
    assert np.all(_orders(e_tube) > 1.5)


def test_tube_exact_by_quadrature_and_plug():
    pt = tube.Params(**LAW, phi=0.6, R=0.01, w_inf=0.005, p_pa=135.0, gamma_dot_reg=0.0)
    rho = 0.6 * 2500.0
    K = math.sqrt(135.0 / 2500.0) / 0.002

    def rate(r):
        mu = rho * 9.81 * r / (2 * 135.0)
        return 0.0 if mu <= LAW["mu_s"] else K * LAW["I_0"] * (mu - LAW["mu_s"]) / (LAW["mu_2"] - mu)

    r_p = 2 * LAW["mu_s"] * 135.0 / (rho * 9.81)
    r = np.linspace(0.0, 0.01, 11)
    expected = [-0.005 - integrate.quad(rate, max(rr, r_p), 0.01)[0] for rr in r]
    assert np.allclose(tube.exact(r, pt), expected, rtol=1e-10)
    assert tube.plug_radius(pt) == pytest.approx(r_p, rel=1e-14)
    sol = tube.solve(pt, grid=1025)
    assert abs(sol.extras["plug_radius_m"] - r_p) <= 0.5 * pt.R / 1024 + 1e-15
    w = sol.fields["w"]
    assert np.ptp(w[sol.coords["r"] < r_p - 1e-5]) == 0.0  # the plug moves as one body
    # a measured-profile input that is uniform gives the uniform answer
    prof = tube.solve(pt, grid=65, pressure_profile=(np.array([0.0, 0.01]), np.array([135.0, 135.0])))
    assert np.allclose(prof.fields["w"], tube.solve(pt, grid=65).fields["w"], rtol=1e-14)


def test_regularisation_effect_vanishes():
    """The regularised law's solution tends to the law's as gamma_dot_r -> 0: in the tube's plug,
    which creeps, linearly; on the inclined plane (gamma_dot -> 0 only at the surface) faster."""
    pt = dict(**LAW, phi=0.6, R=0.01, w_inf=0.005, p_pa=135.0)
    exact_w = tube.solve(tube.Params(**pt, gamma_dot_reg=0.0), grid=257).fields["w"]
    d_tube = [np.max(np.abs(tube.solve(tube.Params(**pt, gamma_dot_reg=g), grid=257).fields["w"] - exact_w))
              for g in (1.0, 0.1, 0.01, 0.001)]
    assert np.all(np.diff(np.log10(d_tube)) < -0.9)  # at least 10x smaller per decade
    assert d_tube[-1] < 2e-4 * np.max(np.abs(exact_w))
    exact_u = inclined.solve(_incl(gamma_dot_reg=0.0), grid=257).fields["u"]
    d_inc = [np.max(np.abs(inclined.solve(_incl(gamma_dot_reg=g), grid=257).fields["u"] - exact_u))
             for g in (1.0, 0.1, 0.01)]
    assert np.all(np.diff(np.log10(d_inc)) < -0.9)
    # the reported effect is that difference
    s = tube.solve(tube.Params(**pt, gamma_dot_reg=0.1), grid=257)
    assert s.extras["regularisation_effect_m_s"] == pytest.approx(d_tube[1], rel=1e-12)
    # below mu_s the layer is at rest; regularised, it creeps by an amount that vanishes with gamma_dot_r
    slow = [inclined.solve(_incl(theta_deg=15.0, gamma_dot_reg=g)).fields["u"][-1] - 0.01 for g in (0.1, 0.01)]
    assert slow[0] / slow[1] == pytest.approx(10.0, rel=0.05)  # ~ gamma_dot_r tau/(mu(I(gamma_dot_r)) p)


def test_refusals():
    with pytest.raises(ContinuumInputError, match="theta_deg"):
        _incl(theta_deg=33.0)  # tan 33 = 0.649 > mu_2
    with pytest.raises(ContinuumInputError, match="gamma_dot_reg"):
        _incl(gamma_dot_reg=-1.0)
    with pytest.raises(ContinuumInputError, match="p_pa"):
        tube.solve(tube.Params(**LAW, phi=0.6, R=0.01, p_pa=100.0))  # rho g R / 2p = 0.74 > mu_2
    with pytest.raises(ContinuumInputError, match="pressure_profile"):
        tube.solve(tube.Params(**LAW, phi=0.6, R=0.01, p_pa=135.0), pressure_profile=([0.0, 0.01], [135.0, -1.0]))
