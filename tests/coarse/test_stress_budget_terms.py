"""Each term of the contact stress where it is non-zero and known by hand.

Simple shear of a cubic lattice stretches no bond (every v_n = 0), so the normal dashpot and its
affine prediction are zero whatever their coefficient, and equal spheres hide which radius or mass
enters a pair's law. Here: a uniaxial extension (every z-bond stretches at v_n = rate a), a pair of
unequal spinning spheres, unequal spheres in rigid rotation (the spin terms must cancel the
slip exactly), and a Hertz pair of unequal spheres, each against numbers computed here
from the formulas of LIGGGHTS' contact laws, not by the code under test.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from coarse.analysis import Frame, System, run
from coarse.field_analysis import FieldsOptions
from coarse.grid import Domain
from coarse.stress_budget import StressBudgetAnalysis
from coarse.stress_split import ContactData, split_forces
from continuum.forcelaw import Pair, PairLaw, pair_coefficients
from continuum.material import Contact

D, RHO_S = 0.002, 2500.0
M = RHO_S * math.pi * D**3 / 6.0
GAMMAN, GAMMAT = 5000.0, 1000.0  # 1/s: unequal, so that a coefficient taken for the other shows
PAPER = Contact(normal="hooke/stiffness", tangential="no_history", rotation=False, friction=1e6,
                kn=2000.0, kt=571.4, gamman=GAMMAN, gammat=GAMMAT)


class _Extension:
    """A simple-cubic lattice (spacing a, n^3 grains, periodic in x and y) stretched along z,
    v_z = rate (z - z_mid), every nearest-neighbour pair in contact with the law's force."""

    def __init__(self, rate=20.0, n=8, overlap=1e-6):
        a = D - overlap
        self.a, self.rate, self.n, self.overlap = a, rate, n, overlap
        idx = np.array([(i, j, k) for k in range(n) for j in range(n) for i in range(n)])
        self.pos = (idx + 0.5) * a
        L = n * a
        self.vel = np.zeros_like(self.pos)
        self.vel[:, 2] = rate * (self.pos[:, 2] - 0.5 * L)
        number = lambda i, j, k: i % n + n * (j % n) + n * n * k  # noqa: E731
        pairs = []
        for i, j, k in idx:
            p = number(i, j, k)
            pairs += [(p, number(i + 1, j, k)), (p, number(i, j + 1, k))]  # periodic in x, y
            if k + 1 < n:
                pairs.append((number(i, j, k + 1), p))  # i above j: e_n = +z
        i, j = np.array(pairs).T
        b = self.pos[i] - self.pos[j]
        b[:, :2] -= L * np.round(b[:, :2] / L)
        e = b / a
        dv = self.vel[i] - self.vel[j]
        vn = np.sum(dv * e, axis=1)
        ms = M / 2.0
        force = (2000.0 * overlap - GAMMAN * ms * vn)[:, None] * e - GAMMAT * ms * (dv - vn[:, None] * e)
        self.n_z_bonds = int(np.sum(np.abs(e[:, 2]) > 0.5))
        self.contacts = dict(id_i=i + 1, id_j=j + 1, pos_i=self.pos[i], pos_j=self.pos[j], force=force,
                             delta=np.full(len(i), overlap))
        self.system = System(ids=np.arange(1, n**3 + 1), types=np.ones(n**3, int), radius=np.full(n**3, D / 2),
                             mass=np.full(n**3, M), domain=Domain(np.zeros(3), np.full(3, L),
                                                                  np.array([True, True, False])),
                             has_contacts=True)

    n_frames = 1

    def frame(self, k):
        return Frame(index=0, time=0.0, step=0, position=self.pos, velocity=self.vel, contacts=self.contacts,
                     wall_contacts={})


def test_extension_normal_dashpot_and_its_affine_prediction_by_hand():
    """Every z-bond stretches at v_n = rate a, so its dashpot pulls with gamma_n m* rate a; one z-bond
    per grain in a column of spacing a carries sigma_zz = -gamma_n m* rate / a (tension, negative in
    the compression-positive convention), uniform away from the open faces (the chain of bonds
    covers z without gaps). No bond slides sideways: both tangential terms are zero. The affine flow
    is this very flow, so its prediction is the same number (to the CG velocity's interpolation, 2 %).
    The dissipated power is gamma_n m* (rate a)^2 per z-bond, exactly."""
    src = _Extension()
    law = PairLaw(PAPER)
    (b,) = run(src, [StressBudgetAnalysis(FieldsOptions(geometry="profile:z", width="1d"), law)])
    ms = M / 2.0
    hand = -GAMMAN * ms * src.rate / src.a  # Pa
    z = b.coords["z"]
    L = src.n * src.a
    interior = (z > 2.5 * D) & (z < L - 2.5 * D)
    assert interior.sum() >= 8
    np.testing.assert_allclose(b.parts["dashpot_normal"][interior, 2, 2], hand, rtol=1e-9)
    np.testing.assert_allclose(b.parts["affine_normal"][interior, 2, 2], hand, rtol=0.02)
    scale = abs(hand)
    assert np.abs(b.parts["dashpot_tangential"][interior]).max() < 1e-12 * scale
    assert np.abs(b.parts["affine_tangential"][interior]).max() < 0.02 * scale
    # the elastic part: k_n delta a per z-bond, one per grain volume a^3: k_n delta / a^2 (compression)
    np.testing.assert_allclose(b.parts["elastic"][interior, 2, 2], 2000.0 * src.overlap / src.a**2, rtol=1e-9)
    assert b.closure < 1e-12
    power = src.n_z_bonds * GAMMAN * ms * (src.rate * src.a) ** 2  # W
    assert src.n_z_bonds == src.n**2 * (src.n - 1)
    assert b.powers["power_normal_W"][0] == pytest.approx(power, rel=1e-12)
    assert b.powers["power_tangential_W"][0] == pytest.approx(0.0, abs=1e-12 * power)
    # the affine power sees the CG velocity, whose gradient at the open faces is not the rate
    assert b.powers["affine_power_normal_W"][0] == pytest.approx(power, rel=0.15)


# --------------------------------------------------------------------------- unequal, spinning spheres
R_I, R_J = 0.0012, 0.0008  # m: a polydisperse pair


def _mass(r):
    return RHO_S * 4.0 / 3.0 * math.pi * r**3


def test_unequal_spinning_pair_by_hand():
    """Sphere i at the origin, j along +x at r_i + r_j - delta, both spinning about z and
    approaching: e_n = -x, v_n = (v_i - v_j).e_n, and the contact point's tangential velocity is
    (c_i w_i + c_j w_j) y with c = r - delta/2 (each sphere's lever to the contact). The law's
    coefficients carry the reduced mass m* = m_i m_j / (m_i + m_j) of the two different masses."""
    delta, w_i, w_j, approach = 2e-5, 300.0, -120.0, 0.05
    m_i, m_j = _mass(R_I), _mass(R_J)
    ms = m_i * m_j / (m_i + m_j)
    dist = R_I + R_J - delta
    data = ContactData(x_i=[0.0, 0.0, 0.0], x_j=[dist, 0.0, 0.0], v_i=[approach, 0.0, 0.0], v_j=[0.0, 0.0, 0.0],
                       delta=[delta], r_i=R_I, r_j=R_J, m_i=m_i, m_j=m_j,
                       omega_i=[0.0, 0.0, w_i], omega_j=[0.0, 0.0, w_j])
    s = split_forces(PairLaw(PAPER), data)
    v_n = -approach  # (v_i - v_j).e_n with e_n = -x: approaching
    v_tr = (R_I - delta / 2) * w_i + (R_J - delta / 2) * w_j  # along +y
    np.testing.assert_allclose(s.elastic_N[0], [-2000.0 * delta, 0.0, 0.0], rtol=1e-14)
    np.testing.assert_allclose(s.dashpot_normal_N[0], [GAMMAN * ms * v_n, 0.0, 0.0], rtol=1e-12)  # -g v_n e_n
    np.testing.assert_allclose(s.dashpot_N[0] - s.dashpot_normal_N[0], [0.0, -GAMMAT * ms * v_tr, 0.0], rtol=1e-12)
    assert s.power_normal_W[0] == pytest.approx(GAMMAN * ms * v_n**2, rel=1e-12)
    assert s.power_tangential_W[0] == pytest.approx(GAMMAT * ms * v_tr**2, rel=1e-12)
    assert s.gamma_n[0] == pytest.approx(GAMMAN * ms, rel=1e-14)
    assert s.gamma_t[0] == pytest.approx(GAMMAT * ms, rel=1e-14)


def test_unequal_hertz_pair_coefficients_by_hand():
    """Hertz (LIGGGHTS ``model hertz``) for r_i != r_j: R* = r_i r_j/(r_i + r_j), m* likewise,
    Y* = E / (2 (1 - nu^2)) for one material, G* = E / (4 (2 - nu)(1 + nu));
    k_n = 4/3 Y* sqrt(R* delta), k_t = 8 G* sqrt(R* delta),
    gamma_n = -2 sqrt(5/6) beta sqrt(2 Y* sqrt(R* delta) m*), beta = ln e / sqrt(ln^2 e + pi^2);
    against a wall R* = r_i and m* = m_i."""
    E, nu, e = 5e6, 0.45, 0.5
    glass = Contact(normal="hertz", tangential="history", rotation=True, friction=0.5, youngs_modulus=E,
                    poisson_ratio=nu, restitution=e)
    delta = 3e-5
    m_i, m_j = _mass(R_I), _mass(R_J)
    ystar, gstar = E / (2 * (1 - nu**2)), E / (4 * (2 - nu) * (1 + nu))
    beta = math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)
    for pair, rs, ms in ((Pair(R_I, m_i, R_J, m_j), R_I * R_J / (R_I + R_J), m_i * m_j / (m_i + m_j)),
                         (Pair(R_J, m_j, R_I, m_i), R_I * R_J / (R_I + R_J), m_i * m_j / (m_i + m_j)),
                         (Pair(R_I, m_i, wall=True), R_I, m_i)):
        root = math.sqrt(rs * delta)
        kn, kt, gn, gt = (float(c) for c in pair_coefficients(glass, pair, delta))
        assert kn == pytest.approx(4.0 / 3.0 * ystar * root, rel=1e-12)
        assert kt == pytest.approx(8.0 * gstar * root, rel=1e-12)
        assert gn == pytest.approx(-2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(2.0 * ystar * root * ms), rel=1e-12)
        assert gt == pytest.approx(-2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(8.0 * gstar * root * ms), rel=1e-12)


def test_rigid_rotation_with_spins_dissipates_nothing():
    """Unequal spheres in contact, all turning as one rigid body (v = Omega x x, each spin = Omega):
    no contact point slides or separates, since the spin levers add up to the branch,
    (r_i - delta/2) + (r_j - delta/2) = |x_i - x_j|; every dashpot force and power is zero (frame
    indifference). Without the spins the contact points slip at Omega x (x_i - x_j) and the
    tangential dashpot is -gamma_t m* times that, by hand."""
    rng = np.random.default_rng(12)
    n = 50
    r_i, r_j = rng.uniform(0.7e-3, 1.3e-3, n), rng.uniform(0.7e-3, 1.3e-3, n)
    m_i, m_j = _mass(r_i), _mass(r_j)
    delta = rng.uniform(1e-6, 2e-5, n)
    e = rng.normal(size=(n, 3))
    e /= np.linalg.norm(e, axis=1)[:, None]
    x_i = rng.uniform(-0.01, 0.01, (n, 3))
    x_j = x_i - (r_i + r_j - delta)[:, None] * e  # e_n = (x_i - x_j)/|.| = e
    omega = np.array([3.0, -40.0, 25.0])  # rad/s
    spin = np.tile(omega, (n, 1))
    data = ContactData(x_i=x_i, x_j=x_j, v_i=np.cross(omega, x_i), v_j=np.cross(omega, x_j), delta=delta,
                       r_i=r_i, r_j=r_j, m_i=m_i, m_j=m_j, omega_i=spin, omega_j=spin)
    s = split_forces(PairLaw(PAPER), data)
    scale = GAMMAT * np.max(m_i) * np.linalg.norm(omega) * 2.6e-3  # the dashpot's size were it slipping
    assert np.abs(s.dashpot_N).max() < 1e-12 * scale
    assert np.abs(s.power_tangential_W).max() < 1e-20 and np.abs(s.power_normal_W).max() < 1e-20
    still = split_forces(PairLaw(PAPER), ContactData(x_i=x_i, x_j=x_j, v_i=data.v_i, v_j=data.v_j, delta=delta,
                                                     r_i=r_i, r_j=r_j, m_i=m_i, m_j=m_j))
    ms = m_i * m_j / (m_i + m_j)
    slip = np.cross(omega, x_i - x_j)  # tangential to e: no normal part
    np.testing.assert_allclose(still.dashpot_N, -(GAMMAT * ms)[:, None] * slip, rtol=1e-9, atol=1e-15 * scale)
