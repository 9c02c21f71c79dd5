"""Process-tree helpers for the hardening tests: orphaned LIGGGHTS, peak RSS of a process tree."""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path


def _stat(pid: int):
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    rest = text[text.rindex(")") + 2:].split()
    return int(rest[1])  # ppid


def _rss_kb(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def pids():
    return [int(p) for p in os.listdir("/proc") if p.isdigit()]


def tree(root: int) -> set[int]:
    """``root`` and all its descendants (LIGGGHTS runs in its own session: follow parents, not sids)."""
    children: dict[int, list[int]] = {}
    for pid in pids():
        ppid = _stat(pid)
        if ppid is not None:
            children.setdefault(ppid, []).append(pid)
    out, todo = set(), [root]
    while todo:
        p = todo.pop()
        if p not in out:
            out.add(p)
            todo.extend(children.get(p, ()))
    return out


def liggghts_under(directory: Path) -> list[int]:
    """PIDs of LIGGGHTS processes whose working directory is inside ``directory``."""
    directory = str(Path(directory).resolve())
    found = []
    for pid in pids():
        try:
            comm = Path(f"/proc/{pid}/comm").read_text().strip()
            if "liggghts" not in comm and "lmp" not in comm:
                continue
            cwd = os.readlink(f"/proc/{pid}/cwd")
        except OSError:
            continue
        if cwd.startswith(directory):
            found.append(pid)
    return found


def wait_no_liggghts(directory: Path, timeout: float = 10.0) -> list[int]:
    """Wait until no LIGGGHTS runs under ``directory``; return those still running after ``timeout``."""
    deadline = time.time() + timeout
    while True:
        left = liggghts_under(directory)
        if not left or time.time() > deadline:
            return left
        time.sleep(0.1)


class PeakRSS:
    """Samples the summed RSS (kB) of a process tree every ``every`` s in a thread."""

    def __init__(self, root: int, every: float = 0.25):
        self.root, self.every, self.peak_kb, self.peak_single_kb = root, every, 0, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            rss = [_rss_kb(p) for p in tree(self.root)]
            self.peak_kb = max(self.peak_kb, sum(rss))
            self.peak_single_kb = max(self.peak_single_kb, max(rss, default=0))
            self._stop.wait(self.every)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def snapshot(directory: Path) -> dict:
    """Relative path -> sha256 of content (files), "dir" (directories), "-> target" (links): the
    state of a directory tree, to assert that a refused command changed nothing."""
    import hashlib

    directory = Path(directory)
    out = {}
    for p in sorted(directory.rglob("*")):
        rel = p.relative_to(directory).as_posix()
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_dir():
            out[rel] = "dir"
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out
