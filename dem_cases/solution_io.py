"""Solution files (HDF5): one continuum solution per file, written atomically.

Layout: ``/coords/<name>`` and ``/fields/<name>`` datasets (SI units, or the vibrating bed's
dimensionless units, as the problem's docstring states); root attributes ``scene``,
``integrator``, ``dt`` (s), ``n_steps``, ``wall_time_s``, ``verdict``, ``error_vs_exact``,
``message``, and JSON strings ``params``, ``extras``, ``versions``; ``created`` (UTC, ISO 8601).
"""
from __future__ import annotations

import datetime
import json
import math
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import h5py
import numba
import numpy as np
import scipy

from dem_cases.atomic import atomic_path


def jsonable(obj):
    """Numbers, arrays and containers -> JSON-ready values; non-finite floats -> "inf"/"-inf"/"nan"."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    return obj


def _versions() -> dict:
    try:
        dcw = version("dcw")
    except PackageNotFoundError:  # pragma: no cover - not installed
        dcw = "unknown"
    return {"dcw": dcw, "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
            "h5py": h5py.__version__}


def write_solution(target, solution) -> Path:
    """Write a ``continuum.problems.Solution`` to ``target`` (.h5) atomically; return the path."""
    with atomic_path(target, hold_stderr=True) as tmp:
        with h5py.File(tmp, "w") as f:
            for group, data in (("coords", solution.coords), ("fields", solution.fields)):
                g = f.create_group(group)
                for name, arr in data.items():
                    g.create_dataset(name, data=np.asarray(arr))
            f.attrs["scene"] = solution.scene
            f.attrs["integrator"] = solution.integrator
            f.attrs["dt"] = np.nan if solution.dt is None else float(solution.dt)
            f.attrs["n_steps"] = int(solution.n_steps)
            f.attrs["wall_time_s"] = float(solution.wall_time_s)
            f.attrs["verdict"] = solution.verdict
            f.attrs["error_vs_exact"] = np.nan if solution.error_vs_exact is None else float(solution.error_vs_exact)
            f.attrs["message"] = solution.message
            f.attrs["params"] = json.dumps(jsonable(solution.params))
            f.attrs["extras"] = json.dumps(jsonable(solution.extras))
            f.attrs["versions"] = json.dumps(_versions())
            f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    return Path(target)


def read_solution(path) -> dict:
    """The attributes (JSON strings decoded), coords and fields of a solution file."""
    with h5py.File(path, "r") as f:
        out = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        for k in ("params", "extras", "versions"):
            out[k] = json.loads(out[k])
        out["coords"] = {k: f["coords"][k][()] for k in f["coords"]}
        out["fields"] = {k: f["fields"][k][()] for k in f["fields"]}
    return out
