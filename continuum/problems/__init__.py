"""One module per scene, each with only the terms its scene needs.

Every problem module defines ``NAME``, a frozen ``Params`` dataclass (validated on construction),
``DEFAULT_INTEGRATOR``, ``stability(params, integrator, grid, dt) -> StabilityReport`` (no grid
arrays), ``solve(params, integrator, grid, adapt, **inputs) -> Solution``, and the size of a solve
before it starts: ``unknowns(params, grid)`` (grid unknowns, no arrays; times ``BYTES_PER_UNKNOWN``
for the memory) and ``steps(params, integrator, grid, adapt, **inputs)`` (the steps ``solve`` takes).
"""
from __future__ import annotations

import importlib
import math
import pkgutil
from dataclasses import dataclass, field, fields

import numpy as np

from continuum import extensions
from continuum.errors import ContinuumInputError
from continuum.stability import choose_dt


@dataclass
class Solution:
    """A solved problem: fields on their coordinates plus the numbers a report needs.

    ``error_vs_exact``: relative max-norm error against the exact solution (None where there is none);
    ``verdict``: 'ok' or 'grows'; ``extras``: problem-specific numbers (JSON-ready)."""

    scene: str
    params: dict
    integrator: str
    dt: float | None
    n_steps: int
    wall_time_s: float
    verdict: str
    error_vs_exact: float | None
    coords: dict
    fields: dict
    extras: dict = field(default_factory=dict)
    message: str = ""

    def summary(self) -> dict:
        """The JSON-ready numbers (no arrays)."""
        return {"scene": self.scene, "error_vs_exact": self.error_vs_exact, "wall_time_s": self.wall_time_s,
                "n_steps": self.n_steps, "dt": self.dt, "integrator": self.integrator, "verdict": self.verdict,
                "message": self.message, "params": self.params, **self.extras}


def relative_max_error(u, exact) -> float:
    """max |u - exact| / max |exact| (absolute max error if the exact solution vanishes)."""
    u, exact = np.asarray(u), np.asarray(exact)
    scale = float(np.max(np.abs(exact)))
    err = float(np.max(np.abs(u - exact)))
    return err / scale if scale > 0 else err


#: Peak memory per grid unknown (one velocity component, or the density, at one node), bytes: the
#: largest measured (1D imex, its sparse factorisation: 1.32 kB at 2e6 unknowns; the steady sparse
#: solve 0.57 kB, explicit steps 0.33 kB, 2D 0.13-0.58 kB), rounded up. Used to refuse a grid
#: before anything is allocated.
BYTES_PER_UNKNOWN = 1500


def march_1d(p, integrator: str, grid: int, adapt: bool, stability, rate: float, still_t_end: float):
    """(t_end, stability report, dt, n_steps) of a 1D time-marching solve with a steady default
    (tube, inclined): t_end is the given one, else 30 e-foldings of the slowest mode (``rate``, 1/s),
    else ``still_t_end`` (s) when nothing decays."""
    t_end = p.t_end if p.t_end is not None else (30.0 / rate if rate > 0 else still_t_end)
    rep = stability(p, integrator, grid, None)
    dt, n = choose_dt(rep, p.dt, t_end, adapt)
    return t_end, rep, dt, n


def steps_1d(march, p, integrator: str, grid: int, adapt: bool) -> int:
    """Time steps of a 1D problem whose default is the steady solve (0 steps)."""
    return 0 if integrator == "steady" else march(p, integrator, grid, adapt)[3]


def params_dict(params) -> dict:
    return {f.name: getattr(params, f.name) for f in fields(params)}


def check_number(key: str, value, lo=None, hi=None, lo_open=True, hi_open=True, unit="", allow_none=False):
    """Validate a finite number in a range; raise ContinuumInputError naming key, value and range."""
    if value is None and allow_none:
        return None
    rng = (f"{'(' if lo_open else '['}{'-inf' if lo is None else lo}, "
           f"{'inf' if hi is None else hi}{')' if hi_open else ']'}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ContinuumInputError(f"{key} = {value!r}: must be a number in {rng} {unit}".rstrip()) from None
    ok = math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        raise ContinuumInputError(f"{key} = {value!r}: must be in {rng} {unit}".rstrip())
    return v


def check_choice(key: str, value, choices) -> str:
    if value not in choices:
        raise ContinuumInputError(f"{key} = {value!r}: must be one of {', '.join(choices)}")
    return value


def problem(name: str):
    """The problem module for a scene name."""
    if name not in SCENES:
        raise ContinuumInputError(f"scene = {name!r}: must be one of {', '.join(SCENES)}")
    entry = SCENES[name]
    return importlib.import_module(entry) if isinstance(entry, str) else entry


#: One module per scene's problem: adding ``continuum/problems/<scene>.py`` registers it (a subpackage
#: holds another model's problems for the same scenes, ``mu_i``: the mu(I) rheology, and is no
#: scene); a plug-in module's ``PROBLEM`` (a module object with the same interface) registers by its
#: ``NAME``. Shipped entries are module names, imported when asked for.
SCENES = extensions.Registry({m.name: f"{__name__}.{m.name}" for m in sorted(pkgutil.iter_modules(__path__),
                                                                             key=lambda m: m.name)
                              if not m.name.startswith("_") and not m.ispkg},
                             "PROBLEM", lambda module: module.NAME, "continuum problem")
