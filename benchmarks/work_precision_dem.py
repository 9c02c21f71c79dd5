"""Work-precision of the DEM: the shear wave's nu (ring-down, with its error) against LIGGGHTS' wall time
over a ladder of time steps (collision time / 10, 20, 50, 100), and the default step a ladder supports.

Each point is one real case (``dem_cases.pipeline.run_case`` on the ``shear_wave`` scene, transverse,
one MPI rank) in a temporary directory: nu_DEM from the verdict entry, the cost from the store's
LIGGGHTS loop time. The row per size names the cheapest step whose nu agrees with the finest
step's within their combined errors (two standard errors). A material's default step is collision
time / its ``[integration] steps_per_collision`` (50 unless its file says otherwise; the paper
family's 25 comes from this module's demo ladder, docs/performance.md). t_c/10 lies beyond the
guard (t_c/20) and is run forced, to show what the guard protects against. The figure is
``work_precision_dem.png``.

``make bench`` (``run``): size ``small`` (343 particles), every step, seeds 1 and 2 (a ring-down's
nu varies from one realisation to the next by more than its fit error: one seed per step cannot
tell the step's effect from that scatter). Tiny: ``small`` at steps / 10 and / 20, one seed, a short
ring-down.

The command (``main``): one material at one size over seeds, ``--jobs`` cases at a time, e.g. the
demo size for 3 seeds at t_c/25, 35, 50, 100 (~30 min on 2 cores). It writes the ladder as JSON with
the default it supports (``pick_default``: the largest step agreeing with the finest within 2
combined errors and inside the guard's margin). A case whose run fails its energy checks (e.g. a
preparation that did not come to rest) is a point without nu, with the reason.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from benchmarks.timing import record, shown_path
from dem_cases.campaign import CaseSpec
from dem_cases.errors import DemRunError
from dem_cases.pipeline import dem_directory, run_case, scene_overrides
from dem_cases.runner import run_dem
from dem_cases.scenes import get_scene
from dem_cases.timestep import timestep_limits
from reports.fits.common import student_t_one_sigma

HERE = Path(__file__).resolve().parent
FRACTIONS = (10, 20, 50, 100)  # time step = collision time / fraction
SIZES = ("small",)
SEEDS = (1, 2)
AGREE_SIGMA = 2.0
GUARD_FRACTION = 20  # the time-step guard refuses steps above t_c/20 unless forced


def _combined(points: list[dict]) -> dict:
    """One step's point over seeds: mean nu, the larger of the seeds' scatter (its standard error times
    Student's t for one standard error with n - 1 dof: 1.84 for two seeds, 1.32 for three) and the
    propagated error."""
    ok = [p for p in points if p["nu_m2_s"] is not None and p["nu_error_m2_s"]]
    out = dict(points[0], seeds=[p["seed"] for p in points], liggghts_s=sum(p["liggghts_s"] or 0.0 for p in points))
    if not ok:
        return dict(out, nu_m2_s=None, nu_error_m2_s=None)
    nu = [p["nu_m2_s"] for p in ok]
    prop = math.sqrt(sum(p["nu_error_m2_s"] ** 2 for p in ok)) / len(ok)
    scatter = (student_t_one_sigma(len(nu) - 1) * statistics.stdev(nu) / math.sqrt(len(nu))) if len(nu) > 1 else 0.0
    return dict(out, nu_m2_s=statistics.fmean(nu), nu_error_m2_s=max(prop, scatter), nu_per_seed=nu)


def _point(size: str, fraction: int, tiny: bool, seed: int = 1, material_name: str = "paper") -> dict:
    """One shear-wave case at time step t_c / fraction: nu, its error, LIGGGHTS' loop time (s), and
    the time-step guard's ratios at that step (step / limit: collision time / 20, stability)."""
    scene = get_scene("shear_wave")
    g = _guard_of(size, fraction, material_name)
    tc, guard = g["collision_time_s"], g["guard"]
    extra = {"timestep": g["timestep_s"]}
    if tiny:
        # a tiny packing that still comes to rest (the energy checks fail a run whose preparation does not)
        extra.update(duration=0.005, n_frames=2, n_particles=125, modes="1", compress_time=0.01, relax_time=0.05)
    spec = CaseSpec("shear_wave", material_name, size, seed, params=extra, np=1)
    with tempfile.TemporaryDirectory(prefix="dcw-wp-dem-") as d:
        t0 = time.perf_counter()
        if fraction < GUARD_FRACTION:  # beyond the guard on purpose: run it forced, the case then reuses it
            run_params, run_material = scene.make_params(scene_overrides(spec), size)
            run_dem(scene, run_params, run_material, dem_directory(spec, Path(d) / "dem", run_material), force=True,
                    progress=False)
        rec = run_case(spec, Path(d) / "case", dem_root=Path(d) / "dem")
        wall = time.perf_counter() - t0
        steps = _steps(rec)  # read while the store is still there
    (entry,) = [e for e in rec["verdict"] if e["quantity"] == "nu"]
    dem = entry["dem"]
    return {"size": size, "material": material_name, "fraction": fraction, "timestep_s": extra["timestep"],
            "collision_time_s": tc, "nu_m2_s": dem["value"] if dem["meaningful"] else None,
            "nu_error_m2_s": dem["error"], "liggghts_s": rec["wall_time_s"].get("liggghts_loop"), "case_wall_s": wall,
            "n_particles": entry["n_particles"], "reason": dem.get("reason", ""), "seed": seed, "guard": guard,
            "steps": steps}


def _guard_of(size: str, fraction: int, material_name: str) -> dict:
    """The rung's step t_c / fraction (s, 4 digits) and the guard's ratios there (step / limit)."""
    scene = get_scene("shear_wave")
    params, material = scene.make_params(scene_overrides(CaseSpec("shear_wave", material_name, size, 1, np=1)), size)
    lim = timestep_limits(material, scene.impact_speed(params, material), scene.max_overlap(params, material))
    dt = float(f"{lim['collision_time_s'] / fraction:.4g}")
    return {"timestep_s": dt, "collision_time_s": lim["collision_time_s"],
            "guard": {"collision_ratio": dt / lim["collision_limit_s"], "stability_ratio": dt / lim["stability_limit_s"],
                      "stability_channel": lim["stability_channel"]}}


def _steps(rec: dict) -> int | None:
    """LIGGGHTS steps of the case's DEM run (preparation + production), from its store's status."""
    store = (rec.get("dem_store") or {}).get("path")
    try:
        status = json.loads((Path(store).parent / "status.json").read_text())
    except (OSError, TypeError, ValueError):
        return None
    return int(status.get("steps", 0)) + int((status.get("preparation") or {}).get("steps", 0))


def cheapest_agreeing(points: list[dict]) -> dict | None:
    """The largest step the time-step guard allows (t_c/GUARD_FRACTION or finer) whose nu agrees
    with the finest step's within AGREE_SIGMA combined errors. Agreement is only as sharp as the
    errors: a coarse step whose seeds scatter widely "agrees" through its large error, so the row
    shows every point beside the pick."""
    ok = [p for p in _rated(points) if p["fraction"] >= GUARD_FRACTION]
    if not ok:
        return None
    finest = max(ok, key=lambda p: p["fraction"])
    for p in sorted(ok, key=lambda p: p["fraction"]):
        dev, sigma = _deviation(p, finest)
        if abs(dev) <= AGREE_SIGMA * sigma:
            return p
    return finest


def _rated(points: list[dict]) -> list[dict]:
    """The rungs with a nu and its error."""
    return [p for p in points if p["nu_m2_s"] is not None and p["nu_error_m2_s"]]


def _deviation(p: dict, finest: dict) -> tuple[float, float]:
    """nu of rung ``p`` minus the finest rung's (m^2/s), and their combined error."""
    return p["nu_m2_s"] - finest["nu_m2_s"], math.hypot(p["nu_error_m2_s"], finest["nu_error_m2_s"])


def _figure(points: list[dict], path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    for size in dict.fromkeys(p["size"] for p in points):
        mine = [p for p in points if p["size"] == size and p["nu_m2_s"] is not None and p["liggghts_s"]]
        if not mine:
            continue
        ax.errorbar([p["liggghts_s"] for p in mine], [p["nu_m2_s"] for p in mine],
                    yerr=[p["nu_error_m2_s"] or 0.0 for p in mine], fmt="o-", capsize=2,
                    label=f"{size} ({mine[0]['n_particles']} particles)")
        for p in mine:
            ax.annotate(f"t_c/{p['fraction']}", (p["liggghts_s"], p["nu_m2_s"]), fontsize=6,
                        textcoords="offset points", xytext=(3, 3))
    ax.set_xscale("log")
    ax.set_xlabel("LIGGGHTS wall time (s)")
    ax.set_ylabel("shear-wave ν of the DEM (m²/s)")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def run(tiny: bool = False, out_dir: Path = HERE) -> list[dict]:
    ladder = [("small", f) for f in (10, 20)] if tiny else [(s, f) for s in SIZES for f in FRACTIONS]
    seeds = (1,) if tiny else SEEDS
    points = [_combined([_point(size, f, tiny, seed) for seed in seeds]) for size, f in ladder]
    figure = Path(out_dir) / "work_precision_dem.png"
    _figure(points, figure)
    rows = []
    for size in dict.fromkeys(p["size"] for p in points):
        mine = [p for p in points if p["size"] == size]
        best = cheapest_agreeing(mine)
        finest = max(mine, key=lambda p: p["fraction"])
        rows.append(record(f"work_precision_dem[shear_wave,{size}]", "s",
                           best["liggghts_s"] if best else finest["liggghts_s"],
                           f"the finest step, t_c/{finest['fraction']}", finest["liggghts_s"], False,
                           cheapest_step=f"t_c/{best['fraction']}" if best else None, points=mine,
                           agree_sigma=AGREE_SIGMA, figure=shown_path(figure), repeat=1,
                           repeat_note="one real DEM case per point: minutes each"))
    return rows


#: A default step must stay this far inside the guard's collision-time/20 accuracy limit.
COLLISION_MARGIN = 0.8


def pick_default(points: list[dict]) -> dict:
    """The per-rung points (``_combined``) -> the largest step that agrees with the finest within
    AGREE_SIGMA combined errors and that the guard accepts with margin (collision ratio <=
    COLLISION_MARGIN, stability ratio <= 0.5, the default's own fraction of the stability limit),
    with the reason of every coarser rung that was passed over."""
    ok = _rated(points)
    finest = max(ok, key=lambda p: p["fraction"])
    passed_over = []
    for p in sorted(ok, key=lambda p: p["fraction"]):
        g = p["guard"]
        dev, sigma = _deviation(p, finest)
        # the step is rounded to 4 digits: a ratio at the margin may exceed it in the 4th
        why = ("beyond the guard's margin" if g["collision_ratio"] > COLLISION_MARGIN * 1.001
               or g["stability_ratio"] > 0.5 * 1.001
               else f"nu differs from the finest by {dev / sigma:.2g} combined errors" if abs(dev) > AGREE_SIGMA * sigma
               else "")
        if not why or p is finest:
            return {"fraction": p["fraction"], "timestep_s": p["timestep_s"], "deviation": dev / finest["nu_m2_s"],
                    "deviation_sigma": dev / sigma if p is not finest else 0.0, "passed_over": passed_over}
        passed_over.append({"fraction": p["fraction"], "reason": why})
    raise AssertionError("unreachable: the finest rung is always taken")


def ladder(size: str, material: str, fractions, seeds, jobs: int = 1) -> dict:
    """Every (fraction, seed) case of the ladder, ``jobs`` at a time (costliest first), combined per rung."""
    todo = sorted(((f, s) for f in fractions for s in seeds), key=lambda fs: -fs[0])
    points = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_point, size, f, False, s, material): (f, s) for f, s in todo}
        for fut in as_completed(futures):
            f, s = futures[fut]
            try:
                p = fut.result()
            except DemRunError as exc:  # a run the energy checks failed is a point without nu, not the end
                p = {"size": size, "material": material, "fraction": f, "seed": s, "nu_m2_s": None,
                     "nu_error_m2_s": None, "liggghts_s": None, "steps": None, "reason": str(exc).split(" (its store")[0],
                     "failed": True, **_guard_of(size, f, material)}
            points.append(p)
            print(f"  t_c/{f} seed {s}: " + (f"nu = {p['nu_m2_s']} +- {p['nu_error_m2_s']} m^2/s, LIGGGHTS "
                                            f"{p['liggghts_s']:.1f} s, {p['steps']} steps" if not p.get("failed")
                                            else f"failed: {p['reason']}") + f" ({len(points)}/{len(todo)})", flush=True)
    rungs = [_combined(sorted([p for p in points if p["fraction"] == f], key=lambda p: p["seed"]))
             for f in sorted(fractions)]
    return {"size": size, "material": material, "seeds": list(seeds), "rungs": rungs, "pick": pick_default(rungs),
            "agree_sigma": AGREE_SIGMA, "collision_margin": COLLISION_MARGIN}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.work_precision_dem",
                                 description="the DEM work-precision ladder of one material at one size: the "
                                             "shear wave's nu against the time step, over seeds, and the default "
                                             "step it supports (see the module doc)")
    ap.add_argument("--size", default="demo", help="scene size (default demo)")
    ap.add_argument("--material", default="paper", help="a shipped material name or a material file")
    ap.add_argument("--fractions", type=int, nargs="+", default=[25, 35, 50, 100],
                    help="steps as collision time / N (default 25 35 50 100; the finest is the reference)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="seeds (default 1 2 3)")
    ap.add_argument("--jobs", type=int, default=1, help="cases at a time (one rank each)")
    ap.add_argument("--out", type=Path, required=True, help="directory for ladder-<material>-<size>.json and its figure")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    result = ladder(a.size, a.material, a.fractions, a.seeds, a.jobs)
    name = f"ladder-{Path(a.material).stem}-{a.size}"
    _figure(result["rungs"], a.out / f"{name}.png")
    (a.out / f"{name}.json").write_text(json.dumps(result, indent=1, default=float))
    pick = result["pick"]
    print(f"{a.material}, {a.size}: default t_c/{pick['fraction']} ({pick['timestep_s']:.3g} s), nu "
          f"{100 * pick['deviation']:+.2f} % of the finest ({pick['deviation_sigma']:+.2f} sigma); passed over: "
          + (", ".join(f"t_c/{p['fraction']} ({p['reason']})" for p in pick["passed_over"]) or "none"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
