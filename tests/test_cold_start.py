"""Start-up of the command line: `dcw --version`, one command module imported per command, and the
cold start of `dcw cg` — compiled once (and said so on a terminal), loaded from numba's cache by
the next process. Times are printed, never asserted (speed lives in the benchmarks)."""
from __future__ import annotations

import json
import os
import pty
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.coarse.test_field_combinations import CONTACT_COLUMNS, synthetic_run

ROOT = Path(__file__).resolve().parents[1]
DCW = [sys.executable, "-m", "dem_cases.cli"]
NOTICE = "compiling the coarse-graining loops"


def test_version():
    out = subprocess.run([*DCW, "--version"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "dcw 0.1.0", out
    assert out.stderr == ""


def test_a_command_imports_only_its_own_module():
    code = ("import json, sys; from dem_cases.cli import build_parser; build_parser(['stability']); "
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('dem_cases.commands.'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    loaded = json.loads(out.stdout)
    # stability's own module (and whatever it imports itself), not the others: not cg, which loads numba
    assert "dem_cases.commands.stability" in loaded and "dem_cases.commands.cg" not in loaded, loaded
    assert "dem_cases.commands.campaign" not in loaded and len(loaded) < 7, loaded


def test_cg_of_a_dump_imports_only_what_a_dump_needs(tmp_path):
    """`dcw cg` of a LIGGGHTS dump runs without the runner and the scenes (and through them
    scipy.spatial), MDAnalysis and xml.sax (urllib, ssl): ~1 s of every run, none of it used."""
    atoms, local, _ = synthetic_run(tmp_path)
    code = ("import json, sys; from dem_cases.cli import main\n"
            "rc = main()\nassert rc == 0, rc\nprint(json.dumps(sorted(sys.modules)))")
    argv = ["cg", str(atoms), "--contacts", str(local), "--contact-columns", CONTACT_COLUMNS, "--timestep", "1e-5",
            "--bins", "6", "--width", "2d", "--average", "time", "--out", str(tmp_path / "f.h5")]
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert "dem_cases.coarse_graining" in loaded and (tmp_path / "f.h5").exists()  # it did run
    for heavy in ("dem_cases.runner", "dem_cases.store", "dem_cases.scenes", "scipy.spatial", "MDAnalysis",
                  "xml.sax.saxutils", "urllib.request"):
        assert heavy not in loaded, heavy


def test_help_still_lists_every_command():
    out = subprocess.run([*DCW, "--help"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0
    for name in ("campaign", "cg", "dem", "kernel", "report", "solve", "stability"):
        assert f"\n    {name}" in out.stdout, name


def _on_a_terminal(cmd, env):
    """Run ``cmd`` with stderr on a pseudo-terminal: (exit code, stderr text, wall seconds)."""
    master, slave = pty.openpty()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=slave, cwd=ROOT, env=env)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    rc = proc.wait(timeout=600)
    os.close(master)
    return rc, b"".join(chunks).decode(errors="replace"), time.perf_counter() - t0


@pytest.mark.slow
def test_cold_start_compiles_once_and_says_so(tmp_path):
    atoms, local, _ = synthetic_run(tmp_path)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))  # an empty cache
    cmd = [*DCW, "cg", str(atoms), "--contacts", str(local), "--contact-columns", CONTACT_COLUMNS,
           "--timestep", "1e-5", "--bins", "6", "--width", "2d",
           "--fields", "density,velocity,kinetic_stress,contact_stress"]
    rc, err, cold = _on_a_terminal(cmd, env)
    assert rc == 0, err
    assert err.count(NOTICE) == 1, err
    assert any((tmp_path / "numba-cache").rglob("*.nbi")), "numba wrote no cache index"
    rc, err, warm = _on_a_terminal(cmd, env)
    assert rc == 0, err
    assert NOTICE not in err, "the second process compiled again: " + err
    # the notice is for terminals only: a redirected stderr keeps one line per error
    fresh = dict(env, NUMBA_CACHE_DIR=str(tmp_path / "other-cache"))
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=fresh, timeout=600)
    assert out.returncode == 0 and NOTICE not in out.stderr, out.stderr
    print(f"\ncold start (empty cache) {cold:.1f} s, warm {warm:.1f} s, load {os.getloadavg()[0]:.2f}")
