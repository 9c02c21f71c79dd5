"""The software a result was made with: Python packages, LIGGGHTS' Debian package, Open MPI, the lock.

Recorded in every run store and fields file (attribute ``environment``, JSON) and on the page's
provenance, so that a change of the set-up under the code shows next to the code revision.
``make setup`` installs ``requirements/lock.txt`` exactly; ``matches_lock`` says whether the
installed versions are that set (``False`` lists the differences in ``lock_differences``).
"""
from __future__ import annotations

import functools
import hashlib
import importlib.metadata as md
import platform
import re
import subprocess
from pathlib import Path

LOCK = Path(__file__).resolve().parent.parent / "requirements" / "lock.txt"


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


_HEADER_FIELD = re.compile(r"^(Name|Version):[ \t]*(.*?)[ \t]*$", re.M)


def _name_version(dist) -> tuple[str | None, str | None]:
    """A distribution's Name and Version from the header of its METADATA (PKG-INFO for an egg).
    ``dist.metadata`` parses the whole file as an e-mail message, long description and all: ~2 ms a
    package, 0.2-0.4 s of every command that records its environment."""
    text = dist.read_text("METADATA") or dist.read_text("PKG-INFO") or ""
    found = dict(m.groups() for m in _HEADER_FIELD.finditer(text.split("\n\n", 1)[0]))
    return found.get("Name"), found.get("Version")


def python_packages() -> dict[str, str]:
    """Every installed distribution (canonical name -> version), sorted by name."""
    found = {}
    for d in md.distributions():
        name, version = _name_version(d)
        if name:
            found[_canonical(name)] = version
    return dict(sorted(found.items()))


def _command_line(cmd: list[str], pattern: str) -> str:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return "not found"
    m = re.search(pattern, out, re.M)
    return m.group(1).strip() if m else "unknown"


@functools.lru_cache(maxsize=1)
def system_packages() -> dict[str, str]:
    """LIGGGHTS' Debian package version and Open MPI's, read once per process."""
    return {"liggghts_package": _command_line(["dpkg-query", "-W", "-f", "${Version}\n", "liggghts"], r"^(\S+)$"),
            "openmpi": _command_line(["mpirun", "--version"], r"\(Open MPI\)\s*(\S+)")}


def _locked() -> dict[str, str]:
    if not LOCK.is_file():
        return {}
    return {_canonical(m.group(1)): m.group(2)
            for m in re.finditer(r"^([A-Za-z0-9_.\-]+)==(\S+)", LOCK.read_text(), re.M)}


@functools.lru_cache(maxsize=1)
def code_revision() -> str:
    """The git commit of the project's source tree (short), or "unknown" outside a checkout."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=LOCK.parent.parent, capture_output=True,
                              text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


@functools.lru_cache(maxsize=1)
def environment() -> dict:
    """The set-up of this process (JSON-able): code revision, python, packages, liggghts_package,
    openmpi, lock."""
    packages = python_packages()
    locked = _locked()
    differ = {n: [packages.get(n), v] for n, v in locked.items() if packages.get(n) != v}
    differ.update({n: [v, None] for n, v in packages.items() if n not in locked and n != "dcw"})
    lock_sha = hashlib.sha256(LOCK.read_bytes()).hexdigest()[:16] if LOCK.is_file() else None
    return {"code_revision": code_revision(), "python": platform.python_version(), **system_packages(), "lock_sha256": lock_sha,
            "matches_lock": bool(locked) and not differ, "lock_differences": differ, "packages": packages}
