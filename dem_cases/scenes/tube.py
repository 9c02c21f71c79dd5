"""Scene ``tube``: granular flow in a vertical cylinder, periodic along the axis (paper Section 5).

The cylinder of ``radius`` (m) is the z axis; the box is periodic along z with period ``length``
(m); gravity is -z in production. The wall is an STL mesh (``wall = "mesh"``, a regular polygon
of ``n_facets`` sides with its vertices on the circle of ``radius``) so that
LIGGGHTS records the wall contacts (``compute wall/gran/local``) and the total wall force
(``fix mesh/surface/stress``), or the ``zcylinder`` primitive (no per-contact wall data). The
wall law is the material's ``[wall]`` table (type 2).

Preparation: the particles start at rest on a loose lattice in a longer tube and are compressed
along the axis (``fix deform`` of the periodic z, ``zcylinder`` wall of the polygon's inscribed
radius, no gravity) to ``length`` during ``settle_time``, which gives ``packing_fraction``.
The default 0.62 keeps persistent wall contacts: with the paper material the column then slides
at a terminal velocity set by the viscous wall law (measured, radius 4 d, 0.5 s: -2.12 cm/s from
0.05 s on, 0.8 % of wall contacts at the Coulomb cap, verdict steady). At 0.58 (radius 5 d, demo)
the column held about -0.19 m/s for 0.2 s, then 94 % of the wall contacts slid at the cap and it
accelerated; at 0.5 the loose column hardly touches the wall and accelerates. Long periodic tubes develop density waves: the store holds
the axial number density per frame (``profiles/axial_number_density``, bins of about 2 d).
Monitored for the steady state: kinetic energy, mean axial velocity, axial wall force (mesh).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem_cases.errors import DemInputError
from dem_cases.liggghts_input import contact_lines, integrator, model_args
from dem_cases.scenes import base
from dem_cases.scenes.base import G, Prepared, Scene, SceneParams, param


@dataclass(frozen=True)
class Params(SceneParams):
    radius: float = param(0.006, "m", lo=0.0, lo_open=True, help="tube radius (wall mesh vertices on it)")
    length: float = param(0.02, "m", lo=0.0, lo_open=True, help="periodic length along the axis")
    packing_fraction: float = param(0.62, "", lo=0.0, hi=0.74, lo_open=True,
                                    help="solid fraction of the tube volume after the axial compression")
    wall: str = param("mesh", choices=("mesh", "zcylinder"), help="STL mesh (wall contacts recorded) or primitive")
    n_facets: int = param(48, "", lo=8, hi=2000, help="sides of the mesh polygon")
    settle_time: float = param(0.02, "s", lo=0.0, lo_open=True, help="axial compression without gravity")


class Tube(Scene):
    name = "tube"
    Params = Params
    # (not the wall: the preparation's confining cylinder is the mesh polygon's inscribed one)
    summary = "vertical cylinder (STL mesh or zcylinder), periodic axis, gravity (Section 5)"
    # the axial compression ends with the grains moving (0.4 m/s rms for the paper material, small)
    preparation_ends_at_rest = False
    sizes = {
        "small": dict(radius=0.006, length=0.016, duration=0.03, n_frames=4),
        "demo": dict(radius=0.01, length=0.06, duration=0.5, n_frames=50),
        "paper": dict(radius=0.02, length=0.2, duration=2.0, n_frames=200),
    }

    def impact_speed(self, p, material):
        return max(0.5, math.sqrt(2.0 * G * 2.0 * p.radius))

    def particle_count(self, p, material):
        return p.packing_fraction * math.pi * p.radius**2 * p.length / material.particles.volume

    def prepare(self, p: Params, material, workdir):
        rng = np.random.default_rng(p.seed)
        d = material.particles.diameter
        dmax = base.max_diameter(material)
        base.require_diameters("radius", p.radius, 1.5, dmax)
        base.require_diameters("length", p.length, 3, dmax)
        n = int(round(p.packing_fraction * math.pi * p.radius**2 * p.length / material.particles.volume))
        if n < 1:
            raise DemInputError("the tube holds no particle at this packing_fraction")
        a = 1.05 * dmax
        # inscribed radius of the polygon, minus a particle radius
        r_in = p.radius * math.cos(math.pi / p.n_facets) if p.wall == "mesh" else p.radius
        r_max = r_in - 0.5 * dmax - 0.02 * d
        layer = base.lattice([-p.radius, -p.radius, 0.0], [p.radius, p.radius, a * 1.0000001], a)
        layer = layer[np.hypot(layer[:, 0], layer[:, 1]) <= r_max]
        if len(layer) == 0:
            raise DemInputError(f"radius = {p.radius} m: no particle fits")
        n_layers = math.ceil(n / len(layer))
        length0 = max(p.length, n_layers * a)
        pts = np.concatenate([layer + [0.0, 0.0, k * a] for k in range(n_layers)])[:n]
        pts = pts[np.argsort(pts[:, 2], kind="stable")]
        pts[:, :2] += rng.uniform(-0.01 * d, 0.01 * d, (n, 2))
        margin = d
        lo = np.array([-p.radius - margin, -p.radius - margin, 0.0])
        hi = np.array([p.radius + margin, p.radius + margin, p.length])
        hi0 = np.array([hi[0], hi[1], length0])
        diam = base.diameters(rng, n, material)
        base.write_data(workdir / "particles.data", lo, hi0, 2, np.ones(n, int), diam, material.particles.density,
                        pts, "dcw tube")
        if p.wall == "mesh":
            base.write_stl(workdir / "tube.stl", cylinder_triangles(p.radius, 0.0, p.length, p.n_facets), "tube")
        dt = p.timestep
        settle = base.steps_for(p.settle_time, dt)
        every, prod = base.dump_interval(base.steps_for(p.duration, dt), p.n_frames)
        thermo = [("v_vz", "flux_velocity", "m/s")]
        if p.wall == "mesh":
            thermo += [("f_cyl[1]", "wall_force_x", "N"), ("f_cyl[2]", "wall_force_y", "N"),
                       ("f_cyl[3]", "wall_force_z", "N")]
        mass = float(np.sum(material.particles.density * math.pi * diam**3 / 6))
        ctx = dict(data_file="particles.data", skin=0.2 * dmax, contact=contact_lines(material, ("particle", "wall")),
                   model=model_args(material), timestep=dt, wall=p.wall, mesh_file="tube.stl", radius=p.radius, r_in=r_in, length=p.length,
                   integrator=integrator(material), settle_steps=settle,
                   prep_thermo="\n".join(base.thermo_lines(max(1, settle // 20), [])),
                   g=G, production_steps=prod,
                   output=base.output_block(material, every, max(1, prod // 200), thermo, p.wall == "mesh", walls=("wall",)),
                   restart=base.restart_line(prod))
        nbins = max(4, int(p.length / (2 * d)))
        series = {"ke": "ke", "flux_velocity": "flux_velocity"}
        if p.wall == "mesh":
            series["wall_force_z"] = "wall_force_z"
        return Prepared(
            context=ctx, box_lo=lo, box_hi=hi, periodic=np.array([False, False, True]),
            total_steps=settle + prod, production_steps=prod, dump_every=every, thermo=thermo,
            steady_series=series, ke_ref=0.5 * mass * G * d, roles=("particle", "wall"),
            wall_contacts=p.wall == "mesh",
            attrs=dict(radius=p.radius, axis="z", wall=p.wall, n_facets=p.n_facets if p.wall == "mesh" else None,
                       inscribed_radius=r_in, initial_length=length0, gravity=[0.0, 0.0, -G], n_particles=n),
            profiles={"axial_number_density": dict(axis=2, edges=np.linspace(0.0, p.length, nbins + 1),
                                                   area=math.pi * p.radius**2)},
            impact_speed=self.impact_speed(p, material),
        )


def cylinder_triangles(radius: float, z0: float, z1: float, n: int) -> np.ndarray:
    """Triangles (2n, 3, 3) of an open cylinder (polygon of n sides, vertices on ``radius``), normals inward."""
    ang = 2 * np.pi * np.arange(n + 1) / n
    x, y = radius * np.cos(ang), radius * np.sin(ang)
    tris = []
    for i in range(n):
        a0 = (x[i], y[i], z0)
        a1 = (x[i + 1], y[i + 1], z0)
        b0 = (x[i], y[i], z1)
        b1 = (x[i + 1], y[i + 1], z1)
        tris.append((a0, b1, a1))  # inward normal (towards the axis)
        tris.append((a0, b0, b1))
    return np.asarray(tris, float)


SCENE = Tube()
