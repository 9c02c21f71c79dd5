"""Frame sources of the analysis pass (``coarse.analysis``): a run store or a LIGGGHTS dump pair.

Both give one frame at a time, in SI units and true LIGGGHTS coordinates, particle rows sorted by id:

- a run store ``run.h5`` (``dem_cases.store.RunStore``), with its particle and wall contacts, its
  gravity, base type and driving period from the scene's attributes;
- a LIGGGHTS ``dump custom`` with columns ``id type x y z vx vy vz radius mass`` (or ``xu yu zu``;
  any order, other columns ignored; float64 through ``dem_cases.dumps.iter_dump``), optionally
  with a ``dump local`` of ``compute pair/gran/local`` whose ``c_ID[k]`` columns mean the keywords
  given by ``contact_columns`` (LIGGGHTS writes them in a fixed order whatever order they were
  listed in; see ``dem_cases.dumps``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from coarse.analysis import Frame, System
from coarse.grid import Domain
from dem_cases import dumps
from dem_cases.errors import DemInputError

#: The contact keywords the project's scenes give ``compute pair/gran/local``.
DEFAULT_CONTACT_COLUMNS = ("pos", "id", "force", "force_normal", "force_tangential", "delta")
ATOM_COLUMNS = ("id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass")
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


class StoreSource:
    """Frames of a ``run.h5`` (see ``dem_cases.store``)."""

    kind = "run store"

    def __init__(self, path):
        # Imported here on purpose: the store module pulls in the scenes and scipy.spatial (0.5 s of
        # start-up) that coarse-graining a dump never needs.
        from dem_cases.store import RunStore

        self.path = Path(path)
        self.store = rs = RunStore(path)
        scene = rs.attrs.get("scene_attrs") or {}
        # vibrated scenes record their driving frequency (Hz): the period of a phase average
        period = scene.get("period_s") or (1.0 / scene["frequency"] if scene.get("frequency") else None)
        self.system = System(ids=rs.ids, types=rs.types, radius=rs.radius, mass=rs.mass,
                             domain=Domain(rs.box.lo, rs.box.hi, rs.box.periodic),
                             boundary_types=tuple(int(t) for t in np.atleast_1d(scene["base_type"]))
                             if "base_type" in scene else (),
                             gravity=np.asarray(scene["gravity"], dtype=float) if "gravity" in scene else None,
                             period_s=period, has_contacts="contacts" in rs.h5)
        self.times = rs.times

    @property
    def n_frames(self) -> int:
        return self.store.n_frames

    def frame(self, k: int) -> Frame:
        f = self.store.frame(k)
        return Frame(index=f.index, time=f.time, step=f.step, position=f.position, velocity=f.velocity,
                     contacts=self.store.contacts(k), wall_contacts=self.store.wall_contacts(k), omega=f.omega)

    def close(self):
        self.store.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class DumpSource:
    """Frames of a LIGGGHTS ``dump custom`` (+ optional ``dump local`` contacts), read at float64."""

    kind = "LIGGGHTS dump"

    def __init__(self, path, contacts=None, contact_columns=None, timestep: float | None = None):
        self.path = Path(path)
        frames = dumps.read_particle_frames(self.path)
        cols0 = frames[0].columns
        # unwrapped coordinates do as well: the kernels wrap periodic axes themselves
        self._xyz = ("x", "y", "z") if all(c in cols0 for c in "xyz") or not all(c in cols0 for c in ("xu", "yu", "zu")) \
            else ("xu", "yu", "zu")
        missing = [c for c in ATOM_COLUMNS if c not in cols0 and not (c in "xyz" and self._xyz[0] == "xu")]
        if missing:
            raise DemInputError(f"dump {self.path}: columns {', '.join(missing)} missing; a custom dump for "
                                f"dcw cg needs {' '.join(ATOM_COLUMNS)} (has {' '.join(frames[0].columns)})")
        n0 = len(frames[0])
        for f in frames:
            if len(f) != n0:
                raise DemInputError(f"dump {self.path}: step {f.step} has {len(f)} particles, step "
                                    f"{frames[0].step} has {n0}; all frames need the same particles")
            if f.kind != "atoms":
                raise DemInputError(f"dump {self.path}: step {f.step} is a dump local block, not dump custom")
        ids0 = frames[0].column("id")
        for f in frames:
            if not np.array_equal(f.column("id"), ids0):
                raise DemInputError(f"dump {self.path}: step {f.step} holds other particle ids than step {frames[0].step}")
        self._frames = frames
        first = frames[0]
        steps = np.array([f.step for f in frames], dtype=np.int64)
        self.times = (steps - steps[0]) * timestep if timestep else np.full(len(frames), np.nan)
        # the contact dump is indexed, not read: each frame's contacts are parsed when it is handed out
        self._contacts, self._layout = None, None
        if contacts is not None:
            keywords = tuple(contact_columns or DEFAULT_CONTACT_COLUMNS)
            self._layout = layout = dumps.pair_gran_local_layout(keywords)
            need = [k for k in ("pos_i", "pos_j", "id_i", "id_j", "force") if k not in layout]
            if need:
                raise DemInputError(f"--contact-columns = {','.join(keywords)}: lacks {', '.join(need)}; "
                                    "dcw cg needs at least pos, id, force (and delta for base contacts)")
            self._contacts = dumps.DumpIndex(contacts)
            absent = [int(s) for s in steps if int(s) not in self._contacts]
            if absent:
                raise DemInputError(f"contacts {contacts}: no block for step(s) {absent[:5]} of the particle dump")
        self.system = System(ids=ids0.astype(np.int64), types=first.column("type").astype(np.int64),
                             radius=first.column("radius").copy(), mass=first.column("mass").copy(),
                             domain=Domain(first.box_lo, first.box_hi, first.periodic), has_contacts=contacts is not None)

    @property
    def n_frames(self) -> int:
        return len(self._frames)

    def frame(self, k: int) -> Frame:
        f = self._frames[k]
        contacts = self._contacts.contact_fields(f.step, self._layout) if self._contacts is not None else {}
        if contacts:
            contacts = dict(contacts)
            for key in ("id_i", "id_j"):
                contacts[key] = contacts[key].astype(np.int64)
        return Frame(index=k, time=float(self.times[k]), step=int(f.step), position=f.columns_of(*self._xyz),
                     velocity=f.columns_of("vx", "vy", "vz"), contacts=contacts, wall_contacts={})

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def is_hdf5(path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(8) == HDF5_SIGNATURE


def open_source(path, contacts=None, contact_columns=None, timestep=None):
    """A run store or a LIGGGHTS custom dump, by content (HDF5 signature) rather than by name."""
    path = Path(path)
    if not path.exists():
        raise DemInputError(f"input {path}: not found")
    if is_hdf5(path):
        if contacts is not None:
            raise DemInputError("--contacts: only for a LIGGGHTS dump input; a run store holds its own contacts")
        return StoreSource(path)
    return DumpSource(path, contacts=contacts, contact_columns=contact_columns, timestep=timestep)
