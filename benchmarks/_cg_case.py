"""Shared synthetic case of the coarse-graining benchmarks (not a benchmark itself).

10⁵ particles of diameter d = 2 mm placed uniformly at random in a periodic cube at packing
fraction 0.55, velocities normal with a mean drift, and "contacts" = all pairs closer than 1.1 d
(about 3×10⁵, the coordination of a dense packing), with random forces. A 64³ grid, Lucy cutoff
2 d. The numbers do not need to be physical: the loops' cost depends only on the geometry.
"""
from __future__ import annotations

import math
import os

import numpy as np

N_PARTICLES = 100_000
DIAMETER = 0.002
PACKING = 0.55
GRID = 64
CUTOFF_DIAMETERS = 2.0


def make_case(seed: int = 1, n: int = N_PARTICLES, contact_distance: float = 1.1):
    """The case; ``contact_distance`` (in diameters): pairs closer than this are the contacts."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    length = (n * math.pi / 6 * DIAMETER ** 3 / PACKING) ** (1 / 3)
    pos = rng.uniform(0.0, length, (n, 3))
    vel = rng.normal(0.0, 0.1, (n, 3)) + np.array([0.5, 0.0, 0.0])
    radius = np.full(n, 0.5 * DIAMETER)
    mass = 2500.0 * math.pi / 6 * DIAMETER ** 3 * np.ones(n)
    tree = cKDTree(pos, boxsize=length)
    pairs = tree.query_pairs(contact_distance * DIAMETER, output_type="ndarray")
    b = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    b -= length * np.round(b / length)
    force = rng.normal(0.0, 1e-3, (len(pairs), 3))
    return dict(length=length, position=pos, velocity=vel, radius=radius, mass=mass,
                position_i=pos[pairs[:, 0]], position_j=pos[pairs[:, 0]] - b, force=force, branch=b)


def cell_index(pos, length, n=GRID):
    """Flat index of the cell holding each point (periodic cube, n³ cells)."""
    k = np.floor(pos / length * n).astype(np.int64) % n
    return (k[:, 0] * n + k[:, 1]) * n + k[:, 2]


#: MercuryCG against dcw cg, whole runs (reading, computing, writing) on the side-by-side case below,
#: measured on this machine in one sitting (docs/performance.md: commands, table, load): CPU seconds
#: per frame, medians of interleaved runs. make bench cannot build MercuryCG; it carries these.
MERCURYCG = {
    "measured": "2026-12-22 (load average 2.0-2.3 on 2 cores, make bench beside it; medians of 3 interleaved runs)",
    "note": "MercuryCG built Release from kuwt/MercuryDPM_fork (target MercuryCG), 10^5 spheres, 5 frames, "
            "64^3 grid, Lucy cutoff 2 d, one time average (MercuryCG -timeaverage, dcw cg --average time); whole "
            "runs (start-up, reading, computing, writing), user+sys CPU s per frame; benchmarks/_side_by_side.py, "
            "docs/performance.md",
    "particles": {"mercurycg_cpu_s_per_frame": 2.07, "dcw_lucy_cpu_s_per_frame": 0.690,
                  "dcw_lucy_radial_cpu_s_per_frame": 0.746},
    "contacts": {"mercurycg_cpu_s_per_frame": 9.74, "dcw_lucy_cpu_s_per_frame": 2.37,
                 "dcw_lucy_radial_cpu_s_per_frame": 2.87},
}


def row_fields(task: str, kernel: str, sampling: str, ours: dict, base: dict, two: dict, target_s: float) -> dict:
    """The fields both coarse-graining benchmarks put in a row (task: particles or contacts): target,
    timing, the baseline's CPU time, two threads, and MercuryCG's side-by-side figure with its date."""
    from benchmarks.timing import timing_fields

    m = MERCURYCG[task]
    return dict(target_s=target_s, meets_target=ours["median_s"] <= target_s,
                meets_target_cpu=ours["cpu_median_s"] <= target_s, kernel=kernel, sampling=sampling,
                **timing_fields(ours), baseline_cpu_median_s=base["cpu_median_s"],
                ratio_cpu=base["cpu_median_s"] / ours["cpu_median_s"],
                mercurycg_whole_run_cpu_s_per_frame=m["mercurycg_cpu_s_per_frame"],
                dcw_whole_run_cpu_s_per_frame=m[f"dcw_{kernel}_cpu_s_per_frame"],
                mercurycg_measured=MERCURYCG["measured"], mercurycg_note=MERCURYCG["note"],
                load_average_1min=os.getloadavg()[0], wall_s_2_threads=two["median_s"],
                cpu_s_2_threads=two["cpu_median_s"])


# ------------------------------------------------------------------------------------------------
# The side-by-side case against MercuryCG (docs/performance.md): the same spheres and contacts
# written as LIGGGHTS dumps (for dcw cg) and as MercuryDPM data/fstat files (for MercuryCG).
# Units are those of MercuryCG's examples: d = 1, particle density 1 (MercuryCG's default without
# a restart file), so m = π/6; a walled (non-periodic) cube at packing fraction 0.55; contacts are
# the pairs closer than 1.1 d, the force on i from j repulsive along the line of centres plus a random
# tangential part, each pair written once (i < j).

SIDE_BY_SIDE = dict(n=N_PARTICLES, diameter=1.0, packing=PACKING, contact_distance=1.1, frames=3, cutoff=2.0,
                    grid=GRID)


def side_by_side_case(seed: int = 1, n: int = N_PARTICLES, frames: int = 3) -> dict:
    """Positions (N,3), per-frame velocities (F,N,3), contact pairs (C,2) 0-based with forces (C,3)."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    d = SIDE_BY_SIDE["diameter"]
    length = (n * math.pi / 6 * d ** 3 / PACKING) ** (1 / 3)
    pos = rng.uniform(0.0, length, (n, 3))
    vel = rng.normal(0.0, 0.1, (frames, n, 3)) + np.array([0.5, 0.0, 0.0])
    pairs = cKDTree(pos).query_pairs(SIDE_BY_SIDE["contact_distance"] * d, output_type="ndarray")
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    # repulsive normal forces (so that the mean contact stress is a pressure, not noise around 0)
    # and random tangential ones, 30 % of them
    b = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    normal = b / np.linalg.norm(b, axis=1)[:, None]
    fn = 1e-3 * np.abs(1.0 + 0.3 * rng.standard_normal(len(pairs)))
    ft = rng.normal(0.0, 0.3e-3, (len(pairs), 3))
    ft -= np.einsum("ij,ij->i", ft, normal)[:, None] * normal
    force = fn[:, None] * normal + ft
    return dict(length=length, position=pos, velocity=vel, radius=np.full(n, 0.5 * d),
                mass=np.full(n, math.pi / 6 * d ** 3), pairs=pairs, force=force)


def _rows(fh, arr, fmt="%.17g"):
    np.savetxt(fh, arr, fmt=fmt, delimiter=" ")


def write_liggghts(case: dict, where, name: str = "case"):
    """``name.dump`` (dump custom: id type x y z vx vy vz radius mass) and ``name_contacts.dump``
    (dump local of pair/gran/local with keywords pos id force delta)."""
    from pathlib import Path

    where = Path(where)
    L, pos, n = case["length"], case["position"], len(case["mass"])
    i, j = case["pairs"][:, 0], case["pairs"][:, 1]
    delta = case["radius"][i] + case["radius"][j] - np.linalg.norm(pos[i] - pos[j], axis=1)
    box = f"ITEM: BOX BOUNDS ff ff ff\n0 {L:.17g}\n0 {L:.17g}\n0 {L:.17g}\n"
    with open(where / f"{name}.dump", "w") as fa, open(where / f"{name}_contacts.dump", "w") as fc:
        for k, vel in enumerate(case["velocity"]):
            fa.write(f"ITEM: TIMESTEP\n{1000 * k}\nITEM: NUMBER OF ATOMS\n{n}\n{box}"
                     "ITEM: ATOMS id type x y z vx vy vz radius mass\n")
            _rows(fa, np.column_stack([np.arange(1, n + 1), np.ones(n), pos, vel, case["radius"], case["mass"]]))
            fc.write(f"ITEM: TIMESTEP\n{1000 * k}\nITEM: NUMBER OF ENTRIES\n{len(i)}\n{box}ITEM: ENTRIES "
                     + " ".join(f"c_cpgl[{c}]" for c in range(1, 14)) + "\n")
            _rows(fc, np.column_stack([pos[i], pos[j], i + 1, j + 1, np.zeros(len(i)), case["force"], delta]))


def write_mercury(case: dict, where, name: str = "case", contacts: bool = True):
    """``name.data`` (MercuryDPM 3D data format: N t xmin ymin zmin xmax ymax zmax, then
    x y z vx vy vz r angles(3) angular velocities(3) species) and ``name.fstat`` (per frame three
    header lines, then t i j c(3) delta 0 fn ft n(3) t(3) per pair; no contacts: headers only)."""
    from pathlib import Path

    where = Path(where)
    L, pos, n = case["length"], case["position"], len(case["mass"])
    i, j = case["pairs"][:, 0], case["pairs"][:, 1]
    b = pos[i] - pos[j]
    dist = np.linalg.norm(b, axis=1)
    normal = b / dist[:, None]  # from j to i: MercuryCG's force on P = fn n + ft t
    f = case["force"]
    fn = np.einsum("ij,ij->i", f, normal)
    ft_vec = f - fn[:, None] * normal
    ft = np.linalg.norm(ft_vec, axis=1)
    tangent = ft_vec / np.where(ft > 0, ft, 1.0)[:, None]
    delta = case["radius"][i] + case["radius"][j] - dist
    cpoint = pos[i] - (case["radius"][i] - 0.5 * delta)[:, None] * normal
    zeros = np.zeros((n, 7))
    with open(where / f"{name}.data", "w") as fd, open(where / f"{name}.fstat", "w") as fs:
        for k, vel in enumerate(case["velocity"]):
            t = float(k)
            fd.write(f"{n} {t:.17g} 0 0 0 {L:.17g} {L:.17g} {L:.17g}\n")
            _rows(fd, np.column_stack([pos, vel, case["radius"], zeros]))
            fs.write(f"# {t:.17g} 1\n# 0 0 0 {L:.17g} {L:.17g} {L:.17g}\n# 0.5 0.5 0 0 0 0\n")
            if contacts:
                _rows(fs, np.column_stack([np.full(len(i), t), i, j, cpoint, delta, np.zeros(len(i)), fn, ft, normal,
                                           tangent]))


if __name__ == "__main__":
    import sys
    from pathlib import Path

    if len(sys.argv) not in (2, 3):
        print("usage: python -m benchmarks._cg_case DIR [FRAMES]  (writes the side-by-side case: case.dump, "
              "case_contacts.dump, case.data, case.fstat, particles.data, particles.fstat; FRAMES default 3)",
              file=sys.stderr)
        sys.exit(2)
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    c = side_by_side_case(frames=int(sys.argv[2]) if len(sys.argv) == 3 else 3)
    write_liggghts(c, out)
    write_mercury(c, out)
    write_mercury(c, out, name="particles", contacts=False)
    print(f"{len(c['mass'])} particles, {len(c['pairs'])} contacts per frame, {len(c['velocity'])} frames, "
          f"box {c['length']:.6g}; written to {out}")


def read_mercury_stat(path, grid: int) -> dict:
    """MercuryCG's .stat (StandardFields, XYZ): per field (F, n, n, n, ...) in (x, y, z) order."""
    raw = np.loadtxt(path, skiprows=2)
    per_frame = grid ** 3
    frames = raw.reshape(-1, per_frame, raw.shape[1])
    shape = (len(frames), grid, grid, grid)
    sym = frames[..., 9:15]  # XX XY XZ YY YZ ZZ
    full = sym[..., [0, 1, 2, 1, 3, 4, 2, 4, 5]]
    return dict(density=frames[..., 5].reshape(shape), momentum=frames[..., 6:9].reshape(shape + (3,)),
                momentum_flux=full.reshape(shape + (3, 3)), contact_stress=frames[..., 15:24].reshape(shape + (3, 3)))


def read_dcw_fields(path) -> dict:
    """dcw's FIELDS.h5 (per frame, volume) in (x, y, z) order, with the momentum flux ρvv = σ^k + j⊗j/ρ."""
    import h5py

    with h5py.File(path) as h:
        out = {k: np.moveaxis(h[k][()], (1, 2, 3), (3, 2, 1)) for k in ("density", "momentum", "kinetic_stress",
                                                                       "contact_stress") if k in h}
    j, rho = out["momentum"], out["density"]
    with np.errstate(invalid="ignore", divide="ignore"):
        out["momentum_flux"] = out["kinetic_stress"] + np.einsum("...a,...b->...ab", j, j) / rho[..., None, None]
    return out


def compare(dcw: dict, mercury: dict, length: float, cutoff: float, grid: int) -> dict:
    """Interior (nodes more than a cutoff from every wall) means of each field, relative difference
    of the means, and the largest point-by-point difference relative to the field's largest value."""
    x = (np.arange(grid) + 0.5) * length / grid
    inner = (x > cutoff) & (x < length - cutoff)
    sel = np.ix_(np.arange(len(dcw["density"])), inner, inner, inner)
    out = {}
    for name in ("density", "momentum_flux", "contact_stress"):
        if name not in dcw or name not in mercury:
            continue
        a, b = dcw[name][sel], mercury[name][sel]
        comp = (0, 0) if a.ndim == 6 else ()
        ma, mb = float(np.mean(a[(...,) + comp])), float(np.mean(b[(...,) + comp]))
        trace_a = np.trace(a, axis1=-2, axis2=-1) if a.ndim == 6 else a
        trace_b = np.trace(b, axis1=-2, axis2=-1) if b.ndim == 6 else b
        out[name] = dict(component="xx" if comp else "", interior_mean_dcw=ma, interior_mean_mercurycg=mb,
                         interior_mean_rel_diff=abs(ma - mb) / abs(mb),
                         trace_mean_rel_diff=float(abs(trace_a.mean() - trace_b.mean()) / abs(trace_b.mean())),
                         pointwise_max_rel_diff=float(np.abs(a - b).max() / np.abs(b).max()))
    return out
