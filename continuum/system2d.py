"""The 2D system of (27)/(49) on a rectangle: the compiled stencil behind the integrators' interface.

State: padded array (nc, nx+2, ny+2) (``continuum.stencil``), nc = 2 (v1, v2) or 3 (v1, v2, rho)
for the compressible form. Time-dependent coefficients are callables of t: ``frame(t)`` the
frame-velocity coefficient of (49) and ``body(t)`` -> (f1, f2), a uniform body force per unit mass.
IMEX split: the implicit part is mu Lap on each velocity component, mu = max(nu, nu + lam) (the
same five-point Laplacian with the same ghost rules), solved by fast diagonalisation (the 1D
operators' eigenvectors, ``SeparableLaplacian``: O(n^3) dense products per solve instead of a
sparse LU whose factor has 5e7 entries at 256^2); the explicit part is everything else, evaluated
by the same compiled stage with nu - mu in place of nu: (nu - mu) Lap + lam grad div, advection,
frame and body forces, pressure. For SBDF2 this split is unconditionally stable for the viscous
terms: per Fourier mode the explicit remainder is r times the implicit decay with
0 <= r = (mu - nu)/mu or (mu - nu - lam)/mu < 1 (transverse, longitudinal), and
(3 + 2z) xi^2 - (4 + 4rz) xi + (1 + 2rz) = 0 has |xi| < 1 for all z = dt mu k^2 > 0 when 0 <= r < 1.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numba import njit

from continuum import stencil
from continuum.bc import VectorBCs
from continuum.grid import Grid2D
from continuum.operators import held_mask, held_mask_2d, second_derivative, vector_operator


def _zero(t):
    return 0.0


def _no_body(t):
    return (0.0, 0.0)


class Field2DSystem:
    """u_t = F(t, u) of ``continuum.stencil`` with the given coefficients and wall conditions."""

    def __init__(self, grid: Grid2D, bcs: VectorBCs, nu: float, lam: float, alpha: float = 0.0,
                 frame=None, body=None, eos: tuple[float, float] | None = None, upwind: bool = False):
        self.grid, self.bcs = grid, bcs
        self.nu, self.lam, self.alpha = float(nu), float(lam), float(alpha)
        self.frame = frame or _zero
        self.body = body or _no_body
        self.eos = eos
        self.nc = 3 if eos else 2
        self.upwind = bool(upwind)
        self.hx, self.hy = grid.gx.h, grid.gy.h
        self.codes, self.betas = stencil.bc_tables(bcs, self.nc)
        self.held = held_mask_2d(grid, bcs)
        self._scratch = None

    # -- state ---------------------------------------------------------------------------------------
    def state(self, fields: np.ndarray) -> np.ndarray:
        """Padded state from node fields (nc, nx, ny); held nodes set to their (zero) values."""
        u = stencil.pad(np.asarray(fields, dtype=float))
        stencil.nodes(u)[:2][self.held] = 0.0
        return u

    def flat(self, u):
        return stencil.nodes(u).ravel()  # a copy (non-contiguous view)

    def unflat(self, x, out):
        stencil.nodes(out)[:] = x.reshape(self.nc, self.grid.nx, self.grid.ny)

    def fill(self, u):
        stencil.fill_ghosts(u, self.codes, self.betas, self.hx, self.hy)

    # -- integrator interface --------------------------------------------------------------------------
    def _stage(self, out, c0, u0, c1, u, t, dt, nu, lam):
        self.fill(u)
        f1, f2 = self.body(t)
        a, g = self.eos if self.eos else (0.0, 2.0)
        stencil.stage(out, c0, u0, c1, u, dt, self.hx, self.hy, nu, lam, self.alpha, float(self.frame(t)),
                      float(f1), float(f2), a, g, self.upwind, self.codes)

    def stage(self, out, c0, u0, c1, u, t, dt):
        self._stage(out, c0, u0, c1, u, t, dt, self.nu, self.lam)

    def rate(self, t, u):
        """F(t, u) on the nodes (nc, nx, ny), for checks."""
        out = np.zeros_like(u)
        self._stage(out, 0.0, u, 1.0, u, t, 1.0, self.nu, self.lam)
        return stencil.nodes(out) - stencil.nodes(u)

    @property
    def implicit_coefficient(self) -> float:
        """mu = max(nu, nu + lam): the coefficient of the implicit Laplacian (see the module doc)."""
        return max(self.nu, self.nu + self.lam)

    def imex_split(self):
        mu = self.implicit_coefficient
        L = SeparableLaplacian(self.grid, self.bcs, mu, self.nc)
        shape = (self.nc, self.grid.nx + 2, self.grid.ny + 2)
        u, out = np.zeros(shape), np.zeros(shape)

        def explicit(t, x):
            self.unflat(x, u)
            self._stage(out, 0.0, u, 1.0, u, t, 1.0, self.nu - mu, self.lam)
            return stencil.nodes(out).ravel() - x

        return L, explicit

    def norm(self, u):
        v = stencil.nodes(u)[:2]
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.sqrt(np.sum(v * v) * self.hx * self.hy))

    def forcing_norm(self, t):
        f1, f2 = self.body(t)
        return math.hypot(f1, f2) * math.sqrt(self.grid.width * self.grid.height)


@njit(cache=True)
def _thomas_factor(lower, diag, upper):
    """Forward-elimination factors of the tridiagonal systems (lower, diag[i], upper), one per row i."""
    m, n = diag.shape
    cp = np.empty((m, n))
    inv = np.empty((m, n))
    for i in range(m):
        d = diag[i, 0]
        inv[i, 0] = 1.0 / d
        cp[i, 0] = upper[0] * inv[i, 0]
        for j in range(1, n):
            d = diag[i, j] - lower[j] * cp[i, j - 1]
            inv[i, j] = 1.0 / d
            cp[i, j] = upper[j] * inv[i, j]
    return cp, inv


@njit(cache=True)
def _thomas_solve(cp, inv, lower, rhs):
    """Solve the factored tridiagonal systems for each row of rhs (m, n); returns the solution."""
    m, n = rhs.shape
    out = np.empty((m, n))
    for i in range(m):
        out[i, 0] = rhs[i, 0] * inv[i, 0]
        for j in range(1, n):
            out[i, j] = (rhs[i, j] - lower[j] * out[i, j - 1]) * inv[i, j]
        for j in range(n - 2, -1, -1):
            out[i, j] -= cp[i, j] * out[i, j + 1]
    return out


class SeparableLaplacian:
    """mu Lap on each of the first two components (nc components in all; the rest, e.g. the
    density, have no implicit part), with per-component wall conditions, on the flat node vector.

    ``factor(c, dt)`` returns a solver of (c I - dt mu Lap) x = b by fast diagonalisation: on the
    free (not held) nodes, which form a tensor product, Lap = Ax (+) Ay with the 1D ghost-eliminated
    matrices of ``continuum.operators.second_derivative``; with Ax = Vx Lx Vx^-1 (real spectrum: the
    matrices are diagonally similar to symmetric ones), x = Vx [(Vx^-1 B Vy^-T) / (c - dt mu (lx_i +
    ly_j))] Vy^T, or, when the y operator is tridiagonal (walls), Vx times the solutions of the
    tridiagonal systems ((c - dt mu lx_i) I - dt mu Ay) X_i = (Vx^-1 B)_i (half the dense work). Held nodes get b / c (their rows of Lap are zero); b must vanish there, as it
    does for walls at rest (the only 2D walls), since their columns are left out of the free-node
    solve. ``matrix()`` gives the same operator as a sparse matrix (for checks).
    """

    def __init__(self, grid: Grid2D, bcs: VectorBCs, mu: float, nc: int = 2):
        self.grid, self.bcs, self.mu, self.nc = grid, bcs, float(mu), nc
        self.parts = []
        for c in range(2):
            axes = []
            for axis, g1 in ((0, grid.gx), (1, grid.gy)):
                lo, hi = bcs.axis(c, axis)
                free = ~held_mask(g1.n, lo, hi)
                A = second_derivative(g1, lo, hi, zero_held=False)[0].toarray()[np.ix_(free, free)]
                lam_, V = np.linalg.eig(A)
                if np.max(np.abs(lam_.imag)) > 1e-8 * max(1.0, np.max(np.abs(lam_.real))):
                    raise RuntimeError("1D operator with complex spectrum: fast diagonalisation does not apply")
                V = V.real
                axes.append((free, lam_.real, V, np.linalg.inv(V)))
            self.parts.append(axes)
        # the y operators (free nodes) when tridiagonal (not periodic), for the Thomas solves
        self.ay = []
        for c in range(2):
            lo, hi = bcs.axis(c, 1)
            if lo.kind == "periodic":
                self.ay.append(None)
                continue
            free = ~held_mask(grid.ny, lo, hi)
            self.ay.append(second_derivative(grid.gy, lo, hi, zero_held=False)[0].toarray()[np.ix_(free, free)])
        self.shape = (nc * grid.points, nc * grid.points)

    def matrix(self):
        L = vector_operator(self.grid, self.bcs, self.mu, 0.0)
        if self.nc == 3:
            L = sp.block_diag([L, sp.csr_matrix((self.grid.points, self.grid.points))], format="csr")
        return L

    def factor(self, c: float, dt: float):
        """Solver of (c I - dt mu Lap) x = b. Non-periodic y: eigenvectors in x (two dense
        products) and, per x-mode, a tridiagonal solve in y (Thomas, compiled, factors made here);
        periodic y: eigenvectors in both directions (four products)."""
        nx, ny, N = self.grid.nx, self.grid.ny, self.grid.points
        plans = []
        for (fx, lx, Vx, Wx), (fy, ly, Vy, Wy), Ay in zip(*zip(*self.parts), self.ay):
            if Ay is None:
                plans.append(("eig", c - dt * self.mu * (lx[:, None] + ly[None, :])))
            else:
                lower = -dt * self.mu * np.concatenate([[0.0], np.diag(Ay, -1)])
                upper = -dt * self.mu * np.concatenate([np.diag(Ay, 1), [0.0]])
                diag = (c - dt * self.mu * lx)[:, None] - dt * self.mu * np.diag(Ay)[None, :]
                plans.append(("thomas", _thomas_factor(lower, diag, upper), lower))

        def solve(b):
            x = b / c
            for comp, ((fx, _, Vx, Wx), (fy, _, Vy, Wy)) in enumerate(self.parts):
                B = b[comp * N:(comp + 1) * N].reshape(nx, ny)[np.ix_(fx, fy)]
                plan = plans[comp]
                if plan[0] == "eig":
                    X = Vx @ ((Wx @ B @ Wy.T) / plan[1]) @ Vy.T
                else:
                    (cp, inv), lower = plan[1], plan[2]
                    X = Vx @ _thomas_solve(cp, inv, lower, np.ascontiguousarray(Wx @ B))
                xc = x[comp * N:(comp + 1) * N].reshape(nx, ny)
                xc[np.ix_(fx, fy)] = X
            return x

        return solve
