"""`make bench`: runs every benchmark module in benchmarks/ and writes benchmarks/results.json.

A benchmark module defines ``run() -> list[dict]`` (rows made by ``benchmarks.timing.record``).
Run from the repository root: ``python -m benchmarks.run [NAME ...]`` (NAME: a module, e.g.
``cg_fields_3d``; with names, the rows of the other modules already in results.json are kept).

Every row of results.json has ``name``, ``unit``, ``value``, ``baseline_name``, ``baseline_value``,
``ratio`` (how many times better ours is than the baseline, measured in the same run), ``machine``,
and the driver adds ``module``, ``load_average_1min`` at the start of the module and
``conforms``/``conformance`` (whether the row is a median of >= 5 timed runs after a warm-up with its
spread: a row without ``repeat`` >= 5 says why in ``conformance``). A module that fails gives one
row with ``error`` instead of stopping the others. The file is written under a temporary name and
renamed.
"""
from __future__ import annotations

import importlib
import json
import os
import pkgutil
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
SKIP = {"run", "timing"}
KEYS = ("name", "unit", "value", "baseline_name", "baseline_value", "ratio", "machine")


def modules() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules([str(HERE)]) if m.name not in SKIP and not m.name.startswith("_"))


def conformance(row: dict) -> tuple[bool, str]:
    """Item 1: a median of >= 5 after a warm-up, with the spread reported."""
    from benchmarks.timing import MIN_REPEAT

    missing = [k for k in KEYS if k not in row]
    if missing:
        return False, f"missing keys {missing}"
    if row.get("estimate"):
        return False, "an estimate from measured costs, not a timed run (see its note)"
    rep = row.get("repeat")
    if rep is None:
        return False, "repeat not recorded in the row (its module's own protocol; see its docstring)"
    if rep < MIN_REPEAT:
        return False, f"repeat = {rep} < {MIN_REPEAT} (one run costs minutes; see the module docstring)"
    if not any(k in row for k in ("spread_s", "ours_spread_s")):
        return False, "no spread recorded"
    return True, f"median of {rep} after warm-up, spread recorded"


def _fmt(v, spec=".4g"):
    return "-" if v is None else format(v, spec)


def _print_row(r: dict) -> None:
    if "error" in r:
        print(f"  {r['name']:48s} ERROR {r['error']}", flush=True)
        return
    spread = r.get("spread_s", r.get("ours_spread_s"))
    cpu = r.get("cpu_median_s")
    extra = (f" spread {spread:.2g} s" if spread is not None else "") + (f" cpu {cpu:.3g} s" if cpu is not None else "")
    ratio = f"{r['ratio']:.3g}x" if r.get("ratio") else "-"
    print(f"  {r['name'][:48]:48s} {_fmt(r['value']):>10s} {r['unit']:16s} baseline {_fmt(r.get('baseline_value')):>10s} "
          f"({r.get('baseline_name') or '-'})  ratio {ratio}{extra}{'' if r['conforms'] else '  [' + r['conformance'] + ']'}",
          flush=True)


def main(names: list[str]) -> int:
    sys.path.insert(0, str(HERE.parent))
    from benchmarks.timing import machine

    todo = modules()
    unknown = [n for n in names if n not in todo]
    if unknown:
        print(f"error: unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(todo)}", file=sys.stderr)
        return 2
    if names:
        todo = [m for m in todo if m in names]
    out = HERE / "results.json"
    kept = []
    if names and out.exists():
        try:
            kept = [r for r in json.loads(out.read_text())
                    if (r.get("module") or r["name"].split("[")[0].split(" ")[0]) not in todo]
        except (ValueError, OSError):
            kept = []
    print(f"machine: {machine()}; load average {os.getloadavg()[0]:.2f}", flush=True)
    results = []
    for name in todo:
        t0 = time.perf_counter()
        load = os.getloadavg()[0]
        print(f"[bench] {name} ...", flush=True)
        try:
            rows = importlib.import_module(f"benchmarks.{name}").run()
        except Exception as exc:  # one failing benchmark must not lose the others
            traceback.print_exc()
            rows = [{"name": name, "unit": None, "value": None, "baseline_name": None, "baseline_value": None,
                     "ratio": None, "machine": machine(), "error": f"{type(exc).__name__}: {exc}"}]
        for r in rows:
            r.setdefault("module", name)
            r.setdefault("load_average_1min", load)
            r["conforms"], r["conformance"] = conformance(r) if "error" not in r else (False, "failed")
            _print_row(r)
        results += rows
        print(f"  ({time.perf_counter() - t0:.1f} s)", flush=True)
    tmp = out.with_suffix(".json.partial")
    tmp.write_text(json.dumps(kept + results, indent=2, default=float))
    tmp.replace(out)
    print(f"wrote {out} ({len(kept + results)} rows)")
    return 1 if any("error" in r for r in results) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
