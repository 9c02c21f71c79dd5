"""Hand-computed reference cases for the coarse-graining: 1–3 particles and 1–2 contacts whose cell
averages follow from the definitions in closed form (the values come from this file, not from
`dcw cg`; the committed `cg_reference` files guard against regressions, these against errors).

The set-ups are chosen so that every weight is a simple fraction:

- a Heaviside kernel of cutoff c = 1.5 h centred on a cell centre covers that cell and its two
  neighbours exactly: weight 1/3 in each (cell average = 1/(3 V_cell) per unit of the quantity);
- a symmetric kernel of cutoff c ≤ h/2 centred on a cell centre lies inside that cell (weight 1);
  along a branch from one cell centre to the next, by the symmetry W(x) + W(−x) = 1 of its
  antiderivative, half of ψ falls in each of the two cells, for every kernel;
- a Heaviside kernel of cutoff h/2 moving along a branch spends a fraction that is linear in the
  position along it in each cell, so ψ's cell shares are integrals of s, 1 − s and their products.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from coarse.fields import BoundaryContacts, CoarseGrainer, Contacts, Particles
from coarse.grid import Domain, parse_geometry
from coarse.kernels import Kernel

H = 0.002  # cell width along z, m
BOX = Domain((0.0, 0.0, 0.0), (0.004, 0.003, 6 * H), (True, True, True))
AREA = 0.004 * 0.003  # cross-section of the profile, m^2
V_CELL = AREA * H  # m^3
KINETIC = ("density", "momentum", "velocity", "kinetic_stress")


def _profile():
    return parse_geometry("profile:z", BOX, 6)


def _at_cells(cells, xy=((0.001, 0.0012),)):
    """Positions at the z centres of the given cells (x, y anywhere: the profile averages them)."""
    xy = list(xy) * len(cells) if len(xy) == 1 else list(xy)
    return np.array([[x, y, (k + 0.5) * H] for (x, y), k in zip(xy, cells)])


# --------------------------------------------------------------------------------- point fields
def test_density_and_momentum_of_two_particles():
    """Heaviside c = 1.5 h: A (cell 1) puts m_A/3 in cells 0, 1, 2, B (cell 2) m_B/3 in 1, 2, 3."""
    m = np.array([1e-5, 3e-5])
    v = np.array([[0.1, 0.0, 0.3], [-0.2, 0.05, 0.1]])
    P = Particles(_at_cells([1, 2]), v, m, [1e-3, 1e-3])
    f = CoarseGrainer(_profile(), Kernel("heaviside", 1.5 * H), fields=("density", "momentum")).compute(P).fields
    third = 1.0 / (3.0 * V_CELL)
    rho = third * np.array([m[0], m[0] + m[1], m[0] + m[1], m[1], 0.0, 0.0])
    np.testing.assert_allclose(f["density"], rho, rtol=1e-12, atol=1e-9)
    ja, jb = m[0] * v[0], m[1] * v[1]
    j = third * np.array([ja, ja + jb, ja + jb, jb, 0 * ja, 0 * ja])
    np.testing.assert_allclose(f["momentum"], j, rtol=1e-12, atol=1e-12)


def test_lucy_point_weights_from_the_polynomial():
    """Lucy, c = h, one particle at a cell centre: its cell holds 2∫₀^½ (5/4)(1+3q)(1−q)³ dq = 57/64
    of the mass and each neighbour 7/128 (the polynomial 1 − 6q² + 8q³ − 3q⁴ integrated exactly)."""
    def lucy_mass(a, b):  # ∫_a^b (5/4)(1 − 6q² + 8q³ − 3q⁴) dq with fractions
        prim = lambda q: Fraction(5, 4) * (q - 2 * q ** 3 + 2 * q ** 4 - Fraction(3, 5) * q ** 5)
        return prim(b) - prim(a)
    centre = 2 * lucy_mass(Fraction(0), Fraction(1, 2))
    side = lucy_mass(Fraction(1, 2), Fraction(1))
    assert centre == Fraction(57, 64) and centre + 2 * side == 1
    P = Particles(_at_cells([3]), [[0.0, 0.0, 0.0]], [2e-5], [1e-3])
    rho = CoarseGrainer(_profile(), Kernel("lucy", H), fields=("density",)).compute(P).fields["density"]
    np.testing.assert_allclose(rho * V_CELL / 2e-5, [0, 0, float(side), float(centre), float(side), 0],
                               rtol=1e-13, atol=1e-15)


def test_density_on_a_volume_grid():
    """3D, Heaviside c = 1.5 h on a cubic grid: 1/27 of the mass in each of the 27 cells around."""
    dom = Domain((0.0, 0.0, 0.0), (5 * H, 5 * H, 5 * H), (True, True, True))
    g = parse_geometry("volume", dom, (5, 5, 5))
    P = Particles([[2.5 * H, 1.5 * H, 3.5 * H]], [[0.0, 0.0, 0.0]], [2.7e-5], [1e-3])
    rho = CoarseGrainer(g, Kernel("heaviside", 1.5 * H), fields=("density",)).compute(P).fields["density"]
    expect = np.zeros((5, 5, 5))
    expect[1:4, 0:3, 2:5] = 2.7e-5 / 27 / H ** 3
    np.testing.assert_allclose(rho, expect, rtol=1e-12, atol=1e-9)


# ------------------------------------------------------------------------------- kinetic stress
def _scatter(m, v):
    """Σ m (v − V)⊗(v − V) with V the mass-weighted mean: what a cell holding these particles with
    equal weights contains (times the weight over the cell volume)."""
    m, v = np.asarray(m, float), np.asarray(v, float)
    dv = v - (m[:, None] * v).sum(0) / m.sum()
    return np.einsum("n,ni,nj->ij", m, dv, dv)


M2 = np.array([1e-5, 3e-5])
V2 = np.array([[0.1, 0.0, 0.3], [-0.2, 0.05, 0.1]])  # Δv = (0.3, −0.05, 0.2): every off-diagonal ≠ 0


def test_kinetic_stress_two_particles_velocity_at_the_grid():
    """V at the grid: the cells that see both particles hold (1/3V) μ Δv⊗Δv (μ the reduced mass),
    the cells that see one hold 0; e.g. σ_xz = (1/3V) μ 0.3·0.2 = 6.25 Pa."""
    P = Particles(_at_cells([1, 2]), V2, M2, [1e-3, 1e-3])
    s = CoarseGrainer(_profile(), Kernel("heaviside", 1.5 * H), fields=KINETIC,
                      kinetic_velocity="grid").compute(P).fields["kinetic_stress"]
    mu = M2[0] * M2[1] / M2.sum()
    dv = V2[0] - V2[1]
    both = mu * np.outer(dv, dv) / (3 * V_CELL)
    assert both[0, 2] == pytest.approx(6.25, rel=1e-12)
    for k, expect in ((0, 0 * both), (1, both), (2, both), (3, 0 * both)):
        np.testing.assert_allclose(s[k], expect, rtol=1e-12, atol=1e-12 * np.abs(both).max())
    assert np.all(np.isnan(s[4:]))  # no mass there: masked, not 0


def test_kinetic_stress_two_particles_velocity_at_the_particle():
    """V at the particle: A sees cells 0, 1, 2 with V = v_A, V̄, V̄, so V_A = (v_A + 2V̄)/3 and
    v_A − V_A = (2/3)(m_B/M) Δv (B likewise, −(2/3)(m_A/M) Δv). Cell 0 holds
    (1/3V) m_A (4/9)(m_B/M)² Δv⊗Δv, cells 1 and 2 (1/3V)(4/9) μ Δv⊗Δv, cell 3 (1/3V) m_B (4/9)(m_A/M)² Δv⊗Δv."""
    P = Particles(_at_cells([1, 2]), V2, M2, [1e-3, 1e-3])
    s = CoarseGrainer(_profile(), Kernel("heaviside", 1.5 * H), fields=KINETIC,
                      kinetic_velocity="particle").compute(P).fields["kinetic_stress"]
    ma, mb = M2
    M = ma + mb
    dd = np.outer(V2[0] - V2[1], V2[0] - V2[1]) * 4 / 9 / (3 * V_CELL)
    expect = [ma * (mb / M) ** 2 * dd, ma * mb / M * dd, ma * mb / M * dd, mb * (ma / M) ** 2 * dd]
    assert expect[0][0, 2] == pytest.approx(2.0833333333333335, rel=1e-12)
    for k in range(4):
        np.testing.assert_allclose(s[k], expect[k], rtol=1e-12, atol=1e-12 * np.abs(dd).max() * ma)


def test_kinetic_stress_three_particles_full_tensor():
    """A and C in cell 1, B in cell 2 (V at the grid): cell 0 holds the scatter of {A, C}, cells 1
    and 2 that of {A, B, C} (rank 2, the most three deviations summing to zero can span), cell 3
    none (B alone); every component checked."""
    m = np.array([1e-5, 3e-5, 2e-5])
    v = np.array([[0.1, 0.0, 0.3], [-0.2, 0.05, 0.1], [0.05, -0.3, -0.2]])
    P = Particles(_at_cells([1, 2, 1]), v, m, [1e-3] * 3)
    s = CoarseGrainer(_profile(), Kernel("heaviside", 1.5 * H), fields=KINETIC).compute(P).fields["kinetic_stress"]
    ac = _scatter(m[[0, 2]], v[[0, 2]]) / (3 * V_CELL)
    abc = _scatter(m, v) / (3 * V_CELL)
    assert np.linalg.matrix_rank(abc) == 2
    for k, expect in ((0, ac), (1, abc), (2, abc), (3, 0 * abc)):
        np.testing.assert_allclose(s[k], expect, rtol=1e-12, atol=1e-12 * np.abs(abc).max())


# ------------------------------------------------------------------------------- contact stress
F1 = np.array([0.02, -0.01, 0.3])  # N, force on i from j


@pytest.mark.parametrize("kernel", [Kernel("heaviside", 0.5 * H), Kernel("lucy", 0.5 * H), Kernel("gauss", H / 6)],
                         ids=lambda k: k.name)
def test_contact_between_neighbouring_cell_centres(kernel):
    """i at the centre of cell 3, j at the centre of cell 2, c ≤ h/2: half of f⊗b in each cell,
    b = r_i − r_j = (0.0005, −0.0003, h) m."""
    ri = _at_cells([3])[0]
    rj = ri - np.array([0.0005, -0.0003, H])
    P = Particles([ri, rj], np.zeros((2, 3)), [1e-5, 1e-5], [1e-3, 1e-3])
    s = CoarseGrainer(_profile(), kernel, fields=("contact_stress",)).compute(
        P, Contacts([ri], [rj], [F1])).fields["contact_stress"]
    half = 0.5 * np.outer(F1, ri - rj) / V_CELL
    for k in range(6):
        np.testing.assert_allclose(s[k], half if k in (2, 3) else 0 * half, rtol=1e-12, atol=1e-12 * np.abs(half).max())


def test_contact_across_the_periodic_boundary():
    """i in the last cell, j in the first: the branch is the minimum image, b = (0, 0, −h)
    (not +5h), and the halves fall in cells 5 and 0."""
    ri, rj = _at_cells([5])[0], _at_cells([0])[0]
    P = Particles([ri, rj], np.zeros((2, 3)), [1e-5, 1e-5], [1e-3, 1e-3])
    s = CoarseGrainer(_profile(), Kernel("heaviside", 0.5 * H), fields=("contact_stress",)).compute(
        P, Contacts([ri], [rj], [F1])).fields["contact_stress"]
    half = 0.5 * np.outer(F1, [0.0, 0.0, -H]) / V_CELL
    for k in range(6):
        np.testing.assert_allclose(s[k], half if k in (0, 5) else 0 * half, rtol=1e-12, atol=1e-12 * np.abs(half).max())


def test_wall_contact_stress_and_boundary_force():
    """A particle at the centre of cell 3 touching a wall at the lower edge of that cell (Heaviside
    c = h/2): along r_i → c the kernel's share below the edge grows linearly from 0 to 1/2, so
    cell 2 gets ∫₀^½ u du / ½ = 1/4 of f⊗b and cell 3 gets 3/4, b = r_i − c = (0, 0, h/2);
    the boundary force density f φ(r − c) is split 1/2, 1/2 between the cells meeting at c."""
    r = _at_cells([3])[0]
    c = r - np.array([0.0, 0.0, 0.5 * H])
    P = Particles([r], [[0.0, 0.0, 0.0]], [1e-5], [1e-3])
    ff = CoarseGrainer(_profile(), Kernel("heaviside", 0.5 * H), fields=("contact_stress", "boundary_force")).compute(
        P, None, BoundaryContacts([r], [c], [F1])).fields
    fb = np.outer(F1, r - c) / V_CELL
    share = {2: 0.25, 3: 0.75}
    for k in range(6):
        np.testing.assert_allclose(ff["contact_stress"][k], share.get(k, 0.0) * fb, rtol=1e-12,
                                   atol=1e-12 * np.abs(fb).max())
        np.testing.assert_allclose(ff["boundary_force"][k], (0.5 if k in (2, 3) else 0.0) * F1 / V_CELL,
                                   rtol=1e-12, atol=1e-12 * np.abs(F1).max() / V_CELL)


def test_diagonal_contact_on_a_volume_grid():
    """3D grid (cube cells h), Heaviside c = h/2, branch from the centre of cell (2, 2, 1) to that of
    (1, 1, 1): along it the kernel's share in the x cell 2 is s and in the y cell 2 is s (s from 0
    at j to 1 at i), so ψ's shares are ∫s² = 1/3 at (2, 2), ∫(1−s)² = 1/3 at (1, 1) and
    ∫s(1−s) = 1/6 at (1, 2) and (2, 1); Gauss–Legendre with ≥ 2 nodes integrates them exactly."""
    dom = Domain((0.0, 0.0, 0.0), (4 * H, 4 * H, 4 * H), (True, True, True))
    g = parse_geometry("volume", dom, (4, 4, 4))
    ri, rj = np.array([2.5, 2.5, 1.5]) * H, np.array([1.5, 1.5, 1.5]) * H
    P = Particles([ri, rj], np.zeros((2, 3)), [1e-5, 1e-5], [1e-3, 1e-3])
    s = CoarseGrainer(g, Kernel("heaviside", 0.5 * H), fields=("contact_stress",)).compute(
        P, Contacts([ri], [rj], [F1])).fields["contact_stress"]
    fb = np.outer(F1, ri - rj) / H ** 3
    expect = np.zeros((4, 4, 4, 3, 3))
    for (a, b), w in {(2, 2): 1 / 3, (1, 1): 1 / 3, (1, 2): 1 / 6, (2, 1): 1 / 6}.items():
        expect[a, b, 1] = w * fb
    np.testing.assert_allclose(s, expect, rtol=1e-12, atol=1e-12 * np.abs(fb).max())
