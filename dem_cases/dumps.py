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

import math
import os
import re
import warnings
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
    """One block of a dump file: ``data`` (rows, columns) float64 with ``columns`` names.

    ``source`` and ``data_line`` (the 1-based line of the first data row) let later checks name the
    file and line of a bad row."""

    step: int
    box_lo: np.ndarray  # (3,) m, as written (%g precision)
    box_hi: np.ndarray
    boundary: tuple[str, ...]  # e.g. ("pp", "pp", "ff")
    columns: tuple[str, ...]
    data: np.ndarray = field(repr=False)
    kind: str = "atoms"  # "atoms" (dump custom) or "entries" (dump local)
    source: str = ""
    data_line: int = 0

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


#: Largest data block (values x 8 bytes as float64) a dump may ask for; a header claiming more is
#: refused before anything is allocated. Raise it with the environment variable DCW_MAX_DUMP_BYTES.
MAX_BLOCK_BYTES = 16 * 10 ** 9


def _max_block_bytes() -> int:
    text = os.environ.get("DCW_MAX_DUMP_BYTES")
    if text is None:
        return MAX_BLOCK_BYTES
    try:
        value = int(float(text))
    except ValueError:
        raise DemInputError(f"DCW_MAX_DUMP_BYTES = {text!r}: expected a number of bytes, e.g. 64e9") from None
    if value <= 0:
        raise DemInputError(f"DCW_MAX_DUMP_BYTES = {text!r}: must be > 0 bytes")
    return value


def _size(nbytes: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if nbytes < 1000 or unit == "PB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1000.0


# ---------------------------------------------------------------------------------------------
# The data-block parser: dem_cases.dump_parse (compiled, correctly rounded, C's strtod where it
# cannot prove its own rounding), imported where a block is read: numba only in a process that
# reads a dump.


class Growing:
    """A dump another process is still writing: a reader that reaches its end waits for more.

    ``finished`` (a :class:`threading.Event`) is set by whoever watches the writer once it has
    exited; the reader then takes one more look and treats what is there as the whole file (a
    block cut short by a failed run is then reported as truncated). ``poll_s``: seconds between
    looks while the writer runs."""

    def __init__(self, finished, poll_s: float = 0.05):
        self.finished, self.poll_s = finished, poll_s
        self._last_look = False

    def wait(self) -> bool:
        """Wait a moment for the file to grow; False once the writer is done and it was looked at."""
        if self.finished.is_set():
            if self._last_look:
                return False
            self._last_look = True
            return True
        self.finished.wait(self.poll_s)
        return True


class _Lines:
    """A binary file read ahead in large chunks: header lines one at a time, data blocks at once.

    With ``growing`` (a :class:`Growing`) the end of the file is where the writer has got to:
    reads that find nothing wait for more until the writer has finished."""

    CHUNK = 1 << 22

    def __init__(self, fh, size: int, growing: Growing | None = None):
        self.fh, self.size, self.growing = fh, size, growing
        self.buf = b""
        self.pos = 0  # offset in buf
        self.offset = 0  # file offset of buf[0]
        self.lineno = 0  # lines consumed

    def _more(self, nbytes: int) -> bool:
        # the unread rest and the new bytes in one new buffer, read into it in place: the new bytes
        # are copied once (from the kernel), not again by a concatenation; a new object each time,
        # so that arrays viewing the old buffer stay valid
        rest = memoryview(self.buf)[self.pos:]
        buf = bytearray(len(rest) + max(nbytes, self.CHUNK))
        buf[:len(rest)] = rest
        while not (got := self.fh.readinto(memoryview(buf)[len(rest):])):
            if self.growing is None or not self.growing.wait():
                return False
        del buf[len(rest) + got:]
        self.size = max(self.size, self.offset + self.pos + len(buf))
        self.buf = buf
        self.offset += self.pos
        self.pos = 0
        return True

    def line(self) -> bytes:
        while True:
            i = self.buf.find(b"\n", self.pos)
            if i >= 0:
                out = self.buf[self.pos:i + 1]
                self.pos = i + 1
                break
            if not self._more(self.CHUNK):
                out = self.buf[self.pos:]
                self.pos = len(self.buf)
                break
        if out:
            self.lineno += 1
        return out

    def remaining(self, need: int = 0) -> int:
        """Bytes after the current position; a growing file is waited on until ``need`` are there
        or its writer has finished."""
        while self.growing is not None and self.size - self.offset - self.pos < need:
            self.size = os.fstat(self.fh.fileno()).st_size
            if self.size - self.offset - self.pos >= need or not self.growing.wait():
                break
        return self.size - self.offset - self.pos

    def skip(self, n: int):
        """Move past the next n lines (counted, not parsed)."""
        left = n
        while left:
            count = self.buf.count(b"\n", self.pos)
            if count >= left:
                nl = np.flatnonzero(np.frombuffer(self.buf, dtype=np.uint8)[self.pos:] == 10)
                self.pos += int(nl[left - 1]) + 1
                left = 0
                break
            left -= count
            self.pos = len(self.buf)
            if not self._more(self.CHUNK):
                break
        self.lineno += n - left


def _text(raw: bytes) -> str:
    return raw.decode("utf-8", errors="replace").strip()


def _read_block(path, lines: _Lines, n: int, names: tuple, keep: np.ndarray) -> np.ndarray:
    """The next n data rows as float64 (n, keep.sum()); every value checked to be finite."""
    k = len(names)
    need = n * int(keep.sum()) * 8
    if need > _max_block_bytes():
        _bad(path, lines.lineno, f"the header claims {n} rows x {k} columns: {_size(need)} as float64, more than the "
                                 f"limit of {_size(_max_block_bytes())} (raise it with DCW_MAX_DUMP_BYTES)")
    if lines.remaining(2 * n * k) < 2 * n * k:  # every value takes at least one character and one separator
        _bad(path, lines.lineno, f"the header claims {n} rows x {k} columns, but only {_size(lines.remaining())} "
                                 "follow (truncated file or a wrong count?)")
    from dem_cases import dump_parse as dp  # noqa: here on purpose (see above)

    out = np.empty((n, int(keep.sum())))
    first = lines.lineno + 1
    done, done_bytes = 0, 0  # rows parsed, and their bytes
    while True:
        arr = np.frombuffer(lines.buf, dtype=np.uint8)
        status, row, stop = dp.parse_rows(arr, lines.pos, n - done, k, keep, out[done:])
        del arr
        row += done
        if status != dp.SHORT:
            break
        # the read-ahead ran out inside row `row`: keep the rows parsed, fetch what they say the rest
        # needs, and resume at the start of the row that was cut
        done_bytes += stop - lines.pos
        per_row = done_bytes / row if row else max(len(lines.buf) - lines.pos, 1)
        done, lines.pos = row, stop
        if lines.growing is not None:
            # a block still being written: wait until most of it is there, not to parse it again
            # for every piece its writer adds
            lines.remaining(int(0.9 * per_row * (n - row)))
        if not lines._more(int(per_row * (n - row) * 1.05) + 4096):
            _bad(path, first + row, f"data block ends after {row} of {n} rows (truncated file?)")
    if status == dp.NOT_A_NUMBER:
        bad = _text(lines.buf[stop:stop + 40].split()[0]) if lines.buf[stop:stop + 40].split() else ""
        _bad(path, first + row, f"{bad!r} is not a number")
    if status == dp.ROW_LENGTH:
        _bad(path, first + row, f"a row of other than {k} values ({' '.join(names)})")
    lines.pos = stop
    lines.lineno += n
    finite = np.isfinite(out)
    if not finite.all():
        r, c = np.argwhere(~finite)[0]
        name = np.asarray(names)[keep][c]
        _bad(path, first + r, f"column {name} = {out[r, c]}: not finite (a diverged run?)")
    return out


def _header(path, lines: _Lines):
    """The next block's header: (step, kind, n, boundary flags, lo, hi, column names), or None at
    the end of the file."""
    while True:
        raw = lines.line()
        if not raw:
            return None
        if raw.strip():
            break
    if not raw.startswith(b"ITEM: TIMESTEP"):
        if b"\0" in raw or not raw.isascii():
            _bad(path, lines.lineno, "binary data; expected a LAMMPS/LIGGGHTS text dump ('ITEM: TIMESTEP')")
        _bad(path, lines.lineno, f"expected 'ITEM: TIMESTEP', got {_text(raw)[:60]!r}")
    try:
        step = int(lines.line().split()[0])
        head = lines.line()
        if not head.startswith(b"ITEM: NUMBER OF"):
            _bad(path, lines.lineno, "expected 'ITEM: NUMBER OF ATOMS/ENTRIES'")
        kind = "entries" if b"ENTRIES" in head else "atoms"
        n = int(lines.line().split()[0])
        if n < 0:
            _bad(path, lines.lineno, f"number of {kind} = {n}: must be >= 0")
        bb = lines.line()
        if not bb.startswith(b"ITEM: BOX BOUNDS"):
            _bad(path, lines.lineno, "expected 'ITEM: BOX BOUNDS'")
        flags = tuple(_text(bb).split()[3:])
        lo, hi = [], []
        for _ in range(3):
            vals = [float(v) for v in lines.line().split()]
            lo.append(vals[0])
            hi.append(vals[1])
        if any(f in ("xy", "xz", "yz") for f in flags):
            _bad(path, lines.lineno, "triclinic boxes are not supported")
        if not all(math.isfinite(v) for v in lo + hi):
            _bad(path, lines.lineno, f"box bounds {lo} {hi}: not finite")
        cols = lines.line()
        if not cols.startswith(b"ITEM: ATOMS") and not cols.startswith(b"ITEM: ENTRIES"):
            _bad(path, lines.lineno, "expected 'ITEM: ATOMS' or 'ITEM: ENTRIES'")
        names = tuple(_text(cols).split()[2:])
    except (IndexError, ValueError):
        _bad(path, lines.lineno, "truncated or malformed header")
    return step, kind, n, flags, lo, hi, names


def _frame(path, lines: _Lines, keep=None) -> DumpFrame | None:
    """The next block as a :class:`DumpFrame` (None at the end); ``keep(names)`` → the names to convert."""
    head = _header(path, lines)
    if head is None:
        return None
    step, kind, n, flags, lo, hi, names = head
    mask = np.ones(len(names), dtype=np.bool_) if keep is None else np.isin(names, list(keep(names)))
    data_line = lines.lineno + 1
    data = _read_block(path, lines, n, names, mask) if n else np.zeros((0, int(mask.sum())))
    return DumpFrame(step=step, box_lo=np.array(lo), box_hi=np.array(hi), boundary=flags,
                     columns=tuple(np.asarray(names, dtype=object)[mask]), data=data, kind=kind, source=str(path),
                     data_line=data_line)


def _open(path: Path, growing: Growing | None = None):
    while True:
        try:
            fh = open(path, "rb")
            break
        except FileNotFoundError:
            # a dump still to be written appears when its writer reaches the dump command
            if growing is None or not growing.wait():
                raise DemInputError(f"dump file {path}: not found") from None
    return fh, _Lines(fh, os.fstat(fh.fileno()).st_size, growing)


def iter_dump(path: str | Path, columns=None, growing: Growing | None = None):
    """Yield :class:`DumpFrame` s of a LAMMPS/LIGGGHTS text dump (custom or local), float64.

    ``columns``: names of the columns to keep (default all); the others are checked for shape but
    not converted. Every kept value must be finite; a header must not claim more rows than the
    file holds, nor more than :data:`MAX_BLOCK_BYTES` as float64. ``growing``: the file is still
    being written (see :class:`Growing`); frames are yielded as they are completed.
    """
    path = Path(path)
    keep = None if columns is None else (lambda names: columns)
    fh, lines = _open(path, growing)
    with fh:
        while (frame := _frame(path, lines, keep)) is not None:
            yield frame


class DumpIndex:
    """Where each block of a dump starts, from one pass that reads the headers and counts the
    newlines of the data (nothing converted); :meth:`frame` then reads one block on demand, so a
    contact dump of many frames is streamed rather than held whole."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._where: dict[int, tuple[int, int]] = {}  # step -> (file offset of the block, lines before it)
        fh, lines = _open(self.path)
        with fh:
            while True:
                at, lineno = lines.offset + lines.pos, lines.lineno
                head = _header(self.path, lines)
                if head is None:
                    break
                step, _, n = head[:3]
                if step in self._where:
                    _bad(self.path, lineno + 2, f"step {step} appears twice")
                self._where[step] = (at, lineno)
                if lines.remaining() < 2 * n * max(len(head[6]), 1):
                    _bad(self.path, lines.lineno, f"the header claims {n} rows, but only {_size(lines.remaining())} "
                                                  "follow (truncated file or a wrong count?)")
                lines.skip(n)

    @property
    def steps(self) -> list[int]:
        return sorted(self._where)

    def __contains__(self, step) -> bool:
        return int(step) in self._where

    def frame(self, step: int, columns=None) -> DumpFrame:
        """The block of ``step``; ``columns`` as in :func:`iter_dump`, or a function of the names."""
        if int(step) not in self._where:
            raise DemInputError(f"dump {self.path}: no block for step {step}")
        at, lineno = self._where[int(step)]
        keep = columns if callable(columns) or columns is None else (lambda names: columns)
        fh, lines = _open(self.path)
        with fh:
            fh.seek(at)
            lines.offset, lines.lineno = at, lineno
            return _frame(self.path, lines, keep)

    def contact_fields(self, step: int, layout: dict[str, tuple[int, int]], compute_id: str | None = None) -> dict:
        """:func:`contact_fields` of the block of ``step``, converting only the columns ``layout`` needs."""
        return contact_fields(self.frame(step, lambda names: _layout_columns(names, layout, compute_id)), layout,
                              compute_id)


def read_dump(path: str | Path) -> list[DumpFrame]:
    """All frames of a dump file (see :func:`iter_dump`)."""
    return list(iter_dump(path))


# --------------------------------------------------------------------------------------------------
# per-atom frames as arrays
# --------------------------------------------------------------------------------------------------
def atoms_sorted(frame: DumpFrame) -> DumpFrame:
    """The frame with rows sorted by ``id`` (LIGGGHTS sorts only with ``dump_modify sort id``);
    refuses a frame in which an id appears twice."""
    ids = frame.column("id")
    order = np.argsort(ids, kind="stable")
    dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if dup.size:
        a, b = sorted(order[dup[0]:dup[0] + 2])
        raise DemInputError(f"dump {frame.source}: line {frame.data_line + b}: particle id {ids[b]:.0f} appears "
                            f"again (first on line {frame.data_line + a}, step {frame.step}); ids must be unique")
    if np.all(order == np.arange(len(order))):
        return frame
    return DumpFrame(frame.step, frame.box_lo, frame.box_hi, frame.boundary, frame.columns,
                     frame.data[order], frame.kind, frame.source, frame.data_line)


def read_particle_frames(path: str | Path) -> list[DumpFrame]:
    """Every frame of a ``dump custom`` of particles, sorted by id, refusing what cannot be
    coarse-grained: no frame, a frame without atoms, a dump local block, repeated ids."""
    frames = []
    for f in iter_dump(path):
        if f.kind != "atoms":
            _bad(path, f.data_line - 1, f"step {f.step} is a dump local block (ENTRIES), not a dump custom of atoms")
        if not len(f):
            _bad(path, f.data_line - 6, f"step {f.step} has 0 atoms; coarse-graining needs particles")
        frames.append(atoms_sorted(f))
    if not frames:
        raise DemInputError(f"dump {path}: no frames (empty file?)")
    return frames


# --------------------------------------------------------------------------------------------------
# MDAnalysis
# --------------------------------------------------------------------------------------------------
def mda_universe(path: str | Path, timestep: float, additional_columns=("radius", "mass")):
    """MDAnalysis Universe of a LIGGGHTS custom dump (time = step x ``timestep`` s).

    Positions and velocities are float32 and positions are shifted so that the box starts at 0:
    use :func:`mda_true_positions` to get LIGGGHTS coordinates back.
    """
    with warnings.catch_warnings():
        # imported here, not at the top: MDAnalysis (and scipy.spatial under it) costs ~0.3-0.8 s of
        # start-up that a dump read by iter_dump never uses. It imports tqdm.auto, which in a Jupyter
        # kernel without ipywidgets warns "IProgress not found"; the workbench shows no MDAnalysis
        # progress bar, so the warning only alarms
        warnings.filterwarnings("ignore", message="IProgress not found")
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


def _layout_columns(names, layout, compute_id=None) -> list[str]:
    """The ``c_ID[k]`` column names among ``names`` that ``layout`` needs (the first ID if none given)."""
    want = {k for a, b in layout.values() for k in range(a, b)}
    out = []
    for name in names:
        m = _CCOL.match(name)
        if m and (compute_id is None or m["cid"] == compute_id):
            compute_id = m["cid"]
            if int(m["k"]) - 1 in want:
                out.append(name)
    return out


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
