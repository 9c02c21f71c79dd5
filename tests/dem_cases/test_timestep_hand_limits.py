"""The time-step guard's limits for the shipped materials and for materials whose wall differs,
every number computed here from the formulas (and written out as a literal), never from the guard.

A test that builds its "too large" step from the guard's own limit passes whatever that limit is;
and with the same law for pairs and walls the guard's wall branch could take the pair's numbers
unnoticed. Formulas (``dem_cases/timestep.py``, ``continuum/forcelaw.py``):

* collision time, Hooke: pi sqrt(m*/k_n); Hertz: 2.87 (m*^2 / (R* Y*^2 v))^(1/5), two equal
  smallest spheres (R* = r/2, m* = m/2), the shorter of the pair's and the wall's law; limit t_c/20;
* Rayleigh time: pi r sqrt(rho/G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)); limit 0.2 t_R;
* stability, per channel with Z = 4 contacts: h = 2 / (sqrt(Z k/m_eff + b^2) + b), b = Z gamma / (2 m_eff);
* the smallest grain of a size range: d (1 - p/2).
"""
from __future__ import annotations

import math

import pytest

from continuum.material import Contact, Material, Particles
from dem_cases.errors import DemInputError
from dem_cases.scenes.base import resolve_material
from dem_cases.timestep import check_timestep, contact_channels, default_step, timestep_limits

Z = 4


def h_limit(k, gamma, m_eff):
    b = Z * gamma / (2.0 * m_eff)
    return 2.0 / (math.sqrt(Z * k / m_eff + b * b) + b)


def sphere_mass(d, rho=2500.0):
    return rho * math.pi * d**3 / 6.0


def test_paper_limits_by_hand():
    """paper.toml: Hooke k_n = 2000 N/m, gamma_n = 5000 m*, gamma_t = 1000 m* (no spring), no rotation."""
    m = sphere_mass(0.002)  # 1.0471976e-05 kg
    ms = m / 2.0
    lim = timestep_limits(resolve_material("paper"), 1.0)
    # collision: pi sqrt(5.235988e-6 / 2000) = 1.607438e-4 s; / 20 = 8.03719e-6 s
    assert lim["collision_time_s"] == pytest.approx(math.pi * math.sqrt(ms / 2000.0), rel=1e-12)
    assert lim["collision_limit_s"] == pytest.approx(8.03719e-6, rel=1e-5)
    ch = {c["name"]: c["limit_s"] for c in lim["channels"]}
    # particle normal: Z k/m* = 1.527887e9 1/s^2, b = 4 x 5000 / 2 = 1e4 1/s -> 3.97242e-5 s
    assert ch["particle normal"] == pytest.approx(h_limit(2000.0, 5000.0 * ms, ms), rel=1e-12)
    assert ch["particle normal"] == pytest.approx(3.97242e-5, rel=1e-5)
    # a pure dashpot: h = 2 m_eff / (Z gamma) = 2 / (4 x 1000) = 5e-4 s, at the pair and at the wall
    assert ch["particle tangential"] == pytest.approx(5e-4, rel=1e-12)
    assert ch["wall tangential"] == pytest.approx(5e-4, rel=1e-12)
    # wall normal: m_eff = m, gamma = 5000 m: Z k/m = 7.639437e8, b = 1e4 -> 5.07705e-5 s
    assert ch["wall normal"] == pytest.approx(5.07705e-5, rel=1e-5)
    assert lim["stability_channel"] == "particle normal"
    assert lim["stability_limit_s"] == pytest.approx(3.97242e-5, rel=1e-5)
    assert "rayleigh_limit_s" not in lim  # no Young's modulus
    # the guard: 2 % below the smallest hand limit passes, 2 % above is refused, naming it
    assert check_timestep(resolve_material("paper"), 0.98 * 8.03719e-6, 1.0)["passed"]
    with pytest.raises(DemInputError, match=r"collision_time/20 = 8\.04e-06 s .*ratio 1\.02"):
        check_timestep(resolve_material("paper"), 1.02 * 8.03719e-6, 1.0)
    # the scene's default step: 1/50 of t_c (3.21488e-6 s) is below half the stability limit (1.99e-5 s)
    assert default_step(lim, 1.0 / 50.0, 0.1) == 3.21e-6


def test_glass_limits_by_hand():
    """glass.toml: Hertz E = 5 MPa, nu = 0.45, e = 0.5, history with rotation, polydispersity 0.1:
    every limit is the smallest grain's, d = 0.002 (1 - 0.05) = 1.9 mm."""
    d = 0.0019
    r, m = d / 2, sphere_mass(d)
    rs, ms = r / 2, m / 2
    E, nu, e = 5e6, 0.45, 0.5
    ystar, gstar = E / (2 * (1 - nu**2)), E / (4 * (2 - nu) * (1 + nu))
    beta = math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)
    lim = timestep_limits(resolve_material("glass"), 1.0)
    assert lim["diameter_m"] == pytest.approx(d, rel=1e-15)
    tc = 2.87 * (ms * ms / (rs * ystar * ystar * 1.0)) ** 0.2
    assert lim["collision_time_s"] == pytest.approx(tc, rel=1e-12)
    assert lim["collision_limit_s"] == pytest.approx(1.21310e-5, rel=1e-5)
    shear = E / (2 * (1 + nu))
    t_r = math.pi * r * math.sqrt(2500.0 / shear) / (0.1631 * nu + 0.8766)
    assert lim["rayleigh_time_s"] == pytest.approx(t_r, rel=1e-12)
    assert lim["rayleigh_limit_s"] == pytest.approx(2.39258e-5, rel=1e-5)
    # the impact overlap at 1 m/s: (15 m* v^2 / (16 Y* sqrt(R*)))^(2/5); the tangential channel:
    # k_t = 8 G* sqrt(R* delta), gamma_t = -2 sqrt(5/6) beta sqrt(k_t m*), m_eff = 2/7 m*
    delta = (15 * ms / (16 * ystar * math.sqrt(rs))) ** 0.4
    kt = 8 * gstar * math.sqrt(rs * delta)
    gt = -2 * math.sqrt(5 / 6) * beta * math.sqrt(kt * ms)
    ch = {c["name"]: c for c in lim["channels"]}
    assert ch["particle tangential"]["overlap_m"] == pytest.approx(delta, rel=1e-12)
    assert ch["particle tangential"]["limit_s"] == pytest.approx(h_limit(kt, gt, 2 / 7 * ms), rel=1e-12)
    assert lim["stability_channel"] == "particle tangential"
    assert lim["stability_limit_s"] == pytest.approx(1.93041e-5, rel=1e-5)
    # refused just above the collision limit, the smallest of the three
    with pytest.raises(DemInputError, match=r"collision_time/20 = 1\.21e-05 s"):
        check_timestep(resolve_material("glass"), 1.02 * 1.21310e-5, 1.0)
    assert check_timestep(resolve_material("glass"), 0.98 * 1.21310e-5, 1.0)["passed"]


def _hooke(wall: dict, polydispersity=0.0):
    base = dict(normal="hooke/stiffness", tangential="no_history", rotation=False, friction=0.5,
                kn=2000.0, kt=500.0, gamman=100.0, gammat=100.0)
    return Material(particles=Particles(diameter=0.002, density=2500.0, packing_fraction=0.6,
                                        polydispersity=polydispersity),
                    contact=Contact(**base), wall=Contact(**{**base, **wall}))


def test_a_stiffer_wall_sets_the_collision_limit():
    """A wall four times stiffer than the pairs: its law's collision time is half the pairs', and
    it is the one the guard counts (the wall law on the two-sphere geometry, m* = m/2:
    pi sqrt(m*/8000) = 8.03719e-5 s against 1.607438e-4 s)."""
    ms = sphere_mass(0.002) / 2
    lim = timestep_limits(_hooke(dict(kn=8000.0)), 1.0)
    assert lim["collision_time_s"] == pytest.approx(math.pi * math.sqrt(ms / 8000.0), rel=1e-12)
    assert lim["collision_limit_s"] == pytest.approx(4.01859e-6, rel=1e-5)
    # ... and a softer wall leaves the pairs' time
    soft = timestep_limits(_hooke(dict(kn=500.0)), 1.0)
    assert soft["collision_time_s"] == pytest.approx(math.pi * math.sqrt(ms / 2000.0), rel=1e-12)
    # the stability channel of the stiff wall: k = 8000 N/m on m_eff = m, gamma = 100 m
    ch = {c["name"]: c for c in lim["channels"]}
    m = 2 * ms
    assert ch["wall normal"]["stiffness_N_m"] == 8000.0
    assert ch["wall normal"]["limit_s"] == pytest.approx(h_limit(8000.0, 100.0 * m, m), rel=1e-12)


def test_polydisperse_smallest_grain_sets_the_limits():
    """p = 0.4: the smallest grain is 0.002 (1 - 0.2) = 1.6 mm, its mass 0.512 of the nominal one,
    and the Hooke collision time scales with sqrt(m*): 0.715542 x 1.607438e-4 s."""
    lim = timestep_limits(_hooke({}, polydispersity=0.4), 1.0)
    ms = sphere_mass(0.0016) / 2
    assert lim["diameter_m"] == pytest.approx(0.0016, rel=1e-15)
    assert lim["collision_time_s"] == pytest.approx(math.pi * math.sqrt(ms / 2000.0), rel=1e-12)
    assert lim["collision_time_s"] == pytest.approx(0.715542 * 1.607438e-4, rel=1e-5)


def test_hertz_wall_of_its_own_modulus():
    """A Hertz grain (E = 5 MPa) on a wall of 50 MPa, nu 0.3 both, wall restitution 0.3: the wall
    channel's overlap, stiffness and damping take the mixed Y* = 1/((1-nu^2)/E_p + (1-nu^2)/E_w)
    with R* = r, m* = m; the wall law's own collision time takes Y* = E_w / (2 (1 - nu^2))."""
    E_p, E_w, nu, e_w = 5e6, 5e7, 0.3, 0.3
    base = dict(normal="hertz", tangential="no_history", rotation=False, friction=0.5, youngs_modulus=E_p,
                poisson_ratio=nu, restitution=0.5)
    mat = Material(particles=Particles(diameter=0.002, density=2500.0, packing_fraction=0.6),
                   contact=Contact(**base), wall=Contact(**{**base, "youngs_modulus": E_w, "restitution": e_w}))
    r, m = 0.001, sphere_mass(0.002)
    ystar = 1.0 / ((1 - nu**2) / E_p + (1 - nu**2) / E_w)
    delta = (15 * m * 1.0**2 / (16 * ystar * math.sqrt(r))) ** 0.4
    k = 2 * ystar * math.sqrt(r * delta)  # d(4/3 Y* sqrt(R*) delta^1.5)/d delta
    beta = math.log(e_w) / math.sqrt(math.log(e_w) ** 2 + math.pi**2)
    gamma = -2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * ystar * math.sqrt(r * delta) * m)
    ch = {c["name"]: c for c in contact_channels(mat, 1.0)}
    wall = ch["wall normal"]
    assert wall["overlap_m"] == pytest.approx(delta, rel=1e-12)
    assert wall["stiffness_N_m"] == pytest.approx(k, rel=1e-12)
    assert wall["damping_N_s_m"] == pytest.approx(gamma, rel=1e-12)
    assert wall["limit_s"] == pytest.approx(h_limit(k, gamma, m), rel=1e-12)
    ys_w = E_w / (2 * (1 - nu**2))
    tc_wall = 2.87 * ((m / 2) ** 2 / (r / 2 * ys_w**2)) ** 0.2
    assert timestep_limits(mat, 1.0)["collision_time_s"] == pytest.approx(tc_wall, rel=1e-12)


def test_the_default_step_follows_the_material_steps_per_collision():
    """A scene's default step is collision time / the material's integration.steps_per_collision (50
    without the table), capped at half the stability limit: paper's t_c at the tube's demo impact
    speed is 1.607438e-4 s (above), so 25 steps give 6.43e-6 s and 50 give 3.21e-6 s."""
    import dataclasses

    from continuum.material import Integration
    from dem_cases.campaign import CaseSpec
    from dem_cases.pipeline import scene_overrides
    from dem_cases.scenes import get_scene
    scene = get_scene("tube")
    params, material = scene.make_params(scene_overrides(CaseSpec("tube", "paper", "demo", 1, np=1)), "demo")
    fifty = dataclasses.replace(material, integration=Integration(50.0))
    twenty_five = dataclasses.replace(material, integration=Integration(25.0))
    assert scene.default_timestep(params, fifty) == 3.21e-6
    assert scene.default_timestep(params, twenty_five) == 6.43e-6
    # half the stability limit (3.97242e-5 / 2 s) caps a default of 20 steps at the paper's collision limit
    assert scene.default_timestep(params, dataclasses.replace(material, integration=Integration(20.0))) == 8.04e-6
