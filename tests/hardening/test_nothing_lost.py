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

import pytest

from dem_cases.atomic import LOCK_FILE, directory_lock, waiting_lock
from dem_cases.errors import DemInputError
from tests.hardening.procs import snapshot
from tests.hardening.test_reliability_outputs import dcw, refused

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
