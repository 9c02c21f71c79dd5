"""The one steady-state criterion of the workbench, used by every scene and by the campaign.

Criterion (window = the last ``window_fraction`` of the production time series, default 1/2):
for each monitored series y(t) (kinetic energy, mean flux, base/wall force, ... as the scene
names them) fit a straight line over the window; its *drift* is |slope| x window length, its
*fluctuation* the standard deviation of the residuals. A series is **flat** when

    drift <= 2 x fluctuation + rel_tol x |mean|        (rel_tol = 0.05)

Verdicts (outcomes, not errors):

* ``"stopped"``: the mean kinetic energy in the window is below ``stop_fraction`` (1e-4) of the
  scene's reference kinetic energy ``ke_ref`` (J);
* ``"steady"``: every series is flat;
* ``"accelerating"``: the kinetic energy is not flat and grows (positive slope);
* ``"not_reached"``: anything else (decaying, transient, too short a run).

``reached`` is True only for ``"steady"`` and ``"stopped"`` (a stopped pile is a steady state of
rest). The evidence (per series: mean, drift, fluctuation, slope, flat) is returned as a dict and
recorded in the run store as the JSON attribute ``steady_state``.
"""
from __future__ import annotations

import numpy as np

WINDOW_FRACTION = 0.5
REL_TOL = 0.05
N_SIGMA = 2.0
STOP_FRACTION = 1e-4
CRITERION = ("last {w:g} of the production series: linear fit; flat iff |slope|*T <= "
             "{s:g}*std(residual) + {r:g}*|mean|; stopped iff mean ke < {f:g}*ke_ref")


def _series_evidence(t, y):
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if len(t) < 4 or not np.all(np.isfinite(y)):
        return dict(n=int(len(t)), flat=False, mean=float(np.nanmean(y)) if len(y) else float("nan"),
                    slope=float("nan"), drift=float("nan"), fluctuation=float("nan"))
    span = t[-1] - t[0]
    a = np.vstack([np.ones_like(t), t - t.mean()]).T
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ coef
    drift = abs(coef[1]) * span
    fluct = float(np.std(resid))
    mean = float(np.mean(y))
    flat = bool(drift <= N_SIGMA * fluct + REL_TOL * abs(mean))
    return dict(n=int(len(t)), mean=mean, slope=float(coef[1]), drift=float(drift), fluctuation=fluct,
                flat=flat)


def assess(time, series: dict[str, np.ndarray], ke_ref: float, ke_key: str = "ke",
           window_fraction: float = WINDOW_FRACTION) -> dict:
    """Apply the criterion to production time series ``series[name]`` sampled at ``time`` (s).

    ``series`` must contain ``ke_key`` (kinetic energy, J). Returns the verdict and its evidence.
    """
    time = np.asarray(time, float)
    out = dict(criterion=CRITERION.format(w=window_fraction, s=N_SIGMA, r=REL_TOL, f=STOP_FRACTION),
               ke_ref=float(ke_ref), series={})
    if len(time) < 2:
        out.update(verdict="not_reached", reached=False, window=[None, None],
                   reason="fewer than 2 samples")
        return out
    t0 = time[-1] - window_fraction * (time[-1] - time[0])
    sel = time >= t0
    out["window"] = [float(time[sel][0]), float(time[-1])]
    for name, y in series.items():
        out["series"][name] = _series_evidence(time[sel], np.asarray(y, float)[sel])
    ke = out["series"][ke_key]
    if ke["mean"] < STOP_FRACTION * ke_ref and not (ke["slope"] > 0 and not ke["flat"]):
        verdict = "stopped"
    elif all(s["flat"] for s in out["series"].values()):
        verdict = "steady"
    elif not ke["flat"] and ke["slope"] > 0:
        verdict = "accelerating"
    else:
        verdict = "not_reached"
    out["verdict"] = verdict
    out["reached"] = verdict in ("steady", "stopped")
    return out


#: Blocks of the production over which :func:`steady_since` averages each series.
SINCE_BLOCKS = 40


def steady_since(time, series: dict[str, np.ndarray], ke_ref: float, ke_key: str = "ke",
                 verdict: dict | None = None) -> float | None:
    """When a flow the criterion calls steady became so (s from the start of production): the
    start of the first of ``SINCE_BLOCKS`` equal blocks of the production from which on every
    block mean of every series stays within the band the criterion tolerates around the steady
    window's mean, |block mean - mean| <= N_SIGMA x fluctuation + REL_TOL x |mean|. None unless
    the verdict is ``"steady"`` (a transient, not a stopped pile or an accelerating flow).
    ``verdict``: :func:`assess` of the same series, when the caller has it already."""
    time = np.asarray(time, float)
    verdict = assess(time, series, ke_ref, ke_key) if verdict is None else verdict
    if verdict["verdict"] != "steady" or len(time) < 2 * SINCE_BLOCKS:
        return None
    edges = np.linspace(time[0], time[-1], SINCE_BLOCKS + 1)
    block = np.clip(np.searchsorted(edges, time, side="right") - 1, 0, SINCE_BLOCKS - 1)
    first = 0
    for name, y in series.items():
        ev = verdict["series"][name]
        band = N_SIGMA * ev["fluctuation"] + REL_TOL * abs(ev["mean"])
        means = np.bincount(block, weights=np.asarray(y, float), minlength=SINCE_BLOCKS) / np.maximum(
            np.bincount(block, minlength=SINCE_BLOCKS), 1)
        outside = np.flatnonzero(np.abs(means - ev["mean"]) > band)
        first = max(first, int(outside[-1]) + 1 if len(outside) else 0)
    return float(edges[first] - time[0])
