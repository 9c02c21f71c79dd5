"""Coarse-grained fields over a run as an analysis of the pass: per frame, time or phase averaged, with checks.

Per frame :class:`coarse.fields.CoarseGrainer` gives the fields and the particle sums; at the end
the frames are stacked, averaged (block-average errors from the density's autocorrelation, or
phase bins) and checked: mass and momentum integrals against the particle sums, the Love–Weber
sum, the continuity residual between consecutive frames, and the steady momentum-balance
residual. Stresses are positive in compression (the convention of :mod:`coarse.fields`, used by
every stress of the workbench).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from coarse import averaging, checks
from coarse.analysis import Analysis, FrameData, System
from coarse.errors import CoarseInputError
from coarse.fields import FIELDS, CoarseGrainer, check_fields, check_kinetic_velocity
from coarse.grid import GEOMETRIES, SAMPLINGS, Grid, parse_geometry
from coarse.kernels import KERNELS, Kernel, parse_width

AVERAGES = ("none", "time", "phase")
#: Values per cell of each field (scalars, vectors, 3 x 3 tensors), for the memory estimate.
COMPONENTS = {"density": 1, "volume_fraction": 1, "momentum": 3, "velocity": 3, "boundary_force": 3,
              "kinetic_stress": 9, "contact_stress": 9}
#: Default cell width as a fraction of the kernel's cutoff: the balance residual's finite
#: differences err by O((h/c)^2).
CELL_PER_CUTOFF = 0.25
#: Default bins per axis at most (a width far below the grains' size would ask for more cells than
#: any memory holds; given bins are bounded by the memory estimate instead).
MAX_DEFAULT_BINS = 100_000


@dataclass(frozen=True)
class FieldsOptions:
    """How to coarse-grain (SI units; lengths in m unless a string with a ``d`` suffix, in diameters).

    geometry: ``profile:AXIS``, ``plane:AXES``, ``volume``, ``radial:AXIS``, ``rz:AXIS``.
    bins: cells per resolved coordinate (None: cell width = cutoff/4). region_m: (lo, hi) per
    resolved coordinate (None: the box). center_m: cylinder axis position in the two other axes.
    width: Lucy/Heaviside cutoff radius or Gauss standard deviation. truncation_sigmas: Gauss cutoff.
    average: ``none`` (per frame), ``time``, or ``phase`` with ``phase_bins`` bins over ``period_s``
    (None: the run's driving period). gravity_m_s2: for the momentum balance (None: the run's).
    max_memory_gb: a run whose per-frame fields would need more memory is refused before it starts.
    """

    geometry: str = "profile:z"
    fields: tuple = ("density", "velocity", "kinetic_stress", "contact_stress")
    kernel: str = "lucy"
    width: str | float = "1d"
    truncation_sigmas: float = 3.0
    sampling: str = "cell"
    kinetic_velocity: str = "grid"
    bins: tuple | None = None
    region_m: tuple | None = None
    center_m: tuple | None = None
    average: str = "none"
    phase_bins: int = 0
    period_s: float | None = None
    gravity_m_s2: tuple | None = None
    threads: int = 1
    max_memory_gb: float = 4.0

    def __post_init__(self):
        kind = str(self.geometry).partition(":")[0]
        if kind not in GEOMETRIES:
            raise CoarseInputError(f"geometry = {self.geometry!r}: allowed profile:AXIS, plane:AXES, volume, "
                                   "radial:AXIS, rz:AXIS")
        object.__setattr__(self, "fields", check_fields(self.fields))
        if self.kernel not in KERNELS:
            raise CoarseInputError(f"kernel = {self.kernel!r}: allowed {', '.join(KERNELS)}")
        if self.sampling not in SAMPLINGS:
            raise CoarseInputError(f"sampling = {self.sampling!r}: allowed {', '.join(SAMPLINGS)}")
        check_kinetic_velocity(self.kinetic_velocity)
        if self.average not in AVERAGES:
            raise CoarseInputError(f"average = {self.average!r}: allowed none, time, phase:N (N >= 1 bins)")
        if self.average == "phase" and not int(self.phase_bins) >= 1:
            raise CoarseInputError(f"average = phase:{self.phase_bins}: needs N >= 1 phase bins")

    def to_json(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


@dataclass
class FieldsResult:
    """Fields (name → array; per frame with a leading frame axis, or averaged), their errors where
    averaged, cell centres and edges per coordinate (m), component labels, frame times (s), extra
    datasets (phase counts), the checks (``report``), the kernel and the grid."""

    fields: dict
    errors: dict
    coords: dict
    edges: dict
    components: dict
    times: np.ndarray
    report: dict
    kernel: Kernel
    grid: Grid
    lead: str | None
    n_lead: int
    extra: dict = field(default_factory=dict)


def grid_for(options: FieldsOptions, system: System, kernel: Kernel) -> Grid:
    """The grid of ``options`` on the system's domain (default bins: cell width = cutoff/4)."""
    kind = str(options.geometry).partition(":")[0]
    lo = hi = None
    if options.region_m is not None:
        lo, hi = tuple(q[0] for q in options.region_m), tuple(q[1] for q in options.region_m)
    center = options.center_m
    probe = parse_geometry(options.geometry, system.domain, 1 if kind in ("profile", "radial") else
                           (1, 1) if kind in ("plane", "rz") else (1, 1, 1), sampling=options.sampling,
                           center=center, lo=lo, hi=hi)
    if options.bins:
        bins = tuple(int(b) for b in options.bins)
        if len(bins) == 1:
            bins = bins * len(probe.shape)
    else:
        per_axis = [(b - a) / (CELL_PER_CUTOFF * kernel.cutoff) for a, b in zip(probe.lo, probe.hi)]
        if max(per_axis) > MAX_DEFAULT_BINS:
            raise CoarseInputError(f"width = {kernel.width:g} m: its cells (a quarter of the cutoff) make "
                                   f"{max(per_axis):.3g} bins along an axis of the region, at most {MAX_DEFAULT_BINS} "
                                   f"by default; give a wider width or the bins (--bins)")
        bins = tuple(max(3, int(round(n))) for n in per_axis)
    return parse_geometry(options.geometry, system.domain, bins, sampling=options.sampling, center=center, lo=lo, hi=hi)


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


class FieldsAnalysis(Analysis):
    """CG fields of the selected frames (``frames``: None for all, a slice or indices)."""

    def __init__(self, options: FieldsOptions = FieldsOptions(), frames=None):
        self.options = options
        self.frames = frames

    def prepare(self, system: System, frames: list[int]) -> None:
        o = self.options
        if not system.flowing.any():
            raise CoarseInputError(f"boundary types {system.boundary_types}: every particle is a boundary particle; "
                                   "nothing flows")
        if "contact_stress" in o.fields and not system.has_contacts:
            raise CoarseInputError("fields contact_stress: the input has no contacts (for a dump give its contact dump)")
        self.system, self.frame_list = system, frames
        self.kernel = Kernel(o.kernel, parse_width(o.width, system.diameter, key="width"), o.truncation_sigmas)
        self.grid = grid_for(o, system, self.kernel)
        self.gravity = np.asarray(o.gravity_m_s2, dtype=float) if o.gravity_m_s2 is not None else system.gravity
        requested = set(o.fields)
        # not on cylinders: ψ interpolates r linearly along a branch, which the hoop terms of the
        # divergence do not forgive (residuals of order 1 measured on the tube scene)
        self.balance_possible = "contact_stress" in requested and self.gravity is not None and not self.grid.cylindrical
        internal = requested | {"density", "momentum"}
        if "contact_stress" in requested:
            internal |= {"kinetic_stress", "boundary_force", "velocity"}
        self.internal = internal
        # every selected frame's fields are kept until the end (averages, continuity): bound them first
        if o.average == "phase" and o.phase_bins > len(frames):
            raise CoarseInputError(f"average = phase:{o.phase_bins}: more phase bins than the {len(frames)} frames "
                                   f"selected; give at most phase:{len(frames)} (every bin needs frames)")
        per_cell = sum(COMPONENTS[f] for f in internal) * 8
        # the phase average adds a mean and an error per bin; both live beside the frames' stack
        stacked = len(frames) + (2 * o.phase_bins if o.average == "phase" else 0)
        estimate_gb = stacked * int(np.prod(self.grid.shape)) * per_cell / 1e9
        if estimate_gb > o.max_memory_gb:
            raise CoarseInputError(
                f"bins {self.grid.shape} x {len(frames)} frames: the fields would need about {estimate_gb:.3g} GB, "
                f"more than the limit {o.max_memory_gb:g} GB; use fewer bins or frames, or raise --max-memory-gb")
        self.cg = CoarseGrainer(self.grid, self.kernel, fields=tuple(f for f in FIELDS if f in internal),
                                kinetic_velocity=o.kinetic_velocity, threads=int(o.threads or 1))
        self.per_frame = {f: [] for f in self.cg.fields}
        self.cons, self.times, self.cg_time_s = [], [], 0.0
        self._previous, self.max_step_m = None, 0.0  # the largest displacement between consecutive frames

    def single_frame(self, data: FrameData) -> None:
        split = data.split
        t0 = time.perf_counter()
        ff = self.cg.compute(data.particles, split.flowing if split is not None else None, data.boundary)
        self.cg_time_s += time.perf_counter() - t0
        for f in self.cg.fields:
            self.per_frame[f].append(ff.fields[f])
        self.cons.append(checks.conservation(self.grid, ff.fields, ff.sums))
        self.times.append(data.frame.time)
        position = data.particles.position
        if self._previous is not None:
            step = self.system.domain.minimum_image(position - self._previous)
            self.max_step_m = max(self.max_step_m, float(np.sqrt(np.max(np.sum(step * step, axis=1)))))
        self._previous = position

    def conclude(self) -> FieldsResult:
        o, grid, system, kernel = self.options, self.grid, self.system, self.kernel
        stacks = {f: np.stack(v) for f, v in self.per_frame.items()}
        times = np.asarray(self.times)
        frames = self.frame_list
        report = dict(n_particles=int(system.flowing.sum()), n_boundary_particles=int(system.is_boundary.sum()),
                      n_frames=len(frames), frames=frames, kernel=kernel.name, width_m=kernel.width,
                      cutoff_m=kernel.cutoff, width_convention=kernel.convention, grid=grid.describe(),
                      bins=list(grid.shape), boundary_types=list(system.boundary_types))
        report.update(_summarise_conservation(self.cons))
        if len(frames) >= 2 and np.all(np.isfinite(times)):
            report["continuity"] = self._continuity(stacks, times)
        if o.average == "none":
            out_fields, errors, lead, n_lead, extra, stacks_avg = {f: stacks[f] for f in o.fields}, {}, "frame", 1, {}, None
        elif o.average == "time":
            out_fields, errors, stacks_avg, report["averaging"] = self._time_average(stacks)
            lead, n_lead, extra = None, 0, {}
        else:
            out_fields, errors, count, report["averaging"] = self._phase_average(stacks, times)
            lead, n_lead, extra, stacks_avg = "phase", 1, {"phase_count": count}, None
        if not self.balance_possible and "contact_stress" in o.fields:
            report["momentum_balance"] = dict(skipped="cylindrical grid" if grid.cylindrical else
                                              "gravity unknown (give the gravity)")
        if self.balance_possible and o.average in ("none", "time"):
            report["momentum_balance"] = self._momentum_balance(stacks, stacks_avg)
        report["cg_time_s"] = self.cg_time_s
        report["cg_time_per_frame_s"] = self.cg_time_s / len(frames)
        return FieldsResult(fields=out_fields, errors=errors, coords=dict(zip(grid.coordinate_names, grid.centers)),
                            edges=dict(zip(grid.coordinate_names, grid.edges)), components=self._components(),
                            times=times, report=report, kernel=kernel, grid=grid, lead=lead, n_lead=n_lead,
                            extra=extra)

    def _continuity(self, stacks: dict, times: np.ndarray) -> dict:
        """The continuity residual between consecutive frames (module doc of ``coarse.checks``)."""
        grid, kernel, system = self.grid, self.kernel, self.system
        res = [checks.continuity_residual(grid, stacks["density"][a], stacks["density"][a + 1], stacks["momentum"][a],
                                          stacks["momentum"][a + 1], times[a + 1] - times[a])
               for a in range(len(times) - 1)]
        out = dict(relative_rms_max=max(r["relative_rms"] for r in res),
                   relative_rms_mean=float(np.mean([r["relative_rms"] for r in res])),
                   scale="max(rms d(rho)/dt, rms div j) per frame pair",
                   frame_interval_s=float(np.mean(np.diff(times))),
                   max_displacement_m=self.max_step_m, meaningful=True)
        if self.max_step_m > kernel.cutoff:
            # a finite difference between frames in which grains cross several kernel widths
            # measures the sampling, not the continuity of the flow
            out.update(meaningful=False, reason=(
                f"particles move up to {self.max_step_m / system.diameter:.3g} diameters between frames, more "
                f"than the kernel's cutoff ({kernel.cutoff / system.diameter:.3g} d): the residual between "
                "frames cannot test continuity; store frames closer in time"))
        return out

    def _time_average(self, stacks: dict) -> tuple[dict, dict, dict, dict]:
        """(fields, errors, the means of every averaged field, the averaging's report): block averages."""
        requested = self.options.fields
        out_fields, errors, blocks = {}, {}, {}
        for f in set(requested) | self.internal:
            a = averaging.block_average(stacks[f])
            if f in requested:
                out_fields[f], errors[f] = a.mean, a.error
            blocks[f] = a
        if "velocity" in blocks:
            # the mean velocity is the ratio of the means, j̄/ρ̄ (mass-weighted), not the mean of V
            rho, j = blocks["density"].mean, blocks["momentum"].mean
            valid = rho > self.cg.mask * rho.max()
            vel = np.full(j.shape, np.nan)
            vel[valid] = j[valid] / rho[valid][:, None]
            if "velocity" in out_fields:
                out_fields["velocity"] = vel
        ref = blocks["density"]
        report = dict(mode="time", block_size_frames=ref.block_size, tau_int_frames=ref.tau_int,
                      n_blocks=ref.n_blocks, note="block size from the density's autocorrelation; "
                      "errors NaN with fewer than 2 blocks")
        return out_fields, errors, {f: blocks[f].mean for f in blocks}, report

    def _phase_average(self, stacks: dict, times: np.ndarray) -> tuple[dict, dict, np.ndarray, dict]:
        """(fields, errors, frames per phase bin, the averaging's report): phase averages over the period."""
        o = self.options
        period = o.period_s or self.system.period_s
        if not period:
            raise CoarseInputError("average phase:N: needs a period (s); the input does not state one")
        if not np.all(np.isfinite(times)):
            raise CoarseInputError("average phase:N: frame times unknown; give the time step of a dump input")
        out_fields, errors, count = {}, {}, None
        for f in o.fields:
            mean, err, count = averaging.phase_average(stacks[f], times, period, o.phase_bins)
            out_fields[f], errors[f] = mean, err
        return out_fields, errors, count, dict(mode="phase", n_bins=o.phase_bins, period_s=period,
                                               frames_per_bin=count.tolist())

    def _momentum_balance(self, stacks: dict, stacks_avg: dict | None) -> dict:
        """The momentum balance's residual of the time average (steady assumed) or of the last frame."""
        time_avg = self.options.average == "time"
        src = stacks_avg if time_avg else {f: stacks[f][-1] for f in stacks}
        conv = (np.mean([checks.convective_flux(r_, j_) for r_, j_ in zip(stacks["density"], stacks["momentum"])],
                        axis=0) if time_avg else None)
        mb = checks.momentum_residual(self.grid, src["density"], src["momentum"], src["kinetic_stress"],
                                      src["contact_stress"], src["boundary_force"], self.gravity, convective=conv)
        return dict(relative_rms=mb["relative_rms"], relative_max=mb["relative_max"], scale_N_m3=mb["scale"],
                    on="time average" if time_avg else "last frame", scale="max(rms rho g, rms div sigma_c)",
                    steady_assumed=True)

    def _components(self) -> dict:
        """Each requested field's component names (vectors: the grid's axes; tensors: row-major pairs)."""
        names = self.grid.component_names
        comp = " ".join(names)
        pair = "" if all(len(c) == 1 for c in names) else "_"  # xy; r_theta
        tensor = " ".join(f"{a}{pair}{b}" for a in names for b in names)
        return {f: comp if f in ("momentum", "velocity", "boundary_force") else
                (f"{tensor} (row-major; row: force/velocity, column: branch/velocity)" if f.endswith("stress") else "")
                for f in self.options.fields}
