"""`dcw dem`: run one DEM scene with LIGGGHTS into a run store, or list the scenes' parameters."""
from __future__ import annotations

import json

from dem_cases.errors import DemInputError
from dem_cases.params import parse_sets
from dem_cases.runner import run_dem
from dem_cases.scenes import SCENES, get_scene

NAME = "dem"
HELP = "run a DEM scene with LIGGGHTS into OUT/run.h5 (or --list the scenes and parameters)"
DESCRIPTION = """\
Run one of the four scenes (shear_wave, tube, inclined, vibrating_bed) with LIGGGHTS and store the
trajectory, contacts, thermo, timings and the steady-state verdict in OUT/run.h5 (SI units).

  dcw dem --list
  dcw dem inclined --set theta_deg=24 --set material=glass --size small --out runs/x

The time step is checked against the material's binary-collision time (limit: 1/20 of it) and
Rayleigh time (0.2 of it); --force runs anyway. A failed run prints one line, marks OUT as
failed (OUT/FAILED, OUT/status.json) and leaves an earlier OUT/run.h5 untouched.

Every run is two LIGGGHTS processes: the preparation (compression, pouring or settling; it ends
in OUT/work/prepared.restart) and the production from that restart file. With --prepared DIR,
runs whose preparations have the same inputs (scene geometry, particles, material, time step,
seed, ranks) share one: e.g. the two polarizations of a shear wave, or the angles of an incline.
The production's dumps are converted into OUT/run.h5 while LIGGGHTS writes them when a core is
free beside its ranks (--np below the usable cores), else after it.

A sweep over the inclination can go on from a steady flow instead of a poured bed:
--continue-from CASE starts the production from the end of the steady run in CASE (same
preparation inputs; only the production may differ). It reaches a steady state sooner where one
exists; near the angle at which a poured bed stops it is not the same experiment (a flowing
layer can keep flowing below it), which the run records (preparation.continued_from).

OUT must be new, empty, or an earlier case directory of dcw dem: a directory holding anything else
is refused and left as it is. A second run into the same OUT while one is under way is refused with
the first one's pid, host and start time. --np is bounded by the cores this process may use
(--allow-oversubscribe: up to 4 ranks per core).
"""


def add_arguments(parser):
    parser.add_argument("scene", nargs="?", help="scene name (see --list)")
    parser.add_argument("--list", action="store_true", help="list the scenes with every parameter")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scene parameter (SI units), repeatable")
    parser.add_argument("--size", default="small", choices=("small", "demo", "paper"),
                        help="parameter defaults: small (seconds), demo, paper (default small)")
    parser.add_argument("--np", type=int, default=1, dest="n_procs",
                        help="MPI ranks (default 1; at most the usable cores)")
    parser.add_argument("--allow-oversubscribe", action="store_true",
                        help="allow more MPI ranks than cores (up to 4 per core)")
    parser.add_argument("--out", help="case directory (created); the store is OUT/run.h5")
    parser.add_argument("--prepared", metavar="DIR",
                        help="share the scene's preparation (a LIGGGHTS restart file) through DIR: reuse a "
                             "finished one with the same inputs, else run it and leave it there for the next run")
    parser.add_argument("--continue-from", metavar="CASE",
                        help="start the production from the end of the steady run in CASE (inclined: another "
                             "angle of a sweep, same preparation) instead of preparing")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.add_argument("--keep-dumps", action="store_true", help="keep the raw LIGGGHTS dumps in OUT/work")
    parser.add_argument("--force", action="store_true", help="run even if the time-step guard refuses")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _list(as_json: bool) -> int:
    data = {name: dict(summary=s.summary, params=s.list_params()) for name, s in SCENES.items()}
    if as_json:
        print(json.dumps(data, indent=1, default=str))
        return 0
    for name, s in data.items():
        print(f"{name}: {s['summary']}")
        print(f"  {'parameter':<16} {'unit':<6} {'small':>10} {'demo':>10} {'paper':>10}  allowed      description")
        for r in s["params"]:
            d = r["size_defaults"]
            print(f"  {r['name']:<16} {r['unit'] or '-':<6} {str(d['small']):>10} {str(d['demo']):>10} "
                  f"{str(d['paper']):>10}  {r['range']:<12} {r['help']}")
            if r.get("material_defaults"):  # what a run actually uses: the material's value, not the size's
                print(f"  {'':<16} {'':<6} per material: " + ", ".join(f"{m} {v:g}" for m, v in
                                                                  r["material_defaults"].items()))
        print()
    material = next(r["default"] for s in data.values() for r in s["params"] if r["name"] == "material")
    print(f"defaults are those of the default material ({material}); shown as None they are derived: timestep = "
          "collision time / the material's integration.steps_per_collision (50 unless its file says "
          "otherwise; and <= 0.1 x Rayleigh time, <= half the integrator's stability limit); "
          "per-material values (e.g. inclined theta_deg) follow --set material.")
    return 0


def run(args) -> int:
    if args.list:
        return _list(args.json)
    if not args.scene:
        raise DemInputError("give a scene (see `dcw dem --list`)")
    if not args.out:
        raise DemInputError("--out DIR is required")
    scene = get_scene(args.scene)
    params, material = scene.make_params(parse_sets(args.set), args.size)
    summary = run_dem(scene, params, material, args.out, n_procs=args.n_procs, force=args.force,
                       keep_dumps=args.keep_dumps, progress=not (args.no_progress or args.json),
                       allow_oversubscribe=args.allow_oversubscribe, prepared_root=args.prepared,
                       continue_from=args.continue_from)
    if args.json:
        print(json.dumps(summary, indent=1, default=float))
    else:
        print(f"{summary['store']}: {summary['n_frames']} frames, {summary['n_atoms']} atoms, "
              f"{summary['n_contacts']} contacts; wall {summary['wall_time_s']:.2f} s, loop "
              f"{summary['loop_time_s']:.2f} s; steady state: {summary['steady_state']}")
    return 0
