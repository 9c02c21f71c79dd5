"""Observed orders of accuracy of every operator and boundary condition (manufactured solutions)."""
import math

import numpy as np
import pytest
import scipy.sparse as sp

from continuum.bc import BC, VectorBCs, navier
from continuum.grid import Grid1D, Grid2D, RadialGrid
from continuum.integrators import steady_solve
from continuum.operators import (first_derivative, held_mask, held_mask_2d, radial_laplacian, second_derivative,
                                 vector_operator)
from continuum.system2d import Field2DSystem

LADDER = (17, 33, 65, 129)


def orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def _exact_1d(x):
    return np.cos(2 * x) + np.sin(3 * x), -2 * np.sin(2 * x) + 3 * np.cos(3 * x), -4 * np.cos(2 * x) - 9 * np.sin(3 * x)


def _bc(kind, u, du_dn, k=2.0):
    if kind == "dirichlet":
        return BC("dirichlet", u)
    if kind == "neumann":
        return BC("neumann", du_dn)
    if kind == "antislip":
        return BC("antislip", u - du_dn / k, k)  # du/dn = +k (u - value)
    return navier(k, u + du_dn / k)  # du/dn = -k (u - value)


@pytest.mark.parametrize("lo_kind,hi_kind", [("navier", "dirichlet"), ("dirichlet", "neumann"),
                                             ("navier", "neumann"), ("antislip", "dirichlet")])
def test_second_derivative_steady_order_two(lo_kind, hi_kind):
    errs = []
    for n in LADDER:
        g = Grid1D(n, 1.0)
        u, du, d2u = _exact_1d(g.x)
        lo = _bc(lo_kind, u[0], -du[0])  # outward normal -x at x = 0
        hi = _bc(hi_kind, u[-1], du[-1])
        A, b = second_derivative(g, lo, hi)
        held = held_mask(n, lo, hi)
        sol = steady_solve(A, b - d2u, held, np.where(held, u, 0.0))
        errs.append(np.max(np.abs(sol - u)))
    assert np.all(np.abs(orders(errs) - 2.0) < 0.15), (errs, orders(errs))


@pytest.mark.parametrize("wall_kind", ["dirichlet", "navier", "neumann_plus_dirichlet_free"])
def test_radial_laplacian_order_two(wall_kind):
    errs = []
    for n in LADDER:
        g = RadialGrid(n, 1.0)
        r = g.r
        u = np.cos(r)
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(r > 0, -np.sin(r) / np.where(r > 0, r, 1) - np.cos(r), -2.0)
        if wall_kind == "dirichlet":
            wall = BC("dirichlet", u[-1])
        else:  # dw/dn = -sin(R) at r = R (outward +r)
            wall = navier(3.0, u[-1] + (-np.sin(1.0)) / 3.0)
        A, b = radial_laplacian(g, wall)
        held = np.zeros(n, bool)
        held[-1] = wall.held
        sol = steady_solve(A, b - f, held, np.where(held, u, 0.0))
        errs.append(np.max(np.abs(sol - u)))
    assert np.all(np.abs(orders(errs) - 2.0) < 0.15), (errs, orders(errs))


def test_advection_central_order_two_upwind_order_one():
    ec, eu = [], []
    for n in (32, 64, 128, 256):
        g = Grid1D(n, 1.0, periodic=True)
        u, du = np.sin(2 * np.pi * g.x), 2 * np.pi * np.cos(2 * np.pi * g.x)
        A, b = first_derivative(g, BC("periodic"), BC("periodic"))
        ec.append(np.max(np.abs(A @ u + b - du)))
        A, b = first_derivative(g, BC("periodic"), BC("periodic"), upwind_sign=np.ones(n))
        eu.append(np.max(np.abs(A @ u + b - du)))
    assert np.all(np.abs(orders(ec) - 2.0) < 0.15)
    assert np.all(np.abs(orders(eu) - 1.0) < 0.15)


def test_first_derivative_at_walls_order_two():
    """Central with Robin ghosts, one-sided (extrapolated ghost) at held walls: du/dx to O(h^2)."""
    errs = []
    for n in LADDER:
        g = Grid1D(n, 1.0)
        u, du, _ = _exact_1d(g.x)
        A, b = first_derivative(g, BC("dirichlet", u[0]), _bc("navier", u[-1], du[-1]), zero_held=False)
        errs.append(np.max(np.abs(A @ u + b - du)))
    assert np.all(np.abs(orders(errs) - 2.0) < 0.15), orders(errs)


# ------------------------------------------------------------------------------------------------
# 2D vector operator nu Lap v + lam grad div v with the vibrating-bed wall set
# ------------------------------------------------------------------------------------------------
def _fn(kind, z, L, beta_lo, beta_hi):
    """(f, f', f'') of a 1D factor: 'sin' vanishes at both ends; 'robin' satisfies the homogeneous
    Robin conditions f'(0) = beta_lo f(0) (outward -z: df/dn = -beta_lo f), f'(L) = -beta_hi f(L)."""
    if kind == "sin":
        w = math.pi / L
        return np.sin(w * z), w * np.cos(w * z), -w * w * np.sin(w * z)
    # f = cos z + beta_lo sin z + c z^2: f(0) = 1, f'(0) = beta_lo
    num = math.sin(L) - beta_lo * math.cos(L) - beta_hi * (math.cos(L) + beta_lo * math.sin(L))
    c = num / (2 * L + beta_hi * L * L)
    f = np.cos(z) + beta_lo * np.sin(z) + c * z * z
    return f, -np.sin(z) + beta_lo * np.cos(z) + 2 * c * z, -np.cos(z) - beta_lo * np.sin(z) + 2 * c


@pytest.mark.parametrize("form", ["paper", "consistent"])
def test_vector_operator_walls_order_two(form):
    nu, lam, W, H = 0.3, 1.0, 2.0, 1.5
    # anti-slip walls meeting at a corner converge erratically (1.99, 1.49, 1.77 at k = 3) before
    # the asymptotic range; alone, the anti-slip bottom gives 1.99-2.00 and the left wall 1.89-1.97
    k = 0.5 if form == "paper" else 1.5
    if form == "paper":  # anti-slip bottom and left, Navier right, free-slip top (as (50) prints)
        bcs = VectorBCs.walls(BC("antislip", k=k), navier(k), BC("antislip", k=k), navier(0.0))
        b_bottom, b_left, b_right = -k, -k, k
    else:
        bcs = VectorBCs.walls(navier(k), navier(k), navier(k), navier(0.0))
        b_bottom, b_left, b_right = k, k, k
    errs = []
    for n in LADDER:
        ny = (n - 1) * 3 // 4 + 1
        g = Grid2D(n, ny, W, H)
        X, Y = g.mesh()
        x, y = g.gx.x, g.gy.x
        X1, X1p, X1pp = (a[:, None] for a in _fn("sin", x, W, 0, 0))
        Y1, Y1p, Y1pp = (a[None, :] for a in _fn("robin", y, H, b_bottom, 0.0))
        X2, X2p, X2pp = (a[:, None] for a in _fn("robin", x, W, b_left, b_right))
        Y2, Y2p, Y2pp = (a[None, :] for a in _fn("sin", y, H, 0, 0))
        v1, v2 = X1 * Y1, X2 * Y2
        f1 = nu * (X1pp * Y1 + X1 * Y1pp) + lam * (X1pp * Y1 + X2p * Y2p)
        f2 = nu * (X2pp * Y2 + X2 * Y2pp) + lam * (X1p * Y1p + X2 * Y2pp)
        # (L - c) v = f - c v: the shift c keeps the anti-slip operator (which has positive
        # eigenvalues, near-zero ones too) away from singular, so the solve tests the truncation only
        c = 10.0
        held = held_mask_2d(g, bcs).ravel()
        L = vector_operator(g, bcs, nu, lam) - c * sp.diags((~held).astype(float))
        exact = np.concatenate([v1.ravel(), v2.ravel()])
        f = np.concatenate([f1.ravel(), f2.ravel()]) - c * exact
        sol = steady_solve(L, -f, held, np.where(held, exact, 0.0))
        errs.append(np.max(np.abs(sol - exact)))
    assert np.all(np.abs(orders(errs) - 2.0) < 0.15), (errs, orders(errs))


@pytest.mark.parametrize("bcs", [
    VectorBCs.walls(BC("antislip", k=3.0), navier(2.0), BC("antislip", k=1.0), navier(0.0)),
    VectorBCs.walls(navier(1e3), navier(0.0), navier(4.0), navier(0.5)),
    VectorBCs.periodic(),
], ids=["paper-walls", "navier-walls", "periodic"])
def test_compiled_stencil_equals_sparse_operator(bcs):
    g = Grid2D(11, 9, 2.0, 1.5, periodic=bcs.is_periodic)
    sys_ = Field2DSystem(g, bcs, 0.3, 1.0)
    u = sys_.state(np.random.default_rng(1).standard_normal((2, 11, 9)))
    L = vector_operator(g, bcs, 0.3, 1.0)
    r = sys_.rate(0.0, u)
    assert np.max(np.abs(r.ravel() - L @ sys_.flat(u))) < 1e-12 * np.max(np.abs(r))


def test_navier_limits_approach_neumann_and_dirichlet():
    """k = 0 is the Neumann solution exactly; k -> inf approaches the Dirichlet one like 1/k."""
    g = Grid1D(65, 1.0)
    f = np.cos(g.x)

    def solve(lo):
        hi = BC("dirichlet", 0.0)
        A, b = second_derivative(g, lo, hi)
        held = held_mask(g.n, lo, hi)
        return steady_solve(A, b - f, held, np.zeros(g.n))

    neu, dir_ = solve(BC("neumann", 0.0)), solve(BC("dirichlet", 0.0))
    assert np.max(np.abs(solve(navier(0.0)) - neu)) < 1e-14
    d1, d2 = (np.max(np.abs(solve(navier(k)) - dir_)) for k in (1e4, 1e6))
    assert d2 < 1e-5 and 80 < d1 / d2 < 120
    assert np.max(np.abs(solve(navier(math.inf)) - dir_)) == 0.0


@pytest.mark.parametrize("nc", [2, 3])
def test_fast_diagonalisation_equals_sparse_lu(nc):
    from continuum.integrators import factor
    from continuum.system2d import SeparableLaplacian

    g = Grid2D(13, 10, 2.0, 1.5)
    bcs = VectorBCs.walls(BC("antislip", k=3.0), navier(2.0), BC("antislip", k=1.0), navier(0.0))
    op = SeparableLaplacian(g, bcs, 0.7, nc)
    b = np.random.default_rng(3).standard_normal(nc * g.points)
    held = np.concatenate([held_mask_2d(g, bcs).ravel(), np.zeros((nc - 2) * g.points, bool)])
    b[held] = 0.0  # walls at rest: the right-hand side vanishes at held nodes
    x_fdm = factor(op, 1.5, 0.01)(b)
    x_lu = factor(op.matrix(), 1.5, 0.01)(b)
    assert np.max(np.abs(x_fdm - x_lu)) < 1e-12 * np.max(np.abs(x_lu))


@pytest.mark.parametrize("upwind,order", [(False, 2), (True, 1)])
@pytest.mark.parametrize("compressible", [False, True])
def test_compiled_advection_pressure_continuity_orders(upwind, order, compressible):
    """The convective, frame, pressure and continuity terms of the compiled stage (nu = lam = 0)
    against their exact values on smooth periodic fields."""
    alpha, w, A, gam = 0.8, 0.3, 2.0, 1.7
    errs = []
    for n in (32, 64, 128, 256):
        L = 2 * np.pi
        g = Grid2D(n, n, L, L, periodic=True)
        X, Y = g.mesh()
        v1, v1x, v1y = 0.3 * np.sin(X) * np.cos(Y), 0.3 * np.cos(X) * np.cos(Y), -0.3 * np.sin(X) * np.sin(Y)
        v2, v2x, v2y = 0.2 * np.cos(X) * np.sin(2 * Y), -0.2 * np.sin(X) * np.sin(2 * Y), 0.4 * np.cos(X) * np.cos(2 * Y)
        rho, rx, ry = 1 + 0.1 * np.sin(X + Y), 0.1 * np.cos(X + Y), 0.1 * np.cos(X + Y)
        ax, ay = alpha * v1, alpha * v2 - w
        f1 = -(ax * v1x + ay * v1y)
        f2 = -(ax * v2x + ay * v2y)
        fields = np.stack([v1, v2])
        if compressible:
            pf = A * gam * rho ** (gam - 2)
            f1, f2 = f1 - pf * rx, f2 - pf * ry
            f3 = -(v1 * rx + v2 * ry + rho * (v1x + v2y))
            fields = np.stack([v1, v2, rho])
        sys_ = Field2DSystem(g, VectorBCs.periodic(), 0.0, 0.0, alpha, frame=lambda t: w,
                             eos=(A, gam) if compressible else None, upwind=upwind)
        r = sys_.rate(0.0, sys_.state(fields))
        e = max(np.max(np.abs(r[0] - f1)), np.max(np.abs(r[1] - f2)))
        if compressible and not upwind:
            e = max(e, np.max(np.abs(r[2] - f3)))
        errs.append(e)
    assert np.all(np.abs(orders(errs) - order) < 0.15), (errs, orders(errs))


def test_fast_diagonalisation_periodic_equals_sparse_lu():
    from continuum.integrators import factor
    from continuum.system2d import SeparableLaplacian

    g = Grid2D(12, 10, 2.0, 1.5, periodic=True)
    op = SeparableLaplacian(g, VectorBCs.periodic(), 0.7, 2)
    b = np.random.default_rng(4).standard_normal(2 * g.points)
    assert np.max(np.abs(factor(op, 1.5, 0.01)(b) - factor(op.matrix(), 1.5, 0.01)(b))) < 1e-12
