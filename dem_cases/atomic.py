"""Atomic file writes: the one place where stores, field files, solutions and pages are committed.

A file is written under a temporary name in its target directory and renamed over the target only
when the writer finished without an exception, so a crash, a kill or a full disk never leaves a
half-written file in place of a good one (``os.replace`` is atomic on POSIX within a filesystem).
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from dem_cases.errors import DemInputError


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str | None = None):
    """Yield a temporary path next to ``target``; rename it onto ``target`` if the block succeeds.

    The temporary file is removed if the block raises (including KeyboardInterrupt).
    """
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise DemInputError(f"output {target} is a directory; give a file path")
    if parent.exists() and not parent.is_dir():
        raise DemInputError(f"output {target}: {parent} is a file, not a directory")
    if not parent.exists():
        raise DemInputError(f"output directory {parent} does not exist; create it or choose another path")
    if not os.access(parent, os.W_OK):
        raise DemInputError(f"output directory {parent} is not writable")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or ".partial", dir=parent)
    os.close(fd)
    tmp = Path(tmp)
    # mkstemp makes the file private (0600); the result should carry the usual permissions.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text_atomic(target: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``target`` atomically; return the target path."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    return Path(target)
