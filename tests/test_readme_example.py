"""The README's worked example runs as written and produces what the README says.

The commands are the fenced block after ``<!-- example -->`` in README.md, run by bash in a fresh
directory with the installed ``dcw`` first on PATH; the lines of the block after
``<!-- example-output -->`` must appear in what they print. Then the files they write are opened
and their numbers checked against the README's statements; last, the README's Python block (after
``<!-- example-python -->``) runs in the same directory. Three small LIGGGHTS runs (`dcw dem`,
the campaign's case and the Python block's `dcw.run_dem`): 45 s without the Python block, 85 s with
it, on the shared 2-core machine at load 9-12, hence slow."""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def block_after(marker: str) -> str:
    """The first fenced code block after an HTML comment ``<!-- marker -->`` in the README."""
    text = README.read_text()
    m = re.search(rf"<!-- {re.escape(marker)} -->\s*\n```[a-z]*\n(.*?)\n```", text, re.S)
    assert m, f"README.md has no fenced block after <!-- {marker} -->"
    return m.group(1)


def normalised(text: str) -> str:
    return " ".join(text.split())


def test_the_blocks_are_there():
    commands = block_after("example")
    for step in ("dcw kernel", "dcw dem", "dcw cg", "dcw solve", "dcw campaign"):
        assert step in commands
    assert "--size small" in commands and "--np" not in commands  # small, one rank
    assert block_after("example-output").strip()


@pytest.mark.slow
@pytest.mark.liggghts
def test_readme_example_runs_as_written(tmp_path):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", block_after("example")], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    printed = normalised(proc.stdout + proc.stderr)
    for line in block_after("example-output").splitlines():
        assert normalised(line) in printed, f"README says it prints {line.strip()!r}; it did not"

    # step 2: the printed nu is negative, the cubature positive, lambda agrees (JSON of the same file)
    k = json.loads(subprocess.run([str(Path(sys.executable).parent / "dcw"), "kernel", "mine.toml", "--json"],
                                  cwd=tmp_path, env=env, capture_output=True, text=True, check=True).stdout)
    assert k["nu_closed_form"] == pytest.approx(-5.76e-4, rel=1e-9)
    assert k["nu_cubature"] == pytest.approx(2.496e-3, rel=1e-9)
    assert k["lambda_cubature"] == pytest.approx(k["lambda_closed_form"], rel=1e-9)

    # step 3: the store: 220 flowing grains on 119 base grains, 6 frames
    with h5py.File(tmp_path / "mine/dem/run.h5") as h:
        types = h["particles/type"][()]
        flowing_mass = float(h["particles/mass"][()][types == 1].sum())
        assert (int((types == 1).sum()), int((types == 2).sum())) == (220, 119)
        assert h["frames/time"].shape == (6,)
        params = json.loads(h.attrs["params"])
        area = float(np.prod((h["box/hi"][()] - h["box/lo"][()])[:2]))  # m^2, the plane the profile averages over
        assert (params["theta_deg"], params["depth"]) == (14.0, 0.008)  # what step 5 uses

    # step 4: density and velocity with their units and errors; base left out; mass to round-off
    assert (tmp_path / "mine/fields.xdmf").is_file()
    with h5py.File(tmp_path / "mine/fields.h5") as h:
        assert h["density"].attrs["unit"] == "kg/m^3" and h["velocity"].attrs["unit"] == "m/s"
        assert "density_error" in h and "velocity_error" in h
        z = h["coordinates/z"][()]
        edges = h["coordinates/z_edges"][()]
        checks = json.loads(h.attrs["checks"])
        mass_on_grid = float(np.sum(h["density"][()] * np.diff(edges)) * area)
    assert z.shape == (91,)
    assert checks["n_boundary_particles"] == 119
    assert checks["mass_rel_error_max"] < 1e-12
    assert mass_on_grid == pytest.approx(flowing_mass, rel=1e-9)

    # step 5: u(y) of (37) with the kernel's nu; u_inf = g sin(theta) h / (k nu)
    with h5py.File(tmp_path / "mine/solution.h5") as h:
        y, u = h["coords/y"][()], h["fields/u"][()]
    s = 9.81 * math.sin(math.radians(14.0))
    u_inf = s * 0.008 / (500.0 * 2.496e-3)  # k = 500 1/m, the problem's default
    assert (y[0], y[-1]) == (0.0, pytest.approx(0.008, rel=1e-12))
    assert u[0] == pytest.approx(u_inf, rel=1e-9)
    assert u_inf == pytest.approx(0.0152132, rel=1e-5)  # as printed

    # step 6: the page, its numbers, and the case's DEM store where the README says it is
    report = tmp_path / "runs/compare/report"
    for name in ("index.html", "summary.json", "table.csv"):
        assert (report / name).is_file()
    stores = list((tmp_path / "runs/compare/dem").glob("inclined-*/run.h5"))
    assert len(stores) == 1
    summary = json.loads((report / "summary.json").read_text())
    assert (summary["n_cases"], summary["done"], summary["failed"]) == (1, 1, 0)
    (record,) = [json.loads(p.read_text()) for p in (tmp_path / "runs/compare/cases").glob("inclined-*/record.json")]
    assert record["kernel"]["nu_cubature"] > 0 and record["kernel"]["nu_closed_form"] < 0

    # the Python block, in the same directory: the same numbers through `import dcw`
    check = block_after("example-python") + """
import json, numpy as np
print(json.dumps(dict(nu=k.cubature.nu, unit=unit, n_z=len(z), u_max=float(np.nanmax(u)), u0=float(sol.fields["u"][0]),
                      frames=run["n_frames"], axes=list(cg.axes))))
"""
    out = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["nu"] == pytest.approx(2.496e-3, rel=1e-9) and got["unit"] == "m/s"
    assert (got["n_z"], got["frames"], got["axes"]) == (91, 6, ["z"])
    assert got["u0"] == pytest.approx(u_inf, rel=1e-9)
    assert 0 < got["u_max"] < 1.0  # m/s: grains sliding down a 14 degree slope for 0.05 s
