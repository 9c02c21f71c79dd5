"""Every combination of fields works, in the library and through `dcw cg --fields`, and gives the
same values as when every field is asked for (a field never depends on which others were asked).

The data are a tiny synthetic LIGGGHTS dump pair written here (60 particles, 2 frames, the text
format LIGGGHTS writes, %.17g): the cost under test is the field bookkeeping, not the physics.
"""
from __future__ import annotations

import contextlib
import io
import itertools

import numpy as np
import pytest

from coarse.fields import FIELDS, BoundaryContacts, CoarseGrainer
from coarse.grid import Domain, Grid
from coarse.kernels import Kernel
from dem_cases.cli import main

from .conftest import D, random_contacts, random_particles

COMBINATIONS = [c for k in range(1, len(FIELDS) + 1) for c in itertools.combinations(FIELDS, k)]
BOX_LO, BOX_HI = (0.0, 0.0, 0.0), (0.016, 0.012, 0.02)
#: the pair/gran/local layout written below: pos (6), id (3), force (3), delta (1)
CONTACT_COLUMNS = "pos,id,force,delta"


def test_there_are_127_combinations():
    assert len(COMBINATIONS) == 2 ** len(FIELDS) - 1 == 127


@pytest.fixture(scope="module")
def frame():
    rng = np.random.default_rng(7)
    dom = Domain(BOX_LO, BOX_HI, (True, True, False))
    p = random_particles(rng, dom, 60, margin=D)
    c = random_contacts(rng, dom, p, 40)
    b = BoundaryContacts(p.position[:5], p.position[:5] - [0.0, 0.0, D / 2], rng.normal(0, 1e-3, (5, 3)))
    grid = Grid(dom, "plane", (0, 2), (4, 5))
    return grid, Kernel("lucy", 2 * D), p, c, b


def test_library_every_combination_matches_the_full_set(frame):
    grid, kernel, p, c, b = frame
    full = CoarseGrainer(grid, kernel, fields=FIELDS).compute(p, c, b).fields
    for combo in COMBINATIONS:
        got = CoarseGrainer(grid, kernel, fields=combo).compute(p, c, b).fields
        assert set(got) == set(combo), combo
        for f in combo:
            np.testing.assert_array_equal(got[f], full[f], err_msg=f"{f} in {combo}")
    # the values are not trivially zero: the plane holds the 60 particles' mass
    assert np.nansum(full["density"]) * grid.cell_volume.flat[0] == pytest.approx(p.mass.sum(), rel=0.05)
    assert np.isfinite(full["kinetic_stress"]).any() and np.abs(full["contact_stress"]).max() > 0


# ------------------------------------------------------------------------------------- dump files
def write_dump(path, frames, box_lo=BOX_LO, box_hi=BOX_HI, boundary="pp pp ff",
               columns="id type x y z vx vy vz radius mass"):
    """A LIGGGHTS ``dump custom`` text file: ``frames`` is a list of (step, rows (N, columns))."""
    with open(path, "w") as f:
        for step, rows in frames:
            f.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(rows)}\nITEM: BOX BOUNDS {boundary}\n")
            for lo, hi in zip(box_lo, box_hi):
                f.write(f"{lo:g} {hi:g}\n")
            f.write(f"ITEM: ATOMS {columns}\n")
            for r in rows:
                f.write(" ".join(f"{v:.17g}" for v in r) + "\n")


def write_local_dump(path, frames, box_lo=BOX_LO, box_hi=BOX_HI, compute_id="cpgl"):
    """A LIGGGHTS ``dump local`` of ``compute pair/gran/local``: ``frames`` is (step, rows (C, k))."""
    with open(path, "w") as f:
        for step, rows in frames:
            k = rows.shape[1] if len(rows) else 13
            f.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\nITEM: BOX BOUNDS pp pp ff\n")
            for lo, hi in zip(box_lo, box_hi):
                f.write(f"{lo:g} {hi:g}\n")
            f.write("ITEM: ENTRIES " + " ".join(f"c_{compute_id}[{j + 1}]" for j in range(k)) + "\n")
            for r in rows:
                f.write(" ".join(f"{v:.17g}" for v in r) + "\n")


def synthetic_run(tmp_path, n=60, n_frames=2, n_contacts=40, seed=3):
    """A tiny dump pair: (atoms dump, contacts dump, atom rows per frame)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(BOX_LO), np.array(BOX_HI)
    atoms, local = [], []
    pos = rng.uniform(lo + [0, 0, D], hi - [0, 0, D], (n, 3))
    for k in range(n_frames):
        vel = rng.normal(0.0, 0.05, (n, 3)) + [0.1, 0.0, 0.0]
        pos = pos + 1e-4 * vel
        rows = np.column_stack([np.arange(1, n + 1), np.ones(n), pos, vel, np.full(n, D / 2), np.full(n, 1e-5)])
        atoms.append((1000 * k, rows[rng.permutation(n)]))  # LIGGGHTS does not sort by id
        i = rng.integers(0, n, n_contacts)
        j = (i + 1 + rng.integers(0, n - 1, n_contacts)) % n
        c = np.column_stack([pos[i], pos[j], i + 1, j + 1, np.zeros(n_contacts), rng.normal(0, 1e-3, (n_contacts, 3)),
                             np.full(n_contacts, 1e-6)])
        local.append((1000 * k, c))
    a, c = tmp_path / "traj.dump", tmp_path / "contacts.dump"
    write_dump(a, atoms)
    write_local_dump(c, local)
    return a, c, atoms


def dcw(*args):
    """`dcw ARGS` in this process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main([*map(str, args)])
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def test_cli_every_combination_of_fields(tmp_path):
    import h5py

    atoms, local, _ = synthetic_run(tmp_path)
    common = ["cg", atoms, "--contacts", local, "--contact-columns", CONTACT_COLUMNS, "--timestep", "1e-5",
              "--geometry", "profile:z", "--bins", "6", "--width", "2d"]
    rc, _, err = dcw(*common, "--fields", ",".join(FIELDS), "--out", tmp_path / "all.h5")
    assert rc == 0, err
    with h5py.File(tmp_path / "all.h5") as h:
        full = {f: h[f][()] for f in FIELDS}
    for k, combo in enumerate(COMBINATIONS):
        out = tmp_path / f"c{k}.h5"
        rc, _, err = dcw(*common, "--fields", ",".join(combo), "--out", out)
        assert rc == 0, (combo, err)
        with h5py.File(out) as h:
            stored = {f for f in FIELDS if f in h}
            assert stored == set(combo), combo
            for f in combo:
                np.testing.assert_array_equal(h[f][()], full[f], err_msg=f"{f} in {combo}")
        out.unlink()
        out.with_suffix(".xdmf").unlink(missing_ok=True)
