"""Shared synthetic case of the coarse-graining benchmarks (not a benchmark itself).

10⁵ particles of diameter d = 2 mm placed uniformly at random in a periodic cube at packing
fraction 0.55, velocities normal with a mean drift, and "contacts" = all pairs closer than 1.1 d
(about 3×10⁵, the coordination of a dense packing), with random forces. A 64³ grid, Lucy cutoff
2 d. The numbers do not need to be physical: the loops' cost depends only on the geometry.
"""
from __future__ import annotations

import math

import numpy as np

N_PARTICLES = 100_000
DIAMETER = 0.002
PACKING = 0.55
GRID = 64
CUTOFF_DIAMETERS = 2.0


def make_case(seed: int = 1, n: int = N_PARTICLES, contact_distance: float = 1.1):
    """The case; ``contact_distance`` (in diameters): pairs closer than this are the contacts."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    length = (n * math.pi / 6 * DIAMETER ** 3 / PACKING) ** (1 / 3)
    pos = rng.uniform(0.0, length, (n, 3))
    vel = rng.normal(0.0, 0.1, (n, 3)) + np.array([0.5, 0.0, 0.0])
    radius = np.full(n, 0.5 * DIAMETER)
    mass = 2500.0 * math.pi / 6 * DIAMETER ** 3 * np.ones(n)
    tree = cKDTree(pos, boxsize=length)
    pairs = tree.query_pairs(contact_distance * DIAMETER, output_type="ndarray")
    b = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    b -= length * np.round(b / length)
    force = rng.normal(0.0, 1e-3, (len(pairs), 3))
    return dict(length=length, position=pos, velocity=vel, radius=radius, mass=mass,
                position_i=pos[pairs[:, 0]], position_j=pos[pairs[:, 0]] - b, force=force, branch=b)


def cell_index(pos, length, n=GRID):
    """Flat index of the cell holding each point (periodic cube, n³ cells)."""
    k = np.floor(pos / length * n).astype(np.int64) % n
    return (k[:, 0] * n + k[:, 1]) * n + k[:, 2]
