"""`dcw cg` against MercuryCG, whole runs side by side (not a `make bench` module: MercuryCG is built
from MercuryDPM's source by hand, docs/performance.md says how).

    python -m benchmarks._cg_case /tmp/sbs 5                       # the case, 5 frames
    python -m benchmarks._side_by_side --mercurycg /path/to/MercuryCG --case /tmp/sbs --reps 4

Eight tasks: time-averaged or per frame, particles only or with the contact stress, each by
MercuryCG (Lucy in XYZ, its StandardFields; ``-timeaverage`` for the average) and by `dcw cg` with
``lucy_radial --sampling node`` (MercuryCG's kernel at MercuryCG's points) and with the default
``lucy --sampling cell``. The runs of a repetition go one after the other in a fixed interleaved
order, so that every tool sees the same background load; each is timed as a whole process
(start-up, reading, computing, writing): wall seconds and the child's user + system CPU seconds
from ``wait4``. The table gives medians over the repetitions, per frame, and the load average.

`dcw cg` runs with Python's bytecode cache on (``PYTHONDONTWRITEBYTECODE`` removed from its
environment), as an installed workbench runs; one untimed warm-up run of each command first
writes the bytecode and numba caches and brings the files into the page cache.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dem_cases.atomic import write_text_atomic
from dem_cases.dumps import DumpIndex

KINDS = ("particles", "contacts")
MODES = ("time", "none")
TOOLS = ("mercurycg", "dcw lucy_radial node", "dcw lucy cell")
CONTACT_COLUMNS = "pos,id,force,delta"
BEFORE = "dcw lucy cell, before"


def commands(mercurycg: str | None, case: Path, out: Path, before: Path | None = None, modes=MODES) -> dict:
    """(mode, kind, tool) -> (argv, cwd, output file) of every task; without ``mercurycg`` its tasks
    are left out; with ``before`` (a checkout of earlier code) that code's `dcw cg` with the default
    kernel is one more tool, run as ``python -m dem_cases.cli`` in that checkout so that its own
    sources are imported."""
    dcw = [str(Path(sys.executable).with_name("dcw")), "cg"]
    common = ["--timestep", "1e-3", "--geometry", "volume", "--bins", "64", "--width", "2", "--json"]
    got = {}
    for mode in modes:
        for kind in KINDS:
            stem = "case" if kind == "contacts" else "particles"
            tag = f"{mode}_{kind}"
            avg = ["-timeaverage"] if mode == "time" else []
            if mercurycg:
                got[(mode, kind, "mercurycg")] = ([mercurycg, str(case / stem), "-coordinates", "XYZ", "-function",
                                                   "Lucy", "-w", "2", "-n", "64", *avg, "-o",
                                                   str(out / f"{tag}.stat")], None, out / f"{tag}.stat")
            fields = "density,momentum,kinetic_stress" + (",contact_stress" if kind == "contacts" else "")
            extra = ["--contacts", str(case / "case_contacts.dump"), "--contact-columns", CONTACT_COLUMNS] \
                if kind == "contacts" else []
            variants = [("dcw lucy_radial node", "lucy_radial", "node", dcw, None),
                        ("dcw lucy cell", "lucy", "cell", dcw, None)]
            if before is not None:
                variants.append((BEFORE, "lucy", "cell", [sys.executable, "-m", "dem_cases.cli", "cg"], before))
            for tool, kernel, sampling, prog, cwd in variants:
                h5 = out / f"{tag}_{kernel}{'_before' if cwd else ''}.h5"
                got[(mode, kind, tool)] = ([*prog, str(case / "case.dump"), *extra, *common, "--kernel", kernel,
                                            "--sampling", sampling, "--fields", fields, "--average", mode,
                                            "--out", str(h5)], cwd, h5)
    return got


def timed(argv: list[str], env: dict, cwd=None) -> tuple[float, float]:
    """(wall s, user + system CPU s) of one run of argv; a failed run raises with its stderr's end."""
    # stderr into a file, not a pipe: a pipe nobody reads until the child exits blocks a child
    # that writes more than its buffer
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=cwd)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"{argv[0]} exited {proc.returncode}: {err.read().decode(errors='replace')[-800:]}")
    return wall, usage.ru_utime + usage.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mercurycg", help="the MercuryCG executable (without it, only dcw's runs)")
    ap.add_argument("--before", type=Path, help="a checkout of earlier code: its dcw cg (lucy, cell) as one "
                                                "more tool")
    ap.add_argument("--case", required=True, type=Path, help="directory written by python -m benchmarks._cg_case")
    ap.add_argument("--reps", type=int, default=4, help="repetitions (default 4)")
    ap.add_argument("--modes", default=",".join(MODES), help="averaging modes to run, of time,none (default both)")
    ap.add_argument("--out", type=Path, default=None, help="directory for the outputs and side_by_side.json "
                                                          "(default: CASE/out)")
    a = ap.parse_args(argv)
    case = a.case.resolve()
    out = (a.out or case / "out").resolve()
    if a.mercurycg and shutil.which(a.mercurycg) is None:
        ap.error(f"--mercurycg {a.mercurycg}: not an executable")
    if a.before and not (a.before / "dem_cases" / "cli.py").is_file():
        ap.error(f"--before {a.before}: not a checkout of the workbench (no dem_cases/cli.py)")
    frames = len(DumpIndex(case / "case.dump").steps)
    out.mkdir(parents=True, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["OPENBLAS_NUM_THREADS"] = "1"
    modes = tuple(m for m in a.modes.split(",") if m)
    if not modes or set(modes) - set(MODES):
        ap.error(f"--modes {a.modes}: allowed time, none")
    tasks = commands(a.mercurycg, case, out, a.before.resolve() if a.before else None, modes)
    for key, (cmd, cwd, _) in tasks.items():  # warm-up: caches written, files in the page cache
        timed(cmd, env, cwd)
    runs = {key: [] for key in tasks}
    loads = [os.getloadavg()[0]]
    for rep in range(a.reps):
        for key, (cmd, cwd, _) in tasks.items():
            runs[key].append(timed(cmd, env, cwd))
            print(f"rep {rep + 1}/{a.reps} {key}: {runs[key][-1][0]:.2f} s wall, {runs[key][-1][1]:.2f} s CPU",
                  flush=True)
        loads.append(os.getloadavg()[0])
    rows = []
    for (mode, kind, tool), rs in runs.items():
        rows.append(dict(mode=mode, kind=kind, tool=tool, frames=frames,
                         wall_s_per_frame=statistics.median(r[0] for r in rs) / frames,
                         cpu_s_per_frame=statistics.median(r[1] for r in rs) / frames,
                         runs=[list(r) for r in rs]))
    result = dict(frames=frames, reps=a.reps, load_average_1min=[min(loads), max(loads)],
                  cores=os.cpu_count(), rows=rows, commands={" ".join(k): c for k, (c, _, _) in tasks.items()})
    write_text_atomic(out / "side_by_side.json", json.dumps(result, indent=1))
    print(table(result))
    return 0


def table(result: dict) -> str:
    """The markdown table of a side_by_side.json: per task, wall / CPU s per frame of every tool
    and, beside each dcw tool, the wall time of the first tool (MercuryCG when it ran) over its own."""
    by = {(r["mode"], r["kind"], r["tool"]): r for r in result["rows"]}
    tools = [t for t in (*TOOLS, BEFORE) if any(k[2] == t for k in by)]
    ref = tools[0]
    head = f"| task | {ref} s/frame (wall / CPU) | " + " | ".join(f"{t} | {ref} / it (wall)" for t in tools[1:])
    lines = [head + " |", "|---|---|" + "---|---|" * (len(tools) - 1)]
    for mode in MODES:
        for kind in KINDS:
            if (mode, kind, ref) not in by:
                continue
            m = by[(mode, kind, ref)]
            cells = [f"{m['wall_s_per_frame']:.3g} / {m['cpu_s_per_frame']:.3g}"]
            for tool in tools[1:]:
                d = by[(mode, kind, tool)]
                cells += [f"{d['wall_s_per_frame']:.3g} / {d['cpu_s_per_frame']:.3g}",
                          f"**{m['wall_s_per_frame'] / d['wall_s_per_frame']:.2f}**"]
            name = f"{'time-averaged' if mode == 'time' else 'per frame'}, {kind if kind == 'particles' else 'with contacts'}"
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lo, hi = result["load_average_1min"]
    lines.append(f"\n{result['frames']} frames, medians of {result['reps']} interleaved runs, load average "
                 f"{lo:.1f}-{hi:.1f} on {result['cores']} cores")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
