"""The radial (spherical) Lucy kernel: normalised to round-off in 1, 2 and 3 dimensions, equal to
the Lucy factor on profiles (exact cell averages there), node values equal to a direct sum over the
particles on planes and volumes, grid integrals converging with h/c, and a smaller support than
the product kernel's."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from coarse.errors import CoarseInputError
from coarse.fields import CoarseGrainer, Contacts
from coarse.grid import Grid
from coarse.kernels import Kernel

from .conftest import D, random_contacts, random_particles

C = 2 * D  # cutoff, m
SURFACE = {1: 2.0, 2: 2 * math.pi, 3: 4 * math.pi}  # measure of the unit sphere in d dimensions


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_normalised_to_round_off(dim):
    # ∫ φ dV = S_d ∫_0^c φ(r) r^(d-1) dr: a polynomial of degree <= 6, exact with 8 Gauss-Legendre points
    x, w = np.polynomial.legendre.leggauss(8)
    r = 0.5 * C * (x + 1.0)
    total = SURFACE[dim] * 0.5 * C * np.sum(w * Kernel("lucy_radial", C).radial_value(r, dim) * r ** (dim - 1))
    assert abs(total - 1.0) < 1e-14
    assert Kernel("lucy_radial", C).radial_value(C, dim) == 0.0


def test_is_the_lucy_factor_in_one_dimension():
    k, lucy = Kernel("lucy_radial", C), Kernel("lucy", C)
    x = np.linspace(-1.2 * C, 1.2 * C, 101)
    np.testing.assert_allclose(k.radial_value(x, 1), lucy.value(x), rtol=1e-14, atol=0)


@pytest.mark.parametrize("sampling", ["cell", "node"])
def test_profile_equals_the_product_lucy_and_cell_averages_are_exact(rng, walled_box, sampling):
    p = random_particles(rng, walled_box, 300)
    grid = Grid(walled_box, "profile", (2,), (22,), sampling=sampling)
    fields = ("density", "momentum", "kinetic_stress")
    radial = CoarseGrainer(grid, Kernel("lucy_radial", C), fields=fields).compute(p)
    lucy = CoarseGrainer(grid, Kernel("lucy", C), fields=fields).compute(p)
    for f in fields:
        np.testing.assert_array_equal(radial.fields[f], lucy.fields[f])
    if sampling == "cell":
        mass = radial.fields["density"].sum() * grid.cell_volume.flat[0]
        assert mass == pytest.approx(radial.sums["mass_in_grid"], rel=1e-13)


def _direct(grid, kernel, p, dim):
    """Density, momentum and σ^k (V at the node) at the nodes by a plain sum over the particles."""
    centers = np.stack(np.meshgrid(*grid.centers, indexing="ij"), axis=-1).reshape(-1, dim)
    d = centers[:, None, :] - p.position[None, :, list(grid.axes)]
    L = grid.domain.length[list(grid.axes)]
    per = np.asarray(grid.domain.periodic)[list(grid.axes)]
    d = np.where(per, d - L * np.round(d / L), d)
    # node weight = φ(r) x (resolved cell volume) / (cell volume): φ(r) over the unresolved extent
    unresolved = np.prod([grid.domain.length[a] for a in range(3) if a not in grid.axes])
    phi = kernel.radial_value(np.linalg.norm(d, axis=-1), dim) / unresolved
    rho = phi @ p.mass
    j = phi @ (p.mass[:, None] * p.velocity)
    V = j / rho[:, None]
    dv = p.velocity[None, :, :] - V[:, None, :]
    sk = np.einsum("gn,n,gna,gnb->gab", phi, p.mass, dv, dv)
    shape = grid.shape
    return rho.reshape(shape), j.reshape(shape + (3,)), sk.reshape(shape + (3, 3))


@pytest.mark.parametrize("geometry,axes,shape", [("volume", (0, 1, 2), (8, 6, 10)), ("plane", (0, 2), (16, 20))])
def test_node_values_equal_a_direct_sum(rng, walled_box, geometry, axes, shape):
    p = random_particles(rng, walled_box, 150, margin=0.5 * D)
    grid = Grid(walled_box, geometry, axes, shape, sampling="node")
    kernel = Kernel("lucy_radial", C)
    out = CoarseGrainer(grid, kernel, fields=("density", "momentum", "kinetic_stress"), mask=0.0).compute(p).fields
    rho, j, sk = _direct(grid, kernel, p, len(axes))
    ok = rho > 1e-9 * rho.max()
    assert ok.mean() > 0.9
    np.testing.assert_allclose(out["density"], rho, rtol=1e-12, atol=1e-12 * rho.max())
    np.testing.assert_allclose(out["momentum"], j, rtol=1e-12, atol=1e-12 * np.abs(j).max())
    np.testing.assert_allclose(out["kinetic_stress"][ok], sk[ok], rtol=1e-9, atol=1e-9 * np.abs(sk).max())


def test_mass_integral_converges_with_the_grid(rng, periodic_box):
    """Node values integrate the mass with a quadrature error only, which falls as the cells shrink
    (periodic box: no kernel mass leaves the grid). Measured: ~1e-4 at h = c/2, ~1e-6 at h = c/8."""
    p = random_particles(rng, periodic_box, 400)
    errors = []
    for per_cutoff in (2, 4, 8):
        shape = tuple(int(round(L / (C / per_cutoff))) for L in periodic_box.length)
        grid = Grid(periodic_box, "volume", (0, 1, 2), shape, sampling="node")
        cg = CoarseGrainer(grid, Kernel("lucy_radial", C), fields=("density",))
        rho = cg.compute(p).fields["density"]
        errors.append(abs(rho.sum() * grid.cell_volume.flat[0] / p.mass.sum() - 1.0))
    assert errors[0] < 3e-4 and errors[1] < errors[0] / 3 and errors[2] < errors[1] / 3 and errors[2] < 1e-5, errors


def test_contact_stress_line_integral_and_love_weber(rng, periodic_box):
    p = random_particles(rng, periodic_box, 200)
    contacts = random_contacts(rng, periodic_box, p, 120)
    shape = tuple(int(round(L / (C / 4))) for L in periodic_box.length)
    grid = Grid(periodic_box, "volume", (0, 1, 2), shape, sampling="node")
    kernel = Kernel("lucy_radial", C)
    cg = CoarseGrainer(grid, kernel, fields=("contact_stress",), segment_resolution=8, max_segment_nodes=32)
    ff = cg.compute(p, contacts)
    sigma = ff.fields["contact_stress"]
    lw = ff.sums["love_weber"]
    integral = sigma.sum(axis=(0, 1, 2)) * grid.cell_volume.flat[0]
    assert np.abs(integral - lw).max() < 1e-4 * np.abs(lw).max()
    # one contact, one node: ψ against adaptive quadrature along the branch
    one = Contacts(contacts.position_i[:1], contacts.position_j[:1], contacts.force[:1])
    s1 = cg.compute(p, one).fields["contact_stress"]
    k = np.unravel_index(np.argmax(np.abs(s1[..., 0, 0])), grid.shape)
    node = np.array([grid.centers[a][k[a]] for a in range(3)])
    b = periodic_box.minimum_image(one.position_i[0] - one.position_j[0])

    def phi(s):
        d = periodic_box.minimum_image(node - (one.position_i[0] - s * b))
        return kernel.radial_value(np.linalg.norm(d), 3)

    psi = integrate.quad(phi, 0.0, 1.0, epsabs=0, epsrel=1e-12, limit=200)[0]
    want = one.force[0, 0] * b[0] * psi
    assert s1[k][0, 0] == pytest.approx(want, rel=1e-6)


def test_fewer_grid_points_than_the_product_kernel(rng, periodic_box):
    p = random_particles(rng, periodic_box, 1)
    shape = tuple(int(round(L / (C / 4))) for L in periodic_box.length)
    counts = {}
    for name in ("lucy", "lucy_radial"):
        grid = Grid(periodic_box, "volume", (0, 1, 2), shape, sampling="node")
        rho = CoarseGrainer(grid, Kernel(name, C), fields=("density",)).compute(p).fields["density"]
        counts[name] = int((rho > 0).sum())
    # a ball of radius c against a cube of side 2c: pi/6 of the points, up to the boundary cells
    assert counts["lucy_radial"] / counts["lucy"] == pytest.approx(math.pi / 6, rel=0.12), counts


def test_refused_where_it_has_no_meaning(periodic_box, closed_box):
    grid = Grid(periodic_box, "volume", (0, 1, 2), (8, 6, 10))  # cell sampling
    with pytest.raises(CoarseInputError, match="sampling cell is not available"):
        CoarseGrainer(grid, Kernel("lucy_radial", C))
    cyl = Grid(closed_box, "radial", (2,), (4,), center=(0.0, 0.0))
    with pytest.raises(CoarseInputError, match="Cartesian grids only"):
        CoarseGrainer(cyl, Kernel("lucy_radial", C))


def test_kappa_from_the_deposition_and_threads(rng, walled_box):
    """κ taken from the density pass equals the separate κ loop; two threads give the one-thread sums."""
    p = random_particles(rng, walled_box, 3000)
    grid = Grid(walled_box, "volume", (0, 1, 2), (8, 6, 11), sampling="node")
    fields = ("density", "momentum", "kinetic_stress")
    one = CoarseGrainer(grid, Kernel("lucy_radial", C), fields=fields).compute(p)
    two = CoarseGrainer(grid, Kernel("lucy_radial", C), fields=fields, threads=2).compute(p)
    kappa = CoarseGrainer(grid, Kernel("lucy_radial", C)).kernel_mass(p.position)
    assert one.sums["mass_in_grid"] == pytest.approx(float((p.mass * kappa).sum()), rel=1e-13)
    assert two.sums["mass_in_grid"] == pytest.approx(one.sums["mass_in_grid"], rel=1e-13)
    assert 0.4 < kappa.min() and kappa.max() < 1.02  # walls along z cut the kernels of the particles near them
    for f in fields:
        np.testing.assert_allclose(two.fields[f], one.fields[f], rtol=1e-12, atol=1e-12 * np.nanmax(np.abs(one.fields[f])))
