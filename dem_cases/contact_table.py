"""The per-contact table that `dcw kernel --contacts` reads (and the coarse-graining side writes).

CSV, SI units, particle-particle contacts only (wall and base contacts excluded), one row per
contact, possibly pooled over several frames::

    # dcw contact table v1
    # n_particles = 1500        (particles the contacts belong to, times the number of frames pooled)
    # source = runs/x/run.h5 frames 10:20
    id_i,id_j,radius_i_m,radius_j_m,mass_i_kg,mass_j_kg,distance_m,overlap_m
    1,17,0.001,0.001,1.047e-05,1.047e-05,0.0019987,1.3e-06

``distance_m`` and ``overlap_m`` are redundant (overlap = r_i + r_j - distance); the reader checks
that they agree, which catches a table built from float32 positions.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from continuum.kernel import MeasuredContacts
from dem_cases.atomic import write_text_atomic
from dem_cases.errors import DemInputError

HEADER = "# dcw contact table v1"
COLUMNS = ("id_i", "id_j", "radius_i_m", "radius_j_m", "mass_i_kg", "mass_j_kg", "distance_m", "overlap_m")


def write_contact_table(path, ids_i, ids_j, radius_i, radius_j, mass_i, mass_j, distance, n_particles: int,
                        source: str = "") -> Path:
    """Write a contact table atomically. Arrays are per contact (m, kg)."""
    distance = np.asarray(distance, dtype=float)
    overlap = np.asarray(radius_i) + np.asarray(radius_j) - distance
    buf = io.StringIO()
    buf.write(f"{HEADER}\n# n_particles = {int(n_particles)}\n# source = {source}\n")
    buf.write(",".join(COLUMNS) + "\n")
    rows = np.column_stack([ids_i, ids_j, radius_i, radius_j, mass_i, mass_j, distance, overlap])
    for row in rows:
        buf.write(f"{int(row[0])},{int(row[1])}," + ",".join(f"{x:.17g}" for x in row[2:]) + "\n")
    return write_text_atomic(path, buf.getvalue())


def read_contact_table(path) -> MeasuredContacts:
    """Read a contact table; a malformed file is a DemInputError naming the file and the problem."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (FileNotFoundError, IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise DemInputError(f"contact table {path}: cannot be read ({type(exc).__name__})") from None
    if not lines or lines[0].strip() != HEADER:
        raise DemInputError(f"contact table {path}: first line must be {HEADER!r}")
    n_particles = None
    body = []
    for line in lines[1:]:
        if line.startswith("#"):
            key, _, value = line[1:].partition("=")
            if key.strip() == "n_particles":
                try:
                    n_particles = int(value)
                except ValueError:
                    raise DemInputError(f"contact table {path}: n_particles = {value.strip()!r} is not an integer") from None
        elif line.strip():
            body.append(line)
    if n_particles is None:
        raise DemInputError(f"contact table {path}: missing '# n_particles = N' header line")
    if not body or tuple(c.strip() for c in body[0].split(",")) != COLUMNS:
        raise DemInputError(f"contact table {path}: column line must be {','.join(COLUMNS)}")
    try:
        data = np.loadtxt(io.StringIO("\n".join(body[1:])), delimiter=",", ndmin=2) if len(body) > 1 \
            else np.zeros((0, len(COLUMNS)))
    except ValueError as exc:
        raise DemInputError(f"contact table {path}: malformed row ({exc})") from None
    if data.shape[1] != len(COLUMNS):
        raise DemInputError(f"contact table {path}: rows must have {len(COLUMNS)} columns, found {data.shape[1]}")
    overlap = data[:, 2] + data[:, 3] - data[:, 6]
    if data.size and not np.allclose(overlap, data[:, 7], rtol=1e-6, atol=1e-12 * np.max(data[:, 2])):
        raise DemInputError(f"contact table {path}: overlap_m disagrees with radius_i + radius_j - distance")
    try:
        return MeasuredContacts(radius_i=data[:, 2], radius_j=data[:, 3], mass_i=data[:, 4], mass_j=data[:, 5],
                            distance=data[:, 6], n_particles=n_particles)
    except ValueError as exc:
        raise DemInputError(f"contact table {path}: {exc}") from None
