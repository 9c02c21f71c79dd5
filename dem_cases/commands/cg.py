"""`dcw cg`: coarse-grain a DEM run (run.h5 or a LIGGGHTS dump) into continuum fields (FIELDS.h5)."""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from coarse import averaging, checks
from coarse.contacts import contact_table, merge_boundary, split_contacts
from coarse.errors import CoarseInputError, CoarseRunError
from coarse.fields import FIELDS, UNITS, BoundaryContacts, CoarseGrainer, Particles
from coarse.grid import Domain, parse_geometry
from coarse.kernels import KERNELS, Kernel, parse_width
from dem_cases import fields_io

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

DEFAULT_FIELDS = ("density", "velocity", "kinetic_stress", "contact_stress")
DEFAULT_TOLERANCE = 1e-10


def add_arguments(parser):
    parser.add_argument("input", nargs="?", metavar="INPUT", help="run.h5 or a LIGGGHTS custom dump "
                        "(columns id type x y z vx vy vz radius mass)")
    parser.add_argument("--contacts", metavar="LOCAL_DUMP", help="dump local of compute pair/gran/local (dump input only)")
    parser.add_argument("--contact-columns", metavar="LIST", default=",".join(fields_io.DEFAULT_CONTACT_COLUMNS),
                        help="keywords the pair/gran/local compute was created with, comma separated "
                             "(default: the project's scenes, %(default)s)")
    parser.add_argument("--timestep", type=float, metavar="DT", help="integration time step of a dump input, s")
    parser.add_argument("--geometry", default="profile:z",
                        help="profile:AXIS, plane:AXES, volume, radial:AXIS, rz:AXIS (default %(default)s)")
    parser.add_argument("--bins", metavar="N[,N..]", help="cells per resolved coordinate (default: cell width = cutoff/4)")
    parser.add_argument("--region", metavar="LO:HI[,LO:HI..]", help="grid extent per resolved coordinate, m "
                        "(default: the box; radial: 0 to the largest radius inside the box)")
    parser.add_argument("--center", metavar="C1,C2", help="radial/rz: cylinder axis position in the other two axes, m "
                        "(default: box centre)")
    parser.add_argument("--fields", default=",".join(DEFAULT_FIELDS), help=f"comma list out of {','.join(FIELDS)} "
                        "(default %(default)s)")
    parser.add_argument("--kernel", choices=KERNELS, default="lucy", help="default %(default)s")
    parser.add_argument("--width", default="1d", help="kernel width: cutoff radius (lucy, heaviside) or standard "
                        "deviation (gauss), m or diameters with a d suffix (default %(default)s)")
    parser.add_argument("--truncation", type=float, default=3.0, help="gauss: cutoff in standard deviations (default 3)")
    parser.add_argument("--sampling", choices=("cell", "node"), default="cell", help="cell averages (exact integrals, "
                        "default) or point values at cell centres")
    parser.add_argument("--kinetic-velocity", choices=("grid", "particle"), default="grid",
                        help="V in the kinetic stress taken at the grid point (default) or at the particle")
    parser.add_argument("--frames", default=":", metavar="A:B[:S]", help="frame range, Python slice of frame indices "
                        "(default all)")
    parser.add_argument("--average", default="none", metavar="none|time|phase:N",
                        help="per frame (default), time average, or N phase bins (needs --period)")
    parser.add_argument("--period", type=float, help="oscillation period for --average phase:N, s")
    parser.add_argument("--boundary-types", metavar="T,...", help="particle types that are frozen boundary (base) "
                        "particles (default: the scene's base type from the run store, else none)")
    parser.add_argument("--gravity", metavar="GX,GY,GZ", help="gravity, m/s^2 (default: from the run store)")
    parser.add_argument("--contact-table", metavar="TABLE.csv", help="also write the per-contact table that "
                        "`dcw kernel --contacts` reads (flowing pairs, pooled over the frames)")
    parser.add_argument("--threads", type=int, default=1, help="deposition threads (default 1; pays off on idle cores)")
    parser.add_argument("--rdf", type=int, metavar="NBINS", help="also g(s) of the flowing particles by MDAnalysis' "
                        "InterRDF up to 3 diameters (report only: its bins cannot resolve the overlap shell)")
    parser.add_argument("--out", metavar="FIELDS.h5", help="output file (an XDMF sidecar is written next to it); "
                        "without it the checks are only printed")
    parser.add_argument("--check", nargs="+", metavar="REF.h5", help="recompute reference field files and compare")
    parser.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                        help="--check: largest allowed relative difference per field (default %(default)g)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


# ------------------------------------------------------------------------------------------ params
def _floats(text, n, key):
    try:
        vals = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        raise CoarseInputError(f"{key} = {text!r}: expected {n} comma-separated numbers") from None
    if len(vals) != n:
        raise CoarseInputError(f"{key} = {text!r}: expected {n} comma-separated numbers")
    return vals


def params_from_args(args) -> dict:
    """The JSON-able parameters of a run: all a --check needs to recompute it."""
    if not args.input:
        raise CoarseInputError("INPUT: missing; give a run.h5 or a LIGGGHTS dump (or --check REF.h5)")
    fields = tuple(f.strip() for f in args.fields.split(",") if f.strip())
    return dict(input=str(Path(args.input).resolve()), contacts=str(Path(args.contacts).resolve()) if args.contacts else None,
                contact_columns=[c.strip() for c in args.contact_columns.split(",") if c.strip()],
                timestep=args.timestep, geometry=args.geometry, bins=args.bins, center=args.center, region=args.region,
                fields=list(fields), kernel=args.kernel, width=args.width, truncation=args.truncation,
                sampling=args.sampling, kinetic_velocity=args.kinetic_velocity, frames=args.frames,
                average=args.average, period=args.period, boundary_types=args.boundary_types, gravity=args.gravity,
                contact_table=bool(args.contact_table), rdf=args.rdf, threads=args.threads)


def _frame_indices(spec: str, n: int) -> list[int]:
    parts = str(spec).split(":")
    try:
        if len(parts) == 1:
            k = int(parts[0])
            if not -n <= k < n:
                raise CoarseInputError(f"--frames = {spec!r}: frame {k} out of range; the input has {n} frames")
            return [k % n]
        if len(parts) > 3:
            raise ValueError
        sl = slice(*[int(p) if p.strip() else None for p in parts])
    except ValueError:
        raise CoarseInputError(f"--frames = {spec!r}: expected A:B or A:B:S (Python slice of frame indices)") from None
    idx = list(range(n))[sl]
    if not idx:
        raise CoarseInputError(f"--frames = {spec!r}: selects no frame out of {n}")
    return idx


def _average_mode(spec: str):
    if spec in ("none", "time"):
        return spec, 0
    kind, _, nb = spec.partition(":")
    if kind == "phase" and nb.isdigit() and int(nb) >= 1:
        return "phase", int(nb)
    raise CoarseInputError(f"--average = {spec!r}: allowed none, time, phase:N (N >= 1 bins)")


# ------------------------------------------------------------------------------------ computation
def compute(p: dict, input_path: Path | None = None) -> dict:
    """Run the coarse-graining described by parameters ``p``; return fields, errors, checks."""
    t_start = time.perf_counter()
    src = fields_io.open_source(input_path or p["input"], contacts=p.get("contacts"),
                                contact_columns=p.get("contact_columns"), timestep=p.get("timestep"))
    try:
        return _compute(p, src, t_start)
    finally:
        src.close()


def _compute(p, src, t_start):
    domain = Domain(src.box_lo, src.box_hi, src.periodic)
    if p["boundary_types"]:
        try:
            btypes = tuple(int(t) for t in str(p["boundary_types"]).split(","))
        except ValueError:
            raise CoarseInputError(f"--boundary-types = {p['boundary_types']!r}: expected integers, e.g. 2 or 2,3") from None
        present = set(np.unique(src.types).tolist())
        for t in btypes:
            if t not in present:
                raise CoarseInputError(f"--boundary-types: type {t} has no particle; types present: "
                                       f"{', '.join(map(str, sorted(present)))}")
    else:
        btypes = tuple(src.default_boundary_types)
    is_boundary = np.isin(src.types, btypes)
    flow = ~is_boundary
    if not flow.any():
        raise CoarseInputError(f"--boundary-types = {btypes}: every particle is a boundary particle; nothing flows")
    diameter = float(2 * np.median(src.radius[flow]))
    kernel = Kernel(p["kernel"], parse_width(p["width"], diameter, key="--width"), p["truncation"])
    avg, n_phase = _average_mode(p["average"])
    kind = str(p["geometry"]).partition(":")[0]
    center = _floats(p["center"], 2, "--center") if p.get("center") else None
    lo = hi = None
    if p.get("region"):
        try:
            pairs = [tuple(float(v) for v in part.split(":")) for part in str(p["region"]).split(",")]
        except ValueError:
            raise CoarseInputError(f"--region = {p['region']!r}: expected LO:HI per resolved coordinate, m") from None
        if any(len(q) != 2 for q in pairs):
            raise CoarseInputError(f"--region = {p['region']!r}: expected LO:HI per resolved coordinate, m")
        lo, hi = tuple(q[0] for q in pairs), tuple(q[1] for q in pairs)
    # Default bins: cell width a quarter of the cutoff (the balance residual's finite differences err by O((h/c)^2)).
    probe = parse_geometry(p["geometry"], domain, 1 if kind in ("profile", "radial") else (1, 1) if kind in ("plane", "rz")
                           else (1, 1, 1), sampling=p["sampling"], center=center, lo=lo, hi=hi)
    if p.get("bins"):
        try:
            bins = tuple(int(b) for b in str(p["bins"]).split(","))
        except ValueError:
            raise CoarseInputError(f"--bins = {p['bins']!r}: expected integers, e.g. 40 or 32,48") from None
        if len(bins) == 1:
            bins = bins * len(probe.shape)
    else:
        bins = tuple(max(3, int(round((hi - lo) / (0.25 * kernel.cutoff)))) for lo, hi in zip(probe.lo, probe.hi))
    grid = parse_geometry(p["geometry"], domain, bins, sampling=p["sampling"], center=center, lo=lo, hi=hi)
    requested = tuple(p["fields"])
    for f in requested:
        if f not in FIELDS:
            raise CoarseInputError(f"--fields: {f!r} is not a field; allowed: {', '.join(FIELDS)}")
    if not requested:
        raise CoarseInputError(f"--fields: empty; allowed: {', '.join(FIELDS)}")
    gravity = np.asarray(_floats(p["gravity"], 3, "--gravity")) if p.get("gravity") else src.gravity
    # not on cylinders: ψ interpolates r linearly along a branch, which the hoop terms of the
    # divergence do not forgive (residuals of order 1 measured on the tube scene)
    balance_possible = "contact_stress" in requested and gravity is not None and not grid.cylindrical
    internal = set(requested) | {"density", "momentum"}
    if "contact_stress" in requested:
        internal |= {"kinetic_stress", "boundary_force", "velocity"}
        if not src.has_contacts:
            raise CoarseInputError("--fields contact_stress: the input has no contacts (for a dump give --contacts LOCAL_DUMP)")
    cg = CoarseGrainer(grid, kernel, fields=tuple(f for f in FIELDS if f in internal), kinetic_velocity=p["kinetic_velocity"],
                       threads=int(p.get("threads") or 1))
    frames = _frame_indices(p["frames"], src.n_frames)
    per_frame = {f: [] for f in cg.fields}
    cons, times, table_parts, rdf_positions, overlaps = [], [], [], [], []
    t_cg = 0.0
    for k in frames:
        fr = src.frame(k)
        particles = Particles(fr.position[flow], fr.velocity[flow], src.mass[flow], src.radius[flow])
        contacts = boundary = None
        if fr.contacts and len(fr.contacts.get("id_i", [])):
            c = fr.contacts
            delta = c.get("delta")
            if delta is None:
                if is_boundary.any():
                    raise CoarseInputError("--contact-columns: base contacts need the 'delta' keyword for their contact points")
                delta = np.zeros(len(c["id_i"]))
            split = split_contacts(domain, src.ids, src.radius, is_boundary, c["id_i"], c["id_j"], c["pos_i"], c["pos_j"],
                                   c["force"], delta)
            contacts, boundary = split.flowing, split.boundary
            if p.get("rdf"):
                overlaps.append(np.asarray(delta)[split.pair_mask])
            if p.get("contact_table"):
                table_parts.append(contact_table(domain, src.ids, src.radius, src.mass, is_boundary,
                                                 c["id_i"], c["id_j"], delta))
        if fr.wall_contacts and len(fr.wall_contacts.get("force", [])):
            w = fr.wall_contacts
            boundary = merge_boundary(boundary, BoundaryContacts(w["pos"], w["contact_point"], w["force"]))
        if p.get("rdf"):
            rdf_positions.append(particles.position)
        t0 = time.perf_counter()
        ff = cg.compute(particles, contacts, boundary)
        t_cg += time.perf_counter() - t0
        for f in cg.fields:
            per_frame[f].append(ff.fields[f])
        cons.append(checks.conservation(grid, ff.fields, ff.sums))
        times.append(fr.time)
    stacks = {f: np.stack(v) for f, v in per_frame.items()}
    times = np.asarray(times)
    report = dict(n_particles=int(flow.sum()), n_boundary_particles=int(is_boundary.sum()), n_frames=len(frames),
                  frames=frames, kernel=kernel.name, width_m=kernel.width, cutoff_m=kernel.cutoff,
                  width_convention=kernel.convention, grid=grid.describe(), bins=list(grid.shape),
                  boundary_types=list(btypes))
    report.update(_summarise_conservation(cons))
    # continuity between consecutive frames
    if len(frames) >= 2 and np.all(np.isfinite(times)):
        res = [checks.continuity_residual(grid, stacks["density"][a], stacks["density"][a + 1], stacks["momentum"][a],
                                          stacks["momentum"][a + 1], times[a + 1] - times[a])
               for a in range(len(frames) - 1)]
        report["continuity"] = dict(relative_rms_max=max(r["relative_rms"] for r in res),
                                    relative_rms_mean=float(np.mean([r["relative_rms"] for r in res])),
                                    scale="max(rms d(rho)/dt, rms div j) per frame pair",
                                    frame_interval_s=float(np.mean(np.diff(times))))
    # averaging
    errors, lead, n_lead, extra = {}, "frame", 1, {}
    if avg == "none":
        out_fields = {f: stacks[f] for f in requested}
    elif avg == "time":
        out_fields, lead, n_lead = {}, None, 0
        blocks = {}
        for f in set(requested) | internal:
            a = averaging.block_average(stacks[f])
            if f in requested:
                out_fields[f], errors[f] = a.mean, a.error
            blocks[f] = a
        if "velocity" in blocks:
            # the mean velocity is the ratio of the means, j̄/ρ̄ (mass-weighted), not the mean of V
            rho, j = blocks["density"].mean, blocks["momentum"].mean
            valid = rho > cg.mask * rho.max()
            vel = np.full(j.shape, np.nan)
            vel[valid] = j[valid] / rho[valid][:, None]
            if "velocity" in out_fields:
                out_fields["velocity"] = vel
        ref = blocks["density"]
        report["averaging"] = dict(mode="time", block_size_frames=ref.block_size, tau_int_frames=ref.tau_int,
                                   n_blocks=ref.n_blocks, note="block size from the density's autocorrelation; "
                                   "errors NaN with fewer than 2 blocks")
        stacks_avg = {f: blocks[f].mean for f in blocks}
    else:
        period = p.get("period") or src.period
        if not period:
            raise CoarseInputError("--average phase:N: needs --period (s); the input does not state one")
        if not np.all(np.isfinite(times)):
            raise CoarseInputError("--average phase:N: frame times unknown; give --timestep for a dump input")
        out_fields, lead = {}, "phase"
        count = None
        for f in requested:
            mean, err, count = averaging.phase_average(stacks[f], times, period, n_phase)
            out_fields[f], errors[f] = mean, err
        extra["phase_count"] = count
        report["averaging"] = dict(mode="phase", n_bins=n_phase, period_s=period, frames_per_bin=count.tolist())
    # steady momentum balance
    if not balance_possible and "contact_stress" in requested:
        report["momentum_balance"] = dict(skipped="cylindrical grid" if grid.cylindrical else
                                          "gravity unknown (give --gravity)")
    if balance_possible and avg in ("none", "time"):
        src_fields = stacks_avg if avg == "time" else {f: stacks[f][-1] for f in stacks}
        conv = (np.mean([checks.convective_flux(r_, j_) for r_, j_ in zip(stacks["density"], stacks["momentum"])], axis=0)
                if avg == "time" else None)
        mb = checks.momentum_residual(grid, src_fields["density"], src_fields["momentum"], src_fields["kinetic_stress"],
                                      src_fields["contact_stress"], src_fields["boundary_force"], gravity, convective=conv)
        report["momentum_balance"] = dict(relative_rms=mb["relative_rms"], relative_max=mb["relative_max"],
                                          scale_N_m3=mb["scale"], on="time average" if avg == "time" else "last frame",
                                          scale="max(rms rho g, rms div sigma_c)", steady_assumed=True)
    if table_parts:
        counts = np.concatenate([t.contacts_per_particle for t in table_parts])
        over = np.concatenate([t.overlap for t in table_parts])
        report["contact_table"] = dict(n_contacts=int(over.size), mean_coordination=float(counts.mean()),
                                       mean_overlap_m=float(over.mean()) if over.size else None,
                                       max_overlap_m=float(over.max()) if over.size else None)
    if p.get("rdf"):
        s, g, info = radial_distribution(np.stack(rdf_positions), domain, 3 * diameter, int(p["rdf"]),
                                         np.concatenate(overlaps) if overlaps else np.zeros(0))
        extra["rdf_s"], extra["rdf_g"] = s, g
        report["rdf"] = info
    report["cg_time_s"] = t_cg
    report["cg_time_per_frame_s"] = t_cg / len(frames)
    report["wall_time_s"] = time.perf_counter() - t_start
    coords = dict(zip(grid.coordinate_names, grid.centers))
    edges = dict(zip(grid.coordinate_names, grid.edges))
    comp = " ".join(grid.component_names)
    components = {f: comp if f in ("momentum", "velocity", "boundary_force") else
                  (f"{comp} x {comp} (row: force/velocity, column: branch/velocity)" if f.endswith("stress") else "")
                  for f in requested}
    return dict(report=report, fields=out_fields, errors=errors, n_lead=n_lead, lead=lead, coords=coords, edges=edges,
                components=components, times=times, extra=extra, kernel=kernel, grid=grid, table_parts=table_parts,
                source_kind=src.kind)


def radial_distribution(positions, domain: Domain, r_max: float, n_bins: int, overlaps=np.zeros(0)):
    """g(s) of particle centres (F,N,3 m) by MDAnalysis' InterRDF, for the report only.

    Walled axes are padded by r_max so that InterRDF's minimum image does not wrap them, and g
    is rescaled from the padded to the true box volume. MDAnalysis keeps float32 positions and
    the bins are r_max/n_bins wide, far wider than the overlaps (stated next to it): g(s) cannot
    resolve the overlap shell; the contact table (float64 overlaps from the contact dump) can.
    """
    import warnings

    import MDAnalysis as mda
    from MDAnalysis.analysis.rdf import InterRDF
    from MDAnalysis.coordinates.memory import MemoryReader

    if n_bins < 2:
        raise CoarseInputError(f"--rdf = {n_bins}: need at least 2 bins")
    L = domain.length.copy()
    padded = np.where(domain.periodic, L, L + 2 * r_max)
    shifted = (positions - np.asarray(domain.lo)) + np.where(domain.periodic, 0.0, r_max)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = mda.Universe.empty(positions.shape[1], trajectory=True)
        u.load_new(shifted.astype(np.float32), format=MemoryReader, dimensions=[*padded, 90.0, 90.0, 90.0])
        res = InterRDF(u.atoms, u.atoms, nbins=n_bins, range=(0.0, r_max), exclusion_block=(1, 1)).run().results
    g = res.rdf * np.prod(L) / np.prod(padded)
    k = int(np.argmax(g))
    info = dict(r_max_m=r_max, n_bins=n_bins, bin_width_m=r_max / n_bins, peak_s_m=float(res.bins[k]),
                peak_g=float(g[k]), mean_overlap_m=float(overlaps.mean()) if overlaps.size else None,
                note="MDAnalysis InterRDF (float32 positions, minimum image), normalised by the whole box volume "
                     "(empty space included); bins wider than the overlaps: "
                     "the overlap shell is not resolved")
    return res.bins, g, info


def _summarise_conservation(cons):
    out = {}
    for key in ("mass_integral", "total_mass", "mass_in_grid"):
        if key in cons[0]:
            out[key] = float(np.mean([c[key] for c in cons]))
    for key in ("momentum_integral", "total_momentum", "momentum_in_grid", "stress_integral", "love_weber"):
        if key in cons[0]:
            out[key] = np.mean([c[key] for c in cons], axis=0).tolist()
    for key in ("mass_rel_error", "mass_rel_error_total", "momentum_rel_error", "love_weber_rel_error"):
        if key in cons[0]:
            out[key + "_max"] = float(max(c[key] for c in cons))
    return out


# ------------------------------------------------------------------------------------------- output
def _write(p, result, out: Path):
    attrs = dict(parameters=p, kernel=result["kernel"].name, width_m=result["kernel"].width,
                 width_convention=result["kernel"].convention, cutoff_m=result["kernel"].cutoff,
                 truncation=result["kernel"].truncation, sampling=result["grid"].sampling,
                 geometry=p["geometry"], component_basis=" ".join(result["grid"].component_names),
                 average=p["average"], checks=_jsonable(result["report"]), source=p["input"],
                 source_kind=result["source_kind"], input_relative=os.path.relpath(p["input"], out.resolve().parent),
                 created_utc=fields_io.now_utc(), wall_time_s=result["report"]["wall_time_s"])
    if "averaging" in result["report"]:
        for k, v in result["report"]["averaging"].items():
            attrs[f"averaging_{k}"] = v if not isinstance(v, list) else json.dumps(v)
    fields_io.write_fields(out, coords=result["coords"], edges=result["edges"], fields=result["fields"],
                           errors=result["errors"], attrs=attrs, times=result["times"], n_lead=result["n_lead"],
                           lead_name=result["lead"], units=UNITS, components=result["components"], extra=result["extra"])


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def _write_table(p, result, path):
    from coarse.contacts import pool_tables
    from dem_cases.contact_table import write_contact_table
    if not result["table_parts"]:
        raise CoarseInputError("--contact-table: the selected frames have no particle contacts")
    t = pool_tables(result["table_parts"])
    write_contact_table(path, t.id_i, t.id_j, t.radius_i, t.radius_j, t.mass_i, t.mass_j, t.distance,
                        len(t.contacts_per_particle), source=f"{p['input']} frames {p['frames']}")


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
    if "continuity" in r:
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


# -------------------------------------------------------------------------------------------- check
def check(ref_path, tolerance: float) -> dict:
    """Recompute a reference FIELDS.h5 from its stored parameters; largest relative difference per field."""
    ref_path = Path(ref_path)
    ref = fields_io.read_fields(ref_path)
    p = ref["attrs"].get("parameters")
    if not isinstance(p, dict):
        raise CoarseInputError(f"--check {ref_path}: no 'parameters' attribute; not written by dcw cg")
    candidate = (ref_path.parent / ref["attrs"].get("input_relative", "")).resolve()
    inp = candidate if candidate.is_file() else Path(p["input"])
    if not inp.is_file():
        raise CoarseInputError(f"--check {ref_path}: its input {ref['attrs'].get('input_relative')} (or {p['input']}) is missing")
    result = compute(p, input_path=inp)
    n_sp = len(result["coords"])
    diffs = {}
    for name, arr in result["fields"].items():
        for key, new in ((name, arr), (f"{name}_error", result["errors"].get(name))):
            if new is None:
                continue
            new = fields_io._spatial_reverse(new, result["n_lead"], n_sp)
            old = ref["fields"].get(key)
            if old is None or old.shape != new.shape:
                raise CoarseRunError(f"--check {ref_path}: field {key} shape {None if old is None else old.shape} "
                                     f"in the reference, {new.shape} now")
            both = np.isfinite(old) & np.isfinite(new)
            if not np.array_equal(np.isfinite(old), np.isfinite(new)):
                diffs[key] = math.inf
                continue
            scale = np.abs(old[both]).max() if both.any() else 0.0
            diffs[key] = float(np.abs(new[both] - old[both]).max() / scale) if scale > 0 else float(np.abs(new[both]).max(initial=0.0))
    worst = max(diffs, key=diffs.get)
    return dict(reference=str(ref_path), passed=diffs[worst] <= tolerance, tolerance=tolerance,
                largest=diffs[worst], largest_field=worst, per_field=diffs)


# ---------------------------------------------------------------------------------------------- run
def run(args) -> int:
    if args.check:
        if args.input:
            raise CoarseInputError("--check: takes reference files only; drop INPUT")
        if not args.tolerance > 0:
            raise CoarseInputError(f"--tolerance = {args.tolerance}: must be > 0")
        results = [check(ref, args.tolerance) for ref in args.check]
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
    result = compute(p)
    out = Path(args.out) if args.out else None
    if out is not None:
        _write(p, result, out)
    if args.contact_table:
        _write_table(p, result, args.contact_table)
    r = result["report"]
    if args.json:
        print(json.dumps(_jsonable(dict(r, out=str(out) if out else None)), indent=2))
    else:
        _print_report(r, out)
    return 0
