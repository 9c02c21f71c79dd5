"""Compiled 2D stencil of (27)/(41)/(49): the hot loop, one fused pass per Runge-Kutta stage.

State arrays are padded by one ghost node per side: ``u[c, 1:nx+1, 1:ny+1]`` are the nodes of
component c (0: v1, 1: v2, and for the compressible form 2: rho). Ghosts are filled by
``fill_ghosts`` with exactly the rules of ``continuum.bc`` (x sides first on the node rows, then y
sides on every column including the ghost columns, which is the Kronecker product of the 1D
rules that ``continuum.operators.vector_operator`` builds), and ``stage`` writes

    out = c0 * u0 + c1 * (u + dt * F(u)),

F being the right-hand side (per unit mass, units of v per unit time)

    F_v   = nu Lap v + lam grad div v - (alpha v + w_frame e_y) . grad v ... (see below) + f
    F_rho = -div(rho v)                                        (compressible only, (23))

with the advecting velocity (alpha v1, alpha v2 - w_frame): ``alpha`` is the coefficient of the
convective terms of (49) and ``w_frame`` the frame-velocity coefficient a omega cos(omega t) of
(49) (the printed +a omega cos(omega t) v_y is advection with velocity -a omega cos(omega t)).
The compressible form adds the pressure force -(1/rho) grad p = -A gamma rho^(gamma-2) grad rho of
(24). Euler (c0 = 0, c1 = 1) and the stages of SSP-RK3 are all of this form. Held (Dirichlet)
nodes are homogeneous: ``stage`` writes 0 there.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from continuum.bc import CODE_DIRICHLET, CODE_EXTRAPOLATE, CODE_PERIODIC, CODE_ROBIN, BC

SIDES = ("left", "right", "bottom", "top")


def bc_tables(bcs, n_components: int = 2):
    """(codes, betas) arrays (n_components, 4) in the order left, right, bottom, top.

    A third (density) component, if any, is extrapolated at walls (or periodic)."""
    codes = np.zeros((n_components, 4), dtype=np.int64)
    betas = np.zeros((n_components, 4))
    for s, side in enumerate(SIDES):
        pair = getattr(bcs, side)
        for c in range(2):
            b: BC = pair[c]
            codes[c, s] = b.code()
            betas[c, s] = b.beta
        if n_components == 3:
            codes[2, s] = CODE_PERIODIC if pair[0].kind == "periodic" else CODE_EXTRAPOLATE
    return codes, betas


@njit(cache=True, inline="always")
def _ghost(code, beta, h, b, i1, i2, wrap):
    if code == 2:  # CODE_PERIODIC
        return wrap
    if code == 1:  # CODE_ROBIN
        return i1 - 2.0 * h * beta * b
    return 3.0 * b - 3.0 * i1 + i2  # held or extrapolated


@njit(cache=True)
def fill_ghosts(u, codes, betas, hx, hy):
    """Fill the ghost layer of padded ``u`` (nc, nx+2, ny+2) in place."""
    nc, NX, NY = u.shape
    nx, ny = NX - 2, NY - 2
    for c in range(nc):
        for j in range(1, ny + 1):
            u[c, 0, j] = _ghost(codes[c, 0], betas[c, 0], hx, u[c, 1, j], u[c, 2, j], u[c, 3, j], u[c, nx, j])
            u[c, nx + 1, j] = _ghost(codes[c, 1], betas[c, 1], hx, u[c, nx, j], u[c, nx - 1, j],
                                     u[c, nx - 2, j], u[c, 1, j])
        for i in range(0, nx + 2):
            u[c, i, 0] = _ghost(codes[c, 2], betas[c, 2], hy, u[c, i, 1], u[c, i, 2], u[c, i, 3], u[c, i, ny])
            u[c, i, ny + 1] = _ghost(codes[c, 3], betas[c, 3], hy, u[c, i, ny], u[c, i, ny - 1],
                                     u[c, i, ny - 2], u[c, i, 1])


@njit(cache=True, inline="always", fastmath=True)
def _rates(A, B, i, j, ihx2, ihy2, ihx, ihy, ihxy, nu, lam, alpha, w_frame, f1, f2, upwind):
    """(v1, v2, F_1, F_2) at node (i, j) of the padded component arrays A = v1, B = v2."""
    a = A[i, j]
    b = B[i, j]
    a_e, a_w, a_n, a_s = A[i + 1, j], A[i - 1, j], A[i, j + 1], A[i, j - 1]
    b_e, b_w, b_n, b_s = B[i + 1, j], B[i - 1, j], B[i, j + 1], B[i, j - 1]
    axx = (a_e - 2.0 * a + a_w) * ihx2
    ayy = (a_n - 2.0 * a + a_s) * ihy2
    bxx = (b_e - 2.0 * b + b_w) * ihx2
    byy = (b_n - 2.0 * b + b_s) * ihy2
    axy = (A[i + 1, j + 1] - A[i + 1, j - 1] - A[i - 1, j + 1] + A[i - 1, j - 1]) * ihxy
    bxy = (B[i + 1, j + 1] - B[i + 1, j - 1] - B[i - 1, j + 1] + B[i - 1, j - 1]) * ihxy
    vx = alpha * a
    vy = alpha * b - w_frame
    if upwind:
        if vx > 0.0:
            ax, bx = (a - a_w) * 2.0 * ihx, (b - b_w) * 2.0 * ihx
        else:
            ax, bx = (a_e - a) * 2.0 * ihx, (b_e - b) * 2.0 * ihx
        if vy > 0.0:
            ay, by = (a - a_s) * 2.0 * ihy, (b - b_s) * 2.0 * ihy
        else:
            ay, by = (a_n - a) * 2.0 * ihy, (b_n - b) * 2.0 * ihy
    else:
        ax, bx = (a_e - a_w) * ihx, (b_e - b_w) * ihx
        ay, by = (a_n - a_s) * ihy, (b_n - b_s) * ihy
    r1 = (nu + lam) * axx + nu * ayy + lam * bxy - vx * ax - vy * ay + f1
    r2 = nu * bxx + (nu + lam) * byy + lam * axy - vx * bx - vy * by + f2
    return a, b, r1, r2


@njit(cache=True, inline="always")
def _factors(hx, hy):
    return 1.0 / (hx * hx), 1.0 / (hy * hy), 0.5 / hx, 0.5 / hy, 0.25 / (hx * hy)


@njit(cache=True, fastmath=True)
def _stage_central(out, c0, u0, c1, u, dt, hx, hy, nu, lam, alpha, w_frame, f1, f2):
    ihx2, ihy2, ihx, ihy, ihxy = _factors(hx, hy)
    A, B, O0, O1, P0, P1 = u[0], u[1], out[0], out[1], u0[0], u0[1]
    for i in range(1, u.shape[1] - 1):
        for j in range(1, u.shape[2] - 1):
            a, b, r1, r2 = _rates(A, B, i, j, ihx2, ihy2, ihx, ihy, ihxy, nu, lam, alpha, w_frame, f1, f2, False)
            O0[i, j] = c0 * P0[i, j] + c1 * (a + dt * r1)
            O1[i, j] = c0 * P1[i, j] + c1 * (b + dt * r2)


@njit(cache=True, fastmath=True)
def _stage_upwind(out, c0, u0, c1, u, dt, hx, hy, nu, lam, alpha, w_frame, f1, f2):
    ihx2, ihy2, ihx, ihy, ihxy = _factors(hx, hy)
    A, B, O0, O1, P0, P1 = u[0], u[1], out[0], out[1], u0[0], u0[1]
    for i in range(1, u.shape[1] - 1):
        for j in range(1, u.shape[2] - 1):
            a, b, r1, r2 = _rates(A, B, i, j, ihx2, ihy2, ihx, ihy, ihxy, nu, lam, alpha, w_frame, f1, f2, True)
            O0[i, j] = c0 * P0[i, j] + c1 * (a + dt * r1)
            O1[i, j] = c0 * P1[i, j] + c1 * (b + dt * r2)


@njit(cache=True, fastmath=True)
def _stage_compressible(out, c0, u0, c1, u, dt, hx, hy, nu, lam, alpha, w_frame, f1, f2, eos_a, eos_gamma, upwind):
    ihx2, ihy2, ihx, ihy, ihxy = _factors(hx, hy)
    A, B, R = u[0], u[1], u[2]
    pf_exp = eos_gamma - 2.0
    for i in range(1, u.shape[1] - 1):
        for j in range(1, u.shape[2] - 1):
            a, b, r1, r2 = _rates(A, B, i, j, ihx2, ihy2, ihx, ihy, ihxy, nu, lam, alpha, w_frame, f1, f2, upwind)
            rho = R[i, j]
            rx = (R[i + 1, j] - R[i - 1, j]) * ihx
            ry = (R[i, j + 1] - R[i, j - 1]) * ihy
            pf = eos_a * eos_gamma * rho**pf_exp
            r1 -= pf * rx
            r2 -= pf * ry
            # (23): the density is carried by the full velocity (a, b), not by alpha v
            r3 = -(a * rx + b * ry + rho * ((A[i + 1, j] - A[i - 1, j]) * ihx + (B[i, j + 1] - B[i, j - 1]) * ihy))
            out[0, i, j] = c0 * u0[0, i, j] + c1 * (a + dt * r1)
            out[1, i, j] = c0 * u0[1, i, j] + c1 * (b + dt * r2)
            out[2, i, j] = c0 * u0[2, i, j] + c1 * (rho + dt * r3)


@njit(cache=True)
def _zero_held(out, codes):
    """Held nodes (homogeneous Dirichlet: walls at rest) of v1, v2 are 0."""
    nx, ny = out.shape[1] - 2, out.shape[2] - 2
    for c in range(2):
        if codes[c, 0] == 0:
            out[c, 1, 1:ny + 1] = 0.0
        if codes[c, 1] == 0:
            out[c, nx, 1:ny + 1] = 0.0
        if codes[c, 2] == 0:
            out[c, 1:nx + 1, 1] = 0.0
        if codes[c, 3] == 0:
            out[c, 1:nx + 1, ny] = 0.0


def stage(out, c0, u0, c1, u, dt, hx, hy, nu, lam, alpha, w_frame, f1, f2, eos_a, eos_gamma, upwind, codes):
    """out = c0 u0 + c1 (u + dt F(u)) on the nodes; ``u`` must have its ghosts filled.

    Dispatches to a compiled kernel specialised for the case (incompressible central, upwind,
    compressible), so that the hot incompressible loop has no branch and vectorises."""
    if u.shape[0] == 3:
        _stage_compressible(out, c0, u0, c1, u, dt, hx, hy, nu, lam, alpha, w_frame, f1, f2, eos_a, eos_gamma,
                            upwind)
    elif upwind:
        _stage_upwind(out, c0, u0, c1, u, dt, hx, hy, nu, lam, alpha, w_frame, f1, f2)
    else:
        _stage_central(out, c0, u0, c1, u, dt, hx, hy, nu, lam, alpha, w_frame, f1, f2)
    _zero_held(out, codes)


def pad(fields: np.ndarray) -> np.ndarray:
    """(nc, nx, ny) node values -> (nc, nx+2, ny+2) padded copy (ghosts zero until filled)."""
    nc, nx, ny = fields.shape
    out = np.zeros((nc, nx + 2, ny + 2))
    out[:, 1:-1, 1:-1] = fields
    return out


def nodes(padded: np.ndarray) -> np.ndarray:
    """View of the node values of a padded array."""
    return padded[:, 1:-1, 1:-1]


assert (CODE_DIRICHLET, CODE_ROBIN, CODE_PERIODIC, CODE_EXTRAPOLATE) == (0, 1, 2, 3)
