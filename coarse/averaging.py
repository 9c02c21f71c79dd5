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
import warnings
from dataclasses import dataclass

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


def integrated_autocorrelation_time(series: np.ndarray) -> float:
    """τ_int = 1/2 + Σ_k C(k)/C(0) over lags up to the first C(k) ≤ 0, in frames; series (F, ...)."""
    x = np.asarray(series, dtype=float).reshape(len(series), -1)
    x = x[:, np.all(np.isfinite(x), axis=0)]
    F = x.shape[0]
    if F < 3 or x.size == 0:
        return 0.5
    x = x - x.mean(axis=0)
    c0 = float((x * x).sum()) / F
    if c0 <= 0:
        return 0.5
    tau = 0.5
    for k in range(1, F - 1):
        ck = float((x[:-k] * x[k:]).sum()) / (F - k) / c0
        if ck <= 0:
            break
        tau += ck
    return tau


#: Default block length in integrated autocorrelation times ...
LONG_BLOCK_TAUS = 10.0
#: ... when the series holds at least this many such blocks.
MIN_BLOCKS = 4


def block_average(series: np.ndarray, block_size: int | None = None) -> Averaged:
    """Mean over the first axis (frames) and its block-average standard error (default block: 10
    tau_int where the series holds 4 such blocks, else as long as it allows, at least 2 tau_int)."""
    x = np.asarray(series, dtype=float)
    F = x.shape[0]
    if F < 1:
        raise CoarseInputError("frames: none selected; an average needs at least one frame")
    tau = integrated_autocorrelation_time(x)
    # Blocks of 2 tau_int leave neighbouring block means correlated: the error comes out ~0.76 of the
    # true one for AR(1) (phi = 0.8); blocks of 10 tau_int give ~0.95. Long blocks where the series
    # holds at least MIN_BLOCKS of them, never shorter than 2 tau_int.
    b = int(block_size) if block_size else max(1, int(math.ceil(2 * tau)),
                                               min(int(math.ceil(LONG_BLOCK_TAUS * tau)), F // MIN_BLOCKS))
    nb = F // b
    # NaN marks masked cells (no mass there in that frame): they are left out, not averaged as 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(x, axis=0) if F > 1 else x[0].copy()
        if nb >= 2:
            blocks = np.nanmean(x[: nb * b].reshape((nb, b) + x.shape[1:]), axis=1)
            err = np.nanstd(blocks, axis=0, ddof=1) / math.sqrt(nb)
        else:
            err = np.full(x.shape[1:], np.nan)
    return Averaged(mean=mean, error=err, block_size=b, tau_int=tau, n_blocks=nb, n_frames=F)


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
