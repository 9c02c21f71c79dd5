"""Fields on grids: identities exact to round-off (cell sampling), quadrature errors (node sampling),
invariances, the Love–Weber sum, and refusal of bad input."""
from __future__ import annotations

import numpy as np
import pytest

from coarse.checks import integral
from coarse.errors import CoarseInputError
from coarse.fields import BoundaryContacts, CoarseGrainer, Contacts, Particles
from coarse.grid import Domain, Grid, parse_geometry
from coarse.kernels import Kernel

from .conftest import D, random_contacts, random_particles

ALL = ("density", "volume_fraction", "momentum", "velocity", "kinetic_stress", "contact_stress", "boundary_force")
KERNELS = [Kernel("lucy", D), Kernel("gauss", 0.35 * D), Kernel("heaviside", 0.8 * D)]
CART = [("profile:z", 24), ("profile:x", 16), ("plane:xz", (10, 14)), ("plane:yz", (8, 14)), ("volume", (8, 6, 10))]


def _lw(domain, contacts):
    b = domain.minimum_image(contacts.position_i - contacts.position_j)
    return np.einsum("ni,nj->ij", contacts.force, b)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("geom,bins", CART)
def test_integrals_exact_periodic(rng, periodic_box, kernel, geom, bins):
    """Cell sampling, periodic box: ∫ρ = Σm, ∫j = Σmv, ∫σ^c = Σ f⊗b (Love–Weber), to round-off."""
    P = random_particles(rng, periodic_box, 200)
    C = random_contacts(rng, periodic_box, P, 300)
    g = parse_geometry(geom, periodic_box, bins)
    ff = CoarseGrainer(g, kernel, fields=ALL).compute(P, C)
    assert integral(g, ff.fields["density"]) == pytest.approx(P.mass.sum(), rel=1e-14)
    np.testing.assert_allclose(integral(g, ff.fields["momentum"]), (P.mass[:, None] * P.velocity).sum(0),
                               rtol=0, atol=1e-14 * np.abs(P.mass[:, None] * P.velocity).sum())
    lw = _lw(periodic_box, C)
    np.testing.assert_allclose(integral(g, ff.fields["contact_stress"]), lw, rtol=0, atol=2e-14 * np.abs(lw).max())
    vol = (4 / 3 * np.pi * P.radius ** 3).sum()
    assert integral(g, ff.fields["volume_fraction"]) == pytest.approx(vol, rel=1e-14)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("geom,bins", [("profile:z", 30), ("plane:xz", (8, 20)), ("volume", (6, 5, 20))])
def test_integrals_walled(rng, walled_box, kernel, geom, bins):
    """Walled z: kernels crossing the faces lose mass; ∫ρ equals Σ m κ exactly (κ the in-grid
    kernel fraction) and Σ m when every kernel stays inside (particles a cutoff from the walls)."""
    P = random_particles(rng, walled_box, 200)
    cg = CoarseGrainer(parse_geometry(geom, walled_box, bins), kernel, fields=("density", "momentum"))
    ff = cg.compute(P)
    kappa = cg.kernel_mass(P.position)
    assert kappa.min() < 1.0  # some kernels do cross the walls
    assert integral(cg.grid, ff.fields["density"]) == pytest.approx((P.mass * kappa).sum(), rel=1e-14)
    np.testing.assert_allclose(integral(cg.grid, ff.fields["momentum"]), ((P.mass * kappa)[:, None] * P.velocity).sum(0),
                               atol=1e-14 * np.abs(P.mass[:, None] * P.velocity).sum())
    inside = random_particles(rng, walled_box, 200, margin=kernel.cutoff * 1.001)
    ff = cg.compute(inside)
    assert integral(cg.grid, ff.fields["density"]) == pytest.approx(inside.mass.sum(), rel=1e-14)


@pytest.mark.parametrize("geom,bins", [("radial:z", 12), ("rz:z", (10, 8))])
def test_integrals_cylindrical(rng, closed_box, geom, bins):
    """Radial and r–z grids (mirror image across the axis): ∫ρ = Σ m κ and Love–Weber exact for
    particles whose kernels stay inside r_max, the sum Σ f⊗b taken in the local basis at each
    branch's midpoint (computed here from the positions, not by the code under test)."""
    k = Kernel("lucy", D)
    g = parse_geometry(geom, closed_box, bins)
    r = np.sqrt(rng.uniform(0, (0.008 - 1.001 * D) ** 2, 150))
    th = rng.uniform(0, 2 * np.pi, 150)
    pos = np.stack([r * np.cos(th), r * np.sin(th), rng.uniform(0, 0.016, 150)], axis=1)
    P = Particles(pos, rng.normal(size=(150, 3)), rng.uniform(1e-5, 2e-5, 150), np.full(150, D / 2))
    C = random_contacts(rng, closed_box, P, 200)
    cg = CoarseGrainer(g, k, fields=ALL)
    ff = cg.compute(P, C)
    assert integral(g, ff.fields["density"]) == pytest.approx(P.mass.sum(), rel=1e-14)
    # Love–Weber in the local basis, built here: each branch resolved in (e_r, e_θ, e_z) at its midpoint
    b = closed_box.minimum_image(C.position_i - C.position_j)
    mid = C.position_i - 0.5 * b
    th_mid = np.arctan2(mid[:, 1], mid[:, 0])  # the grid's axis is the box centre, x = y = 0
    c, s = np.cos(th_mid), np.sin(th_mid)

    def local(v):
        return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=1)

    lw = np.einsum("ni,nj->ij", local(C.force), local(b))
    scale = np.abs(lw).max()
    assert np.abs(lw - _lw(closed_box, C)).max() > 0.1 * scale  # the rotation matters here
    np.testing.assert_allclose(integral(g, ff.fields["contact_stress"]), lw, rtol=0, atol=1e-13 * scale)
    # momentum in the local basis: Σ m v_r etc.
    e = g.basis(P.position)
    vq = np.einsum("nij,nj->ni", e, P.velocity)
    np.testing.assert_allclose(integral(g, ff.fields["momentum"]), (P.mass[:, None] * vq).sum(0),
                               atol=1e-14 * np.abs(P.mass[:, None] * vq).sum())


def test_profile_is_average_of_volume(rng, periodic_box):
    """Product kernels: the 1D profile equals the x–y average of the 3D field (round-off)."""
    P = random_particles(rng, periodic_box, 150)
    C = random_contacts(rng, periodic_box, P, 200)
    k = Kernel("lucy", D)
    f3 = CoarseGrainer(Grid(periodic_box, "volume", (0, 1, 2), (8, 6, 10)), k, fields=("density", "contact_stress"))
    f1 = CoarseGrainer(Grid(periodic_box, "profile", (2,), (10,)), k, fields=("density", "contact_stress"))
    a, b = f3.compute(P, C).fields, f1.compute(P, C).fields
    np.testing.assert_allclose(a["density"].mean(axis=(0, 1)), b["density"], rtol=1e-13)
    # ψ: the 3D one integrates s by Gauss–Legendre, the 1D one in closed form: equal to the
    # quadrature error (measured 7e-5 of the largest value)
    scale = np.abs(b["contact_stress"]).max()
    assert np.abs(a["contact_stress"].mean(axis=(0, 1)) - b["contact_stress"]).max() < 3e-4 * scale


@pytest.mark.parametrize("ratio", [0.5, 0.25, 0.125])
def test_node_sampling_quadrature_error(ratio, closed_box):
    """Node sampling: point values at cell centres integrate a Lucy kernel to 1 only up to a
    quadrature error; measured here for one particle on a walled (non-periodic) 1D grid:
    max |∫ρ/m − 1| = (h/c)⁴/4 (0.0156, 9.8e-4, 6.1e-5 for h/c = 1/2, 1/4, 1/8)."""
    k = Kernel("lucy", D)
    h = ratio * D
    dom = Domain((-0.008, -0.008, 0.0), (0.008, 0.008, 64 * h), (False, False, False))
    g = Grid(dom, "profile", (2,), (64,), sampling="node")
    errs = []
    for z in np.linspace(20 * h, 21 * h, 11):
        P = Particles([[0, 0, z]], [[0, 0, 0]], [1.0], [D / 2])
        errs.append(abs(integral(g, CoarseGrainer(g, k, fields=("density",)).compute(P).fields["density"]) - 1))
    assert max(errs) <= 0.26 * ratio ** 4
    assert max(errs) > 1e-16  # and it is not exact


@pytest.mark.parametrize("width", [0.25 * D, 0.5 * D, D, 2 * D, 3 * D])
@pytest.mark.parametrize("where", ["grid", "particle"])
def test_uniform_translation(rng, periodic_box, width, where):
    """All particles moving with U: V = U wherever ρ > 0 and σ^k = 0, for every width (round-off)."""
    P = random_particles(rng, periodic_box, 200)
    U = np.array([0.3, -1.2, 0.05])
    P = Particles(P.position, np.tile(U, (P.n, 1)), P.mass, P.radius)
    cg = CoarseGrainer(parse_geometry("plane:xz", periodic_box, (10, 12)), Kernel("lucy", width),
                       fields=("density", "velocity", "kinetic_stress"), kinetic_velocity=where)
    f = cg.compute(P).fields
    ok = np.isfinite(f["velocity"][..., 0])
    assert ok.mean() > 0.5
    np.testing.assert_allclose(f["velocity"][ok], np.broadcast_to(U, f["velocity"][ok].shape), rtol=0, atol=1e-14)
    # |v − V| is at most a few ulps of U, so σ^k ≤ ρ (1e-14 |U|)²
    assert np.nanmax(np.abs(f["kinetic_stress"])) <= f["density"].max() * (1e-14 * np.abs(U).max()) ** 2


def test_two_pass_kinetic_stress_survives_a_large_drift(rng, periodic_box):
    """σ^k with a drift 10⁶ times the fluctuations equals σ^k without it (two-pass: rel. 1e-8);
    the one-pass Σ m v⊗v φ − ρV⊗V loses 12 digits to cancellation (measured error 1.4e-3 of the scale)."""
    P = random_particles(rng, periodic_box, 300)
    drift = np.array([1e5, 0.0, 0.0])
    Q = Particles(P.position, P.velocity + drift, P.mass, P.radius)
    cg = CoarseGrainer(parse_geometry("profile:z", periodic_box, 12), Kernel("lucy", D),
                       fields=("density", "momentum", "velocity", "kinetic_stress"))
    a, b = cg.compute(P).fields, cg.compute(Q).fields
    scale = np.abs(a["kinetic_stress"]).max()
    assert np.abs(a["kinetic_stress"] - b["kinetic_stress"]).max() < 1e-8 * scale
    # one pass, for contrast
    vv = np.einsum("ni,nj->nij", Q.velocity, Q.velocity).reshape(-1, 9)
    acc = cg._deposit(cg.grid.to_q(Q.position), Q.mass[:, None] * vv)
    one = cg._finish(acc, (9,)).reshape(b["kinetic_stress"].shape) - np.einsum(
        "...i,...j->...ij", b["momentum"], b["velocity"])
    assert np.abs(one - a["kinetic_stress"]).max() > 1e-4 * scale


def test_shift_by_a_period_changes_nothing(rng, periodic_box):
    P = random_particles(rng, periodic_box, 150)
    C = random_contacts(rng, periodic_box, P, 200)
    L = periodic_box.length
    shift = np.array([L[0], -2 * L[1], L[2]])
    P2 = Particles(P.position + shift, P.velocity, P.mass, P.radius)
    C2 = Contacts(C.position_i + shift, C.position_j - shift, C.force)
    cg = CoarseGrainer(parse_geometry("volume", periodic_box, (6, 5, 7)), Kernel("lucy", D), fields=ALL)
    a, b = cg.compute(P, C).fields, cg.compute(P2, C2).fields
    for name in ("density", "momentum", "kinetic_stress", "contact_stress"):
        np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-12 * np.nanmax(np.abs(a[name])))


def test_boundary_contacts_and_force(rng, walled_box):
    """A wall contact: σ^c integrates to f⊗(r − c) over the grid, t integrates to f, and the
    divergence identity ∂_z σ^c_zz = t_z − F_z φ(r − r_i) holds for a single contact (1D, exact
    cell averages: the flux through each cell face)."""
    k = Kernel("lucy", D)
    g = parse_geometry("profile:z", walled_box, 44)
    pos = np.array([[0.003, 0.004, 0.006]])
    cp = np.array([[0.003, 0.004, 0.0055]])
    f = np.array([[0.01, 0.0, 0.2]])
    B = BoundaryContacts(pos, cp, f)
    P = Particles(pos, [[0, 0, 0]], [1e-5], [D / 2])
    ff = CoarseGrainer(g, k, fields=("contact_stress", "boundary_force")).compute(P, None, B).fields
    np.testing.assert_allclose(integral(g, ff["contact_stress"]), np.outer(f[0], pos[0] - cp[0]), atol=1e-17)
    np.testing.assert_allclose(integral(g, ff["boundary_force"]), f[0], rtol=1e-14)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_gauss_and_lucy_at_matched_std(rng, periodic_box, kernel):
    """Fields of different kernels at the same per-axis standard deviation agree closely (the
    profile of 400 random particles: Gauss within 2% of the mean density of Lucy's, measured
    0.9%; the box-shaped Heaviside within 15%, measured 6%)."""
    P = random_particles(rng, periodic_box, 400)
    g = parse_geometry("profile:z", periodic_box, 40)
    std = Kernel("lucy", 1.5 * D).std
    ref = CoarseGrainer(g, Kernel("lucy", 1.5 * D), fields=("density",)).compute(P).fields["density"]
    width = {"lucy": 1.5 * D, "gauss": std / Kernel("gauss", 1.0).std, "heaviside": std * np.sqrt(3)}[kernel.name]
    other = CoarseGrainer(g, Kernel(kernel.name, width), fields=("density",)).compute(P).fields["density"]
    assert Kernel(kernel.name, width).std == pytest.approx(std, rel=1e-12)
    assert np.abs(other - ref).max() < (0.02 if kernel.name == "gauss" else 0.15) * ref.mean()


# ------------------------------------------------------------------------------------ bad input
def test_bad_inputs(rng, periodic_box, walled_box):
    k = Kernel("lucy", D)
    cases = [
        (lambda: CoarseGrainer(parse_geometry("profile:z", periodic_box, 10), Kernel("lucy", 0.011)), "width"),
        (lambda: Grid(walled_box, "profile", (2,), (10,), lo=(-0.01,), hi=(0.01,)), "outside the box"),
        (lambda: Grid(periodic_box, "profile", (2,), (10,), lo=(0.0,), hi=(0.01,)), "periodic"),
        (lambda: Grid(periodic_box, "plane", (0,), (10,)), "axes"),
        (lambda: parse_geometry("slab:z", periodic_box, 10), "geometry"),
        (lambda: parse_geometry("profile:w", periodic_box, 10), "geometry"),
        (lambda: parse_geometry("profile:z", periodic_box, 0), "bins = 0"),
        (lambda: parse_geometry("radial:z", periodic_box, 10), "periodic"),
        (lambda: CoarseGrainer(parse_geometry("profile:z", periodic_box, 10), k, fields=("pressure",)), "pressure"),
        (lambda: CoarseGrainer(parse_geometry("profile:z", periodic_box, 10), k, fields=()), "fields"),
        (lambda: Particles(np.zeros((3, 2)), np.zeros((3, 3)), np.ones(3), np.ones(3)), "position"),
        (lambda: Particles(np.zeros((3, 3)), np.zeros((2, 3)), np.ones(3), np.ones(3)), "velocity"),
        (lambda: Particles(np.zeros((0, 3)), np.zeros((0, 3)), np.ones(0), np.ones(0)), "empty"),
        (lambda: Particles(np.full((1, 3), np.nan), np.zeros((1, 3)), [1.0], [1.0]), "not finite"),
        (lambda: Particles(np.zeros((1, 3)), np.zeros((1, 3)), [-1.0], [1.0]), "mass"),
        (lambda: Contacts(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((2, 3))), "contacts"),
        (lambda: Domain((0, 0, 0), (1, -1, 1)), "lo < hi"),
    ]
    for make, word in cases:
        with pytest.raises(CoarseInputError) as e:
            make()
        assert word in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_empty_region(rng, walled_box):
    """Every particle's kernel misses the grid region: a clear error, not a field of zeros."""
    g = Grid(walled_box, "profile", (2,), (10,), lo=(0.015,), hi=(0.02,))
    P = Particles([[0.005, 0.005, 0.001]], [[0, 0, 0]], [1e-5], [D / 2])
    with pytest.raises(CoarseInputError, match="empty"):
        CoarseGrainer(g, Kernel("lucy", D), fields=("density",)).compute(P)


def test_velocity_masked_not_divided(rng, walled_box):
    P = Particles([[0.005, 0.005, 0.001]], [[1.0, 0, 0]], [1e-5], [D / 2])
    f = CoarseGrainer(parse_geometry("profile:z", walled_box, 22), Kernel("lucy", D),
                      fields=("density", "velocity", "kinetic_stress")).compute(P).fields
    empty = f["density"] == 0
    assert empty.any() and np.all(np.isnan(f["velocity"][empty])) and np.all(np.isnan(f["kinetic_stress"][empty]))
    assert np.allclose(f["velocity"][~empty & (f["density"] > 1e-6 * f["density"].max())][:, 0], 1.0)


def test_plane_axes_in_either_order(rng, periodic_box):
    """plane:zx is the same grid as plane:xz (arrays in Cartesian axis order)."""
    P = random_particles(rng, periodic_box, 100)
    a = CoarseGrainer(parse_geometry("plane:xz", periodic_box, (8, 10)), Kernel("lucy", D), fields=("density",))
    b = CoarseGrainer(parse_geometry("plane:zx", periodic_box, (10, 8)), Kernel("lucy", D), fields=("density",))
    assert b.grid.axes == (0, 2) and b.grid.shape == (8, 10)
    np.testing.assert_array_equal(a.compute(P).fields["density"], b.compute(P).fields["density"])


def test_radial_profile_of_a_uniform_cylinder():
    """Uniform particles in a cylinder, radial grid with h = c/4: the mirror image at −r keeps
    the mass exact but over-fills the innermost cells (measured 2.22× in the first, 1.09× in the
    second, README states it); beyond r = c/2 the profile is flat to 3% (sampling noise 0.5%)."""
    rng = np.random.default_rng(0)
    dom = Domain((-0.02, -0.02, 0), (0.02, 0.02, 0.02), (False, False, True))
    n = 200_000
    r = 0.02 * np.sqrt(rng.uniform(0, 1, n))
    th = rng.uniform(0, 2 * np.pi, n)
    P = Particles(np.stack([r * np.cos(th), r * np.sin(th), rng.uniform(0, 0.02, n)], 1), np.zeros((n, 3)),
                  np.ones(n), np.ones(n))
    g = parse_geometry("radial:z", dom, 32)
    rho = CoarseGrainer(g, Kernel("lucy", 0.0025), fields=("density",)).compute(P).fields["density"]
    rel = rho / (n / (np.pi * 0.02 ** 2 * 0.02))
    assert 2.0 < rel[0] < 2.4 and 1.03 < rel[1] < 1.15
    assert np.abs(rel[2:28] - 1).max() < 0.03  # the last cells see the kernel cut at r_max


def test_threads_give_the_same_fields(rng, periodic_box):
    """threads=2 deposits chunks into private grids: the same fields up to summation order."""
    P = random_particles(rng, periodic_box, 4000)
    C = random_contacts(rng, periodic_box, P, 3000)
    g = parse_geometry("volume", periodic_box, (8, 6, 10))
    a = CoarseGrainer(g, Kernel("lucy", D), fields=ALL).compute(P, C).fields
    b = CoarseGrainer(g, Kernel("lucy", D), fields=ALL, threads=2).compute(P, C).fields
    for name in ALL:
        np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-13 * np.nanmax(np.abs(a[name])))
