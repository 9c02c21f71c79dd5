"""Gaps of tests/test_bad_input_matrix.py: an output path under a file (cg, solve), NaN in --set, an
output that is a directory. Same contract: exit 2, one line naming the path or key, directory unchanged."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_bad_input_matrix import setup_files, snapshot


CASES = [
    ("solve output under a file", ["solve", "tube", "--out", "afile/sol.h5"], "afile"),
    ("solve output is a directory", ["solve", "tube", "--out", "."], "directory"),
    ("solve NaN parameter", ["solve", "tube", "--set", "nu=nan"], "nu"),
    ("stability NaN parameter", ["stability", "tube", "--set", "nu=nan"], "nu"),
    ("dem NaN parameter", ["dem", "inclined", "--set", "theta_deg=nan", "--out", "runs/x"], "theta_deg"),
    ("cg store not HDF5", ["cg", "afile", "--out", "out.h5"], "afile"),
]


@pytest.mark.parametrize("name, args, expected", CASES, ids=[c[0] for c in CASES])
def test_bad_input_extra(tmp_path, name, args, expected):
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
    setup_files(tmp_path)
    p = tmp_path / "secret.toml"
    p.write_text("[particles]\n")
    p.chmod(0)
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "kernel", str(p)], capture_output=True, text=True)
    assert proc.returncode == 2 and "secret.toml" in proc.stderr and "Traceback" not in proc.stderr
