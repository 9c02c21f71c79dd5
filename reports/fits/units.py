"""Results in the granular units d and sqrt(d/g) (or any other length and time scale).

Every fit reports SI; the page also shows each number in units of the particle diameter d (m)
and the time sqrt(d/g) (s), and for the vibrating bed in units of the container width W and
sqrt(W/g), the scales through which DEM and the paper's dimensionless continuum runs are mapped.
A unit string is a product of m, s (and kg, Pa, N when a mass scale is given), written as in the
result fields: ``"m^2/s"``, ``"1/s"``, ``"1/(m s)"``, ``"m^-0.5/s"``, ``"rad/s"``, ``""``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from reports.errors import ReportInputError
from reports.fits.common import FitResult, positive

# Base dimensions (length, time, mass) of the unit symbols used in result fields.
_SYMBOLS = {"m": (1, 0, 0), "s": (0, 1, 0), "kg": (0, 0, 1), "rad": (0, 0, 0), "1": (0, 0, 0),
            "N": (1, -2, 1), "Pa": (-1, -2, 1), "J": (2, -2, 1)}
_TOKEN = re.compile(r"^([A-Za-z]+|1)(?:\^(-?\d+(?:\.\d+)?))?$")


def dimensions(unit: str) -> tuple[float, float, float]:
    """(length, time, mass) exponents of a unit string such as ``"m^2/s"`` or ``"kg/m^3"``."""
    text = unit.strip()
    if text in ("", "1", "-", "dimensionless"):
        return (0.0, 0.0, 0.0)
    num, _, den = text.partition("/")
    out = np.zeros(3)
    for part, sign in ((num, 1.0), (den, -1.0)):
        # "1/(m s)": the denominator's parentheses only group.
        for tok in filter(None, re.split(r"[ *]+", part.strip().strip("()"))):
            m = _TOKEN.match(tok)
            if not m or m.group(1) not in _SYMBOLS:
                raise ReportInputError(f"unit {unit!r}: cannot read {tok!r}; use m, s, kg, rad, N, Pa, J "
                                       "with ^exponents, one '/'")
            power = float(m.group(2)) if m.group(2) else 1.0
            out += sign * power * np.array(_SYMBOLS[m.group(1)], dtype=float)
    return tuple(float(v) for v in out)


@dataclass(frozen=True)
class Scales:
    """A length (m), a time (s) and optionally a mass (kg) to make SI values dimensionless."""

    length_m: float
    time_s: float
    mass_kg: float | None = None
    name: str = ""

    def factor(self, unit: str) -> float:
        """The SI value of one unit of ``unit`` in these scales: value_dimensionless = value_SI / factor."""
        lx, tx, mx = dimensions(unit)
        if mx != 0 and self.mass_kg is None:
            raise ReportInputError(f"unit {unit!r}: has a mass dimension; give Scales a mass_kg")
        f = self.length_m**lx * self.time_s**tx
        return f * (self.mass_kg**mx if mx != 0 else 1.0)

    def convert(self, value, unit: str):
        """``value`` (SI, in ``unit``) in these scales (dimensionless), arrays allowed."""
        return np.asarray(value, dtype=float) / self.factor(unit)


def container_scales(width_m: float, g_m_s2: float = 9.81) -> Scales:
    """The vibrating bed's mapping to the paper's dimensionless runs: width W and sqrt(W/g)."""
    w = positive("width_m", width_m, "m")
    g = positive("g_m_s2", g_m_s2, "m/s^2")
    return Scales(w, math.sqrt(w / g), None, name="W, sqrt(W/g)")


def fit_in_scales(fit: FitResult, scales: Scales) -> dict:
    """{name: {"value", "stderr"}} of a fit in the given scales (None where not meaningful); with a
    window check also "stat_stderr" and "window_spread" (the total error is "stderr")."""
    out = {}
    for i, (n, u, v, e) in enumerate(zip(fit.names, fit.units, fit.values, fit.stderr)):
        f = scales.factor(u)
        ok = fit.meaningful and math.isfinite(v)
        out[n] = {"value": float(v) / f if ok else None, "stderr": float(e) / f if ok else None,
                  "scales": scales.name}
        if fit.stat_stderr is not None:
            out[n]["stat_stderr"] = float(fit.stat_stderr[i]) / f if ok else None
            out[n]["window_spread"] = float(fit.window_spread[i]) / f if ok else None
    return out
