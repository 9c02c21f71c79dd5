"""Before/after of the coarse-graining hot paths, side by side in one process (not run by `make bench`).

``python -m benchmarks._before_after REV [fields] [contacts]`` copies ``coarse/`` as it was at git
revision REV into a temporary package (imports rewritten), builds the benchmark case once, and
times REV's code and the working tree's call by call, interleaved, so that both see the same load
(median of 7 / 5 after a warm-up; CPU and wall). Prints JSON with the largest relative difference
of the fields (0 when the change keeps the sums bit for bit).
"""
from __future__ import annotations

import importlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _old_package(rev: str, where: Path) -> str:
    name = "coarse_" + re.sub(r"\W", "_", rev)
    pkg = where / name
    pkg.mkdir()
    files = subprocess.run(["git", "ls-tree", "--name-only", rev, "coarse/"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for f in files:
        if f.endswith(".py"):
            text = subprocess.run(["git", "show", f"{rev}:{f}"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
            text = re.sub(r"\bfrom coarse\.", f"from {name}.", text)
            text = re.sub(r"\bimport coarse\.", f"import {name}.", text)
            (pkg / Path(f).name).write_text(text)
    return name


def main(rev: str, what: list[str]) -> dict:
    from benchmarks._cg_case import CUTOFF_DIAMETERS, DIAMETER, GRID, make_case

    tmp = Path(tempfile.mkdtemp(prefix="before_after_"))
    name = _old_package(rev, tmp)
    sys.path.insert(0, str(tmp))
    pk = {"before": name, "after": "coarse"}
    mods = {k: {m: importlib.import_module(f"{p}.{m}") for m in ("fields", "grid", "kernels")} for k, p in pk.items()}
    case = make_case()
    L = case["length"]

    def grainer(M, fields):
        grid = M["grid"].Grid(M["grid"].Domain((0, 0, 0), (L, L, L), (True, True, True)), "volume", (0, 1, 2), (GRID,) * 3)
        return M["fields"].CoarseGrainer(grid, M["kernels"].Kernel("lucy", CUTOFF_DIAMETERS * DIAMETER), fields=fields)

    res = {"revision": rev, "load_average_1min_start": os.getloadavg()[0]}
    for item in what:
        fns, outs = {}, {}
        for k, M in mods.items():
            F = M["fields"]
            if item == "fields":
                fl = ("density", "momentum", "velocity", "kinetic_stress")
                cg = grainer(M, fl)
                P = F.Particles(case["position"], case["velocity"], case["mass"], case["radius"])
                fns[k] = lambda cg=cg, P=P: cg.compute(P)
                outs[k] = [fns[k]().fields[f] for f in fl]
                n = 7
            else:
                cg = grainer(M, ("contact_stress",))
                C = F.Contacts(case["position_i"], case["position_j"], case["force"])
                fns[k] = lambda cg=cg, C=C: cg._contact_stress(C, None)
                outs[k] = [fns[k]()[0]]
                n = 5
        diff = max(float(np.nanmax(np.abs(a - b)) / np.nanmax(np.abs(a))) for a, b in zip(outs["before"], outs["after"]))
        t = {k: ([], []) for k in fns}
        for _ in range(n):
            for k in ("before", "after"):
                c0, w0 = time.process_time(), time.perf_counter()
                fns[k]()
                t[k][0].append(time.process_time() - c0)
                t[k][1].append(time.perf_counter() - w0)
        r = {k: {"cpu_median_s": float(np.median(c)), "wall_median_s": float(np.median(w)), "cpu_min_s": min(c),
                 "repeat": n} for k, (c, w) in t.items()}
        r["max_rel_diff"] = diff
        r["speedup_cpu"] = r["before"]["cpu_median_s"] / r["after"]["cpu_median_s"]
        res[item] = r
    res["load_average_1min_end"] = os.getloadavg()[0]
    return res


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args:
        print(__doc__)
        sys.exit(2)
    print(json.dumps(main(args[0], args[1:] or ["fields", "contacts"]), indent=1))
