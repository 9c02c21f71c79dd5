"""Shear-wave box: ring-down of one Fourier mode, rates per wavenumber, body-force driving.

Ring-down. A sinusoidal mode of wavenumber k (1/m) is set up and left to decay; its amplitude a(t)
(the CG velocity or displacement projected on the mode, any unit) is fitted by

    a(t) = e^{-Gamma tau} (A cos(omega tau) + B sin(omega tau)),   tau = t - t_0,

Gamma (1/s), omega (rad/s). A jammed packing rings: it is a Kelvin-Voigt-like solid,
rho u_tt = G u_xx + rho nu u_xxt, whose mode obeys a'' + nu k^2 a' + c0^2 k^2 a = 0, so
Gamma = nu k^2 / 2 and

    nu = 2 Gamma / k^2 (transverse),   nu + lambda = 2 Gamma / k^2 (longitudinal).

The frequency gives the phase speed c = omega / k and the undamped elastic speed
c0 = sqrt(omega^2 + Gamma^2) / k: the paper's model (27) has no elastic term, so these speeds
have no counterpart in it; both are reported as what the DEM shows beyond (27).

When no oscillation is resolved the mode is fitted by a pure decay a = A e^{-Gamma tau}, the mode
of (27) itself (v_t = nu v_xx): nu = Gamma / k^2 (transverse), nu + lambda (longitudinal).
Criterion (stated, applied in this order): the damped-oscillator fit is used if it is meaningful,
omega >= ``OMEGA_SIGNIFICANCE`` standard errors, and the record spans at least half a period
(omega * (t_end - t_0) >= pi); otherwise the pure decay is used. Either way the viscosity is a
number only if the mode decays (Gamma > 0), Gamma >= ``GAMMA_SIGNIFICANCE`` standard errors, and
1/Gamma spans at least ``MIN_SAMPLES_PER_DECAY`` median sampling intervals (sample faster otherwise).

Errors: an AR(1) noise model. The residuals of a coarse-grained mode amplitude are correlated over
many samples (a lag-1 autocorrelation of 0.9 and more at the thermo rate), so an unweighted fit
with its covariance scaled by RSS/dof understates the error several times. The fit models them as
AR(1) in the sample index and is generalised least squares with phi estimated from the residuals
(``reports.fits.noise.least_squares_ar1``, iterated Prais-Winsten). Chosen over the two
alternatives because (1) an effective sample size from the residual autocorrelation rescales by
the noise spectrum at zero frequency, while the error of an oscillating mode's rate is set by the
spectrum near its frequency omega: for AR(1) noise the two differ by
(1 - 2 phi cos(omega dt) + phi^2)/(1 - phi)^2, so that rescaling is wrong for every ringing mode;
the AR(1) GLS covariance is right at every frequency; (2) a block bootstrap needs hundreds of
nonlinear refits per mode and blocks much shorter than the record, while the signal decays within a
few e-folding times, so the blocks that carry the information are few and resampling them is
biased low. The whitened residuals (innovations) are checked: if they are still correlated
(lag-1 above 3/sqrt(n)) the covariance is that of the same estimate under an AR(p) model of the
residuals (``reports.fits.noise.ar_sandwich``) and the note says so.

Window (stated rule). A first fit with independent errors over the whole record gives Gamma_0. The
fit window starts after max(``transient_s``, min(``TRANSIENT_DECAY_TIMES``/Gamma,
``TRANSIENT_RECORD_FRACTION`` of the record)) (the start-up of the packing after the mode is
imposed: the caller's known transient, at least a fifth of an e-folding time, which loses under 1 % of the information on Gamma while a component decaying ten times
faster has fallen by e^-2) and ends ``WINDOW_DECAY_TIMES``/Gamma later (the envelope is then
e^-6 = 0.25 % of its start: the record beyond carries < 0.1 % of the information on Gamma but
all of a late burst or drift). The window is placed again with the windowed fit's own Gamma if
that differs from Gamma_0 by more than ``WINDOW_REPLACE_FRACTION``. The check window starts ``CHECK_DECAY_TIMES``/Gamma later with the same end; the
same model is fitted there, and its spread from the main window is folded into the error where it
is significant beyond the noise (``reports.fits.common.fold_window_spread``): each result carries
the statistical error, the window spread (and its statistical error) and the total error.

Body force. An unjammed packing driven by f(z) = F cos(kz) per unit mass (m/s^2) reaches (when
steady) u(z) = F / (nu_eff k^2) cos(kz): nu_eff = F / (U k^2). For a granular material it depends
on the amplitude F (shear-thinning or Bagnold-like), so it is reported with F and the strain-rate
amplitude U k, as an amplitude-dependent effective viscosity, never as "the" viscosity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from reports.errors import ReportInputError
from reports.fits.common import (FitOptions, FitResult, as_1d, check_finite_abscissa, check_sigma, derive,
                                 fold_window_spread, least_squares, linear_least_squares, not_meaningful, positive,
                                 significance)
from reports.fits.noise import least_squares_ar1

#: An oscillation counts as resolved when omega exceeds this many standard errors.
OMEGA_SIGNIFICANCE = 3.0
#: ... and the record covers at least this phase (rad): half a period.
MIN_PHASE_RAD = math.pi
#: The decay rate must exceed this many standard errors to give a viscosity ...
GAMMA_SIGNIFICANCE = 2.0
#: ... and the e-folding time 1/Gamma must span at least this many sampling intervals (a mode that
#: is gone by the second sample has an undetermined rate, however small its formal error).
MIN_SAMPLES_PER_DECAY = 3.0
#: The body-force response amplitude must exceed this many standard errors.
RESPONSE_SIGNIFICANCE = 3.0
#: The fit window (module doc): skip at least this many e-folding times 1/Gamma at the start, but
#: not more than this fraction of the record (a mode slower than the record) ...
TRANSIENT_DECAY_TIMES = 0.2
TRANSIENT_RECORD_FRACTION = 0.1
#: ... and end this many e-folding times after the start ...
WINDOW_DECAY_TIMES = 6.0
#: ... the check window starts this many e-folding times later than the main one ...
CHECK_DECAY_TIMES = 0.5
#: ... and a window holds at least this many samples (else it is extended at the end). The window
#: is placed again once when the windowed fit's Gamma differs from the first by more than this fraction.
MIN_WINDOW_SAMPLES = 16
WINDOW_REPLACE_FRACTION = 0.2
NOISE_MODELS = ("ar1", "independent")
WINDOW_RULE = (f"start after max(transient_s, min({TRANSIENT_DECAY_TIMES:g}/Gamma, "
               f"{TRANSIENT_RECORD_FRACTION:g} of the record)), end {WINDOW_DECAY_TIMES:g}/Gamma "
               f"later (at least {MIN_WINDOW_SAMPLES} samples); check window starts {CHECK_DECAY_TIMES:g}/Gamma later")

POLARISATIONS = ("transverse", "longitudinal")


def _oscillator(t, q):
    g, w, a, b = q
    e = np.exp(-g * t)
    return e * (a * np.cos(w * t) + b * np.sin(w * t))


def _oscillator_jac(t, q):
    g, w, a, b = q
    e = np.exp(-g * t)
    c, s = np.cos(w * t), np.sin(w * t)
    f = e * (a * c + b * s)
    return np.column_stack([-t * f, e * t * (-a * s + b * c), e * c, e * s])


def _decay(t, q):
    return q[1] * np.exp(-q[0] * t)


def _decay_jac(t, q):
    e = np.exp(-q[0] * t)
    return np.column_stack([-t * q[1] * e, e])


def _start(t, y, w):
    """Starting (Gamma, omega, A, B): omega from the FFT peak, then a coarse (Gamma, omega) grid with
    A, B solved linearly at each node (variable projection), all vectorised."""
    span = t[-1]
    dt = span / max(len(t) - 1, 1)
    nfft = 8 * int(2 ** math.ceil(math.log2(len(t))))
    spec = np.abs(np.fft.rfft(y - 0.0, nfft))
    freqs = 2 * math.pi * np.fft.rfftfreq(nfft, dt)
    w_fft = freqs[int(np.argmax(spec))]
    step = 2 * math.pi / span
    omegas = np.unique(np.clip(w_fft + step * np.linspace(-2, 2, 21), 0.0, None))
    omegas = np.concatenate([[0.0], omegas])
    gammas = np.concatenate([[0.0], np.geomspace(0.05 / span, 60.0 / span, 48)])
    G, W = np.meshgrid(gammas, omegas, indexing="ij")
    # The grid only has to find the basin (the fit then uses every sample): ~1000 samples suffice
    # for long series; the candidate omegas come from the full FFT.
    stride = max(1, len(t) // 1000)
    t, y, w = t[::stride], y[::stride], w[::stride]
    # The sums over samples factor into (gamma x t) (t x omega) products: no (n_gamma, n_omega, n) array.
    # einsum's own loops, not BLAS: a multithreaded BLAS on a busy machine is ten times slower here.
    e = np.exp(-gammas[:, None] * t) * w
    cos, sin = np.cos(omegas[:, None] * t), np.sin(omegas[:, None] * t)
    e2 = e * e
    yw = y * w

    def dot(a, b):
        return np.einsum("gt,wt->gw", a, b)

    cc, ss, cs = dot(e2, cos * cos), dot(e2, sin * sin), dot(e2, cos * sin)
    cy, sy = dot(e * yw, cos), dot(e * yw, sin)
    det = cc * ss - cs * cs
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(det > 1e-300 * cc * ss, (ss * cy - cs * sy) / det, cy / cc)
        b = np.where(det > 1e-300 * cc * ss, (cc * sy - cs * cy) / det, 0.0)
    rss = (yw * yw).sum() - (a * cy + b * sy)
    rss = np.where(np.isfinite(rss), rss, np.inf)
    i, j = np.unravel_index(int(np.argmin(rss)), rss.shape)
    return np.array([G[i, j], W[i, j], a[i, j], b[i, j]])


def _decay_problem(fit: FitResult, tau: np.ndarray) -> str:
    """Why the fitted decay rate cannot give a viscosity ("" if it can)."""
    g, se = fit.value("gamma_1_s"), fit.error("gamma_1_s")
    if g <= 0:
        return f"the mode does not decay (Gamma = {g:.3g} 1/s): no viscosity"
    if g < GAMMA_SIGNIFICANCE * se:
        return (f"decay rate not resolved: Gamma = {g:.3g} +- {se:.3g} 1/s "
                f"(needs Gamma >= {GAMMA_SIGNIFICANCE:g} se)")
    dt = float(np.median(np.diff(tau)))
    if g * dt * MIN_SAMPLES_PER_DECAY > 1.0:
        return (f"the mode decays faster than it is sampled: 1/Gamma = {1 / g:.3g} s spans "
                f"{1 / (g * dt):.2g} sampling intervals of {dt:.3g} s (needs >= {MIN_SAMPLES_PER_DECAY:g})")
    return ""


@dataclass(frozen=True)
class RingdownResult:
    """One ring-down: the raw fit and what it means, SI units.

    ``kind`` is ``"oscillatory"`` (damped oscillator, Kelvin-Voigt reading) or ``"overdamped"``
    (pure decay, (27) reading). ``raw``: parameters gamma_1_s, omega_rad_s, A, B (or gamma_1_s,
    A). ``physical``: nu_m2_s (transverse) or nu_plus_lambda_m2_s (longitudinal), and for the
    oscillatory kind phase_speed_m_s (omega/k) and elastic_speed_m_s (sqrt(omega^2+Gamma^2)/k).
    Both on the fit window, with the total error as ``stderr`` and the statistical error, the
    window spread and whether it was folded in per parameter (``FitResult.stat_stderr`` ...).
    ``window``: the fitted window (t_start_s, t_end_s, n_samples), the check window's start
    (t_check_start_s) and the rule in words.
    """

    kind: str
    polarisation: str
    k_1_m: float
    criterion: str
    raw: FitResult
    physical: FitResult
    oscillator: FitResult
    decay: FitResult | None
    notes: tuple = field(default_factory=tuple)
    window: dict = field(default_factory=dict)

    @property
    def meaningful(self) -> bool:
        return self.physical.meaningful

    def to_json(self) -> dict:
        return {"kind": self.kind, "polarisation": self.polarisation, "k_1_m": self.k_1_m,
                "criterion": self.criterion, "raw": self.raw.to_json(), "physical": self.physical.to_json(),
                "window": dict(self.window), "notes": list(self.notes)}


_OSC_NAMES, _OSC_UNITS = ("gamma_1_s", "omega_rad_s", "A", "B"), ("1/s", "rad/s", "", "")
_DEC_NAMES, _DEC_UNITS = ("gamma_1_s", "A"), ("1/s", "")
_MODEL_OSC = "damped oscillator e^{-Gamma t}(A cos wt + B sin wt)"
_MODEL_DEC = "pure decay A e^{-Gamma t} (mode of (27))"
_UNUSABLE = "the ring-down is not usable (no decay recorded)"


def _resolved(osc: FitResult, span_s: float) -> bool:
    """The module doc's oscillation criterion."""
    return (osc.meaningful and osc.value("omega_rad_s") > 0
            and significance(osc, "omega_rad_s") >= OMEGA_SIGNIFICANCE
            and osc.value("omega_rad_s") * span_s >= MIN_PHASE_RAD)


def _decay_start(tau, y):
    """Starting (Gamma, A) of the pure decay: a log-linear fit of the part with the first sample's sign."""
    pos = np.isfinite(y) & (y * y[0] > 0)
    if pos.sum() >= 2:
        slope, icpt = np.polyfit(tau[pos], np.log(np.abs(y[pos])), 1)
        return np.array([-slope, math.copysign(math.exp(icpt), y[0])])
    return np.array([1.0 / tau[-1] if tau[-1] > 0 else 1.0, y[0]])


def _fit_models(tau, y, sigma, fitter, kind: str | None = None, p0: dict | None = None):
    """(kind, oscillator fit, decay fit or None) on one window. ``kind`` None: decided by the module
    doc's criterion; given: only that model is fitted (the check window must fit what the main did).
    ``p0``: starting values per model (else the grid / the log-linear fit)."""
    p0 = p0 or {}
    span = float(tau[-1] - tau[0])
    osc = not_meaningful(_MODEL_OSC, _OSC_NAMES, _OSC_UNITS, len(tau), "not fitted (pure decay chosen)")
    if kind in (None, "oscillatory"):
        if "oscillatory" in p0:
            q = p0["oscillatory"]
        else:
            w = np.ones_like(y) if sigma is None else 1.0 / np.where(np.isfinite(sigma), sigma, np.inf)
            q = _start(tau, y, w)
            if q[1] == 0.0:  # the grid prefers no oscillation: start LM at a small omega, not at the degenerate 0
                q[1] = 0.5 * math.pi / tau[-1]
        osc = fitter(_oscillator, _oscillator_jac, tau, y, q, _OSC_NAMES, _OSC_UNITS, sigma,
                     FitOptions(model_name=_MODEL_OSC, max_nfev=300))
        if kind == "oscillatory" or _resolved(osc, span):
            return "oscillatory", osc, None
    q = p0.get("overdamped", _decay_start(tau, y))
    dec = fitter(_decay, _decay_jac, tau, y, q, _DEC_NAMES, _DEC_UNITS, sigma, FitOptions(model_name=_MODEL_DEC))
    return "overdamped", osc, dec


def _window(tau, gamma: float, transient_s: float | None, start_shift: float = 0.0) -> np.ndarray:
    """Boolean mask of the fit window (module doc's rule); ``start_shift`` in e-folding times delays
    the start (the check window)."""
    span = float(tau[-1] - tau[0])
    skip = max(float(transient_s or 0.0), min(TRANSIENT_DECAY_TIMES / gamma, TRANSIENT_RECORD_FRACTION * span))
    start = tau[0] + skip + start_shift / gamma
    end = tau[0] + skip + WINDOW_DECAY_TIMES / gamma
    mask = (tau >= start) & (tau <= end)
    if mask.sum() < MIN_WINDOW_SAMPLES:
        # Too fast a decay for the rule: extend the end; too late a start: the last samples.
        first = min(int(np.searchsorted(tau, start)), len(tau) - MIN_WINDOW_SAMPLES)
        mask = np.zeros(len(tau), bool)
        mask[max(first, 0):max(first, 0) + MIN_WINDOW_SAMPLES] = True
    return mask


def fit_ringdown(t_s, amplitude, k_1_m: float, sigma=None, polarisation: str = "transverse",
                 steady: bool = True, *, noise: str = "ar1", transient_s: float | None = None) -> RingdownResult:
    """Fit one mode's ring-down (see module doc for the model, the oscillatory/overdamped rule, the
    window and the errors).

    ``t_s`` (s, increasing), ``amplitude`` (any unit), ``sigma`` its standard errors or None,
    ``k_1_m`` the wavenumber (1/m, > 0). ``steady=False`` (e.g. the box was not at rest before the
    mode was set, or the mode grew) gives a not-meaningful result. ``noise``: ``"ar1"`` (default;
    errors AR(1) in the sample index) or ``"independent"`` (the plain fit). ``transient_s`` (s): a
    start-up interval the caller knows the mode is not yet free (e.g. a few binary collision times);
    the window skips at least this much.
    """
    t, y, k, sigma = _ringdown_inputs(t_s, amplitude, k_1_m, sigma, polarisation, noise, transient_s)
    nu_name = "nu_m2_s" if polarisation == "transverse" else "nu_plus_lambda_m2_s"
    tau = t - t[0] if len(t) else t
    crit = (f"oscillatory if omega >= {OMEGA_SIGNIFICANCE:g} standard errors and omega*(t_end - t_0) >= pi "
            "(half a period seen); else pure decay")
    if not (len(t) >= MIN_WINDOW_SAMPLES and np.all(np.isfinite(y)) and steady):
        reason = _UNUSABLE if not steady else (
            "NaN in the data" if not np.all(np.isfinite(y)) else f"too few points: {len(t)} (need {MIN_WINDOW_SAMPLES})")
        osc = not_meaningful(_MODEL_OSC, _OSC_NAMES, _OSC_UNITS, len(t), reason)
        dec = not_meaningful(_MODEL_DEC, _DEC_NAMES, _DEC_UNITS, len(t), reason)
        phys = not_meaningful("(27) reading: nu = Gamma/k^2", (nu_name,), ("m^2/s",), len(t), reason)
        return RingdownResult("overdamped", polarisation, k, crit, dec, phys, osc, dec)
    fitter = least_squares_ar1 if noise == "ar1" else least_squares
    # 1. The whole record with independent errors: the decay rate that places the window.
    kind, osc, dec = _fit_models(tau, y, sigma, least_squares)
    first = osc if kind == "oscillatory" else dec
    window: dict = {"rule": WINDOW_RULE}
    mask = np.ones(len(tau), bool)
    if first.meaningful and first.value("gamma_1_s") > 0:
        kind, osc, dec, mask = _windowed_fit(tau, y, sigma, fitter, transient_s, kind, osc, dec, first)
        window.update(t_start_s=float(t[mask][0]), t_end_s=float(t[mask][-1]), n_samples=int(mask.sum()))
    raw = osc if kind == "oscillatory" else dec
    if raw.meaningful and _decay_problem(raw, tau[mask]):
        raw = not_meaningful(raw.model, raw.names, raw.units, raw.n_points, _decay_problem(raw, tau[mask]))
    if not raw.meaningful:
        if kind == "oscillatory":
            phys = not_meaningful("Kelvin-Voigt reading", (nu_name, "phase_speed_m_s", "elastic_speed_m_s"),
                                  ("m^2/s", "m/s", "m/s"), raw.n_points, raw.reason)
        else:
            phys = not_meaningful("(27) reading: nu = Gamma/k^2", (nu_name,), ("m^2/s",), raw.n_points, raw.reason)
        return RingdownResult(kind, polarisation, k, crit, raw, phys, osc, dec if kind == "overdamped" else None,
                              (), window)
    phys = _reading(raw, kind, k, nu_name)
    raw, phys, window["t_check_start_s"] = _window_check(t, tau, y, sigma, fitter, transient_s, mask, kind, raw,
                                                          phys, k, nu_name)
    if kind == "oscillatory":
        osc = raw
    else:
        dec = raw
    return RingdownResult(kind, polarisation, k, crit, raw, phys, osc, dec if kind == "overdamped" else None, (),
                          window)


def _ringdown_inputs(t_s, amplitude, k_1_m, sigma, polarisation: str, noise: str, transient_s):
    """The checked inputs of :func:`fit_ringdown`: (t, amplitude, k, sigma); one-line errors otherwise."""
    t = as_1d("t_s", t_s)
    y = as_1d("amplitude", amplitude, len(t))
    check_finite_abscissa("t_s", t)
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise ReportInputError("t_s: not strictly increasing; times must increase")
    k = positive("k_1_m", k_1_m, "1/m")
    sigma = check_sigma(sigma, len(t))
    if polarisation not in POLARISATIONS:
        raise ReportInputError(f"polarisation = {polarisation!r}: must be one of {', '.join(POLARISATIONS)}")
    if noise not in NOISE_MODELS:
        raise ReportInputError(f"noise = {noise!r}: must be one of {', '.join(NOISE_MODELS)}")
    if transient_s is not None and not (math.isfinite(float(transient_s)) and float(transient_s) >= 0):
        raise ReportInputError(f"transient_s = {transient_s!r}: must be a finite time >= 0 (s)")
    return t, y, k, sigma


def _windowed_fit(tau, y, sigma, fitter, transient_s, kind, osc, dec, first):
    """Step 2 of :func:`fit_ringdown`: the window from the whole record's rate, fitted with the noise
    model; once more if its own rate moves it. The windowed fit decides the kind again (with honest
    errors), from the whole record's fits; an oscillator that did not even fit the whole record is
    not tried on a part of it. Returns (kind, osc, dec, the window's mask)."""
    p0 = {m: f.values for m, f in (("oscillatory", osc), ("overdamped", dec)) if f is not None and f.meaningful}
    hint = None if osc.meaningful else "overdamped"
    for _ in range(2):
        mask = _window(tau, first.value("gamma_1_s"), transient_s)
        kind, osc, dec = _fit_models(tau[mask], y[mask], None if sigma is None else sigma[mask], fitter,
                                     kind=hint, p0=p0)
        main = osc if kind == "oscillatory" else dec
        if not (main.meaningful and main.value("gamma_1_s") > 0):
            break
        moved = abs(main.value("gamma_1_s") / first.value("gamma_1_s") - 1.0) > WINDOW_REPLACE_FRACTION
        first, p0, hint = main, {kind: main.values}, kind
        if not moved:
            break
    return kind, osc, dec, mask


def _window_check(t, tau, y, sigma, fitter, transient_s, mask, kind: str, raw: FitResult, phys: FitResult,
                  k: float, nu_name: str) -> tuple[FitResult, FitResult, float | None]:
    """Step 3 of :func:`fit_ringdown`: the same fit started CHECK_DECAY_TIMES e-folding times later,
    its spread folded into the errors (or a note that it could not be made). Returns (raw, physical,
    the check window's start in s or None)."""
    check = _window(tau, raw.value("gamma_1_s"), transient_s, CHECK_DECAY_TIMES) & mask
    label = f"start {CHECK_DECAY_TIMES:g}/Gamma later"
    if check.sum() < MIN_WINDOW_SAMPLES:
        note = f"window check ({label}) not available: fewer than {MIN_WINDOW_SAMPLES} samples left"
        return replace(raw, notes=raw.notes + (note,)), replace(phys, notes=phys.notes + (note,)), None
    _, osc_b, dec_b = _fit_models(tau[check], y[check], None if sigma is None else sigma[check], fitter,
                                  kind=kind, p0={kind: raw.values})
    raw_b = osc_b if kind == "oscillatory" else dec_b
    phys_b = _reading(raw_b, kind, k, nu_name) if raw_b.meaningful else raw_b
    return (fold_window_spread(raw, raw_b, label), fold_window_spread(phys, phys_b, label), float(t[check][0]))


def _reading(raw: FitResult, kind: str, k: float, nu_name: str) -> FitResult:
    """The physical parameters of a meaningful raw fit: Kelvin-Voigt (oscillatory) or (27) (overdamped)."""
    if kind == "oscillatory":
        return derive(raw, lambda q: np.array([2 * q[0] / k**2, q[1] / k, math.hypot(q[0], q[1]) / k]),
                      lambda q: np.array([[2 / k**2, 0, 0, 0], [0, 1 / k, 0, 0],
                                          [q[0] / (k * math.hypot(q[0], q[1])),
                                           q[1] / (k * math.hypot(q[0], q[1])), 0, 0]]),
                      (nu_name, "phase_speed_m_s", "elastic_speed_m_s"), ("m^2/s", "m/s", "m/s"),
                      model="Kelvin-Voigt reading: nu = 2 Gamma/k^2, c = omega/k",
                      notes=("the elastic wave speed has no counterpart in the paper's model (27)",))
    return derive(raw, lambda q: np.array([q[0] / k**2]), lambda q: np.array([[1 / k**2, 0.0]]),
                  (nu_name,), ("m^2/s",), model="(27) reading: nu = Gamma/k^2")


# --------------------------------------------------------------------------------------------------
# Rates at several wavenumbers
# --------------------------------------------------------------------------------------------------
#: The Kelvin-Voigt factor: a mode of a solid rho u_tt = G u_xx + rho D(k) u_xt decays at
#: Gamma = D(k)/2, where the first-order models (27) and (22), v_t = -D(k) v, decay at D(k). One
#: factor for every prediction of a reading, local (D = nu k^2) or nonlocal (D = sigma(k), the
#: symbol of (22)): the measured rates are turned into nu(k) = Gamma/(factor k^2) once, and every
#: prediction into the same nu space.
READING_FACTORS = {"kelvin_voigt": 0.5, "overdamped": 1.0}


@dataclass(frozen=True)
class RateComparison:
    """Damping rates Gamma(k) (1/s) against the local (27) and the nonlocal (22) model: nu(k).

    ``factor``: Gamma = factor * D(k), 1/2 for the Kelvin-Voigt reading, 1 for (27)
    (``READING_FACTORS``), applied alike to both models. ``nu_m2_s``/``nu_se_m2_s``: per mode
    nu(k) = Gamma/(factor k^2) and its error. ``nonlocal_nu_m2_s``: the nonlocal model's
    nu(k) = sigma(k)/k^2 (None without its rates); as k -> 0 it tends to the kernel's nu.
    ``fit``: the local model, one constant nu over all modes (weighted; chi2 per dof says whether
    one constant describes them). ``nonlocal_fit``: the nonlocal shape with a free scale,
    nu(k) = scale * sigma(k)/k^2 (dimensionless ``scale``; 1 if the kernel were exact).
    ``chi2_per_dof_local``/``chi2_per_dof_nonlocal``: of those two one-parameter fits (dof = modes - 1;
    None with one mode). ``ratio_local``: nu(k)/nu_kernel, ``ratio_nonlocal``: nu(k)/(sigma(k)/k^2)
    per k; ``chi2_local``/``chi2_nonlocal``: sum(((nu(k) - predicted)/se)^2) with the kernel's own
    numbers, no parameter fitted (dof = modes). ``preferred``: which one-parameter model has the
    lower chi2 per dof, in words (or why neither can be named).
    """

    k_1_m: np.ndarray
    gamma_1_s: np.ndarray
    gamma_se_1_s: np.ndarray
    factor: float
    fit: FitResult
    ratio_local: np.ndarray | None
    ratio_nonlocal: np.ndarray | None
    chi2_local: float | None
    chi2_nonlocal: float | None
    nu_m2_s: np.ndarray | None = None
    nu_se_m2_s: np.ndarray | None = None
    nonlocal_nu_m2_s: np.ndarray | None = None
    nonlocal_fit: FitResult | None = None
    chi2_per_dof_local: float | None = None
    chi2_per_dof_nonlocal: float | None = None
    preferred: str = ""

    def to_json(self) -> dict:
        def arr(a):
            return None if a is None else [float(v) if math.isfinite(v) else None for v in np.asarray(a, float)]
        return {"factor": self.factor, "k_1_m": arr(self.k_1_m), "gamma_1_s": arr(self.gamma_1_s),
                "gamma_se_1_s": arr(self.gamma_se_1_s), "nu_m2_s": arr(self.nu_m2_s),
                "nu_se_m2_s": arr(self.nu_se_m2_s), "nonlocal_nu_m2_s": arr(self.nonlocal_nu_m2_s),
                "ratio_to_local_kernel": arr(self.ratio_local), "ratio_to_nonlocal_kernel": arr(self.ratio_nonlocal),
                "chi2_local_kernel": self.chi2_local, "chi2_nonlocal_kernel": self.chi2_nonlocal,
                "local_fit": self.fit.to_json(),
                "nonlocal_fit": None if self.nonlocal_fit is None else self.nonlocal_fit.to_json(),
                "chi2_per_dof_local": self.chi2_per_dof_local, "chi2_per_dof_nonlocal": self.chi2_per_dof_nonlocal,
                "preferred": self.preferred}


def rates_vs_wavenumber(k_1_m, gamma_1_s, gamma_se_1_s, reading: str = "kelvin_voigt",
                        nu_kernel_m2_s: float | None = None, nonlocal_rates_1_s=None) -> RateComparison:
    """nu(k) of the measured modes against the local (27) and the nonlocal (22) model.

    ``reading``: ``"kelvin_voigt"`` (Gamma = D(k)/2, oscillating modes) or ``"overdamped"``
    (Gamma = D(k), (27)). ``nu_kernel_m2_s``: the kernel's nu (or nu + lambda) to compare with;
    ``nonlocal_rates_1_s``: the decay rates sigma(k) (1/s) of the nonlocal model (22) itself, a
    first-order model like (27) (``continuum.nonlocal_model.decay_rates``), at the same k: the
    reading's factor is applied here, to it as to the local nu k^2.
    """
    k = as_1d("k_1_m", k_1_m)
    g = as_1d("gamma_1_s", gamma_1_s, len(k))
    se = as_1d("gamma_se_1_s", gamma_se_1_s, len(k))
    check_finite_abscissa("k_1_m", k)
    if np.any(k <= 0):
        raise ReportInputError(f"k_1_m: min {k.min()!r}; wavenumbers must be > 0 (1/m)")
    if reading not in READING_FACTORS:
        raise ReportInputError(f"reading = {reading!r}: must be one of {', '.join(READING_FACTORS)}")
    c = READING_FACTORS[reading]
    nu, nu_se = g / (c * k**2), se / (c * k**2)
    fit = linear_least_squares(np.ones((len(k), 1)), nu, ("nu_m2_s",), ("m^2/s",), sigma=nu_se,
                               model_name=f"local (27): one nu over {len(k)} wavenumbers, Gamma = {c:g} nu k^2")
    ratio_l = chi_l = ratio_n = chi_n = nl_nu = nl_fit = None
    if nu_kernel_m2_s is not None:
        ratio_l = nu / float(nu_kernel_m2_s)
        chi_l = float(np.sum(((nu - float(nu_kernel_m2_s)) / nu_se) ** 2))
    if nonlocal_rates_1_s is not None:
        nl_nu = as_1d("nonlocal_rates_1_s", nonlocal_rates_1_s, len(k)) / k**2
        ratio_n = nu / nl_nu
        chi_n = float(np.sum(((nu - nl_nu) / nu_se) ** 2))
        nl_fit = linear_least_squares(nl_nu[:, None], nu, ("scale",), ("",), sigma=nu_se,
                                      model_name="nonlocal (22): nu(k) = scale sigma(k)/k^2")
    per_dof = lambda f: f.reduced_chi2 if f is not None and f.meaningful and f.dof > 0 else None  # noqa: E731
    chi_pl, chi_pn = per_dof(fit), per_dof(nl_fit)
    return RateComparison(k, g, se, c, fit, ratio_l, ratio_n, chi_l, chi_n, nu, nu_se, nl_nu, nl_fit, chi_pl, chi_pn,
                          _preferred(chi_pl, chi_pn, len(k)))


def _preferred(local: float | None, nonlocal_: float | None, n_modes: int) -> str:
    if n_modes < 2:
        return "one mode: no shape of nu(k) to compare"
    if nonlocal_ is None or local is None:
        return "no nonlocal rates given: only the local model was fitted"
    if local == nonlocal_:
        return f"local (27) and nonlocal (22) describe the modes equally (chi2/dof {local:.3g})"
    better, worse = ("nonlocal (22)", "local (27)") if nonlocal_ < local else ("local (27)", "nonlocal (22)")
    return (f"{better} describes the modes' nu(k) better: chi2/dof {min(local, nonlocal_):.3g} against "
            f"{max(local, nonlocal_):.3g} for {worse} ({n_modes - 1} dof each)")


# --------------------------------------------------------------------------------------------------
# Cosine body force on an unjammed packing
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BodyForceResult:
    """Steady response to f = F cos(kz) (m/s^2): ``profile`` fits u = U cos kz + V sin kz + u0 (m/s);
    ``physical``: nu_eff_m2_s = F/(U k^2), the strain-rate amplitude strain_rate_amplitude_1_s = U k,
    and the phase ratio V/U (0 when steady and symmetric). An amplitude-dependent effective viscosity."""

    force_amplitude_m_s2: float
    k_1_m: float
    profile: FitResult
    physical: FitResult

    @property
    def meaningful(self) -> bool:
        return self.physical.meaningful


def body_force_viscosity(z_m, u_m_s, k_1_m: float, force_amplitude_m_s2: float, sigma=None,
                         steady: bool = True) -> BodyForceResult:
    """nu_eff from the steady profile u(z) = F/(nu_eff k^2) cos kz (module doc).

    ``z_m`` positions (m) along the wave vector, ``u_m_s`` the CG velocity along the force (m/s),
    ``sigma`` its errors, ``force_amplitude_m_s2`` F (> 0; per unit mass: the force per particle over
    its mass). Not meaningful if the caller flags the flow as not steady, or the cosine response is
    not resolved (U < 3 standard errors) or has the wrong sign (U <= 0).
    """
    z = as_1d("z_m", z_m)
    u = as_1d("u_m_s", u_m_s, len(z))
    check_finite_abscissa("z_m", z)
    k = positive("k_1_m", k_1_m, "1/m")
    F = positive("force_amplitude_m_s2", force_amplitude_m_s2, "m/s^2")
    design = np.column_stack([np.cos(k * z), np.sin(k * z), np.ones_like(z)])
    prof = linear_least_squares(design, u, ("U_m_s", "V_m_s", "u0_m_s"), ("m/s", "m/s", "m/s"), sigma=sigma,
                                model_name="u = U cos kz + V sin kz + u0", steady=steady)
    names, units = ("nu_eff_m2_s", "strain_rate_amplitude_1_s", "phase_ratio"), ("m^2/s", "1/s", "")
    model = f"amplitude-dependent effective viscosity nu_eff = F/(U k^2) at F = {F:g} m/s^2"
    if prof.meaningful and (prof.value("U_m_s") <= 0 or significance(prof, "U_m_s") < RESPONSE_SIGNIFICANCE):
        why = (f"cosine response U = {prof.value('U_m_s'):.3g} +- {prof.error('U_m_s'):.3g} m/s is not resolved "
               f"(needs U > 0 and U >= {RESPONSE_SIGNIFICANCE:g} standard errors)")
        return BodyForceResult(F, k, prof, not_meaningful(model, names, units, prof.n_points, why))
    phys = derive(prof, lambda q: np.array([F / (q[0] * k * k), q[0] * k, q[1] / q[0]]),
                  lambda q: np.array([[-F / (q[0] ** 2 * k * k), 0, 0], [k, 0, 0], [-q[1] / q[0] ** 2, 1 / q[0], 0]]),
                  names, units, model=model,
                  notes=("depends on the driving amplitude: report with force_amplitude_m_s2 and the strain rate",))
    return BodyForceResult(F, k, prof, phys)


def effective_viscosity_table(results: Sequence[BodyForceResult]) -> list[dict]:
    """Rows (F, strain-rate amplitude, nu_eff +- se, meaningful, reason) sorted by F, for the page."""
    rows = []
    for r in sorted(results, key=lambda r: r.force_amplitude_m_s2):
        ok = r.physical.meaningful
        rows.append({"force_amplitude_m_s2": r.force_amplitude_m_s2,
                     "strain_rate_amplitude_1_s": r.physical.value("strain_rate_amplitude_1_s") if ok else None,
                     "nu_eff_m2_s": r.physical.value("nu_eff_m2_s") if ok else None,
                     "nu_eff_se_m2_s": r.physical.error("nu_eff_m2_s") if ok else None,
                     "meaningful": ok, "reason": r.physical.reason})
    return rows
