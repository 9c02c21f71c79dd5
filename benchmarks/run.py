"""`make bench`: runs every benchmark module in benchmarks/ and writes benchmarks/results.json.

A benchmark module defines ``run(tiny=False, out_dir=...) -> list[dict]`` (rows made by
``benchmarks.timing.record``; ``out_dir``: where it writes a figure). Run from the repository root:
``python -m benchmarks.run [NAME ...]`` (NAME: a module, e.g. ``cg_fields_3d``; with names, the rows
of the other modules already in results.json are kept).

``python -m benchmarks.run --tiny --out DIR [NAME ...]`` runs every module at its smallest size in
seconds (one timed call, no warm-up: the numbers mean nothing, the rows, keys and figures are the
real ones) and writes DIR/results.json and the figures into DIR, never into benchmarks/; the test
suite runs it so that a benchmark that no longer runs is found at once.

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
import inspect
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
        why = row.get("repeat_note", "one run costs minutes; see the module docstring")
        return False, f"repeat = {rep} < {MIN_REPEAT} ({why})"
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


def _run_module(name: str, tiny: bool, out_dir: Path) -> list[dict]:
    run = importlib.import_module(f"benchmarks.{name}").run
    params = inspect.signature(run).parameters
    if "tiny" not in params:
        if tiny:
            raise NotImplementedError(f"benchmarks/{name}.py has no tiny mode: run(tiny=False, ...) is missing")
        return run()
    kwargs = {"tiny": tiny}
    if "out_dir" in params:
        kwargs["out_dir"] = out_dir
    return run(**kwargs)


def _parse(argv: list[str]):
    """(names, tiny, output directory) from the command line, or an error message."""
    names, tiny, out_dir, k = [], False, None, 0
    while k < len(argv):
        a = argv[k]
        if a == "--tiny":
            tiny = True
        elif a == "--out":
            if k + 1 >= len(argv):
                return None, "--out needs a directory"
            k += 1
            out_dir = Path(argv[k])
        else:
            names.append(a)
        k += 1
    if tiny and out_dir is None:
        return None, "--tiny needs --out DIR (a tiny run never writes benchmarks/results.json)"
    if out_dir is not None and not out_dir.is_dir():
        return None, f"--out {out_dir}: not a directory; create it first"
    return (names, tiny, out_dir or HERE), None


def main(argv: list[str]) -> int:
    sys.path.insert(0, str(HERE.parent))
    from benchmarks.timing import machine

    parsed, problem = _parse(argv)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    names, tiny, out_dir = parsed
    todo = modules()
    unknown = [n for n in names if n not in todo]
    if unknown:
        print(f"error: unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(todo)}", file=sys.stderr)
        return 2
    if names:
        todo = [m for m in todo if m in names]
    out = out_dir / "results.json"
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
            rows = _run_module(name, tiny, out_dir)
        except Exception as exc:  # one failing benchmark must not lose the others
            traceback.print_exc()
            rows = [{"name": name, "unit": None, "value": None, "baseline_name": None, "baseline_value": None,
                     "ratio": None, "machine": machine(), "error": f"{type(exc).__name__}: {exc}"}]
        for r in rows:
            r.setdefault("module", name)
            r.setdefault("load_average_1min", load)
            r["tiny"] = tiny
            r["conforms"], r["conformance"] = ((False, "failed") if "error" in r else
                                               (False, "tiny mode: a smoke run, not a measurement") if tiny
                                               else conformance(r))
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
