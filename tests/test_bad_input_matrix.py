"""The bad-input matrix: every `dcw` command, a user's worst day, one clear line and nothing written.

Each case runs the real CLI in a fresh directory holding a few good files; it asserts the exit code
(2 for bad input), that stderr is exactly one line ``error: ...`` naming the offending key or file,
that there is no traceback, and that no file in the directory was created, changed or removed.
"""
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
PAPER = (ROOT / "dem_cases/materials/paper.toml").read_text()

GOOD_DUMP = """ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS pp pp pp
0 0.01
0 0.01
0 0.01
ITEM: ATOMS id type x y z vx vy vz radius mass
1 1 0.002 0.005 0.005 0 0 0 0.001 1e-5
2 1 0.007 0.005 0.005 0 0 0 0.001 1e-5
"""


def setup_files(d: Path):
    (d / "paper.toml").write_text(PAPER)
    (d / "bad.toml").write_text("[particles\ndiameter = 1\n")
    (d / "typo.toml").write_text(PAPER.replace("density", "densty", 1))
    (d / "restitution.toml").write_text(
        "[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\n[contact]\nnormal = \"hertz\"\n"
        "tangential = \"history\"\nfriction = 0.5\nyoungs_modulus = 5e6\npoisson_ratio = 0.45\nrestitution = 1.2\n")
    (d / "dense.toml").write_text(PAPER.replace("packing_fraction = 0.6", "packing_fraction = 0.8"))
    (d / "nan.toml").write_text(PAPER.replace("diameter = 0.002", "diameter = nan"))
    (d / "wrongtype.toml").write_text(PAPER.replace("kn = 2000.0", 'kn = "stiff"'))
    (d / "table.csv").write_text("not a contact table\n")
    (d / "afile").write_text("I am a file\n")
    (d / "good.dump").write_text(GOOD_DUMP)
    (d / "novel.dump").write_text(GOOD_DUMP.replace("vx vy vz ", "").replace(" 0 0 0 0.001", " 0.001"))
    (d / "truncated.dump").write_text(GOOD_DUMP + GOOD_DUMP.replace("ITEM: TIMESTEP\n0", "ITEM: TIMESTEP\n10")[:150])
    (d / "changing.dump").write_text(GOOD_DUMP + GOOD_DUMP.replace("ITEM: TIMESTEP\n0", "ITEM: TIMESTEP\n10")
                                     .replace("ATOMS\n2", "ATOMS\n1").rsplit("\n2 1", 1)[0] + "\n")
    (d / "empty.h5").write_bytes(b"")
    with h5py.File(d / "notastore.h5", "w") as f:
        f["x"] = np.zeros(3)
    (d / "runs").mkdir()
    (d / "runs" / "broken").mkdir()
    (d / "runs" / "broken" / "campaign.json").write_text("{not json")
    (d / "c_scene.toml").write_text('[campaign]\noutput = "runs/c"\n[[case]]\nscene = "tubee"\nsize = "small"\n')
    (d / "c_file_out.toml").write_text('[campaign]\noutput = "afile"\n[[case]]\nscene = "tube"\nsize = "small"\n')
    (d / "c_key.toml").write_text('[campaign]\noutput = "runs/c"\n[[case]]\nscene = "tube"\nsize = "small"\nseed = [1]\n')


CASES = [
    # dcw kernel
    ("kernel malformed TOML", ["kernel", "bad.toml"], "malformed TOML"),
    ("kernel misspelled key", ["kernel", "typo.toml"], "did you mean 'density'"),
    ("kernel restitution > 1", ["kernel", "restitution.toml"], "contact.restitution"),
    ("kernel packing fraction > 0.74", ["kernel", "dense.toml"], "particles.packing_fraction"),
    ("kernel NaN diameter", ["kernel", "nan.toml"], "particles.diameter"),
    ("kernel wrong type", ["kernel", "wrongtype.toml"], "contact.kn"),
    ("kernel missing file", ["kernel", "missing.toml"], "missing.toml"),
    ("kernel bad contact table", ["kernel", "paper.toml", "--contacts", "table.csv"], "table.csv"),
    # dcw dem
    ("dem unknown scene", ["dem", "tubee", "--out", "runs/x"], "tubee"),
    ("dem theta >= 90", ["dem", "inclined", "--set", "theta_deg=95", "--out", "runs/x"], "theta_deg"),
    ("dem negative depth", ["dem", "inclined", "--set", "depth=-0.01", "--out", "runs/x"], "depth"),
    ("dem misspelled parameter", ["dem", "inclined", "--set", "theta=20", "--out", "runs/x"], "theta"),
    ("dem wrong type", ["dem", "inclined", "--set", "theta_deg=steep", "--out", "runs/x"], "theta_deg"),
    ("dem infinite value", ["dem", "inclined", "--set", "theta_deg=inf", "--out", "runs/x"], "theta_deg"),
    ("dem packing fraction > 0.74", ["dem", "shear_wave", "--set", "packing_fraction=0.8", "--out", "runs/x"],
     "packing_fraction"),
    ("dem output is a file", ["dem", "inclined", "--size", "small", "--out", "afile"], "afile"),
    ("dem bad material file", ["dem", "inclined", "--set", "material=restitution.toml", "--out", "runs/x"],
     "restitution"),
    # dcw cg
    ("cg missing input", ["cg", "missing.h5", "--out", "f.h5"], "missing.h5"),
    ("cg empty store", ["cg", "empty.h5", "--out", "f.h5"], "empty.h5"),
    ("cg not a store", ["cg", "notastore.h5", "--out", "f.h5"], "notastore.h5"),
    ("cg width <= 0", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--width", "0", "--out", "f.h5"],
     "width"),
    ("cg width larger than box", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--width", "0.5",
                                  "--out", "f.h5"], "width"),
    ("cg dump without contacts", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "contact_stress",
                                  "--out", "f.h5"], "contacts"),
    ("cg dump without velocities", ["cg", "novel.dump", "--timestep", "1e-5", "--out", "f.h5"], "v"),
    ("cg truncated dump", ["cg", "truncated.dump", "--timestep", "1e-5", "--out", "f.h5"], "truncated.dump"),
    ("cg particle count changes", ["cg", "changing.dump", "--timestep", "1e-5", "--out", "f.h5"], "changing.dump"),
    ("cg unknown field", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "densty", "--out", "f.h5"], "densty"),
    # dcw solve / stability
    ("solve negative grid", ["solve", "tube", "--grid", "-4"], "grid"),
    ("solve grid of 2", ["solve", "inclined", "--grid", "2"], "grid"),
    ("solve k < 0", ["solve", "inclined", "--set", "k=-1"], "k"),
    ("solve theta out of range", ["solve", "inclined", "--set", "theta_deg=120"], "theta_deg"),
    ("solve nu + lam <= 0", ["solve", "shear_wave", "--set", "nu=0.001", "--set", "lam=-0.002"], "lam"),
    ("solve t_end < 0", ["solve", "tube", "--set", "t_end=-1", "--integrator", "ssprk3"], "t_end"),
    ("solve unknown form", ["solve", "vibrating_bed", "--set", "form=printed"], "form"),
    ("solve misspelled parameter", ["solve", "tube", "--set", "nuu=0.01"], "nuu"),
    ("stability nu <= 0", ["stability", "vibrating_bed", "--set", "nu=-0.3"], "nu"),
    ("stability unknown scene", ["stability", "tubee"], "tubee"),
    # dcw campaign / report
    ("campaign unknown scene", ["campaign", "c_scene.toml"], "tubee"),
    ("campaign output is a file", ["campaign", "c_file_out.toml"], "afile"),
    ("campaign misspelled key", ["campaign", "c_key.toml"], "seed"),
    ("campaign missing file", ["campaign", "nope.toml"], "nope.toml"),
    ("report not a run directory", ["report", "runs"], "campaign.json"),
    ("report corrupt campaign.json", ["report", "runs/broken"], "campaign.json"),
    # outputs that cannot be written, NaN on the command line
    ("solve output under a file", ["solve", "tube", "--out", "afile/sol.h5"], "afile"),
    ("solve output is a directory", ["solve", "tube", "--out", "."], "directory"),
    ("solve NaN parameter", ["solve", "tube", "--set", "nu=nan"], "nu"),
    ("stability NaN parameter", ["stability", "tube", "--set", "nu=nan"], "nu"),
    ("dem NaN parameter", ["dem", "inclined", "--set", "theta_deg=nan", "--out", "runs/x"], "theta_deg"),
    ("cg store not HDF5", ["cg", "afile", "--out", "out.h5"], "afile"),
]


def snapshot(d: Path) -> dict:
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(d.rglob("*"))}


@pytest.mark.parametrize("name, args, expected", CASES, ids=[c[0] for c in CASES])
def test_bad_input(tmp_path, name, args, expected):
    setup_files(tmp_path)
    before = snapshot(tmp_path)
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env=env)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, f"exit {proc.returncode}; stderr: {proc.stderr[-2000:]}"
    assert "Traceback" not in proc.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-2000:]
    assert expected in lines[0], lines[0]
    assert ".partial" not in lines[0], "the message names a temporary, not the user's path"
    assert snapshot(tmp_path) == before, "the command changed the directory"


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_material_file(tmp_path):
    p = tmp_path / "secret.toml"
    p.write_text("[particles]\n")
    p.chmod(0)
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "kernel", str(p)], capture_output=True, text=True)
    assert proc.returncode == 2 and "secret.toml" in proc.stderr and "Traceback" not in proc.stderr


def test_matrix_is_large_enough():
    commands = {c[1][0] for c in CASES}
    assert len(CASES) >= 30 and commands == {"kernel", "dem", "cg", "solve", "stability", "campaign", "report"}


@pytest.mark.parametrize("args", [["solve", "shear_wave", "--set", "nu=1e300", "--json"],
                                  ["solve", "inclined", "--set", "g=1e308"]])
def test_extreme_but_finite_values_answer_without_traceback(tmp_path, args):
    """Finite but absurd coefficients: a result or one error line, never a traceback or warning spill."""
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert "Traceback" not in proc.stderr and "Warning" not in proc.stderr
    assert proc.returncode in (0, 1, 2)
    if proc.returncode:
        assert len(proc.stderr.strip().splitlines()) == 1
