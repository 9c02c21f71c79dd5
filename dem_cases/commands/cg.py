"""`dcw cg`: coarse-grain a DEM run (run.h5 or a LIGGGHTS dump) into continuum fields (FIELDS.h5)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from coarse.errors import CoarseInputError, CoarseRunError
from coarse.fields import FIELDS
from coarse.kernels import KERNELS
from dem_cases import coarse_graining as cgl
from dem_cases.params import memory_limit_gb

NAME = "cg"
HELP = "coarse-grain a DEM run or LIGGGHTS dump into continuum fields (FIELDS.h5 + XDMF), with checks"
DESCRIPTION = """\
Turns particle data into continuum fields on a grid and checks them (SI units throughout):

  dcw cg runs/x/run.h5 --geometry profile:z --fields density,velocity,kinetic_stress,contact_stress \\
         --width 0.004 --out f.h5
  dcw cg traj.dump --contacts contacts.dump --contact-columns pos,id,force,delta --timestep 1e-5 --out f.h5
  dcw cg --check dem_cases/data/cg_reference/*.fields.h5

Kernels are tensor products of 1D factors over the resolved axes. --width is the CUTOFF RADIUS
for lucy and heaviside and the STANDARD DEVIATION for gauss (cut at --truncation standard
deviations and renormalised); metres, or particle diameters with a 'd' suffix (e.g. 1d).
Sampling 'cell' (default) gives exact cell averages: mass, momentum and the Love-Weber sum are
integrated exactly (to round-off); 'node' gives point values at cell centres (their integrals
err by a quadrature error, (h/c)^4/4 for Lucy).

Fields: density, volume_fraction, momentum, velocity (NaN where density is negligible),
kinetic_stress (two-pass; V at the grid point by default, --kinetic-velocity particle for V at the
particle), contact_stress (line integral along the branch vector; from the contact point for
wall and base contacts), boundary_force. Base particles (--boundary-types; a run store of a scene
with a frozen base names its type) are left out of density and momentum; their contacts and mesh
walls' contacts feed boundary_force.

Printed checks: mass and momentum integrals against the particle sums, the Love-Weber sum, the
continuity residual between consecutive frames, and (with contact_stress and known gravity) the
steady momentum-balance residual div(rho V V + sigma_k + sigma_c) - rho g - t, each relative to
the scale stated next to it. --check REF.h5 recomputes a reference file with its stored
parameters and fails (exit 1) if any field differs by more than --tolerance (relative to the
field's largest value)."""

D = cgl.DEFAULTS
DEFAULT_TOLERANCE = 1e-10


def add_arguments(parser):
    parser.add_argument("input", nargs="?", metavar="INPUT", help="run.h5 or a LIGGGHTS custom dump "
                        "(columns id type x y z vx vy vz radius mass)")
    parser.add_argument("--contacts", metavar="LOCAL_DUMP", help="dump local of compute pair/gran/local (dump input only)")
    parser.add_argument("--contact-columns", metavar="LIST", default=",".join(D["contact_columns"]),
                        help="keywords the pair/gran/local compute was created with, comma separated "
                             "(default: the project's scenes, %(default)s)")
    parser.add_argument("--timestep", type=float, metavar="DT", help="integration time step of a dump input, s")
    parser.add_argument("--geometry", default=D["geometry"],
                        help="profile:AXIS, plane:AXES, volume, radial:AXIS, rz:AXIS (default %(default)s)")
    parser.add_argument("--bins", metavar="N[,N..]", help="cells per resolved coordinate (default: cell width = cutoff/4)")
    parser.add_argument("--region", metavar="LO:HI[,LO:HI..]", help="grid extent per resolved coordinate, m "
                        "(default: the box; radial: 0 to the largest radius inside the box)")
    parser.add_argument("--center", metavar="C1,C2", help="radial/rz: cylinder axis position in the other two axes, m "
                        "(default: box centre)")
    parser.add_argument("--fields", default=",".join(D["fields"]), help=f"comma list out of {','.join(FIELDS)} "
                        "(default %(default)s)")
    parser.add_argument("--kernel", choices=KERNELS, default=D["kernel"], help="default %(default)s")
    parser.add_argument("--width", default=D["width"], help="kernel width: cutoff radius (lucy, heaviside) or standard "
                        "deviation (gauss), m or diameters with a d suffix (default %(default)s)")
    parser.add_argument("--truncation", type=float, default=D["truncation"], help="gauss: cutoff in standard deviations (default 3)")
    parser.add_argument("--sampling", choices=("cell", "node"), default=D["sampling"], help="cell averages (exact integrals, "
                        "default) or point values at cell centres")
    parser.add_argument("--kinetic-velocity", choices=("grid", "particle"), default=D["kinetic_velocity"],
                        help="V in the kinetic stress taken at the grid point (default) or at the particle")
    parser.add_argument("--frames", default=D["frames"], metavar="A:B[:S]", help="frame range, Python slice of frame indices "
                        "(default all)")
    parser.add_argument("--average", default=D["average"], metavar="none|time|phase:N",
                        help="per frame (default), time average, or N phase bins (needs --period)")
    parser.add_argument("--period", type=float, help="oscillation period for --average phase:N, s")
    parser.add_argument("--boundary-types", metavar="T,...", help="particle types that are frozen boundary (base) "
                        "particles (default: the scene's base type from the run store, else none)")
    parser.add_argument("--gravity", metavar="GX,GY,GZ", help="gravity, m/s^2 (default: from the run store)")
    parser.add_argument("--contact-table", metavar="TABLE.csv", help="also write the per-contact table that "
                        "`dcw kernel --contacts` reads (flowing pairs, pooled over the frames)")
    parser.add_argument("--threads", type=int, default=D["threads"], help="deposition threads (default 1; pays off on idle cores)")
    parser.add_argument("--rdf", type=int, metavar="NBINS", help="also g(s) of the flowing particles by MDAnalysis' "
                        "InterRDF up to 3 diameters (report only: its bins cannot resolve the overlap shell)")
    parser.add_argument("--out", metavar="FIELDS.h5", help="output file (an XDMF sidecar is written next to it); "
                        "without it the checks are only printed")
    parser.add_argument("--check", nargs="+", metavar="REF.h5", help="recompute reference field files and compare")
    parser.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                        help="--check: largest allowed relative difference per field (default %(default)g)")
    parser.add_argument("--force", action="store_true", help="no effect, kept so that older command lines run: an "
                        "existing output is replaced only if it is a dcw fields file (never an input, never a file "
                        "of another kind or one dcw did not write)")
    parser.add_argument("--max-memory-gb", type=memory_limit_gb, default=D["max_memory_gb"], metavar="GB",
                        help="refuse a run whose fields would need more memory than this (default %(default)g GB)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


# ------------------------------------------------------------------------------------------ params
def params_from_args(args) -> dict:
    """The JSON-able parameters of a run: all a --check needs to recompute it."""
    if not args.input:
        raise CoarseInputError("INPUT: missing; give a run.h5 or a LIGGGHTS dump (or --check REF.h5)")
    return cgl.parameters(
        input=str(Path(args.input).resolve()), contacts=str(Path(args.contacts).resolve()) if args.contacts else None,
        contact_columns=[c.strip() for c in args.contact_columns.split(",") if c.strip()], timestep=args.timestep,
        geometry=args.geometry, bins=args.bins, center=args.center, region=args.region,
        fields=[f.strip() for f in args.fields.split(",") if f.strip()], kernel=args.kernel, width=args.width,
        truncation=args.truncation, sampling=args.sampling, kinetic_velocity=args.kinetic_velocity, frames=args.frames,
        average=args.average, period=args.period, boundary_types=args.boundary_types, gravity=args.gravity,
        contact_table=bool(args.contact_table), rdf=args.rdf, threads=args.threads, max_memory_gb=args.max_memory_gb)


# ------------------------------------------------------------------------------------------- output
def _print_report(r, out):
    lines = [f"dcw cg: {r['n_particles']} particles ({r['n_boundary_particles']} boundary), {r['n_frames']} frames, "
             f"{r['grid']}", f"  kernel {r['width_convention']}"]
    if "mass_integral" in r:
        lines.append(f"  mass      integral {r['mass_integral']:.10g} kg, particles {r['total_mass']:.10g} kg, on grid "
                     f"{r['mass_in_grid']:.10g} kg; rel. difference (grid) {r['mass_rel_error_max']:.1e}")
    if "momentum_integral" in r:
        lines.append(f"  momentum  integral {np.round(r['momentum_integral'], 12).tolist()} kg m/s; rel. difference "
                     f"{r['momentum_rel_error_max']:.1e} (of the largest component)")
    if "love_weber_rel_error_max" in r:
        lines.append(f"  Love-Weber: integral of contact stress vs sum f (x) b: rel. difference {r['love_weber_rel_error_max']:.1e}"
                     " (equal only where kernels stay inside the grid)")
    if "continuity" in r and not r["continuity"].get("meaningful", True):
        lines.append(f"  continuity residual: not meaningful: {r['continuity']['reason']}")
    elif "continuity" in r:
        c = r["continuity"]
        lines.append(f"  continuity residual: rms {c['relative_rms_mean']:.2e} (max {c['relative_rms_max']:.2e}) of "
                     f"{c['scale']}, frame interval {c['frame_interval_s']:.3g} s")
    if "momentum_balance" in r and "skipped" in r["momentum_balance"]:
        lines.append(f"  momentum balance: not computed ({r['momentum_balance']['skipped']})")
    elif "momentum_balance" in r:
        m = r["momentum_balance"]
        lines.append(f"  momentum balance ({m['on']}, steady assumed): rms residual {m['relative_rms']:.2e} of "
                     f"{m['scale']} = {m['scale_N_m3']:.3g} N/m^3")
    if "averaging" in r and r["averaging"]["mode"] == "time":
        a = r["averaging"]
        lines.append(f"  time average: block size {a['block_size_frames']} frames (tau_int {a['tau_int_frames']:.2f}), "
                     f"{a['n_blocks']} blocks")
    lines.append(f"  {r['cg_time_per_frame_s']:.3g} s per frame, {r['wall_time_s']:.2f} s wall" + (f"; wrote {out}" if out else ""))
    print("\n".join(lines))


# ---------------------------------------------------------------------------------------------- run
def run(args) -> int:
    if args.check:
        if args.input:
            raise CoarseInputError("--check: takes reference files only; drop INPUT")
        if not args.tolerance > 0:
            raise CoarseInputError(f"--tolerance = {args.tolerance}: must be > 0")
        results = [cgl.check_reference(ref, args.tolerance) for ref in args.check]
        if args.json:
            print(json.dumps(results, indent=2))
        else:
            for r in results:
                verdict = "ok" if r["passed"] else "FAILED"
                print(f"check {r['reference']}: {verdict}, largest relative difference {r['largest']:.2e} "
                      f"({r['largest_field']}), tolerance {r['tolerance']:.0e}")
        failed = [r["reference"] for r in results if not r["passed"]]
        if failed:
            raise CoarseRunError(f"--check: {len(failed)} reference(s) differ beyond the tolerance: {', '.join(failed)}")
        return 0
    p = params_from_args(args)
    # refused before any work: nothing is written over an input, another kind of file or one dcw did not write
    out, table = cgl.output_paths(p, args.out or None, args.contact_table or None)
    result = cgl.compute(p)
    if out is not None:
        cgl.write(p, result, out)
    if table is not None:
        cgl.write_table(p, result, table)
    r = result.report
    if args.json:
        print(json.dumps(cgl.jsonable(dict(r, out=str(out) if out else None)), indent=2))
    else:
        _print_report(r, out)
    return 0
