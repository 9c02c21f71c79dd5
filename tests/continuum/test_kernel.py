"""Kernel integrals: the cubature against hand integrals, the printed closed forms against the cubature."""
import math

import numpy as np
import pytest
from scipy.special import gamma as G

from continuum.forcelaw import ForceLaw, law_for_material
from continuum.kernel import (MeasuredContacts, Cubature, closed_form, cubature_coefficients, fourth_order,
                              kernel_report, mean_field_acceleration, measured_coefficients, zero_integrals)
from continuum.material import load_material

D = 0.002  # m
M = 1.0e-5  # kg
KAPPA = 1.0e13  # 1/(kg m^3)


def law(cn, ct, regularity=0.0):
    return ForceLaw(elastic=lambda s: 100.0 * (D - s), normal_damping=cn, tangential_damping=ct,
                    support=D, mass=M, regularity=regularity)


# Hand integrals of Int_0^d f(s) s^4 ds for the laws below: constant, linear, Hertz-like (sqrt).
HAND = {
    "constant": (lambda s: 0.03 + 0 * s, D**5 / 5 * 0.03),
    "linear": (lambda s: 0.03 * (D - s) / D, 0.03 * D**5 / 30),
    "hertz-like": (lambda s: 0.03 * np.sqrt((D - s) / D), 0.03 * D**5 * G(5) * G(1.5) / G(6.5)),
}


@pytest.mark.parametrize("name", list(HAND))
def test_cubature_reproduces_hand_integrals_normal_only(name):
    f, integral = HAND[name]
    reg = 0.5 if name == "hertz-like" else 0.0
    c = cubature_coefficients(law(f, lambda s: 0 * s, reg), KAPPA)
    assert c.nu == pytest.approx(KAPPA * 2 * math.pi / 15 * integral, rel=1e-12)
    assert c.lam == pytest.approx(KAPPA * 4 * math.pi / 15 * integral, rel=1e-12)
    assert c.error_estimate < 1e-12 * abs(c.nu)


@pytest.mark.parametrize("name", list(HAND))
def test_cubature_reproduces_hand_integrals_tangential_only(name):
    """psi alone: nu = +(8 pi/15) kappa Int psi s^4 and lambda = -(4 pi/15) kappa Int psi s^4, by hand."""
    f, integral = HAND[name]
    reg = 0.5 if name == "hertz-like" else 0.0
    c = cubature_coefficients(law(lambda s: 0 * s, f, reg), KAPPA)
    assert c.nu == pytest.approx(KAPPA * 8 * math.pi / 15 * integral, rel=1e-12)
    assert c.lam == pytest.approx(-KAPPA * 4 * math.pi / 15 * integral, rel=1e-12)


LAWS = {
    "constant eta, no psi": (lambda s: 0.02 + 0 * s, lambda s: 0 * s, 0.0),
    "constant eta and psi": (lambda s: 0.02 + 0 * s, lambda s: 0.004 + 0 * s, 0.0),
    "linear eta and psi": (lambda s: 0.02 * (D - s) / D, lambda s: 0.004 * (D - s) / D, 0.0),
    "hertz-like eta and psi": (lambda s: 0.02 * ((D - s) / D) ** 0.25, lambda s: 0.004 * ((D - s) / D) ** 0.25, 0.25),
    "hertz-like eta, no psi": (lambda s: 0.02 * ((D - s) / D) ** 0.25, lambda s: 0 * s, 0.25),
}


@pytest.mark.parametrize("name", list(LAWS))
def test_printed_closed_form_against_cubature(name):
    """lambda as printed holds; nu as printed holds only without psi.

    The printed nu carries -4 psi; the integrand printed above (27) gives +4 psi, so the printed nu is
    off by exactly -(16 pi/15) kappa Int psi s^4 ds. The consistent closed form matches to 1e-12.
    """
    cn, ct, reg = LAWS[name]
    fl = law(cn, ct, reg)
    cub = cubature_coefficients(fl, KAPPA)
    printed = closed_form(fl, KAPPA, printed=True)
    consistent = closed_form(fl, KAPPA)
    assert printed.lam == pytest.approx(cub.lam, rel=1e-10)
    assert consistent.nu == pytest.approx(cub.nu, rel=1e-10)
    assert consistent.lam == pytest.approx(cub.lam, rel=1e-10)
    i_t = closed_form(law(lambda s: 0 * s, ct, reg), KAPPA).nu / (8 * math.pi / 15 * KAPPA)  # Int psi s^4
    assert cub.nu - printed.nu == pytest.approx(16 * math.pi / 15 * KAPPA * i_t, rel=1e-9, abs=1e-12 * cub.nu)
    if "no psi" in name:
        assert printed.nu == pytest.approx(cub.nu, rel=1e-10)
    else:
        assert abs(printed.nu - cub.nu) > 1e3 * cub.error_estimate


def test_cubature_converges_spectrally_for_hertz_with_substitution():
    """With s = d(1 - u^4) the (d - s)^(1/4) law is polynomial in u: errors fall geometrically to round-off.

    Without the substitution Gauss-Legendre sees the endpoint singularity and converges as
    n^(-2(1 + 1/4)) = n^(-2.5) (each ``n_radial`` here is the coarse count; the returned value uses 2n).
    """
    cn = lambda s: 0.02 * ((D - s) / D) ** 0.25
    exact = closed_form(law(cn, lambda s: 0 * s, 0.25), KAPPA).nu
    errs = [abs(cubature_coefficients(law(cn, lambda s: 0 * s, 0.25), KAPPA, n_radial=n).nu - exact) / exact
            for n in (3, 4, 5, 6)]
    assert errs[0] > 1e2 * errs[1] > 1e4 * errs[2]
    assert errs[-1] < 1e-13
    plain = [abs(cubature_coefficients(law(cn, lambda s: 0 * s, 0.0), KAPPA, n_radial=n).nu - exact) / exact
             for n in (8, 16, 32)]
    orders = [math.log2(plain[k] / plain[k + 1]) for k in range(2)]
    assert all(2.2 < o < 2.8 for o in orders), orders


def test_error_estimate_bounds_true_error():
    cn = lambda s: 0.02 * ((D - s) / D) ** 0.25
    fl = law(cn, lambda s: 0 * s, 0.0)  # no substitution: a real error to estimate
    exact = closed_form(fl, KAPPA).nu
    c = cubature_coefficients(fl, KAPPA, n_radial=6)
    assert abs(c.nu - exact) <= c.error_estimate
    assert c.error_estimate > 0


@pytest.mark.parametrize("material", ["paper", "glass"])
def test_chi_and_first_order_terms_integrate_to_zero(material):
    fl = law_for_material(load_material(f"dem_cases/materials/{material}.toml"))
    chi_rel, first_rel = zero_integrals(fl, 1.0)
    assert chi_rel < 1e-14 and first_rel < 1e-14
    chi2, first2 = zero_integrals(fl, 1.0, dimension=2)
    assert chi2 < 1e-14 and first2 < 1e-14


def test_general_kernel_on_quartic_fields_matches_fourth_order_coefficients():
    """Gamma of (26) on degree-4 polynomials (Taylor exact for m = 4; odd orders vanish)."""
    fl = law(lambda s: 0.02 * (D - s) / D, lambda s: 0.004 + 0 * s)
    a4, b4 = fourth_order(fl, KAPPA)
    cub = Cubature.ball(D, 16, 8, 16)
    # v = (z^4/24, 0, 0): Lap^2 v = e_x, div v = 0
    g1 = mean_field_acceleration(fl, KAPPA, lambda y: np.stack([y[:, 2] ** 4 / 24, 0 * y[:, 0], 0 * y[:, 0]], 1), cub)
    assert g1[0] == pytest.approx(a4, rel=1e-12)
    assert abs(g1[1]) + abs(g1[2]) < 1e-12 * abs(a4)
    # v = (x^4/24, 0, 0): Lap^2 v = e_x and grad Lap div v = e_x
    g2 = mean_field_acceleration(fl, KAPPA, lambda y: np.stack([y[:, 0] ** 4 / 24, 0 * y[:, 0], 0 * y[:, 0]], 1), cub)
    assert g2[0] == pytest.approx(a4 + b4, rel=1e-12)
    # a cubic field adds nothing (odd), a mixed quadratic+quartic field adds linearly
    g3 = mean_field_acceleration(fl, KAPPA, lambda y: np.stack([y[:, 0] ** 3 + y[:, 1] ** 2 * y[:, 2], 0 * y[:, 0], 0 * y[:, 0]], 1), cub)
    assert np.max(np.abs(g3)) < 1e-12 * abs(a4) / D**2
    nu = closed_form(fl, KAPPA).nu
    g4 = mean_field_acceleration(fl, KAPPA, lambda y: np.stack([y[:, 2] ** 2 / 2 + y[:, 2] ** 4 / 24, 0 * y[:, 0], 0 * y[:, 0]], 1), cub)
    assert g4[0] == pytest.approx(nu + a4, rel=1e-12)


def test_planar_closed_form_against_cubature():
    fl = law(lambda s: 0.02 * (D - s) / D, lambda s: 0.004 + 0 * s)
    cub = cubature_coefficients(fl, KAPPA, dimension=2)
    cf = closed_form(fl, KAPPA, dimension=2)
    assert cub.nu == pytest.approx(cf.nu, rel=1e-12)
    assert cub.lam == pytest.approx(cf.lam, rel=1e-12)
    # by hand: nu_2 = kappa (pi/8) Int [c_n + 3 c_t] s^3 ds
    by_hand = KAPPA * math.pi / 8 * (0.02 * D**4 / 20 + 3 * 0.004 * D**4 / 4)
    assert cf.nu == pytest.approx(by_hand, rel=1e-12)


def test_measured_contacts_reduce_to_uniform_integral():
    """Contacts drawn with density n 4 pi s^2 on [0, d] reproduce the g = 1 kernel (law of large numbers)."""
    mat = load_material("dem_cases/materials/paper.toml")
    fl = law_for_material(mat)
    p = mat.particles
    kappa = p.number_density / p.mass
    rng = np.random.default_rng(1)
    n_particles = 20000
    expected_contacts = p.number_density * 4 / 3 * math.pi * p.diameter**3 * n_particles / 2
    s = p.diameter * rng.random(int(expected_contacts)) ** (1 / 3)
    ones = np.ones_like(s)
    table = MeasuredContacts(p.radius * ones, p.radius * ones, p.mass * ones, p.mass * ones, s, n_particles)
    got = measured_coefficients(mat.contact, table)
    ref = closed_form(fl, kappa)
    assert got.nu == pytest.approx(ref.nu, rel=0.02)
    assert got.lam == pytest.approx(ref.lam, rel=0.02)


def test_measured_contacts_exact_for_one_distance():
    mat = load_material("dem_cases/materials/paper.toml")
    p = mat.particles
    s = np.full(30, p.diameter - 1e-5)
    table = MeasuredContacts(np.full(30, p.radius), np.full(30, p.radius), np.full(30, p.mass), np.full(30, p.mass), s, 10)
    got = measured_coefficients(mat.contact, table)
    cn, ct = 5000.0 * p.mass / 2, 1000.0 * p.mass / 2
    per = s[0] ** 2 * (cn / 30 + 2 * ct / 15) * (2 / p.mass)
    assert got.nu == pytest.approx(30 * per / 10, rel=1e-13)
    assert table.coordination == 6.0


def test_report_for_shipped_materials():
    paper = kernel_report(load_material("dem_cases/materials/paper.toml"))
    assert not paper.agree and paper.in_paper_family
    assert paper.cubature.nu == pytest.approx(paper.consistent.nu, rel=1e-12)
    # paper.toml by hand: c_n = gamman m/2, c_t = gammat m/2, Int c s^4 = c d^5/5
    p = load_material("dem_cases/materials/paper.toml").particles
    kappa = p.number_density / p.mass
    cn, ct = 5000.0 * p.mass / 2, 1000.0 * p.mass / 2
    assert paper.cubature.nu == pytest.approx(kappa * 2 * math.pi / 15 * (cn + 4 * ct) * p.diameter**5 / 5, rel=1e-12)
    assert paper.printed.nu == pytest.approx(kappa * 2 * math.pi / 15 * (cn - 4 * ct) * p.diameter**5 / 5, rel=1e-12)
    glass = kernel_report(load_material("dem_cases/materials/glass.toml"))
    assert not glass.in_paper_family and glass.printed.nu < 0 < glass.cubature.nu
    assert "ill-posed" in glass.message


@pytest.mark.parametrize("material", ["paper", "glass"])
def test_measured_contacts_polydisperse_vectorised_equals_per_contact(material):
    """One vectorised pair_coefficients call gives what a contact-by-contact evaluation gives."""
    from continuum.forcelaw import Pair, pair_coefficients
    from continuum.kernel import neighbour_weights

    mat = load_material(f"dem_cases/materials/{material}.toml")
    p = mat.particles
    rng = np.random.default_rng(3)
    n = 50
    ri = p.radius * (1 + 0.3 * (rng.random(n) - 0.5))
    rj = p.radius * (1 + 0.3 * (rng.random(n) - 0.5))
    mi, mj = p.density * 4 / 3 * math.pi * ri**3, p.density * 4 / 3 * math.pi * rj**3
    s = ri + rj - 1e-5 * rng.random(n)
    got = measured_coefficients(mat.contact, MeasuredContacts(ri, rj, mi, mj, s, 20))
    nu = lam = 0.0
    for k in range(n):
        _, _, gn, gt = pair_coefficients(mat.contact, Pair(ri[k], mi[k], rj[k], mj[k]), ri[k] + rj[k] - s[k])
        w_nu, w_lam = neighbour_weights(float(gn), float(gt), s[k])
        nu += (1 / mi[k] + 1 / mj[k]) * w_nu / 20
        lam += (1 / mi[k] + 1 / mj[k]) * w_lam / 20
    assert got.nu == pytest.approx(nu, rel=1e-12) and got.lam == pytest.approx(lam, rel=1e-12)


def test_paper_conditions_reported_for_liggghts_laws():
    """(6)-(8) hold for the LIGGGHTS laws; the flat core (9) does not (chi ~ k_n (d - s)/s grows as s -> 0)."""
    for name in ("paper", "glass"):
        rep = kernel_report(load_material(f"dem_cases/materials/{name}.toml"))
        holds = {c.split(" ", 1)[0]: h for c, h, _ in rep.conditions}
        assert holds == {"(6)": True, "(7)": True, "(8)": True, "(9)": False}
        assert [c["condition"][:3] for c in rep.to_json()["paper_conditions"]] == ["(6)", "(7)", "(8)", "(9)"]
    # chi = f/s, eta = c_n/s^2 and psi = c_t all constant: the flat core (9) holds
    flat = ForceLaw(elastic=lambda s: 100.0 * s, normal_damping=lambda s: 0.02 * s**2 / D**2,
                    tangential_damping=lambda s: 0 * s + 0.004, support=D, mass=M)
    from continuum.forcelaw import family_report
    rows = {c.split(" ", 1)[0]: h for c, h, _ in family_report(flat)}
    assert rows == {"(6)": True, "(7)": True, "(8)": True, "(9)": True}
