"""`make bench`: runs every benchmark module in benchmarks/ and writes benchmarks/results.json.

A benchmark module defines ``run() -> list[dict]`` (see ``benchmarks.timing.record`` for the schema).
Run from the repository root: ``python -m benchmarks.run [NAME ...]``.
"""
from __future__ import annotations

import importlib
import json
import pkgutil
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SKIP = {"run", "timing"}


def main(names: list[str]) -> int:
    sys.path.insert(0, str(HERE.parent))
    modules = [m.name for m in pkgutil.iter_modules([str(HERE)]) if m.name not in SKIP and not m.name.startswith("_")]
    if names:
        modules = [m for m in modules if m in names]
    results = []
    for name in sorted(modules):
        t0 = time.perf_counter()
        print(f"[bench] {name} ...", flush=True)
        rows = importlib.import_module(f"benchmarks.{name}").run()
        results += rows
        for r in rows:
            ratio = f"{r['ratio']:.3g}x" if r.get("ratio") else "-"
            base = f"{r['baseline_value']:.4g}" if r.get("baseline_value") is not None else "-"
            print(f"  {r['name']:40s} {r['value']:12.4g} {r['unit']:14s} baseline {base:>10s} "
                  f"({r.get('baseline_name') or '-'})  ratio {ratio}", flush=True)
        print(f"  ({time.perf_counter() - t0:.1f} s)")
    out = HERE / "results.json"
    tmp = out.with_suffix(".json.partial")
    tmp.write_text(json.dumps(results, indent=2))
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
