"""Faults underneath the workbench: LIGGGHTS missing, failing, killed; truncated or NaN dumps; a full
disk during the store write; NaN in continuum output. Each ends in one line with exit code 1 and
leaves the earlier ``run.h5`` byte for byte as it was."""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from dem_cases import dumps
from dem_cases.errors import DemInputError

REAL_LIGGGHTS = shutil.which("liggghts")
needs_liggghts = pytest.mark.skipif(REAL_LIGGGHTS is None, reason="liggghts not installed")
ROOT = Path(__file__).resolve().parents[2]


def dcw(args, path=None, timeout=180, pre=None):
    env = dict(os.environ)
    if path is not None:
        env["PATH"] = path
    cmd = [sys.executable, *(pre or ["-m", "dem_cases.cli"]), *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=timeout)


def one_line(proc):
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def fake_bin(tmp: Path, name: str, body: str) -> Path:
    d = tmp / "bin"
    d.mkdir(exist_ok=True)
    p = d / name
    p.write_text(body)
    p.chmod(p.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return d


#: A wrapper that runs the real LIGGGHTS with its trajectory going elsewhere, then writes traj.dump
#: damaged (python snippet on ``d``) before it exits: the workbench reads the dump as it is written,
#: so the damage must be there before the writer ends, as a failing LIGGGHTS would leave it.
WRAPPER = """#!{py}
import subprocess, sys
if "in.prepare" in sys.argv:  # the preparation writes no dumps; the production's are damaged
    sys.exit(subprocess.call([{real!r}] + sys.argv[1:]))
text = open("in.liggghts").read()
open("in.liggghts", "w").write(text.replace("traj.dump", "traj.undamaged"))
rc = subprocess.call([{real!r}] + sys.argv[1:])
d = open("traj.undamaged", "rb").read()
{edit}
open("traj.dump", "wb").write(d)
sys.exit(rc)
"""


@pytest.fixture(scope="module")
def good_case(tmp_path_factory):
    """A completed small inclined case (its run.h5 must survive every fault below)."""
    if REAL_LIGGGHTS is None:
        pytest.skip("liggghts not installed")
    out = tmp_path_factory.mktemp("good") / "case"
    proc = dcw(["dem", "inclined", "--size", "small", "--out", str(out), "--no-progress"])
    assert proc.returncode == 0, proc.stderr
    return out


def assert_failed_intact(proc, out: Path, before: str, *words):
    assert proc.returncode == 1, proc.stderr
    line = one_line(proc)
    for w in words:
        assert w in line, line
    assert digest(out / "run.h5") == before, "the earlier store was changed"
    assert (out / "FAILED").exists()
    assert not list(out.glob(".*.partial")), "a temporary was left behind"


# ---------------------------------------------------------------------------------- LIGGGHTS missing
def test_liggghts_not_on_path_says_make_setup(tmp_path):
    # PATH holds only a directory of our own (no liggghts, no mpirun): /bin is /usr/bin on Debian
    empty = tmp_path / "bin"
    empty.mkdir()
    out = tmp_path / "case"
    proc = dcw(["dem", "inclined", "--out", str(out), "--no-progress"], path=str(empty))
    assert proc.returncode == 1, proc.stderr
    line = one_line(proc)
    assert "liggghts" in line and "make setup" in line


def test_mpirun_not_on_path_says_make_setup(tmp_path):
    d = tmp_path / "bin"
    d.mkdir()
    if REAL_LIGGGHTS:
        (d / "liggghts").symlink_to(REAL_LIGGGHTS)
    else:
        fake_bin(tmp_path, "liggghts", "#!/bin/sh\nexit 0\n")
    proc = dcw(["dem", "inclined", "--np", "2", "--out", str(tmp_path / "case"), "--no-progress"], path=str(d))
    assert proc.returncode == 1, proc.stderr
    line = one_line(proc)
    assert "mpirun" in line and "make setup" in line


# ---------------------------------------------------------------------------------- LIGGGHTS failing
FAKES = {
    "exits non-zero": ("#!/bin/sh\necho 'LIGGGHTS (Version fake)'\necho 'about to fail'\nexit 3\n",
                       ["exited with code 3"]),
    "killed by a signal": ("#!/bin/sh\necho 'LIGGGHTS (Version fake)'\nkill -SEGV $$\nsleep 5\n",
                           ["killed by signal SIGSEGV"]),
    "NaN in thermo": ("#!/bin/sh\necho 'LIGGGHTS (Version fake)'\necho 'Step KinEng'\n"
                      "echo '0 0.5'\necho '100 nan'\nexec sleep 60\n", ["NaN/inf in thermo"]),
    "ERROR line": ("#!/bin/sh\necho 'ERROR: Lost atoms: original 10 current 9 (thermo.cpp:389)'\nexit 1\n",
                   ["Lost atoms"]),
}


@needs_liggghts
@pytest.mark.parametrize("fault", sorted(FAKES))
def test_liggghts_fault_keeps_store(good_case, tmp_path, fault):
    body, words = FAKES[fault]
    d = fake_bin(tmp_path, "liggghts", body)
    before = digest(good_case / "run.h5")
    proc = dcw(["dem", "inclined", "--size", "small", "--out", str(good_case), "--no-progress"],
               path=f"{d}:{os.environ['PATH']}", timeout=60)
    assert_failed_intact(proc, good_case, before, *words)


DUMP_EDITS = {
    # the last frame loses its second half (mid-line): a frame cut off mid-frame
    "cut mid-frame": ("d = d[: len(d) - len(d[d.rfind(b'ITEM: ATOMS'):]) // 2]", ["traj.dump", "truncated"]),
    # only the last few bytes go: the value count can still match, the last number is cut short
    "cut mid-number": ("d = d[:-4]", ["traj.dump", "truncated"]),
    # the last column of one atom in the first frame (the lid's force on it) becomes nan
    "NaN in a dump": ("i = d.find(b'ITEM: ATOMS'); j = d.find(b'\\n', i) + 1; k = d.find(b'\\n', j)\n"
                      "row = d[j:k].split(); row[-1] = b'nan'; d = d[:j] + b' '.join(row) + d[k:]",
                      ["traj.dump", "column f_force_lid[3] = nan", "not finite"]),
}


@needs_liggghts
@pytest.mark.parametrize("fault", sorted(DUMP_EDITS))
def test_damaged_dump_keeps_store(good_case, tmp_path, fault):
    edit, words = DUMP_EDITS[fault]
    d = fake_bin(tmp_path, "liggghts", WRAPPER.format(py=sys.executable, real=REAL_LIGGGHTS, edit=edit))
    before = digest(good_case / "run.h5")
    proc = dcw(["dem", "inclined", "--size", "small", "--out", str(good_case), "--no-progress"],
               path=f"{d}:{os.environ['PATH']}")
    assert_failed_intact(proc, good_case, before, *words)


def test_dump_cut_mid_line_is_refused(tmp_path):
    text = ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 1\n0 1\n0 1\n"
            "ITEM: ATOMS id x y z\n1 0.1 0.2 0.3\n2 0.4 0.5 0.625\n")
    good = tmp_path / "good.dump"
    good.write_text(text)
    assert len(dumps.read_dump(good)) == 1
    cut = tmp_path / "cut.dump"
    cut.write_text(text[:-3])  # "0.625" -> "0.6": the same number of values
    with pytest.raises(DemInputError, match=r"cut\.dump: line 11: .*\(truncated file\?\)"):
        dumps.read_dump(cut)


# ---------------------------------------------------------------------------------- full disk
#: The limit is set once the production's LIGGGHTS runs (so that LIGGGHTS' own files are not limited)
#: and lifted when the store's writer returns: the store is written beside LIGGGHTS (np 1 on a free
#: core) or after it (np 2), and the limit covers it either way.
DISK_FULL = """
import resource, signal, sys
from dem_cases import runner, store
soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
signal.signal(signal.SIGXFSZ, signal.{sig})
run, write = runner.run_liggghts, store.write_store
def limited_run(*a, **k):
    if k.get("what") == "LIGGGHTS production":
        k["on_start"] = lambda proc: resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, hard))
    return run(*a, **k)
def lifted_after(*a, **k):
    try:
        return write(*a, **k)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
runner.run_liggghts, store.write_store = limited_run, lifted_after
from dem_cases.cli import main
sys.exit(main())
"""


@needs_liggghts
@pytest.mark.parametrize("np_", [1, 2])
@pytest.mark.parametrize("sig", ["SIG_IGN", "SIG_DFL"])
def test_disk_full_during_store_write_keeps_store(good_case, sig, np_):
    """RLIMIT_FSIZE below the store's size, set only while the store is written: with SIGXFSZ ignored
    the write fails with EFBIG (an exception), with the default action the process is killed mid-write.
    One rank: the store is written beside LIGGGHTS; two (all the cores): after it."""
    if np_ > (os.cpu_count() or 1):
        pytest.skip("needs two cores")
    before = digest(good_case / "run.h5")
    limit = (good_case / "run.h5").stat().st_size // 3
    code = DISK_FULL.format(sig=sig, limit=limit)
    proc = dcw(["dem", "inclined", "--size", "small", "--np", str(np_), "--out", str(good_case), "--no-progress"],
               pre=["-c", code])
    assert digest(good_case / "run.h5") == before, "the earlier store was changed"
    if sig == "SIG_IGN":
        # the error is one DemRunError line and exit 1 (the CLI ends the process before HDF5's
        # finalisers, which would crash on the failed temporary)
        assert proc.returncode == 1, proc.stderr
        assert "Exception ignored" not in proc.stderr, proc.stderr
        errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
        assert len(errors) == 1 and "writing the store" in errors[0] and "disk full" in errors[0], proc.stderr
        assert (good_case / "FAILED").exists()
        status = json.loads((good_case / "status.json").read_text())
        assert status["state"] == "failed" and "disk full" in status["error"]
        assert not list(good_case.rglob("*.partial")), "the failed write left its temporary"
    else:
        assert proc.returncode == -25, proc.stderr  # SIGXFSZ: killed mid-write
        (partial,) = good_case.rglob(".run.h5.*.partial")  # only the temporary (in work/) is incomplete ...
        again = dcw(["dem", "inclined", "--size", "small", "--out", str(good_case), "--no-progress"])
        assert again.returncode == 0, again.stderr
        assert not partial.exists() and not list(good_case.rglob("*.partial"))  # ... and the next run removes it
        assert json.loads((good_case / "status.json").read_text())["state"] == "complete"


# ---------------------------------------------------------------------------------- continuum NaN
#: The solver's state poisoned with one NaN at its 30th stage (the bounds on every input keep a real
#: overflow from being typed in): the blow-up detection must catch it.
NAN_IN_SOLVER = """
import sys
import numpy as np
from continuum import integrators
orig = integrators.integrate
def poisoned(system, u0, *a, **k):
    stage, calls = system.stage, [0]
    def stage_nan(out, *args):
        stage(out, *args)
        calls[0] += 1
        if calls[0] == 30:
            out.flat[0] = np.nan
    system.stage = stage_nan
    return orig(system, u0, *a, **k)
integrators.integrate = poisoned
from dem_cases.cli import main
sys.exit(main())
"""


def test_continuum_blow_up_is_one_line_and_writes_nothing(tmp_path):
    target = tmp_path / "sol.h5"
    assert dcw(["solve", "tube", "--out", str(target)]).returncode == 0  # an earlier solution of ours
    earlier = target.read_bytes()
    proc = dcw(["solve", "tube", "--integrator", "ssprk3", "--out", str(target)], pre=["-c", NAN_IN_SOLVER])
    assert proc.returncode == 1, proc.stderr
    line = one_line(proc)
    assert "blow-up: non-finite values at step" in line and "(ssprk3, dt = " in line
    assert target.read_bytes() == earlier
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sol.h5"]  # no temporary either
