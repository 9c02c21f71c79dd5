"""Readers of LIGGGHTS dump files: per-atom ``dump custom`` and per-contact ``dump local``. Public API.

Both formats are the LAMMPS text format: blocks of ``ITEM: TIMESTEP``, ``ITEM: NUMBER OF ATOMS`` (or
``ENTRIES``), ``ITEM: BOX BOUNDS <flags>`` (three lines lo hi, written with ``%g`` whatever the
format), ``ITEM: ATOMS <columns>`` (or ``ENTRIES``) and one line per atom/entry.

* :func:`iter_dump` / :func:`read_dump` parse either kind at float64 (our own parser: the values
  are as precise as the dump's ``dump_modify format``; the project's scenes write ``%.17g``).
  Positions are the true LIGGGHTS coordinates (no shift).
* :func:`mda_universe` opens a custom dump with MDAnalysis' LAMMPSDUMP reader (float32 positions,
  shifted to the box origin by MDAnalysis); :func:`mda_true_positions` undoes that shift. The run
  store takes positions and velocities from :func:`iter_dump` (float64) and uses MDAnalysis only
  to cross-check the conversion (see ``dem_cases.store``).
* :func:`pair_gran_local_layout` / :func:`wall_gran_local_layout`: which column of a
  ``compute pair/gran/local`` (``wall/gran/local``) holds what, given the keywords the compute was
  created with (LIGGGHTS writes them in a fixed order whatever order they are listed in), and
  :func:`contact_fields` splits a ``dump local`` frame into named float64 arrays, finding the
  ``c_ID[k]`` columns by the compute ID. Use these for foreign dumps too.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dem_cases.errors import DemInputError

#: Fixed column order of ``compute pair/gran/local`` (LIGGGHTS 3.8) and each keyword's width.
PAIR_GRAN_LOCAL_ORDER = (
    ("pos", 6), ("vel", 6), ("id", 3), ("force", 3), ("force_normal", 3), ("force_tangential", 3),
    ("torque", 3), ("torque_normal", 1), ("torque_tangential", 1), ("history", None),
    ("contactArea", 1), ("delta", 1), ("heatFlux", 1), ("contactPoint", 3), ("ms_id", 2),
)
#: Field names a keyword's columns are split into (pair contacts: i is the first id).
_PAIR_FIELDS = {
    "pos": (("pos_i", 3), ("pos_j", 3)),
    "vel": (("vel_i", 3), ("vel_j", 3)),
    "id": (("id_i", 1), ("id_j", 1), ("periodic", 1)),
}
#: For ``wall/gran/local`` (mesh walls) the first position/velocity is the wall's contact point,
#: the second the particle's; the id triple is (mesh index, particle id, triangle id).
_WALL_FIELDS = {
    "pos": (("contact_point", 3), ("pos", 3)),
    "vel": (("vel_wall", 3), ("vel", 3)),
    "id": (("mesh", 1), ("triangle", 1), ("id", 1)),
}


@dataclass
class DumpFrame:
    """One block of a dump file: ``data`` (rows, columns) float64 with ``columns`` names."""

    step: int
    box_lo: np.ndarray  # (3,) m, as written (%g precision)
    box_hi: np.ndarray
    boundary: tuple[str, ...]  # e.g. ("pp", "pp", "ff")
    columns: tuple[str, ...]
    data: np.ndarray = field(repr=False)
    kind: str = "atoms"  # "atoms" (dump custom) or "entries" (dump local)

    def __len__(self) -> int:
        return self.data.shape[0]

    def column(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise DemInputError(f"dump column {name!r} not present; columns: {' '.join(self.columns)}") from None

    def columns_of(self, *names: str) -> np.ndarray:
        return np.stack([self.column(n) for n in names], axis=1)

    @property
    def periodic(self) -> np.ndarray:
        return np.array([b.startswith("p") for b in self.boundary])


def _bad(path, lineno, why):
    raise DemInputError(f"dump {path}: line {lineno}: {why}")


def iter_dump(path: str | Path):
    """Yield :class:`DumpFrame` s of a LAMMPS/LIGGGHTS text dump (custom or local), float64."""
    path = Path(path)
    try:
        fh = open(path, "r")
    except FileNotFoundError:
        raise DemInputError(f"dump file {path}: not found") from None
    with fh:
        lineno = 0

        def nextline():
            nonlocal lineno
            line = fh.readline()
            lineno += 1
            return line

        while True:
            line = nextline()
            if not line:
                return
            if not line.strip():
                continue
            if not line.startswith("ITEM: TIMESTEP"):
                _bad(path, lineno, f"expected 'ITEM: TIMESTEP', got {line.strip()[:60]!r}")
            try:
                step = int(nextline().split()[0])
                head = nextline()
                if not head.startswith("ITEM: NUMBER OF"):
                    _bad(path, lineno, "expected 'ITEM: NUMBER OF ATOMS/ENTRIES'")
                kind = "entries" if "ENTRIES" in head else "atoms"
                n = int(nextline().split()[0])
                bb = nextline()
                if not bb.startswith("ITEM: BOX BOUNDS"):
                    _bad(path, lineno, "expected 'ITEM: BOX BOUNDS'")
                flags = tuple(bb.split()[3:])
                triclinic = any(f in ("xy", "xz", "yz") for f in flags)
                lo, hi = [], []
                for _ in range(3):
                    vals = [float(v) for v in nextline().split()]
                    lo.append(vals[0])
                    hi.append(vals[1])
                if triclinic:
                    _bad(path, lineno, "triclinic boxes are not supported")
                cols = nextline()
                if not cols.startswith("ITEM: ATOMS") and not cols.startswith("ITEM: ENTRIES"):
                    _bad(path, lineno, "expected 'ITEM: ATOMS' or 'ITEM: ENTRIES'")
                names = tuple(cols.split()[2:])
            except (IndexError, ValueError):
                _bad(path, lineno, "truncated or malformed header")
            if n:
                text = "".join(nextline() for _ in range(n))
                if not text.endswith("\n"):
                    # a file cut mid-line can still hold n x columns values, the last one cut short
                    _bad(path, lineno, "data block ends mid-line (truncated file?)")
                try:
                    data = np.array(text.split(), dtype=np.float64)
                except ValueError:
                    _bad(path, lineno, "non-numeric value in data block")
                if data.size != n * len(names):
                    _bad(path, lineno, f"data block has {data.size} values, expected {n} x {len(names)} "
                                       "(truncated file?)")
                data = data.reshape(n, len(names))
            else:
                data = np.zeros((0, len(names)))
            yield DumpFrame(step=step, box_lo=np.array(lo), box_hi=np.array(hi), boundary=flags,
                            columns=names, data=data, kind=kind)


def read_dump(path: str | Path) -> list[DumpFrame]:
    """All frames of a dump file (see :func:`iter_dump`)."""
    return list(iter_dump(path))


def count_frames(path: str | Path) -> int:
    n = 0
    with open(path) as fh:
        for line in fh:
            if line.startswith("ITEM: TIMESTEP"):
                n += 1
    return n


# --------------------------------------------------------------------------------------------------
# per-atom frames as arrays
# --------------------------------------------------------------------------------------------------
def atoms_sorted(frame: DumpFrame) -> DumpFrame:
    """The frame with rows sorted by ``id`` (LIGGGHTS sorts only with ``dump_modify sort id``)."""
    order = np.argsort(frame.column("id"), kind="stable")
    if np.all(order == np.arange(len(order))):
        return frame
    return DumpFrame(frame.step, frame.box_lo, frame.box_hi, frame.boundary, frame.columns,
                     frame.data[order], frame.kind)


# --------------------------------------------------------------------------------------------------
# MDAnalysis
# --------------------------------------------------------------------------------------------------
def mda_universe(path: str | Path, timestep: float, additional_columns=("radius", "mass")):
    """MDAnalysis Universe of a LIGGGHTS custom dump (time = step x ``timestep`` s).

    Positions and velocities are float32 and positions are shifted so that the box starts at 0:
    use :func:`mda_true_positions` to get LIGGGHTS coordinates back.
    """
    import warnings

    import MDAnalysis as mda
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mda.Universe(str(path), format="LAMMPSDUMP", topology_format="LAMMPSDUMP", dt=timestep,
                            additional_columns=list(additional_columns),
                            lammps_coordinate_convention="unscaled")


def dump_box_lo(path: str | Path) -> list[np.ndarray]:
    """Box lower bounds of every frame, as written in the dump (%g)."""
    out = []
    with open(path) as fh:
        lines = iter(fh)
        for line in lines:
            if line.startswith("ITEM: BOX BOUNDS"):
                out.append(np.array([float(next(lines).split()[0]) for _ in range(3)]))
    return out


def mda_true_positions(positions, box_lo) -> np.ndarray:
    """Undo MDAnalysis' shift to the box origin: float64 positions in LIGGGHTS coordinates (m)."""
    return np.asarray(positions, dtype=np.float64) + np.asarray(box_lo, dtype=np.float64)


# --------------------------------------------------------------------------------------------------
# contact dumps
# --------------------------------------------------------------------------------------------------
def _layout(keywords, n_history, fields):
    keywords = list(keywords)
    known = [k for k, _ in PAIR_GRAN_LOCAL_ORDER]
    for k in keywords:
        if k not in known:
            raise DemInputError(f"contact keyword {k!r}: unknown; known: {', '.join(known)}")
    out: dict[str, tuple[int, int]] = {}
    col = 0
    for key, width in PAIR_GRAN_LOCAL_ORDER:
        if key not in keywords:
            continue
        if width is None:
            width = int(n_history)
        parts = fields.get(key, ((key, width),))
        for name, w in parts:
            out[name] = (col, col + w)
            col += w
    return out


def pair_gran_local_layout(keywords, n_history: int = 0) -> dict[str, tuple[int, int]]:
    """Column ranges (0-based, end exclusive) of ``compute pair/gran/local`` for its ``keywords``.

    Fields: pos_i, pos_j, vel_i, vel_j, id_i, id_j, periodic, force (on i), force_normal,
    force_tangential, torque, ..., delta (overlap, m), contactPoint.
    """
    return _layout(keywords, n_history, _PAIR_FIELDS)


def wall_gran_local_layout(keywords, n_history: int = 0) -> dict[str, tuple[int, int]]:
    """Column ranges of ``compute wall/gran/local`` (mesh walls): contact_point (on the wall), pos
    (particle centre), vel_wall, vel, mesh, triangle, id (particle), force (on the particle), ..."""
    return _layout(keywords, n_history, _WALL_FIELDS)


_CCOL = re.compile(r"^c_(?P<cid>[^\[\]]+)\[(?P<k>\d+)\]$")


def contact_fields(frame: DumpFrame, layout: dict[str, tuple[int, int]], compute_id: str | None = None
                   ) -> dict[str, np.ndarray]:
    """Split a ``dump local`` frame into named float64 arrays ((C,) or (C, w)) by ``layout``.

    The frame's columns ``c_<compute_id>[k]`` (1-based k) are matched to the layout; other
    columns are ignored. Without ``compute_id`` the first ``c_ID[k]`` column's ID is used.
    """
    index = {}
    for j, name in enumerate(frame.columns):
        m = _CCOL.match(name)
        if m and (compute_id is None or m["cid"] == compute_id):
            compute_id = m["cid"]
            index[int(m["k"]) - 1] = j
    out = {}
    for name, (a, b) in layout.items():
        missing = [k + 1 for k in range(a, b) if k not in index]
        if missing:
            raise DemInputError(f"contact dump: field {name!r} needs columns c_{compute_id}{missing}, "
                                f"not in the dump ({' '.join(frame.columns)})")
        cols = frame.data[:, [index[k] for k in range(a, b)]]
        out[name] = cols[:, 0] if b - a == 1 else cols
    return out
