"""Nothing lost, second pass: links where dcw keeps its own files, one kind of file never replacing
another, the Python API under the same guard as the command line, the report's trust in stored
records, and termination by any of SIGINT, SIGTERM, SIGHUP.

Every refusal: exit 2 (or the same error from Python), one line naming the path, and the files
around it byte for byte as they were (``procs.snapshot``).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dem_cases.atomic import LOCK_FILE, directory_lock, waiting_lock
from dem_cases.errors import DemInputError
from tests.hardening.procs import snapshot
from tests.hardening.test_reliability_outputs import dcw, refused

ROOT = Path(__file__).resolve().parents[2]
NOTES = "my notes, not a lock\n"
CAMPAIGN = '[campaign]\noutput = "C"\n[[case]]\nscene = "tube"\nsize = "small"\n'


def notes(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text(NOTES)
    return path


# ---------------------------------------------------------------------------------- links where our files belong
@pytest.mark.parametrize("command", ["dem", "campaign"])
def test_a_symlinked_lock_file_is_refused_and_its_target_kept(tmp_path, command):
    target = notes(tmp_path)
    d = tmp_path / ("D" if command == "dem" else "C")
    d.mkdir()
    (d / LOCK_FILE).symlink_to(target)
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    before = snapshot(tmp_path)
    args = ["dem", "inclined", "--out", "D", "--no-progress"] if command == "dem" else ["campaign", "c.toml"]
    refused(dcw(args, tmp_path), f"{d.name}/{LOCK_FILE} is a symbolic link (to {target})", "nothing was changed",
            "remove the link")
    assert snapshot(tmp_path) == before and target.read_text() == NOTES


@pytest.mark.parametrize("lock", [directory_lock, waiting_lock])
@pytest.mark.parametrize("kind", ["symlink", "hardlink", "foreign"])
def test_the_lock_file_is_never_written_through_a_link_or_over_a_file(tmp_path, lock, kind):
    target = notes(tmp_path)
    d = tmp_path / "D"
    d.mkdir()
    if kind == "symlink":
        (d / LOCK_FILE).symlink_to(target)
    elif kind == "hardlink":
        os.link(target, d / LOCK_FILE)
    else:
        (d / LOCK_FILE).write_text(NOTES)
    before = snapshot(tmp_path)
    words = {"symlink": "is a symbolic link", "hardlink": "has 1 other name(s) (a hard link",
             "foreign": "holds something else than a lock record of dcw"}[kind]
    with pytest.raises(DemInputError, match=r"D/\.dcw\.lock " + re.escape(words)):
        with (directory_lock(d, "campaign") if lock is directory_lock else waiting_lock(d)):
            pass
    assert snapshot(tmp_path) == before and target.read_text() == NOTES
    (d / LOCK_FILE).unlink()
    with directory_lock(d, "campaign") as path:  # its own lock file: created, held, a record of ours
        assert json.loads(path.read_text())["format"] == "dcw-lock 1"


@pytest.mark.parametrize("name", ["FAILED", "status.json", "run.h5", "work"])
def test_a_symlink_where_a_dem_case_keeps_its_files_is_refused(tmp_path, name):
    target = notes(tmp_path)
    d = tmp_path / "D"
    d.mkdir()
    if name != "status.json":
        (d / "status.json").write_text(json.dumps({"format": "dcw-dem-case 1", "state": "failed", "scene": "tube",
                                                   "started_utc": "2026-01-01T00:00:00Z"}))
    (d / name).symlink_to(target if name != "work" else tmp_path)
    before = snapshot(tmp_path)
    refused(dcw(["dem", "tube", "--out", "D", "--no-progress"], tmp_path), f"D/{name} is a symbolic link",
            "nothing was changed")
    assert snapshot(tmp_path) == before and target.read_text() == NOTES


@pytest.mark.parametrize("name", ["cases", "dem", "report", "campaign.json"])
def test_a_symlink_where_a_campaign_keeps_its_files_is_refused(tmp_path, name):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "index.html").write_text("<p>my page</p>\n")
    c = tmp_path / "C"
    c.mkdir()
    (c / name).symlink_to(elsewhere)
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    before = snapshot(tmp_path)
    refused(dcw(["campaign", "c.toml"], tmp_path), f"C/{name} is a symbolic link (to {elsewhere})")
    assert snapshot(tmp_path) == before


# ---------------------------------------------------------------------------------- one kind never replaces another
REFERENCE = ROOT / "dem_cases" / "data" / "cg_reference"


@pytest.fixture()
def kinds(tmp_path):
    """One file of every kind a command might be pointed at: a run store inside a campaign's DEM
    directory with its status, a fields file, a solution, a ladder table, and a user's file."""
    dem = tmp_path / "C" / "dem" / "inclined-0123456789ab"
    dem.mkdir(parents=True)
    shutil.copy(REFERENCE / "inclined_small.run.h5", dem / "run.h5")
    (dem / "status.json").write_text(json.dumps({"format": "dcw-dem-case 1", "state": "complete"}))
    shutil.copy(REFERENCE / "profile_z_lucy.fields.h5", tmp_path / "f.h5")
    for args in (["solve", "tube", "--set", "nu=1e-4", "--out", "sol.h5"],
                 ["solve", "tube", "--ladder", "8,16", "--out", "ladder.json"]):
        assert dcw(args, tmp_path).returncode == 0
    notes(tmp_path)
    return {"store": dem / "run.h5", "status": dem / "status.json", "fields": tmp_path / "f.h5",
            "solution": tmp_path / "sol.h5", "ladder": tmp_path / "ladder.json", "user": tmp_path / "notes.txt"}


CG = ["cg", "C/dem/inclined-0123456789ab/run.h5", "--fields", "density"]
SOLVE = ["solve", "tube", "--set", "nu=1e-4"]
LADDER = ["solve", "tube", "--ladder", "8,16"]


@pytest.mark.parametrize("command, target, words", [
    (CG, "store", "is the input"),  # (its own input, besides)
    (CG, "status", "is a json file written by dcw, and a fields file never replaces one of another kind"),
    (CG, "solution", "is a solution file written by dcw, and a fields file never replaces"),
    (CG, "user", "exists and is not a fields file written by dcw"),
    (SOLVE, "store", "is a run store file written by dcw, and a solution file never replaces"),
    (SOLVE, "fields", "is a fields file written by dcw, and a solution file never replaces"),
    (SOLVE, "user", "exists and is not a solution file written by dcw"),
    (LADDER, "status", "is a json file written by dcw, and a ladder file never replaces"),
    (LADDER, "user", "exists and is not a ladder file written by dcw"),
])
def test_force_never_lets_one_kind_replace_another(tmp_path, kinds, command, target, words):
    before = snapshot(tmp_path)
    out = os.path.relpath(kinds[target], tmp_path)
    line = refused(dcw([*command, "--out", out, "--force"], tmp_path), f"--out {out}: {words}")
    assert "--force" not in line  # nothing to force: the file is never replaced
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("command, target", [(CG, "fields"), (SOLVE, "solution"), (LADDER, "ladder")])
def test_a_file_of_the_same_kind_is_replaced(tmp_path, kinds, command, target):
    before = snapshot(tmp_path)
    proc = dcw([*command, "--out", kinds[target].name, "--force"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    after = snapshot(tmp_path)
    assert after[kinds[target].name] != before[kinds[target].name]
    assert {k: v for k, v in after.items() if not k.startswith(kinds[target].stem)} == \
        {k: v for k, v in before.items() if not k.startswith(kinds[target].stem)}


# ---------------------------------------------------------------------------------- the Python API: the same guard
def test_the_api_keeps_the_output_promises_of_the_command_line(tmp_path, kinds, monkeypatch):
    import dcw as api
    monkeypatch.chdir(tmp_path)
    store = kinds["store"]
    (tmp_path / "link").symlink_to(store.parent)
    before = snapshot(tmp_path)
    for call, words in [
        (lambda: api.solve("tube", nu=1e-4, out="notes.txt"), "--out notes.txt: exists and is not a solution file"),
        (lambda: api.solve("tube", nu=1e-4, out=store), "is a run store file written by dcw, and a solution file"),
        (lambda: api.solve("tube", nu=1e-4, out="f.h5"), "is a fields file written by dcw, and a solution file"),
        (lambda: api.coarse_grain(store, out=store), "is the input"),
        (lambda: api.coarse_grain(store, out="link/run.h5"), "--out link/run.h5: is the input"),
        (lambda: api.coarse_grain(store, out="notes.txt"), "exists and is not a fields file written by dcw"),
        (lambda: api.coarse_grain(store, out="sol.h5"), "is a solution file written by dcw, and a fields file"),
        (lambda: api.coarse_grain(store, out="f.xdmf"), "--out f.xdmf: give the HDF5 file"),
    ]:
        with pytest.raises(ValueError, match=re.escape(words)):
            call()
        assert snapshot(tmp_path) == before, words
    api.solve("tube", nu=1e-4, out="sol.h5")  # its own kind: replaced
    assert snapshot(tmp_path)["sol.h5"] != before["sol.h5"]


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2"])
def test_coarse_grain_threads_checked_once_for_the_api_and_the_command_line(tmp_path, threads):
    import dcw as api
    from coarse.errors import CoarseInputError
    store = REFERENCE / "inclined_small.run.h5"
    with pytest.raises(CoarseInputError, match=re.escape(f"--threads = {threads!r}: must be an integer >= 1")):
        api.coarse_grain(store, threads=threads)
    if isinstance(threads, int) and not isinstance(threads, bool):
        refused(dcw(["cg", store, "--threads", threads], tmp_path), f"--threads = {threads}: must be an integer >= 1")


# ---------------------------------------------------------------------------------- the report
def test_report_refuses_a_symlinked_report_directory(tmp_path):
    run = tmp_path / "runs" / "x"
    run.mkdir(parents=True)
    (run / "campaign.json").write_text(json.dumps({"format": "dcw-campaign 1", "name": "x", "cases": []}))
    www = tmp_path / "www"
    www.mkdir()
    (www / "index.html").write_text("<p>my home page</p>\n")
    (run / "report").symlink_to(www)
    before = snapshot(tmp_path)
    refused(dcw(["report", run], tmp_path), f"{run}/report is a symbolic link (to {www})", "nothing was changed")
    assert snapshot(tmp_path) == before
    (run / "report").unlink()
    (run / "report").mkdir()
    (run / "report" / "index.html").symlink_to(www / "index.html")  # a page of ours linked elsewhere: the same
    refused(dcw(["report", run], tmp_path), f"{run}/report/index.html is a symbolic link")
    assert (www / "index.html").read_text() == "<p>my home page</p>\n"


# ---------------------------------------------------------------------------------- real runs (tiny)
liggghts = pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A finished two-case campaign (tube and inclined, small): its output directory."""
    from tests.hardening.test_campaign_faults import write_campaign
    path, out = write_campaign(tmp_path_factory.mktemp("pass2"), "pass2")
    proc = dcw(["campaign", path], path.parent, timeout=900)
    assert proc.returncode == 0, proc.stderr
    return out


def copy_of(campaign, tmp_path) -> Path:
    out = tmp_path / "pass2"
    shutil.copytree(campaign, out, symlinks=True)
    return out


@liggghts
@pytest.mark.liggghts
@pytest.mark.parametrize("damage", ["one number edited", "truncated", "emptied", "a byte flipped"])
def test_report_shows_no_number_of_a_damaged_record_and_says_which(campaign, tmp_path, damage):
    out = copy_of(campaign, tmp_path)
    record = next(out.glob("cases/tube-*/record.json"))
    label = json.loads((record.parent / "status.json").read_text())["label"]
    text = record.read_text()
    if damage == "one number edited":
        rec = json.loads(text)
        name = next(k for k, v in rec["kernel"].items() if isinstance(v, float))
        rec["kernel"][name] = 12345.678
        record.write_text(json.dumps(rec, indent=2, sort_keys=True))
    elif damage == "a byte flipped":  # no longer UTF-8: the report read it with a UnicodeDecodeError
        data = bytearray(record.read_bytes())
        data[len(data) // 2] = 0xFF
        record.write_bytes(bytes(data))
    else:
        record.write_text(text[: len(text) // 2] if damage == "truncated" else "")
    proc = dcw(["report", out], tmp_path)
    assert proc.returncode == 0, proc.stderr
    reason = "record.json does not match the checksum recorded when it was written (damaged)"
    assert "2 cases: 1 done, 0 failed, 1 not shown (damaged)" in proc.stdout
    assert f"  not shown: {label}: not shown: {reason}" in proc.stdout
    page = (out / "report" / "index.html").read_text()
    summary = json.loads((out / "report" / "summary.json").read_text())
    table = (out / "report" / "table.csv").read_text()
    assert "2 cases: 1 done, 0 failed, 1 not shown (damaged)." in page and reason in page
    assert [d["label"] for d in summary["damaged"]] == [label] and reason in summary["damaged"][0]["reason"]
    assert summary["done"] == 1 and summary["failed"] == 0
    (entry,) = summary["scenes"]["tube"]
    assert entry["state"] == "damaged" and "fits" not in entry and "kernel" not in entry
    assert label not in table and "tube" not in table
    assert "12345.678" not in page + table + json.dumps(summary)
    # the damaged record itself is left as it is for the campaign's rerun to replace
    assert record.read_bytes() != text.encode() or damage == "one number edited"


@liggghts
@pytest.mark.liggghts
def test_cg_refuses_a_store_that_does_not_match_its_recorded_checksum(campaign, tmp_path):
    out = copy_of(campaign, tmp_path)
    store = next(out.glob("dem/inclined-*/run.h5"))
    rel = os.path.relpath(store, tmp_path)
    args = ["cg", rel, "--fields", "density,velocity"]
    assert dcw(args, tmp_path).returncode == 0  # whole: read
    import h5py
    with h5py.File(store, "r") as h5:  # where the velocities are in the file (contiguous or the first chunk)
        dset = h5["frames/velocity"]
        offset = dset.id.get_offset()
        offset = dset.id.get_chunk_info(0).byte_offset if offset is None else offset
    data = bytearray(store.read_bytes())
    data[offset + 8: offset + 16] = bytes(b ^ 0xFF for b in data[offset + 8: offset + 16])  # flipped bytes, same size
    store.write_bytes(bytes(data))
    before = snapshot(tmp_path)
    refused(dcw([*args, "--out", "f.h5"], tmp_path),
            f"INPUT {store.resolve()}: run.h5 does not match the checksum recorded when it was written (damaged)",
            "nothing was computed")
    assert snapshot(tmp_path) == before
    import dcw as api
    with pytest.raises(ValueError, match="does not match the checksum recorded"):
        api.coarse_grain(store, fields=("density",))


@liggghts
@pytest.mark.liggghts
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_sigint_sigterm_sighup_all_record_the_interrupted_run(tmp_path, sig):
    from tests.hardening.procs import liggghts_under
    d = tmp_path / "D"
    # the child starts with the signals' default dispositions, whatever this process inherited (a test
    # run started in the background or under nohup ignores SIGINT or SIGHUP, and dcw keeps an ignored
    # signal ignored)
    def defaults():
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_DFL)
    proc = subprocess.Popen([sys.executable, "-m", "dem_cases.cli", "dem", "inclined", "--size", "small", "--out", d,
                             "--no-progress"], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            stderr=subprocess.PIPE, text=True, preexec_fn=defaults)
    deadline = time.time() + 120
    while not (d / "work" / "liggghts.pid").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)  # LIGGGHTS runs
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, err
    name = "" if sig == signal.SIGINT else f" by {signal.Signals(sig).name}"
    assert err.strip().splitlines() == [f"error: interrupted{name}"]
    status = json.loads((d / "status.json").read_text())
    assert status["state"] == "failed" and status["error"] == "interrupted"
    assert (d / "FAILED").read_text() == "interrupted\n"
    assert not list(d.rglob("*.partial")) and liggghts_under(d) == []


@liggghts
@pytest.mark.liggghts
@pytest.mark.parametrize("damage, why", [("truncated", "truncated or not JSON"), ("emptied", "empty")])
def test_a_damaged_campaign_json_is_said_by_the_report_and_rewritten_by_the_campaign(campaign, tmp_path, damage, why):
    from tests.hardening.test_campaign_faults import write_campaign
    out = copy_of(campaign, tmp_path)
    path, _ = write_campaign(tmp_path, "pass2")  # the same campaign, its output the copy
    index = out / "campaign.json"
    text = index.read_text()
    index.write_text(text[: len(text) // 2] if damage == "truncated" else "")
    refused(dcw(["report", out], tmp_path), f"RUNDIR {out}: its campaign.json is damaged ({why}); run the campaign "
                                            f"file again (dcw campaign FILE)")
    proc = dcw(["campaign", path], tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert "2 cases, 2 reused, 0 to run" in proc.stdout + proc.stderr  # the cases themselves were whole
    assert json.loads(index.read_text())["cases"] == json.loads(text)["cases"]
