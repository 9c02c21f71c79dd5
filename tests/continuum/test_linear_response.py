"""The linear response of a packing (continuum/linear_response.py), against numbers computed here by
hand or by finite differences of the force laws:

* K is minus the Jacobian of the elastic contact forces (Hooke and Hertz, with the prestress term),
  by central differences of the nonlinear force F_i = F_n(delta) n written out here, and, with a
  loaded tangential spring and rotations, of LIGGGHTS' history update (increment, projection onto
  the new tangent plane, k_t at the new overlap, torques -c n x F_t) written out here;
* C q' is the dashpot force of LIGGGHTS' law for a random relative motion, with the rotational part
  v_tr = v_t + d x (c_i w_i + c_j w_j)/r of the notes, and the torque -c_i n x F_t;
* K and C are symmetric, C and K without prestress positive semi-definite, rigid translations of a
  periodic packing are zero modes of both;
* with C = 0 the Verlet integration conserves E_h = 1/2 v'Mv + 1/2 q'(K - h^2/4 K M^-1 K)q to round-off;
* on a simple-cubic lattice a transverse and a longitudinal mode are exact (affine) eigenmodes:
  the fitted ring-down rate is gammat sin^2(ka/2) and gamman sin^2(ka/2) (derived in the test), which
  is the lattice's affine-damping viscosity nu = gamma a^2/2 times [sin(ka/2)/(ka/2)]^2.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from continuum.errors import ContinuumInputError
from continuum.linear_response import (affine_damping_rate, assemble, integrate, linearised_contacts, mode_projection,
                                       mode_shape, stability_limits)
from continuum.material import Contact
from reports.fits.ringdown import fit_ringdown

HOOKE = Contact(normal="hooke/stiffness", tangential="no_history", friction=1e6, rotation=False, kn=2000.0, kt=571.4,
                gamman=5000.0, gammat=1000.0)
HOOKE_HIST = Contact(normal="hooke/stiffness", tangential="history", friction=0.5, rotation=True, kn=2000.0,
                     kt=571.4, gamman=5000.0, gammat=1000.0)
HERTZ = Contact(normal="hertz", tangential="history", friction=0.5, rotation=True, youngs_modulus=5e6,
                poisson_ratio=0.45, restitution=0.5)
BIG = np.array([1.0, 1.0, 1.0])  # a box so large that no pair is an image
NOPER = np.array([False, False, False])


def _two(delta=1e-4, r=(1e-3, 0.8e-3), rho=2500.0, seed=0):
    rng = np.random.default_rng(seed)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    rad = np.array(r)
    x = np.array([[0.1, 0.1, 0.1], [0.0, 0.0, 0.0]])
    x[1] = x[0] - (rad.sum() - delta) * n
    m = rho * 4 / 3 * math.pi * rad**3
    return x, rad, m


def _elastic_force_hertz_or_hooke(law, x, rad, x_ref=None):
    """Force on particle 0 (N): F_n(delta) n, written out (Hooke: kn delta; Hertz: 4/3 Y* sqrt(R*)
    delta^1.5), plus for Hertz-Mindlin the history spring accumulated from ``x_ref``, to first order
    -k_t P_ref (dx_0 - dx_1), k_t = 8 G* sqrt(R* delta_ref), G* = Y/(4 (2 - nu)(1 + nu)) for equal materials."""
    d = x[0] - x[1]
    r = np.linalg.norm(d)
    delta = rad.sum() - r
    if law.normal == "hooke/stiffness":
        return law.kn * delta * d / r
    ys = 1.0 / (2 * (1 - law.poisson_ratio**2) / law.youngs_modulus)
    rs = rad[0] * rad[1] / rad.sum()
    f = 4.0 / 3.0 * ys * math.sqrt(rs) * delta**1.5 * d / r
    if x_ref is not None:
        d0 = x_ref[0] - x_ref[1]
        n0 = d0 / np.linalg.norm(d0)
        delta0 = rad.sum() - np.linalg.norm(d0)
        gs = law.youngs_modulus / (4 * (2 - law.poisson_ratio) * (1 + law.poisson_ratio))
        kt = 8 * gs * math.sqrt(rs * delta0)
        du = (x[0] - x_ref[0]) - (x[1] - x_ref[1])
        f = f - kt * (du - (du @ n0) * n0)
    return f


@pytest.mark.parametrize("law", [HOOKE, HERTZ], ids=["hooke", "hertz"])
def test_stiffness_is_minus_the_jacobian_of_the_elastic_force(law):
    x, rad, m = _two()
    d = np.linalg.norm(x[0] - x[1])
    cs = linearised_contacts(law, [0], [1], rad, m, [rad.sum() - d])
    sysm = assemble(x, rad, m, cs, BIG, NOPER, rotation=False)
    K = sysm.stiffness.toarray()
    h = 1e-9
    jac = np.zeros((6, 6))
    for col in range(6):
        xp, xm = x.copy(), x.copy()
        xp.flat[col] += h
        xm.flat[col] -= h
        fp, fm = _elastic_force_hertz_or_hooke(law, xp, rad, x), _elastic_force_hertz_or_hooke(law, xm, rad, x)
        jac[0:3, col] = (fp - fm) / (2 * h)
        jac[3:6, col] = -(fp - fm) / (2 * h)
    scale = np.max(np.abs(K))
    assert np.max(np.abs(K + jac)) < 1e-6 * scale
    # the prestress term is there: without it the perpendicular block misses F_n / r
    K0 = assemble(x, rad, m, cs, BIG, NOPER, rotation=False, prestress=False).stiffness.toarray()
    assert np.max(np.abs(K0 + jac)) > 1e-3 * scale
    # the residual force is the elastic force
    np.testing.assert_allclose(sysm.f0[:3], _elastic_force_hertz_or_hooke(law, x, rad), rtol=1e-12)


def test_damping_is_the_dashpot_force_with_rotation():
    law = HOOKE_HIST
    x, rad, m = _two()
    d = x[0] - x[1]
    r = np.linalg.norm(d)
    delta = rad.sum() - r
    cs = linearised_contacts(law, [0], [1], rad, m, [delta])
    sysm = assemble(x, rad, m, cs, BIG, NOPER, rotation=True)
    rng = np.random.default_rng(3)
    v, w = rng.normal(size=(2, 3)), rng.normal(size=(2, 3)) * 100
    q = np.concatenate([v.ravel(), w.ravel()])
    gen = -(sysm.damping @ q)
    # by hand: LIGGGHTS' dashpots gamma_n m*, gamma_t m* on v_n and v_tr; torques -c n x F_t
    mstar = m[0] * m[1] / m.sum()
    n = d / r
    vr = v[0] - v[1]
    vn = vr @ n
    ci, cj = rad[0] - delta / 2, rad[1] - delta / 2
    vtr = vr - vn * n - np.cross((ci * w[0] + cj * w[1]) / r, d)
    fn = -law.gamman * mstar * vn * n
    ft = -law.gammat * mstar * vtr
    np.testing.assert_allclose(gen[0:3], fn + ft, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(gen[3:6], -(fn + ft), rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(gen[6:9], -ci * np.cross(n, ft), rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(gen[9:12], -cj * np.cross(n, ft), rtol=1e-10, atol=1e-16)
    # the tangential spring (history) acts on the same relative motion, with k_t
    ft_k = -law.kt * vtr
    np.testing.assert_allclose(-(sysm.stiffness @ q)[6:9], -ci * np.cross(n, ft_k) + 0.0, rtol=1e-10, atol=1e-14)


def _random_packing(n=40, seed=1, phi=0.7):
    rng = np.random.default_rng(seed)
    rad = 1e-3 * (1 + 0.3 * (rng.random(n) - 0.5))
    L = (np.sum(4 / 3 * math.pi * rad**3) / phi) ** (1 / 3)
    x = rng.random((n, 3)) * L
    ii, jj = np.triu_indices(n, 1)
    d = x[ii] - x[jj]
    d -= np.rint(d / L) * L
    delta = rad[ii] + rad[jj] - np.linalg.norm(d, axis=1)
    keep = delta > 0
    m = 2500.0 * 4 / 3 * math.pi * rad**3
    return x, rad, m, ii[keep], jj[keep], delta[keep], np.full(3, L)


@pytest.mark.parametrize("law,rotation", [(HOOKE, False), (HOOKE_HIST, True), (HERTZ, True)],
                         ids=["hooke", "hooke-history-rotation", "hertz-rotation"])
def test_symmetry_definiteness_and_rigid_translations(law, rotation):
    x, rad, m, i, j, delta, box = _random_packing()
    assert len(i) > 20
    cs = linearised_contacts(law, i, j, rad, m, delta)
    per = np.array([True, True, True])
    s = assemble(x, rad, m, cs, box, per, rotation)
    K, C = s.stiffness.toarray(), s.damping.toarray()
    assert np.max(np.abs(K - K.T)) <= 1e-12 * np.max(np.abs(K))
    assert np.max(np.abs(C - C.T)) <= 1e-12 * np.max(np.abs(C))
    k0 = assemble(x, rad, m, cs, box, per, rotation, prestress=False).stiffness.toarray()
    assert np.linalg.eigvalsh(k0)[0] >= -1e-10 * np.max(np.abs(k0))
    assert np.linalg.eigvalsh(C)[0] >= -1e-10 * np.max(np.abs(C))
    for a in range(3):
        t = np.zeros(s.n_dof)
        t[a:3 * s.n_particles:3] = 1.0
        assert np.max(np.abs(K @ t)) <= 1e-12 * np.max(np.abs(K))
        assert np.max(np.abs(C @ t)) <= 1e-12 * np.max(np.abs(C))
    # the residual forces sum to zero (Newton's third law)
    assert abs(s.f0[0:3 * s.n_particles:3].sum()) < 1e-12 * np.abs(s.f0).max()


def test_verlet_conserves_the_modified_energy_without_damping():
    x, rad, m, i, j, delta, box = _random_packing(seed=2)
    cs = linearised_contacts(HOOKE_HIST, i, j, rad, m, delta)
    # without the prestress term K is positive semi-definite (a random, unbalanced packing's prestress
    # makes it indefinite, and the motion then grows for physical reasons)
    s = assemble(x, rad, m, cs, box, np.array([True, True, True]), True, prestress=False).with_damping(None)
    s.f0[:] = 0.0
    lim = stability_limits(s)
    dt = 0.3 * lim["undamped_s"]
    rng = np.random.default_rng(4)
    v0 = rng.normal(size=s.n_dof) / np.sqrt(s.mass) * 1e-3
    tr = integrate(s, v0, dt, 3000, [0, 3000], {})
    K, M = s.stiffness, s.mass

    def eh(q, v):
        return 0.5 * v @ (M * v) + 0.5 * q @ (K @ q) - dt**2 / 8 * (K @ q) @ ((K @ q) / M)
    e0, e1 = eh(np.zeros(s.n_dof), v0), eh(tr.final_q, tr.final_v)
    assert abs(e1 - e0) < 1e-11 * e0
    # and the plain energy is not conserved that well (the modified one is the invariant)
    plain = 0.5 * tr.final_v @ (M * tr.final_v) + 0.5 * tr.final_q @ (K @ tr.final_q)
    assert abs(plain - e0) > 1e3 * abs(e1 - e0)


def test_a_step_above_the_verlet_limit_is_refused():
    x, rad, m, i, j, delta, box = _random_packing(seed=2)
    s = assemble(x, rad, m, linearised_contacts(HOOKE, i, j, rad, m, delta), box, np.array([True] * 3), False)
    lim = stability_limits(s)
    with pytest.raises(ContinuumInputError, match="exceeds the Verlet limit"):
        integrate(s, np.zeros(s.n_dof), 1.01 * min(lim["undamped_s"], lim["dashpot_s"]), 10, [0], {})


def _lattice(n_side, a, rad):
    g = (np.arange(n_side) + 0.5) * a
    x = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    n = len(x)
    ii, jj = np.triu_indices(n, 1)
    d = x[ii] - x[jj]
    d -= np.rint(d / (n_side * a)) * n_side * a
    near = np.abs(np.linalg.norm(d, axis=1) - a) < 1e-9 * a
    return x, ii[near], jj[near]


@pytest.mark.parametrize("polarisation", ["transverse", "longitudinal"])
def test_simple_cubic_lattice_gives_the_affine_closed_form(polarisation):
    """SC lattice, spacing a, grains overlapping by delta, modes u(z) along x (transverse) or z.
    Only the z-bonds see relative motion (neighbours along x, y move alike), so plane n obeys
    m u_n'' = -k (2u_n - u_n+1 - u_n-1) - g (2u_n' - ...) with, per bond, transverse k = k_t - F_n/a,
    g = gammat m/2 (m* = m/2), longitudinal k = k_n, g = gamman m/2. For u_n = sin(k z_n):
    2 - 2 cos(ka) = 4 sin^2(ka/2), so Gamma = g 4 sin^2(ka/2)/(2m) = gamma sin^2(ka/2) (1/s), and
    the affine-damping viscosity of the lattice (dissipation of v = rate z per volume: one z-bond per
    a^3 at relative speed rate*a) is nu = g a^2/m = gamma a^2/2; Gamma = nu k^2/2 [sin(ka/2)/(ka/2)]^2."""
    law = Contact(normal="hooke/stiffness", tangential="history", friction=1e6, rotation=False, kn=2000.0,
                  kt=571.4, gamman=5000.0, gammat=1000.0)
    n_side, rad = 6, 1e-3
    delta = 2e-5
    a = 2 * rad - delta
    x, i, j = _lattice(n_side, a, rad)
    m = np.full(len(x), 2500.0 * 4 / 3 * math.pi * rad**3)
    cs = linearised_contacts(law, i, j, np.full(len(x), rad), m, np.full(len(i), delta))
    L = n_side * a
    s = assemble(x, np.full(len(x), rad), m, cs, np.full(3, L), np.array([True] * 3), rotation=False)
    assert np.max(np.abs(s.f0)) < 1e-12 * law.kn * delta
    k = 2 * math.pi / L
    comp = 0 if polarisation == "transverse" else 2
    gamma = law.gammat if polarisation == "transverse" else law.gamman
    expected = gamma * math.sin(k * a / 2) ** 2
    nu_lattice = gamma * a**2 / 2
    assert expected == pytest.approx(nu_lattice * k**2 / 2 * (math.sin(k * a / 2) / (k * a / 2)) ** 2, rel=1e-12)
    lo = np.zeros(3)
    phi = mode_shape(s, lo, k, comp)
    aff = affine_damping_rate(s, phi)
    assert aff["gamma_1_s"] == pytest.approx(expected, rel=1e-12)
    kb = (law.kt - law.kn * delta / a) if polarisation == "transverse" else law.kn
    assert aff["omega0_rad_s"] == pytest.approx(math.sqrt(kb * 4 * math.sin(k * a / 2) ** 2 / m[0]), rel=1e-12)
    # the integrated linear response, projected and fitted as the DEM's ring-down
    dt = 2e-7
    steps = np.arange(0, 20001, 20)
    v0 = 0.001 * phi
    tr = integrate(s, v0, dt, int(steps[-1]), steps,
                   {"A": lambda pos, vel: mode_projection(pos, vel, lo, np.full(3, L), k, comp)})
    rd = fit_ringdown(tr.time_s, tr.modes["A"], k, polarisation=polarisation)
    assert rd.kind == "oscillatory"
    # LIGGGHTS' Verlet with the dashpot on the half-step velocity, for one mode of rate Gamma and
    # step h: the half-step velocities obey w+ = (1 - 2 h Gamma) w - h omega0^2 x+, x+ = x + h w, whose
    # roots have |z|^2 = 1 - 2 h Gamma per step: the discrete envelope rate is -ln(1 - 2 h Gamma)/(2 h),
    # Gamma (1 + h Gamma) to first order (the DEM's own rates carry the same bias)
    discrete = -math.log(1 - 2 * dt * expected) / (2 * dt)
    assert rd.raw.value("gamma_1_s") == pytest.approx(discrete, rel=1e-6)
    assert rd.raw.value("gamma_1_s") == pytest.approx(expected, rel=2 * dt * expected)
    nu_name = "nu_m2_s" if polarisation == "transverse" else "nu_plus_lambda_m2_s"
    sinc2 = (math.sin(k * a / 2) / (k * a / 2)) ** 2
    assert rd.physical.value(nu_name) / sinc2 == pytest.approx(nu_lattice * discrete / expected, rel=1e-6)


def _liggghts_history_contact(law, x, rad, theta, xi0, x0, theta0):
    """Force and torques (N, N m) of one Hooke/Hertz-Mindlin history contact as LIGGGHTS' algorithm
    has them after a small quasi-static move from (x0, theta0) to (x, theta), written out here: the
    spring grows by the tangential relative displacement at the contact (with the reference
    geometry: the increment is first order), is projected onto the new tangent plane, and acts with
    k_t at the new overlap; F_n = k_n(delta) delta along the new n; torques -c n x F_t, c = r - delta/2."""
    def geom(xx):
        d = xx[0] - xx[1]
        r = np.linalg.norm(d)
        return d / r, rad.sum() - r
    n0, d0 = geom(x0)
    n, delta = geom(x)
    du = (x[0] - x0[0]) - (x[1] - x0[1])
    dth = [theta[0] - theta0[0], theta[1] - theta0[1]]
    c0 = rad - d0 / 2
    ds = du - (du @ n0) * n0 + np.cross(n0, c0[0] * dth[0] + c0[1] * dth[1])
    xi = xi0 + ds
    xi = xi - (xi @ n) * n
    rs = rad[0] * rad[1] / rad.sum()
    if law.normal == "hooke/stiffness":
        kn, kt = law.kn, law.kt
    else:
        ys = 1.0 / (2 * (1 - law.poisson_ratio**2) / law.youngs_modulus)
        gs = law.youngs_modulus / (4 * (2 - law.poisson_ratio) * (1 + law.poisson_ratio))
        kn, kt = 4 / 3 * ys * math.sqrt(rs * delta), 8 * gs * math.sqrt(rs * delta)
    ft = -kt * xi
    f = kn * delta * n + ft
    c = rad - delta / 2
    return np.concatenate([f, -f, -c[0] * np.cross(n, ft), -c[1] * np.cross(n, ft)])


@pytest.mark.parametrize("law", [HOOKE_HIST, HERTZ], ids=["hooke-history", "hertz-mindlin"])
def test_stiffness_with_a_loaded_tangential_spring_is_the_jacobian_of_liggghts_update(law):
    """With a spring already loaded (|F_t| = 0.3 F_n), K (springs, normal and tangential prestress,
    rotations) is minus the Jacobian of the history algorithm's force and torques, by central
    differences of the function above."""
    x0, rad, m = _two(seed=5)
    d0 = x0[0] - x0[1]
    r0 = np.linalg.norm(d0)
    n0 = d0 / r0
    delta0 = rad.sum() - r0
    t = np.cross(n0, [0.3, -0.5, 0.8])
    t /= np.linalg.norm(t)
    cs0 = linearised_contacts(law, [0], [1], rad, m, [delta0])
    kt0 = cs0.k_tangential_N_m[0]
    xi0 = 0.3 * cs0.normal_force_N[0] / kt0 * t
    ft0 = -kt0 * xi0
    cs = linearised_contacts(law, [0], [1], rad, m, [delta0], tangential_force_N=ft0[None])
    K = assemble(x0, rad, m, cs, BIG, NOPER, rotation=True).stiffness.toarray()
    th0 = np.zeros((2, 3))
    base = _liggghts_history_contact(law, x0, rad, th0, xi0, x0, th0)
    np.testing.assert_allclose(base, assemble(x0, rad, m, cs, BIG, NOPER, rotation=True).f0, rtol=1e-9, atol=1e-15)
    jac = np.zeros((12, 12))
    for col in range(12):
        for sign in (1, -1):
            x, th = x0.copy(), th0.copy()
            h = 1e-10 if col < 6 else 1e-7
            (x if col < 6 else th).flat[col % 6] += sign * h
            jac[:, col] += sign * _liggghts_history_contact(law, x, rad, th, xi0, x0, th0) / (2 * h)
    # the torque rows carry a lever arm (m): compare each block on its own scale
    for rows in (slice(0, 6), slice(6, 12)):
        for cols in (slice(0, 6), slice(6, 12)):
            scale = np.max(np.abs(jac[rows, cols]))
            assert np.max(np.abs(K[rows, cols] + jac[rows, cols])) < 2e-5 * scale, (rows, cols)
    # and the tangential geometric terms matter at this load
    unloaded = assemble(x0, rad, m, cs0, BIG, NOPER, True).stiffness.toarray()
    assert np.max(np.abs(unloaded + jac)) > 1e-3 * np.max(np.abs(jac))


def test_coulomb_excess_counts_a_spring_pushed_over_the_limit():
    """A Hooke history contact loaded to 0.9 mu F_n: a tangential move of 0.2 mu F_n / k_t along the
    load takes the spring force to 1.1 mu F_n (over), the opposite move to 0.7 mu F_n (under); a
    normal opening of 20 % of the overlap lowers the limit below 0.9 mu F_n (over)."""
    law = HOOKE_HIST
    x, rad, m = _two(seed=7)
    d = x[0] - x[1]
    n = d / np.linalg.norm(d)
    delta = rad.sum() - np.linalg.norm(d)
    t = np.cross(n, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    fn = law.kn * delta
    ft = -0.9 * law.friction * fn * t
    cs = linearised_contacts(law, [0], [1], rad, m, [delta], tangential_force_N=ft[None])
    s = assemble(x, rad, m, cs, BIG, NOPER, rotation=True)
    from continuum.linear_response import coulomb_excess
    zero = np.zeros(s.n_dof)
    assert coulomb_excess(s, cs, law.friction, zero, zero) == 0
    step = 0.2 * law.friction * fn / law.kt
    q = zero.copy()
    q[0:3] = step * t  # s_t = +step t: the spring force -k_t s_t adds along -t, the load's direction
    assert coulomb_excess(s, cs, law.friction, q, zero) == 1
    assert coulomb_excess(s, cs, law.friction, -q, zero) == 0
    q = zero.copy()
    q[0:3] = 0.2 * delta * n
    assert coulomb_excess(s, cs, law.friction, q, zero) == 1


def test_the_dashpots_work_closes_the_energy_balance_to_second_order_in_the_step():
    """E(0) - E(t) = D(t), the dashpots' work summed at every half kick, up to the springs' O(h^2):
    halving the step quarters the residual (6e-9 of the loss at a fifth of the step limit, measured);
    D is positive and, with C = 0, exactly zero."""
    x, rad, m, i, j, delta, box = _random_packing(seed=2)
    cs = linearised_contacts(HOOKE, i, j, rad, m, delta)
    s = assemble(x, rad, m, cs, box, np.array([True, True, True]), False, prestress=False)
    s.f0[:] = 0.0
    lim = stability_limits(s)
    rng = np.random.default_rng(5)
    v0 = rng.normal(size=s.n_dof) / np.sqrt(s.mass) * 1e-3
    t_end = 400 * 0.2 * min(lim["undamped_s"], lim["dashpot_s"])
    residual = []
    for n in (400, 800, 1600):
        tr = integrate(s, v0, t_end / n, n, [0, n // 4, n], {})
        e_loss = tr.energy_J[0] - tr.energy_J
        assert tr.dissipated_J[0] == 0.0 and np.all(tr.dissipated_J[1:] > 0)
        assert e_loss[-1] > 0.3 * tr.energy_J[0]  # the term under test is most of the energy
        residual.append(abs(e_loss[-1] - tr.dissipated_J[-1]) / e_loss[-1])
    assert residual[0] < 1e-7
    assert 3.0 < residual[0] / residual[1] < 5.0 and 3.0 < residual[1] / residual[2] < 5.0
    undamped = integrate(s.with_damping(None), v0, t_end / 400, 400, [0, 400], {})
    assert np.all(undamped.dissipated_J == 0.0)


def test_the_dashpots_work_splits_into_the_shapes_part_and_the_rest_as_sampled_powers_do():
    """The split of ``integrate(split_shape=phi)`` against the powers sampled at every step and
    integrated by the trapezoid, written out here: a^2 phi'C phi for the shape's own part,
    v_perp' C v_perp for the other motion and 2 a phi'C v_perp between them (a = phi'Mv/phi'Mphi,
    v_perp = v - a phi), on a random packing where the other motion takes a real part."""
    x, rad, m, i, j, delta, box = _random_packing(seed=3)
    cs = linearised_contacts(HOOKE, i, j, rad, m, delta)
    s = assemble(x, rad, m, cs, box, np.array([True, True, True]), False, prestress=False)
    s.f0[:] = 0.0
    lim = stability_limits(s)
    phi = mode_shape(s, np.zeros(3), 2 * math.pi / box[2], 0)
    C, M = s.damping, s.mass
    mm = phi @ (M * phi)

    def a_of(v):
        return (phi * M) @ v / mm
    n = 2000
    dt = 0.02 * min(lim["undamped_s"], lim["dashpot_s"])
    mon = {"p_aff": lambda q, v: a_of(v) ** 2 * (phi @ (C @ phi)),
           "p_other": lambda q, v: (v - a_of(v) * phi) @ (C @ (v - a_of(v) * phi)),
           "p_cross": lambda q, v: 2 * a_of(v) * (phi @ (C @ (v - a_of(v) * phi)))}
    tr = integrate(s, 1e-3 * phi, dt, n, np.arange(n + 1), {}, monitors=mon, split_shape=phi)

    def trap(y):
        return float(np.sum(0.5 * (y[1:] + y[:-1])) * dt)
    sampled_aff, sampled_other = trap(tr.modes["p_aff"]), trap(tr.modes["p_other"])
    split = tr.dissipation_split
    assert sampled_other > 0.1 * tr.dissipated_J[-1]  # the other motion takes a real part here
    assert split["affine"][-1] == pytest.approx(sampled_aff, rel=2e-3)
    assert split["other"][-1] == pytest.approx(sampled_other, rel=2e-3)
    cross = tr.dissipated_J[-1] - split["affine"][-1] - split["other"][-1]
    assert cross == pytest.approx(trap(tr.modes["p_cross"]), rel=2e-3, abs=2e-3 * tr.dissipated_J[-1])
