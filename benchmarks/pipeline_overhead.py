"""pipeline_overhead: total wall time of one campaign case over LIGGGHTS' own loop time, and where the rest goes.

Measured: a ``demo``-size case per scene in ``SCENES`` (default ``vibrating_bed``, the cheapest
demo: ~3 min of LIGGGHTS on one rank), run end to end by ``dem_cases.pipeline.run_case`` in a fresh Python
process (so the imports and the loading of numba's compiled cache are counted, as a user pays
them), one process, ``np=1``. Breakdown, seconds:

- ``python_start_and_imports``: interpreter start and the imports of the packages the case uses
  (``python_imports``: the imports alone; numba's compiled-cache loading falls in the first stage that calls a loop);
- ``scene_prepare``: input files, packing, the part of the ``dem`` stage outside LIGGGHTS and conversion;
- ``liggghts_startup``: LIGGGHTS' wall time outside its loops (start, reading data, restarts);
- ``liggghts_loop``: the sum of LIGGGHTS' "Loop time of" lines (the DEM itself: the denominator);
- ``conversion``: dumps to ``run.h5`` (+ the MDAnalysis cross-check of positions), the part on the
  case's path: with a core free beside LIGGGHTS' ranks the store is written while LIGGGHTS runs
  and only its last frames and the cross-check remain (the row's ``conversion_thread_cpu_s`` is
  the conversion's whole CPU time, ``conversion_beside_liggghts`` which way it went);
- ``cg``, ``kernel``, ``fit``, ``solve``, ``stress split``: the pipeline's own stages (``wall_time_s`` of the record);
- ``other``: the rest (record assembly).

A demo case is short, so its fixed costs are reported in seconds, not folded into the ratio's
meaning. ``paper`` size is *estimated*, not run (LIGGGHTS alone would take tens of minutes to hours
here): the loop from the demo's measured cost per atom-step times the paper case's atoms and steps
(``scene.prepare`` run for the paper parameters, LIGGGHTS not started); conversion, CG and the
kernel with the measured contacts (its table grows with the stored contacts) scaled by atoms x
frames; solve, fits and the fixed costs kept as measured. ``python -m benchmarks.pipeline_overhead
--refresh-estimates`` recomputes the estimates of results.json from its demo rows. Row ``value`` = total / loop
(target <= 1.10 at paper size); the demo row has no baseline, the paper row is labelled an estimate.

``DCW_BENCH_PIPELINE_SCENES=vibrating_bed,tube`` adds scenes (tube demo: ~2-3 min of LIGGGHTS).
Each case runs once (a repeat of a multi-minute run is not affordable here; the spread of
LIGGGHTS' loop time between identical runs on this shared machine is the noise to expect).
The case and its DEM store are written inside one temporary directory (``dem_root`` given to
``run_case``) and removed with it. Tiny mode (``run(tiny=True)``): the vibrated bed at ``small``
size (seconds of LIGGGHTS) and the paper estimate from it.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.timing import record

ROOT = Path(__file__).resolve().parent.parent
SCENES = tuple(s for s in os.environ.get("DCW_BENCH_PIPELINE_SCENES", "vibrating_bed").split(",") if s)
TARGET = 1.10
STAGES = ("cg", "kernel", "fit", "solve", "stress split")


def _child(scene: str, directory: str, size: str = "demo") -> None:
    """Runs in the fresh process: imports timed, then the case; prints one JSON line."""
    t_start = time.perf_counter()
    import importlib

    # what the case imports anyway, imported here so that the cost is counted apart
    for mod in ("numpy", "scipy.sparse", "h5py", "numba", "MDAnalysis", "coarse.fields", "continuum.kernel",
                "continuum.integrators", "dem_cases.runner", "dem_cases.store", "dem_cases.commands.cg",
                f"dem_cases.pipeline.{scene}", "reports.fits"):
        try:
            importlib.import_module(mod)
        except ImportError:
            pass
    from dem_cases.campaign import CaseSpec
    from dem_cases.pipeline import run_case

    t_imp = time.perf_counter() - t_start
    # the case and its DEM store both inside the directory given (the DEM root named explicitly)
    d = Path(directory)
    case_dir, dem_root = d / "case", d / "dem"
    case_dir.mkdir()
    t0 = time.perf_counter()
    rec = run_case(CaseSpec(scene, "paper", size, 1, np=1), case_dir, dem_root=dem_root)
    t_case = time.perf_counter() - t0
    status = json.loads(next(dem_root.glob("*/status.json")).read_text())
    print("JSON " + json.dumps({"imports_s": t_imp, "case_s": t_case, "wall_time_s": rec["wall_time_s"],
                                "status": {k: status.get(k) for k in ("wall_time_s", "loop_time_s", "convert_time_s",
                                                                      "convert_beside_liggghts", "convert_thread_cpu_s",
                                                                      "steps", "n_atoms", "n_frames", "n_contacts")}},
                               default=float))


def _paper_size(scene_name: str) -> dict:
    """Atoms, steps and frames of the paper-size case, from ``scene.prepare`` (LIGGGHTS not started)."""
    import re

    from dem_cases.campaign import CaseSpec
    from dem_cases.pipeline import scene_overrides
    from dem_cases.scenes import get_scene

    scene = get_scene(scene_name)
    spec = CaseSpec(scene_name, "paper", "paper", 1)
    params, material = scene.make_params(scene_overrides(spec), "paper")
    with tempfile.TemporaryDirectory() as tmp:
        prep = scene.prepare(params, material, Path(tmp))
        n_atoms = sum(1 for line in open(Path(tmp) / "particles.data") if re.match(r"^\d+ \d+ ", line))
    return {"n_atoms": n_atoms, "steps": int(prep.total_steps), "n_frames": int(params.n_frames) + 1}


def _case(scene: str, size: str = "demo") -> list[dict]:
    with tempfile.TemporaryDirectory(prefix=f"bench_pipeline_{scene}_") as tmp:
        t0 = time.perf_counter()
        r0 = os.times()
        proc = subprocess.run([sys.executable, "-m", "benchmarks.pipeline_overhead", "--child", scene, tmp, size],
                              cwd=ROOT, capture_output=True, text=True)
        total = time.perf_counter() - t0
        r1 = os.times()
    if proc.returncode != 0:
        raise RuntimeError(f"pipeline_overhead {scene}: child failed: {proc.stderr[-2000:]}")
    data = json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("JSON ")][-1][5:])
    cpu = (r1.children_user - r0.children_user) + (r1.children_system - r0.children_system)
    w, st = data["wall_time_s"], data["status"]
    loop = float(st["loop_time_s"])
    lig_wall = float(st["wall_time_s"])
    conv = float(st["convert_time_s"])
    br = {"python_start_and_imports": total - data["case_s"],
          "python_imports": data["imports_s"],
          "scene_prepare": w["dem"] - lig_wall - conv,
          "liggghts_startup": lig_wall - loop,
          "liggghts_loop": loop,
          "conversion": conv}
    for s in STAGES:
        if s in w:
            br[s] = w[s]
    br["other"] = total - sum(v for k, v in br.items() if k not in ("python_imports",))
    fixed = br["python_start_and_imports"] + br["scene_prepare"] + br["liggghts_startup"]
    demo = record(f"pipeline_overhead[{scene},{size}]", "total/loop", total / loop, None, None, False,
                  target=TARGET, size=size, measured=True, total_wall_s=total, total_cpu_s_incl_liggghts=cpu,
                  breakdown_s=br, fixed_costs_s=fixed, n_atoms=st["n_atoms"], steps=st["steps"],
                  conversion_beside_liggghts=st.get("convert_beside_liggghts"),
                  conversion_thread_cpu_s=st.get("convert_thread_cpu_s"),
                  n_frames=st["n_frames"], n_contacts_stored=st["n_contacts"], repeat=1,
                  load_average_1min=os.getloadavg()[0],
                  note="demo: fixed costs in seconds (fixed_costs_s = start-up + imports + scene preparation + "
                       "LIGGGHTS start-up); one run, not repeated (minutes per run)")
    return [demo, estimate_paper(scene, demo)]


#: stages whose cost follows the stored data (atoms x frames): the conversion of the dumps, the CG of
#: the frames, and the kernel with the measured contacts (``continuum.kernel.measured_coefficients``
#: visits every contact of the pooled table in a Python loop)
PER_FRAME_STAGES = ("conversion", "cg", "kernel")


def estimate_paper(scene: str, demo: dict) -> dict:
    """The paper-size row, estimated from a measured demo row (LIGGGHTS is not run)."""
    paper = _paper_size(scene)
    br = demo["breakdown_s"]
    atom_steps = paper["n_atoms"] * paper["steps"] / (demo["n_atoms"] * demo["steps"])
    atom_frames = paper["n_atoms"] * paper["n_frames"] / (demo["n_atoms"] * demo["n_frames"])
    est = dict(br)
    est["liggghts_loop"] = br["liggghts_loop"] * atom_steps
    for k in PER_FRAME_STAGES:
        if k in est:
            est[k] = br[k] * atom_frames
    est["other"] = br["other"]
    est_total = sum(v for k, v in est.items() if k != "python_imports")
    ratio = est_total / est["liggghts_loop"]
    rest = {k: v for k, v in est.items() if k not in ("liggghts_loop", "python_imports")}
    return record(f"pipeline_overhead[{scene},paper] ESTIMATE", "total/loop", ratio,
                  None, None, False, target=TARGET, meets_target=ratio <= TARGET,
                  size="paper", measured=False, estimate=True, breakdown_s_estimated=est, total_wall_s_estimated=est_total,
                  overhead_share_of_loop={k: v / est["liggghts_loop"] for k, v in rest.items()},
                  paper_n_atoms=paper["n_atoms"], paper_steps=paper["steps"], paper_n_frames=paper["n_frames"],
                  scale_loop_atom_steps=atom_steps, scale_per_frame_stages_atom_frames=atom_frames,
                  from_demo=demo["name"],
                  note="ESTIMATE, not a run: loop = demo cost per atom-step x paper atoms x steps (DEM cost "
                       "linear in atoms at fixed density); conversion, CG and the measured-contacts kernel x atoms x "
                       "frames; solve, fits and fixed costs as measured on the demo (the continuum grid does not "
                       "change with size)")


def refresh_estimates(path: Path = ROOT / "benchmarks" / "results.json") -> None:
    """Recompute the paper-size estimates of results.json from its measured demo rows (no run)."""
    rows = json.loads(path.read_text())
    demos = {r["name"].split("[")[1].split(",")[0]: r for r in rows if r["name"].startswith("pipeline_overhead[")
             and r.get("size") == "demo"}
    out = []
    for r in rows:
        if r["name"].startswith("pipeline_overhead[") and r.get("estimate"):
            scene = r["name"].split("[")[1].split(",")[0]
            new = estimate_paper(scene, demos[scene])
            new.update({k: r[k] for k in ("module", "load_average_1min", "conforms", "conformance") if k in r})
            r = new
        out.append(r)
    tmp = path.with_suffix(".json.partial")
    tmp.write_text(json.dumps(out, indent=2, default=float))
    tmp.replace(path)


def run(tiny: bool = False) -> list[dict]:
    """Tiny mode: the vibrated bed at ``small`` size (seconds of LIGGGHTS) and its paper estimate."""
    out = []
    for scene in ("vibrating_bed",) if tiny else SCENES:
        out += _case(scene, "small" if tiny else "demo")
    return out


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        _child(sys.argv[2], sys.argv[3], sys.argv[4])
    elif sys.argv[1:] == ["--refresh-estimates"]:
        refresh_estimates()
    else:
        for r in run():
            print(json.dumps(r, indent=1, default=float))
