"""Compiled deposition loops: particles and branch segments onto a grid, and gathers back.

Every loop visits only the cells within a kernel cutoff of the particle (or of the segment), one
resolved coordinate at a time: the kernels are tensor products (:mod:`coarse.kernels`), so a
particle's weight on cell (a, b, c) is w₀[a]·w₁[b]·w₂[c] with each wᵢ a short 1D array. The
loops work in *q coordinates*: Cartesian (x, y, z), or (r, θ, z_axis) for cylindrical grids; an
unresolved coordinate has one cell of weight 1. Periodic axes wrap indices; walled axes drop
cells outside the grid; the radial coordinate adds the mirror image at −r (the kernel mass
that would fall at r < 0 belongs to the particle's own neighbourhood across the axis).

The grid arrays are (n₀, n₁, n₂, K) with n = 1 on unresolved coordinates. The deposition loops
release the GIL: :class:`coarse.fields.CoarseGrainer` (``threads`` > 1) runs them on contiguous
chunks of the cell-ordered particles in threads, each into its own grid, and adds the grids (a
scatter would race if threads shared one).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from coarse.kernels import LUCY_NORM, cdf1, cdf2, phi1

CELL, NODE = 0, 1
_RESOLVED, _PERIODIC, _REFLECT = 1, 2, 4

# Five-point Gauss–Legendre on [0, 1]: exact for the polynomial pieces of Lucy and Heaviside
# (degree <= 5 <= 9), and within 1e-14 for the Gaussian's erf over the short spans it is used on.
_GL5_X = 0.5 * (np.polynomial.legendre.leggauss(5)[0] + 1.0)
_GL5_W = 0.5 * np.polynomial.legendre.leggauss(5)[1]


def gauss_legendre01(n: int):
    """Nodes and weights of n-point Gauss–Legendre quadrature on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (x + 1.0), 0.5 * w


@numba.njit(cache=True)
def _mean_piecewise(p, mode, a, b):
    """Mean of W (mode CELL) or φ (mode NODE) over [a, b], a < b, by 5-point Gauss–Legendre on
    each piece between the kernel's breakpoints −c, 0, c (exact for Lucy and Heaviside)."""
    c = p[1]
    total = 0.0
    lo = a
    for bp in (-c, 0.0, c, b):
        hi = min(bp, b)
        if hi > lo:
            for k in range(5):
                t = lo + _GL5_X[k] * (hi - lo)
                f = cdf1(p, t) if mode == CELL else phi1(p, t)
                total += _GL5_W[k] * (hi - lo) * f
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
def _point_cell_weights(p, x, lo, h, k0, m, w):
    """The hot path of axis_weights: a point, cell averages, no mirror image."""
    e = lo + k0 * h - x
    prev = cdf1(p, e)
    for k in range(m):
        e += h
        nxt = cdf1(p, e)
        w[k] = nxt - prev
        prev = nxt


@numba.njit(cache=True)
def axis_weights(p, mode, x, u, lo, h, flag, k0, m, w):
    """Fill w[0:m] with the weights of unwrapped cells k0 … k0+m−1 along one q coordinate for a
    point at x (u = 0) or the segment x → x + u (line integral). Adds the mirror image at −x on a
    reflecting coordinate. Cell weights are differences of edge values, so they telescope."""
    if not (flag & _RESOLVED):
        w[0] = 1.0
        return
    if mode == CELL and u == 0.0 and not (flag & _REFLECT):
        _point_cell_weights(p, x, lo, h, k0, m, w)
        return
    for rep in range(2 if (flag & _REFLECT) else 1):
        xs = x if rep == 0 else -x
        us = u if rep == 0 else -u
        if mode == CELL:
            # points (u = 0) call the antiderivative directly: this is the hot path
            e = lo + k0 * h - xs
            prev = cdf1(p, e) if us == 0.0 else edge_value(p, CELL, e, us)
            for k in range(m):
                e += h
                nxt = cdf1(p, e) if us == 0.0 else edge_value(p, CELL, e, us)
                if rep == 0:
                    w[k] = nxt - prev
                else:
                    w[k] += nxt - prev
                prev = nxt
        else:
            for k in range(m):
                e = lo + (k0 + k + 0.5) * h - xs
                v = h * (phi1(p, e) if us == 0.0 else edge_value(p, NODE, e, us))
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
        if 0 <= k < n:
            return k
        return k % n
    if k < 0 or k >= n:
        return -1
    return k


@numba.njit(cache=True)
def cell_order(q, lo, h, n):
    """Visiting order of points by grid cell (flat index of the cell holding each, clipped into the
    grid): a stable counting sort, the same permutation as ``np.argsort(key, kind="stable")`` in
    O(N + cells) instead of O(N log N)."""
    N = q.shape[0]
    key = np.empty(N, dtype=np.int64)
    for i in range(N):
        k = 0
        for a in range(3):
            ka = int(math.floor((q[i, a] - lo[a]) / h[a]))
            ka = min(max(ka, 0), n[a] - 1)
            k = k * n[a] + ka
        key[i] = k
    ncell = n[0] * n[1] * n[2]
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(N):
        start[key[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    order = np.empty(N, dtype=np.int64)
    for i in range(N):
        order[start[key[i]]] = i
        start[key[i]] += 1
    return order


@numba.njit(cache=True)
def _max_cells(c, span, h, flag):
    return 1 if not (flag & _RESOLVED) else int(math.ceil((2.0 * c + span) / h)) + 2


@numba.njit(cache=True)
def stencil(p, mode, x, lo, h, n, flag, wbuf, idx, w):
    """Compacted 1D stencil of a point at x: grid indices idx[0:m] and weights w[0:m] of the cells
    its kernel reaches inside the grid (zero weights and cells beyond a wall left out). The
    modulo of periodic wrapping is paid here, once per axis, not in the 3D loop."""
    k0, mm = axis_range(p[1], x, x, lo, h, flag)
    axis_weights(p, mode, x, 0.0, lo, h, flag, k0, mm, wbuf)
    m = 0
    for k in range(mm):
        ik = wrap(k0 + k, n, flag)
        if ik >= 0 and wbuf[k] != 0.0:
            idx[m] = ik
            w[m] = wbuf[k]
            m += 1
    return m


@numba.njit(cache=True)
def _buffers(c, h, flags, span):
    """Per-axis work arrays (3, M) for stencils of points (span 0) or segments (span[a] the
    longest projection on axis a, m); unresolved axes need one cell only."""
    M = 1
    for a in range(3):
        M = max(M, _max_cells(c, span[a], h[a], flags[a]))
    return np.empty((3, M)), np.empty((3, M), dtype=np.int64), np.empty((3, M))


@numba.njit(cache=True)
def _contiguous(idx, m):
    """True if idx[0:m] is a run of consecutive indices (no periodic wrap inside the stencil)."""
    return m > 0 and idx[m - 1] - idx[0] == m - 1


@numba.njit(cache=True, nogil=True)
def _scatter_point(m0, m1, m2, i0, i1, i2, w0, w1, w2, vals_i, n1, n2, flat, pz):
    """One point's tensor-product scatter: flat[cell, k] += w0[a] w1[b] w2[c] vals_i[k]."""
    K = vals_i.shape[0]
    for cc in range(m2):
        for k in range(K):
            pz[cc * K + k] = w2[cc] * vals_i[k]
    run = _contiguous(i2, m2)
    mk = m2 * K
    for a in range(m0):
        ra = i0[a] * n1
        for b in range(m1):
            wab = w0[a] * w1[b]
            row = (ra + i1[b]) * n2
            if run:
                # a slice view: its index runs from 0, so the compiled loop needs no negative-index
                # wrap-around test and vectorises (measured 0.106 -> 0.081 s CPU on the 10^5 benchmark)
                base = (row + i2[0]) * K
                seg = flat[base:base + mk]
                for t in range(mk):
                    seg[t] += wab * pz[t]
            else:
                for cc in range(m2):
                    base = (row + i2[cc]) * K
                    for k in range(K):
                        flat[base + k] += wab * pz[cc * K + k]


@numba.njit(cache=True, nogil=True, inline="always")
def _add_kinetic(flat, vflat, cell, wt, vx, vy, vz):
    """flat[cell, (xx,yy,zz,xy,xz,yz)] += wt (v − V(cell))⊗(v − V(cell)), V from vflat (cells × 3)."""
    dx = vx - vflat[3 * cell]
    dy = vy - vflat[3 * cell + 1]
    dz = vz - vflat[3 * cell + 2]
    o = 6 * cell
    flat[o] += wt * dx * dx
    flat[o + 1] += wt * dy * dy
    flat[o + 2] += wt * dz * dz
    flat[o + 3] += wt * dx * dy
    flat[o + 4] += wt * dx * dz
    flat[o + 5] += wt * dy * dz


@numba.njit(cache=True, nogil=True)
def _scatter_kinetic(m0, m1, m2, i0, i1, i2, w0, w1, w2, mi, vx, vy, vz, n1, n2, flat, vflat):
    """One particle's share of the kinetic stress with V at the grid point (see deposit_kinetic)."""
    for a in range(m0):
        ra = i0[a] * n1
        for b in range(m1):
            wab = w0[a] * w1[b] * mi
            row = (ra + i1[b]) * n2
            for cc in range(m2):
                _add_kinetic(flat, vflat, row + i2[cc], wab * w2[cc], vx, vy, vz)


@numba.njit(cache=True, nogil=True)
def deposit_points(q, vals, p, mode, lo, h, n, flags, out):
    """out[a,b,c,k] += Σ_i vals[i,k] w_i(a,b,c): cell fractions of each point's kernel.

    The innermost loop runs over the last grid axis and the K values at once: when the point's
    stencil does not wrap along that axis, that is one contiguous run of m₂·K numbers, which the
    compiler vectorises.
    """
    wbuf, idx, w = _buffers(p[1], h, flags, np.zeros(3))
    K = vals.shape[1]
    n1, n2 = n[1], n[2]
    flat = out.reshape(n[0] * n1 * n2 * K)
    pz = np.empty(wbuf.shape[1] * K)
    for i in range(q.shape[0]):
        m0 = stencil(p, mode, q[i, 0], lo[0], h[0], n[0], flags[0], wbuf[0], idx[0], w[0])
        m1 = stencil(p, mode, q[i, 1], lo[1], h[1], n[1], flags[1], wbuf[1], idx[1], w[1])
        m2 = stencil(p, mode, q[i, 2], lo[2], h[2], n[2], flags[2], wbuf[2], idx[2], w[2])
        _scatter_point(m0, m1, m2, idx[0], idx[1], idx[2], w[0], w[1], w[2], vals[i], n1, n2, flat, pz)


@numba.njit(cache=True, nogil=True)
def deposit_kinetic(q, mass, vel, vgrid, p, mode, lo, h, n, flags, out):
    """Second pass of the kinetic stress with the velocity at the grid point:
    out[cell, (xx,yy,zz,xy,xz,yz)] += m_i w_i(cell) (v_i − V(cell))⊗(v_i − V(cell))."""
    wbuf, idx, w = _buffers(p[1], h, flags, np.zeros(3))
    n1, n2 = n[1], n[2]
    flat = out.reshape(n[0] * n1 * n2 * 6)
    vflat = vgrid.reshape(n[0] * n1 * n2 * 3)
    for i in range(q.shape[0]):
        m0 = stencil(p, mode, q[i, 0], lo[0], h[0], n[0], flags[0], wbuf[0], idx[0], w[0])
        m1 = stencil(p, mode, q[i, 1], lo[1], h[1], n[1], flags[1], wbuf[1], idx[1], w[1])
        m2 = stencil(p, mode, q[i, 2], lo[2], h[2], n[2], flags[2], wbuf[2], idx[2], w[2])
        _scatter_kinetic(m0, m1, m2, idx[0], idx[1], idx[2], w[0], w[1], w[2], mass[i], vel[i, 0], vel[i, 1],
                         vel[i, 2], n1, n2, flat, vflat)


@numba.njit(cache=True)
def kernel_mass(q, p, mode, lo, h, n, flags):
    """κ_i: the fraction of each point's kernel on the grid, Π_axes Σ w (the kernel is separable)."""
    wbuf, idx, w = _buffers(p[1], h, flags, np.zeros(3))
    kappa = np.ones(q.shape[0])
    for i in range(q.shape[0]):
        for a in range(3):
            if mode == CELL and (flags[a] & _PERIODIC or not flags[a] & _RESOLVED):
                continue  # exactly 1: the kernel wraps, or the axis is integrated over
            if mode == CELL and not flags[a] & _REFLECT:
                kappa[i] *= cdf1(p, lo[a] + n[a] * h[a] - q[i, a]) - cdf1(p, lo[a] - q[i, a])
                continue
            m = stencil(p, mode, q[i, a], lo[a], h[a], n[a], flags[a], wbuf[a], idx[a], w[a])
            s = 0.0
            for k in range(m):
                s += w[a, k]
            kappa[i] *= s
    return kappa


@numba.njit(cache=True)
def gather_points(q, grid_vals, valid, p, mode, lo, h, n, flags):
    """Kernel-weighted mean of grid_vals (n0,n1,n2,K) over the valid cells each point reaches;
    NaN for a point that reaches none."""
    K = grid_vals.shape[3]
    out = np.full((q.shape[0], K), np.nan)
    wbuf, idx, w = _buffers(p[1], h, flags, np.zeros(3))
    acc = np.empty(K)
    for i in range(q.shape[0]):
        m0 = stencil(p, mode, q[i, 0], lo[0], h[0], n[0], flags[0], wbuf[0], idx[0], w[0])
        m1 = stencil(p, mode, q[i, 1], lo[1], h[1], n[1], flags[1], wbuf[1], idx[1], w[1])
        m2 = stencil(p, mode, q[i, 2], lo[2], h[2], n[2], flags[2], wbuf[2], idx[2], w[2])
        acc[:] = 0.0
        wsum = 0.0
        for a in range(m0):
            ia = idx[0, a]
            for b in range(m1):
                ib = idx[1, b]
                for cc in range(m2):
                    ic = idx[2, cc]
                    if not valid[ia, ib, ic]:
                        continue
                    wt = w[0, a] * w[1, b] * w[2, cc]
                    wsum += wt
                    for k in range(K):
                        acc[k] += wt * grid_vals[ia, ib, ic, k]
        if wsum > 0.0:
            for k in range(K):
                out[i, k] = acc[k] / wsum
    return out


@numba.njit(cache=True)
def _spans(qa, qb, flags):
    """Longest projection of the segments qa → qb on each resolved coordinate (m)."""
    span = np.zeros(3)
    for i in range(qa.shape[0]):
        for a in range(3):
            if flags[a] & _RESOLVED:
                span[a] = max(span[a], abs(qb[i, a] - qa[i, a]))
    return span


@numba.njit(cache=True, nogil=True)
def deposit_segments(qa, qb, vals, p, mode, lo, h, n, flags, nodes, weights, per_cell, out):
    """out[cell, k] += Σ_contacts vals[k] ψ̄(cell): the line integral of the kernel along each
    segment qa → qb (∫₀¹ ds), cell-averaged (CELL) or at the node (NODE).

    With one resolved coordinate the line integral is closed form (edge_value with u ≠ 0).
    With several, ψ is integrated over s with Gauss–Legendre on [0, 1], 2 + ⌈per_cell · max_a |u_a|/min(h_a, c)⌉
    nodes (at most the number of rules in ``nodes``/``weights``, which hold the rules for
    1 … n_max points one after the other); each node's weights telescope, so Σ_cells ψ̄ = 1
    exactly whatever the number of nodes.
    """
    c = p[1]
    K = vals.shape[1]
    nres = 0
    for a in range(3):
        if flags[a] & _RESOLVED:
            nres += 1
    span = _spans(qa, qb, flags)
    wbuf, idx, w = _buffers(c, h, flags, span)
    buf = np.zeros((_max_cells(c, span[0], h[0], flags[0]), _max_cells(c, span[1], h[1], flags[1]),
                    _max_cells(c, span[2], h[2], flags[2])))
    ns_max = int(round((math.sqrt(8.0 * nodes.shape[0] + 1.0) - 1.0) / 2.0))
    n1, n2 = n[1], n[2]
    flat = out.reshape(n[0] * n1 * n2 * K)
    k0 = np.zeros(3, dtype=np.int64)
    m = np.zeros(3, dtype=np.int64)
    u = np.zeros(3)
    for i in range(qa.shape[0]):
        for a in range(3):
            k0[a], m[a] = axis_range(c, qa[i, a], qb[i, a], lo[a], h[a], flags[a])
            u[a] = qb[i, a] - qa[i, a] if flags[a] & _RESOLVED else 0.0
            for k in range(m[a]):
                idx[a, k] = wrap(k0[a] + k, n[a], flags[a])
        if nres == 1:
            for a in range(3):
                axis_weights(p, mode, qa[i, a], u[a], lo[a], h[a], flags[a], k0[a], m[a], w[a])
            for a in range(m[0]):
                for b in range(m[1]):
                    for cc in range(m[2]):
                        buf[a, b, cc] = w[0, a] * w[1, b] * w[2, cc]
        else:
            reach = 0.0
            for a in range(3):
                if flags[a] & _RESOLVED:
                    reach = max(reach, abs(u[a]) / min(h[a], c))
            ns = min(ns_max, 2 + int(math.ceil(per_cell * reach)))
            off = (ns * (ns - 1)) // 2
            for a in range(m[0]):
                for b in range(m[1]):
                    for cc in range(m[2]):
                        buf[a, b, cc] = 0.0
            for t in range(ns):
                s = nodes[off + t]
                ws = weights[off + t]
                for a in range(3):
                    axis_weights(p, mode, qa[i, a] + s * u[a], 0.0, lo[a], h[a], flags[a], k0[a], m[a], w[a])
                for a in range(m[0]):
                    wa = ws * w[0, a]
                    if wa == 0.0:
                        continue
                    for b in range(m[1]):
                        wab = wa * w[1, b]
                        if wab == 0.0:
                            continue
                        for cc in range(m[2]):
                            buf[a, b, cc] += wab * w[2, cc]
        # scatter ψ̄ · vals; along the last axis the run of m₂·K numbers is contiguous unless it wraps
        vi = vals[i]
        run = m[2] > 0 and idx[2, 0] >= 0 and idx[2, m[2] - 1] - idx[2, 0] == m[2] - 1
        for a in range(m[0]):
            ia = idx[0, a]
            if ia < 0:
                continue
            for b in range(m[1]):
                ib = idx[1, b]
                if ib < 0:
                    continue
                row = (ia * n1 + ib) * n2
                if run:
                    # slice views (indices from 0: no wrap-around test in the compiled loop)
                    base = (row + idx[2, 0]) * K
                    seg = flat[base:base + m[2] * K]
                    brow = buf[a, b]
                    for cc in range(m[2]):
                        wt = brow[cc]
                        if wt == 0.0:
                            continue
                        for k in range(K):
                            seg[cc * K + k] += wt * vi[k]
                else:
                    for cc in range(m[2]):
                        ic = idx[2, cc]
                        wt = buf[a, b, cc]
                        if ic < 0 or wt == 0.0:
                            continue
                        o = (row + ic) * K
                        for k in range(K):
                            flat[o + k] += wt * vals[i, k]


# ---------------------------------------------------------------------------------------------
# The radial (spherical) Lucy kernel: φ(r) = N_d/c^d (1 + 3q)(1 − q)³, q = r/c, r the distance in
# the d resolved dimensions (N_1 = 5/4, N_2 = 5/π, N_3 = 105/(16π)), as MercuryCG's Lucy. It is not
# a product of 1D factors, so the loops below evaluate it cell by cell at the nodes (cell centres):
# point values, whose grid integrals carry a quadrature error (no exact cell averages). The support
# is a ball: about π/6 of the cube a product kernel of the same cutoff touches in 3D (π/4 in 2D).
# p for these loops = radial_params(cutoff, d) = [0, c, 0, 1, N_d/c^d, d].

def radial_params(cutoff: float, dim: int) -> np.ndarray:
    """Packed parameters of the radial Lucy kernel of cutoff c (m) in ``dim`` resolved dimensions."""
    return np.array([0.0, cutoff, 0.0, 1.0, LUCY_NORM[dim] / cutoff ** dim, float(dim)])


@numba.njit(cache=True)
def radial_lucy(p, r2):
    """φ(r) at squared distance r2 (m²), 1/m^d."""
    c = p[1]
    if r2 >= c * c:
        return 0.0
    q = math.sqrt(r2) / c
    return p[4] * (1.0 + 3.0 * q) * (1.0 - q) ** 3


@numba.njit(cache=True)
def _node_axis(c, xa, xb, lo, h, n, flag, idx, e):
    """Cells along one q coordinate whose nodes lie within c of [min(xa,xb), max(xa,xb)] inside the
    grid: indices idx[0:m] and unwrapped node coordinates e[0:m]; one cell on an unresolved axis."""
    if not (flag & _RESOLVED):
        idx[0] = 0
        e[0] = 0.0
        return 1
    k0 = int(math.floor((min(xa, xb) - c - lo) / h - 0.5))
    k1 = int(math.ceil((max(xa, xb) + c - lo) / h - 0.5))
    m = 0
    for k in range(k0, k1 + 1):
        ik = wrap(k, n, flag)
        if ik >= 0:
            idx[m] = ik
            e[m] = lo + (k + 0.5) * h
            m += 1
    return m


@numba.njit(cache=True)
def _resolved_volume(h, flags):
    v = 1.0
    for a in range(3):
        if flags[a] & _RESOLVED:
            v *= h[a]
    return v


@numba.njit(cache=True)
def _radial_weights(p, x, flags, m, e, d2, vol, scale, buf, add):
    """buf[a,b,c] (+)= scale · vol · φ(|node − x|) over the stencil m, e of :func:`_node_axis`
    (rows of the stencil outside the ball are skipped, not evaluated)."""
    for a in range(3):
        for k in range(m[a]):
            d = e[a, k] - x[a] if flags[a] & _RESOLVED else 0.0
            d2[a, k] = d * d
    if not add:
        buf[:m[0], :m[1], :m[2]] = 0.0
    s = scale * vol
    c2 = p[1] * p[1]
    for a in range(m[0]):
        for b in range(m[1]):
            r2ab = d2[0, a] + d2[1, b]
            if r2ab >= c2:
                continue
            for cc in range(m[2]):
                r2 = r2ab + d2[2, cc]
                if r2 < c2:
                    buf[a, b, cc] += s * radial_lucy(p, r2)


@numba.njit(cache=True, nogil=True)
def _scatter_buffer(m, idx, buf, vi, n1, n2, flat):
    """flat[cell, k] += buf[a,b,c] · vi[k] over a compacted stencil (every index inside the grid)."""
    K = vi.shape[0]
    for a in range(m[0]):
        ra = idx[0, a] * n1
        for b in range(m[1]):
            row = (ra + idx[1, b]) * n2
            for cc in range(m[2]):
                wt = buf[a, b, cc]
                if wt == 0.0:
                    continue
                o = (row + idx[2, cc]) * K
                for k in range(K):
                    flat[o + k] += wt * vi[k]


@numba.njit(cache=True)
def _radial_work(c, h, flags, span):
    """Work arrays of the radial loops: idx, e, d2 (3, M), buf (M, M, M), m (3,), x (3,)."""
    M = 1
    for a in range(3):
        M = max(M, _max_cells(c, span[a], h[a], flags[a]))
    idx = np.empty((3, M), dtype=np.int64)
    return idx, np.empty((3, M)), np.empty((3, M)), np.empty((M, M, M)), np.zeros(3, dtype=np.int64), np.empty(3)


@numba.njit(cache=True)
def _point_axes(p, q, i, lo, h, n, flags, m, idx, d2):
    """Per-axis node stencils of point i: m[a] cells, indices idx[a], squared node distances d2[a]
    (0 on an unresolved axis)."""
    for a in range(3):
        x = q[i, a]
        m[a] = _node_axis(p[1], x, x, lo[a], h[a], n[a], flags[a], idx[a], d2[a])
        for k in range(m[a]):
            d = d2[a, k] - x if flags[a] & _RESOLVED else 0.0
            d2[a, k] = d * d


@numba.njit(cache=True, nogil=True)
def _radial_points(q, vals, kappa, p, lo, h, n, flags, out):
    """The point loop of the radial kernel: out[cell, k] += vol φ vals[i, k] over the nodes inside
    the ball (rows of the stencil outside it are skipped, not evaluated); kappa[i] = Σ vol φ when
    kappa has N entries; out with no entries deposits nothing."""
    idx, d2, _, _, m, _ = _radial_work(p[1], h, flags, np.zeros(3))
    vol = _resolved_volume(h, flags)
    c2 = p[1] * p[1]
    K = vals.shape[1]
    n1, n2 = n[1], n[2]
    flat = out.reshape(out.size)
    scatter = out.size > 0
    for i in range(q.shape[0]):
        _point_axes(p, q, i, lo, h, n, flags, m, idx, d2)
        total = 0.0
        for a in range(m[0]):
            ra = idx[0, a] * n1
            for b in range(m[1]):
                r2ab = d2[0, a] + d2[1, b]
                if r2ab >= c2:
                    continue
                row = (ra + idx[1, b]) * n2
                for cc in range(m[2]):
                    r2 = r2ab + d2[2, cc]
                    if r2 >= c2:
                        continue
                    w = vol * radial_lucy(p, r2)
                    total += w
                    if scatter:
                        o = (row + idx[2, cc]) * K
                        for k in range(K):
                            flat[o + k] += w * vals[i, k]
        if kappa.size:
            kappa[i] = total


@numba.njit(cache=True, nogil=True)
def deposit_points_radial(q, vals, p, mode, lo, h, n, flags, out):
    """:func:`deposit_points` with the radial kernel (node values)."""
    _radial_points(q, vals, np.empty(0), p, lo, h, n, flags, out)


@numba.njit(cache=True, nogil=True)
def deposit_points_radial_kappa(q, vals, kappa, p, mode, lo, h, n, flags, out):
    """:func:`deposit_points_radial` that also fills κ_i (the sum of each point's node weights)."""
    _radial_points(q, vals, kappa, p, lo, h, n, flags, out)


@numba.njit(cache=True)
def kernel_mass_radial(q, p, mode, lo, h, n, flags):
    """κ_i with the radial kernel: the sum of a point's node weights on the grid."""
    kappa = np.empty(q.shape[0])
    _radial_points(q, np.empty((q.shape[0], 0)), kappa, p, lo, h, n, flags, np.empty((0, 0, 0, 0)))
    return kappa


@numba.njit(cache=True, nogil=True)
def deposit_kinetic_radial(q, mass, vel, vgrid, p, mode, lo, h, n, flags, out):
    """:func:`deposit_kinetic` with the radial kernel (node values)."""
    idx, d2, _, _, m, _ = _radial_work(p[1], h, flags, np.zeros(3))
    vol = _resolved_volume(h, flags)
    c2 = p[1] * p[1]
    n1, n2 = n[1], n[2]
    flat = out.reshape(n[0] * n1 * n2 * 6)
    vflat = vgrid.reshape(n[0] * n1 * n2 * 3)
    for i in range(q.shape[0]):
        _point_axes(p, q, i, lo, h, n, flags, m, idx, d2)
        for a in range(m[0]):
            for b in range(m[1]):
                r2ab = d2[0, a] + d2[1, b]
                if r2ab >= c2:
                    continue
                row = (idx[0, a] * n1 + idx[1, b]) * n2
                for cc in range(m[2]):
                    r2 = r2ab + d2[2, cc]
                    if r2 >= c2:
                        continue
                    _add_kinetic(flat, vflat, row + idx[2, cc], vol * radial_lucy(p, r2) * mass[i], vel[i, 0],
                                 vel[i, 1], vel[i, 2])


@numba.njit(cache=True)
def gather_points_radial(q, grid_vals, valid, p, mode, lo, h, n, flags):
    """:func:`gather_points` with the radial kernel."""
    K = grid_vals.shape[3]
    out = np.full((q.shape[0], K), np.nan)
    idx, d2, _, _, m, _ = _radial_work(p[1], h, flags, np.zeros(3))
    vol = _resolved_volume(h, flags)
    acc = np.empty(K)
    for i in range(q.shape[0]):
        _point_axes(p, q, i, lo, h, n, flags, m, idx, d2)
        acc[:] = 0.0
        wsum = 0.0
        for a in range(m[0]):
            for b in range(m[1]):
                for cc in range(m[2]):
                    ia, ib, ic = idx[0, a], idx[1, b], idx[2, cc]
                    wt = vol * radial_lucy(p, d2[0, a] + d2[1, b] + d2[2, cc])
                    if wt == 0.0 or not valid[ia, ib, ic]:
                        continue
                    wsum += wt
                    for k in range(K):
                        acc[k] += wt * grid_vals[ia, ib, ic, k]
        if wsum > 0.0:
            for k in range(K):
                out[i, k] = acc[k] / wsum
    return out


@numba.njit(cache=True, nogil=True)
def deposit_segments_radial(qa, qb, vals, p, mode, lo, h, n, flags, nodes, weights, per_cell, out):
    """:func:`deposit_segments` with the radial kernel: ψ at the nodes by Gauss–Legendre in s along
    the branch, with as many points as the product kernel's rule (2 + ⌈per_cell · reach⌉)."""
    c = p[1]
    span = _spans(qa, qb, flags)
    idx, e, d2, buf, m, x = _radial_work(c, h, flags, span)
    vol = _resolved_volume(h, flags)
    ns_max = int(round((math.sqrt(8.0 * nodes.shape[0] + 1.0) - 1.0) / 2.0))
    flat = out.reshape(n[0] * n[1] * n[2] * vals.shape[1])
    u = np.zeros(3)
    for i in range(qa.shape[0]):
        reach = 0.0
        for a in range(3):
            m[a] = _node_axis(c, qa[i, a], qb[i, a], lo[a], h[a], n[a], flags[a], idx[a], e[a])
            u[a] = qb[i, a] - qa[i, a] if flags[a] & _RESOLVED else 0.0
            if flags[a] & _RESOLVED:
                reach = max(reach, abs(u[a]) / min(h[a], c))
        ns = min(ns_max, 2 + int(math.ceil(per_cell * reach)))
        off = (ns * (ns - 1)) // 2
        for t in range(ns):
            s = nodes[off + t]
            for a in range(3):
                x[a] = qa[i, a] + s * u[a]
            _radial_weights(p, x, flags, m, e, d2, vol, weights[off + t], buf, t > 0)
        _scatter_buffer(m, idx, buf, vals[i], n[1], n[2], flat)
