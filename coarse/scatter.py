"""Compiled deposition loops: particles and branch segments onto a grid, and gathers back.

Every loop visits only the cells within a kernel cutoff of the particle (or of the segment), one
resolved coordinate at a time: the kernels are tensor products (:mod:`coarse.kernels`), so a
particle's weight on cell (a, b, c) is w₀[a]·w₁[b]·w₂[c] with each wᵢ a short 1D array. The
loops work in *q coordinates*: Cartesian (x, y, z), or (r, θ, z_axis) for cylindrical grids; an
unresolved coordinate has one cell of weight 1. Periodic axes wrap indices; walled axes drop
cells outside the grid; the radial coordinate adds the mirror image at −r (the kernel mass
that would fall at r < 0 belongs to the particle's own neighbourhood across the axis).

The grid arrays are (n₀, n₁, n₂, K) with n = 1 on unresolved coordinates. Loops are serial: a
scatter races when parallelised over particles, and one core meets the benchmark targets.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from coarse.kernels import cdf1, cdf2, phi1

CELL, NODE = 0, 1
_RESOLVED, _PERIODIC, _REFLECT = 1, 2, 4

# Three-point Gauss–Legendre on [0, 1]: exact for the degree-5 pieces of the Lucy antiderivative.
_GL3_X = np.array([0.5 - 0.5 * math.sqrt(0.6), 0.5, 0.5 + 0.5 * math.sqrt(0.6)])
_GL3_W = np.array([5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0])


def gauss_legendre01(n: int):
    """Nodes and weights of n-point Gauss–Legendre quadrature on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (x + 1.0), 0.5 * w


@numba.njit(cache=True)
def _mean_piecewise(p, mode, a, b):
    """Mean of W (mode CELL) or φ (mode NODE) over [a, b], a < b, by 3-point Gauss–Legendre on
    each piece between the kernel's breakpoints −c, 0, c (exact for Lucy and Heaviside)."""
    c = p[1]
    total = 0.0
    lo = a
    for bp in (-c, 0.0, c, b):
        hi = min(bp, b)
        if hi > lo:
            for k in range(3):
                t = lo + _GL3_X[k] * (hi - lo)
                f = cdf1(p, t) if mode == CELL else phi1(p, t)
                total += _GL3_W[k] * (hi - lo) * f
            lo = hi
    return total / (b - a)


@numba.njit(cache=True)
def edge_value(p, mode, y, u):
    """Mean over t in [y−u, y] of W(t) (CELL) or φ(t) (NODE); at u = 0 the value at y.

    For a particle (u = 0) at x this is W(e − x) at a cell edge e; for a segment from x to x + u
    it is ∫₀¹ W(e − x − s u) ds, the line integral in closed form via W₂ (or, for short segments
    where the difference W₂(y) − W₂(y−u) cancels, by exact piecewise quadrature).
    """
    if u == 0.0:
        return cdf1(p, y) if mode == CELL else phi1(p, y)
    a, b = (y - u, y) if u > 0.0 else (y, y - u)
    if abs(u) >= 0.1 * p[1]:
        if mode == CELL:
            return (cdf2(p, b) - cdf2(p, a)) / (b - a)
        return (cdf1(p, b) - cdf1(p, a)) / (b - a)
    return _mean_piecewise(p, mode, a, b)


@numba.njit(cache=True)
def axis_weights(p, mode, x, u, lo, h, flag, k0, m, w):
    """Fill w[0:m] with the weights of unwrapped cells k0 … k0+m−1 along one q coordinate for a
    point at x (u = 0) or the segment x → x + u (line integral). Adds the mirror image at −x on a
    reflecting coordinate. Cell weights are differences of edge values, so they telescope."""
    if not (flag & _RESOLVED):
        w[0] = 1.0
        return
    for rep in range(2 if (flag & _REFLECT) else 1):
        xs = x if rep == 0 else -x
        us = u if rep == 0 else -u
        if mode == CELL:
            prev = edge_value(p, CELL, lo + k0 * h - xs, us)
            for k in range(m):
                nxt = edge_value(p, CELL, lo + (k0 + k + 1) * h - xs, us)
                if rep == 0:
                    w[k] = nxt - prev
                else:
                    w[k] += nxt - prev
                prev = nxt
        else:
            for k in range(m):
                v = h * edge_value(p, NODE, lo + (k0 + k + 0.5) * h - xs, us)
                if rep == 0:
                    w[k] = v
                else:
                    w[k] += v


@numba.njit(cache=True)
def axis_range(c, xa, xb, lo, h, flag):
    """(k0, m): unwrapped cells reached by a kernel of cutoff c over [min(xa,xb), max(xa,xb)]."""
    if not (flag & _RESOLVED):
        return 0, 1
    k0 = int(math.floor((min(xa, xb) - c - lo) / h))
    k1 = int(math.floor((max(xa, xb) + c - lo) / h))
    return k0, k1 - k0 + 1


@numba.njit(cache=True)
def wrap(k, n, flag):
    """Grid index of unwrapped cell k, or −1 if it lies outside a walled grid."""
    if not (flag & _RESOLVED):
        return 0
    if flag & _PERIODIC:
        return k % n
    if k < 0 or k >= n:
        return -1
    return k


@numba.njit(cache=True)
def _max_cells(c, span, h, flag):
    return 1 if not (flag & _RESOLVED) else int(math.ceil((2.0 * c + span) / h)) + 2


@numba.njit(cache=True)
def deposit_points(q, vals, p, mode, lo, h, n, flags, out):
    """out[a,b,c,k] += Σ_i vals[i,k] w_i(a,b,c): cell fractions of each point's kernel."""
    c = p[1]
    M0, M1, M2 = _max_cells(c, 0.0, h[0], flags[0]), _max_cells(c, 0.0, h[1], flags[1]), _max_cells(c, 0.0, h[2], flags[2])
    w0, w1, w2 = np.empty(M0), np.empty(M1), np.empty(M2)
    K = vals.shape[1]
    for i in range(q.shape[0]):
        k00, m0 = axis_range(c, q[i, 0], q[i, 0], lo[0], h[0], flags[0])
        k01, m1 = axis_range(c, q[i, 1], q[i, 1], lo[1], h[1], flags[1])
        k02, m2 = axis_range(c, q[i, 2], q[i, 2], lo[2], h[2], flags[2])
        axis_weights(p, mode, q[i, 0], 0.0, lo[0], h[0], flags[0], k00, m0, w0)
        axis_weights(p, mode, q[i, 1], 0.0, lo[1], h[1], flags[1], k01, m1, w1)
        axis_weights(p, mode, q[i, 2], 0.0, lo[2], h[2], flags[2], k02, m2, w2)
        for a in range(m0):
            ia = wrap(k00 + a, n[0], flags[0])
            if ia < 0 or w0[a] == 0.0:
                continue
            for b in range(m1):
                ib = wrap(k01 + b, n[1], flags[1])
                if ib < 0 or w1[b] == 0.0:
                    continue
                wab = w0[a] * w1[b]
                for cc in range(m2):
                    ic = wrap(k02 + cc, n[2], flags[2])
                    if ic < 0 or w2[cc] == 0.0:
                        continue
                    wt = wab * w2[cc]
                    for k in range(K):
                        out[ia, ib, ic, k] += wt * vals[i, k]


@numba.njit(cache=True)
def deposit_kinetic(q, mass, vel, vgrid, p, mode, lo, h, n, flags, out):
    """Second pass of the kinetic stress with the velocity at the grid point:
    out[cell, (xx,yy,zz,xy,xz,yz)] += m_i w_i(cell) (v_i − V(cell))⊗(v_i − V(cell))."""
    c = p[1]
    M0, M1, M2 = _max_cells(c, 0.0, h[0], flags[0]), _max_cells(c, 0.0, h[1], flags[1]), _max_cells(c, 0.0, h[2], flags[2])
    w0, w1, w2 = np.empty(M0), np.empty(M1), np.empty(M2)
    for i in range(q.shape[0]):
        k00, m0 = axis_range(c, q[i, 0], q[i, 0], lo[0], h[0], flags[0])
        k01, m1 = axis_range(c, q[i, 1], q[i, 1], lo[1], h[1], flags[1])
        k02, m2 = axis_range(c, q[i, 2], q[i, 2], lo[2], h[2], flags[2])
        axis_weights(p, mode, q[i, 0], 0.0, lo[0], h[0], flags[0], k00, m0, w0)
        axis_weights(p, mode, q[i, 1], 0.0, lo[1], h[1], flags[1], k01, m1, w1)
        axis_weights(p, mode, q[i, 2], 0.0, lo[2], h[2], flags[2], k02, m2, w2)
        mi = mass[i]
        for a in range(m0):
            ia = wrap(k00 + a, n[0], flags[0])
            if ia < 0 or w0[a] == 0.0:
                continue
            for b in range(m1):
                ib = wrap(k01 + b, n[1], flags[1])
                if ib < 0 or w1[b] == 0.0:
                    continue
                wab = w0[a] * w1[b] * mi
                for cc in range(m2):
                    ic = wrap(k02 + cc, n[2], flags[2])
                    if ic < 0 or w2[cc] == 0.0:
                        continue
                    wt = wab * w2[cc]
                    dx = vel[i, 0] - vgrid[ia, ib, ic, 0]
                    dy = vel[i, 1] - vgrid[ia, ib, ic, 1]
                    dz = vel[i, 2] - vgrid[ia, ib, ic, 2]
                    out[ia, ib, ic, 0] += wt * dx * dx
                    out[ia, ib, ic, 1] += wt * dy * dy
                    out[ia, ib, ic, 2] += wt * dz * dz
                    out[ia, ib, ic, 3] += wt * dx * dy
                    out[ia, ib, ic, 4] += wt * dx * dz
                    out[ia, ib, ic, 5] += wt * dy * dz


@numba.njit(cache=True)
def gather_points(q, grid_vals, valid, p, mode, lo, h, n, flags):
    """Kernel-weighted mean of grid_vals (n0,n1,n2,K) over the valid cells each point reaches;
    NaN for a point that reaches none. Also returns κ_i, the point's kernel mass inside the grid."""
    c = p[1]
    K = grid_vals.shape[3]
    out = np.full((q.shape[0], K), np.nan)
    kappa = np.zeros(q.shape[0])
    M0, M1, M2 = _max_cells(c, 0.0, h[0], flags[0]), _max_cells(c, 0.0, h[1], flags[1]), _max_cells(c, 0.0, h[2], flags[2])
    w0, w1, w2 = np.empty(M0), np.empty(M1), np.empty(M2)
    acc = np.empty(K)
    for i in range(q.shape[0]):
        k00, m0 = axis_range(c, q[i, 0], q[i, 0], lo[0], h[0], flags[0])
        k01, m1 = axis_range(c, q[i, 1], q[i, 1], lo[1], h[1], flags[1])
        k02, m2 = axis_range(c, q[i, 2], q[i, 2], lo[2], h[2], flags[2])
        axis_weights(p, mode, q[i, 0], 0.0, lo[0], h[0], flags[0], k00, m0, w0)
        axis_weights(p, mode, q[i, 1], 0.0, lo[1], h[1], flags[1], k01, m1, w1)
        axis_weights(p, mode, q[i, 2], 0.0, lo[2], h[2], flags[2], k02, m2, w2)
        acc[:] = 0.0
        wsum = 0.0
        ksum = 0.0
        for a in range(m0):
            ia = wrap(k00 + a, n[0], flags[0])
            if ia < 0:
                continue
            for b in range(m1):
                ib = wrap(k01 + b, n[1], flags[1])
                if ib < 0:
                    continue
                for cc in range(m2):
                    ic = wrap(k02 + cc, n[2], flags[2])
                    if ic < 0:
                        continue
                    wt = w0[a] * w1[b] * w2[cc]
                    ksum += wt
                    if wt == 0.0 or not valid[ia, ib, ic]:
                        continue
                    wsum += wt
                    for k in range(K):
                        acc[k] += wt * grid_vals[ia, ib, ic, k]
        kappa[i] = ksum
        if wsum > 0.0:
            for k in range(K):
                out[i, k] = acc[k] / wsum
    return out, kappa


@numba.njit(cache=True)
def deposit_segments(qa, qb, vals, p, mode, lo, h, n, flags, nodes, weights, out):
    """out[cell, k] += Σ_contacts vals[k] ψ̄(cell): the line integral of the kernel along each
    segment qa → qb (∫₀¹ ds), cell-averaged (CELL) or at the node (NODE).

    With one resolved coordinate the line integral is closed form (edge_value with u ≠ 0).
    With several, ψ is integrated over s with the Gauss–Legendre ``nodes``/``weights`` on [0, 1]
    (more nodes for longer segments, see :func:`coarse.fields.segment_quadrature`); each node's
    weights telescope, so Σ_cells ψ̄ = 1 exactly whatever the number of nodes.
    """
    c = p[1]
    K = vals.shape[1]
    nres = 0
    for a in range(3):
        if flags[a] & _RESOLVED:
            nres += 1
    span = np.zeros(3)
    for i in range(qa.shape[0]):
        for a in range(3):
            span[a] = max(span[a], abs(qb[i, a] - qa[i, a]))
    M0 = _max_cells(c, span[0], h[0], flags[0])
    M1 = _max_cells(c, span[1], h[1], flags[1])
    M2 = _max_cells(c, span[2], h[2], flags[2])
    w0, w1, w2 = np.empty(M0), np.empty(M1), np.empty(M2)
    buf = np.zeros((M0, M1, M2))
    ns_max = int(round((math.sqrt(8.0 * nodes.shape[0] + 1.0) - 1.0) / 2.0))  # rules for 1 … ns_max points
    for i in range(qa.shape[0]):
        k00, m0 = axis_range(c, qa[i, 0], qb[i, 0], lo[0], h[0], flags[0])
        k01, m1 = axis_range(c, qa[i, 1], qb[i, 1], lo[1], h[1], flags[1])
        k02, m2 = axis_range(c, qa[i, 2], qb[i, 2], lo[2], h[2], flags[2])
        u0, u1, u2 = qb[i, 0] - qa[i, 0], qb[i, 1] - qa[i, 1], qb[i, 2] - qa[i, 2]
        if nres == 1:
            axis_weights(p, mode, qa[i, 0], u0 if flags[0] & _RESOLVED else 0.0, lo[0], h[0], flags[0], k00, m0, w0)
            axis_weights(p, mode, qa[i, 1], u1 if flags[1] & _RESOLVED else 0.0, lo[1], h[1], flags[1], k01, m1, w1)
            axis_weights(p, mode, qa[i, 2], u2 if flags[2] & _RESOLVED else 0.0, lo[2], h[2], flags[2], k02, m2, w2)
            for a in range(m0):
                for b in range(m1):
                    for cc in range(m2):
                        buf[a, b, cc] = w0[a] * w1[b] * w2[cc]
        else:
            # Number of s-nodes: resolve the segment on the scale of the finest cell or cutoff.
            reach = 0.0
            if flags[0] & _RESOLVED:
                reach = max(reach, abs(u0) / min(h[0], c))
            if flags[1] & _RESOLVED:
                reach = max(reach, abs(u1) / min(h[1], c))
            if flags[2] & _RESOLVED:
                reach = max(reach, abs(u2) / min(h[2], c))
            ns = min(ns_max, 2 + int(math.ceil(2.0 * reach)))
            off = (ns * (ns - 1)) // 2  # nodes/weights rows hold the rules for 1 … ns_max points
            for a in range(m0):
                for b in range(m1):
                    for cc in range(m2):
                        buf[a, b, cc] = 0.0
            for t in range(ns):
                s = nodes[off + t]
                ws = weights[off + t]
                axis_weights(p, mode, qa[i, 0] + s * u0, 0.0, lo[0], h[0], flags[0], k00, m0, w0)
                axis_weights(p, mode, qa[i, 1] + s * u1, 0.0, lo[1], h[1], flags[1], k01, m1, w1)
                axis_weights(p, mode, qa[i, 2] + s * u2, 0.0, lo[2], h[2], flags[2], k02, m2, w2)
                for a in range(m0):
                    if w0[a] == 0.0:
                        continue
                    wa = ws * w0[a]
                    for b in range(m1):
                        wab = wa * w1[b]
                        for cc in range(m2):
                            buf[a, b, cc] += wab * w2[cc]
        for a in range(m0):
            ia = wrap(k00 + a, n[0], flags[0])
            if ia < 0:
                continue
            for b in range(m1):
                ib = wrap(k01 + b, n[1], flags[1])
                if ib < 0:
                    continue
                for cc in range(m2):
                    ic = wrap(k02 + cc, n[2], flags[2])
                    wt = buf[a, b, cc]
                    if ic < 0 or wt == 0.0:
                        continue
                    for k in range(K):
                        out[ia, ib, ic, k] += wt * vals[i, k]
