"""`dcw cg` never writes over its input or a file it did not write, and refuses bad values before
any work: exit 2, one line naming the option, the directory unchanged."""
import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

STORE = Path(__file__).resolve().parents[2] / "dem_cases" / "data" / "cg_reference" / "inclined_small.run.h5"


def _dcw(cwd, *args):
    return subprocess.run([sys.executable, "-m", "dem_cases.cli", "cg", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def _tree(d: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir()) if p.is_file()}


@pytest.fixture
def workdir(tmp_path):
    shutil.copy(STORE, tmp_path / "s.h5")
    (tmp_path / "notours.h5").write_text("a user's file\n")
    (tmp_path / "link.h5").symlink_to("s.h5")
    (tmp_path / "sub").mkdir()
    return tmp_path


@pytest.mark.parametrize("args, words", [
    (["s.h5", "--out", "s.h5"], "--out s.h5: is the input"),
    (["s.h5", "--out", "./s.h5"], "is the input"),
    (["s.h5", "--out", "sub/../s.h5"], "is the input"),
    (["s.h5", "--out", "link.h5"], "--out link.h5: is the input"),
    (["s.h5", "--out", "f.xdmf"], "--out f.xdmf: give the HDF5 file (e.g. f.h5); its XDMF sidecar"),
    (["s.h5", "--out", "notours.h5"], "--out notours.h5: exists and is not a fields file written by dcw"),
    (["s.h5", "--out", "sub"], "--out sub: is a directory"),
    (["s.h5", "--contact-table", "s.h5"], "--contact-table s.h5: is the input"),
    (["s.h5", "--timestep", "nan"], "--timestep = nan: must be a finite number > 0"),
    (["s.h5", "--timestep", "0"], "--timestep = 0.0: must be a finite number > 0"),
    (["s.h5", "--period", "-1"], "--period = -1.0: must be a finite number > 0"),
    (["s.h5", "--gravity", "nan,0,-9.81"], "--gravity = 'nan,0,-9.81': every number must be finite"),
    (["s.h5", "--threads", "0"], "--threads = 0: must be an integer >= 1"),
    (["s.h5", "--bins", "1000000000"], "more than the limit 4 GB; use fewer bins or frames, or raise --max-memory-gb"),
    (["s.h5", "--frames", "::0"], "a slice step of 0 selects nothing"),
])
def test_refused_with_nothing_written(workdir, args, words):
    before = _tree(workdir)
    out = _dcw(workdir, "--fields", "density", *args)
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith("error: ") and out.stderr.count("\n") == 1 and words in out.stderr, out.stderr
    assert _tree(workdir) == before and sorted(p.name for p in (workdir / "sub").iterdir()) == []


def test_its_own_output_is_replaced_a_foreign_one_never(workdir):
    assert _dcw(workdir, "s.h5", "--fields", "density", "--out", "f.h5").returncode == 0
    first = _tree(workdir)["f.h5"]
    assert _dcw(workdir, "s.h5", "--fields", "density,velocity", "--out", "f.h5").returncode == 0  # ours: replaced
    assert _tree(workdir)["f.h5"] != first
    before = _tree(workdir)
    out = _dcw(workdir, "s.h5", "--fields", "density", "--out", "notours.h5", "--force")
    assert out.returncode == 2 and "notours.h5: exists and is not a fields file written by dcw" in out.stderr
    assert "--force" not in out.stderr and _tree(workdir) == before
    assert (workdir / "s.h5").read_bytes() == STORE.read_bytes()
