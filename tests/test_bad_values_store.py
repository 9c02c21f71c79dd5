"""What the run-store reader reads is validated: damaged files, missing datasets, NaN and inf.

The reference store is a real LIGGGHTS run (``dem_cases/data/cg_reference/inclined_small.run.h5``);
each test damages a copy the way a disk, a copy or a crash would, and asserts that the reader
answers with one DemInputError naming the store, the dataset and the frame, never another exception.
"""
import random
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem_cases.errors import DemInputError
from dem_cases.store import RunStore

REFERENCE = Path(__file__).resolve().parent.parent / "dem_cases/data/cg_reference/inclined_small.run.h5"


def read_everything(path):
    """Every frame, every contact table and the thermo series, as `dcw cg` reads them."""
    with RunStore(path) as rs:
        for k in range(rs.n_frames):
            rs.frame(k)
            rs.contacts(k)
            rs.wall_contacts(k)
        rs.thermo()
        return rs.n_frames, rs.n_atoms


def copy_with(tmp_path, change, name="s.h5"):
    p = tmp_path / name
    shutil.copy(REFERENCE, p)
    with h5py.File(p, "r+") as f:
        change(f)
    return p


def test_reference_store_reads_whole():
    assert read_everything(REFERENCE) == (6, 268)


@pytest.mark.parametrize("dataset", ["box/hi", "box/lo", "particles/mass", "frames/time", "frames/velocity",
                                     "frames/image"])
def test_missing_dataset(tmp_path, dataset):
    p = copy_with(tmp_path, lambda f: f.__delitem__(dataset))
    with pytest.raises(DemInputError) as exc:
        RunStore(p)
    assert str(exc.value) == f"run store {p}: no {dataset}: not a complete dcw run store"


@pytest.mark.parametrize("dataset, frame, row, value", [
    ("frames/position", 1, 3, np.nan), ("frames/position", 5, 267, -np.inf),
    ("frames/velocity", 0, 0, np.inf), ("frames/omega", 2, 10, np.nan)])
def test_non_finite_frame_values(tmp_path, dataset, frame, row, value):
    def change(f):
        data = f[dataset][frame]
        data[row, 1] = value
        f[dataset][frame] = data
    p = copy_with(tmp_path, change)
    with RunStore(p) as rs:
        ids = rs.ids
        for k in range(frame):
            rs.frame(k)  # the frames before are fine
        with pytest.raises(DemInputError) as exc:
            rs.frame(frame)
    assert str(exc.value) == (f"run store {p}: frame {frame}: NaN or inf in {dataset} (particle id {ids[row]}; "
                              f"1 of 268 rows): the run it holds is not usable")


@pytest.mark.parametrize("dataset", ["force", "force_normal", "force_tangential", "delta"])
def test_non_finite_contact_values(tmp_path, dataset):
    with h5py.File(REFERENCE) as f:
        offsets = f["contacts/offsets"][()]
    row = int(offsets[2]) + 1  # the second contact of frame 2

    def change(f):
        data = f[f"contacts/{dataset}"][()]
        data[row] = np.nan
        f[f"contacts/{dataset}"][...] = data
    p = copy_with(tmp_path, change)
    with RunStore(p) as rs:
        rs.contacts(1)
        with pytest.raises(DemInputError, match=rf"frame 2: NaN or inf in contacts/{dataset} \(row 1; 1 of "):
            rs.contacts(2)


@pytest.mark.parametrize("change, text", [
    (lambda f: f["box/hi"].__setitem__(Ellipsis, f["box/lo"][()] - 1.0), "need finite lo < hi"),
    (lambda f: f["box/lo"].__setitem__(0, np.nan), "need finite lo < hi"),
    (lambda f: f["particles/radius"].__setitem__(7, 0.0), "particles/radius = 0.0 for particle id 8: must be finite and > 0"),
    (lambda f: f["particles/mass"].__setitem__(0, -1e-5), "particles/mass = -1e-05 for particle id 1"),
    (lambda f: f["frames/time"].__setitem__(3, np.inf), "frames/time[3] = inf: not finite"),
    (lambda f: (f["frames"].__delitem__("position"), f["frames"].create_dataset("position", data=np.zeros((6, 2, 3)))),
     "frames/position has shape (6, 2, 3), expected (6, 268, 3) (6 frames of 268 particles)"),
    (lambda f: f["contacts/offsets"].__setitem__(3, 10 ** 9), "contacts/offsets[2:4]"),
])
def test_inconsistent_values(tmp_path, change, text):
    p = copy_with(tmp_path, change)
    with pytest.raises(DemInputError) as exc:
        read_everything(p)
    assert text in str(exc.value) and str(p) in str(exc.value)


def test_garbled_bytes_are_refused_or_harmless(tmp_path):
    """Overwrite random stretches of the file (seeded): each copy either reads whole, or is refused with a
    DemInputError; no other exception escapes. Most of the file is compressed frame and contact data,
    so most overwrites must be caught."""
    good = bytearray(REFERENCE.read_bytes())
    rng = random.Random(20261215)
    outcomes = []
    for trial in range(40):
        data = bytearray(good)
        start, length = rng.randrange(len(data)), rng.choice([8, 64, 512])
        data[start:start + length] = bytes(rng.randrange(256) for _ in range(len(data[start:start + length])))
        p = tmp_path / f"g{trial}.h5"
        p.write_bytes(bytes(data))
        try:
            read_everything(p)
            outcomes.append("read")
        except DemInputError as exc:
            assert str(p) in str(exc) and "\n" not in str(exc)
            outcomes.append("refused")
    assert outcomes.count("refused") >= 20, outcomes
