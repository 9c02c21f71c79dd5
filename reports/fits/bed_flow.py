"""Vibrated bed: the DEM's mean flow from blocks of whole forcing periods, with its errors, and its
comparison with a continuum mean flow.

Inputs are per-frame coarse-grained fields on a plane grid x (horizontal) by y (vertical, upward),
index order ``ij``: density (kg/m^3) and the two momentum-density components (kg/(m^2 s)); frame
times (s) and the forcing period (s).

* **Blocks.** The frames are grouped into blocks of ``periods_per_block`` whole forcing periods
  (an average over whole periods is the phase average over every phase, i.e. the mean flow,
  without the container's own oscillation). Two periods by default: a bed at Gamma >~ 2.5 can
  alternate from one period to the next (period doubling), which made consecutive one-period
  blocks of the demo bed anticorrelated (lag-1 correlation -0.55 to -0.62 per cell) and their
  scatter a biased error; two-period blocks gave -0.1 to -0.2. Per block the velocity is the
  block's mass-weighted mean j/rho; the roll field is (u, v - <v>_x), the row mean of v over the
  bed's cells taken out (the bed's breathing, horizontally uniform). The mean flow is the mean of
  the blocks, its standard error the blocks' scatter / sqrt(n_blocks), widened by a positive
  correlation of neighbouring blocks.
* **The bed**: the cells whose time-mean density is at least ``FILL_FRACTION`` of the largest.
* **Resolved**: a cell whose roll speed is at least ``RESOLVED_SIGMAS`` standard errors of that
  speed; the mean flow is resolved when ``RESOLVED_FRACTION`` of the bed's cells are.
* **Amplitude**: the mean square roll speed over the bed with the noise taken out: the mean over
  the bed of the products of every two blocks' fields that are not neighbours (the square of the
  mean of n noisy blocks would overestimate |U|^2 by the noise; neighbours share its slow part),
  with a jackknife error over the blocks; its root is the rms roll speed. It exists whether or not rolls
  are resolved, so a continuum's amplitude can be tested against it either way.
* **Pattern**: the correlation of the stream functions over the bed (the continuum's interpolated
  onto the DEM's cells), with a jackknife error over the DEM's blocks, beside the DEM's own
  split-half correlation (the first half of the blocks against the second): no model can correlate
  with the DEM better than the DEM with itself.
* **Rolls**: the circulation of each DEM roll (``reports.fits.rolls``) with its error over blocks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from reports.errors import ReportInputError
from reports.fits.rolls import RollsResult, find_rolls, stream_function, trapezoid_weights, vorticity

PERIODS_PER_BLOCK = 2
FILL_FRACTION = 0.5
RESOLVED_SIGMAS = 3.0
RESOLVED_FRACTION = 0.5
MIN_BLOCKS = 4


@dataclass(frozen=True)
class MeanFlow:
    """The DEM's mean roll field (m/s, 0 outside the bed) with its standard errors, the per-block
    fields it is the mean of, and what the module docstring's criteria say about it."""

    x_m: np.ndarray
    y_m: np.ndarray
    u: np.ndarray
    v: np.ndarray
    se_u: np.ndarray
    se_v: np.ndarray
    bed: np.ndarray
    blocks_u: np.ndarray
    blocks_v: np.ndarray
    periods_per_block: int
    resolved_fraction: float
    mean_square_m2_s2: float
    mean_square_error_m2_s2: float

    @property
    def n_blocks(self) -> int:
        return len(self.blocks_u)

    @property
    def resolved(self) -> bool:
        return self.resolved_fraction >= RESOLVED_FRACTION

    def criterion(self) -> str:
        return (f"a cell is resolved where its roll speed is >= {RESOLVED_SIGMAS:g} standard errors (scatter of "
                f"{self.n_blocks} blocks of {self.periods_per_block} forcing periods); the mean flow is resolved "
                f"where >= {RESOLVED_FRACTION:.0%} of the bed's cells are")

    # The DEM's stream functions depend on the DEM alone: computed once, whatever number of
    # continuum forms are compared with them.
    @cached_property
    def stream_function(self) -> np.ndarray:
        """psi of the mean flow (m^2/s)."""
        return _psi(self.x_m, self.y_m, self.u, self.v)

    @cached_property
    def jackknife_stream_functions(self) -> list:
        """psi of the mean of the blocks without block k, for every k (m^2/s)."""
        return [_psi(self.x_m, self.y_m, np.delete(self.blocks_u, k, 0).mean(0), np.delete(self.blocks_v, k, 0).mean(0))
                for k in range(self.n_blocks)]

    @cached_property
    def split_half_correlation(self) -> float | None:
        """Correlation over the bed of the stream functions of the first and the second half of the blocks."""
        h = self.n_blocks // 2
        return _correlation(_psi(self.x_m, self.y_m, self.blocks_u[:h].mean(0), self.blocks_v[:h].mean(0)),
                            _psi(self.x_m, self.y_m, self.blocks_u[h:].mean(0), self.blocks_v[h:].mean(0)), self.bed)


def _jackknife_error(values) -> float:
    """The jackknife standard error of an estimate from its leave-one-out values."""
    v = np.asarray(values, float)
    return float(math.sqrt((len(v) - 1) / len(v) * np.sum((v - v.mean()) ** 2)))


def _roll_field(u, v, bed):
    """(u, v - <v>_x over the bed's cells of each row), 0 outside the bed; arrays (..., n_x, n_y)."""
    u = np.where(bed, u, 0.0)
    n_row = bed.sum(axis=0)
    row_mean = np.where(n_row > 0, np.where(bed, v, 0.0).sum(axis=-2) / np.maximum(n_row, 1), 0.0)
    v = np.where(bed, v - row_mean[..., None, :], 0.0)
    return u, v


def _mean_square(bu, bv, bed):
    """Mean square roll speed over the bed from block fields (n, n_x, n_y), free of the noise: the
    mean of the products of every two blocks that are not neighbours. Blocks are independent
    realisations of the noise only approximately (neighbours share its slow part); the products of
    non-neighbours are unbiased as long as the noise decorrelates within one block."""
    n = len(bu)
    total = np.zeros(bu.shape[1:])
    for a in (bu, bv):
        s = a.sum(0)
        total += s * s - np.sum(a * a, axis=0) - 2.0 * np.sum(a[1:] * a[:-1], axis=0)
    pairs = n * n - n - 2 * (n - 1)
    return float(np.mean(total[bed])) / pairs


def _standard_error(blocks):
    """Standard error of the mean of a block series (frame axis first), counting a positive
    correlation of neighbouring blocks (a negative one is not credited: the error stays the naive one)."""
    n = len(blocks)
    d = blocks - blocks.mean(0)
    var = np.sum(d * d, axis=0) / (n - 1)
    cov1 = np.sum(d[1:] * d[:-1], axis=0) / (n - 1)
    return np.sqrt((var + 2.0 * np.maximum(cov1, 0.0)) / n)


def block_mean_flow(x_m, y_m, times_s, density, momentum_x, momentum_y, period_s: float,
                    periods_per_block: int = PERIODS_PER_BLOCK) -> MeanFlow:
    """The mean flow of per-frame fields (frame axis first) from blocks of whole forcing periods."""
    rho = np.asarray(density, float)
    jx, jy = np.asarray(momentum_x, float), np.asarray(momentum_y, float)
    t = np.asarray(times_s, float)
    if rho.ndim != 3 or jx.shape != rho.shape or jy.shape != rho.shape or len(t) != len(rho):
        raise ReportInputError(f"bed flow: density {rho.shape}, momentum {jx.shape} and {jy.shape}, {len(t)} times: "
                               "need equal (frames, n_x, n_y) arrays and one time per frame")
    if not (period_s > 0 and math.isfinite(period_s)):
        raise ReportInputError(f"bed flow: period_s = {period_s!r}: must be a positive finite period (s)")
    if int(periods_per_block) < 1:
        raise ReportInputError(f"bed flow: periods_per_block = {periods_per_block!r}: must be >= 1")
    span = periods_per_block * period_s
    # a frame on a block's edge belongs to the later block; the tolerance absorbs the dump times' rounding
    index = np.floor((t - t[0]) / span + 1e-6).astype(int)
    counts = np.bincount(index)
    full = np.flatnonzero(counts == counts.max())  # the last, incomplete block is left out
    if len(full) < MIN_BLOCKS:
        raise ReportInputError(f"bed flow: {len(full)} complete blocks of {periods_per_block} periods "
                               f"({period_s:g} s each) in {t[-1] - t[0]:.3g} s of frames; need >= {MIN_BLOCKS}")
    sel = [np.flatnonzero(index == b) for b in full]
    R = np.stack([rho[s].mean(0) for s in sel])
    Jx = np.stack([jx[s].mean(0) for s in sel])
    Jy = np.stack([jy[s].mean(0) for s in sel])
    mean_rho = R.mean(0)
    bed = mean_rho >= FILL_FRACTION * mean_rho.max() if mean_rho.max() > 0 else np.zeros(mean_rho.shape, bool)
    safe = np.where(R > 0, R, 1.0)
    bu, bv = _roll_field(np.where(R > 0, Jx / safe, 0.0), np.where(R > 0, Jy / safe, 0.0), bed)
    n = len(sel)
    u, v = bu.mean(0), bv.mean(0)
    se_u, se_v = _standard_error(bu), _standard_error(bv)
    speed = np.hypot(u, v)
    # the speed's standard error (first order), and the fraction of the bed it resolves
    se_speed = np.sqrt((u * se_u) ** 2 + (v * se_v) ** 2) / np.where(speed > 0, speed, 1.0)
    resolved = bed & (speed > 0) & (speed >= RESOLVED_SIGMAS * se_speed)
    fraction = float(resolved.sum() / bed.sum()) if bed.any() else 0.0
    msq = _mean_square(bu, bv, bed)
    msq_err = _jackknife_error([_mean_square(np.delete(bu, k, 0), np.delete(bv, k, 0), bed) for k in range(n)])
    return MeanFlow(np.asarray(x_m, float), np.asarray(y_m, float), u, v, se_u, se_v, bed, bu, bv,
                    int(periods_per_block), fraction, msq, msq_err)


def rms_speed(mean_square: float, error: float) -> dict:
    """The rms roll speed (m/s) from a mean square and its error: value and error where the mean
    square is more than twice its error, otherwise an upper bound at two errors."""
    if mean_square > 2.0 * error:
        value = math.sqrt(mean_square)
        return {"value": value, "error": error / (2.0 * value), "upper_bound": None, "resolved": True}
    return {"value": None, "error": None, "upper_bound": math.sqrt(max(mean_square, 0.0) + 2.0 * error),
            "resolved": False}


def continuum_roll_field(u, v) -> tuple[np.ndarray, np.ndarray]:
    """A continuum mean flow's roll field (u, v - <v>_x) on its own grid (its box is the bed)."""
    return _roll_field(np.asarray(u, float), np.asarray(v, float), np.ones(np.shape(u), bool))


def continuum_rms_speed(u, v) -> float:
    """The rms roll speed of a continuum's mean flow on its own grid, m/s."""
    cu, cv = continuum_roll_field(u, v)
    return float(math.sqrt(np.mean(cu * cu + cv * cv)))


def _psi(x, y, u, v):
    return stream_function(x, y, vorticity(x, y, u, v))


def _correlation(a, b, mask) -> float | None:
    a, b = a[mask], b[mask]
    if a.size < 3 or not (a.std() > 0 and b.std() > 0):
        return None
    return float(np.corrcoef(a, b)[0, 1])


def on_dem_cells(flow: MeanFlow, x_m, y_m, field) -> np.ndarray:
    """A continuum field on its nodes (x_m, y_m: the DEM's coordinates, m) at the DEM's cells; 0 outside its box."""
    interp = RegularGridInterpolator((np.asarray(x_m, float), np.asarray(y_m, float)), np.asarray(field, float),
                                     bounds_error=False, fill_value=0.0)
    X, Y = np.meshgrid(flow.x_m, flow.y_m, indexing="ij")
    return interp(np.stack([X, Y], axis=-1))


def pattern_correlation(flow: MeanFlow, x_m, y_m, u, v) -> dict:
    """Correlation over the bed of the DEM's and a continuum's stream functions (the continuum's mean
    flow on its nodes x_m, y_m in the DEM's coordinates, m/s), its jackknife error over the DEM's
    blocks, and the DEM's split-half correlation. None where a field has no flow."""
    cpsi = _psi(np.asarray(x_m, float), np.asarray(y_m, float), *continuum_roll_field(u, v))
    c_on_dem = on_dem_cells(flow, x_m, y_m, cpsi)
    r = _correlation(flow.stream_function, c_on_dem, flow.bed)
    jack = [rk for rk in (_correlation(psi, c_on_dem, flow.bed) for psi in flow.jackknife_stream_functions)
            if rk is not None]
    err = _jackknife_error(jack) if r is not None and len(jack) == flow.n_blocks else None
    return {"correlation": r, "error": err, "dem_split_half": flow.split_half_correlation}


def roll_circulations(flow: MeanFlow) -> tuple[RollsResult, list]:
    """The DEM's rolls (of its mean flow) and each one's circulation with its error over the blocks (m^2/s)."""
    rolls = find_rolls(flow.x_m, flow.y_m, flow.u, flow.v)
    out = []
    if rolls.meaningful:
        w = trapezoid_weights(flow.x_m, flow.y_m)
        per_block = [vorticity(flow.x_m, flow.y_m, bu, bv) for bu, bv in zip(flow.blocks_u, flow.blocks_v)]
        for roll, region in zip(rolls.rolls, rolls.regions):
            c = np.array([float(np.sum(om[region] * w[region])) for om in per_block])
            out.append({**roll.__dict__, "circulation_error_m2_s": float(c.std(ddof=1) / math.sqrt(len(c)))})
    return rolls, out

