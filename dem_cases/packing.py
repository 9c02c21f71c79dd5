"""Random sphere arrangements for scene preparation, and the in-plane structure factor that tells
one from a lattice. SI units (m); periodic in x and y.

* :func:`pour` — a dense random packing (packing fraction about 0.6) of a few diameters' depth: the
  spheres start at random positions in a dilute column above a floor and are repeatedly moved down
  a small step and pushed apart until none overlaps another by more than ``OVERLAP_TOL`` of the
  smallest diameter (a quasi-static, frictionless, geometric sedimentation). The ``inclined``
  scene freezes such a packing as its rough base.
* :func:`random_gas` — spheres at uniformly random, non-overlapping positions in a slab (a loose
  random arrangement, packing fraction well below 0.38); the ``inclined`` scene lets LIGGGHTS pour
  it onto the base under gravity, so the bed is a real pour of the material.

Why these and not a lattice, random sequential addition or a LIGGGHTS pour throughout: a lattice
seeds crystals (monodisperse spheres on an ordered base or settled from a near-cubic lattice order
into layers and never flow steadily); random sequential addition saturates near a packing fraction
of 0.38, too loose for a base (the flowing grains would sink into it); the base must exist before
LIGGGHTS starts (its particles are frozen from the first step, and LIGGGHTS allows one freeze), and
this geometric pour costs about a second for the few hundred spheres of a base. It converges slowly
for deep packings (the overlap removal propagates like diffusion through what moves), which is why
the bed is poured by LIGGGHTS instead.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from dem_cases.errors import DemInputError

#: Gravity step per iteration, the step below which the pour ends, and the largest overlap left,
#: as fractions of the smallest diameter. Small steps keep the pour quasi-static.
STEP_FRACTION = 0.05
FINAL_STEP_FRACTION = 0.005
OVERLAP_TOL = 1e-3
#: Gravity moves a sphere only while its largest overlap is below GATE x the step (a sphere resting
#: on others waits, so overlaps stay of the order of the step instead of growing with the depth).
GATE = 0.5
#: Each sphere moves by RELAX x the mean of the pushes its overlaps ask for (a sum would overshoot
#: and oscillate when many contacts push one sphere the same way; 1.5 converges faster than 1).
RELAX = 1.5
#: A column has settled at the current step when its mean height sank by less than 1 % of a step
#: over SETTLE_WINDOW iterations.
SETTLE_WINDOW = 50
#: Packing fraction of a pour's initial random column.
START_FRACTION = 0.15
MAX_ITER = 40000


def _min_image(d: np.ndarray, box_xy: np.ndarray) -> np.ndarray:
    d[:, :2] -= box_xy * np.round(d[:, :2] / box_xy)
    return d


def _arrays(radii, box_xy, fixed_pos, fixed_radii):
    radii = np.asarray(radii, float)
    box_xy = np.asarray(box_xy, float)
    fixed_pos = np.zeros((0, 3)) if fixed_pos is None else np.asarray(fixed_pos, float).reshape(-1, 3)
    fixed_radii = np.zeros(0) if fixed_radii is None else np.asarray(fixed_radii, float)
    dmax = 2 * float(np.max(np.r_[radii, fixed_radii]))
    if np.any(box_xy < 2 * dmax):
        raise DemInputError(f"box {box_xy.tolist()} m: must be at least two diameters ({2 * dmax:g} m) "
                            f"wide for a random packing")
    return radii, box_xy, fixed_pos, fixed_radii


def _settle(pos, radii, box_xy, z_min: float, z_max: float, fixed_pos, fixed_radii, step: float) -> np.ndarray:
    """Move ``pos`` (N, 3, modified) until no overlap exceeds OVERLAP_TOL x the smallest diameter,
    with centres kept in [z_min + r, z_max - r]; with ``step`` > 0 (m) under a gravity that moves
    each free sphere down by ``step`` per iteration, halved each time the column has settled."""
    n = len(radii)
    r_all = np.r_[radii, fixed_radii]
    dmin, dmax = 2 * r_all.min(), 2 * r_all.max()
    mobile = np.r_[np.ones(n, bool), np.zeros(len(fixed_radii), bool)]
    skin = 0.2 * dmin
    # cKDTree periodicity is all axes or none: a z period far beyond the column makes z open
    z_lo = min(z_min, float(fixed_pos[:, 2].min()) if len(fixed_pos) else z_min) - dmax
    z_hi = max(float(pos[:, 2].max()), float(fixed_pos[:, 2].max()) if len(fixed_pos) else z_min) + dmax
    box = np.r_[box_xy, 4 * (z_hi - z_lo)]
    pairs, ref, heights, worst = None, None, [], math.inf
    for _ in range(MAX_ITER):
        allpos = np.vstack([pos, fixed_pos])
        if ref is None or np.max(np.abs(pos - ref).sum(axis=1)) > 0.5 * skin:
            ref = pos.copy()
            wrapped = allpos.copy()
            wrapped[:, :2] %= box_xy
            wrapped[:, 2] -= z_lo
            pairs = cKDTree(wrapped, boxsize=box).query_pairs(dmax + skin, output_type="ndarray")
            pairs = pairs[mobile[pairs[:, 0]] | mobile[pairs[:, 1]]]
        i, j = pairs[:, 0], pairs[:, 1]
        dvec = _min_image(allpos[i] - allpos[j], box_xy)
        dist = np.linalg.norm(dvec, axis=1)
        overlap = r_all[i] + r_all[j] - dist
        hit = overlap > 0
        i, j, dvec, dist, overlap = i[hit], j[hit], dvec[hit], dist[hit], overlap[hit]
        both = np.r_[i, j]
        own = np.zeros(len(allpos))
        np.maximum.at(own, both, np.r_[overlap, overlap])
        worst = float(own.max())
        if step == 0.0 and worst <= OVERLAP_TOL * dmin:
            return pos
        unit = dvec / np.maximum(dist, 1e-300)[:, None]
        # each overlap is removed by moving the mobile partner(s): half each, or all if the other is fixed
        share = np.r_[np.where(mobile[j], 0.5, 1.0) * mobile[i] * overlap,
                      -np.where(mobile[i], 0.5, 1.0) * mobile[j] * overlap]
        push = np.column_stack([np.bincount(both, share * np.r_[unit[:, k], unit[:, k]], len(allpos))[:n]
                                for k in range(3)])
        pos += RELAX * push / np.maximum(np.bincount(both, minlength=len(allpos))[:n], 1)[:, None]
        if step > 0.0:
            pos[own[:n] < GATE * step, 2] -= step
        np.clip(pos[:, 2], z_min + radii, z_max - radii, out=pos[:, 2])
        if step > 0.0:
            heights.append(float(pos[:, 2].mean()))
            if len(heights) > SETTLE_WINDOW and heights[-SETTLE_WINDOW - 1] - heights[-1] < 0.01 * step:
                step = 0.5 * step if step > FINAL_STEP_FRACTION * dmin else 0.0
                heights = []
    raise DemInputError(f"random packing of {n} spheres: overlaps not removed in {MAX_ITER} iterations "
                        f"(largest {worst:.3g} m); lower the packing fraction or the depth")


def pour(radii, box_xy, floor_z: float, rng: np.random.Generator, fixed_pos=None, fixed_radii=None) -> np.ndarray:
    """Positions (N, 3) in m of spheres of ``radii`` (m) poured into the periodic cell
    [0, Lx) x [0, Ly) (``box_xy``, m) onto the plane z = ``floor_z`` (m) and onto the immobile
    spheres ``fixed_pos`` / ``fixed_radii``; x and y wrapped into the cell. Meant for a few
    diameters' depth (see the module docstring)."""
    radii, box_xy, fixed_pos, fixed_radii = _arrays(radii, box_xy, fixed_pos, fixed_radii)
    if len(radii) == 0:
        return np.zeros((0, 3))
    top = max(floor_z, float(np.max(fixed_pos[:, 2] + fixed_radii)) if len(fixed_pos) else floor_z)
    height = float(np.sum(4.0 / 3.0 * math.pi * radii**3)) / (box_xy[0] * box_xy[1] * START_FRACTION)
    pos = np.column_stack([rng.random(len(radii)) * box_xy[0], rng.random(len(radii)) * box_xy[1],
                           top + radii + rng.random(len(radii)) * height])
    pos = _settle(pos, radii, box_xy, floor_z, math.inf, fixed_pos, fixed_radii, STEP_FRACTION * 2 * radii.min())
    pos[:, :2] %= box_xy
    return pos


def random_gas(radii, box_xy, z_min: float, z_max: float, rng: np.random.Generator) -> np.ndarray:
    """Positions (N, 3) in m of spheres of ``radii`` (m) at uniformly random, non-overlapping
    places in the periodic slab [0, Lx) x [0, Ly) x [z_min, z_max] (m; spheres wholly inside).
    Refuses a slab filled beyond a packing fraction of 0.35 (random placement jams near 0.38)."""
    radii, box_xy, _, _ = _arrays(radii, box_xy, None, None)
    fraction = float(np.sum(4.0 / 3.0 * math.pi * radii**3)) / (box_xy[0] * box_xy[1] * (z_max - z_min))
    if fraction > 0.35:
        raise DemInputError(f"random gas: {len(radii)} spheres fill {fraction:.3g} of the slab "
                            f"z = {z_min:g}..{z_max:g} m; at most 0.35 can be placed at random")
    pos = np.column_stack([rng.random(len(radii)) * box_xy[0], rng.random(len(radii)) * box_xy[1],
                           z_min + radii + rng.random(len(radii)) * (z_max - z_min - 2 * radii)])
    pos = _settle(pos, radii, box_xy, z_min, z_max, np.zeros((0, 3)), np.zeros(0), 0.0)
    pos[:, :2] %= box_xy
    return pos


def packing_top(pos, radii, box_xy, cell: float) -> np.ndarray:
    """Height (m) of a packing's upper envelope: max(z + r) in each cell of a grid of spacing about
    ``cell`` (m) over the periodic plane ``box_xy`` (m); shape (nx, ny)."""
    pos = np.asarray(pos, float)
    box_xy = np.asarray(box_xy, float)
    nx, ny = (max(1, int(b / cell)) for b in box_xy)
    ix = np.minimum((pos[:, 0] % box_xy[0]) / box_xy[0] * nx, nx - 1).astype(int)
    iy = np.minimum((pos[:, 1] % box_xy[1]) / box_xy[1] * ny, ny - 1).astype(int)
    top = np.full((nx, ny), -np.inf)
    np.maximum.at(top, (ix, iy), pos[:, 2] + np.asarray(radii, float))
    return top


def in_plane_structure_factor(xy, box_xy, q_lo: float, q_hi: float) -> dict:
    """S(q) = |sum_k exp(i q . r_k)|^2 / N of the points ``xy`` (N, 2 or 3; z ignored; m) in the
    periodic cell ``box_xy`` (m), over the cell's wavevectors q = 2 pi (i / Lx, j / Ly) with
    q_lo <= |q| <= q_hi (1/m). A lattice of N points has S = O(N) at its reciprocal vectors; a
    random (liquid-like) arrangement has S = O(1) at every q (an ideal gas: 1 on average).

    Returns ``max`` (the largest S), ``q_at_max`` (1/m), ``mean``, ``n_q`` (wavevectors) and ``n``.
    """
    xy = np.asarray(xy, float)[:, :2]
    box_xy = np.asarray(box_xy, float)
    imax = np.ceil(q_hi * box_xy / (2 * math.pi)).astype(int)
    ii, jj = np.meshgrid(np.arange(0, imax[0] + 1), np.arange(-imax[1], imax[1] + 1), indexing="ij")
    ii, jj = ii.ravel(), jj.ravel()
    q = np.stack([2 * math.pi * ii / box_xy[0], 2 * math.pi * jj / box_xy[1]], axis=1)
    qn = np.linalg.norm(q, axis=1)
    # S(q) = S(-q): one of each pair (i > 0, or i = 0 and j > 0)
    q = q[((ii > 0) | (jj > 0)) & (qn >= q_lo) & (qn <= q_hi)]
    if len(q) == 0:
        raise ValueError(f"no wavevector of the cell {box_xy.tolist()} m has {q_lo:g} <= |q| <= {q_hi:g} 1/m")
    phase = xy @ q.T
    s = (np.cos(phase).sum(axis=0) ** 2 + np.sin(phase).sum(axis=0) ** 2) / len(xy)
    k = int(np.argmax(s))
    return dict(max=float(s[k]), q_at_max=float(np.linalg.norm(q[k])), mean=float(s.mean()), n_q=int(len(q)),
                n=int(len(xy)))
