"""Uniform node-centred grids: 1D, radial (axisymmetric, node at r = 0) and 2D.

Nodes sit on the boundaries (x_0 = 0, x_{n-1} = L), as the paper's scheme for (49) does
(0 <= x <= 2 with dx = 0.001 is a 2001-point axis). A periodic axis has n nodes at spacing L/n and
no duplicated end node. Lengths are in metres (or in the paper's dimensionless units for the
vibrating bed); the grid allocates nothing until ``x`` is asked for, so stability analysis can use
a grid of any size.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from continuum.errors import ContinuumInputError

MIN_POINTS = 3  # one interior node between two boundary nodes


def check_points(key: str, n, periodic: bool = False) -> int:
    """Validate a point count; return it as int."""
    lo = 4 if periodic else MIN_POINTS
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < lo:
        raise ContinuumInputError(f"{key} = {n!r}: must be an integer >= {lo} "
                                  f"({'periodic axis' if periodic else 'two boundary nodes and one interior node'})")
    return int(n)


def check_positive(key: str, value, unit: str = "m") -> float:
    """Validate a positive finite length (or other positive quantity)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ContinuumInputError(f"{key} = {value!r}: must be a positive number ({unit})") from None
    if not (v > 0 and math.isfinite(v)):
        raise ContinuumInputError(f"{key} = {value!r}: must be a positive finite number ({unit})")
    return v


@dataclass(frozen=True)
class Grid1D:
    """n nodes on [origin, origin + length]; periodic: n nodes on [origin, origin + length)."""

    n: int
    length: float
    periodic: bool = False
    origin: float = 0.0

    def __post_init__(self):
        check_points("n", self.n, self.periodic)
        check_positive("length", self.length)

    @property
    def h(self) -> float:
        """Node spacing (m)."""
        return self.length / (self.n if self.periodic else self.n - 1)

    @property
    def x(self) -> np.ndarray:
        """Node coordinates (m)."""
        return self.origin + self.h * np.arange(self.n)

    @classmethod
    def with_spacing(cls, length: float, h: float, periodic: bool = False) -> "Grid1D":
        """The grid whose spacing is h (length must be a whole number of h, to 1e-9 relative)."""
        check_positive("dx", h)
        cells = length / h
        if abs(cells - round(cells)) > 1e-9 * max(1.0, cells):
            raise ContinuumInputError(f"dx = {h!r}: length {length!r} is not a whole number of steps")
        return cls(int(round(cells)) + (0 if periodic else 1), length, periodic)


@dataclass(frozen=True)
class RadialGrid:
    """n nodes on 0 <= r <= radius (m), node 0 on the axis r = 0."""

    n: int
    radius: float

    def __post_init__(self):
        check_points("n", self.n)
        check_positive("radius", self.radius)

    @property
    def h(self) -> float:
        return self.radius / (self.n - 1)

    @property
    def r(self) -> np.ndarray:
        return self.h * np.arange(self.n)


@dataclass(frozen=True)
class Grid2D:
    """nx x ny nodes on [0, width] x [0, height] (m); arrays are indexed [i, j], i along x."""

    nx: int
    ny: int
    width: float
    height: float
    periodic: bool = False

    def __post_init__(self):
        check_points("nx", self.nx, self.periodic)
        check_points("ny", self.ny, self.periodic)
        check_positive("width", self.width)
        check_positive("height", self.height)

    @property
    def gx(self) -> Grid1D:
        return Grid1D(self.nx, self.width, self.periodic)

    @property
    def gy(self) -> Grid1D:
        return Grid1D(self.ny, self.height, self.periodic)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.nx, self.ny)

    @property
    def points(self) -> int:
        return self.nx * self.ny

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Y) node coordinates, each of shape (nx, ny)."""
        return np.meshgrid(self.gx.x, self.gy.x, indexing="ij")
