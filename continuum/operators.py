"""Finite-difference operators as (sparse) affine maps on node values: u -> A u + b.

Second-order central differences with the ghost rules of ``continuum.bc``:

- 1D: first derivative (central, or first-order upwind for a given velocity sign), second derivative.
- radial (axisymmetric Laplacian (1/r) d/dr (r du/dr) of (30)) in flux form, with the regularity
  condition du/dr = 0 at r = 0 imposed as the limit 2 d^2u/dr^2 = 4 (u_1 - u_0)/h^2 (L'Hopital);
  the flux form is exact for quadratics, so the tube's steady solution (31) is reproduced to round-off.
- 2D vector: nu Lap v + lam grad div v of (27)/(41)/(49), the mixed derivatives by the four-point
  cross stencil, built as Kronecker products of the 1D ghost-eliminated matrices (so the cross
  stencil next to a wall uses the wall's ghost values exactly as the compiled stencil does).

Rows of held (Dirichlet) boundary nodes are zero: their values do not evolve. ``held_mask`` gives
them, for steady solves (identity rows) and for setting initial data.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from continuum.bc import BC, VectorBCs
from continuum.errors import ContinuumInputError
from continuum.grid import Grid1D, Grid2D, RadialGrid


# --------------------------------------------------------------------------------------------------
# 1D
# --------------------------------------------------------------------------------------------------
def ghost_extension(n: int, h: float, lo: BC, hi: BC):
    """(G, g): padded values (n + 2) = G u + g, ghosts by the rules of ``continuum.bc``."""
    if (lo.kind == "periodic") != (hi.kind == "periodic"):
        raise ContinuumInputError("periodic conditions must be given on both sides of an axis")
    rows, cols, vals = [np.arange(1, n + 1)], [np.arange(n)], [np.ones(n)]
    g = np.zeros(n + 2)

    def side(bc: BC, ghost: int, b: int, i1: int, i2: int):
        if bc.kind == "periodic":
            wrap = n - 1 if ghost == 0 else 0
            rows.append([ghost]); cols.append([wrap]); vals.append([1.0])
        elif bc.held:  # quadratic extrapolation through the held value
            rows.append([ghost] * 3); cols.append([b, i1, i2]); vals.append([3.0, -3.0, 1.0])
        else:
            rows.append([ghost] * 2); cols.append([i1, b]); vals.append([1.0, -2.0 * h * bc.beta])
            g[ghost] = 2.0 * h * bc.gamma

    side(lo, 0, 0, 1, 2)
    side(hi, n + 1, n - 1, n - 2, n - 3)
    G = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n + 2, n))
    return G, g


def _stencil(n: int, offsets_weights) -> sp.csr_matrix:
    """n x (n + 2) matrix applying the stencil {offset: weight} around padded index i + 1."""
    diags = [np.full(n, w) for _, w in offsets_weights]
    return sp.diags(diags, [1 + o for o, _ in offsets_weights], shape=(n, n + 2), format="csr")


def held_mask(n: int, lo: BC, hi: BC) -> np.ndarray:
    """Boolean mask of the held (Dirichlet) nodes of a 1D axis."""
    m = np.zeros(n, dtype=bool)
    m[0], m[-1] = lo.held, hi.held
    return m


def _zero_rows(A: sp.spmatrix, b: np.ndarray, mask: np.ndarray):
    keep = sp.diags((~mask).astype(float))
    return (keep @ A).tocsr(), np.where(mask, 0.0, b)


def first_derivative(grid: Grid1D, lo: BC, hi: BC, upwind_sign=None, zero_held: bool = True):
    """(A, b) with du/dx ~ A u + b: central, or first-order upwind if ``upwind_sign`` (array, the
    sign of the advecting velocity per node: > 0 takes the backward difference) is given."""
    n, h = grid.n, grid.h
    G, g = ghost_extension(n, h, lo, hi)
    if upwind_sign is None:
        S = _stencil(n, [(-1, -0.5 / h), (1, 0.5 / h)])
    else:
        pos = np.asarray(upwind_sign, dtype=float) > 0
        back = _stencil(n, [(-1, -1.0 / h), (0, 1.0 / h)])
        fwd = _stencil(n, [(0, -1.0 / h), (1, 1.0 / h)])
        S = (sp.diags(pos.astype(float)) @ back + sp.diags((~pos).astype(float)) @ fwd).tocsr()
    A, b = (S @ G).tocsr(), S @ g
    return _zero_rows(A, b, held_mask(n, lo, hi)) if zero_held else (A, b)


def second_derivative(grid: Grid1D, lo: BC, hi: BC, zero_held: bool = True):
    """(A, b) with d^2u/dx^2 ~ A u + b (three-point stencil, ghosts by the boundary rules)."""
    n, h = grid.n, grid.h
    G, g = ghost_extension(n, h, lo, hi)
    S = _stencil(n, [(-1, 1.0 / h**2), (0, -2.0 / h**2), (1, 1.0 / h**2)])
    A, b = (S @ G).tocsr(), S @ g
    return _zero_rows(A, b, held_mask(n, lo, hi)) if zero_held else (A, b)


# --------------------------------------------------------------------------------------------------
# radial
# --------------------------------------------------------------------------------------------------
def radial_laplacian(grid: RadialGrid, wall: BC):
    """(A, b) with (1/r) d/dr (r du/dr) ~ A u + b on 0 <= r <= R; regular at r = 0 (see module doc).

    Interior: [r_{i+1/2}(u_{i+1} - u_i) - r_{i-1/2}(u_i - u_{i-1})] / (r_i h^2). ``wall`` at r = R
    (outward normal +r): dirichlet, neumann or navier; its ghost follows ``continuum.bc``.
    """
    if wall.kind in ("periodic",):
        raise ContinuumInputError("wall: a radial axis cannot be periodic")
    n, h = grid.n, grid.h
    i = np.arange(1, n)
    r = h * i
    rp, rm = h * (i + 0.5), h * (i - 0.5)
    rows = [0, 0]
    cols = [0, 1]
    vals = [-4.0 / h**2, 4.0 / h**2]
    b = np.zeros(n)
    for ii, ri, a_p, a_m in zip(i, r, rp, rm):
        c = 1.0 / (ri * h**2)
        if ii < n - 1:
            rows += [ii] * 3; cols += [ii - 1, ii, ii + 1]; vals += [a_m * c, -(a_m + a_p) * c, a_p * c]
        elif not wall.held:  # ghost u_n = u_{n-2} + 2h(-beta u_{n-1} + gamma)
            rows += [ii] * 2; cols += [ii - 1, ii]
            vals += [(a_m + a_p) * c, -(a_m + a_p) * c - a_p * c * 2.0 * h * wall.beta]
            b[ii] = a_p * c * 2.0 * h * wall.gamma
    A = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    return A, b


# --------------------------------------------------------------------------------------------------
# 2D vector operator of (27): nu Lap v + lam grad div v
# --------------------------------------------------------------------------------------------------
def held_mask_2d(grid: Grid2D, bcs: VectorBCs) -> np.ndarray:
    """(2, nx, ny) boolean mask of held nodes per component."""
    out = np.zeros((2, grid.nx, grid.ny), dtype=bool)
    for c in range(2):
        lo, hi = bcs.axis(c, 0)
        out[c, 0, :] |= lo.held
        out[c, -1, :] |= hi.held
        lo, hi = bcs.axis(c, 1)
        out[c, :, 0] |= lo.held
        out[c, :, -1] |= hi.held
    return out


def vector_operator(grid: Grid2D, bcs: VectorBCs, nu: float, lam: float) -> sp.csr_matrix:
    """Sparse L (2N x 2N, N = nx ny, state [v1.ravel(), v2.ravel()] in C order of (nx, ny)) with
    L v = nu Lap v + lam grad div v and zero rows at held nodes. Homogeneous conditions only."""
    gx, gy = grid.gx, grid.gy
    Ix, Iy = sp.identity(grid.nx, format="csr"), sp.identity(grid.ny, format="csr")
    d1, d2 = {}, {}
    for c in range(2):
        for axis, g1 in ((0, gx), (1, gy)):
            lo, hi = bcs.axis(c, axis)
            d1[c, axis] = first_derivative(g1, lo, hi, zero_held=False)[0]
            d2[c, axis] = second_derivative(g1, lo, hi, zero_held=False)[0]

    def xx(c):
        return sp.kron(d2[c, 0], Iy)

    def yy(c):
        return sp.kron(Ix, d2[c, 1])

    def xy(c):
        return sp.kron(d1[c, 0], d1[c, 1])

    L11 = nu * (xx(0) + yy(0)) + lam * xx(0)
    L12 = lam * xy(1)
    L21 = lam * xy(0)
    L22 = nu * (xx(1) + yy(1)) + lam * yy(1)
    L = sp.bmat([[L11, L12], [L21, L22]], format="csr")
    keep = sp.diags((~held_mask_2d(grid, bcs).ravel()).astype(float))
    return (keep @ L).tocsr()
