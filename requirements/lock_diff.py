"""The version changes between two pip-compile lock files: ``python3 lock_diff.py OLD NEW``.

Prints one line per package that was added, removed or changed, and "no changes" otherwise. Standard
library only: it runs before any environment exists."""
import re
import sys

PIN = re.compile(r"^([A-Za-z0-9_.\-]+)==([^\s\\;]+)")


def pins(path: str) -> dict[str, str]:
    with open(path, encoding="utf-8") as f:
        return {m.group(1).lower(): m.group(2) for m in map(PIN.match, f) if m}


def changes(old: dict[str, str], new: dict[str, str]) -> list[str]:
    rows = []
    for name in sorted(old.keys() | new.keys()):
        a, b = old.get(name), new.get(name)
        if a != b:
            rows.append(f"  {name}: {a or '(absent)'} -> {b or '(removed)'}")
    return rows


if __name__ == "__main__":
    rows = changes(pins(sys.argv[1]), pins(sys.argv[2]))
    print("\n".join(rows) if rows else "  no changes")
