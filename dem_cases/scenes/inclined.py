"""Scene ``inclined``: flow down a rough inclined plane (paper Section 6, (32)-(38)).

Coordinates: x downslope and y across (both periodic), z normal to the plane (the paper's y).

* **Base** (type 2, frozen): a random packing of base grains of diameter ``base_size_ratio`` x d
  (d the flowing grains' nominal diameter), about two grain layers deep, cut out of a dense random
  packing poured for the purpose (:func:`dem_cases.packing.pour`; the layer that formed against the
  pour's flat floor is discarded, because it orders). Its surface — the mean height of its upper
  envelope — is at z = 0 (scene attribute ``base_surface_z``). Random in the plane: its in-plane
  structure factor near 2 pi / d_base is of order 1, not of order N as for a lattice. The base
  grain size relative to the flowing grains sets the roughness, as in the chute-flow literature
  (equal sizes, ratio 1, is the usual rough base).
* **Bed** (type 1): the particles of ``depth`` at the material's packing fraction, placed at random
  (:func:`dem_cases.packing.random_gas`, packing fraction 0.3) in a column above the base and poured
  onto it under normal gravity during ``settle_time`` — a random poured bed, never a lattice. The
  last quarter of the settling adds a viscous damping (velocities e-fold 5 times over it), so the
  bed starts the production at rest.
* A frictionless lid (type 3) sits 10 d above the top of the initial column.

Production: gravity g (sin theta, 0, -cos theta) for ``duration``. Base-base pairs are excluded
from the neighbour lists (both frozen: their forces would be computed and thrown away).

A paper-fidelity material (no Coulomb friction) flows at far smaller angles than glass: the
default ``theta_deg`` is per material (see :data:`DEFAULT_THETA_DEG`); a sweep finds the window.
Monitored for the steady state: kinetic energy, mean downslope velocity of the flowing particles
(the flux per unit depth), and the downslope force on the base.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem_cases import packing
from dem_cases.errors import DemInputError
from dem_cases.liggghts_input import contact_lines, integrator, model_args
from dem_cases.scenes import base
from dem_cases.scenes.base import G, Prepared, Scene, SceneParams, param

#: Default inclination (deg) by contact model family: frictional (Coulomb) vs. the paper's
#: viscous-only tangential law. The frictional value dates from the lattice base; on the random
#: base (docs/chute.md, bed 10 d, 2.5 s) 22 deg lies at the lower edge of the window: chute.toml
#: stops there and is steady at 24-26 deg, glass.toml stops at 22, is steady at 23 and accelerates
#: at 24 deg. The paper material crept steadily at 12-16 deg (small box) on the lattice base; on the
#: random base its creep at 14 deg still decays after 0.6 s.
DEFAULT_THETA_DEG = {"frictional": 22.0, "paper": 14.0}
#: Packing fraction of the random column the bed is poured from (random placement jams near 0.38).
GAS_FRACTION = 0.3
#: Fraction of the settling time with an extra viscous damping (the end of it).
QUENCH_FRACTION = 0.25
#: Depth of the base packing poured before its floor layer is discarded, in base-grain diameters.
BASE_POUR_DEPTH = 3.0


def random_base(rng: np.random.Generator, box_xy, d_base: float) -> tuple[np.ndarray, float, float]:
    """Frozen base grains (positions (N, 3), m) of diameter ``d_base`` (m) for the periodic cell
    ``box_xy`` (m): a dense random packing poured BASE_POUR_DEPTH grains deep, without the layer that
    formed on the pour's flat floor (it orders: its in-plane structure factor reached 0.7 N in trials),
    shifted so that its surface (the mean of its upper envelope on a d_base grid) is at z = 0.

    Also returns the surface height (m, 0 up to round-off) and the envelope's rms roughness (m)."""
    box_xy = np.asarray(box_xy, float)
    n = max(1, int(round(0.6 * box_xy[0] * box_xy[1] * BASE_POUR_DEPTH * d_base / (math.pi * d_base**3 / 6))))
    pos = packing.pour(np.full(n, 0.5 * d_base), box_xy, 0.0, rng)
    pos = pos[pos[:, 2] > 0.75 * d_base]  # floor-layer centres sit at 0.5 d_base
    top = packing.packing_top(pos, np.full(len(pos), 0.5 * d_base), box_xy, d_base)
    surface = float(np.mean(top))
    pos[:, 2] -= surface
    return pos, float(np.mean(top - surface)), float(np.std(top))


@dataclass(frozen=True)
class Params(SceneParams):
    theta_deg: float = param(22.0, "deg", lo=0.0, hi=90.0, lo_open=False, hi_open=True,
                             help="inclination; default per material (frictional 22, paper family 14)")
    depth: float = param(0.01, "m", lo=0.0, lo_open=True, help="flowing layer thickness at packing_fraction")
    length: float = param(0.02, "m", lo=0.0, lo_open=True, help="periodic box length along x (downslope)")
    width: float = param(0.02, "m", lo=0.0, lo_open=True, help="periodic box width along y")
    settle_time: float = param(0.1, "s", lo=0.0, lo_open=False,
                               help="pouring the random bed onto the base under normal gravity, and settling")
    base_size_ratio: float = param(1.0, "", lo=0.5, hi=2.0,
                                       help="base roughness: diameter of the frozen random base's grains / d "
                                            "(1: as rough as the bed, the usual chute-flow base)")


class Inclined(Scene):
    name = "inclined"
    Params = Params
    after_preparation = Scene.after_preparation | {"theta_deg"}
    # a sweep over theta may start each angle from the steady flow of a neighbouring one
    continuable = True
    summary = "rough inclined plane, periodic x,y, tilted gravity (Section 6)"
    sizes = {
        "small": dict(depth=0.008, length=0.016, width=0.012, settle_time=0.1, duration=0.05, n_frames=5),
        "demo": dict(depth=0.02, length=0.04, width=0.02, settle_time=0.25, duration=1.0, n_frames=50),
        "paper": dict(depth=0.04, length=0.08, width=0.04, settle_time=0.4, duration=5.0, n_frames=200),
    }

    def material_defaults(self, material, size):
        family = "paper" if material.contact.in_paper_family else "frictional"
        return {"theta_deg": DEFAULT_THETA_DEG[family]}

    def particle_count(self, p, material):
        """The flowing grains of the bed and the base grains under it (an estimate before any is placed)."""
        d = material.particles.diameter
        flowing = material.particles.packing_fraction * p.length * p.width * p.depth / material.particles.volume
        return flowing + max(3.0, p.length / d) * max(3.0, p.width / d)

    def impact_speed(self, p, material):
        # free fall from the top of the initial column (twice the depth at GAS_FRACTION = 0.3), at least 0.5 m/s
        return max(0.5, math.sqrt(2.0 * G * 2.0 * p.depth))

    def prepare(self, p: Params, material, workdir):
        rng = np.random.default_rng(p.seed)
        d = material.particles.diameter
        dmax = base.max_diameter(material)
        for key in ("length", "width"):
            base.require_diameters(key, getattr(p, key), 3, dmax, " for a periodic box")
        hi_xy = np.array([p.length, p.width])
        d_base = p.base_size_ratio * d
        for key in ("length", "width"):
            base.require_diameters(key, getattr(p, key), 2, d_base, ", here of the base grains (base_size_ratio x d)")
        base_pos, surface, roughness = random_base(rng, hi_xy, d_base)
        # flowing layer: a random gas above the base, poured onto it by gravity in the settling stage
        n_flow = int(round(material.particles.packing_fraction * p.length * p.width * p.depth
                           / material.particles.volume))
        if n_flow < 1:
            raise DemInputError(f"depth = {p.depth} m holds no particle")
        diam_flow = base.diameters(rng, n_flow, material)
        z0 = float(np.max(base_pos[:, 2])) + 0.5 * d_base + 0.05 * d
        top = z0 + material.particles.packing_fraction * p.depth / GAS_FRACTION
        flow_pos = packing.random_gas(0.5 * diam_flow, hi_xy, z0, top, rng)
        lo = np.array([0.0, 0.0, float(np.min(base_pos[:, 2])) - d_base])
        lid = top + 10 * d
        hi = np.array([p.length, p.width, lid + d])
        pos = np.vstack([flow_pos, base_pos])
        types = np.r_[np.ones(n_flow, int), np.full(len(base_pos), 2)]
        diam = np.r_[diam_flow, np.full(len(base_pos), d_base)]
        base.write_data(workdir / "particles.data", lo, hi, 3, types, diam, material.particles.density,
                        pos, "dcw inclined")
        dt = p.timestep
        settle = base.steps_for(p.settle_time, dt) if p.settle_time > 0 else 0
        # the last QUENCH_FRACTION of the settling adds a viscous damping (e-folding in a fifth of
        # it): a poured bed of soft, polydisperse grains keeps rattling for long otherwise
        quench = int(round(QUENCH_FRACTION * settle))
        mean_mass = float(np.mean(material.particles.density * math.pi * diam_flow**3 / 6))
        quench_gamma = mean_mass / (0.2 * max(quench, 1) * dt)  # N s/m
        every, prod = base.dump_interval(base.steps_for(p.duration, dt), p.n_frames)
        thermo_every = max(1, prod // 200)
        thermo = [("v_vx", "flux_velocity", "m/s"), ("f_fr[1]", "base_force_x", "N"),
                  ("f_fr[2]", "base_force_y", "N"), ("f_fr[3]", "base_force_z", "N")]
        th = math.radians(p.theta_deg)
        mass_flow = float(np.sum(material.particles.density * math.pi * diam[:n_flow] ** 3 / 6))
        ctx = dict(
            data_file="particles.data", skin=0.2 * dmax, contact=contact_lines(material, ("particle", "wall", "frictionless")),
            model=model_args(material), timestep=dt, lid_z=lid, integrator=integrator(material, "flow"),
            g=G, gx=math.sin(th), gz=-math.cos(th), pour_steps=settle - quench, quench_steps=quench,
            quench_gamma=quench_gamma, production_steps=prod,
            prep_thermo="\n".join(base.thermo_lines(max(1, settle // 20 or 1), [])),
            output=base.output_block(material, every, thermo_every, thermo, False, walls=("lid",)),
            restart=base.restart_line(prod), final_state=base.final_state_block(False, base.restart_line(prod)),
        )
        return Prepared(
            context=ctx, box_lo=lo, box_hi=hi, periodic=np.array([True, True, False]),
            total_steps=settle + prod, production_steps=prod, dump_every=every, thermo=thermo,
            steady_series={"ke": "ke", "flux_velocity": "flux_velocity", "base_force_x": "base_force_x"},
            ke_ref=0.5 * mass_flow * G * d, roles=("particle", "wall", "frictionless"),
            attrs=dict(n_flow=n_flow, n_base=len(base_pos), gravity=[G * math.sin(th), 0.0, -G * math.cos(th)],
                       lid_z=lid, flowing_type=1, base_type=2, base_diameter=d_base,
                       base_surface_z=surface, base_roughness_rms=roughness),
            impact_speed=self.impact_speed(p, material),
        )


SCENE = Inclined()
