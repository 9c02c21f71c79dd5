"""Domains and grids: where coarse-grained fields live and how particle data meets them.

How fields meet the grid (decided first, because it shapes the compiled loops):

- ``sampling="cell"`` (default): every field value is the **average over a grid cell** of the
  kernel-smoothed field, computed exactly from the kernel's antiderivative (the kernels are tensor
  products of 1D factors, :mod:`coarse.kernels`). Σ_cells ρ V_cell = Σ_i m_i κ_i exactly, κ_i the
  fraction of particle i's kernel inside the grid (κ_i = 1 away from walls and always on periodic
  axes), and the same for momentum and, for the contact stress, the Love–Weber sum
  Σ_cells σ^c V_cell = Σ_contacts f⊗b: these identities hold to round-off.
- ``sampling="node"``: point values of the field at the cell centres (the nodes). The discrete
  integrals then hold only up to the quadrature error of sampling the kernel, which for the Lucy
  kernel decays like (h/c)⁴ (measured in ``tests/coarse``). The radial Lucy kernel
  (``lucy_radial``, no product of 1D factors) has node sampling only on planes and volumes; on a
  profile it is the Lucy factor and has both.

Geometries (:class:`Grid`): a 1D profile along any axis (averaged over the other two),
a 2D plane (averaged over the third axis), a 3D volume, a cylindrical radial profile (averaged
over θ and the cylinder axis) and an r–z grid. Resolved periodic axes are resolved over their
whole period and the kernel wraps across them; a non-periodic (walled) axis stops the grid at the
region's faces and the kernel mass beyond them is not put back (it is reported as κ, see
:mod:`coarse.checks`). Fields on unresolved axes are averaged over the domain's extent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coarse.errors import CoarseInputError

AXES = "xyz"
SAMPLINGS = ("cell", "node")
GEOMETRIES = ("profile", "plane", "volume", "radial", "rz")
#: How many axes each geometry names after its colon, and an example of each.
AXES_NEEDED = {"profile": 1, "plane": 2, "radial": 1, "rz": 1}
EXAMPLES = {"profile": "profile:z", "plane": "plane:xz", "volume": "volume", "radial": "radial:z", "rz": "rz:z"}

# Per-axis flag bits for the compiled loops.
RESOLVED, PERIODIC, REFLECT = 1, 2, 4


@dataclass(frozen=True)
class Domain:
    """The simulation box: ``lo``, ``hi`` (m, 3 each) and which axes are ``periodic``."""

    lo: tuple
    hi: tuple
    periodic: tuple = (False, False, False)

    def __post_init__(self):
        lo = tuple(float(v) for v in np.asarray(self.lo, dtype=float).ravel())
        hi = tuple(float(v) for v in np.asarray(self.hi, dtype=float).ravel())
        per = tuple(bool(v) for v in np.asarray(self.periodic).ravel())
        if len(lo) != 3 or len(hi) != 3 or len(per) != 3:
            raise CoarseInputError(f"box lo/hi/periodic = {self.lo}/{self.hi}/{self.periodic}: need 3 values each")
        for a in range(3):
            if not (math.isfinite(lo[a]) and math.isfinite(hi[a]) and hi[a] > lo[a]):
                raise CoarseInputError(f"box {AXES[a]}: lo = {lo[a]}, hi = {hi[a]}: need finite lo < hi (m)")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "periodic", per)

    @property
    def length(self) -> np.ndarray:
        """Box edge lengths, m."""
        return np.asarray(self.hi) - np.asarray(self.lo)

    def minimum_image(self, d: np.ndarray) -> np.ndarray:
        """Displacements (…,3) wrapped to the nearest image along the periodic axes, m."""
        d = np.array(d, dtype=np.float64, copy=True)
        for a in range(3):
            if self.periodic[a]:
                L = self.length[a]
                d[..., a] -= L * np.round(d[..., a] / L)
        return d


@dataclass(frozen=True)
class Grid:
    """A coarse-graining grid over a :class:`Domain`.

    Parameters
    ----------
    domain : the box.
    geometry : ``profile`` (1D along ``axes[0]``), ``plane`` (2D, ``axes`` two axes), ``volume``
        (3D), ``radial`` (cylindrical r about the axis ``axes[0]`` through ``center``) or ``rz``.
    axes : resolved Cartesian axes (0, 1, 2); for radial/rz the cylinder axis.
    shape : number of cells per resolved coordinate (r first, then z for rz).
    lo, hi : region along the resolved coordinates (m); default the box (radial: 0 to ``r_max``).
    center : radial/rz: the cylinder axis position in the two other coordinates (m).
    sampling : ``cell`` (exact cell averages, default) or ``node`` (point values at cell centres).
    """

    domain: Domain
    geometry: str
    axes: tuple
    shape: tuple
    lo: tuple | None = None
    hi: tuple | None = None
    center: tuple = (0.0, 0.0)
    sampling: str = "cell"
    _q_lo: np.ndarray = field(init=False, repr=False, compare=False)
    _q_h: np.ndarray = field(init=False, repr=False, compare=False)
    _q_n: np.ndarray = field(init=False, repr=False, compare=False)
    _q_flags: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.geometry not in GEOMETRIES:
            raise CoarseInputError(f"geometry = {self.geometry!r}: allowed {', '.join(GEOMETRIES)}")
        if self.sampling not in SAMPLINGS:
            raise CoarseInputError(f"sampling = {self.sampling!r}: allowed {', '.join(SAMPLINGS)}")
        axes = tuple(int(a) for a in self.axes)
        need = {"profile": 1, "plane": 2, "volume": 3, "radial": 1, "rz": 1}[self.geometry]
        if len(axes) != need or len(set(axes)) != need or any(a not in (0, 1, 2) for a in axes):
            raise CoarseInputError(f"axes = {self.axes}: geometry {self.geometry} needs {need} distinct axes out of x, y, z")
        if self.geometry == "volume":
            axes = (0, 1, 2)
        ndim = {"radial": 1, "rz": 2}.get(self.geometry, need)
        shape = tuple(int(n) for n in np.atleast_1d(self.shape))
        if len(shape) == 1 and ndim > 1:
            shape = shape * ndim
        if len(shape) != ndim or any(n < 1 for n in shape):
            raise CoarseInputError(f"bins = {','.join(str(int(n)) for n in np.atleast_1d(self.shape))}: geometry "
                                   f"{self.geometry} needs {ndim} cell count(s) >= 1")
        if self.geometry == "plane" and axes[0] > axes[1]:
            # arrays follow the Cartesian order of the axes (plane:zx is stored as x, z)
            axes, shape = axes[::-1], shape[::-1]
            if self.lo is not None:
                object.__setattr__(self, "lo", tuple(self.lo)[::-1])
            if self.hi is not None:
                object.__setattr__(self, "hi", tuple(self.hi)[::-1])
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "shape", shape)
        dom = self.domain
        q_lo, q_hi, q_n, flags = np.zeros(3), np.ones(3), np.ones(3, dtype=np.int64), np.zeros(3, dtype=np.int64)
        if self.geometry in ("radial", "rz"):
            ax = axes[0]
            others = [a for a in range(3) if a != ax]
            center = tuple(float(v) for v in self.center)
            if len(center) != 2:
                raise CoarseInputError(f"center = {self.center}: need 2 coordinates (m) of the cylinder axis")
            object.__setattr__(self, "center", center)
            for k, a in enumerate(others):
                if dom.periodic[a]:
                    raise CoarseInputError(f"geometry {self.geometry}: axis {AXES[a]} is periodic; a cylinder needs walled x/y")
                if not dom.lo[a] <= center[k] <= dom.hi[a]:
                    raise CoarseInputError(f"center {AXES[a]} = {center[k]}: outside the box [{dom.lo[a]}, {dom.hi[a]}] m")
            default_rmax = min(min(center[k] - dom.lo[a], dom.hi[a] - center[k]) for k, a in enumerate(others))
            lo = tuple(self.lo) if self.lo is not None else ((0.0,) if ndim == 1 else (0.0, dom.lo[ax]))
            hi = tuple(self.hi) if self.hi is not None else ((default_rmax,) if ndim == 1 else (default_rmax, dom.hi[ax]))
            if len(lo) != ndim or len(hi) != ndim:
                raise CoarseInputError(f"region lo/hi = {lo}/{hi}: need {ndim} values (r{', z' if ndim == 2 else ''})")
            if lo[0] != 0.0 or not hi[0] > 0:
                raise CoarseInputError(f"region r = [{lo[0]}, {hi[0]}]: radial grids start at r = 0 and need r_max > 0 (m)")
            # q coordinates: (r, theta, z); theta is never resolved.
            q_lo[0], q_hi[0], q_n[0], flags[0] = 0.0, hi[0], shape[0], RESOLVED | REFLECT
            q_lo[1], q_hi[1] = -math.pi, math.pi
            q_lo[2], q_hi[2] = dom.lo[ax], dom.hi[ax]
            flags[2] = PERIODIC if dom.periodic[ax] else 0
            if ndim == 2:
                self._check_range(ax, lo[1], hi[1])
                q_lo[2], q_hi[2], q_n[2] = lo[1], hi[1], shape[1]
                flags[2] |= RESOLVED
        else:
            lo = tuple(self.lo) if self.lo is not None else tuple(dom.lo[a] for a in axes)
            hi = tuple(self.hi) if self.hi is not None else tuple(dom.hi[a] for a in axes)
            if len(lo) != ndim or len(hi) != ndim:
                raise CoarseInputError(f"region lo/hi = {lo}/{hi}: need {ndim} values, one per resolved axis")
            for a in range(3):
                q_lo[a], q_hi[a] = dom.lo[a], dom.hi[a]
                flags[a] = PERIODIC if dom.periodic[a] else 0
            for k, a in enumerate(axes):
                self._check_range(a, lo[k], hi[k])
                q_lo[a], q_hi[a], q_n[a] = lo[k], hi[k], shape[k]
                flags[a] |= RESOLVED
        object.__setattr__(self, "lo", tuple(float(v) for v in lo))
        object.__setattr__(self, "hi", tuple(float(v) for v in hi))
        object.__setattr__(self, "_q_lo", q_lo)
        object.__setattr__(self, "_q_h", (q_hi - q_lo) / q_n)
        object.__setattr__(self, "_q_n", q_n)
        object.__setattr__(self, "_q_flags", flags)

    def _check_range(self, a, lo, hi):
        dom = self.domain
        tol = 1e-9 * (dom.hi[a] - dom.lo[a])
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise CoarseInputError(f"region {AXES[a]} = [{lo}, {hi}]: need finite lo < hi (m)")
        if lo < dom.lo[a] - tol or hi > dom.hi[a] + tol:
            raise CoarseInputError(f"region {AXES[a]} = [{lo}, {hi}] m: outside the box [{dom.lo[a]}, {dom.hi[a]}] m")
        if dom.periodic[a] and (abs(lo - dom.lo[a]) > tol or abs(hi - dom.hi[a]) > tol):
            raise CoarseInputError(f"region {AXES[a]} = [{lo}, {hi}] m: {AXES[a]} is periodic; resolve its whole period "
                                   f"[{dom.lo[a]}, {dom.hi[a]}]")

    # -- what the compiled loops see -----------------------------------------------------------
    @property
    def cylindrical(self) -> bool:
        return self.geometry in ("radial", "rz")

    @property
    def loop_geometry(self):
        """(lo, h, n, flags) per q coordinate for the compiled loops (m, m, cells, bit flags)."""
        return self._q_lo, self._q_h, self._q_n, self._q_flags

    def to_q(self, positions: np.ndarray) -> np.ndarray:
        """Particle positions (N,3, m) as loop coordinates: Cartesian, or (r, θ, z_axis) for cylinders."""
        positions = np.asarray(positions, dtype=np.float64)
        if not self.cylindrical:
            return np.ascontiguousarray(positions)
        ax = self.axes[0]
        a1, a2 = [a for a in range(3) if a != ax]
        dx = positions[:, a1] - self.center[0]
        dy = positions[:, a2] - self.center[1]
        return np.ascontiguousarray(np.stack([np.hypot(dx, dy), np.arctan2(dy, dx), positions[:, ax]], axis=1))

    def basis(self, positions: np.ndarray) -> np.ndarray | None:
        """Rows e_r, e_θ, e_z (N,3,3) at the given points for cylinders; None for Cartesian grids."""
        if not self.cylindrical:
            return None
        ax = self.axes[0]
        a1, a2 = [a for a in range(3) if a != ax]
        positions = np.asarray(positions, dtype=np.float64)
        theta = np.arctan2(positions[:, a2] - self.center[1], positions[:, a1] - self.center[0])
        e = np.zeros((len(positions), 3, 3))
        e[:, 0, a1], e[:, 0, a2] = np.cos(theta), np.sin(theta)
        e[:, 1, a1], e[:, 1, a2] = -np.sin(theta), np.cos(theta)
        e[:, 2, ax] = 1.0
        return e

    # -- coordinates and volumes ---------------------------------------------------------------
    @property
    def edges(self) -> list[np.ndarray]:
        """Cell edges along each resolved coordinate, m."""
        return [np.linspace(lo, hi, n + 1) for lo, hi, n in zip(self.lo, self.hi, self.shape)]

    @property
    def centers(self) -> list[np.ndarray]:
        """Cell centres (the nodes) along each resolved coordinate, m."""
        return [0.5 * (e[1:] + e[:-1]) for e in self.edges]

    @property
    def spacing(self) -> tuple:
        """Cell widths per resolved coordinate, m."""
        return tuple((hi - lo) / n for lo, hi, n in zip(self.lo, self.hi, self.shape))

    @property
    def coordinate_names(self) -> tuple:
        if self.geometry == "radial":
            return ("r",)
        if self.geometry == "rz":
            return ("r", AXES[self.axes[0]])
        return tuple(AXES[a] for a in self.axes)

    @property
    def component_names(self) -> tuple:
        """Names of the vector components of the fields: x, y, z, or r, theta, <axis> on cylinders."""
        if self.cylindrical:
            return ("r", "theta", AXES[self.axes[0]])
        return ("x", "y", "z")

    @property
    def cell_volume(self) -> np.ndarray:
        """Volume of each cell (grid shape), m³. Unresolved axes contribute the box extent."""
        dom = self.domain
        if self.cylindrical:
            ax = self.axes[0]
            r = self.edges[0]
            shell = math.pi * (r[1:] ** 2 - r[:-1] ** 2)
            if self.geometry == "radial":
                return shell * (dom.hi[ax] - dom.lo[ax])
            return shell[:, None] * np.full(self.shape[1], self.spacing[1])[None, :]
        vol = 1.0
        for a in range(3):
            if a not in self.axes:
                vol *= dom.hi[a] - dom.lo[a]
        for h in self.spacing:
            vol *= h
        return np.full(self.shape, vol)

    def check_kernel(self, cutoff: float):
        """Refuse a kernel whose support is wider than the resolved extent (m)."""
        for k, name in enumerate(self.coordinate_names):
            extent = self.hi[k] - self.lo[k]
            if 2 * cutoff > extent * (1 + 1e-12) and not (self.cylindrical and k == 0 and cutoff <= extent):
                raise CoarseInputError(f"width: kernel cutoff {cutoff:.6g} m spans more than the grid's {name} extent "
                                       f"{extent:.6g} m; allowed: 2*cutoff <= extent")

    def describe(self) -> str:
        dims = " x ".join(f"{n} {c}" for n, c in zip(self.shape, self.coordinate_names))
        return f"{self.geometry} grid, {dims} cells, {self.sampling} sampling"


def parse_geometry(spec: str, domain: Domain, bins, sampling: str = "cell", center=None,
                   lo=None, hi=None) -> Grid:
    """A :class:`Grid` from ``profile:z``, ``plane:xz``, ``volume``, ``radial:z``, ``rz:z``.

    ``bins`` is one cell count or one per resolved coordinate; ``center`` the cylinder axis
    position (default the box centre in the two other axes).
    """
    kind, _, rest = str(spec).partition(":")
    if kind not in GEOMETRIES:
        raise CoarseInputError(f"geometry = {spec!r}: allowed profile:AXIS, plane:AXES, volume, radial:AXIS, rz:AXIS")
    if kind == "volume":
        axes = (0, 1, 2)
    else:
        if not rest or any(ch not in AXES for ch in rest):
            raise CoarseInputError(f"geometry = {spec!r}: name the axes with the letters x, y, z, no separator "
                                   f"(e.g. {EXAMPLES[kind]})")
        axes = tuple(AXES.index(ch) for ch in rest)
        if len(axes) != AXES_NEEDED[kind] or len(set(axes)) != len(axes):
            raise CoarseInputError(f"geometry = {spec!r}: {kind} needs {AXES_NEEDED[kind]} distinct "
                                   f"ax{'is' if AXES_NEEDED[kind] == 1 else 'es'} (e.g. {EXAMPLES[kind]})")
    if kind in ("radial", "rz") and center is None:
        others = [a for a in range(3) if a != axes[0]]
        center = tuple(0.5 * (domain.lo[a] + domain.hi[a]) for a in others)
    return Grid(domain=domain, geometry=kind, axes=axes, shape=tuple(np.atleast_1d(bins)), lo=lo, hi=hi,
                center=center if center is not None else (0.0, 0.0), sampling=sampling)
