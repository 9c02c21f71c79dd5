"""One table of the units of everything the page, table.csv and summary.json report.

A record's keys carry their unit in their name where they can (``wall_time_s``, ``nu_m2_s``); the
kernel report's keys do not, so their units are listed here once. ``unit_of(name)`` answers for
any key: this table first, then the suffix convention (``_m``, ``_s``, ``_m2_s`` ...).
"""
from __future__ import annotations

from pathlib import PurePath

#: Units of the kernel report's numeric keys (``continuum.kernel.KernelReport.to_json`` and the
#: pipeline's additions).
KERNEL_UNITS = {
    "nu_closed_form": "m^2/s", "lambda_closed_form": "m^2/s", "nu_consistent_closed_form": "m^2/s",
    "lambda_consistent_closed_form": "m^2/s", "nu_cubature": "m^2/s", "lambda_cubature": "m^2/s",
    "cubature_error_estimate": "m^2/s", "nu_measured_contacts": "m^2/s", "lambda_measured_contacts": "m^2/s",
    "kappa": "1/(kg m^3)", "number_density": "1/m^3", "mean_overlap_m": "m", "mean_coordination": "1",
    "dimension": "1", "packing_fraction": "1", "packing_fraction_material_file": "1",
}
#: Units of the comparison entries (continuum against DEM).
COMPARISON_UNITS = {"nu": "m^2/s", "lam": "m^2/s", "error_vs_dem": "1", "wall_time_s": "s",
                    "decay_rate_1_s": "1/s", "k_1_m": "1/m", "u_inf_model_m_s": "m/s", "w_inf_m_s": "m/s"}
#: The suffixes that name a unit. Not "_n" or "_j": in this code they name the normal direction and
#: the second particle of a pair (``k_n``, ``radius_j``), and a unit guessed from them would be wrong.
_SUFFIXES = (("_m2_s", "m^2/s"), ("_1_s", "1/s"), ("_1_m", "1/m"), ("_m_s", "m/s"), ("_pa", "Pa"),
             ("_kg_m3", "kg/m^3"), ("_m3", "m^3"), ("_s", "s"), ("_m", "m"), ("_d", "particle diameters"),
             ("_deg", "deg"))


def unit_of(name: str) -> str:
    """The unit of a reported key ('' when it is a count, a flag or text)."""
    if name in KERNEL_UNITS:
        return KERNEL_UNITS[name]
    if name in COMPARISON_UNITS:
        return COMPARISON_UNITS[name]
    for suffix, unit in _SUFFIXES:
        if name.endswith(suffix):
            return unit
    return ""


def pretty(unit: str) -> str:
    """A unit as the page prints it (m^2/s -> m²/s)."""
    return unit.replace("^2", "²").replace("^3", "³").replace("^-1", "⁻¹")


def material_name(material: str) -> str:
    """A material as the page names it: a shipped name as it is, a material file by its stem
    (``../materials/paper_sticky_wall.toml`` -> ``paper_sticky_wall``; the path goes in a tooltip)."""
    return PurePath(str(material)).stem


#: A value within this many of its errors of zero is not resolved: reported as a bound, not a number.
RESOLVED_SIGMA = 2.0


def resolved(value, error) -> bool:
    """Is ``value`` distinguishable from zero, |value| >= RESOLVED_SIGMA errors? (No error: yes.)"""
    return value is None or error is None or abs(value) >= RESOLVED_SIGMA * abs(error)


def bound(value, error) -> float:
    """The bound an unresolved value gives: |value| < |value| + RESOLVED_SIGMA errors."""
    return abs(value) + RESOLVED_SIGMA * abs(error)
