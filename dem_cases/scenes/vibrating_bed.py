"""Scene ``vibrating_bed``: a granular bed in a container vibrated vertically (paper Section 7).

The container (bottom z = 0 and side walls x = +-width/2, one STL mesh of type 2 with the
material's ``[wall]`` law) moves as z_c(t) = a sin(w t) from the start of production, with
w = 2 pi ``frequency`` and a = ``gamma`` g / w^2, so that Gamma = a w^2 / g is the parameter
(``gamma`` > 1 by default: the bed takes off). LIGGGHTS' ``move/mesh wiggle`` integrates the mesh
velocity with explicit Euler, so the actual position drifts slightly from a sin(w t); the store
holds the prescribed ``container/displacement``.

``geometry = "quasi2d"`` (default): one layer of spheres between two frictionless planes
y = +-gap/2 (type 3, gap = 1.1 d_max), so masses are those of spheres (m = rho pi d^3 / 6);
vertical is z. ``geometry = "2d"``: LIGGGHTS ``dimension 2`` (plane x-y, vertical = y, z periodic,
``fix enforce2d``). In 2D LIGGGHTS takes the data file's density as an areal one, m = pi r^2 rho';
the scene writes rho' = 4 r rho / 3 per particle so that every mass is still the sphere's
rho pi d^3 / 6 (mass convention recorded as ``scene_attrs.mass_convention``). The contact laws are
the 3D ones (Hertz/Hooke of spheres) acting in the plane. Mesh walls abort silently in 2D with
LIGGGHTS 3.8, so the 2D container is a row and two columns of frozen type-2 particles (diameter
d, spacing d/2) moved exactly with ``fix move wiggle``; its contacts are particle pairs in
``contacts/`` and there is no ``wall_contacts``. In the store, the vertical axis is
``scene_attrs.vertical_axis`` (2 for quasi2d, 1 for 2d).

Preparation: ``layers`` rows of particles on a lattice settle for ``settle_time`` in the resting
container. Monitored: kinetic energy, the bed's centre of mass z (``bed_zcm``) and lowest point
(``bed_zmin``) -- the take-off gap is bed_zmin - r - z_c(t) -- and the container force.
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
    width: float = param(0.04, "m", lo=0.0, lo_open=True, help="container width 2 sigma (x)")
    layers: int = param(6, "", lo=1, hi=10000, help="rows of particles in the initial bed")
    gamma: float = param(2.5, "", lo=0.0, hi=50.0, lo_open=True, help="Gamma = a w^2 / g (> 1: take-off)")
    frequency: float = param(20.0, "Hz", lo=0.0, hi=10000.0, lo_open=True, help="f = w / (2 pi)")
    geometry: str = param("quasi2d", choices=("quasi2d", "2d"),
                          help="quasi2d: one layer of spheres between frictionless planes (vertical z); "
                               "2d: dimension 2 (vertical y), sphere masses kept")
    settle_time: float = param(0.05, "s", lo=0.0, lo_open=True, help="settling in the resting container")

    def check(self):
        # a stroke longer than the container is wide is no vibrated bed (and at f -> 0 it diverges)
        stroke = self.gamma * G / self.omega**2 if self.omega**2 > 0 else math.inf
        if not stroke <= self.width:
            raise DemInputError(f"the stroke a = gamma g / w^2 = {stroke:.3g} m (gamma = {self.gamma!r}, frequency = "
                                f"{self.frequency!r} Hz) exceeds width = {self.width!r} m; raise the frequency, "
                                f"lower gamma or widen the container")

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.frequency

    @property
    def amplitude(self) -> float:
        return self.gamma * G / self.omega**2


class VibratingBed(Scene):
    name = "vibrating_bed"
    Params = Params
    # (not gamma or frequency: the container and lid heights allow for the amplitude they give)
    summary = "quasi-2D bed in a container moving as a sin(w t), Gamma = a w^2/g (Section 7)"
    sizes = {
        "small": dict(width=0.03, layers=4, settle_time=0.04, duration=0.1, n_frames=8),
        "demo": dict(width=0.1, layers=15, settle_time=0.2, duration=6.0, n_frames=600),
        "paper": dict(width=0.2, layers=30, settle_time=0.4, duration=10.0, n_frames=1000),
    }

    def particle_count(self, p, material):
        # rows of width / (1.05 d_max) particles (prepare's lattice), plus the 2d container's frozen ones
        dmax = base.max_diameter(material)
        return p.width / (1.05 * dmax) * p.layers + (2 * p.width / material.particles.diameter if p.geometry == "2d" else 0)

    def impact_speed(self, p, material):
        # container speed a w plus free fall from the highest flight, relative: ~ 2 a w + sqrt(2 g h)
        return max(0.5, 3.0 * p.amplitude * p.omega)

    def prepare(self, p: Params, material, workdir):
        rng = np.random.default_rng(p.seed)
        d = material.particles.diameter
        dmax = base.max_diameter(material)
        base.require_diameters("width", p.width, 3, dmax)
        a = 1.05 * dmax
        half = 0.5 * p.width
        gap = 1.1 * dmax
        per_row = int((p.width - 0.1 * d) / a)
        n = per_row * p.layers
        xs = -half + 0.05 * d + a * (np.arange(per_row) + 0.5)
        two_d = p.geometry == "2d"
        pts = np.array([(x + rng.uniform(-0.01, 0.01) * d, 0.0 if two_d else rng.uniform(-0.02, 0.02) * d,
                         0.5 * a + 0.02 * d + k * a) for k in range(p.layers) for x in xs])
        if two_d:
            pts = pts[:, [0, 2, 1]]  # vertical is y
        bed_h = p.layers * a
        amp = p.amplitude
        # flight height of a particle leaving the plate at speed a w: (a w)^2 / (2 g)
        flight = (amp * p.omega) ** 2 / (2 * G)
        wall_h = bed_h + 4 * flight + 10 * d + amp
        lid = wall_h
        lo = np.array([-half - d, -0.5 * gap - d, -amp - 2 * d])
        hi = np.array([half + d, 0.5 * gap + d, lid + 2 * amp + 2 * d])
        diam = base.diameters(rng, n, material)
        rho = material.particles.density
        types = np.ones(n, int)
        n_wall = 0
        if two_d:
            lo = np.array([lo[0] - d, lo[2], -0.5 * dmax])
            hi = np.array([hi[0] + d, hi[2], 0.5 * dmax])
            # container of frozen particles (diameter d, spacing d/2): bottom row centred at y = -d/2,
            # side columns at x = +-(half + d/2), so the inner surfaces are y = 0 and x = +-half
            bx = np.arange(-half - 0.5 * d, half + 0.5 * d + 1e-12, 0.5 * d)
            sy = np.arange(0.0, wall_h + 1e-12, 0.5 * d)
            wall = np.concatenate([np.stack([bx, np.full_like(bx, -0.5 * d), 0 * bx], 1),
                                   np.stack([np.full_like(sy, -half - 0.5 * d), sy, 0 * sy], 1),
                                   np.stack([np.full_like(sy, half + 0.5 * d), sy, 0 * sy], 1)])
            n_wall = len(wall)
            pts = np.vstack([pts, wall])
            diam = np.r_[diam, np.full(n_wall, d)]
            types = np.r_[types, np.full(n_wall, 2)]
            # LIGGGHTS 2D mass is pi r^2 rho': rho' = 4 r rho / 3 keeps the sphere mass rho pi d^3 / 6
            rho = 4.0 * (0.5 * diam) * material.particles.density / 3.0
        base.write_data(workdir / "particles.data", lo, hi, 3, types, diam, rho, pts, "dcw vibrating_bed")
        if not two_d:
            base.write_stl(workdir / "container.stl", container_triangles(half, 0.5 * gap + 0.5 * d, wall_h),
                           "container")
        dt = p.timestep
        settle = base.steps_for(p.settle_time, dt)
        every, prod = base.dump_interval(base.steps_for(p.duration, dt), p.n_frames)
        up = "y" if two_d else "z"
        thermo = [("v_zcm", "bed_zcm", "m"), ("v_zmin", "bed_zmin", "m")]
        if two_d:
            thermo += [("f_fr[1]", "wall_force_x", "N"), ("f_fr[2]", "wall_force_vertical", "N")]
        else:
            thermo += [("f_box[1]", "wall_force_x", "N"), ("f_box[3]", "wall_force_vertical", "N")]
        mass = float(np.sum(material.particles.density * math.pi * diam[:n] ** 3 / 6))
        ctx = dict(data_file="particles.data", skin=0.2 * dmax,
                   contact=contact_lines(material, ("particle", "wall", "frictionless")), model=model_args(material),
                   timestep=dt, mesh_file="container.stl", half_gap=0.5 * gap, lid_z=lid,
                   integrator=integrator(material, "flow"), g=G, settle_steps=settle,
                   prep_thermo="\n".join(base.thermo_lines(max(1, settle // 20), [])),
                   amplitude=amp, period=1.0 / p.frequency, production_steps=prod, geometry=p.geometry, up=up,
                   boundary="f f p" if two_d else "f f f",
                   output=base.output_block(material, every, max(1, prod // 400), thermo, not two_d,
                                             walls=("lid",) if two_d else ("wall", "front", "back", "lid")),
                   restart=base.restart_line(prod))
        return Prepared(
            context=ctx, box_lo=lo, box_hi=hi, periodic=np.array([False, False, two_d]),
            total_steps=settle + prod, production_steps=prod, dump_every=every, thermo=thermo,
            steady_series={"ke": "ke", "bed_zcm": "bed_zcm"}, ke_ref=0.5 * mass * G * d,
            roles=("particle", "wall", "frictionless"), wall_contacts=not two_d,
            attrs=dict(gamma=p.gamma, amplitude=amp, omega=p.omega, frequency=p.frequency, geometry=p.geometry,
                       gap=gap, width=p.width, n_container_particles=n_wall, wall_height=wall_h, lid_z=lid, n_particles=n,
                       vertical_axis=1 if two_d else 2,
                       gravity=[0.0, -G, 0.0] if two_d else [0.0, 0.0, -G],
                       mass_convention=("2d: LIGGGHTS mass pi r^2 rho' with rho' = 4 r rho / 3 per particle, i.e. "
                                        "sphere masses rho pi d^3 / 6" if two_d else
                                        "quasi2d: spheres, m = rho pi d^3 / 6"),
                       container_motion="z_c = a sin(w t), t from the start of production (mesh wiggle, "
                                        "explicit Euler in LIGGGHTS)"),
            container=dict(amplitude=amp, omega=p.omega, axis=1 if two_d else 2, gamma=p.gamma),
            impact_speed=self.impact_speed(p, material),
        )


#: Longest to shortest side of a container triangle. LIGGGHTS refuses a mesh with a sliver triangle
#: ("minimum angle ... lower than the specified curvature": refused at 0.26 deg, accepted at 0.57 deg,
#: measured); a wall longer than this many times its depth is cut into panels (1.1 deg at worst). The
#: shipped sizes (aspect at most 32) keep their two triangles a face.
MAX_TRIANGLE_ASPECT = 50.0


def container_triangles(half_width: float, half_depth: float, height: float) -> np.ndarray:
    """Bottom (z = 0) and side walls (x = +-half_width) of the container, y in +-half_depth; a face
    longer than :data:`MAX_TRIANGLE_ASPECT` times its depth is cut into equal panels along its length."""
    x0, x1, y0, y1, h = -half_width, half_width, -half_depth, half_depth, height
    quads = [
        [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)],  # bottom
        [(x0, y0, 0), (x0, y1, 0), (x0, y1, h), (x0, y0, h)],  # left
        [(x1, y0, 0), (x1, y0, h), (x1, y1, h), (x1, y1, 0)],  # right
    ]
    tris = []
    for q in quads:
        tris += _panels(np.asarray(q, float))
    return np.asarray(tris, float)


def _panels(q: np.ndarray) -> list:
    """Two triangles (q0 q1 q2), (q0 q2 q3) per panel of quad ``q``, cut across its longer side pair."""
    side_a, side_b = np.linalg.norm(q[1] - q[0]), np.linalg.norm(q[3] - q[0])
    n = max(1, math.ceil(max(side_a, side_b) / min(side_a, side_b) / MAX_TRIANGLE_ASPECT))
    # exactly p at t = 0, r at t = 1, and p where p and r agree (a wall stays a plane): one panel is
    # the quad itself, bit for bit
    lerp = lambda p, r, t: r if t == 1.0 else p + t * (r - p)  # noqa: E731
    out = []
    for k in range(n):
        t0, t1 = k / n, (k + 1) / n
        if side_a >= side_b:  # cut q0-q1 and q3-q2
            a, b, c, d = lerp(q[0], q[1], t0), lerp(q[0], q[1], t1), lerp(q[3], q[2], t1), lerp(q[3], q[2], t0)
        else:  # cut q0-q3 and q1-q2
            a, b, c, d = lerp(q[0], q[3], t0), lerp(q[1], q[2], t0), lerp(q[1], q[2], t1), lerp(q[0], q[3], t1)
        out += [(a, b, c), (a, c, d)]
    return out


SCENE = VibratingBed()
