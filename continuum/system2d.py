"""The 2D system of (27)/(49) on a rectangle: the compiled stencil behind the integrators' interface.

State: padded array (nc, nx+2, ny+2) (``continuum.stencil``), nc = 2 (v1, v2) or 3 (v1, v2, rho)
for the compressible form. Time-dependent coefficients are callables of t: ``frame(t)`` the
frame-velocity coefficient of (49) and ``body(t)`` -> (f1, f2), a uniform body force per unit mass.
The IMEX split puts nu Lap + lam grad div (``continuum.operators.vector_operator``, the same
discrete operator) in L and evaluates the rest with the same compiled stage at nu = lam = 0.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from continuum import stencil
from continuum.bc import VectorBCs
from continuum.grid import Grid2D
from continuum.operators import held_mask_2d, vector_operator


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

    def imex_split(self):
        L = vector_operator(self.grid, self.bcs, self.nu, self.lam)
        if self.nc == 3:
            L = sp.block_diag([L, sp.csr_matrix((self.grid.points, self.grid.points))], format="csr")
        shape = (self.nc, self.grid.nx + 2, self.grid.ny + 2)
        u, out = np.zeros(shape), np.zeros(shape)

        def explicit(t, x):
            self.unflat(x, u)
            self._stage(out, 0.0, u, 1.0, u, t, 1.0, 0.0, 0.0)
            return stencil.nodes(out).ravel() - x

        return L, explicit

    def norm(self, u):
        v = stencil.nodes(u)[:2]
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.sqrt(np.sum(v * v) * self.hx * self.hy))

    def forcing_norm(self, t):
        f1, f2 = self.body(t)
        return math.hypot(f1, f2) * math.sqrt(self.grid.width * self.grid.height)
