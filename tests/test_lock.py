"""The locked set-up: requirements/lock.txt pins every package `make setup` installs, with hashes; the
environment the tests run in is exactly that set; pyproject.toml's lower bounds are what is tested."""
import importlib.metadata as md
import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements" / "lock.txt"


def locked() -> dict[str, tuple[str, int]]:
    """name -> (version, number of sha256 hashes) from the lock."""
    out, name = {}, None
    for line in LOCK.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+)==(\S+)", line)
        if m:
            name = canonicalize_name(m.group(1))
            out[name] = (m.group(2), 0)
        elif name and "--hash=sha256:" in line:
            version, n = out[name]
            out[name] = (version, n + 1)
    return out


def declared() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        reqs += extra
    return [Requirement(r) for r in reqs]


def test_every_locked_package_has_hashes():
    lock = locked()
    assert len(lock) > 50
    assert [n for n, (_, hashes) in lock.items() if hashes == 0] == []


def test_every_declared_dependency_is_locked_within_its_bounds():
    lock = locked()
    for req in declared():
        name = canonicalize_name(req.name)
        assert name in lock, f"{req} is declared in pyproject.toml but not in requirements/lock.txt: run make lock"
        assert req.specifier.contains(lock[name][0]), f"{req} excludes the locked {lock[name][0]}"


def test_lower_bounds_are_the_locked_minor_releases():
    """A bound below the tested minor release would claim support nobody has run."""
    lock = locked()
    for req in declared():
        lower = [s.version for s in req.specifier if s.operator == ">="]
        assert lower, f"{req} has no lower bound"
        bound, pinned = Version(lower[0]), Version(lock[canonicalize_name(req.name)][0])
        assert bound.release[:2] == pinned.release[:2], (
            f"pyproject.toml's {req} is not what is tested: raise its lower bound to {pinned.major}.{pinned.minor}")


def test_the_environment_is_exactly_the_lock():
    """`make setup` installs the lock and nothing else; a hand-installed version shows here."""
    lock = locked()
    installed = {canonicalize_name(d.metadata["Name"]): d.version for d in md.distributions()}
    installed.pop("dcw", None)
    assert {n: v for n, v in installed.items() if lock.get(n, (None,))[0] != v} == {}
    assert sorted(set(lock) - set(installed)) == []


def test_the_recorded_packages_are_importlibs_metadata():
    """What every run and fields file records as its packages equals importlib's parsed metadata
    (Name, Version) of every installed distribution."""
    from reports.environment import _canonical, python_packages

    want = {_canonical(d.metadata["Name"]): d.version for d in md.distributions() if d.metadata["Name"]}
    assert len(want) > 20
    assert python_packages() == dict(sorted(want.items()))
