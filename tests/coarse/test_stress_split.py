"""The per-contact split into elastic, dashpot and sliding parts, the region stress (compression
positive) and -rho nu gamma_dot.

By hand: two spheres; an icosahedral shell of contacts (a spherical 5-design, so the isotropic
averages <n_x^2 n_y^2> = 1/15 and <n_y^2> = 1/3 are exact) in affine shear, where the dashpot stress
must equal rho nu gamma_dot with nu from continuum.kernel.measured_coefficients; and against real
two-particle LIGGGHTS runs (rotation, Coulomb cap, history at step 0).
"""
import math
import shutil
import subprocess

import numpy as np
import pytest

from coarse.errors import CoarseInputError as ReportInputError
from coarse.stress_split import ContactData, compare_dissipative_shear, region_stress, viscous_stress
from coarse.stress_split import split_forces
from continuum.forcelaw import Pair, PairLaw
from continuum.kernel import MeasuredContacts, measured_coefficients
from continuum.material import Contact

D, RHO_S = 0.002, 2500.0
R = D / 2
M = RHO_S * math.pi * D**3 / 6
PAPER = Contact(normal="hooke/stiffness", tangential="no_history", rotation=False, friction=1e6,
                kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0)


def split_with_material(contact, data, box_lengths_m=None):
    """The split with a material's particle-particle law."""
    return split_forces(PairLaw(contact), data, box_lengths_m)


def two(delta, v_i, v_j, contact=PAPER, **kw):
    data = ContactData(x_i=[0.0, 0.0, 0.0], x_j=[D - delta, 0.0, 0.0], v_i=v_i, v_j=v_j, delta=[delta],
                       r_i=R, r_j=R, m_i=M, m_j=M, **kw)
    return split_with_material(contact, data)


def test_two_spheres_by_hand():
    delta = 2e-5
    s = two(delta, [0.1, 0.3, -0.2], [-0.05, 0.0, 0.1])
    ms = M / 2
    # e_n = (x_i - x_j)/|.| = -x; v_n = (v_i - v_j).e_n = -0.15 (approaching); v_t = (0, 0.3, -0.3).
    np.testing.assert_allclose(s.elastic_N[0], [-2000.0 * delta, 0, 0], rtol=1e-14)
    np.testing.assert_allclose(s.dashpot_N[0], [-5000.0 * ms * 0.15, -1000.0 * ms * 0.3, 1000.0 * ms * 0.3],
                               rtol=1e-14)
    assert s.n_sliding == 0 and np.all(s.sliding_N == 0)
    V = 1e-6
    parts = region_stress(s, V)
    b = D - delta
    assert parts.elastic_pa[0, 0] == pytest.approx(2000.0 * delta * b / V, rel=1e-14)  # compression > 0
    assert parts.dashpot_pa[1, 0] == pytest.approx(1000.0 * ms * 0.3 * b / V, rel=1e-14)
    assert parts.dashpot_pa[0, 1] == 0.0


def test_coulomb_cap_goes_to_sliding():
    mu = 0.05
    capped = Contact(normal="hooke/stiffness", tangential="no_history", rotation=False, friction=mu,
                     kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0)
    delta = 2e-5
    s = two(delta, [0.1, 0.3, -0.2], [-0.05, 0.0, 0.1], contact=capped)
    ms = M / 2
    fn = 2000.0 * delta + 5000.0 * ms * 0.15
    assert s.n_sliding == 1
    np.testing.assert_allclose(s.sliding_N[0], -mu * fn * np.array([0, 1, -1]) / math.sqrt(2), rtol=1e-14)
    np.testing.assert_allclose(s.dashpot_N[0], [-5000.0 * ms * 0.15, 0, 0], rtol=1e-14)  # normal dashpot only
    off = Contact(normal="hooke/stiffness", tangential="off", rotation=False, kn=2000.0, gamman=5000.0)
    s_off = two(delta, [0.1, 0.3, -0.2], [-0.05, 0.0, 0.1], contact=off)
    np.testing.assert_allclose(s_off.dashpot_N[0], [-5000.0 * ms * 0.15, 0, 0], rtol=1e-14)


def test_history_split_needs_measured_force():
    hist = Contact(normal="hooke/stiffness", tangential="history", rotation=False, friction=0.5,
                   kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0)
    delta, ms = 2e-5, M / 2
    with pytest.raises(ReportInputError, match="force_tangential"):
        two(delta, [0, 0.3, 0], [0, 0, 0], contact=hist)
    spring = np.array([0.0, -2e-4, 0.0])
    stick = two(delta, [0, 0.3, 0], [0, 0, 0], contact=hist, force_tangential=spring - 1000.0 * ms * np.array([0, 0.3, 0]))
    assert stick.n_sliding == 0
    np.testing.assert_allclose(stick.elastic_N[0], [-2000.0 * delta, -2e-4, 0], rtol=1e-12)
    cap = 0.5 * 2000.0 * delta  # v_n = 0: |F_n| = k_n delta
    slide = two(delta, [0, 0.3, 0], [0, 0, 0], contact=hist, force_tangential=[0, -cap, 0])
    assert slide.n_sliding == 1 and slide.sliding_N[0, 1] == pytest.approx(-cap)
    assert np.all(slide.dashpot_N[0, 1:] == 0)


def icosahedron(rotation_seed=4):
    p = (1 + math.sqrt(5)) / 2
    v = np.array([[0, 1, p], [0, -1, p], [1, p, 0], [-1, p, 0], [p, 0, 1], [p, 0, -1]], dtype=float)
    v = np.vstack([v, -v])
    v /= np.linalg.norm(v, axis=1)[:, None]
    q, _ = np.linalg.qr(np.random.default_rng(rotation_seed).normal(size=(3, 3)))
    return v @ q.T


@pytest.mark.parametrize("tangential", ["no_history", "off"])
def test_affine_shear_matches_kernel(tangential):
    """Dashpot sigma_xy = rho nu gamma_dot and sigma_yx = rho lambda gamma_dot/2, nu, lambda from the kernel."""
    contact = PAPER if tangential == "no_history" else Contact(normal="hooke/stiffness", tangential="off",
                                                                rotation=False, kn=2000.0, gamman=5000.0)
    delta, gd = 3e-5, 7.0
    s = D - delta
    n_hat = icosahedron()
    x_j = s * n_hat
    x_i = np.zeros_like(x_j)
    v = lambda x: np.column_stack([gd * x[:, 1], 0 * x[:, 1], 0 * x[:, 1]])  # noqa: E731  u_x = gd y
    n_contacts, n_particles, V = 12, 13, 5e-8
    data = ContactData(x_i=x_i, x_j=x_j, v_i=v(x_i), v_j=v(x_j), delta=np.full(12, delta), r_i=R, r_j=R, m_i=M, m_j=M)
    parts = region_stress(split_with_material(contact, data), V)
    table = MeasuredContacts(np.full(12, R), np.full(12, R), np.full(12, M), np.full(12, M), np.full(12, s), n_particles)
    kern = measured_coefficients(contact, table)
    rho = n_particles * M / V  # bulk density of the region
    cmp = compare_dissipative_shear(parts, 0, 1, gd, kern.nu, rho, lambda_m2_s=kern.lam)
    assert cmp.meaningful and cmp.ratio == pytest.approx(1.0, rel=1e-12)
    assert cmp.transposed_dashpot_pa == pytest.approx(cmp.transposed_predicted_pa, rel=1e-12)
    assert cmp.dashpot_pa == pytest.approx(viscous_stress(kern.nu, rho, gd), rel=1e-12)
    # The elastic part is isotropic compression: (12/3) k_n delta s / V on the diagonal.
    np.testing.assert_allclose(parts.elastic_pa, 4 * 2000.0 * delta * s / V * np.eye(3), atol=1e-9 * 2000 * delta * s / V)
    assert n_contacts == parts.n_contacts


def test_periodic_image_and_bad_input():
    L = 0.01
    delta = 2e-5
    x_i = np.array([[0.0005, 0.005, 0.005]])
    x_j = x_i + np.array([[-(D - delta), 0, 0]]) + np.array([[L, 0, 0]])  # j's image across x = 0
    kw = dict(v_i=np.zeros((1, 3)), v_j=np.zeros((1, 3)), delta=[delta], r_i=R, r_j=R, m_i=M, m_j=M)
    with pytest.raises(ReportInputError, match="periodic image"):
        split_with_material(PAPER, ContactData(x_i=x_i, x_j=x_j, **kw))
    s = split_with_material(PAPER, ContactData(x_i=x_i, x_j=x_j, **kw), box_lengths_m=[L, np.inf, np.inf])
    np.testing.assert_allclose(s.branch_m, [[-(D - delta), 0, 0]], atol=1e-15)
    with pytest.raises(ReportInputError, match="r_i"):
        ContactData(x_i=x_i, x_j=x_j, **{**kw, "r_i": -1.0})
    with pytest.raises(ReportInputError, match="v_j: shape"):
        ContactData(x_i=x_i, x_j=x_j, **{**kw, "v_j": np.zeros((2, 3))})
    parts = region_stress(s, 1e-6)
    with pytest.raises(ReportInputError, match="gradient_axis"):
        compare_dissipative_shear(parts, 0, 0, 1.0, 1e-3, 1500.0)
    assert not compare_dissipative_shear(parts, 0, 1, 0.0, 1e-3, 1500.0).meaningful
    assert not compare_dissipative_shear(region_stress(s, 1e-6, mask=[False]), 0, 1, 1.0, 1e-3, 1500.0).meaningful
    with pytest.raises(ReportInputError, match="volume_m3"):
        region_stress(s, 0.0)


# --------------------------------------------------------------------------------------------------
# Against LIGGGHTS (two spheres, run 0; velocities and angular velocities through read_data)
# --------------------------------------------------------------------------------------------------
PROPS = {"friction": ("coefficientFriction", "peratomtypepair 1"), "kn": ("kn", "peratomtypepair 1"),
         "kt": ("kt", "peratomtypepair 1"), "gamman": ("gamman", "peratomtypepair 1"),
         "gammat": ("gammat", "peratomtypepair 1"), "youngs_modulus": ("youngsModulus", "peratomtype"),
         "poisson_ratio": ("poissonsRatio", "peratomtype"), "restitution": ("coefficientRestitution", "peratomtypepair 1")}


def liggghts_contact(tmp_path, contact, xj, vi, vj, wi, wj):
    data = ["LIGGGHTS data", "", "2 atoms", "1 atom types", ""] + [f"-0.01 0.01 {a}lo {a}hi" for a in "xyz"] + [
        "", "Atoms", "", f"1 1 {D!r} {RHO_S!r} 0 0 0", f"2 1 {D!r} {RHO_S!r} {xj[0]!r} {xj[1]!r} {xj[2]!r}", "",
        "Velocities", "", "1 " + " ".join(repr(float(c)) for c in (*vi, *wi)),
        "2 " + " ".join(repr(float(c)) for c in (*vj, *wj)), ""]
    (tmp_path / "two.data").write_text("\n".join(data))
    lines = ["atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
             "communicate single vel yes", "units si", "read_data two.data", "neighbor 0.001 bin",
             "neigh_modify delay 0"]
    for key, (name, kind) in PROPS.items():
        if getattr(contact, key) is not None:
            lines.append(f"fix p_{name} all property/global {name} {kind} {getattr(contact, key)!r}")
    lines += [f"pair_style gran model {contact.normal} tangential {contact.tangential}", "pair_coeff * *",
              "timestep 1e-8", "fix integr all nve/sphere",
              "compute cpl all pair/gran/local pos vel id force force_normal force_tangential delta",
              "dump dl all local 1 contacts.dump " + " ".join(f"c_cpl[{k}]" for k in range(1, 26)),
              'dump_modify dl format "' + " ".join(["%.17g"] * 25) + '"', "run 0"]
    (tmp_path / "in.two").write_text("\n".join(lines) + "\n")
    proc = subprocess.run([shutil.which("liggghts"), "-in", "in.two", "-log", "log.two", "-echo", "none"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]
    text = (tmp_path / "contacts.dump").read_text().splitlines()
    row = np.array(text[next(i for i, t in enumerate(text) if t.startswith("ITEM: ENTRIES")) + 1].split(), float)
    return row, ContactData(x_i=row[0:3], x_j=row[3:6], v_i=row[6:9], v_j=row[9:12], delta=[row[24]], r_i=R, r_j=R,
                            m_i=M, m_j=M, omega_i=np.array(wi, float), omega_j=np.array(wj, float),
                            force_tangential=row[21:24], force=row[15:18])


LIGGGHTS_CASES = {
    "no_history, rotating": (PAPER, (10.0, -5.0, 3.0), (0.0, 2.0, -1.0)),
    "no_history, Coulomb cap acts": (Contact(normal="hooke/stiffness", tangential="no_history", friction=0.02,
                                             kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0), (10.0, -5.0, 3.0),
                                     (0.0, 0.0, 0.0)),
    "hertz history at step 0": (Contact(normal="hertz", tangential="history", friction=0.5, youngs_modulus=5e6,
                                        poisson_ratio=0.45, restitution=0.5), (3.0, 0.0, -2.0), (0.0, 1.0, 0.0)),
}


@pytest.mark.liggghts
@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")
@pytest.mark.parametrize("name", list(LIGGGHTS_CASES))
def test_split_against_liggghts(tmp_path, name):
    contact, wi, wj = LIGGGHTS_CASES[name]
    xj, vi, vj = (D - 2e-5, 1e-4, 0.0), (0.1, 0.3, -0.2), (-0.05, 0.0, 0.1)
    row, data = liggghts_contact(tmp_path, contact, xj, vi, vj, wi, wj)
    s = split_with_material(contact, data)
    assert s.max_force_mismatch < 1e-12  # elastic + dashpot + sliding = LIGGGHTS' force on i
    # The elastic normal part is LIGGGHTS' normal force of the same contact at rest.
    (tmp_path / "rest").mkdir()
    rest, _ = liggghts_contact(tmp_path / "rest", contact, xj, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0))
    e_n = -s.branch_m[0] / np.linalg.norm(s.branch_m[0])
    np.testing.assert_allclose((s.elastic_N[0] @ e_n) * e_n, rest[18:21], rtol=1e-12, atol=1e-18)
    if "cap" in name:
        assert s.n_sliding == 1
        fn = np.linalg.norm(row[18:21])
        assert np.linalg.norm(s.sliding_N[0]) == pytest.approx(contact.friction * fn, rel=1e-12)
    else:
        assert s.n_sliding == 0
    if contact.tangential == "history":
        # At step 0 the spring has not been loaded (xi = 0): the whole tangential force is the dashpot,
        # which pins v_tr with rotation and the gamma_t of pair_coefficients.
        el_t = s.elastic_N[0] - (s.elastic_N[0] @ e_n) * e_n
        assert np.linalg.norm(el_t) < 1e-12 * np.linalg.norm(row[15:18])
        assert np.linalg.norm(row[21:24]) > 0.1 * np.linalg.norm(row[15:18])  # not a vacuous check


@pytest.mark.parametrize("contact", [
    Contact(normal="hertz", tangential="no_history", friction=0.3, youngs_modulus=5e6, poisson_ratio=0.45,
            restitution=0.5),
    Contact(normal="hooke", tangential="no_history", friction=0.3, youngs_modulus=5e6, poisson_ratio=0.3,
            restitution=0.7, characteristic_velocity=0.5),
], ids=["hertz", "hooke"])
def test_polydisperse_matches_pair_force(contact):
    """Many distinct pairs (the vectorised and the per-group paths) against continuum.forcelaw.pair_force."""
    from continuum.forcelaw import pair_force

    rng = np.random.default_rng(9)
    n = 100
    r_i, r_j = R * rng.uniform(0.9, 1.1, n), R * rng.uniform(0.9, 1.1, n)
    m_i, m_j = RHO_S * 4 / 3 * np.pi * r_i**3, RHO_S * 4 / 3 * np.pi * r_j**3
    delta = rng.uniform(1e-6, 3e-5, n)
    e = rng.normal(size=(n, 3))
    e /= np.linalg.norm(e, axis=1)[:, None]
    x_i = rng.uniform(0, 0.01, (n, 3))
    x_j = x_i - (r_i + r_j - delta)[:, None] * e  # e_n = (x_i - x_j)/|.| = e
    v_i, v_j = rng.normal(scale=0.1, size=(n, 3)), rng.normal(scale=0.1, size=(n, 3))
    s = split_with_material(contact, ContactData(x_i=x_i, x_j=x_j, v_i=v_i, v_j=v_j, delta=delta, r_i=r_i, r_j=r_j,
                                            m_i=m_i, m_j=m_j))
    for c in range(n):
        dv = v_i[c] - v_j[c]
        vn = dv @ e[c]
        fn, ft = pair_force(contact, Pair(r_i[c], m_i[c], r_j[c], m_j[c]), delta[c], vn, dv - vn * e[c])
        np.testing.assert_allclose(s.total_N[c], fn * e[c] + ft, rtol=1e-10, atol=1e-16)
    assert 0 < s.n_sliding < n  # mu = 0.3 caps some of them


@pytest.mark.liggghts
@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")
def test_periodic_lattice_in_shear_against_liggghts(tmp_path):
    """A 4x4x4 simple-cubic lattice at overlap delta in a periodic box, v_x = gd * y, run 0.

    Every contact force (periodic ones included: the dump gives the wrapped position of j, so the
    minimum image matters) is reproduced; the stresses are checked by hand. Without Lees-Edwards the
    velocity field jumps by -4 a gd across the y boundary, so the 16 boundary y-contacts cancel the
    48 interior ones exactly: sum over the box of f_x b_y = 0.
    """
    a, n, gd = D - 2e-5, 4, 7.0
    L = n * a
    lines = ["atom_style granular", "atom_modify map array", "boundary p p p", "newton off",
             "communicate single vel yes", "units si", f"lattice sc {a!r} origin 0.25 0.25 0.25",
             f"region box block 0 {L!r} 0 {L!r} 0 {L!r} units box",  # LIGGGHTS' region default is box units anyway
             "create_box 1 box", "create_atoms 1 box", f"set atom * diameter {D!r} density {RHO_S!r}",
             "neighbor 0.0005 bin", "neigh_modify delay 0"]
    for key, (name, kind) in PROPS.items():
        if getattr(PAPER, key) is not None:
            lines.append(f"fix p_{name} all property/global {name} {kind} {getattr(PAPER, key)!r}")
    lines += ["pair_style gran model hooke/stiffness tangential no_history", "pair_coeff * *", "timestep 1e-8",
              f"variable vx atom {gd!r}*y", "velocity all set v_vx 0 0 units box", "fix integr all nve",
              "compute cpl all pair/gran/local pos vel id force force_normal force_tangential delta",
              "dump dl all local 1 contacts.dump " + " ".join(f"c_cpl[{k}]" for k in range(1, 26)),
              'dump_modify dl format "' + " ".join(["%.17g"] * 25) + '"', "run 0"]
    (tmp_path / "in.sc").write_text("\n".join(lines) + "\n")
    proc = subprocess.run([shutil.which("liggghts"), "-in", "in.sc", "-log", "log.sc", "-echo", "none"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]
    text = (tmp_path / "contacts.dump").read_text().splitlines()
    rows = np.array([t.split() for t in text[next(i for i, t in enumerate(text) if t.startswith("ITEM: ENTRIES")) + 1:]],
                    float)
    assert rows.shape == (3 * n**3, 25)
    data = ContactData(x_i=rows[:, 0:3], x_j=rows[:, 3:6], v_i=rows[:, 6:9], v_j=rows[:, 9:12], delta=rows[:, 24],
                       r_i=R, r_j=R, m_i=M, m_j=M, force=rows[:, 15:18], force_tangential=rows[:, 21:24])
    with pytest.raises(ReportInputError, match="periodic image"):
        split_with_material(PAPER, data)
    s = split_with_material(PAPER, data, box_lengths_m=[L, L, L])
    assert s.max_force_mismatch < 1e-12
    V, delta, gt = L**3, rows[0, 24], 1000.0 * M / 2
    parts = region_stress(s, V)
    np.testing.assert_allclose(np.diag(parts.elastic_pa), n**3 * 2000.0 * delta * a / V, rtol=1e-12)
    assert abs(parts.dashpot_pa[0, 1]) < 1e-12 * 48 * gt * gd * a * a / V
    interior = rows[:, 14] == 0  # LIGGGHTS' periodic flag
    inner = region_stress(s, V, mask=interior)
    assert inner.dashpot_pa[0, 1] == pytest.approx(-n**2 * (n - 1) * gt * gd * a * a / V, rel=1e-12)


def test_frame_without_contacts():
    empty = ContactData(x_i=[], x_j=[], v_i=[], v_j=[], delta=[], r_i=[], r_j=[], m_i=[], m_j=[])
    s = split_with_material(PAPER, empty)
    parts = region_stress(s, 1e-6)
    assert parts.n_contacts == 0 and np.all(parts.total_pa == 0)
    cmp = compare_dissipative_shear(parts, 0, 1, 5.0, 1e-3, 1500.0)
    assert not cmp.meaningful and "no contacts" in cmp.reason


def test_cap_from_dumped_normal_force():
    """history: the cap test uses LIGGGHTS' own |F_n| when given (it may differ from ours)."""
    hist = Contact(normal="hooke/stiffness", tangential="history", rotation=False, friction=0.5,
                   kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0)
    delta = 2e-5
    fn_liggghts = 1.01 * 2000.0 * delta   # 1% off ours (v_n = 0)
    ft = [0.0, -0.5 * fn_liggghts, 0.0]   # exactly at LIGGGHTS' cap
    ours = two(delta, [0, 0.3, 0], [0, 0, 0], contact=hist, force_tangential=ft)
    dumped = two(delta, [0, 0.3, 0], [0, 0, 0], contact=hist, force_tangential=ft,
                 force_normal=[-fn_liggghts, 0.0, 0.0])
    assert ours.n_sliding == 0 and dumped.n_sliding == 1
