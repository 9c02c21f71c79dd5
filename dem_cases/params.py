"""Typed ``--set key=value`` overrides for the frozen parameter dataclasses of scenes and problems.

One coercion for every command: strings are converted to the field's annotated type (float, int,
bool, str, or a path), unknown keys are refused with the nearest valid key suggested, and the
dataclass's own validation (its ``__post_init__``) then checks ranges.
"""
from __future__ import annotations

import argparse
import dataclasses
import difflib
import functools
import math
import os
import types
import typing
import unicodedata

from dem_cases.errors import DemInputError

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def parse_sets(items: list[str] | None) -> dict[str, str]:
    """Parse ``["a=1", "b=x"]`` into ``{"a": "1", "b": "x"}``; a malformed item is an input error."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise DemInputError(f"--set {item!r}: expected key=value")
        if key in out:
            raise DemInputError(f"--set {key}: given twice")
        out[key] = value.strip()
    return out


def positive_number(text: str) -> float:
    """An argparse type: a positive finite number (argparse reports a bad one on one line, exit 2)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a positive finite number")
    return value


def machine_memory_gb() -> float:
    """The machine's physical memory, GB (10^9 bytes); inf where the system does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (ValueError, OSError, AttributeError):
        return math.inf


def check_memory_limit(value: float, key: str = "--max-memory-gb") -> float:
    """A memory limit, GB: a positive finite number no larger than the machine's memory (a limit
    above it would let an estimate through that the machine cannot hold; the kernel's OOM killer
    then ends the run without a word)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise DemInputError(f"{key} = {value!r}: must be a positive finite number of GB")
    ceiling = machine_memory_gb()
    if value > ceiling:
        raise DemInputError(f"{key} = {value:g}: above this machine's memory ({ceiling:.3g} GB); "
                            f"give at most {ceiling:.3g}")
    return float(value)


def memory_limit_gb(text: str) -> float:
    """An argparse type: :func:`check_memory_limit` of a number given on the command line."""
    try:
        return check_memory_limit(positive_number(text))
    except DemInputError as exc:
        raise argparse.ArgumentTypeError(str(exc).partition(" = ")[2] or str(exc)) from None


def suggest(key: str, valid) -> str:
    """A ' (did you mean X?)' hint for a misspelled key, or ''."""
    close = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _type_text(annotation) -> str:
    return {bool: "true or false", int: "an integer", float: "a number", str: "text"}.get(
        annotation, getattr(annotation, "__name__", str(annotation)))


def coerce_value(key: str, raw, annotation):
    """Convert ``raw`` (a string from the command line, or a TOML value) to ``annotation``."""
    origin = typing.get_origin(annotation)
    if origin is typing.Union or origin is types.UnionType:  # Optional[X] and X | None
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if raw is None or (isinstance(raw, str) and raw.lower() in {"none", ""}):
            return None
        annotation = args[0]
    try:
        if annotation is bool:
            if isinstance(raw, bool):
                return raw
            s = str(raw).lower()
            if s in _TRUE:
                return True
            if s in _FALSE:
                return False
            raise ValueError
        if annotation is int:
            if isinstance(raw, bool):
                raise ValueError
            if isinstance(raw, str):
                try:
                    return int(raw)
                except ValueError:
                    raw = float(raw)  # "1e6" and "400.0" name integers too
            if isinstance(raw, float) and not (math.isfinite(raw) and raw.is_integer()):
                raise ValueError
            return int(raw)
        if annotation is float:
            if isinstance(raw, bool):
                raise ValueError
            value = float(raw)
            if not math.isfinite(value):
                raise DemInputError(f"{key} = {raw}: must be a finite number, not nan or inf")
            return value
        if annotation is str:
            text = str(raw)
            if any(unicodedata.category(c).startswith("C") for c in text):
                raise DemInputError(f"{key} = {text!r}: must be one line of printable text (no newline, tab or "
                                    f"control character)")
            return text
    except DemInputError:
        raise
    except (TypeError, ValueError):
        raise DemInputError(f"{key} = {raw!r}: expected {_type_text(annotation)}") from None
    return raw


@functools.lru_cache(maxsize=None)
def type_hints(cls) -> dict:
    """``typing.get_type_hints(cls)``, once per class (it compiles every annotation string anew:
    the larger part of validating a campaign's cases)."""
    return typing.get_type_hints(cls)


def build(cls, overrides: dict, defaults: dict | None = None, where: str = ""):
    """Instantiate frozen dataclass ``cls`` from ``defaults`` updated by ``overrides`` (coerced).

    ``where`` names what the parameters belong to in the user's terms (e.g. "scene inclined"); an
    unknown key is refused with it, the nearest valid key and the valid ones."""
    hints = type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    values = dict(defaults or {})
    for key, raw in overrides.items():
        if key not in names:
            raise DemInputError(f"unknown parameter {key!r}{' of ' + where if where else ''}{suggest(key, names)}; "
                                f"valid: {', '.join(names)}")
        values[key] = coerce_value(key, raw, hints[key])
    return cls(**values)
