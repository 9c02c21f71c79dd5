"""`dcw cg`: the regression check against committed references, FIELDS.h5 + XDMF output, the
foreign-dump path, the contact table, and one-line errors for bad input (exit 2)."""
from __future__ import annotations

import contextlib
import io
import json
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import h5py
import numba
import numpy as np
import pytest

from dem_cases.cli import main
from dem_cases.store import RunStore

from .conftest import REFERENCE

CASE = REFERENCE / "inclined_small.run.h5"
REFS = sorted(REFERENCE.glob("*.fields.h5"))


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


def dcw(*args):
    """`dcw cg ARGS` in this process (the CLI's own main, exit codes and error lines; no start-up cost)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(["cg", *map(str, args)])
        except SystemExit as exc:  # argparse usage errors
            rc = exc.code
    return Result(rc, out.getvalue(), err.getvalue())


def test_references_exist():
    assert len(REFS) >= 5
    assert sum(p.stat().st_size for p in REFERENCE.iterdir()) < 2_000_000


def test_check_passes_on_committed_references():
    """The coarse-graining code still gives the committed reference fields (tolerance 1e-10)."""
    out = dcw("--check", *REFS)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == len(REFS) and all(": ok, largest relative difference" in ln for ln in lines)


def test_check_fails_on_a_changed_reference(tmp_path):
    ref = tmp_path / REFS[0].name
    shutil.copy(REFS[0], ref)
    with h5py.File(ref, "r+") as h:
        h["density"][...] = h["density"][()] * (1 + 1e-6)
    out = dcw("--check", ref, "--json")
    assert out.returncode == 1
    r = json.loads(out.stdout)[0]
    assert not r["passed"] and r["largest_field"] == "density" and r["largest"] == pytest.approx(1e-6, rel=1e-3)
    assert out.stderr.startswith("error: --check: 1 reference(s) differ") and out.stderr.count("\n") == 1


def test_json_output_and_files(tmp_path):
    out_h5 = tmp_path / "f.h5"
    out = dcw(CASE, "--geometry", "profile:z", "--fields", "density,velocity,kinetic_stress,contact_stress",
              "--width", "0.002", "--average", "time", "--out", out_h5, "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    for key in ("total_mass", "mass_integral", "total_momentum", "momentum_integral", "n_particles", "n_frames",
                "wall_time_s", "continuity", "momentum_balance", "love_weber_rel_error_max"):
        assert key in r, key
    assert r["mass_integral"] == pytest.approx(r["total_mass"], rel=1e-14)
    assert r["n_particles"] == 220 and r["n_boundary_particles"] == 48 and r["n_frames"] == 6
    with h5py.File(out_h5) as h:
        for name in ("density", "velocity", "kinetic_stress", "contact_stress"):
            assert name in h and f"{name}_error" in h and h[name].attrs["unit"]
        assert h["velocity"].shape == (len(h["coordinates/z"]), 3)
        assert h["contact_stress"].shape == (len(h["coordinates/z"]), 3, 3)
        assert "cutoff radius" in h.attrs["width_convention"] and h.attrs["width_m"] == 0.002
        assert json.loads(h.attrs["parameters"])["kernel"] == "lucy"
        env = json.loads(h.attrs["environment"])  # the set-up the fields were made with
        assert env["packages"]["numpy"] == np.__version__ and env["packages"]["numba"] == numba.__version__
        assert env["code_revision"] and env["openmpi"] and "lock_sha256" in env
        datasets = set(h) | {f"coordinates/{k}" for k in h["coordinates"]}
    root = ET.parse(out_h5.with_suffix(".xdmf")).getroot()
    refs = [d.text.split(":/")[1] for d in root.iter("DataItem") if d.get("Format") == "HDF"]
    assert refs and all(r_ in datasets for r_ in refs)


def test_per_frame_and_3d_layout(tmp_path):
    out_h5 = tmp_path / "v.h5"
    out = dcw(CASE, "--geometry", "volume", "--bins", "4,3,10", "--fields", "density,momentum", "--frames", "1:4",
              "--out", out_h5)
    assert out.returncode == 0, out.stderr
    assert "mass" in out.stdout and "wrote" in out.stdout
    with h5py.File(out_h5) as h:
        assert h["density"].shape == (3, 10, 3, 4)  # frame, z, y, x
        assert h.attrs["axes_order"] == "frame z y x"
        assert len(h["time"]) == 3
    ET.parse(out_h5.with_suffix(".xdmf"))


def _write_dumps(store: RunStore, atoms, local):
    """The store as a LIGGGHTS custom dump (%.17g) and a pair/gran/local dump in the scenes' layout."""
    bounds = "".join(f"{float(lo)!r} {float(hi)!r}\n" for lo, hi in zip(store.box.lo, store.box.hi))
    flags = " ".join("pp" if p else "ff" for p in store.box.periodic)
    with open(atoms, "w") as fa, open(local, "w") as fl:
        for k in range(store.n_frames):
            fr = store.frame(k)
            step = int(fr.step)
            fa.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{store.n_atoms}\nITEM: BOX BOUNDS {flags}\n{bounds}"
                     "ITEM: ATOMS id type x y z vx vy vz radius mass\n")
            order = np.random.default_rng(k).permutation(store.n_atoms)  # not sorted by id: the reader sorts
            for i in order:
                fa.write(f"{store.ids[i]} {store.types[i]} " + " ".join(f"{v:.17g}" for v in (
                    *fr.position[i], *fr.velocity[i], store.radius[i], store.mass[i])) + "\n")
            c = store.contacts(k)
            fl.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{len(c['id_i'])}\nITEM: BOX BOUNDS {flags}\n"
                     f"{bounds}ITEM: ENTRIES " + " ".join(f"c_cpl[{j}]" for j in range(1, 20)) + "\n")
            for row in zip(c["pos_i"], c["pos_j"], c["id_i"], c["id_j"], c["periodic"], c["force"], c["force_normal"],
                           c["force_tangential"], c["delta"]):
                vals = [*row[0], *row[1], row[2], row[3], int(row[4]), *row[5], *row[6], *row[7], row[8]]
                fl.write(" ".join(f"{float(v):.17g}" for v in vals) + "\n")


def test_foreign_dump_gives_the_store_fields(tmp_path):
    """A LIGGGHTS custom dump + dump local (unsorted ids, --contact-columns) gives the same fields
    as the run store they were written from (1e-12)."""
    atoms, local = tmp_path / "traj.dump", tmp_path / "contacts.dump"
    with RunStore(CASE) as st:
        _write_dumps(st, atoms, local)
        dt = st.attrs["timestep_s"]
    fields = "density,momentum,kinetic_stress,contact_stress,boundary_force"
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    assert dcw(CASE, "--fields", fields, "--out", a).returncode == 0
    out = dcw(atoms, "--contacts", local, "--contact-columns", "pos,id,force,force_normal,force_tangential,delta",
              "--timestep", dt, "--boundary-types", "2", "--fields", fields, "--out", b)
    assert out.returncode == 0, out.stderr
    with h5py.File(a) as ha, h5py.File(b) as hb:
        for name in fields.split(","):
            x, y = ha[name][()], hb[name][()]
            assert np.array_equal(np.isnan(x), np.isnan(y)), name
            assert np.nanmax(np.abs(x - y)) <= 1e-12 * np.nanmax(np.abs(x)), name
        np.testing.assert_allclose(hb["time"][()], ha["time"][()] - ha["time"][0], rtol=1e-12, atol=1e-15)


def test_contact_table_is_readable(tmp_path):
    from dem_cases.contact_table import read_contact_table
    table = tmp_path / "ct.csv"
    out = dcw(CASE, "--fields", "density", "--frames", "2:4", "--contact-table", table, "--json")
    assert out.returncode == 0, out.stderr
    t = read_contact_table(table)
    with RunStore(CASE) as st:
        flow = st.types == 1
        n_pairs = 0
        for k in (2, 3):
            c = st.contacts(k)
            ti = st.types[np.searchsorted(st.ids, c["id_i"])]
            tj = st.types[np.searchsorted(st.ids, c["id_j"])]
            n_pairs += int(((ti == 1) & (tj == 1)).sum())
    assert len(t.distance) == n_pairs and t.n_particles == 2 * int(flow.sum())
    assert np.all(t.distance > 0)
    rep = json.loads(out.stdout)["contact_table"]
    assert rep["n_contacts"] == n_pairs and rep["mean_coordination"] == pytest.approx(2 * n_pairs / t.n_particles)


@pytest.mark.parametrize("args,words", [
    (["--width", "0"], "width"),
    (["--width", "1"], "width"),                       # larger than the box
    (["--geometry", "profile:z", "--region=-1:0.01"], "outside the box"),
    (["--geometry", "radial:z"], "periodic"),
    (["--fields", "density,pressure"], "pressure"),
    (["--frames", "7"], "frames"),
    (["--boundary-types", "9"], "boundary-types"),
    (["--average", "phase:4"], "period"),
    (["--kernel", "cubic"], "kernel"),
])
def test_bad_input_exits_2_with_one_line(args, words, tmp_path):
    out = dcw(CASE, *args, "--out", tmp_path / "x.h5")
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert out.stderr.startswith("error:") and out.stderr.count("\n") == 1 and words in out.stderr, out.stderr
    assert not (tmp_path / "x.h5").exists()


def _dump(path, n_atoms_per_frame, columns="id type x y z vx vy vz radius mass", truncate=False):
    with open(path, "w") as f:
        for step, n in enumerate(n_atoms_per_frame):
            f.write(f"ITEM: TIMESTEP\n{step * 100}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS pp pp ff\n"
                    f"0 0.01\n0 0.01\n0 0.02\nITEM: ATOMS {columns}\n")
            for i in range(n):
                vals = [i + 1, 1, 0.001 * (i % 9) + 0.001, 0.005, 0.002 * (i % 7) + 0.003, 0, 0, 0, 0.001, 1e-5]
                f.write(" ".join(map(str, vals[:len(columns.split())])) + "\n")
    if truncate:
        text = open(path).read()
        open(path, "w").write(text[: int(len(text) * 0.8)])


@pytest.mark.parametrize("kind,words", [("missing", "columns radius, mass missing"), ("truncated", "truncated"),
                                        ("counts", "same particles")])
def test_bad_dumps(kind, words, tmp_path):
    p = tmp_path / "d.dump"
    if kind == "missing":
        _dump(p, [20, 20], columns="id type x y z vx vy vz")
    elif kind == "truncated":
        _dump(p, [20, 20], truncate=True)
    else:
        _dump(p, [20, 19])
    out = dcw(p, "--fields", "density", "--out", tmp_path / "x.h5")
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and words in out.stderr, out.stderr


@pytest.mark.liggghts
def test_a_liggghts_dump_nobody_here_wrote(tmp_path):
    """tests/coarse/in.foreign: a LIGGGHTS case outside the scenes (default %g dump formats, other
    column orders, pair/gran/local with only pos id force delta, contacts across the periodic
    boundary from t = 0). `dcw cg` reads it with --contact-columns: mass, momentum and the
    Love–Weber sum (periodic profile along x) hold to round-off, and the Love–Weber sum equals
    Σ f⊗b computed here from the raw text with the minimum image."""
    import subprocess
    from pathlib import Path

    shutil.copy(Path(__file__).with_name("in.foreign"), tmp_path / "in.foreign")
    run = subprocess.run(["liggghts", "-in", "in.foreign", "-log", "log.txt", "-echo", "none", "-screen", "screen.txt"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, (tmp_path / "screen.txt").read_text()[-2000:]
    out = dcw(tmp_path / "traj.dump", "--contacts", tmp_path / "contacts.dump", "--contact-columns", "pos,id,force,delta",
              "--timestep", "2e-6", "--geometry", "profile:x", "--fields", "density,momentum,contact_stress", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["n_particles"] == 125 and r["n_frames"] == 7
    assert r["mass_rel_error_max"] < 1e-13 and r["momentum_rel_error_max"] < 1e-13
    assert r["love_weber_rel_error_max"] < 1e-13
    from dem_cases.dumps import iter_dump
    lw = []
    for fr in iter_dump(tmp_path / "contacts.dump"):
        d = fr.data
        b = d[:, 0:3] - d[:, 3:6]
        b[:, :2] -= 0.01 * np.round(b[:, :2] / 0.01)  # x, y periodic with L = 0.01 m
        lw.append(np.einsum("ni,nj->ij", d[:, 9:12], b))
    np.testing.assert_allclose(r["love_weber"], np.mean(lw, axis=0), rtol=1e-12, atol=1e-18)


def test_phase_average_output(tmp_path):
    """6 frames 0.01 s apart, period 0.02 s, 2 phase bins: 3 frames per bin, (bin, z) datasets."""
    out_h5 = tmp_path / "p.h5"
    out = dcw(CASE, "--fields", "density,velocity", "--average", "phase:2", "--period", "0.02", "--out", out_h5)
    assert out.returncode == 0, out.stderr
    with h5py.File(out_h5) as h:
        assert h["phase_count"][()].tolist() == [3, 3]
        nz = len(h["coordinates/z"])
        assert h["density"].shape == (2, nz) and h["density_error"].shape == (2, nz)
        assert h.attrs["axes_order"] == "phase z"


def test_rdf_for_the_report():
    """g(s) by InterRDF against g(s) computed here from the stored float64 positions of the flowing
    grains (type 1; minimum image along the periodic x, y), averaged over the 6 frames with the
    same bins: the same peak bin and peak height (measured 18.230956 vs 18.230955; InterRDF keeps
    float32). The peak lies within one bin of the median contact distance s = |r_i − r_j| of the
    stored contacts (measured 2.0515 mm vs 2.0019 mm, bins 0.1 mm), and its bins are stated wider
    than the mean overlap they cannot resolve."""
    out = dcw(CASE, "--fields", "density", "--rdf", "60", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)["rdf"]
    edges = np.linspace(0.0, r["r_max_m"], r["n_bins"] + 1)
    shell = 4 / 3 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    from coarse.grid import Domain

    g, contact = [], []
    with RunStore(CASE) as rs:
        box = Domain(rs.box.lo, rs.box.hi, rs.box.periodic)
        for k in range(rs.n_frames):
            fr = rs.frame(k)
            x = fr.position[fr.types == 1]
            d = box.minimum_image(x[:, None, :] - x[None, :, :])
            s = np.linalg.norm(d, axis=2)[np.triu_indices(len(x), 1)]
            n = len(x)
            g.append(2 * np.histogram(s, edges)[0] * np.prod(box.length) / (n * (n - 1) * shell))
            c = rs.contacts(k)
            b = box.minimum_image(c["pos_i"] - c["pos_j"])
            flowing = np.isin(c["id_i"], fr.ids[fr.types == 1]) & np.isin(c["id_j"], fr.ids[fr.types == 1])
            contact.append(np.linalg.norm(b, axis=1)[flowing])
    g = np.mean(g, axis=0)
    k = int(np.argmax(g))
    assert r["peak_s_m"] == pytest.approx(0.5 * (edges[k] + edges[k + 1]), rel=1e-6)
    assert r["peak_g"] == pytest.approx(g[k], rel=1e-5)
    assert abs(r["peak_s_m"] - np.median(np.concatenate(contact))) < r["bin_width_m"]
    assert r["bin_width_m"] > 10 * r["mean_overlap_m"] and "not resolved" in r["note"]


def test_unwrapped_coordinates_accepted(tmp_path):
    p = tmp_path / "u.dump"
    _dump(p, [20, 20], columns="id type xu yu zu vx vy vz radius mass")
    out = dcw(p, "--fields", "density", "--geometry", "profile:x", "--width", "0.002", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["n_frames"] == 2 and r["mass_rel_error_max"] < 1e-14
