"""One measured or fitted number as it travels from a fit to the page: value, error, unit, and
whether it means anything.

An :class:`Estimate` is what a scene plug-in puts in a record's ``fits`` and what the verdict
table, summary.json and table.csv read: the unit is carried with the number (never guessed from a
key's name), and a number that is not meaningful has no value and says why. Its JSON form, the
one place it is serialised, is ``{"value", "error", "unit", "meaningful", "reason"}`` (plus
``note`` where one is given).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Estimate:
    """``value`` and its standard ``error`` in ``unit`` (SI, as ``m^2/s``; ``1`` for a ratio,
    ``count`` for a count); ``meaningful`` False means there is no number (``value`` None) and
    ``reason`` says why. ``error`` None: no error is known (a count, a set value)."""

    value: float | None
    error: float | None
    unit: str
    meaningful: bool
    reason: str = ""
    note: str = ""

    def __post_init__(self):
        if self.meaningful and self.value is None:
            raise ValueError("a meaningful estimate needs a value")

    @classmethod
    def of(cls, value: float, error: float | None, unit: str, note: str = "") -> "Estimate":
        """A meaningful estimate (the numbers kept as given: a count stays an integer)."""
        return cls(value, error, unit, True, "", note)

    @classmethod
    def missing(cls, unit: str, reason: str) -> "Estimate":
        """No number, and why."""
        return cls(None, None, unit, False, reason)

    @classmethod
    def from_fit(cls, fit, name: str, unit: str | None = None) -> "Estimate":
        """Parameter ``name`` of a ``reports.fits.common.FitResult``, in the fit's unit unless ``unit``
        is given; not meaningful when the fit is not, or the value is not finite (a non-finite error
        becomes None)."""
        try:
            index = list(fit.names).index(name)
        except ValueError:
            return cls.missing(unit or "", f"{name} not fitted")
        value, err = float(fit.values[index]), float(fit.stderr[index])
        ok = bool(fit.meaningful) and math.isfinite(value)
        if not ok:
            return cls.missing(unit or fit.units[index], fit.reason or "not finite")
        return cls(value, err if math.isfinite(err) else None, unit or fit.units[index], True, "")

    @property
    def relative_error(self) -> float | None:
        """|error / value|, None when not meaningful or either is missing or zero."""
        if self.meaningful and self.error and self.value:
            return abs(self.error / self.value)
        return None

    def to_json(self) -> dict:
        out = {"value": self.value, "error": self.error, "unit": self.unit, "meaningful": self.meaningful,
               "reason": self.reason}
        if self.note:
            out["note"] = self.note
        return out

    @classmethod
    def from_json(cls, data: dict) -> "Estimate":
        """An estimate from its JSON form (an entry without a unit, as a bare verdict entry, gets '')."""
        return cls(data.get("value"), data.get("error"), data.get("unit") or "", bool(data.get("meaningful")),
                   data.get("reason") or "", data.get("note") or "")


def jsonable(obj):
    """``obj`` with every :class:`Estimate` inside replaced by its JSON form (dicts, lists, tuples)."""
    if isinstance(obj, Estimate):
        return obj.to_json()
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    return obj
