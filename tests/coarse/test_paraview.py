"""ParaView's default XDMF reader opens every FIELDS.xdmf that `dcw cg` writes.

For each geometry (profile, plane, volume, radial, rz; per-frame, time- and phase-averaged with errors)
`dcw cg` runs as a user runs it (a subprocess) on the committed small stores, then ParaView's own
Python (`pvpython`, its `OpenDataFile`, i.e. the reader ParaView picks for .xdmf) reads the
sidecar, named the three ways a user names it (bare, ./name, absolute: they must agree). Against
h5py's reading of the same FIELDS.h5 the test asserts: the reader's time steps
(the frame times), the number of points, every array name (with its unit) with its component count (1, 3 or 9),
one whole tuple of every array at one point, and that point's coordinates along the physical
axes (a profile along z lies along VTK z; plane xz spans VTK x and z with y = 0; cylindrical
fields lie in their meridian half-plane, r along VTK x and the axis along VTK z).
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

from dem_cases.fields_io import rewrite_sidecar
from dem_cases.store import write_sidecar

from .conftest import REFERENCE

PVPYTHON = shutil.which("pvpython")
needs_pvpython = pytest.mark.skipif(PVPYTHON is None, reason="ParaView's pvpython is not on PATH (Debian: apt-get install "
                                                          "paraview); the XDMF sidecars cannot be opened")

INCLINED = REFERENCE / "inclined_small.run.h5"
TUBE = REFERENCE / "tube_small.run.h5"
ALL = "density,volume_fraction,momentum,velocity,kinetic_stress,contact_stress,boundary_force"

# geometry -> (store, dcw cg options); per-frame unless --average time (phase: a series over the bins)
CASES = {
    "profile": (INCLINED, ["--geometry", "profile:z", "--kernel", "lucy", "--width", "1d", "--fields", ALL]),
    "plane": (INCLINED, ["--geometry", "plane:xz", "--bins", "12,30", "--kernel", "gauss", "--width", "0.5d",
                         "--average", "time", "--fields", "density,velocity,kinetic_stress,contact_stress"]),
    "plane_frames": (INCLINED, ["--geometry", "plane:xz", "--bins", "6,15", "--kernel", "lucy", "--width", "1d",
                                "--frames", "1:4", "--fields", "density,momentum,contact_stress"]),
    "plane_phase": (INCLINED, ["--geometry", "plane:xz", "--bins", "6,15", "--kernel", "lucy", "--width", "1d",
                               "--average", "phase:3", "--period", "0.03", "--fields", "density,velocity,contact_stress"]),
    "volume": (INCLINED, ["--geometry", "volume", "--kernel", "heaviside", "--width", "1d", "--sampling", "node",
                          "--bins", "6,5,16", "--frames", "0:2", "--fields", "density,momentum,contact_stress"]),
    "radial": (TUBE, ["--geometry", "radial:z", "--kernel", "lucy", "--width", "1.5d", "--fields", ALL]),
    "rz": (TUBE, ["--geometry", "rz:z", "--bins", "12,8", "--kernel", "lucy", "--width", "1d", "--average", "time",
                  "--fields", "density,velocity,kinetic_stress,contact_stress"]),
}

# Runs inside pvpython, in the sidecar's directory: open it with ParaView's choice of reader the
# three ways a user names it (bare, ./name, absolute), read the requested time steps and report
# what a user would see (arrays, components, one tuple, the point's position) for each; with a
# glyph radius array, also the spheres a Glyph of that array draws.
PROBE = r"""
import json, os, sys
from paraview import servermanager
from paraview.simple import Glyph, OpenDataFile
spec = json.load(open(sys.argv[1]))
name = os.path.basename(spec["path"])

def leaf(data):
    while data.IsA("vtkMultiBlockDataSet"):
        data = data.GetBlock(0)
    return data

out = {}
for way, path in (("bare", name), ("dot", "./" + name), ("absolute", os.path.abspath(name))):
    reader = OpenDataFile(path)
    times = reader.TimestepValues
    times = [] if times is None else ([times] if isinstance(times, float) else list(times))
    seen = {"reader": reader.GetXMLName(), "times": times, "steps": []}
    for t in spec["times"]:
        reader.UpdatePipeline(0.0 if t is None else t)
        data = leaf(servermanager.Fetch(reader))
        p, pd = spec["point"], data.GetPointData()
        arrays = {}
        for i in range(pd.GetNumberOfArrays()):
            a = pd.GetArray(i)
            arrays[a.GetName()] = {"components": a.GetNumberOfComponents(), "tuples": a.GetNumberOfTuples(),
                                   "value": list(a.GetTuple(p))}
        step = {"n_points": data.GetNumberOfPoints(), "point": list(data.GetPoint(p)), "arrays": arrays,
                "n_cells": data.GetNumberOfCells(), "cell_arrays": {}}
        c, cd = spec.get("cell", 0), data.GetCellData()
        if data.GetNumberOfCells() > c:
            ids = data.GetCell(c).GetPointIds()
            step["cell_points"] = [ids.GetId(i) for i in range(ids.GetNumberOfIds())]
            for i in range(cd.GetNumberOfArrays()):
                a = cd.GetArray(i)
                step["cell_arrays"][a.GetName()] = {"tuples": a.GetNumberOfTuples(), "value": list(a.GetTuple(c))}
        if spec.get("glyph"):
            glyph = Glyph(Input=reader, GlyphType="Sphere", GlyphMode="All Points", ScaleFactor=2.0,
                          ScaleArray=["POINTS", spec["glyph"]])
            glyph.UpdatePipeline(t)
            g = leaf(servermanager.Fetch(glyph))
            step["glyph"] = {"n_points": g.GetNumberOfPoints(), "bounds": list(g.GetBounds())}
        seen["steps"].append(step)
    out[way] = seen
json.dump(out, open(sys.argv[2], "w"))
"""


def _dcw_cg(store, options, out):
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "cg", str(store), *options, "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.with_suffix(".xdmf").exists()


def _pvpython(tmp_path, xdmf, times, point, glyph=None, cell=0):
    """What pvpython sees in ``xdmf`` opened the three ways (they must agree): the absolute one."""
    spec, result, probe = tmp_path / "spec.json", tmp_path / "seen.json", tmp_path / "probe.py"
    probe.write_text(PROBE)
    spec.write_text(json.dumps({"path": str(xdmf.resolve()), "times": times, "point": point, "glyph": glyph,
                                "cell": cell}))
    proc = subprocess.run([PVPYTHON, str(probe), str(spec), str(result)], capture_output=True, text=True,
                          timeout=300, cwd=xdmf.parent)
    assert proc.returncode == 0 and result.exists(), proc.stderr[-3000:]
    # pvpython reports reader trouble on stderr and still exits 0: none may appear
    assert "Skipping" not in proc.stderr and "ERR|" not in proc.stderr, proc.stderr[-3000:]
    seen = json.loads(result.read_text())
    assert seen["bare"] == seen["dot"] == seen["absolute"]
    return seen["absolute"]


def _named(name, ds):
    """The array's name in ParaView: with its unit."""
    unit = ds.attrs.get("unit", "")
    return f"{name} [{unit}]" if unit else name


def _stored(h5):
    """What h5py reads: the leading axis (frame, phase or None), coordinates in VTK (x, y, z)
    placement, the series' times (frame times; phase bins: their index), per-field arrays."""
    geometry = h5.attrs["geometry"]
    order = h5.attrs["axes_order"].split()
    lead = order[0] if order[0] in ("frame", "phase") else None
    names = (order[1:] if lead else order)[::-1]
    coords = {c: h5["coordinates"][c][()] for c in names}
    if geometry.startswith(("radial", "rz")):
        vtk = {"x": coords["r"], **({"z": coords[names[1]]} if len(names) == 2 else {})}
    else:
        vtk = coords
    axes = [vtk.get(a, np.zeros(1)) for a in "xyz"]
    fields = {_named(k, h5[k]): h5[k][()] for k in h5 if isinstance(h5[k], h5py.Dataset) and "components" in h5[k].attrs}
    times = h5["time"][()] if lead == "frame" else np.arange(len(h5["phase_count"]), dtype=float) if lead else None
    return lead, len(names), axes, times, fields


# each case costs a `dcw cg` and a pvpython start (~10 s on a loaded machine): the second per-frame
# plane only in the full run
@needs_pvpython
@pytest.mark.parametrize("geometry", [pytest.param(g, marks=pytest.mark.slow) if g in ("plane_frames", "plane_phase")
                                      else g for g in sorted(CASES)])
def test_default_reader_opens_every_array(tmp_path, geometry):
    store, options = CASES[geometry]
    out = tmp_path / f"{geometry}.fields.h5"
    _dcw_cg(store, options, out)
    written = out.with_suffix(".xdmf").read_text()
    assert rewrite_sidecar(out).read_text() == written  # refresh.sh --sidecars writes what dcw cg writes
    with h5py.File(out) as h5:
        lead, n_spatial, axes, times, fields = _stored(h5)
    series = lead is not None
    dims = [len(a) for a in axes]
    n_points = int(np.prod(dims))
    frames = [0, len(times) - 1] if series else [None]
    density = fields["density [kg/m^3]"][frames[-1] or 0] if series else fields["density [kg/m^3]"]
    point = int(np.argmax(density.ravel()))  # a cell with matter in it, not an empty corner
    seen = _pvpython(tmp_path, out.with_suffix(".xdmf"), [None if k is None else float(times[k]) for k in frames],
                     point)

    if series:
        assert seen["times"] == pytest.approx(list(times), rel=1e-15, abs=0), seen["reader"]
    expected_names = set(fields)
    assert all(n.endswith("]") for n in expected_names)  # every field has a unit
    assert any(n.split()[0].endswith("_error") for n in expected_names) == (lead != "frame")  # averages carry their errors
    i, j, k = point % dims[0], (point // dims[0]) % dims[1], point // (dims[0] * dims[1])
    for step, frame in zip(seen["steps"], frames):
        assert step["n_points"] == n_points
        assert step["point"] == pytest.approx([axes[0][i], axes[1][j], axes[2][k]], rel=1e-12, abs=1e-15)
        assert set(step["arrays"]) == expected_names, seen["reader"]
        for name, stored in fields.items():
            n_lead = 1 if series else 0
            n_comp = int(np.prod(stored.shape[n_lead + n_spatial:]))
            flat = (stored[frame] if series else stored).reshape(n_points, -1)
            got = step["arrays"][name]
            assert got["components"] == flat.shape[1] == n_comp, name
            assert got["components"] in (1, 3, 9) and got["tuples"] == n_points, name
            assert np.allclose(got["value"], flat[point], rtol=1e-12, atol=0, equal_nan=True), (name, got["value"],
                                                                                                 flat[point])


@pytest.mark.parametrize("reference", sorted(REFERENCE.glob("*.fields.h5")), ids=lambda p: p.name)
def test_committed_sidecars_are_current(tmp_path, reference):
    """The committed reference sidecars are what the writer writes today (refresh.sh --sidecars), naming
    their HDF5 file by its bare name so that they move with the checkout."""
    copy = tmp_path / reference.name
    shutil.copy(reference, copy)
    assert rewrite_sidecar(copy, relative=True).read_text() == reference.with_suffix(".xdmf").read_text()


@needs_pvpython
def test_run_store_particles_open_as_spheres(tmp_path):
    """The run store's sidecar (written next to run.h5 with it; here for a copy of a committed store):
    ParaView's default reader sees every frame at its time, one point per particle at its position with
    its radius, mass, type, id, velocity and angular velocity (named with their units), and a Glyph
    of spheres scaled by the radius covers the grains."""
    store = tmp_path / "run.h5"
    shutil.copy(INCLINED, store)
    sidecar = write_sidecar(store)
    assert sidecar == tmp_path / "run.xdmf"
    with h5py.File(store) as h:
        times, pos, vel, omega = (h[f"frames/{k}"][()] for k in ("time", "position", "velocity", "omega"))
        fixed = {k: h[f"particles/{k}"][()] for k in ("radius", "mass", "type", "id")}
    n = len(fixed["id"])
    point = int(np.argmax(pos[-1, :, 2]))  # the highest grain at the end
    seen = _pvpython(tmp_path, sidecar, [float(times[0]), float(times[-1])], point, glyph="radius [m]")
    assert seen["reader"].startswith("Xdmf3Reader") and seen["times"] == pytest.approx(list(times), rel=1e-15, abs=0)
    for step, k in zip(seen["steps"], (0, len(times) - 1)):
        assert step["n_points"] == n
        assert step["point"] == pytest.approx(pos[k, point], rel=1e-15, abs=0)
        arrays = step["arrays"]
        assert set(arrays) == {"radius [m]", "mass [kg]", "type", "id", "velocity [m/s]", "omega [rad/s]"}
        for name, want in (("radius [m]", fixed["radius"]), ("mass [kg]", fixed["mass"]), ("type", fixed["type"]),
                           ("id", fixed["id"]), ("velocity [m/s]", vel[k]), ("omega [rad/s]", omega[k])):
            assert arrays[name]["tuples"] == n
            assert arrays[name]["value"] == pytest.approx(np.atleast_1d(want[point]), rel=1e-15, abs=0), name
        r = fixed["radius"][:, None]
        lo, hi = (pos[k] - r).min(axis=0), (pos[k] + r).max(axis=0)
        glyph = step["glyph"]
        assert glyph["n_points"] > 10 * n
        bounds = np.reshape(glyph["bounds"], (3, 2))
        assert np.allclose(bounds[:, 0], lo, rtol=0, atol=0.05 * r.max())
        assert np.allclose(bounds[:, 1], hi, rtol=0, atol=0.05 * r.max())


@needs_pvpython
def test_run_store_contacts_open_as_lines_with_their_forces(tmp_path):
    """run.contacts.xdmf: per frame one line per particle contact between the two centres, with the
    force as it acted and its parts (N) and the overlap (m) on the line; a pair across a periodic
    boundary is a point at i; a frame without contacts opens with no lines."""
    store = tmp_path / "run.h5"
    shutil.copy(INCLINED, store)
    write_sidecar(store)
    sidecar = tmp_path / "run.contacts.xdmf"
    with h5py.File(store) as h:
        times, pos, ids = h["frames/time"][()], h["frames/position"][()], h["particles/id"][()]
        c = {k: h[f"contacts/{k}"][()] for k in ("offsets", "id_i", "id_j", "periodic", "force", "force_normal",
                                                  "force_tangential", "delta")}
    last = len(times) - 1
    a, b = int(c["offsets"][last]), int(c["offsets"][last + 1])
    cell = int(np.argmax(np.linalg.norm(c["force"][a:b], axis=1)))  # the strongest contact of the last frame
    seen = _pvpython(tmp_path, sidecar, [float(times[0]), float(times[last])], 0, cell=cell)
    assert seen["times"] == pytest.approx(list(times), rel=1e-15, abs=0)
    for step, k in zip(seen["steps"], (0, last)):
        assert step["n_points"] == len(ids) and step["n_cells"] == c["offsets"][k + 1] - c["offsets"][k]
    step, row = seen["steps"][1], a + cell
    i, j = np.searchsorted(ids, [c["id_i"][row], c["id_j"][row]])
    assert step["cell_points"] == ([i, i] if c["periodic"][row] else [i, j])
    for name, unit in (("force", "N"), ("force_normal", "N"), ("force_tangential", "N"), ("delta", "m")):
        got = step["cell_arrays"][f"{name} [{unit}]"]
        assert got["tuples"] == b - a
        assert got["value"] == pytest.approx(np.atleast_1d(c[name][row]), rel=1e-15, abs=0), name
    # a frame without contacts
    with h5py.File(store, "r+") as h:
        h["contacts/offsets"][1] = 0
    write_sidecar(store)
    empty = _pvpython(tmp_path, sidecar, [float(times[0]), float(times[1])], 0)
    assert [s["n_cells"] for s in empty["steps"]] == [0, int(c["offsets"][2])]


RENDER = r"""
import sys
from paraview.simple import ColorBy, GetActiveViewOrCreate, Glyph, OpenDataFile, Render, ResetCamera, SaveScreenshot, Show
run = OpenDataFile(sys.argv[1])
view = GetActiveViewOrCreate("RenderView")
view.ViewTime = run.TimestepValues[-1]
grains = Glyph(Input=run, GlyphType="Sphere", GlyphMode="All Points", ScaleFactor=2.0, ScaleArray=["POINTS", "radius [m]"])
ColorBy(Show(grains, view), ("POINTS", "type"))
ResetCamera(view)
Render(view)
SaveScreenshot(sys.argv[2], view, ImageResolution=[320, 240])
"""


@needs_pvpython
@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="no Xvfb (Debian: apt-get install xvfb; make setup installs it)")
def test_the_grains_render_on_a_virtual_display(tmp_path):
    """Rendering needs a display (pvpython crashes without one, docs/coarse-graining.md): on a virtual
    one (Xvfb, as xvfb-run starts it) the glyphs of run.xdmf render to a picture of two colours at least."""
    import os
    store = tmp_path / "run.h5"
    shutil.copy(INCLINED, store)
    write_sidecar(store)
    script, shot = tmp_path / "render.py", tmp_path / "grains.png"
    script.write_text(RENDER)
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        with os.fdopen(read) as fd:
            display = fd.readline().strip()  # written once the server accepts clients
        assert display, "Xvfb did not start"
        proc = subprocess.run([PVPYTHON, str(script), str(tmp_path / "run.xdmf"), str(shot)], capture_output=True,
                              text=True, timeout=300, env={**os.environ, "DISPLAY": f":{display}"})
    finally:
        server.terminate()
        server.wait(timeout=30)
    assert proc.returncode == 0 and shot.is_file(), proc.stderr[-2000:]
    import matplotlib.image
    pixels = matplotlib.image.imread(shot)
    assert pixels.shape[:2] == (240, 320) and len(np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0)) > 2
