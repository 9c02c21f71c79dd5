"""Averaging of per-frame fields over time and over oscillation phase, with block-average errors.

The statistical error of a time average comes from block averaging over frames: the block size
is b = max(1, ⌈2 τ_int⌉) frames, τ_int the integrated autocorrelation time (in frames) of the
field's fluctuations, pooled over the grid cells (autocovariances summed over cells before
normalising, the sum cut at the first non-positive lag). The error is the standard error of the
block means, std(ddof=1)/√n_blocks; with fewer than two blocks it is NaN (stated, not guessed).
Phase averages put frame k in bin ⌊N ((t_k − t₀)/T mod 1)⌋; successive visits of a bin are a
period apart, and their error is the standard error over the visits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from coarse.errors import CoarseInputError


@dataclass(frozen=True)
class Averaged:
    """An averaged field: ``mean`` and ``error`` (same shape), the ``block_size`` (frames),
    ``tau_int`` (frames), ``n_blocks`` and ``n_frames`` used."""

    mean: np.ndarray
    error: np.ndarray
    block_size: int
    tau_int: float
    n_blocks: int
    n_frames: int


def _as_columns(series) -> np.ndarray:
    """The series (F, ...) as a C-contiguous float64 (F, n) array: a view where it already is one."""
    x = np.asarray(series, dtype=float)
    return np.ascontiguousarray(x.reshape(len(x), -1))


@numba.njit(cache=True)
def _finite_means(x):
    """Per column of x (F, n): whether every frame is finite there, and its mean over the frames."""
    F, n = x.shape
    finite = np.ones(n, dtype=np.bool_)
    mean = np.zeros(n)
    for t in range(F):
        for j in range(n):
            v = x[t, j]
            if np.isfinite(v):
                mean[j] += v
            else:
                finite[j] = False
    for j in range(n):
        mean[j] /= F
    return finite, mean


@numba.njit(cache=True)
def _lag_covariance(x, finite, mean, k):
    """Σ over the all-finite columns of Σ_t (x_t − x̄)(x_{t+k} − x̄), one pass, no temporaries."""
    F, n = x.shape
    total = 0.0
    for t in range(F - k):
        for j in range(n):
            if finite[j]:
                total += (x[t, j] - mean[j]) * (x[t + k, j] - mean[j])
    return total


def integrated_autocorrelation_time(series: np.ndarray) -> float:
    """τ_int = 1/2 + Σ_k C(k)/C(0) over lags up to the first C(k) ≤ 0, in frames; series (F, ...).

    C(k) is pooled over the columns (cells × components) finite in every frame; each lag is one
    compiled pass over the frames in place (no copies of the series)."""
    x = _as_columns(series)
    F = x.shape[0]
    if F < 3 or x.size == 0:
        return 0.5
    finite, mean = _finite_means(x)
    if not finite.any():
        return 0.5
    c0 = _lag_covariance(x, finite, mean, 0) / F
    if c0 <= 0:
        return 0.5
    tau = 0.5
    for k in range(1, F - 1):
        ck = _lag_covariance(x, finite, mean, k) / (F - k) / c0
        if ck <= 0:
            break
        tau += ck
    return tau


#: Default block length in integrated autocorrelation times ...
LONG_BLOCK_TAUS = 10.0
#: ... when the series holds at least this many such blocks.
MIN_BLOCKS = 4


@numba.njit(cache=True)
def _block_stats(x, b, nb):
    """Per column of x (F, n): the mean over all frames and the standard deviation (ddof 1) of the
    means of nb blocks of b frames, NaN values left out of both (as numpy's nanmean / nanstd). One
    pass, a column at a time with its sums in registers; the block means folded in as each block
    ends (Welford)."""
    F, n = x.shape
    mean = np.empty(n)
    std = np.empty(n)
    for j in range(n):
        total = 0.0
        count = 0
        seen = 0  # blocks with a finite mean
        bm_mean = 0.0
        bm_m2 = 0.0
        for k in range(nb):
            block = 0.0
            in_block = 0
            for t in range(k * b, (k + 1) * b):
                v = x[t, j]
                if not np.isnan(v):
                    block += v
                    in_block += 1
            if in_block > 0:
                total += block
                count += in_block
                m = block / in_block
                seen += 1
                d = m - bm_mean
                bm_mean += d / seen
                bm_m2 += d * (m - bm_mean)
        for t in range(nb * b, F):
            v = x[t, j]
            if not np.isnan(v):
                total += v
                count += 1
        mean[j] = total / count if count > 0 else np.nan
        std[j] = np.sqrt(bm_m2 / (seen - 1)) if seen >= 2 else np.nan
    return mean, std


def block_average(series: np.ndarray, block_size: int | None = None) -> Averaged:
    """Mean over the first axis (frames) and its block-average standard error (default block: 10
    tau_int where the series holds 4 such blocks, else as long as it allows, at least 2 tau_int).

    NaN marks masked cells (no mass there in that frame): they are left out, not averaged as 0.
    The mean, the block means and their scatter are one compiled pass over the frames in place."""
    x = np.asarray(series, dtype=float)
    F = x.shape[0]
    if F < 1:
        raise CoarseInputError("frames: none selected; an average needs at least one frame")
    cols = _as_columns(x)
    tau = integrated_autocorrelation_time(cols)
    # Blocks of 2 tau_int leave neighbouring block means correlated: the error comes out ~0.76 of the
    # true one for AR(1) (phi = 0.8); blocks of 10 tau_int give ~0.95. Long blocks where the series
    # holds at least MIN_BLOCKS of them, never shorter than 2 tau_int.
    b = int(block_size) if block_size else max(1, int(math.ceil(2 * tau)),
                                               min(int(math.ceil(LONG_BLOCK_TAUS * tau)), F // MIN_BLOCKS))
    nb = F // b
    mean, std = _block_stats(cols, b, nb)
    err = std / math.sqrt(nb) if nb >= 2 else np.full_like(std, np.nan)
    shape = x.shape[1:]
    return Averaged(mean=mean.reshape(shape), error=err.reshape(shape), block_size=b, tau_int=tau, n_blocks=nb,
                    n_frames=F)


def phase_bins(times: np.ndarray, period: float, n_bins: int, t0: float = 0.0) -> np.ndarray:
    """Phase bin (0 … n_bins−1) of each frame time (s) for an oscillation of ``period`` (s)."""
    if not period > 0:
        raise CoarseInputError(f"period = {period}: must be > 0 s")
    if int(n_bins) < 1:
        raise CoarseInputError(f"phase bins = {n_bins}: must be >= 1")
    phase = np.mod((np.asarray(times, dtype=float) - t0) / period, 1.0)
    return np.minimum((phase * n_bins).astype(int), n_bins - 1)


def phase_average(series: np.ndarray, times: np.ndarray, period: float, n_bins: int, t0: float = 0.0):
    """Per phase bin: (mean, error, count) arrays with a leading bin axis; error NaN with < 2 visits."""
    x = np.asarray(series, dtype=float)
    bins = phase_bins(times, period, n_bins, t0)
    mean = np.full((n_bins,) + x.shape[1:], np.nan)
    err = np.full_like(mean, np.nan)
    count = np.zeros(n_bins, dtype=int)
    for k in range(n_bins):
        sel = x[bins == k]
        count[k] = len(sel)
        if len(sel):
            mean[k] = sel.mean(axis=0)
        if len(sel) >= 2:
            err[k] = sel.std(axis=0, ddof=1) / math.sqrt(len(sel))
    return mean, err, count
