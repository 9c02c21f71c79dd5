"""Where the momentum is carried: the stress profile of a steady flow split into its parts, and the
dashpot stress an affine flow would give on the same contacts.

Per frame, on a 1D grid (a depth profile or a radial profile), with the one kernel of the fields:

- ``kinetic``: sigma^k = sum m (v - V) (x) (v - V) phi (the streaming part);
- the flowing pairs' contact stress, each force split (``coarse.stress_split``) into ``elastic``
  (k_n delta e_n, and the tangential spring of ``history`` while sticking), ``dashpot_normal``
  (-gamma_n v_n e_n), ``dashpot_tangential`` (-gamma_t v_t while the Coulomb cap does not act),
  ``sliding`` (the capped tangential force), and ``residual``: the stored force minus the
  reconstructed one. A run store holds the forces that acted, which LIGGGHTS computed with the
  half-step velocities, while the split evaluates the dashpots with the frame's end-of-step
  velocities: the residual is of order gamma dt of the dashpot forces (1e-4 of the total stress in
  the glass chute flows), and reported;
- ``boundary``: base-particle and wall contacts (their partner does not move: not split).

The parts add up to the total stress of the same frames (kinetic + contact stress of LIGGGHTS'
forces) to round-off: deposition is linear in the force. ``affine_normal`` and
``affine_tangential`` are the dashpot stresses the same contacts would carry if the particles moved
with the CG velocity field V(x) of the frame (Delta v = V(x_i) - V(x_j), no rotation, no cap):
measured dashpot / affine dashpot is the non-affinity factor of each dashpot. All stresses are
positive in compression (``coarse.fields``), Pa; means over frames with block-average errors.
Per frame it also sums, over the flowing pairs, the power each dissipative part takes out of the
motion and the power the affine flow's dashpots would take (``POWERS``), with the kinetic and the
stored elastic energy: the dissipation budget of a transient such as a ring-down. The same powers
are deposited on the grid as densities (``DISSIPATION``, W/m^3): each contact's power spread along
its branch with the stress's own kernel line integral (the trace of the stress of the force
-P b/|b|^2, b the branch), so that their profiles compare bin by bin with the mean flow's power
-sigma:grad V of the same grid, and each integrates over the grid to the summed power.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coarse import averaging
from coarse.analysis import Analysis, FrameData, System
from coarse.errors import CoarseInputError
from coarse.field_analysis import FieldsOptions, grid_for
from coarse.fields import CoarseGrainer, Contacts
from coarse.kernels import Kernel, parse_width
from coarse.stress_split import ContactLaw, frame_contact_data, split_forces

PARTS = ("kinetic", "elastic", "dashpot_normal", "dashpot_tangential", "sliding", "residual", "boundary")
AFFINE = ("affine_normal", "affine_tangential")
#: Per-frame totals over the flowing pairs: the power each dissipative part takes (W), the power the
#: affine flow's dashpots would take on the same contacts (W), the kinetic energy of the flowing
#: particles and the energy stored in their contacts (J).
POWERS = ("power_normal_W", "power_tangential_W", "power_sliding_W", "affine_power_normal_W",
          "affine_power_tangential_W", "kinetic_energy_J", "elastic_energy_J")
#: Profiles (n,) W/m^3 of the power each dissipative part of the flowing pairs takes out of the motion.
DISSIPATION = ("dissipation_normal", "dissipation_tangential", "dissipation_sliding")


@dataclass
class BudgetResult:
    """Time-averaged profiles (n, 3, 3) Pa of every part, of their sum and of the total, with block
    errors; the mean CG velocity (n, 3) m/s and density (n,) kg/m^3; coordinates (m)."""

    coords: dict
    parts: dict
    errors: dict
    total: np.ndarray
    sum_of_parts: np.ndarray
    velocity: np.ndarray
    density: np.ndarray
    component_names: tuple
    n_frames: int
    times_s: np.ndarray
    #: name (``POWERS``) -> (F,) per frame
    powers: dict
    #: max over frames of max |sum of parts - total| / max |total| (cells where both are finite):
    #: round-off when the budget closes
    closure: float
    #: name (``DISSIPATION``) -> time-mean profile (n,) W/m^3, and its block errors
    dissipation: dict = None
    dissipation_errors: dict = None
    #: the total stress of every frame (F, n, 3, 3) Pa: the errors of quantities derived from it frame
    #: by frame (a stress ratio, whose numerator and denominator fluctuate together)
    total_per_frame: np.ndarray = None


class StressBudgetAnalysis(Analysis):
    """The stress budget (module doc) on the 1D grid of ``options`` (geometry, width, bins; a
    profile or a radial profile) over the selected frames."""

    def __init__(self, options: FieldsOptions, law: ContactLaw, frames=None):
        kind = str(options.geometry).partition(":")[0]
        if kind not in ("profile", "radial"):
            raise CoarseInputError(f"stress budget: geometry = {options.geometry!r}; a budget is a profile "
                                   "(profile:AXIS or radial:AXIS)")
        self.options, self.law, self.frames = options, law, frames

    def prepare(self, system: System, frames: list[int]) -> None:
        o = self.options
        kernel = Kernel(o.kernel, parse_width(o.width, system.diameter, key="width"), o.truncation_sigmas)
        self.grid = grid_for(o, system, kernel)
        self.flow_cg = CoarseGrainer(self.grid, kernel, fields=("density", "momentum", "velocity", "kinetic_stress"))
        self.contact_cg = CoarseGrainer(self.grid, kernel, fields=("contact_stress",))
        self.box_lengths_m = system.domain.length
        self.series = {name: [] for name in PARTS + AFFINE + DISSIPATION + ("total", "velocity", "density")}
        self.powers = {name: [] for name in POWERS}
        self.times = []
        self.closure = 0.0

    def _stress(self, particles, pos_i, pos_j, force, boundary=None) -> np.ndarray:
        contacts = Contacts(pos_i, pos_j, force) if len(force) else None
        return self.contact_cg.compute(particles, contacts, boundary).fields["contact_stress"]

    def _velocity_at(self, positions: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """The frame's CG velocity (Cartesian, m/s) at points, linear between cell centres."""
        q = self.grid.to_q(positions)[:, 0 if self.grid.cylindrical else self.grid.axes[0]]
        centres = self.grid.centers[0]
        v = np.nan_to_num(velocity)
        local = np.stack([np.interp(q, centres, v[:, k]) for k in range(3)], axis=1)
        e = self.grid.basis(positions)
        return local if e is None else np.einsum("nji,nj->ni", e, local)

    def single_frame(self, data: FrameData) -> None:
        particles = data.particles
        flow = self.flow_cg.compute(particles).fields
        powers = dict.fromkeys(POWERS, 0.0)
        powers["kinetic_energy_J"] = 0.5 * float(np.sum(particles.mass * np.sum(particles.velocity ** 2, axis=1)))
        zero = np.zeros(self.grid.shape + (3, 3))
        parts = dict.fromkeys(PARTS + AFFINE, zero)
        dissipation = dict.fromkeys(DISSIPATION, np.zeros(self.grid.shape))
        parts["kinetic"] = flow["kinetic_stress"]
        total = flow["kinetic_stress"].copy()
        contacts = frame_contact_data(data)
        if contacts is not None and contacts.n:
            split = split_forces(self.law, contacts, self.box_lengths_m)
            xi, xj = contacts.x_i, contacts.x_j
            measured = contacts.force if contacts.force is not None else split.total_N
            # the affine flow on the same contacts: e_n = (x_i - x_j)/|x_i - x_j|, x_j = x_i + b
            dv = self._velocity_at(xi, flow["velocity"]) - self._velocity_at(xi + split.branch_m, flow["velocity"])
            e_n = -split.branch_m / np.linalg.norm(split.branch_m, axis=1)[:, None]
            v_n = np.sum(dv * e_n, axis=1)
            dv_t = dv - v_n[:, None] * e_n
            forces = {"total": measured, "elastic": split.elastic_N, "dashpot_normal": split.dashpot_normal_N,
                      "dashpot_tangential": split.dashpot_N - split.dashpot_normal_N, "sliding": split.sliding_N,
                      "residual": measured - split.total_N,
                      "affine_normal": (-split.gamma_n * v_n)[:, None] * e_n,
                      "affine_tangential": -split.gamma_t[:, None] * dv_t}
            bb = np.sum(split.branch_m * split.branch_m, axis=1)[:, None]
            for name, power in zip(DISSIPATION, (split.power_normal_W, split.power_tangential_W, split.power_sliding_W)):
                forces[name] = -np.asarray(power, dtype=float)[:, None] * split.branch_m / bb  # trace: the power
            # one deposition for every force set on these pairs (the geometry is the expensive part)
            stresses = self.contact_cg.contact_stresses(xi, xj, np.stack(list(forces.values())))
            for name, stress in zip(forces, stresses):
                if name == "total":
                    total = total + stress
                elif name in DISSIPATION:
                    dissipation[name] = np.trace(stress, axis1=-2, axis2=-1)
                else:
                    parts[name] = stress
            powers.update(power_normal_W=float(split.power_normal_W.sum()),
                          power_tangential_W=float(split.power_tangential_W.sum()),
                          power_sliding_W=float(split.power_sliding_W.sum()),
                          affine_power_normal_W=float(np.sum(split.gamma_n * v_n * v_n)),
                          affine_power_tangential_W=float(np.sum(split.gamma_t * np.sum(dv_t * dv_t, axis=1))),
                          elastic_energy_J=float(split.elastic_energy_J.sum()))
        if data.boundary is not None and len(data.boundary.force):
            parts["boundary"] = self._stress(particles, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                                             data.boundary)
            total = total + parts["boundary"]
        gap = sum(parts[name] for name in PARTS) - total
        scale = float(np.nanmax(np.abs(total))) or 1.0
        self.closure = max(self.closure, float(np.nanmax(np.abs(gap), initial=0.0)) / scale)
        for name in PARTS + AFFINE:
            self.series[name].append(parts[name])
        for name in DISSIPATION:
            self.series[name].append(dissipation[name])
        self.series["total"].append(total)
        for name, value in powers.items():
            self.powers[name].append(value)
        self.times.append(data.frame.time)
        self.series["velocity"].append(flow["velocity"])
        self.series["density"].append(flow["density"])

    def conclude(self) -> BudgetResult:
        if not self.series["total"]:
            raise CoarseInputError("stress budget: no frame selected")
        means, errors = {}, {}
        for name, frames in self.series.items():
            a = averaging.block_average(np.stack(frames))
            means[name], errors[name] = a.mean, a.error
        parts = {name: means[name] for name in PARTS + AFFINE}
        return BudgetResult(coords=dict(zip(self.grid.coordinate_names, self.grid.centers)), parts=parts,
                            errors={name: errors[name] for name in PARTS + AFFINE + ("total",)},
                            total=means["total"], sum_of_parts=sum(parts[name] for name in PARTS),
                            velocity=means["velocity"], density=means["density"],
                            component_names=self.grid.component_names, n_frames=len(self.series["total"]),
                            closure=self.closure, times_s=np.asarray(self.times, dtype=float),
                            dissipation={name: means[name] for name in DISSIPATION},
                            dissipation_errors={name: errors[name] for name in DISSIPATION},
                            total_per_frame=np.stack(self.series["total"]),
                            powers={name: np.asarray(v, dtype=float) for name, v in self.powers.items()})
