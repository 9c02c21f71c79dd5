"""Scene ``shear_wave``: a fully periodic cube without gravity or walls (the smeared continuum).

Preparation: ``n_particles`` spheres (the material's polydispersity, or ``DEFAULT_POLYDISPERSITY`` if it has none) on a loose simple-cubic
lattice are compressed with ``fix deform`` to ``packing_fraction`` in ``compress_time``, relaxed
for ``relax_time`` with an extra viscous damping, left ``relax_time``/2 without it, and brought to
rest. The final box is the cube [-L/2, L/2]^3 (its lower bound is not 0).

Production, ``driving``:

* ``"ringdown"`` (jammed packings, packing_fraction > 0.64): at t = 0 the velocity field is set
  to the mode  v_c = amplitude * sum_m sin(k_m (z - z_lo)),  k_m = 2 pi m / L,  with c = x
  (``transverse``) or z (``longitudinal``), the other components 0, and left to ring down. A
  jammed packing is an elastic solid: the modes oscillate while they decay; both are data.
* ``"body_force"`` (unjammed packings only, packing_fraction < 0.64): a steady body force per
  unit mass a_c = body_amplitude * cos(k z) (one mode) via ``fix addforce`` mass*a. The response is
  not Newtonian in general; an amplitude sweep (several runs) shows how it scales.

Thermo records per mode m the projections A_m = 2 <v_c sin(k_m (z - z_lo))> and
B_m = 2 <v_c cos(k_m (z - z_lo))> (m/s) at a high rate (``mode{m}_sin``, ``mode{m}_cos``).
0.64 (random close packing of frictionless spheres) is used as the jamming threshold for both
checks; a frictional packing may jam below it, which ``body_force`` does not detect.

Why 0.72 and polydispersity 0.3 by default: with the paper material (kn = 2000 N/m) and
polydispersity 0.1, packings at 0.68-0.70 of 1500-4000 particles kept releasing energy after
0.05-0.15 s of relaxation (rearrangements: the kinetic energy rose to 15-60x the imposed mode's);
at 0.72 the 343- and 1500-particle packings rang down cleanly but the 4000-particle one still
had bursts; with polydispersity 0.3 at 0.72 (4000 particles) the preparation ended at rest and
the mode rang down cleanly (mean overlap 2.3 % of d, max 9 %). The small size (343) with 0.3
needed relax_time 0.1 s (0.05 s left a burst of 3x the mode energy; 0.1 s: at rest, 2e-14 J). A material's own polydispersity
(glass: 0.1) is used as given: ``--set polydispersity=0.3`` for a clean ring-down. The store
records the kinetic energy at the end of the preparation (root attr ``preparation_final_ke_J``).
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

import numpy as np

from dem_cases.errors import DemInputError
from dem_cases.liggghts_input import contact_lines, integrator
from dem_cases.scenes import base
from dem_cases.scenes.base import Prepared, Scene, SceneParams, param
from dem_cases.timestep import timestep_limits

JAMMING_FRACTION = 0.64
#: The largest overlap of a jammed packing in units of its mean affine strain from jamming times d
#: (``ShearWave.max_overlap``): the paper material at 0.72 (demo size) had a mean overlap of 2.3 %
#: and a largest one of 9 % of d against an affine 3.85 %; 2.5 x 3.85 % = 9.6 %.
JAMMED_OVERLAP_FACTOR = 2.5
#: Longest interval (s) between samples of the mode projections (thermo).
THERMO_INTERVAL_S = 2.0e-5
#: Used when neither the material nor --set gives a polydispersity. Measured (paper material,
#: phi = 0.72, demo size, 4000 particles): with 0.1 the packing kept releasing energy (bursts up to
#: 6x the mode energy, preparation_final_ke 5 % of it); with 0.3 it came to rest (7e-12 J) and the
#: mode rang down cleanly. A monodisperse packing (0) never came to rest.
DEFAULT_POLYDISPERSITY = 0.3


@dataclass(frozen=True)
class Params(SceneParams):
    n_particles: int = param(400, "", lo=8, hi=10_000_000, help="number of particles")
    packing_fraction: float | None = param(None, "", lo=0.05, hi=0.74,
                                           help="target after compression; default 0.72 (ringdown), 0.5 (body_force)")
    driving: str = param("ringdown", choices=("ringdown", "body_force"), help="mode ring-down or cosine body force")
    polarization: str = param("transverse", choices=("transverse", "longitudinal"),
                              help="transverse: v_x(z); longitudinal: v_z(z)")
    modes: str = param("1,2,3", help="mode numbers m (comma-separated), k_m = 2 pi m / L")
    amplitude: float = param(0.005, "m/s", lo=0.0, lo_open=True, help="velocity amplitude of each mode (ringdown)")
    body_amplitude: float = param(1.0, "m/s^2", lo=0.0, lo_open=True, help="body force per mass A (body_force)")
    polydispersity: float | None = param(None, "", lo=0.0, hi=1.0, hi_open=True,
                                         help="diameter spread; default the material's, or 0.3 if it has none "
                                              "(narrow distributions keep rearranging; see the module)")
    compress_time: float = param(0.03, "s", lo=0.0, lo_open=True, help="compression to packing_fraction")
    relax_time: float = param(0.05, "s", lo=0.0, lo_open=True, help="relaxation with viscous damping")

    def check(self):
        if self.packing_fraction is None:
            object.__setattr__(self, "packing_fraction", 0.72 if self.driving == "ringdown" else 0.5)
        modes = parse_modes(self.modes)
        if not modes or any(m < 1 for m in modes) or len(set(modes)) != len(modes):
            raise DemInputError(f"modes = {self.modes!r}: expected distinct positive integers, e.g. 1,2,3")
        side = self.n_particles ** (1.0 / 3.0)
        if max(modes) > side / 2:
            raise DemInputError(f"modes = {self.modes!r}: mode {max(modes)} exceeds half the number of particles "
                                f"along the box ({side:.1f}); use more particles or lower modes")
        if self.driving == "ringdown" and self.packing_fraction <= JAMMING_FRACTION:
            raise DemInputError(f"packing_fraction = {self.packing_fraction}: ringdown needs a jammed packing, "
                                f"> {JAMMING_FRACTION}")
        if self.driving == "body_force":
            if self.packing_fraction >= JAMMING_FRACTION:
                raise DemInputError(f"packing_fraction = {self.packing_fraction}: body_force is for unjammed "
                                    f"packings only, < {JAMMING_FRACTION}")
            if len(modes) != 1:
                raise DemInputError(f"modes = {self.modes!r}: body_force takes one mode")

    @property
    def mode_list(self) -> list[int]:
        return parse_modes(self.modes)


def parse_modes(text: str) -> list[int]:
    """Mode numbers from "1,2,3" (spaces allowed around the commas): decimal digits only, so that
    nothing but the parsed integers can reach the LIGGGHTS input."""
    items = str(text).split(",")
    if not all(re.fullmatch(r" *[0-9]+ *", m) for m in items):
        raise DemInputError(f"modes = {text!r}: expected comma-separated positive integers, e.g. 1,2,3")
    return [int(m) for m in items]


#: The dashpots a shear wave's packing is prepared with (``ShearWave.preparation_material``): the
#: paper material's gamman and gammat (1/s) and the glass material's restitution.
PREPARATION_DAMPING = {"gamman": 5000.0, "gammat": 1000.0, "restitution": 0.5}


class ShearWave(Scene):
    name = "shear_wave"
    Params = Params
    summary = "periodic cube jammed by compression; sinusoidal mode ring-down (or cosine body force)"
    # (with a Hertz law the amplitude also sets the default time step through the impact speed)
    after_preparation = Scene.after_preparation | {"polarization", "modes", "amplitude", "body_amplitude"}
    sizes = {
        "small": dict(n_particles=343, modes="1,2", compress_time=0.02, relax_time=0.1, duration=0.02, n_frames=4),
        "demo": dict(n_particles=4000, modes="1,2,3", compress_time=0.05, relax_time=0.15, duration=0.03, n_frames=30),
        "paper": dict(n_particles=32000, modes="1,2,3,4", compress_time=0.1, relax_time=0.3, duration=0.1,
                      n_frames=100),
    }

    def preparation_material(self, material):
        """The case's material with the dashpots of :data:`PREPARATION_DAMPING` where its law has them:
        the compressed, relaxed packing does not depend on them within the seeds' scatter (small box,
        3 seeds: coordination 8.45-8.49 +- 0.03 and pressure 43.3-44.1 +- 0.4 kPa for gamman 1250-20000
        and gammat 250-4000 1/s, against 8.47 +- 0.03 and 43.85 +- 0.04 kPa at the paper's 5000 and
        1000), so a damping sweep prepares one packing and rings it down with each case's dashpots."""
        fixed = {k: v for k, v in PREPARATION_DAMPING.items() if getattr(material.contact, k) is not None}
        wall = {k: v for k, v in fixed.items() if getattr(material.wall, k) is not None}
        prep = dataclasses.replace(material, contact=dataclasses.replace(material.contact, **fixed),
                                   wall=dataclasses.replace(material.wall, **wall))
        return material if prep == material else prep  # the case's own object: nothing to change

    def adjust_material(self, p, material):
        pd = p.polydispersity
        if pd is None:
            pd = material.particles.polydispersity or DEFAULT_POLYDISPERSITY
        if pd == material.particles.polydispersity:
            return material
        return dataclasses.replace(material, particles=dataclasses.replace(material.particles, polydispersity=pd))

    def impact_speed(self, p, material):
        return max(0.5, 4.0 * p.amplitude * len(p.mode_list))

    def particle_count(self, p, material):
        return p.n_particles

    def max_overlap(self, p, material):
        """A jammed packing's largest overlap (m): JAMMED_OVERLAP_FACTOR x the affine strain from
        jamming, d (1 - (JAMMING_FRACTION / packing_fraction)^(1/3)); None below jamming."""
        if p.packing_fraction <= JAMMING_FRACTION:
            return None
        strain = 1.0 - (JAMMING_FRACTION / p.packing_fraction) ** (1.0 / 3.0)
        return JAMMED_OVERLAP_FACTOR * material.particles.diameter * strain

    def preparation_stage(self, p, material):
        prep_material = self.preparation_material(material)
        return prep_material, self.preparation_timestep(p, material, prep_material)

    def preparation_timestep(self, p, material, prep_material) -> float:
        """The preparation's step (s): the preparation material's default where the case runs at its
        own default (so that a damping sweep's cases share it), else the case's step."""
        if prep_material is material or p.timestep != self.default_timestep(p, material):
            return p.timestep
        prep_dt = self.default_timestep(p, prep_material)
        limit = timestep_limits(material, self.impact_speed(p, material))["collision_limit_s"]
        return prep_dt if prep_dt <= limit else p.timestep

    def prepare(self, p: Params, material, workdir):
        rng = np.random.default_rng(p.seed)
        n = p.n_particles
        diam = base.diameters(rng, n, material)
        dmax = base.max_diameter(material)
        volume = float(np.sum(math.pi * diam**3 / 6.0))
        side_l = (volume / p.packing_fraction) ** (1.0 / 3.0)
        n_side = math.ceil(n ** (1.0 / 3.0) - 1e-9)
        a = 1.05 * dmax
        l0 = n_side * a
        if volume / l0**3 >= p.packing_fraction:
            raise DemInputError(f"packing_fraction = {p.packing_fraction}: below the initial lattice's "
                                f"{volume / l0**3:.3f}; choose a larger one")
        lo0 = np.full(3, -0.5 * l0)
        pos = base.lattice(lo0, -lo0, a, n, rng, 0.02 * a)
        base.write_data(workdir / "particles.data", lo0, -lo0, 1, np.ones(n, int), diam,
                        material.particles.density, pos, "dcw shear_wave")
        dt = p.timestep
        prep_material = self.preparation_material(material)
        prep_dt = self.preparation_timestep(p, material, prep_material)
        comp = base.steps_for(p.compress_time, prep_dt)
        relax = base.steps_for(p.relax_time, prep_dt)
        settle = base.steps_for(0.5 * p.relax_time, prep_dt)
        every, prod = base.dump_interval(base.steps_for(p.duration, dt), p.n_frames)
        # The mode projections must resolve the fastest decay (1/Gamma ~ 0.3 ms for mode 3 of the demo
        # box): sample every THERMO_INTERVAL_S, or 400 times over the run if that is finer.
        thermo_every = max(1, min(prod // 400, int(THERMO_INTERVAL_S / dt)))
        thermo = []
        for m in p.mode_list:
            thermo += [(f"v_A{m}", f"mode{m}_sin", "m/s"), (f"v_B{m}", f"mode{m}_cos", "m/s")]
        mass = material.particles.density * math.pi * diam**3 / 6.0
        visc_gamma = float(np.mean(mass)) / (0.2 * p.relax_time)  # N s/m: e-folding in relax_time/5
        ctx = dict(
            data_file="particles.data", skin=0.2 * dmax, contact=contact_lines(material, ("particle",)),
            prep_contact=contact_lines(prep_material, ("particle",)), prep_timestep=prep_dt,
            timestep=dt, integrator=integrator(material), lo=-0.5 * side_l, hi=0.5 * side_l, L=side_l,
            compress_steps=comp, relax_steps=relax, settle_steps=settle, visc_gamma=visc_gamma,
            prep_thermo="\n".join(base.thermo_lines(max(1, (comp + relax) // 20), [])),
            driving=p.driving, polarization=p.polarization, modes=p.mode_list, modes_text=",".join(map(str, p.mode_list)),
            comp="vx" if p.polarization == "transverse" else "vz", amplitude=p.amplitude,
            body_amplitude=p.body_amplitude, production_steps=prod,
            output=base.output_block(material, every, thermo_every, thermo, False,
                                     body_axis=None if p.driving == "ringdown" else (0 if p.polarization == "transverse" else 2)),
            restart=base.restart_line(prod),
        )
        if p.driving == "ringdown":
            ke_ref = 0.5 * float(mass.sum()) * p.amplitude**2 * 0.5 * len(p.mode_list)
        else:
            # velocity scale of the forced response: A / (k^2 nu) is unknown; use sqrt(A L)
            ke_ref = 0.5 * float(mass.sum()) * p.body_amplitude * side_l
        lo = np.full(3, -0.5 * side_l)
        return Prepared(
            context=ctx, box_lo=lo, box_hi=-lo, periodic=np.array([True, True, True]),
            total_steps=comp + relax + settle + prod, production_steps=prod, dump_every=every, thermo=thermo,
            steady_series={"ke": "ke"}, ke_ref=ke_ref, roles=("particle",),
            attrs=dict(box_length=side_l, wavenumbers=[2 * math.pi * m / side_l for m in p.mode_list],
                       mode_numbers=p.mode_list, packing_fraction=p.packing_fraction,
                       initial_mode=("v_c = amplitude * sum_m sin(2 pi m (z - box_lo_z) / L), c = x (transverse) "
                                     "or z (longitudinal), other components 0") if p.driving == "ringdown" else
                       "body force per mass a_c = body_amplitude * cos(2 pi m (z - box_lo_z) / L)"),
            impact_speed=self.impact_speed(p, material),
        )


SCENE = ShearWave()
