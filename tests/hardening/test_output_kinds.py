"""The output guard over every pair (file at the path, kind about to be written): a file is replaced
only by its own kind, a file of ours of another kind or anyone else's never, whatever it holds.

The command-line tests try a few pairs through ``--force``; here every kind the guard knows is
written as a minimal file of its own (by the recognition rules of docs/reliability.md, not by the
workbench's writers), beside files of other programs that look alike (an HDF5 file with a
``format`` attribute of its own, a JSON file with a format of its own, an XDMF describing a file
that is not ours), and each writer kind is asked about each file.
"""
from __future__ import annotations

import json

import h5py
import pytest

from dem_cases.atomic import KINDS, guard_output
from dem_cases.errors import DemInputError

WRITERS = ("run store", "fields", "solution", "xdmf", "contact table", "ladder")


def _h5(path, attrs, groups=()):
    with h5py.File(path, "w") as h5:
        h5.attrs.update(attrs)
        for g in groups:
            h5.create_group(g)
    return path


def _xdmf(path, h5_name):
    path.write_text(f'<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain><Grid><Attribute><DataItem>'
                    f'{h5_name}:/fields/density</DataItem></Attribute></Grid></Domain></Xdmf>\n')
    return path


@pytest.fixture
def files(tmp_path):
    """name -> (path, its kind or None for a file that is not ours)."""
    t = tmp_path
    fields = _h5(t / "f.h5", {"format": "dcw-fields 3"})
    other_h5 = _h5(t / "netcdf.h5", {"format": "NETCDF4", "scene": "ocean"}, ("fields",))
    out = {
        "run store": (_h5(t / "run.h5", {"format_version": 4, "scene": "inclined"}, ("frames",)), "run store"),
        "fields": (fields, "fields"),
        "solution": (_h5(t / "sol.h5", {"scene": "tube", "integrator": "rk4", "verdict": "ok"}, ("fields",)),
                     "solution"),
        "xdmf": (_xdmf(t / "f.xdmf", "f.h5"), "xdmf"),
        "contact table": (t / "c.csv", "contact table"),
        "ladder": (t / "ladder.json", "ladder"),
        "status": (t / "status.json", "json"),
        # not ours, though alike
        "an HDF5 with a format of its own": (other_h5, None),
        "an HDF5 store without frames": (_h5(t / "half.h5", {"format_version": 4, "scene": "inclined"}), None),
        "a JSON with a format of its own": (t / "geo.json", None),
        "an XDMF of someone else's HDF5": (_xdmf(t / "netcdf.xdmf", "netcdf.h5"), None),
        "a CSV": (t / "data.csv", None),
    }
    (t / "c.csv").write_text("# dcw contact table 1\nr_i,r_j\n")
    (t / "ladder.json").write_text(json.dumps({"format": "dcw-ladder 1", "rows": []}))
    (t / "status.json").write_text(json.dumps({"format": "dcw-dem-case 1", "state": "complete"}))
    (t / "geo.json").write_text(json.dumps({"format": "geojson", "features": []}))
    (t / "data.csv").write_text("# contact table of my own DEM code\nr_i,r_j\n1,2\n")
    return out


def test_every_file_is_replaced_by_its_own_kind_only(files):
    assert set(WRITERS) | {"json"} == set(KINDS)
    for name, (path, kind) in files.items():
        before = path.read_bytes()
        for writer in WRITERS:
            if writer == kind:
                assert guard_output(path, [], kind=writer) == path.resolve(), (name, writer)
                continue
            with pytest.raises(DemInputError) as info:
                guard_output(path, [], kind=writer)
            msg = str(info.value)
            if kind is None:
                assert f"exists and is not a {writer} file written by dcw" in msg, (name, writer, msg)
            else:
                assert f"is a {kind} file written by dcw, and a {writer} file never replaces one of another kind" \
                    in msg, (name, writer, msg)
        assert path.read_bytes() == before, name  # asked, never touched


def test_a_new_path_is_free_and_a_directory_never(tmp_path):
    for writer in WRITERS:
        assert guard_output(tmp_path / "new.out", [], kind=writer) == (tmp_path / "new.out").resolve()
        with pytest.raises(DemInputError, match="is a directory"):
            guard_output(tmp_path, [], kind=writer)
