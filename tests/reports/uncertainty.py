"""Synthetic correlated noise of known structure and the uncertainty check of the fit_uncertainty tests.

AR(1) in time: x_t = phi x_{t-1} + e_t, stationary from the first sample (x_0 drawn from the
marginal), marginal standard deviation ``scale``. Kernel-smoothed white noise in space: particles
at uniform random positions (a Poisson number per realisation), each with an independent normal
value, coarse-grained as the CG does (cell averages of the Lucy kernel, from its antiderivative),
so the bins' correlation is the one the kernel's overlap induces, generated independently of the
quadrature in ``reports.fits.noise``.
"""
import numpy as np
from scipy.signal import lfilter

from coarse.kernels import Kernel

N_REALISATIONS = 200


def ar1_noise(rng, n_realisations: int, n_samples: int, phi: float, scale: float) -> np.ndarray:
    """(n_realisations, n_samples) stationary AR(1) series of marginal std ``scale``."""
    e = rng.normal(size=(n_realisations, n_samples)) * np.sqrt(1.0 - phi * phi)
    e[:, 0] = rng.normal(size=n_realisations)
    return scale * lfilter([1.0], [1.0, -phi], e, axis=1)


def kernel_noise(rng, n_realisations: int, edges_m: np.ndarray, cutoff_m: float, particles_per_m: float,
                 radial: bool = False, wall_m: float | None = None) -> np.ndarray:
    """(n_realisations, n_bins) CG of white particle noise in bins with ``edges_m`` (m), Lucy cutoff c.

    Cartesian: particles uniform on [edges[0] - c, edges[-1] + c]; each bin value is the sum of the
    particles' values times their kernel mass in the bin over the bin width. Radial: particles
    uniform in the disc of radius ``wall_m``, the kernel's mirror image at -r added, and the sum
    divided by the bin's shell area (the CG's density normalisation). Unit-free; rescale as needed.
    """
    k = Kernel("lucy", cutoff_m)
    lo, hi = (0.0, wall_m) if radial else (edges_m[0] - cutoff_m, edges_m[-1] + cutoff_m)
    mean_n = particles_per_m * (hi - lo)
    out = np.empty((n_realisations, len(edges_m) - 1))
    for i in range(n_realisations):
        n = rng.poisson(mean_n)
        u = rng.random(n)
        s = hi * np.sqrt(u) if radial else lo + (hi - lo) * u
        cdf = k.cdf(edges_m[None, :] - s[:, None])
        if radial:
            cdf = cdf + k.cdf(edges_m[None, :] + s[:, None])  # the mirror image at -s
        w = np.diff(cdf, axis=1)
        xi = rng.normal(size=n)
        out[i] = xi @ w
    norm = np.diff(edges_m**2) if radial else np.diff(edges_m)
    return out / norm


def check_uncertainty(values, errors, truth, label: str):
    """The issue's criteria: median reported error within 0.7-1.4x the true scatter of the fitted
    value, and bias |mean - truth| below a quarter of the median error. Returns (ratio, bias/error)."""
    values, errors = np.asarray(values, float), np.asarray(errors, float)
    assert np.all(np.isfinite(values)) and np.all(np.isfinite(errors)), label
    scatter = values.std(ddof=1)
    median_error = float(np.median(errors))
    ratio = median_error / scatter
    bias = abs(values.mean() - truth) / median_error
    assert 0.7 <= ratio <= 1.4, f"{label}: median error / scatter = {ratio:.3f}"
    assert bias < 0.25, f"{label}: |bias| = {bias:.3f} median errors"
    return ratio, bias


def check_fits(fits, name: str, truth: float, label: str):
    """:func:`check_uncertainty` for one parameter of a list of FitResults."""
    return check_uncertainty([f.value(name) for f in fits], [f.error(name) for f in fits], truth, label)


def error_ratio(fits, name: str) -> float:
    """Median reported error over the true scatter of one parameter of a list of FitResults."""
    return float(np.median([f.error(name) for f in fits]) / np.std([f.value(name) for f in fits], ddof=1))
