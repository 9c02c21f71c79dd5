"""The run store written beside LIGGGHTS (dem_cases.conversion, dumps.Growing).

The claims: a dump read while it is written, in pieces cut anywhere (mid-header, mid-number), gives
the frames of the finished file bit for bit; a writer that stops mid-block leaves a truncated-file
error, not a short store; a real LIGGGHTS case converted beside the run writes the store the
conversion after the run writes from the same dumps; a failed run leaves no store and no partial.
"""
from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem_cases import dumps
from dem_cases.conversion import Conversion
from dem_cases.errors import DemInputError, DemRunError
from dem_cases.runner import _store_writer, run_dem
from dem_cases.scenes import get_scene
from tests.coarse.test_field_combinations import synthetic_run
from tests.dem_cases.conftest import needs_liggghts


def _write_in_pieces(src: bytes, dst: Path, cuts, finished: threading.Event, stop_at: int | None = None):
    """Append ``src`` to ``dst`` in pieces ending at the offsets ``cuts``, pausing between them,
    then set ``finished`` (after ``stop_at`` bytes if given: a writer that died)."""
    end = len(src) if stop_at is None else stop_at
    with open(dst, "wb") as fh:
        at = 0
        for c in [*sorted(c for c in cuts if c < end), end]:
            fh.write(src[at:c])
            fh.flush()
            at = c
            time.sleep(0.02)
    finished.set()


def _cuts(text: bytes) -> list[int]:
    """Offsets inside every kind of place: a header line, a number, between rows, between blocks."""
    i = text.find(b"ITEM: BOX")
    j = text.find(b"ITEM: ATOMS")
    row = text.find(b"\n", j) + 1
    second = text.find(b"ITEM: TIMESTEP", 10)
    return [5, i + 7, row + 3, row + 40, second, second + 1, len(text) - 2]


@pytest.mark.parametrize("which", ["atoms", "contacts"])
def test_a_growing_dump_reads_as_the_finished_one(tmp_path, which):
    atoms, local, _ = synthetic_run(tmp_path, n_frames=4)
    src = Path(atoms if which == "atoms" else local)
    text = src.read_bytes()
    want = dumps.read_dump(src)
    finished = threading.Event()
    dst = tmp_path / "growing.dump"
    writer = threading.Thread(target=_write_in_pieces, args=(text, dst, _cuts(text), finished))
    writer.start()  # the reader may start before the file exists
    got = list(dumps.iter_dump(dst, growing=dumps.Growing(finished, poll_s=0.005)))
    writer.join()
    assert [f.step for f in got] == [f.step for f in want]
    for a, b in zip(got, want):
        assert a.columns == b.columns and a.data.tobytes() == b.data.tobytes()


def test_a_writer_that_stops_mid_block_is_a_truncated_file(tmp_path):
    atoms, _, _ = synthetic_run(tmp_path, n_frames=3)
    text = Path(atoms).read_bytes()
    finished = threading.Event()
    dst = tmp_path / "died.dump"
    writer = threading.Thread(target=_write_in_pieces, args=(text, dst, [100], finished, len(text) - 30))
    writer.start()
    with pytest.raises(DemInputError, match=r"died\.dump: line \d+: .*truncated"):
        list(dumps.iter_dump(dst, growing=dumps.Growing(finished, poll_s=0.005)))
    writer.join()


def test_a_dump_never_written_is_not_found_once_the_writer_ends(tmp_path):
    finished = threading.Event()
    threading.Timer(0.05, finished.set).start()
    with pytest.raises(DemInputError, match="not found"):
        list(dumps.iter_dump(tmp_path / "never.dump", growing=dumps.Growing(finished, poll_s=0.005)))


def test_an_abandoned_conversion_stores_nothing(tmp_path):
    """A run that failed: the thread following its dumps ends, and neither a store nor a partial
    file is left."""
    atoms, local, _ = synthetic_run(tmp_path, n_frames=2)
    from dem_cases import store

    def write(finished, late):
        return store.write_store(tmp_path / "run.h5", scene="x", attrs={}, box_lo=[0, 0, 0], box_hi=[1, 1, 1],
                                 periodic=[True, True, False], timestep=1e-5, atoms_dump=Path(atoms),
                                 contacts_dump=None, wall_dump=None, friction=dict(particle=0.5, wall=0.5),
                                 finished=finished, late=late)
    conv = Conversion(write, beside=True).start()
    conv.abandon()
    assert not (tmp_path / "run.h5").exists() and not list(tmp_path.glob(".*partial"))


def _datasets(h5: h5py.File) -> dict:
    out = {}
    h5.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


@needs_liggghts
@pytest.mark.liggghts
def test_beside_liggghts_the_store_is_the_one_written_after(tmp_path):
    """The vibrated bed (particle contacts, wall contacts, profiles, the container's motion), small,
    one rank with a core free: converted while LIGGGHTS ran; the same dumps converted afterwards
    give every dataset bit for bit, and the record says which way it went."""
    scene = get_scene("vibrating_bed")
    params, material = scene.make_params({}, "small")
    out = tmp_path / "case"
    summary = run_dem(scene, params, material, out, n_procs=1, keep_dumps=True, progress=False)
    if not summary["convert_beside_liggghts"]:
        pytest.skip("no core free beside LIGGGHTS here")
    assert summary["convert_thread_cpu_s"] > 0
    with h5py.File(out / "run.h5") as h5:
        beside = _datasets(h5)
        attrs = {k: h5.attrs[k] for k in ("params", "steady_state", "wall_time_s")}
        thermo = {k: (h5["thermo"][k][()], "") for k in h5["thermo"] if k != "time"}
    again = tmp_path / "again"
    again.mkdir()
    (tmp_path / "scratch").mkdir()
    prepared = scene.prepare(params, material, tmp_path / "scratch")
    after = Conversion(_store_writer(scene, params, material, prepared, again, out / "work"), beside=False)
    after.start().finish(attrs, thermo)
    with h5py.File(again / "run.h5") as h5:
        later = _datasets(h5)
        assert {k: h5.attrs[k] for k in attrs} == attrs
    assert sorted(beside) == sorted(later) and len(beside) > 20
    for name in beside:
        assert np.array_equal(beside[name], later[name]), name
    # each store has its ParaView sidecar next to it, naming it (tests/coarse/test_paraview.py opens one)
    for case in (out, again):
        assert f"{(case / 'run.h5').resolve()}:/frames/position" in (case / "run.xdmf").read_text()
        assert f"{(case / 'run.h5').resolve()}:/contacts/force" in (case / "run.contacts.xdmf").read_text()


@needs_liggghts
@pytest.mark.liggghts
def test_a_run_that_fails_under_the_conversion_leaves_no_store(tmp_path):
    """LIGGGHTS stopped in the middle of its production (killed): the conversion that followed its
    dumps is abandoned, the case is failed and no store or partial file is left."""
    scene = get_scene("vibrating_bed")
    params, material = scene.make_params({"duration": "0.5", "n_frames": "500"}, "small")
    out = tmp_path / "case"

    def kill_production():  # once its dump has frames (the conversion is following it)
        dump, pid = out / "work" / "traj.dump", out / "work" / "liggghts.pid"
        while not (dump.exists() and dump.stat().st_size > 100_000):
            time.sleep(0.02)
        os.kill(int(pid.read_text()), signal.SIGKILL)
    killer = threading.Thread(target=kill_production, daemon=True)
    killer.start()
    with pytest.raises(DemRunError, match="killed by signal SIGKILL"):
        run_dem(scene, params, material, out, n_procs=1, progress=False)
    killer.join()
    assert not (out / "run.h5").exists() and not list(out.rglob("*.partial"))
    assert (out / "FAILED").exists()
