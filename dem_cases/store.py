"""The HDF5 run store: one ``run.h5`` per DEM case (writer and a reader that loads one frame at a time).

Layout (format_version 1; SI units; every dataset carries a ``unit`` attribute where it has one)::

    /                       attrs: scene, params (JSON), material (JSON), timestep_s,
                                   liggghts_version, wall_time_s, loop_time_s, n_procs,
                                   steady_state (JSON: verdict, reached, window, evidence, criterion),
                                   coulomb_cap (JSON: how often |F_t| reached mu |F_n|),
                                   applied_forces (JSON: force balance, dumped re-evaluation),
                                   timestep_guard (JSON), scene_attrs (JSON), format_version,
                                   positions_source, created_utc
    box/lo, box/hi          (3,) m, exact (the values given to LIGGGHTS, not the %g of the dumps)
    box/periodic            (3,) bool
    particles/id,type       (N,) int64, sorted by id (frame rows follow this order)
    particles/radius,mass   (N,) m, kg
    frames/time             (F,) s, from the start of production (step x timestep_s)
    frames/step             (F,) int64, LIGGGHTS step counted from the start of production
    frames/position         (F,N,3) float64 m, true LIGGGHTS coordinates, wrapped into the box
                            along periodic axes (frames/image counts the wraps)
    frames/image            (F,N,3) int32: unwrapped position = position + image * (hi - lo)
    frames/velocity         (F,N,3) float64 m/s
    frames/omega            (F,N,3) float64 rad/s, only when the material has rotation
    contacts/offsets        (F+1,) int64: contacts of frame k are rows offsets[k]:offsets[k+1]
    contacts/id_i, id_j     (C,) int64; contacts/periodic (C,) bool (pair across a periodic boundary)
    contacts/pos_i, pos_j   (C,3) m (float64 from the contact dump, as LIGGGHTS has them: along a
                            periodic axis they may lie outside the box by up to the skin; for a
                            pair across a periodic boundary (periodic = True) pos_j is j's own
                            position, not its image: take the minimum image for the branch vector)
    contacts/force          (C,3) N, force on i from j as it acted (rebuilt from the per-atom dump,
                            dem_cases.applied_forces; root attr applied_forces: the force balance);
                            force_normal, force_tangential (C,3) N
    contacts/delta          (C,) m, overlap
    contacts/capped         (C,) bool, the Coulomb branch LIGGGHTS took (root attr coulomb_cap counts
                            particle_pairs and wall_pairs, with a wall/base type, apart)
                            attrs: layout (JSON: LIGGGHTS column ranges), keywords, compute, force_source
    wall_contacts/...       mesh walls only (compute wall/gran/local): offsets (F+1,), id (C,)
                            particle id, mesh (C,), triangle (C,), contact_point (C,3) m on the
                            wall, pos (C,3) particle centre, force (C,3) N on the particle,
                            force_normal, force_tangential (C,3), delta (C,), capped (C,)
    thermo/step, thermo/time (T,) and one (T,) dataset per monitored quantity (ke J, base_force_*
                            N, wall_force_* N, flux_velocity m/s, mode amplitudes m/s, ...)
    profiles/...            scene profiles per frame, e.g. tube: axial_number_density (F,B) 1/m^3
                            with axial_edges (B+1,) m
    container/displacement  vibrating_bed only: prescribed a sin(w t) at frames/time, m

Positions and velocities are parsed at float64 from the ``%.17g`` per-atom dump by
``dem_cases.dumps.iter_dump`` (not float32 from MDAnalysis); MDAnalysis' LAMMPSDUMP reader is used
to cross-check the conversion (frame count, first/last frame positions with its shift undone,
velocities) before the raw dumps are deleted (``verify_with_mdanalysis``).

The file is written under a temporary name and renamed when complete (``dem_cases.atomic``);
frames are chunked one per chunk and gzip-compressed.
"""
from __future__ import annotations

import contextlib
import json
import re
import time as _time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from dem_cases import dumps
from dem_cases.atomic import atomic_path, disk_full, free_bytes, write_text_atomic
from dem_cases.errors import DemInputError, DemRunError
from dem_cases.xdmf import attribute_xml, h5_reference, hdf_item, xdmf_document
from dem_cases.applied_forces import AppliedForces
from dem_cases.scenes.base import CONTACT_KEYWORDS, WALL_KEYWORDS, contact_keywords

FORMAT_VERSION = 1
CAP_TOLERANCE = 1e-6
#: Level 1, not more: on a demo shear-wave store (31 frames, 4 000 particles, 526 000 contacts) level 4
#: wrote 51.4 MB in 4.1 s and read back in 0.98 s, level 1 52.0 MB in 3.6 s and 0.55 s (no
#: compression: 85 MB, 2.1 s, 0.19 s). gzip stays readable by every HDF5 tool.
_COMP = dict(compression="gzip", compression_opts=1, shuffle=True)


def _compression(dtype) -> dict:
    """Compression for a dataset of ``dtype``: integers and booleans only. Full-precision floats
    barely compress (to 0.73-0.92 of their size on a demo vibrated-bed store, against 0.01-0.15 for
    ids, images and flags) and were most of the conversion's compression time."""
    return _COMP if np.dtype(dtype).kind in "biu" else {}


# ------------------------------------------------------------------------------------------ writer
def _append(ds, arr):
    n = ds.shape[0]
    ds.resize(n + arr.shape[0], axis=0)
    ds[n:] = arr


class _Buffered:
    """Rows appended to an extendible dataset in blocks of at least ``rows``: one resize and one
    write per block instead of per frame (on a 201-frame vibrated-bed store, 4 483 per-frame
    appends were 1.1 s of its 2.6 s conversion). ``flush`` writes the rest."""

    def __init__(self, ds, rows: int = 1 << 16):
        self.ds, self.rows, self.parts, self.n = ds, max(1, int(rows)), [], 0

    def add(self, arr):
        self.parts.append(arr)
        self.n += len(arr)
        if self.n >= self.rows:
            self.flush()

    def flush(self):
        if self.parts:
            _append(self.ds, np.concatenate(self.parts))
            self.parts, self.n = [], 0


def _ext(group, name, shape_tail, dtype, unit=None, chunk_rows=4096):
    ds = group.create_dataset(name, shape=(0,) + shape_tail, maxshape=(None,) + shape_tail, dtype=dtype,
                              chunks=(chunk_rows,) + shape_tail, **_compression(dtype))
    if unit:
        ds.attrs["unit"] = unit
    return ds


class _ContactSink:
    """Streams one contact dump into a group with offsets, per-contact arrays and the cap flag."""

    def __init__(self, group, layout, fields, units, mu_of):
        self.g = group
        self.layout = layout
        self.fields = fields  # name -> (shape_tail, dtype)
        self.mu_of = mu_of  # function(contact dict) -> mu array
        self.ds = {}
        for name, (tail, dtype) in fields.items():
            self.ds[name] = _Buffered(_ext(group, name, tail, dtype, units.get(name)))
        self.ds["capped"] = _Buffered(_ext(group, "capped", (), bool))
        self.offsets = [0]
        self.n_capped = 0
        self.n_total = 0
        self.n_wall = 0
        self.n_wall_capped = 0

    def add(self, frame: dumps.DumpFrame | None, applied=None):
        """Stores one frame's contacts; ``applied(cf)`` (optional) returns the forces that acted
        (force, force_normal, force_tangential and the Coulomb branch ``capped``), which replace the
        dump's re-evaluation. Returns (fields, applied forces or None)."""
        if frame is None or len(frame) == 0:
            self.offsets.append(self.offsets[-1])
            return None, None
        cf = dumps.contact_fields(frame, self.layout)
        forces = applied(cf) if applied is not None else None
        stored = {**cf, **forces} if forces is not None else cf
        for name, (tail, dtype) in self.fields.items():
            self.ds[name].add(np.asarray(stored[name]).astype(dtype, copy=False))
        mu, wall = self.mu_of(cf)
        if forces is not None:
            capped = forces["capped"]
        else:
            fn = np.linalg.norm(cf["force_normal"], axis=1)
            ft = np.linalg.norm(cf["force_tangential"], axis=1)
            capped = (fn > 0) & (ft >= (1.0 - CAP_TOLERANCE) * mu * fn)
        self.ds["capped"].add(capped)
        self.n_capped += int(capped[~wall].sum())
        self.n_total += int((~wall).sum())
        self.n_wall_capped += int(capped[wall].sum())
        self.n_wall += int(wall.sum())
        self.offsets.append(self.offsets[-1] + len(frame))
        return cf, forces

    def finish(self):
        for ds in self.ds.values():
            ds.flush()
        self.g.create_dataset("offsets", data=np.asarray(self.offsets, np.int64))
        return dict(n_contacts=self.n_total + self.n_wall,
                    particle_pairs=dict(n=self.n_total, n_capped=self.n_capped,
                                        fraction=(self.n_capped / self.n_total) if self.n_total else 0.0),
                    wall_pairs=dict(n=self.n_wall, n_capped=self.n_wall_capped,
                                    fraction=(self.n_wall_capped / self.n_wall) if self.n_wall else 0.0),
                    tolerance=CAP_TOLERANCE)


def _growing(finished) -> dumps.Growing | None:
    return None if finished is None else dumps.Growing(finished)


def _frames_by_step(path, finished=None):
    """Iterator over a local dump yielding (step, frame); None path -> nothing. With ``finished``
    the dump is read as it is written (a dump its writer never creates yields nothing)."""
    if path is None or (finished is None and not Path(path).exists()):
        return iter(())
    return ((f.step, f) for f in _dump_or_nothing(path, finished))


def _dump_or_nothing(path, finished):
    growing = _growing(finished)
    if growing is not None:
        while not Path(path).exists():
            if not growing.wait():
                return
    yield from dumps.iter_dump(path, growing=growing)


def _set_attrs(h5, attrs: dict):
    for k, v in attrs.items():
        h5.attrs[k] = v if not isinstance(v, (dict, list)) else json.dumps(v, default=float)


@contextlib.contextmanager
def _write_errors(target: Path):
    """A failed write (disk full, file too large) becomes one DemRunError line naming the store.

    After such an error HDF5 keeps the temporary open and would crash the interpreter at exit
    (SIGSEGV in its finalisers): the error is marked ``exit_immediately`` and the CLI ends the process
    with ``os._exit`` after printing it. The earlier store is intact either way.
    """
    try:
        yield
    except BaseException as exc:
        text = str(exc)
        if isinstance(exc, (OSError, RuntimeError)) and ("write failed" in text or isinstance(exc, OSError)):
            m = re.search(r"error message = '([^']*)'", text)
            why = m.group(1) if m else " ".join(text.split())[:160]
            err = DemRunError(f"writing the store {target} failed: {why} (disk full?); free space and rerun — "
                              f"the earlier {Path(target).name}, if any, is untouched")
            # HDF5 keeps the failed temporary open and crashes in its finalisers at interpreter exit:
            # the CLI ends the process at once after printing this line (see dem_cases.cli).
            err.exit_immediately = True
            raise err from None
        raise


#: HDF5 files left open because their file system filled: closing one makes HDF5 flush to a full
#: disk, which crashes it (SIGSEGV in H5F_close, seen when a conversion beside LIGGGHTS is
#: abandoned after LIGGGHTS filled the disk). Kept referenced so that no finaliser closes them.
_LEFT_OPEN: list = []
#: Free bytes below which a failed write's file is not closed: a close flushes HDF5's chunk caches
#: (up to 1 MB per open dataset by default) and its metadata, which must fit.
FULL_BYTES = 64 * 1024 * 1024


@contextlib.contextmanager
def _h5_file(path: Path):
    """An HDF5 file written at ``path``, closed afterwards unless a failure left its file system full:
    then it is left open and the exception is marked ``exit_immediately`` (the CLI ends the process
    without running HDF5's finalisers; see :func:`_write_errors`).

    Yields ``(file, keep)``: pass every dataset created through ``keep``. HDF5 may write a dataset's
    data only when the dataset is released, and a write failing then (a disk filling up while the
    store is written beside LIGGGHTS) is an error h5py's finaliser can only print; kept, the
    datasets are released by the file's close, whose errors are raised."""
    kept: list = []

    def keep(ds):
        kept.append(ds)
        return ds
    h5 = h5py.File(path, "w")
    try:
        yield h5, keep
    except BaseException as exc:
        if disk_full(exc, free_bytes(Path(path).parent), FULL_BYTES):
            _LEFT_OPEN.append((h5, kept, exc))  # the exception's frames hold the writer's datasets too
            exc.exit_immediately = True
        else:
            h5.close()
        raise
    h5.close()


class _LocalDump:
    """A local dump (``pair/gran/local``, ``wall/gran/local``) read in step order beside the atoms
    dump: :meth:`frame_at` is its frame at a step the atoms dump has, or None (frames at other steps
    are skipped). The next frame is read as soon as one is taken, as a growing dump is followed."""

    def __init__(self, path, finished=None):
        self.frames = _frames_by_step(path, finished)
        self.pending = next(self.frames, None)

    def frame_at(self, step: int):
        while self.pending is not None and self.pending[0] < step:
            self.pending = next(self.frames, None)
        if self.pending is None or self.pending[0] != step:
            return None
        frame, self.pending = self.pending[1], next(self.frames, None)
        return frame


#: The per-contact datasets of ``contacts/`` (shape after the row, dtype) and their units.
CONTACT_FIELDS = {"id_i": ((), "i8"), "id_j": ((), "i8"), "periodic": ((), bool), "pos_i": ((3,), "f8"),
                  "pos_j": ((3,), "f8"), "force": ((3,), "f8"), "force_normal": ((3,), "f8"),
                  "force_tangential": ((3,), "f8"), "delta": ((), "f8")}
CONTACT_UNITS = dict(pos_i="m", pos_j="m", force="N", force_normal="N", force_tangential="N", delta="m")
#: The same for ``wall_contacts/``.
WALL_FIELDS = {"id": ((), "i8"), "mesh": ((), "i8"), "triangle": ((), "i8"), "contact_point": ((3,), "f8"),
               "pos": ((3,), "f8"), "force": ((3,), "f8"), "force_normal": ((3,), "f8"),
               "force_tangential": ((3,), "f8"), "delta": ((), "f8")}
WALL_UNITS = dict(contact_point="m", pos="m", force="N", force_normal="N", force_tangential="N", delta="m")
#: Rows of a per-frame dataset written at a time (a block of frames, see :class:`_Buffered`).
FRAME_BLOCK_ROWS = 1 << 16


class StoreWriter:
    """Writes one run store the way py-pde's storages do: :meth:`start` opens the file under its
    temporary name and writes the static attributes and the box, :meth:`append` adds one frame of
    the atoms dump (with the same step's contacts), :meth:`end` writes what is known only at the end
    (steps, Coulomb cap counts, force balance, thermo, container motion), closes the file and renames
    it onto ``target``. Used as a context manager: leaving the block by an exception abandons the
    temporary (``dem_cases.atomic``) and turns a failed write into one :class:`DemRunError`.

    ``box``: the box as given to LIGGGHTS (m). ``source``: the atoms dump, as errors name it. ``friction``: {"particle": mu_pp, "wall": mu_pw,
    "wall_types": [types that are walls/base]}. ``profiles``: {name: dict(axis, edges)} -> number
    density per frame along ``axis`` in bins ``edges`` over the box cross-section. ``container``:
    {"amplitude": a (m), "omega": w (rad/s), "axis": k} prescribed motion. ``forces``: the particle
    contacts are stored as the forces LIGGGHTS applied, rebuilt from the per-atom dump, and every
    frame's force balance is checked (root attr ``applied_forces``); a balance over its tolerance
    abandons the store. ``sidecar``: write ParaView's sidecars next to ``target`` once it is
    complete (:func:`write_sidecar`).
    """

    def __init__(self, target: str | Path, *, scene: str, box: Box, timestep: float, friction: dict,
                 profiles: dict | None = None, container: dict | None = None, forces: AppliedForces | None = None,
                 sidecar: bool = True, source: str | Path = "the atoms dump"):
        self.target, self.scene, self.box, self.timestep, self.source = target, scene, box, timestep, source
        self.friction, self.profiles, self.container = friction, profiles, container
        self.forces, self.sidecar = forces, sidecar
        self._files = None  # the temporary's open contexts, from start to end
        self.n = None  # atoms per frame, from the first one
        self.steps, self.buffers, self.sinks, self.profile_datasets = [], {}, {}, {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        files, self._files = self._files, None
        return files.__exit__(*exc) if files is not None else False

    # ------------------------------------------------------------------------------------ start
    def start(self, attrs: dict) -> "StoreWriter":
        """Open the temporary file and write the static attributes (``attrs`` first) and the box."""
        files = contextlib.ExitStack()
        self._files = files
        tmp = files.enter_context(atomic_path(self.target, suffix=".h5.partial"))
        files.enter_context(_write_errors(self.target))
        self.h5, self.keep = files.enter_context(_h5_file(tmp))
        h5, keep = self.h5, self.keep
        _set_attrs(h5, attrs)
        h5.attrs["scene"] = self.scene
        h5.attrs["format_version"] = FORMAT_VERSION
        h5.attrs["timestep_s"] = float(self.timestep)
        h5.attrs["created_utc"] = _time.strftime("%Y-%m-%dT%H:%M:%SZ", _time.gmtime())
        h5.attrs["positions_source"] = ("float64 from the %.17g custom dump (dem_cases.dumps.iter_dump); "
                                        "MDAnalysis LAMMPSDUMP used as a cross-check")
        b = h5.create_group("box")
        keep(b.create_dataset("lo", data=self.box.lo)).attrs["unit"] = "m"
        keep(b.create_dataset("hi", data=self.box.hi)).attrs["unit"] = "m"
        keep(b.create_dataset("periodic", data=self.box.periodic))
        self.frames_group = h5.create_group("frames")
        return self

    def _first_frame(self, f: dumps.DumpFrame, ids: np.ndarray, contacts: bool, walls: bool) -> None:
        """The datasets the first frame sizes: particles, per-frame arrays, the groups of the local
        dumps given (``contacts``, ``walls``), profiles."""
        self.n, self.ids0 = len(ids), ids
        if self.n == 0:
            raise DemRunError(f"{self.source}: no atoms in the first frame")
        types = f.column("type").astype(np.int64)
        p = self.h5.create_group("particles")
        keep = self.keep
        keep(p.create_dataset("id", data=ids))
        keep(p.create_dataset("type", data=types))
        keep(p.create_dataset("radius", data=f.column("radius"))).attrs["unit"] = "m"
        keep(p.create_dataset("mass", data=f.column("mass"))).attrs["unit"] = "kg"
        self.has_omega = "omegax" in f.columns
        self._frame_datasets()
        self._contact_sinks(types, ids, contacts, walls)
        self._profile_datasets()

    def _frame_datasets(self) -> None:
        """frames/position, velocity, image (and omega), filled a block of frames at a time."""
        n, fr = self.n, self.frames_group
        spec = dict(position=("f8", "m"), velocity=("f8", "m/s"), image=("i4", None))
        if self.has_omega:
            spec["omega"] = ("f8", "rad/s")
        for (name, (dtype, unit)), key in zip(spec.items(), ("pos", "vel", "img", "om")):
            ds = self.keep(fr.create_dataset(name, (0, n, 3), maxshape=(None, n, 3), dtype=dtype, chunks=(1, n, 3),
                                             **_compression(dtype)))
            if unit:
                ds.attrs["unit"] = unit
            self.buffers[key] = _Buffered(ds, FRAME_BLOCK_ROWS // n)

    def _contact_sinks(self, types: np.ndarray, ids: np.ndarray, contacts: bool, walls: bool) -> None:
        """The contacts/ and wall_contacts/ groups with their sinks (``contacts``, ``walls``: a dump of
        each is given); ``types`` of the atoms ``ids`` (sorted) tell wall pairs."""
        friction = self.friction
        wall_types = np.asarray(friction.get("wall_types", []), np.int64)

        def mu_pair(cf):
            ti = types[np.searchsorted(ids, cf["id_i"].astype(np.int64))]
            tj = types[np.searchsorted(ids, cf["id_j"].astype(np.int64))]
            wall = np.isin(ti, wall_types) | np.isin(tj, wall_types)
            return np.where(wall, friction["wall"], friction["particle"]), wall

        if contacts:
            forces = self.forces
            keywords, n_history = contact_keywords(forces.material) if forces is not None else (CONTACT_KEYWORDS, 0)
            layout = dumps.pair_gran_local_layout(keywords, n_history)
            cg = self.h5.create_group("contacts")
            cg.attrs["layout"] = json.dumps(layout)
            cg.attrs["keywords"] = " ".join(keywords)
            cg.attrs["force_source"] = ("applied: rebuilt from the per-atom dump (dem_cases.applied_forces)"
                                        if forces is not None else "compute pair/gran/local as dumped")
            cg.attrs["compute"] = "pair/gran/local"
            cg.attrs["convention"] = ("force = force on i from j; pos_i, pos_j particle centres; "
                                      "delta = r_i + r_j - |x_i - x_j|")
            self.sinks["c"] = _ContactSink(cg, layout, CONTACT_FIELDS, CONTACT_UNITS, mu_pair)
        if walls:
            wlayout = dumps.wall_gran_local_layout(WALL_KEYWORDS)
            wg = self.h5.create_group("wall_contacts")
            wg.attrs["layout"] = json.dumps(wlayout)
            wg.attrs["keywords"] = " ".join(WALL_KEYWORDS)
            wg.attrs["compute"] = "wall/gran/local"
            wg.attrs["convention"] = "force = force on the particle; contact_point on the wall"
            self.sinks["w"] = _ContactSink(wg, wlayout, WALL_FIELDS, WALL_UNITS, lambda cf: (
                np.full(len(cf["id"]), friction["wall"]), np.ones(len(cf["id"]), bool)))

    def _profile_datasets(self) -> None:
        for name, spec in (self.profiles or {}).items():
            edges = np.asarray(spec["edges"], float)
            pg = self.h5.require_group("profiles")
            self.keep(pg.create_dataset(name.replace("density", "edges").replace("number_", ""),
                                        data=edges)).attrs["unit"] = "m"
            ds = self.keep(pg.create_dataset(name, (0, len(edges) - 1), maxshape=(None, len(edges) - 1), dtype="f8"))
            self.profile_datasets[name] = (spec, ds)
            ds.attrs["unit"] = "1/m^3"

    # ----------------------------------------------------------------------------------- append
    def append(self, raw: dumps.DumpFrame, contacts: _LocalDump | None = None,
               walls: _LocalDump | None = None) -> None:
        """Add one frame of the atoms dump and the same step's frames of the local dumps
        ``contacts`` (``pair/gran/local``) and ``walls`` (``wall/gran/local``), which the first frame
        decides to store (an empty frame where a dump has none at the step)."""
        f = dumps.atoms_sorted(raw)
        ids = f.column("id").astype(np.int64)
        source = self.source
        if self.n is None:
            self._first_frame(f, ids, contacts is not None, walls is not None)
        elif len(ids) != self.n or not np.array_equal(ids, self.ids0):
            raise DemRunError(f"{source}: frame at step {f.step} has {len(ids)} atoms, the first "
                              f"had {self.n} (atoms lost or created)")
        if not np.all(np.isfinite(f.data)):
            bad = sorted({f.columns[j] for j in np.nonzero(~np.isfinite(f.data))[1]})
            raise DemRunError(f"{source}: NaN or inf in the dump at step {f.step} "
                              f"(column {', '.join(bad)})")
        atoms_now = self.forces.atoms(f) if self.forces is not None else None
        x, img = self._wrapped(f)
        v = f.columns_of("vx", "vy", "vz")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            raise DemRunError(f"{source}: NaN or inf in positions/velocities at step {f.step}")
        self.buffers["pos"].add(x[None])
        self.buffers["vel"].add(v[None])
        self.buffers["img"].add(img[None])
        if self.has_omega:
            self.buffers["om"].add(f.columns_of("omegax", "omegay", "omegaz")[None])
        self._append_profiles(x)
        self.steps.append(f.step)
        for key, dump in (("c", contacts), ("w", walls)):
            if key in self.sinks:
                self._append_contacts(key, dump, f, atoms_now)

    def _wrapped(self, f: dumps.DumpFrame):
        """Positions (m) wrapped into the box along periodic axes, and the image counts with the wraps."""
        box, length = self.box, self.box.length
        x = f.columns_of("x", "y", "z")
        img = f.columns_of("ix", "iy", "iz").astype(np.int32) if "ix" in f.columns else np.zeros((self.n, 3), np.int32)
        for k in range(3):
            if box.periodic[k]:
                wraps = np.floor((x[:, k] - box.lo[k]) / length[k])
                x[:, k] -= wraps * length[k]
                img[:, k] += wraps.astype(np.int32)
        return x, img

    def _append_profiles(self, x: np.ndarray) -> None:
        length = self.box.length
        for name, (spec, ds) in self.profile_datasets.items():
            ax = spec["axis"]
            edges = np.asarray(spec["edges"])
            area = spec.get("area") or float(np.prod([length[j] for j in range(3) if j != ax]))
            counts, _ = np.histogram(x[:, ax], bins=edges)
            _append(ds, (counts / (np.diff(edges) * area))[None])

    def _append_contacts(self, key: str, dump: _LocalDump, f: dumps.DumpFrame, atoms_now) -> None:
        """The step's frame of one local dump into its sink (none at that step: an empty frame); the
        particle contacts as the forces that acted, with the frame's force balance, given ``forces``."""
        forces = self.forces if key == "c" else None
        applied = None
        if forces is not None:
            def applied(cf, step=f.step):
                return forces.contacts(atoms_now, step, cf)
        frame = dump.frame_at(f.step)
        cf, pair = self.sinks[key].add(frame, applied) if frame is not None else self.sinks[key].add(None)
        if forces is not None:
            forces.balance(atoms_now, f, pair, cf)

    # -------------------------------------------------------------------------------------- end
    def end(self, thermo: dict | None = None, late=None) -> dict:
        """Write what the whole run gives, close the file and rename it onto ``target``; the summary.

        ``thermo``: {name: (array, unit)} including "step". ``late()`` returns ``(attrs, thermo)``
        known only once the dumps' writer has finished (added to the attributes and ``thermo``).
        """
        if self.n is None:
            raise DemRunError(f"{self.source}: no frames")
        h5, keep, timestep = self.h5, self.keep, float(self.timestep)
        for buf in self.buffers.values():
            buf.flush()
        steps = np.asarray(self.steps, np.int64)
        keep(self.frames_group.create_dataset("step", data=steps))
        keep(self.frames_group.create_dataset("time", data=steps * timestep)).attrs["unit"] = "s"
        cap = {"contacts" if key == "c" else "wall_contacts": sink.finish() for key, sink in self.sinks.items()}
        h5.attrs["coulomb_cap"] = json.dumps(cap)
        summary = {"coulomb_cap": cap}
        if self.forces is not None:
            self.forces.check()
            summary["applied_forces"] = self.forces.summary()
            h5.attrs["applied_forces"] = json.dumps(summary["applied_forces"])
        if late is not None:
            more_attrs, more_thermo = late()
            _set_attrs(h5, more_attrs)
            thermo = {**(thermo or {}), **(more_thermo or {})}
        if thermo:
            self._write_thermo(thermo)
        if self.container:
            self._write_container(steps * timestep)
        summary.update(n_frames=len(steps), n_atoms=self.n, n_contacts=cap.get("contacts", {}).get("n_contacts", 0),
                       n_wall_contacts=cap.get("wall_contacts", {}).get("n_contacts", 0))
        files, self._files = self._files, None
        files.close()  # the file's close, then the rename; an error on the way abandons the temporary
        if self.sidecar:
            write_sidecar(self.target)
        return summary

    def _write_thermo(self, thermo: dict) -> None:
        tg = self.h5.create_group("thermo")
        for name, (arr, unit) in thermo.items():
            ds = self.keep(tg.create_dataset(name, data=np.asarray(arr)))
            if unit:
                ds.attrs["unit"] = unit
        if "step" in thermo:
            time = np.asarray(thermo["step"][0]) * float(self.timestep)
            self.keep(tg.create_dataset("time", data=time)).attrs["unit"] = "s"

    def _write_container(self, t: np.ndarray) -> None:
        """container/displacement: the prescribed a sin(w t) at the frames' times ``t`` (s), in m."""
        container = self.container
        cg = self.h5.create_group("container")
        disp = container["amplitude"] * np.sin(container["omega"] * t)
        self.keep(cg.create_dataset("displacement", data=disp)).attrs["unit"] = "m"
        for k, v in container.items():
            cg.attrs[k] = v


def write_store(target: str | Path, *, scene: str, attrs: dict, box_lo, box_hi, periodic, timestep: float,
                atoms_dump: Path, contacts_dump: Path | None, wall_dump: Path | None,
                friction: dict, thermo: dict | None = None, profiles: dict | None = None,
                container: dict | None = None, finished=None, late=None,
                forces: AppliedForces | None = None, sidecar: bool = True) -> dict:
    """Convert the dumps of one case into ``target`` (atomically) with a :class:`StoreWriter` (which
    says what ``friction``, ``profiles``, ``container``, ``forces``, ``sidecar`` are; ``thermo`` and
    ``late`` are :meth:`StoreWriter.end`'s). Returns a summary dict.

    ``finished`` (a :class:`threading.Event`): the dumps are still being written, and are read as
    they grow until it is set (see :class:`dem_cases.dumps.Growing`); an exception from ``late()``
    abandons the store. A caller that moves the store passes ``sidecar=False`` and writes the
    sidecars where it ends up (they name the store by its absolute path).
    """
    box = Box(np.asarray(box_lo, float), np.asarray(box_hi, float), np.asarray(periodic, bool))
    with StoreWriter(target, scene=scene, box=box, timestep=timestep, friction=friction, profiles=profiles,
                     container=container, forces=forces, sidecar=sidecar, source=atoms_dump) as writer:
        writer.start(attrs)
        # the local dumps are opened (their first frames read) once the store's file is
        contacts, walls = (None if path is None else _LocalDump(path, finished) for path in (contacts_dump, wall_dump))
        for raw in dumps.iter_dump(atoms_dump, growing=_growing(finished)):
            writer.append(raw, contacts, walls)
        return writer.end(thermo, late)


def sidecar_text(path) -> str:
    """The XDMF description of a run store's particles that ParaView's default reader opens: per
    frame (a temporal collection at the frame times) a point cloud at the particle centres with
    ``radius [m]``, ``mass [kg]``, ``type``, ``id``, ``velocity [m/s]`` and, with rotation,
    ``omega [rad/s]`` (a Glyph of type Sphere scaled by ``radius [m]`` with factor 2 draws the
    grains)."""
    with h5py.File(path, "r") as h:
        ref = h5_reference(path)
        n_frames, n = h["frames/position"].shape[:2]
        per_frame = [(name, "frames/" + name, str(h["frames/" + name].attrs.get("unit", "")))
                     for name in ("velocity", "omega") if "frames/" + name in h]
        fixed = "".join(attribute_xml(name, str(h["particles/" + name].attrs.get("unit", "")), 1,
                                      hdf_item(ref, "particles/" + name, (n,), **number))
                        for name, number in (("radius", {}), ("mass", {}), ("type", dict(number="Int")),
                                             ("id", dict(number="Int"))))
        grids = []
        for k in range(n_frames):
            moving = "".join(attribute_xml(name, unit, 3, hdf_item(ref, ds, (n_frames, n, 3), k))
                             for name, ds, unit in per_frame)
            grids.append((f"particles {k}", f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
                          f'<Geometry GeometryType="XYZ">{hdf_item(ref, "frames/position", (n_frames, n, 3), k)}'
                          f'</Geometry>{fixed}{moving}'))
        return xdmf_document("particles", grids, [float(t) for t in h["frames/time"][()]])


def contacts_sidecar_text(path) -> str | None:
    """The XDMF description of a run store's particle contacts (None without any): per frame a line
    between the two particles' centres for each contact, with ``force [N]`` (on i from j, as it acted),
    ``force_normal [N]``, ``force_tangential [N]`` and ``delta [m]`` on the lines (cell data). A pair
    across a periodic boundary is drawn as a point at i (its line would cross the box)."""
    with h5py.File(path, "r") as h:
        if "contacts/offsets" not in h:
            return None
        ref = h5_reference(path)
        n_frames, n = h["frames/position"].shape[:2]
        ids, offsets = h["particles/id"][()], h["contacts/offsets"][()]
        rows_i, rows_j = (np.searchsorted(ids, h[f"contacts/{c}"][()]) for c in ("id_i", "id_j"))
        rows_j = np.where(h["contacts/periodic"][()], rows_i, rows_j) if "contacts/periodic" in h else rows_j
        on_lines = [(name, 3 if h[f"contacts/{name}"].ndim == 2 else 1, h[f"contacts/{name}"].shape)
                    for name in ("force", "force_normal", "force_tangential", "delta") if f"contacts/{name}" in h]
        grids = []
        for k in range(n_frames):
            a, b = int(offsets[k]), int(offsets[k + 1])
            pairs = " ".join(f"{i} {j}" for i, j in zip(rows_i[a:b].tolist(), rows_j[a:b].tolist()))
            cells = "".join(attribute_xml(name, str(h[f"contacts/{name}"].attrs.get("unit", "")), n_comp,
                                          hdf_item(ref, f"contacts/{name}", shape, (a, b)), center="Cell")
                            for name, n_comp, shape in on_lines) if b > a else ""
            # a frame without contacts: no cells (an empty Polyline aborts ParaView's reader)
            lines = (f'<Topology TopologyType="Polyline" NodesPerElement="2" NumberOfElements="{b - a}">'
                     f'<DataItem Format="XML" NumberType="Int" Dimensions="{b - a} 2">{pairs}</DataItem></Topology>'
                     if b > a else '<Topology TopologyType="Polyvertex" NumberOfElements="0"/>')
            grids.append((f"contacts {k}", f'{lines}<Geometry GeometryType="XYZ">'
                          f'{hdf_item(ref, "frames/position", (n_frames, n, 3), k)}</Geometry>{cells}'))
        return xdmf_document("contacts", grids, [float(t) for t in h["frames/time"][()]])


def write_sidecar(path) -> Path:
    """Write ``run.xdmf`` (the particles, :func:`sidecar_text`) and, when the store has particle
    contacts, ``run.contacts.xdmf`` (:func:`contacts_sidecar_text`) next to the run store ``path``
    (atomically), for ParaView. Returns the particles' sidecar."""
    path = Path(path)
    contacts = contacts_sidecar_text(path)
    if contacts is not None:
        write_text_atomic(path.with_suffix(".contacts.xdmf"), contacts)
    return write_text_atomic(path.with_suffix(".xdmf"), sidecar_text(path))


def verify_with_mdanalysis(store_path: Path, atoms_dump: Path, timestep: float) -> dict:
    """Cross-check a store against MDAnalysis' reading of the per-atom dump (first and last frame).

    Raises DemRunError on a mismatch: frame count, time, positions beyond float32 precision (after
    undoing MDAnalysis' shift and the periodic wrap), velocities.
    """
    u = dumps.mda_universe(atoms_dump, timestep)
    los = dumps.dump_box_lo(atoms_dump)
    with RunStore(store_path) as rs:
        if len(u.trajectory) != rs.n_frames:
            raise DemRunError(f"verification: MDAnalysis reads {len(u.trajectory)} frames, store has {rs.n_frames}")
        length = rs.box.hi - rs.box.lo
        scale = float(np.max(np.abs(np.r_[rs.box.lo, rs.box.hi])))
        worst = 0.0
        for k in sorted({0, rs.n_frames - 1}):
            ts = u.trajectory[k]
            fr = rs.frame(k)
            order = np.argsort(u.atoms.ids)
            pos = dumps.mda_true_positions(u.atoms.positions[order], los[k])
            dx = pos - fr.position
            for a in range(3):
                if rs.box.periodic[a]:
                    dx[:, a] -= length[a] * np.round(dx[:, a] / length[a])
            err = float(np.max(np.abs(dx)))
            tol = 1e-6 * scale + 1e-9
            if err > tol:
                raise DemRunError(f"verification: frame {k} positions differ from MDAnalysis by {err:.3g} m "
                                  f"(> {tol:.3g} m)")
            vel = np.asarray(u.atoms.velocities[order], float)
            verr = float(np.max(np.abs(vel - fr.velocity)))
            vtol = 1e-6 * (float(np.max(np.abs(fr.velocity))) + 1e-12)
            if verr > vtol:
                raise DemRunError(f"verification: frame {k} velocities differ from MDAnalysis by {verr:.3g} m/s")
            if abs(ts.time - fr.time) > 1e-9 * max(1.0, abs(fr.time)):
                raise DemRunError(f"verification: frame {k} time {ts.time} vs store {fr.time}")
            worst = max(worst, err)
    return dict(mdanalysis_frames=len(u.trajectory), max_position_difference_m=worst)


# ------------------------------------------------------------------------------------------ reader
@dataclass(frozen=True)
class Box:
    lo: np.ndarray
    hi: np.ndarray
    periodic: np.ndarray

    @property
    def length(self) -> np.ndarray:
        return self.hi - self.lo


@dataclass(frozen=True)
class Frame:
    """One stored frame (SI): rows follow ``ids`` (sorted)."""

    index: int
    time: float  # s from the start of production
    step: int
    ids: np.ndarray
    types: np.ndarray
    radius: np.ndarray  # m
    mass: np.ndarray  # kg
    position: np.ndarray  # (N,3) m, wrapped into the box along periodic axes
    velocity: np.ndarray  # (N,3) m/s
    image: np.ndarray  # (N,3) int
    omega: np.ndarray | None = None  # (N,3) rad/s

    def __len__(self) -> int:
        return len(self.ids)

    def __repr__(self) -> str:
        return f"<Frame {self.index} at t = {self.time:.6g} s with {len(self)} particles>"

    def select(self, types) -> "Frame":
        """The particles of type ``types`` (one type or several) only, as a Frame with those rows."""
        keep = np.isin(self.types, np.atleast_1d(types))
        rows = {name: getattr(self, name)[keep] for name in ("ids", "types", "radius", "mass", "position",
                                                             "velocity", "image")}
        return Frame(index=self.index, time=self.time, step=self.step, omega=None if self.omega is None
                     else self.omega[keep], **rows)


def decode_attrs(attrs) -> dict:
    """HDF5 attributes as plain Python: bytes decoded, JSON strings parsed, numpy scalars unwrapped."""
    out = {}
    for k, v in attrs.items():
        if isinstance(v, bytes):
            v = v.decode()
        if isinstance(v, str) and v[:1] in "{[":
            try:
                v = json.loads(v)
            except ValueError:
                pass
        out[k] = v.item() if isinstance(v, np.generic) else v
    return out


#: Datasets every run store has, with their shapes in terms of F (frames) and N (particles).
REQUIRED = {"box/lo": (3,), "box/hi": (3,), "box/periodic": (3,), "particles/id": ("N",), "particles/type": ("N",),
            "particles/radius": ("N",), "particles/mass": ("N",), "frames/time": ("F",), "frames/step": ("F",),
            "frames/position": ("F", "N", 3), "frames/velocity": ("F", "N", 3), "frames/image": ("F", "N", 3)}
#: Per-contact datasets that must be finite where they are stored.
FINITE_CONTACT_FIELDS = ("force", "force_normal", "force_tangential", "delta", "pos_i", "pos_j", "pos",
                         "contact_point")
#: What h5py raises on a damaged file (a broken B-tree, a failed filter, a truncated chunk).
_DAMAGE = (OSError, KeyError, RuntimeError, ValueError, TypeError)


class RunStore:
    """Read a ``run.h5``: ``with RunStore(path) as rs: rs.frame(k)``. Loads one frame at a time.

    What is read is validated: the datasets of ``REQUIRED`` with consistent shapes, a finite box
    with lo < hi, finite positive radii and masses, finite times; each frame's positions and
    velocities and each frame's contact forces finite. A damaged file or a bad value is a
    DemInputError naming the store, the dataset and the frame."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise DemInputError(f"run store {self.path}: not found")
        try:
            self._h5 = h5py.File(self.path, "r")
        except OSError as exc:
            raise DemInputError(f"run store {self.path}: not an HDF5 file ({exc})") from None
        h = self._h5
        self._datasets: dict[str, h5py.Dataset] = {}
        self._groups: dict[str, tuple] = {}
        try:
            if "frames" not in h or "format_version" not in h.attrs:
                raise DemInputError(f"run store {self.path}: not a dcw run store")
            self._check_layout()
            self.box = Box(self._read("box/lo"), self._read("box/hi"), self._read("box/periodic").astype(bool))
            self.ids = self._read("particles/id")
            self.types = self._read("particles/type")
            self.radius = self._read("particles/radius")
            self.mass = self._read("particles/mass")
            self.times = self._read("frames/time")
            self.steps = self._read("frames/step")
            self._has_omega = "omega" in h["frames"]
            self._check_values()
        except BaseException:
            h.close()
            raise

    def _damaged(self, what: str, exc: BaseException) -> DemInputError:
        return DemInputError(f"run store {self.path}: {what} cannot be read, the file is damaged "
                             f"({' '.join(str(exc).split()) or type(exc).__name__})")

    def _dataset(self, name: str) -> h5py.Dataset:
        """The open dataset ``name``, kept: a handle opened once keeps HDF5's chunk cache, so that
        consecutive frames' contact rows, which share compressed chunks, decompress each chunk
        once instead of once per frame and column."""
        ds = self._datasets.get(name)
        if ds is None:
            ds = self._datasets[name] = self._h5[name]
        return ds

    def _read(self, name: str, index=()):
        """A dataset (or ``index`` of it), a damaged one a one-line error."""
        try:
            return self._dataset(name)[index]
        except _DAMAGE as exc:
            where = (f"[{index.start}:{index.stop}]" if isinstance(index, slice) else
                     "" if index == () else f"[{index}]")
            raise self._damaged(name + where, exc) from None

    def _check_layout(self):
        try:
            shapes = {name: self._h5[name].shape for name in REQUIRED if name in self._h5}
        except _DAMAGE as exc:
            raise self._damaged("the layout", exc) from None
        missing = [name for name in REQUIRED if name not in shapes]
        if missing:
            raise DemInputError(f"run store {self.path}: no {', '.join(missing)}: not a complete dcw run store")
        dims = {"F": shapes["frames/time"][0] if shapes["frames/time"] else None,
                "N": shapes["particles/id"][0] if shapes["particles/id"] else None}
        for name, want in REQUIRED.items():
            expect = tuple(dims.get(d, d) if isinstance(d, str) else d for d in want)
            if shapes[name] != expect:
                raise DemInputError(f"run store {self.path}: {name} has shape {shapes[name]}, expected {expect} "
                                    f"({dims['F']} frames of {dims['N']} particles)")
        if "frames/omega" in self._h5 and self._h5["frames/omega"].shape != shapes["frames/position"]:
            raise DemInputError(f"run store {self.path}: frames/omega has shape {self._h5['frames/omega'].shape}, "
                                f"expected {shapes['frames/position']}")

    def _check_values(self):
        lo, hi = self.box.lo, self.box.hi
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise DemInputError(f"run store {self.path}: box/lo = {lo.tolist()}, box/hi = {hi.tolist()} m: "
                                f"need finite lo < hi")
        for name, values in (("particles/radius", self.radius), ("particles/mass", self.mass)):
            bad = np.flatnonzero(~(np.isfinite(values) & (values > 0)))
            if bad.size:
                raise DemInputError(f"run store {self.path}: {name} = {float(values[bad[0]])!r} for particle id "
                                    f"{int(self.ids[bad[0]])}: must be finite and > 0")
        bad = np.flatnonzero(~np.isfinite(self.times))
        if bad.size:
            raise DemInputError(f"run store {self.path}: frames/time[{bad[0]}] = {float(self.times[bad[0]])!r}: not finite")

    def _finite(self, what: str, k: int, values, ids=None) -> None:
        rows = np.flatnonzero(~np.all(np.isfinite(np.reshape(values, (len(values), -1))), axis=1)) if len(values) else []
        if len(rows):
            who = f"particle id {int(ids[rows[0]])}" if ids is not None else f"row {int(rows[0])}"
            raise DemInputError(f"run store {self.path}: frame {k}: NaN or inf in {what} ({who}; "
                                f"{len(rows)} of {len(values)} rows): the run it holds is not usable")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __len__(self) -> int:
        """The number of frames."""
        return self.n_frames

    def __iter__(self):
        """The frames in order, one loaded at a time (``for frame in rs: frame.select(types=1)``)."""
        return (self.frame(k) for k in range(self.n_frames))

    def __getitem__(self, k: int) -> Frame:
        return self.frame(k)

    def __repr__(self) -> str:
        types, counts = np.unique(self.types, return_counts=True)
        kinds = ", ".join(f"type {t}: {c}" for t, c in zip(types.tolist(), counts.tolist()))
        return f"<RunStore {self.path.name}: {self.n_frames} frames of {self.n_atoms} particles ({kinds})>"

    def of_type(self, types) -> np.ndarray:
        """Which particles (rows, in id order) are of type ``types`` (one type or several): a boolean mask."""
        return np.isin(self.types, np.atleast_1d(types))

    def close(self):
        self._datasets.clear()
        self._h5.close()

    @property
    def h5(self) -> h5py.File:
        return self._h5

    @property
    def n_frames(self) -> int:
        return len(self.times)

    @property
    def n_atoms(self) -> int:
        return len(self.ids)

    @property
    def attrs(self) -> dict:
        """Root attributes, JSON ones decoded."""
        return decode_attrs(self._h5.attrs)

    def _k(self, k):
        if not -self.n_frames <= k < self.n_frames:
            raise DemInputError(f"frame {k}: the store has {self.n_frames} frames")
        return k % self.n_frames

    def frame(self, k: int) -> Frame:
        k = self._k(k)
        position = self._read("frames/position", k)
        velocity = self._read("frames/velocity", k)
        omega = self._read("frames/omega", k) if self._has_omega else None
        for name, values in (("frames/position", position), ("frames/velocity", velocity), ("frames/omega", omega)):
            if values is not None:
                self._finite(name, k, values, self.ids)
        return Frame(index=k, time=float(self.times[k]), step=int(self.steps[k]), ids=self.ids,
                     types=self.types, radius=self.radius, mass=self.mass,
                     position=position, velocity=velocity, image=self._read("frames/image", k), omega=omega)

    def _group_layout(self, group: str) -> tuple | None:
        """A contact group's (offsets, column names, rows), read once: None if the store has no such group."""
        if group not in self._groups:
            if group not in self._h5:
                self._groups[group] = None
            else:
                names = [name for name in self._h5[group] if name != "offsets"]
                rows = min(self._dataset(f"{group}/{name}").shape[0] for name in names) if names else 0
                self._groups[group] = (self._read(f"{group}/offsets"), names, rows)
        return self._groups[group]

    def _contacts(self, group, k) -> dict:
        k = self._k(k)
        layout = self._group_layout(group)
        if layout is None:
            return {}
        all_offsets, names, rows = layout
        offsets = all_offsets[k:k + 2]
        if len(offsets) != 2 or not 0 <= offsets[0] <= offsets[1] <= rows:
            raise DemInputError(f"run store {self.path}: {group}/offsets[{k}:{k + 2}] = {offsets.tolist()}: "
                                f"not increasing offsets into its {rows} contact rows")
        a, b = (int(x) for x in offsets)
        out = {name: self._read(f"{group}/{name}", np.s_[a:b]) for name in names}
        for name in FINITE_CONTACT_FIELDS:
            if name in out:
                self._finite(f"{group}/{name}", k, out[name])
        return out

    def contacts(self, k: int) -> dict:
        """Particle-particle contacts of frame k: dict of arrays (see the module docstring)."""
        return self._contacts("contacts", k)

    def wall_contacts(self, k: int) -> dict:
        """Mesh-wall contacts of frame k ({} if the scene has no mesh wall)."""
        return self._contacts("wall_contacts", k)

    def thermo(self) -> dict:
        return {k: self._read(f"thermo/{k}") for k in self._h5["thermo"]} if "thermo" in self._h5 else {}
