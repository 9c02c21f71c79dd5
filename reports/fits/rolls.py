"""Vibrating bed: vorticity, stream function and convection rolls of a 2D velocity field.

The same function serves a phase-averaged CG field of the DEM and a continuum solution of
(49)-(50) or of the compressible (27): arrays in, on a uniform grid x (horizontal, m) by y
(vertical, upward, m), velocities ``u`` (along x) and ``v`` (along y), shape (n_x, n_y) (index
order ``ij``), m/s. For the paper's dimensionless runs pass x, y, u, v in the run's units and
convert with ``reports.fits.units.container_scales`` (width W and sqrt(W/g)).

* Vorticity omega = dv/dx - du/dy (1/s), second-order differences (one-sided at the edges).
* Stream function psi (m^2/s) with u = dpsi/dy, v = -dpsi/dx: the solution of Lap psi = -omega with
  psi = 0 on the outer grid lines, which are taken as the container (walls, base and, for a bed,
  the top of the grid above the free surface; no net flux crosses them). Solved exactly for the
  5-point Laplacian by a type-I discrete sine transform. For a divergence-free field this is its
  stream function; for a compressible (CG) field it is that of its solenoidal part.
* Rolls, by this criterion: the grid is split into the 4-connected regions where psi > 0 and where
  psi < 0 (nodes with psi = 0, e.g. the boundary, join the nearest region); a region is a roll if
  its peak |psi| is at least ``min_peak_fraction`` of the field's max |psi| and its area at least
  ``min_area_fraction`` of the domain (smaller ones are counted as rejected: noise). psi > 0 is a
  counter-clockwise roll (x right, y up), psi < 0 clockwise. Its circulation is the integral of
  omega over its region (trapezoidal weights), = the line integral of the velocity round it; its
  centre is where |psi| peaks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import fft, ndimage

from reports.errors import ReportInputError
from reports.fits.common import as_1d

MIN_PEAK_FRACTION = 0.1
MIN_AREA_FRACTION = 0.01


@dataclass(frozen=True)
class Roll:
    """One convection roll: sense ``"counterclockwise"``/``"clockwise"``, centre (m), peak stream
    function psi (m^2/s, signed), area (m^2), circulation (m^2/s, signed: > 0 counter-clockwise)."""

    sense: str
    centre_x_m: float
    centre_y_m: float
    peak_psi_m2_s: float
    area_m2: float
    circulation_m2_s: float


@dataclass(frozen=True)
class RollsResult:
    """Rolls sorted by centre x; ``vorticity_1_s`` and ``stream_function_m2_s`` on the input grid."""

    rolls: tuple
    n_rejected: int
    vorticity_1_s: np.ndarray
    stream_function_m2_s: np.ndarray
    max_abs_psi_m2_s: float
    criterion: str
    meaningful: bool
    reason: str = ""
    notes: tuple = field(default_factory=tuple)
    #: one boolean mask per roll (same order): the nodes of its region
    regions: tuple = field(default_factory=tuple)

    @property
    def n_rolls(self) -> int:
        return len(self.rolls)

    @property
    def senses(self) -> tuple:
        return tuple(r.sense for r in self.rolls)

    def to_json(self) -> dict:
        return {"meaningful": self.meaningful, "reason": self.reason, "criterion": self.criterion,
                "n_rolls": self.n_rolls if self.meaningful else None, "n_rejected": self.n_rejected,
                "max_abs_psi_m2_s": self.max_abs_psi_m2_s if self.meaningful else None,
                "rolls": [r.__dict__ for r in self.rolls], "notes": list(self.notes)}


def _uniform(name, a):
    if len(a) < 3:
        raise ReportInputError(f"{name}: {len(a)} nodes; need at least 3")
    d = np.diff(a)
    if np.any(d <= 0) or np.ptp(d) > 1e-6 * abs(d.mean()):
        raise ReportInputError(f"{name}: spacing must be uniform and increasing (min {d.min()!r}, max {d.max()!r} m)")
    return float(d.mean())


def vorticity(x_m, y_m, u_m_s, v_m_s) -> np.ndarray:
    """omega = dv/dx - du/dy (1/s) on the grid (second-order differences)."""
    x, y = as_1d("x_m", x_m), as_1d("y_m", y_m)
    u, v = _fields(x, y, u_m_s, v_m_s)
    return _vorticity(x, y, u, v)


def _fields(x, y, u, v):
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    for name, a in (("u_m_s", u), ("v_m_s", v)):
        if a.shape != (len(x), len(y)):
            raise ReportInputError(f"{name}: shape {a.shape}; must be (n_x, n_y) = ({len(x)}, {len(y)})")
    return u, v


def _vorticity(x, y, u, v):
    return np.gradient(v, x, axis=0, edge_order=2) - np.gradient(u, y, axis=1, edge_order=2)


def stream_function(x_m, y_m, omega_1_s) -> np.ndarray:
    """psi (m^2/s) with Lap psi = -omega, psi = 0 on the outer grid lines (5-point Laplacian, DST-I)."""
    x, y = as_1d("x_m", x_m), as_1d("y_m", y_m)
    hx, hy = _uniform("x_m", x), _uniform("y_m", y)
    w = np.asarray(omega_1_s, dtype=float)
    if w.shape != (len(x), len(y)):
        raise ReportInputError(f"omega_1_s: shape {w.shape}; must be ({len(x)}, {len(y)})")
    nx, ny = len(x) - 2, len(y) - 2
    rhs = -w[1:-1, 1:-1]
    # Eigenvalues of the 1D Dirichlet second difference on n interior nodes.
    lx = (2 * np.cos(np.pi * np.arange(1, nx + 1) / (nx + 1)) - 2) / hx**2
    ly = (2 * np.cos(np.pi * np.arange(1, ny + 1) / (ny + 1)) - 2) / hy**2
    coef = fft.dstn(rhs, type=1) / (lx[:, None] + ly[None, :])
    psi = np.zeros_like(w)
    psi[1:-1, 1:-1] = fft.idstn(coef, type=1)
    return psi


def trapezoid_weights(x, y) -> np.ndarray:
    """Trapezoidal area weights of the nodes of a uniform grid (m^2 for x, y in m)."""
    wx = np.full(len(x), x[1] - x[0])
    wx[[0, -1]] *= 0.5
    wy = np.full(len(y), y[1] - y[0])
    wy[[0, -1]] *= 0.5
    return np.outer(wx, wy)


def find_rolls(x_m, y_m, u_m_s, v_m_s, min_peak_fraction: float = MIN_PEAK_FRACTION,
               min_area_fraction: float = MIN_AREA_FRACTION, nan_as_zero: bool = False) -> RollsResult:
    """Number, sense and circulation of the convection rolls of (u, v) (see module doc for the criterion).

    ``nan_as_zero``: treat NaN velocities (empty CG bins above the bed) as no flow; otherwise NaN
    makes the result not meaningful. A field without flow (max |psi| = 0) is not meaningful.
    """
    x, y = as_1d("x_m", x_m), as_1d("y_m", y_m)
    _uniform("x_m", x)
    _uniform("y_m", y)
    u, v = _fields(x, y, u_m_s, v_m_s)
    for name, val in (("min_peak_fraction", min_peak_fraction), ("min_area_fraction", min_area_fraction)):
        if not (0 <= val < 1):
            raise ReportInputError(f"{name} = {val!r}: must lie in [0, 1)")
    crit = (f"sign regions of psi; a roll has peak |psi| >= {min_peak_fraction:g} max|psi| and area >= "
            f"{min_area_fraction:g} of the domain; psi > 0 counter-clockwise")
    notes = []
    bad = ~(np.isfinite(u) & np.isfinite(v))
    if bad.any():
        if not nan_as_zero:
            empty = np.zeros_like(u)
            return RollsResult((), 0, empty, empty, math.nan, crit, False,
                               f"{int(bad.sum())} grid nodes have NaN velocity (pass nan_as_zero=True if empty bins mean no flow)")
        u, v = np.where(bad, 0.0, u), np.where(bad, 0.0, v)
        notes.append(f"{int(bad.sum())} NaN nodes taken as no flow")
    omega = _vorticity(x, y, u, v)
    psi = stream_function(x, y, omega)
    peak = float(np.max(np.abs(psi)))
    if not (peak > 0 and math.isfinite(peak)):
        return RollsResult((), 0, omega, psi, peak, crit, False, "no flow: the stream function vanishes")
    # Regions of one sign; psi = 0 nodes (boundary, separatrices on nodes) join the nearest region,
    # so that the regions tile the domain and the circulations add up to the boundary's.
    labels = np.zeros(psi.shape, dtype=int)
    tiny = 1e-12 * peak
    pos, npos = ndimage.label(psi > tiny)
    neg, nneg = ndimage.label(psi < -tiny)
    labels[pos > 0] = pos[pos > 0]
    labels[neg > 0] = neg[neg > 0] + npos
    if (labels == 0).any():
        idx = ndimage.distance_transform_edt(labels == 0, return_distances=False, return_indices=True)
        labels = labels[tuple(idx)]
    wts = trapezoid_weights(x, y)
    total = float(wts.sum())
    rolls, rejected = [], 0
    for lab in range(1, npos + nneg + 1):
        region = labels == lab
        core = region & (np.abs(psi) > tiny)
        if not core.any():
            continue
        sub = np.where(core, np.abs(psi), -1.0)
        i, j = np.unravel_index(int(np.argmax(sub)), psi.shape)
        area = float(wts[region].sum())
        if abs(psi[i, j]) < min_peak_fraction * peak or area < min_area_fraction * total:
            rejected += 1
            continue
        circ = float(np.sum(omega[region] * wts[region]))
        rolls.append((Roll("counterclockwise" if psi[i, j] > 0 else "clockwise", float(x[i]), float(y[j]),
                           float(psi[i, j]), area, circ), region))
    rolls.sort(key=lambda r: (r[0].centre_x_m, r[0].centre_y_m))
    return RollsResult(tuple(r for r, _ in rolls), rejected, omega, psi, peak, crit, True, "", tuple(notes),
                       tuple(m for _, m in rolls))
