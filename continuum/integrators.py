"""Time integrators, blow-up detection and the direct steady solve.

A *system* supplies

- ``stage(out, c0, u0, c1, u, t, dt)``: out = c0 u0 + c1 (u + dt F(t, u)) (held nodes stay put);
- ``imex_split()``: (L, N) with F(t, u) = L u + N(t, u) on the flat vector of node values, L the
  stiff diffusion (a scipy.sparse matrix, or an operator with ``factor(c, dt)`` returning a solver
  of (c I - dt L) x = b), N the rest (advection, frame and body forces, pressure);
- ``flat(u)`` / ``unflat(x, out)``: node values <-> the state array;
- ``norm(u)``: the velocity L2 norm (sqrt of twice the kinetic energy per unit mass);
- ``forcing_norm(t)``: the L2 norm of the body force field, the most the forcing can add to
  d norm/dt when the rest of F is dissipative.

Integrators (``INTEGRATORS``):
``euler``  forward Euler, the paper's scheme (first order);
``ssprk3`` the three-stage strong-stability-preserving Runge-Kutta of Shu & Osher (third order;
           real-axis stability interval [-2.51, 0], imaginary interval sqrt(3));
``imex``   SBDF2: (3/2 I - dt L) u^{n+1} = 2u^n - u^{n-1}/2 + dt (2 N^n - N^{n-1}), second order, the
           two factorisations (IMEX Euler for the first step, SBDF2 after: sparse LU, or fast
           diagonalisation for the 2D systems' separable L) made once and reused for every step.

Blow-up detection (every ``check_every`` steps): a non-finite value raises ContinuumRunError with
the step and time; a norm above ``growth_factor`` times what the initial data and the forcing can
supply, B(t) = |v(0)| + Int_0^t |f| dt, is *growth*: with ``on_growth='raise'`` it is a blow-up
(ContinuumRunError), with ``'report'`` the run stops with verdict ``grows`` and the measured growth
rate, with ``'continue'`` it runs on (to measure a rate; non-finite values still raise).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from continuum.errors import ContinuumInputError, ContinuumRunError

INTEGRATORS = ("euler", "ssprk3", "imex")
# Stability intervals of the explicit schemes: real axis [-REAL_STABILITY, 0], imaginary axis.
REAL_STABILITY = {"euler": 2.0, "ssprk3": 2.5127453266183286}
IMAG_STABILITY = {"euler": 0.0, "ssprk3": math.sqrt(3.0)}


def check_integrator(name: str) -> str:
    if name not in INTEGRATORS:
        raise ContinuumInputError(f"integrator = {name!r}: must be one of {', '.join(INTEGRATORS)}")
    return name


@dataclass
class RunResult:
    """What a time integration did. ``growth_rate`` (1/s) is the slope of ln|v| over the second
    half of the monitored samples; ``verdict`` is 'ok' or 'grows'."""

    u: np.ndarray
    t: float
    n_steps: int
    dt: float
    integrator: str
    verdict: str
    times: np.ndarray
    norms: np.ndarray
    growth_rate: float | None
    wall_time_s: float
    message: str = ""
    extras: dict = field(default_factory=dict)


def fitted_rate(times, norms, start_fraction: float = 0.5) -> float | None:
    """Least-squares slope of ln(norm) against t over the samples after ``start_fraction`` of the run."""
    times, norms = np.asarray(times), np.asarray(norms)
    if len(times) < 3 or times[-1] <= times[0]:
        return None
    t0 = times[0] + start_fraction * (times[-1] - times[0])
    sel = (times >= t0) & (norms > 0) & np.isfinite(norms)
    if sel.sum() < 2:
        return None
    t, y = times[sel], np.log(norms[sel])
    # Rescale time before the fit: with extreme coefficients (nu ~ 1e300) the step is ~1e-300 s and
    # a least-squares fit on raw times underflows; a rate that is not finite is no rate.
    span = float(t[-1] - t[0])
    if not (span > 0 and np.isfinite(span)) or not np.all(np.isfinite(y)):
        return None
    slope = np.polyfit((t - t[0]) / span, y, 1)[0] / span
    return float(slope) if np.isfinite(slope) else None


def factor(L, c: float, dt: float):
    """A solver of (c I - dt L) x = b: L's own ``factor`` if it has one (fast diagonalisation of a
    separable operator), else a sparse LU (scipy.sparse.linalg.splu), made once and reused."""
    if hasattr(L, "factor"):
        return L.factor(c, dt)
    n = L.shape[0]
    return spla.splu((c * sp.identity(n, format="csc") - dt * L).tocsc()).solve


class _Imex:
    """SBDF2 with IMEX Euler as its first step; both factorisations made once and reused."""

    def __init__(self, system, dt):
        self.system = system
        self.L, self.N = system.imex_split()
        self.first = factor(self.L, 1.0, dt)
        self.bdf2 = factor(self.L, 1.5, dt)
        self.prev = None  # (x^{n-1}, N^{n-1})

    def step(self, u, t, dt):
        x = self.system.flat(u)
        if np.may_share_memory(x, u):
            # x becomes x^{n-1} of the next step while u is overwritten below: it must not be a view
            # of u (with a view, SBDF2 turned into implicit Euler at dt/1.5: the run reached 2/3 of t)
            x = x.copy()
        nx = self.N(t, x)
        if self.prev is None:
            new = self.first(x + dt * nx)
        else:
            xp, np_ = self.prev
            new = self.bdf2(2.0 * x - 0.5 * xp + dt * (2.0 * nx - np_))
        self.prev = (x, nx)
        self.system.unflat(new, u)
        return u


def integrate(system, u0: np.ndarray, dt: float, n_steps: int, integrator: str = "ssprk3", t0: float = 0.0,
              check_every: int | None = None, growth_factor: float = 10.0, on_growth: str = "raise",
              observer=None) -> RunResult:
    """Advance ``u0`` by ``n_steps`` steps of ``dt`` (s). See the module docstring for detection.

    ``observer(u, t)``: called after every step with the state (padded, not to be kept: it is
    overwritten by the next step) and its time, e.g. to accumulate a time average."""
    check_integrator(integrator)
    if not (dt > 0 and math.isfinite(dt)):
        raise ContinuumInputError(f"dt = {dt!r}: must be a positive finite time step (s)")
    if on_growth not in ("raise", "report", "continue"):
        raise ContinuumInputError(f"on_growth = {on_growth!r}: must be raise, report or continue")
    check_every = check_every or max(1, n_steps // 400)
    u = u0.copy()
    work = [np.empty_like(u), np.empty_like(u)]
    imex = _Imex(system, dt) if integrator == "imex" else None
    n0 = system.norm(u)
    supplied = n0
    times, norms = [t0], [n0]
    verdict, message = "ok", ""
    wall0 = time.perf_counter()
    t = t0
    step = 0
    for step in range(1, n_steps + 1):
        supplied += dt * system.forcing_norm(t)
        if integrator == "euler":
            system.stage(work[0], 0.0, u, 1.0, u, t, dt)
            u, work[0] = work[0], u
        elif integrator == "ssprk3":
            a, b = work
            system.stage(a, 0.0, u, 1.0, u, t, dt)
            system.stage(b, 0.75, u, 0.25, a, t + dt, dt)
            system.stage(a, 1.0 / 3.0, u, 2.0 / 3.0, b, t + 0.5 * dt, dt)
            u, work[0] = a, u
        else:
            imex.step(u, t, dt)
        t = t0 + step * dt
        if observer is not None:
            observer(u, t)
        if step % check_every == 0 or step == n_steps:
            nrm = system.norm(u)
            if not math.isfinite(nrm):
                raise ContinuumRunError(f"blow-up: non-finite values at step {step}, t = {t:.6g} s "
                                        f"({integrator}, dt = {dt:.6g} s)")
            times.append(t)
            norms.append(nrm)
            if nrm > growth_factor * supplied + 1e-300 and on_growth != "continue":
                rate = fitted_rate(times, norms)
                message = (f"the velocity norm grew from {n0:.4g} to {nrm:.4g} by step {step} (t = {t:.6g} s), "
                           f"beyond {growth_factor:g} x the {supplied:.4g} that the initial data and the "
                           f"forcing can supply; measured growth rate {rate if rate is not None else float('nan'):.4g} 1/s")
                if on_growth == "raise":
                    raise ContinuumRunError(f"blow-up: {message} ({integrator}, dt = {dt:.6g} s)")
                verdict = "grows"
                break
    wall = time.perf_counter() - wall0
    times_a, norms_a = np.array(times), np.array(norms)
    rate = fitted_rate(times_a, norms_a)
    if verdict == "ok" and on_growth == "continue" and norms_a[-1] > growth_factor * supplied:
        verdict = "grows"
    return RunResult(u, t, step if n_steps else 0, dt, integrator, verdict, times_a, norms_a, rate, wall, message)


def steady_solve(A: sp.spmatrix, rhs: np.ndarray, held: np.ndarray, held_values: np.ndarray) -> np.ndarray:
    """Solve A u + rhs = 0 on the free nodes with u = held_values on the held ones (direct sparse LU)."""
    held = np.asarray(held, dtype=bool).ravel()
    M = (sp.diags((~held).astype(float)) @ A + sp.diags(held.astype(float))).tocsc()
    b = np.where(held, np.asarray(held_values, dtype=float).ravel(), -np.asarray(rhs, dtype=float).ravel())
    try:
        u = spla.spsolve(M, b)
    except RuntimeError as exc:  # pragma: no cover - singular factor
        raise ContinuumRunError(f"steady solve failed: {exc}") from None
    if not np.all(np.isfinite(u)):
        raise ContinuumRunError("steady solve failed: the operator is singular (no unique steady state)")
    return u


class AffineSystem:
    """u_t = A u + b + f(t) on a flat vector (1D and radial problems); A has zero held rows.

    ``weights``: quadrature weights for the L2 norm (dx, or 2 pi r dr); ``forcing``: a callable of t
    returning the body-force array (zero at held nodes), or None.
    """

    def __init__(self, A: sp.spmatrix, b: np.ndarray, held: np.ndarray, weights: np.ndarray, forcing=None):
        self.A = A.tocsr()
        self.held = np.asarray(held, dtype=bool)
        self.b = np.where(self.held, 0.0, b)
        self.weights = weights
        self.forcing = forcing

    def _f(self, t):
        if self.forcing is None:
            return 0.0
        return np.where(self.held, 0.0, self.forcing(t))

    def rate(self, t, u):
        return self.A @ u + self.b + self._f(t)

    def stage(self, out, c0, u0, c1, u, t, dt):
        out[:] = c0 * u0 + c1 * (u + dt * self.rate(t, u))

    def imex_split(self):
        return self.A, lambda t, x: self.b + self._f(t)

    def flat(self, u):
        return u

    def unflat(self, x, out):
        out[:] = x

    def norm(self, u):
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.sqrt(np.sum(self.weights * u * u)))

    def forcing_norm(self, t):
        f = self.b + self._f(t)
        return float(np.sqrt(np.sum(self.weights * f * f)))
