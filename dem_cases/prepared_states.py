"""Prepared states shared between DEM cases: the LIGGGHTS restart file written at the end of a
scene's preparation, keyed by everything the preparation reads.

Every case runs as two LIGGGHTS processes: the preparation (``in.prepare``: the data file, the
compression / pouring / settling runs, ``write_restart prepared.restart``) and the production
(``in.liggghts``: ``read_restart prepared.restart``, the driving, the dumps). Cases whose
preparations are the same differ only in what happens after it (polarization, modes, amplitude,
driving, inclination, wall type of the tube's production) and share one preparation: the first
runs it and publishes its restart file under a root directory, the others copy it.

The key is the SHA-256 of

* the preparation input with comments and blank lines dropped (the header comments name
  production settings, which must not split the key);
* every file that input reads (``read_data``, a mesh's ``file``), byte for byte;
* the number of MPI ranks: a preparation on 2 ranks is another realisation at round-off level, and
  a case must give the same numbers whether it prepared or reused;
* the LIGGGHTS executable's path, size and modification time (an upgraded LIGGGHTS may write
  restart files differently).

Damping is in the key like every other contact parameter: the preparation relaxes the packing
through the dashpots, so two dampings give two packings.

Checked by ``tests/dem_cases/test_prepared_states.py``: the two-process run is bit for bit the run
of one process doing both stages (atom dumps of every scene, 1 rank); a case that reuses a state
writes the same store as the case that prepared it; an interrupted or damaged preparation is not
used.

Layout under the root (a campaign's ``<output>/prepared``; ``dcw dem --prepared DIR``)::

    ROOT/.dcw-prepared                {"format": "dcw-prepared-states 1"}: the root is ours
    ROOT/<scene>-<key16>/prepared.restart
    ROOT/<scene>-<key16>/state.json   {"format": "dcw-prepared 1", "key", "scene", "restart_sha256",
                                       "preparation_final_ke_J", "wall_time_s", "loop_time_s",
                                       "steps", "liggghts_version", "created_utc"}
    ROOT/<scene>-<key16>/.dcw.lock    held while the preparation runs: a second case waits for it

An entry is published only after its preparation ran to the end (LIGGGHTS exited 0 after every
step and wrote the restart file): the restart file is copied in atomically, then ``state.json`` is
written last, atomically. An entry whose restart file no longer matches its recorded checksum is
damaged: it is prepared again and replaced, never used.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import time
from pathlib import Path

from dem_cases.atomic import atomic_path, remove_stale_partials, sha256_file, waiting_lock, write_text_atomic
from dem_cases.errors import DemInputError

STATE_FORMAT = "dcw-prepared 1"
ROOT_FORMAT = "dcw-prepared-states 1"
#: The root's marker file: a directory holding it is one of ours.
MARKER = ".dcw-prepared"
RESTART = "prepared.restart"
STATE = "state.json"
_READS = re.compile(r"^\s*(?:read_data\s+(\S+)|.*\bfile\s+(\S+))", re.M)


def significant_lines(text: str) -> str:
    """The input without comments and blank lines (LIGGGHTS ignores both)."""
    lines = (ln.split("#", 1)[0].rstrip() for ln in text.splitlines())
    return "\n".join(ln for ln in lines if ln.strip())


def files_read(text: str) -> list[str]:
    """Names of the files an input reads (``read_data F``, ``... file F``), in order."""
    body = significant_lines(text)
    return [a or b for a, b in _READS.findall(body)]


def preparation_key(text: str, workdir: Path, n_procs: int, liggghts: str | None) -> str:
    """SHA-256 (hex) of what the preparation input ``text`` run in ``workdir`` depends on."""
    h = hashlib.sha256()
    h.update(significant_lines(text).encode())
    for name in files_read(text):
        h.update(b"\0file\0" + name.encode() + b"\0")
        with open(Path(workdir) / name, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    h.update(f"\0ranks {int(n_procs)}\0".encode())
    if liggghts:
        st = os.stat(liggghts)
        h.update(f"\0liggghts {os.path.realpath(liggghts)} {st.st_size} {st.st_mtime_ns}\0".encode())
    return h.hexdigest()


class PreparedStates:
    """The shared prepared states under ``root`` (created on first use)."""

    def __init__(self, root: str | os.PathLike, key: str = "--prepared"):
        self.root = Path(root)
        self.key = key

    def ensure_root(self) -> None:
        """Create the root (with its marker file), or accept an existing root of ours or an empty
        directory; refuse a file or a directory of anything else (nothing of the user's is written into)."""
        root = self.root
        if root.exists() and not root.is_dir():
            raise DemInputError(f"{self.key} {root}: exists and is not a directory")
        if root.is_dir() and not (root / MARKER).is_file() and any(root.iterdir()):
            raise DemInputError(f"{self.key} {root}: an existing directory that holds no prepared states of dcw "
                                f"(no {MARKER}); nothing was changed — choose a new or empty directory")
        try:
            root.mkdir(parents=True, exist_ok=True)
            # created in place, not through a temporary: a second process checking the root meanwhile
            # must see it empty or marked, never holding a temporary of ours and no marker
            with contextlib.suppress(FileExistsError):
                fd = os.open(root / MARKER, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
                with os.fdopen(fd, "w") as f:
                    f.write(json.dumps({"format": ROOT_FORMAT}) + "\n")
        except OSError as exc:
            raise DemInputError(f"{self.key} {root}: cannot be created or written "
                                f"({exc.strerror or type(exc).__name__})") from None

    def directory(self, scene: str, key: str) -> Path:
        return self.root / f"{scene}-{key[:16]}"

    @contextlib.contextmanager
    def hold(self, scene: str, key: str, on_wait=None):
        """Hold the entry's lock while the block looks it up and, if needed, prepares and publishes."""
        with waiting_lock(self.directory(scene, key), on_wait) as entry:
            remove_stale_partials(entry)  # a killed publisher's temporary
            yield entry

    def lookup(self, scene: str, key: str) -> tuple[dict | None, str]:
        """(state, "") for a whole entry; (None, why not) otherwise ("none yet", or why it is damaged)."""
        d = self.directory(scene, key)
        try:
            state = json.loads((d / STATE).read_text())
        except FileNotFoundError:
            return None, "none yet"
        except (OSError, ValueError) as exc:
            return None, f"{d / STATE} unreadable ({type(exc).__name__}): prepared again"
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT or state.get("key") != key:
            return None, f"{d / STATE} is not the record of this preparation: prepared again"
        restart = d / RESTART
        if not restart.is_file():
            return None, f"{restart} is missing: prepared again"
        if sha256_file(restart) != state.get("restart_sha256"):
            return None, f"{restart} does not match its recorded checksum (damaged): prepared again"
        return state, ""

    def publish(self, scene: str, key: str, restart: Path, info: dict) -> dict:
        """Copy a finished preparation's ``restart`` in and record it (state.json last); return the state."""
        d = self.directory(scene, key)
        d.mkdir(parents=True, exist_ok=True)
        with atomic_path(d / RESTART) as tmp:
            shutil.copyfile(restart, tmp)
        state = dict(format=STATE_FORMAT, key=key, scene=scene, restart_sha256=sha256_file(d / RESTART),
                     created_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **info)
        write_text_atomic(d / STATE, json.dumps(state, indent=1, default=float) + "\n")
        return state

    def copy_to(self, scene: str, key: str, target: Path) -> None:
        """Copy the entry's restart file to ``target`` (a copy, not a link: LIGGGHTS truncates the
        file it writes, and a linked target would carry that into the shared entry)."""
        with atomic_path(target) as tmp:
            shutil.copyfile(self.directory(scene, key) / RESTART, tmp)
