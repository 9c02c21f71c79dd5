"""Scene ``inclined``: flow down a rough inclined plane (paper Section 6, (32)-(38)).

Coordinates: x downslope and y across (both periodic), z normal to the plane (the paper's y).
The base is one frozen layer of type-2 particles (nominal diameter, square grid of spacing d with
random jitter ``base_roughness`` x d), the flowing layer (type 1) has the given ``depth`` at the
material's packing fraction. Preparation: settle ``settle_time`` under normal gravity; production:
gravity g (sin theta, 0, -cos theta) for ``duration``. A frictionless lid (type 3) sits high above.

A paper-fidelity material (no Coulomb friction) flows at far smaller angles than glass: the
default ``theta_deg`` is per material (see :data:`DEFAULT_THETA_DEG`); a sweep finds the window.
Monitored for the steady state: kinetic energy, mean downslope velocity of the flowing particles
(the flux per unit depth), and the downslope force on the base.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem_cases.errors import DemInputError
from dem_cases.liggghts_input import contact_lines, integrator, model_args
from dem_cases.scenes import base
from dem_cases.scenes.base import G, Prepared, Scene, SceneParams, param

#: Default inclination (deg) by contact model family: frictional (Coulomb) vs. the paper's
#: viscous-only tangential law. From the sweeps in README.md (DEM cases): glass (demo depth, 1 s)
#: stops at <= 21 deg and accelerates at >= 22 deg; the paper material creeps steadily at 12-16 deg
#: (small) and its demo at 14 deg reaches the steady state.
DEFAULT_THETA_DEG = {"frictional": 22.0, "paper": 14.0}


@dataclass(frozen=True)
class Params(SceneParams):
    theta_deg: float = param(22.0, "deg", lo=0.0, hi=90.0, lo_open=False, hi_open=True,
                             help="inclination; default per material (frictional 22, paper family 14)")
    depth: float = param(0.01, "m", lo=0.0, lo_open=True, help="flowing layer thickness at packing_fraction")
    length: float = param(0.02, "m", lo=0.0, lo_open=True, help="periodic box length along x (downslope)")
    width: float = param(0.02, "m", lo=0.0, lo_open=True, help="periodic box width along y")
    settle_time: float = param(0.05, "s", lo=0.0, lo_open=False, help="settling under normal gravity")
    base_roughness: float = param(0.2, "", lo=0.0, hi=0.5, help="base jitter amplitude / diameter")


class Inclined(Scene):
    name = "inclined"
    Params = Params
    summary = "rough inclined plane, periodic x,y, tilted gravity (Section 6)"
    sizes = {
        "small": dict(depth=0.008, length=0.016, width=0.012, settle_time=0.04, duration=0.05, n_frames=5),
        "demo": dict(depth=0.02, length=0.04, width=0.02, settle_time=0.15, duration=1.0, n_frames=50),
        "paper": dict(depth=0.04, length=0.08, width=0.04, settle_time=0.3, duration=5.0, n_frames=200),
    }

    def material_defaults(self, material, size):
        family = "paper" if material.contact.in_paper_family else "frictional"
        return {"theta_deg": DEFAULT_THETA_DEG[family]}

    def impact_speed(self, p, material):
        # free fall from the top of the initial lattice, at least 0.5 m/s
        return max(0.5, math.sqrt(2.0 * G * 2.0 * p.depth))

    def prepare(self, p: Params, material, workdir):
        rng = np.random.default_rng(p.seed)
        d = material.particles.diameter
        dmax = base.max_diameter(material)
        for key in ("length", "width"):
            base.require_diameters(key, getattr(p, key), 3, dmax, " for a periodic box")
        lo = np.array([0.0, 0.0, -d])
        # base: square grid of spacing d, jittered
        nx, ny = max(3, int(p.length / d)), max(3, int(p.width / d))
        hi_xy = np.array([p.length, p.width])
        gx = (np.arange(nx) + 0.5) * p.length / nx
        gy = (np.arange(ny) + 0.5) * p.width / ny
        bx, by = np.meshgrid(gx, gy, indexing="ij")
        j = p.base_roughness * d
        base_pos = np.stack([bx.ravel() + rng.uniform(-j, j, bx.size) * 0.5,
                             by.ravel() + rng.uniform(-j, j, bx.size) * 0.5,
                             rng.uniform(-j, j, bx.size)], axis=1)
        # flowing layer
        n_flow = int(round(material.particles.packing_fraction * p.length * p.width * p.depth
                           / material.particles.volume))
        if n_flow < 1:
            raise DemInputError(f"depth = {p.depth} m holds no particle")
        a = 1.05 * dmax
        per_layer = int(p.length / a) * int(p.width / a)
        layers = math.ceil(n_flow / per_layer)
        z0 = 0.5 * d + 0.5 * dmax + 0.05 * d
        top = z0 + layers * a
        flow_pos = base.lattice([0.0, 0.0, z0], [p.length, p.width, top + 1e-12], a, n_flow, rng, 0.02 * d)
        lid = top + 10 * d
        hi = np.array([p.length, p.width, lid + d])
        pos = np.vstack([flow_pos, base_pos])
        types = np.r_[np.ones(n_flow, int), np.full(len(base_pos), 2)]
        diam = np.r_[base.diameters(rng, n_flow, material), np.full(len(base_pos), d)]
        base.write_data(workdir / "particles.data", lo, hi, 3, types, diam, material.particles.density,
                        pos, "dcw inclined")
        dt = p.timestep
        settle = base.steps_for(p.settle_time, dt) if p.settle_time > 0 else 0
        every, prod = base.dump_interval(base.steps_for(p.duration, dt), p.n_frames)
        thermo_every = max(1, prod // 200)
        thermo = [("v_vx", "flux_velocity", "m/s"), ("f_fr[1]", "base_force_x", "N"),
                  ("f_fr[2]", "base_force_y", "N"), ("f_fr[3]", "base_force_z", "N")]
        th = math.radians(p.theta_deg)
        mass_flow = float(np.sum(material.particles.density * math.pi * diam[:n_flow] ** 3 / 6))
        ctx = dict(
            data_file="particles.data", skin=0.2 * dmax, contact=contact_lines(material, ("particle", "wall", "frictionless")),
            model=model_args(material), timestep=dt, lid_z=lid, integrator=integrator(material, "flow"),
            g=G, gx=math.sin(th), gz=-math.cos(th), settle_steps=settle, production_steps=prod,
            prep_thermo="\n".join(base.thermo_lines(max(1, settle // 20 or 1), [])),
            output=base.output_block(material, every, thermo_every, thermo, False),
            restart=base.restart_line(prod),
        )
        return Prepared(
            context=ctx, box_lo=lo, box_hi=hi, periodic=np.array([True, True, False]),
            total_steps=settle + prod, production_steps=prod, dump_every=every, thermo=thermo,
            steady_series={"ke": "ke", "flux_velocity": "flux_velocity", "base_force_x": "base_force_x"},
            ke_ref=0.5 * mass_flow * G * d, roles=("particle", "wall", "frictionless"),
            attrs=dict(n_flow=n_flow, n_base=len(base_pos), gravity=[G * math.sin(th), 0.0, -G * math.cos(th)],
                       lid_z=lid, flowing_type=1, base_type=2),
            impact_speed=self.impact_speed(p, material),
        )


SCENE = Inclined()
