"""The cheapest solver for a requested accuracy (``dcw solve --tol``): error models per problem.

Each rule predicts the relative max-norm error of a run from its grid, integrator and step, and
picks the cheapest run whose predicted error is at most ``tol``. The rules are derived below and
checked against measured errors by ``benchmarks/work_precision_continuum.py`` (and the tests).

**tube, inclined** (the steady problems (28)-(31) and (32)-(37)). The three-point radial and
ghost-node operators reproduce the steady solutions (31) and (37) at the nodes to round-off on
every grid (they are parabolas, for which the stencils are exact), so what the grid costs is the
profile between the nodes: for u with constant u'' the piecewise-linear interpolant on spacing h
is off by h^2 |u''| / 8 at mid-cell, and nowhere more. Relative to max |u|:

    E(n) = h^2 |u''| / (8 max|u|) + 0.2 n^2 eps,   h = L / (n - 1),

with u'' = g / (2 nu) and L = R (tube; max|u| = |w(0)| = w_inf + g R^2 / (4 nu) under (29)), and
u'' = -g sin(theta) / nu, L = h the depth (inclined; max|u| = u(h) = u_inf (k h + 1) - g sin(theta) h^2 / (2 nu)).
the last term bounding the direct solve's nodal round-off, which follows the condition number ~n^2
of the second-difference operator (eps = 2.2e-16; measured for n = 1e3 ... 1e5: 0.02-0.1 n^2 eps on
the tube, ~1e-3 n^2 eps on the inclined plane).
The rule: the fewest nodes with E(n) <= tol (from n = ceil(L sqrt(|u''| / (8 tol max|u|))) + 1,
at least 3; a tol below the minimum of E is refused), solved by the direct ``steady`` solve: time marching to steady reaches the same nodal
values (its fixed point is the same) at 10^2-10^3 times the cost on every grid of the diagrams.
A time-marching integrator asked for explicitly gets the same grid (its error at the default
t_end, e^-30 of the slowest mode, adds ~1e-13). A tol below the minimum of E (~1e-9) is refused.

**shear_wave** (the 1D local model (27), a sinusoidal mode). The discrete mode stays a mode: on
n periodic points (h = L / n) it decays at sigma_h = c (4 / h^2) sin^2(k h / 2) (c = nu, or
nu + lam for the longitudinal one) instead of sigma = c k^2, and each step multiplies its amplitude
by the integrator's factor at z = sigma_h dt: 1 - z (euler), 1 - z + z^2/2 - z^3/6 (ssprk3), and for
imex the SBDF2 recurrence (3/2 + z) a_{m+1} = 2 a_m - a_{m-1} / 2 after the IMEX-Euler first step
a_1 = a_0 / (1 + z). The relative max-norm error at t_end is then exactly |a_N - e^{-sigma t}| /
e^{-sigma t} (the exact field is the same mode), computed here without running anything. The
candidates are n = 8, 16, ... 8192 points and, per grid, steps of 0.9 x 2^-j times the explicit
limit (explicit) or t_end / 2^j (imex); the cost is N (c0 + c1 n) with the per-step costs measured
for these 1D systems (``STEP_COST_US``): the cheapest candidate meeting tol wins.

**vibrating_bed** has no exact solution: ``--tol`` is refused there (its work-precision diagram
against a fine reference is in the benchmarks).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from continuum.errors import ContinuumInputError
from continuum.exact import mode_decay
from continuum.problems import problem, shear_wave

TOL_MIN = 1e-12  # below this round-off decides everywhere (the steady profiles bottom out near 1e-9)
EPS = float(np.finfo(float).eps)
ROUNDOFF = 0.2  # bound on the steady solve's nodal error in units of n^2 eps (measured <= 0.1)
N_MAX = 1_000_000  # most nodes a 1D steady solve is given here
#: per-step wall time c0 + c1 n (microseconds) of the 1D periodic systems (shear wave, n points),
#: measured on the project's 2-core machine: what ranks the candidates, not a prediction of seconds
STEP_COST_US = {"euler": (22.0, 0.035), "ssprk3": (59.0, 0.124), "imex": (35.0, 0.152)}


def check_tol(tol) -> float:
    try:
        t = float(tol)
    except (TypeError, ValueError):
        raise ContinuumInputError(f"--tol = {tol!r}: must be a number in [{TOL_MIN:g}, 1) (relative error)") from None
    if not (TOL_MIN <= t < 1.0):
        raise ContinuumInputError(f"--tol = {tol!r}: must be in [{TOL_MIN:g}, 1) (relative max-norm error; below "
                                  f"{TOL_MIN:g} round-off decides)")
    return t


def steady_profile_error(scene: str, p, n: int) -> float:
    """E(n) of the module docstring: the steady profile's relative error on n nodes."""
    length, curvature, scale = problem(scene).steady_parabola(p)
    return (length / (n - 1)) ** 2 * abs(curvature) / (8.0 * scale) + ROUNDOFF * n * n * EPS


def _steady_choice(scene, p, tol, integrator):
    if getattr(p, "t_end", None) is not None:
        raise ContinuumInputError(f"--tol with t_end = {p.t_end!r}: the rule covers the steady profile; leave "
                                  f"t_end unset (or give --grid for a start-up run)")
    if getattr(p, "k", None) == 0:
        raise ContinuumInputError("--tol with k = 0: there is no steady state to be accurate about")
    length, curvature, scale = problem(scene).steady_parabola(p)
    n = max(3, math.ceil(length * math.sqrt(abs(curvature) / (8.0 * tol * scale)) + 1e-9) + 1)
    while n > 3 and steady_profile_error(scene, p, n - 1) <= tol:  # the ceil's round-off, either way
        n -= 1
    while steady_profile_error(scene, p, n) > tol:
        if n > N_MAX or steady_profile_error(scene, p, n + 1) >= steady_profile_error(scene, p, n):
            raise ContinuumInputError(f"--tol = {tol:g}: below the best this profile reaches in double precision "
                                      f"({steady_profile_error(scene, p, n):.2g} at {n} nodes, round-off growing "
                                      f"as n^2 beyond); ask for a larger tol")
        n += 1
    if n > N_MAX:
        raise ContinuumInputError(f"--tol = {tol:g}: needs {n} nodes, above the {N_MAX} allowed; ask for a larger tol")
    return p, integrator or "steady", n, {"predicted_error": steady_profile_error(scene, p, n),
                                          "rule": "steady profile: h^2 |u''| / (8 max|u|) <= tol, direct solve"}


def _mode_amplitude(integrator: str, z: float, n_steps: int) -> float:
    """a_N / a_0 of the discrete mode after n_steps steps at z = sigma_h dt."""
    if integrator == "euler":
        return (1.0 - z) ** n_steps
    if integrator == "ssprk3":
        return (1.0 - z + z * z / 2.0 - z**3 / 6.0) ** n_steps
    prev, cur = 1.0, 1.0 / (1.0 + z)
    for _ in range(n_steps - 1):
        prev, cur = cur, (2.0 * cur - 0.5 * prev) / (1.5 + z)
    return cur


def shear_wave_error(p, integrator: str, n: int, dt: float, t_end: float) -> float:
    """The predicted relative error of the 1D local shear-wave run (module docstring)."""
    k = 2.0 * math.pi * p.mode / p.L
    c = p.nu if p.polarization == "transverse" else p.nu + p.lam
    sigma = mode_decay(p.nu, p.lam, k, p.polarization)
    h = p.L / n
    sigma_h = c * 4.0 / h**2 * math.sin(k * h / 2.0) ** 2
    n_steps = max(1, math.ceil(t_end / dt - 1e-9))
    a = _mode_amplitude(integrator, sigma_h * t_end / n_steps, n_steps)
    return abs(a - math.exp(-sigma * t_end)) / math.exp(-sigma * t_end)


def _shear_wave_choice(p, tol, integrator):
    if p.dim != 1 or p.model != "local" or p.dt is not None:
        raise ContinuumInputError("--tol on shear_wave: for the 1D local model (dim = 1, model = local) with dt "
                                  "unset (the rule chooses it)")
    t_end = p.t_end if p.t_end is not None else 1.0 / mode_decay(p.nu, p.lam, 2 * math.pi * p.mode / p.L,
                                                                    p.polarization)
    best = None
    for integ in (integrator,) if integrator else ("euler", "ssprk3", "imex"):
        c0, c1 = STEP_COST_US[integ]
        for n in (2**j for j in range(3, 14)):
            if p.mode > n // 2 - 1:
                continue
            limit = shear_wave.stability(p, integ, n).dt_max
            steps = [0.9 * limit * 2.0**-j for j in range(14)] if math.isfinite(limit) else \
                [t_end / 2**j for j in range(18)]
            for dt in steps:  # largest step first: the first that meets tol is this grid's cheapest
                if shear_wave_error(p, integ, n, dt, t_end) <= tol:
                    n_steps = max(1, math.ceil(t_end / dt - 1e-9))
                    cost = n_steps * (c0 + c1 * n)
                    if best is None or cost < best[0]:
                        best = (cost, integ, n, t_end / n_steps)
                    break
    if best is None:
        raise ContinuumInputError(f"--tol = {tol:g}: no grid up to 8192 points and step meets it for this mode")
    cost, integ, n, dt = best
    return replace(p, dt=dt), integ, n, {"predicted_error": shear_wave_error(p, integ, n, dt, t_end),
                                         "predicted_cost_s": cost * 1e-6,
                                         "rule": "discrete mode amplitude vs exp(-sigma t): cheapest grid, "
                                                 "integrator and step meeting tol"}


def choose(scene: str, params, tol, integrator: str | None = None, grid: int | None = None):
    """(params, integrator, grid, report) of the cheapest run predicted to meet ``tol`` (relative
    max-norm error); ``integrator`` restricts the choice to one. See the module docstring."""
    tol = check_tol(tol)
    if grid is not None:
        raise ContinuumInputError(f"--tol with --grid {grid}: the tolerance chooses the grid; give one of them")
    rule = getattr(problem(scene), "TOLERANCE_RULE", None)  # each problem module names its rule
    if rule == "steady":
        if integrator not in (None, "steady", "euler", "ssprk3", "imex"):
            raise ContinuumInputError(f"integrator = {integrator!r}: must be steady, euler, ssprk3 or imex")
        p, integ, n, rep = _steady_choice(scene, params, tol, integrator)
    elif rule == "mode":
        if integrator == "steady":
            raise ContinuumInputError(f"integrator = steady: {scene} has no steady state to solve for")
        p, integ, n, rep = _shear_wave_choice(params, tol, integrator)
    else:
        raise ContinuumInputError(f"--tol on {scene}: no exact solution to derive an error model from; "
                                  f"give --grid and --integrator (the work-precision benchmark measures them "
                                  f"against a fine reference)")
    return p, integ, n, {"tol": tol, "integrator": integ, "grid": n, **rep}
