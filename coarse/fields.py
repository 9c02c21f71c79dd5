"""Coarse-grained continuum fields of one frame of particle data (SI units throughout).

With φ the kernel (:mod:`coarse.kernels`) and sums over the flowing particles i and contacts ij:

- density ρ = Σ m_i φ(r − r_i) (kg/m³); volume fraction = Σ (4/3)π a_i³ φ(r − r_i) (1)
- momentum j = Σ m_i v_i φ (kg/(m² s)); velocity V = j/ρ (m/s), NaN where ρ ≤ ``mask``·max ρ
- kinetic stress σ^k = Σ m_i (v_i − V)⊗(v_i − V) φ (Pa), two passes. ``kinetic_velocity``:
  ``"grid"`` (default) takes V at the grid point (cell), ``"particle"`` takes V at the particle
  (the kernel-weighted mean of the grid V over the cells the particle reaches).
- contact stress σ^c_αβ = Σ_ij f_α b_β ψ_ij (Pa), f the force on i from j, b = r_i − r_j (minimum
  image), ψ the kernel's line integral from r_i to r_j; for a boundary contact (wall or frozen base
  particle) b = r_i − c and the integral runs from r_i to the contact point c. Positive in
  compression. Divergence over the second index: ∂_β σ^c_αβ = −(force density).
- boundary force density t = Σ_boundary f_i φ(r − c) (N/m³).

Momentum balance (checked in :mod:`coarse.checks`): ∂j/∂t + ∇·(ρV⊗V) = −∇·(σ^k + σ^c) + ρg + t.

On cylindrical grids vectors and tensors are given in the local basis (e_r, e_θ, e_axis); the
branch vector of a contact is resolved in the basis at its midpoint and ψ interpolates r linearly
between the two ends (exact for radial branches; an O(b²/r) approximation otherwise).
"""
from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from coarse.errors import CoarseInputError
from coarse.grid import Grid, RESOLVED
from coarse.kernels import Kernel
from coarse.scatter import (CELL, NODE, cell_order, deposit_kinetic, deposit_kinetic_radial, deposit_points,
                            deposit_points_radial, deposit_points_radial_kappa, deposit_segments,
                            deposit_segments_radial, gather_points, gather_points_radial, gauss_legendre01,
                            kernel_mass, kernel_mass_radial, radial_params)

FIELDS = ("density", "volume_fraction", "momentum", "velocity", "kinetic_stress", "contact_stress", "boundary_force")
UNITS = {"density": "kg/m^3", "volume_fraction": "1", "momentum": "kg/(m^2 s)", "velocity": "m/s",
         "kinetic_stress": "Pa", "contact_stress": "Pa", "boundary_force": "N/m^3"}
KINETIC_VELOCITY = ("grid", "particle")
_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
#: the compiled loops per kind of kernel: tensor product (closed-form 1D weights) or radial (node values)
_LOOPS = {False: dict(points=deposit_points, kinetic=deposit_kinetic, segments=deposit_segments,
                      gather=gather_points, mass=kernel_mass),
          True: dict(points=deposit_points_radial, kinetic=deposit_kinetic_radial, segments=deposit_segments_radial,
                     gather=gather_points_radial, mass=kernel_mass_radial)}
_FULL = np.array([[0, 3, 4], [3, 1, 5], [4, 5, 2]])


def _array(name, value, shape_tail, allow_empty=False):
    a = np.ascontiguousarray(np.asarray(value, dtype=np.float64))
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != tuple(shape_tail):
        want = "(N" + "".join(f", {s}" for s in shape_tail) + ")"
        raise CoarseInputError(f"{name}: shape {a.shape}, expected {want}")
    if not allow_empty and a.shape[0] == 0:
        raise CoarseInputError(f"{name}: empty; at least one entry is needed")
    if not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero((~np.isfinite(a.reshape(len(a), -1))).any(axis=1))[0])
        raise CoarseInputError(f"{name}[{bad}] = {a[bad]}: not finite")
    return a


def check_fields(fields, key: str = "fields") -> tuple:
    """The field names as a tuple; an empty list or an unknown name is an error naming ``key`` (the
    name the user gave them) and the allowed ones."""
    names = tuple(fields)
    if not names:
        raise CoarseInputError(f"{key}: empty; allowed: {', '.join(FIELDS)}")
    for f in names:
        if f not in FIELDS:
            raise CoarseInputError(f"{key}: {f!r} is not a field; allowed: {', '.join(FIELDS)}")
    return names


def check_kinetic_velocity(value: str) -> None:
    if value not in KINETIC_VELOCITY:
        raise CoarseInputError(f"kinetic_velocity = {value!r}: allowed {', '.join(KINETIC_VELOCITY)}")


@dataclass(frozen=True)
class Particles:
    """Flowing particles of one frame: position (N,3) m, velocity (N,3) m/s, mass (N,) kg, radius (N,) m."""

    position: np.ndarray
    velocity: np.ndarray
    mass: np.ndarray
    radius: np.ndarray

    def __post_init__(self):
        pos = _array("position", self.position, (3,))
        n = len(pos)
        object.__setattr__(self, "position", pos)
        for name, tail in (("velocity", (3,)), ("mass", ()), ("radius", ())):
            a = _array(name, getattr(self, name), tail)
            if len(a) != n:
                raise CoarseInputError(f"{name}: {len(a)} entries for {n} particles")
            object.__setattr__(self, name, a)
        for name in ("mass", "radius"):
            a = getattr(self, name)
            if np.any(a <= 0):
                i = int(np.argmax(a <= 0))
                raise CoarseInputError(f"{name}[{i}] = {a[i]}: must be > 0")

    @property
    def n(self) -> int:
        return len(self.mass)


@dataclass(frozen=True)
class Contacts:
    """Particle–particle contacts: centres position_i, position_j (C,3) m, force (C,3) N on i from j."""

    position_i: np.ndarray
    position_j: np.ndarray
    force: np.ndarray

    def __post_init__(self):
        for name in ("position_i", "position_j", "force"):
            object.__setattr__(self, name, _array(f"contacts.{name}", getattr(self, name), (3,), allow_empty=True))
        if not len(self.position_i) == len(self.position_j) == len(self.force):
            raise CoarseInputError(f"contacts: position_i/position_j/force have {len(self.position_i)}/"
                                   f"{len(self.position_j)}/{len(self.force)} rows; they must match")


@dataclass(frozen=True)
class BoundaryContacts:
    """Contacts with walls or frozen particles: particle centre ``position`` (C,3) m, ``contact_point``
    (C,3) m, ``force`` (C,3) N on the flowing particle from the boundary."""

    position: np.ndarray
    contact_point: np.ndarray
    force: np.ndarray

    def __post_init__(self):
        for name in ("position", "contact_point", "force"):
            object.__setattr__(self, name, _array(f"boundary.{name}", getattr(self, name), (3,), allow_empty=True))
        if not len(self.position) == len(self.contact_point) == len(self.force):
            raise CoarseInputError("boundary contacts: position/contact_point/force row counts differ")


@dataclass(frozen=True)
class FrameFields:
    """Fields of one frame (``fields``: name → array, grid shape + component axes) and the particle
    sums the checks compare them with (``sums``: name → value, SI)."""

    fields: dict
    sums: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=8)
def _segment_rules(max_nodes: int):
    """Gauss-Legendre rules of 1..max_nodes points on [0, 1], concatenated (nodes, weights): the
    same for every frame, and leggauss is slower than a frame's deposition on small grids."""
    xs, ws = zip(*(gauss_legendre01(k) for k in range(1, max_nodes + 1)))
    nodes, weights = np.concatenate(xs), np.concatenate(ws)
    nodes.flags.writeable = weights.flags.writeable = False
    return nodes, weights


@dataclass(frozen=True)
class CoarseGrainer:
    """Turns frames of particle data into fields on ``grid`` with ``kernel``.

    Parameters
    ----------
    grid, kernel : where and how.
    fields : names out of :data:`FIELDS`, any combination; what a field needs (kinetic stress:
        velocity; velocity: density and momentum) is computed too and returned only if asked for.
    kinetic_velocity : ``"grid"`` (default) or ``"particle"``: where V in σ^k is taken.
    mask : V (and σ^k) are NaN where ρ ≤ mask · max ρ (dimensionless, in [0, 1)).
    max_segment_nodes : most Gauss–Legendre nodes along a branch for ψ on 2D/3D grids.
    segment_resolution : Gauss–Legendre nodes along a branch per cell width it spans (2D/3D
        grids; the rule has 2 + ⌈resolution · |b_a|/h⌉ nodes). The default 2 gives σ^c within
        1e-4 of its largest value for Lucy and Gauss and 7e-3 for the discontinuous Heaviside
        (measured in ``tests/coarse``); the integrals (Love–Weber) stay exact at any value.
    threads : deposition threads (default 1): chunks of particles/contacts into private grids that
        are then added; pays off for large frames on idle cores only.
    """

    grid: Grid
    kernel: Kernel
    fields: tuple = ("density", "momentum", "velocity")
    kinetic_velocity: str = "grid"
    mask: float = 1e-6
    max_segment_nodes: int = 16
    segment_resolution: float = 2.0
    threads: int = 1

    def __post_init__(self):
        object.__setattr__(self, "fields", check_fields(self.fields))
        check_kinetic_velocity(self.kinetic_velocity)
        if not 0 <= self.mask < 1:
            raise CoarseInputError(f"mask = {self.mask!r}: allowed 0 <= mask < 1")
        if not 1 <= int(self.max_segment_nodes) <= 64:
            raise CoarseInputError(f"max_segment_nodes = {self.max_segment_nodes!r}: allowed 1..64")
        if not 1 <= int(self.threads) <= 64:
            raise CoarseInputError(f"threads = {self.threads!r}: allowed 1..64")
        if not 0 < self.segment_resolution <= 100:
            raise CoarseInputError(f"segment_resolution = {self.segment_resolution!r}: allowed (0, 100] nodes per cell")
        self.grid.check_kernel(self.kernel.cutoff)
        if self.kernel.radial and self.grid.cylindrical:
            raise CoarseInputError(f"kernel lucy_radial: Cartesian grids only (profile, plane, volume), not "
                                   f"{self.grid.geometry}; use lucy there")
        if self._radial and self.grid.sampling == "cell":
            raise CoarseInputError(f"kernel lucy_radial on a {self.grid.geometry}: sampling cell is not available (a "
                                   "spherical kernel has no closed-form cell average); use sampling node (point values)")

    # -- plumbing
    @property
    def _radial(self) -> bool:
        """The radial loops run: a radial kernel over 2 or 3 resolved axes (on one it is the Lucy factor)."""
        return self.kernel.radial and self._resolved_dims() >= 2

    def _resolved_dims(self) -> int:
        return int(sum(1 for f in self.grid.loop_geometry[3] if f & RESOLVED))

    @property
    def _loops(self) -> dict:
        return _LOOPS[self._radial]

    def _loop_args(self):
        lo, h, n, flags = self.grid.loop_geometry
        mode = CELL if self.grid.sampling == "cell" else NODE
        p = radial_params(self.kernel.cutoff, self._resolved_dims()) if self._radial else self.kernel.params
        return p, mode, lo, h, n, flags

    def _shape3(self):
        return tuple(int(v) for v in self.grid.loop_geometry[2])

    def _finish(self, out3, tail):
        """(n0,n1,n2,K) mass-weighted sums → grid-shaped densities (divide by the cell volume), in place."""
        vol = self.grid.cell_volume
        arr = out3.reshape(self.grid.shape + tail)
        if not self.grid.cylindrical:  # one volume for every cell: a scalar multiply
            arr *= 1.0 / vol.flat[0]
            return arr
        return arr / vol.reshape(vol.shape + (1,) * len(tail))

    def _order(self, q):
        """Visiting order by grid cell: neighbouring points then touch the same cache lines
        (on a 64³ grid this makes the deposition about three times faster than id order)."""
        lo, h, n, _ = self.grid.loop_geometry
        if int(np.prod(n)) <= 8 * len(q) + (1 << 22):  # counting sort: its count array is one int per cell
            return cell_order(np.ascontiguousarray(q, dtype=np.float64), lo, h, np.asarray(n, dtype=np.int64))
        k = np.clip(np.floor((q - lo) / h).astype(np.int64), 0, n - 1)
        return np.argsort((k[:, 0] * n[1] + k[:, 1]) * n[2] + k[:, 2], kind="stable")

    def _chunked(self, fn, per_item, shared, K):
        """Run the compiled loop ``fn(*per_item_chunk, *shared, out)`` over ``threads`` contiguous
        chunks of the items (already in visiting order), each into its own grid; their sum. A chunk
        of a C-contiguous item array is a view, so per-item outputs (κ) are written in place."""
        n = len(per_item[0])
        T = max(1, min(int(self.threads), n // 1000 or 1))
        if T == 1:
            out = np.zeros(self._shape3() + (K,))
            fn(*per_item, *shared, out)
            return out
        bounds = np.linspace(0, n, T + 1).astype(int)
        outs = [np.zeros(self._shape3() + (K,)) for _ in range(T)]
        with ThreadPoolExecutor(T) as pool:
            list(pool.map(lambda t: fn(*[np.ascontiguousarray(a[bounds[t]:bounds[t + 1]]) for a in per_item], *shared,
                                       outs[t]), range(T)))
        for o in outs[1:]:
            outs[0] += o
        return outs[0]

    def _deposit(self, q, vals, presorted=False):
        if not presorted:
            o = self._order(q)
            q, vals = q[o], vals[o]
        return self._chunked(self._loops["points"], (np.ascontiguousarray(q), np.ascontiguousarray(vals)),
                             self._loop_args(), vals.shape[1])

    def _segments(self, qa, qb, vals):
        if not len(qa):
            return np.zeros(self._shape3() + (vals.shape[1],))
        nodes, weights = self._segment_rules()
        o = self._order(qa)
        return self._chunked(self._loops["segments"], (np.ascontiguousarray(qa[o]), np.ascontiguousarray(qb[o]),
                                                np.ascontiguousarray(vals[o])),
                             (*self._loop_args(), nodes, weights, float(self.segment_resolution)), vals.shape[1])

    def _segment_rules(self):
        return _segment_rules(int(self.max_segment_nodes))

    def _rotate_vectors(self, at, v):
        e = self.grid.basis(at)
        return v if e is None else np.einsum("nij,nj->ni", e, v)

    def kernel_mass(self, positions: np.ndarray) -> np.ndarray:
        """κ_i: the fraction of each point's kernel that lies on the grid (1 away from walls)."""
        return self._loops["mass"](self.grid.to_q(positions), *self._loop_args())

    # -- the computation ---------------------------------------------------------------------------
    def compute(self, particles: Particles, contacts: Contacts | None = None,
                boundary: BoundaryContacts | None = None) -> FrameFields:
        """All requested fields of one frame, and the particle sums the checks need."""
        want = set(self.fields)
        if "kinetic_stress" in want:  # σ^k is taken about V, so V is needed even if not asked for
            want.add("velocity")
        if "velocity" in want:
            want |= {"density", "momentum"}
        q = self.grid.to_q(particles.position)
        # one visiting order (by cell) for every pass over the particles
        order = self._order(q)
        q = np.take(q, order, axis=0)  # = q[order], contiguous, without fancy indexing's overhead
        m = particles.mass[order]
        vq = np.take(self._rotate_vectors(particles.position, particles.velocity), order, axis=0)
        out: dict = {}
        acc = None
        if "density" in want or "momentum" in want or "volume_fraction" in want:
            cols = [m[:, None], m[:, None] * vq]
            if "volume_fraction" in want:
                cols.append((4.0 / 3.0 * np.pi * particles.radius[order] ** 3)[:, None])
            vals = np.hstack(cols)
            if self._radial:  # κ comes out of the deposition: its node weights are the costly part
                kappa = np.empty(len(q))
                acc = self._chunked(deposit_points_radial_kappa, (q, vals, kappa), self._loop_args(), vals.shape[1])
            else:
                acc = self._deposit(q, vals, presorted=True)
        if acc is None or not self._radial:
            kappa = self._loops["mass"](q, *self._loop_args())
        if not np.any(kappa > 0):
            raise CoarseInputError(f"grid region lo={self.grid.lo} hi={self.grid.hi}: empty, no particle's kernel reaches it")
        sums = {"total_mass": float(m.sum()), "total_momentum": (m[:, None] * vq).sum(axis=0),
                "mass_in_grid": float((m * kappa).sum()), "momentum_in_grid": (m[:, None] * vq * kappa[:, None]).sum(axis=0),
                "n_particles": particles.n}
        if acc is not None:
            out["density"] = self._finish(acc[..., 0:1], (1,))[..., 0]
            out["momentum"] = self._finish(acc[..., 1:4], (3,))
            if "volume_fraction" in want:
                out["volume_fraction"] = self._finish(acc[..., 4:5], (1,))[..., 0]
        if "velocity" in want:
            rho = out["density"]
            valid = (rho > self.mask * rho.max())[..., None]
            vel = np.full(rho.shape + (3,), np.nan)
            np.divide(out["momentum"], rho[..., None], out=vel, where=valid)
            out["velocity"] = vel
        if "kinetic_stress" in want:
            out["kinetic_stress"] = self._kinetic(q, m, vq, out["velocity"])
        if "contact_stress" in want:
            out["contact_stress"], lw = self._contact_stress(contacts, boundary)
            sums["love_weber"] = lw
        if "boundary_force" in want:
            if boundary is not None and len(boundary.force):
                qc = self.grid.to_q(boundary.contact_point)
                fq = self._rotate_vectors(boundary.contact_point, boundary.force)
                out["boundary_force"] = self._finish(self._deposit(qc, fq), (3,))
                sums["boundary_force_in_grid"] = (fq * self.kernel_mass(boundary.contact_point)[:, None]).sum(axis=0)
            else:
                out["boundary_force"] = np.zeros(self.grid.shape + (3,))
                sums["boundary_force_in_grid"] = np.zeros(3)
        return FrameFields(fields={k: v for k, v in out.items() if k in self.fields}, sums=sums)

    def _kinetic(self, q, m, vq, vgrid):
        """σ^k (…, 3, 3); q, m, vq already in the visiting order of :meth:`_order`."""
        valid = np.isfinite(vgrid[..., 0])
        vg3 = np.nan_to_num(vgrid, nan=0.0).reshape(self._shape3() + (3,))
        if self.kinetic_velocity == "grid":
            kinetic = self._loops["kinetic"]
            acc = self._chunked(lambda q_, m_, v_, *rest: kinetic(q_, m_, v_, vg3, *rest),
                                (q, np.ascontiguousarray(m), vq), self._loop_args(), 6)
        else:
            vp = self._loops["gather"](q, vg3, valid.reshape(self._shape3()), *self._loop_args())
            dv = np.where(np.isfinite(vp), vq - vp, 0.0)
            vals = np.stack([m * dv[:, a] * dv[:, b] for a, b in _SYM], axis=1)
            acc = self._deposit(q, vals, presorted=True)
        six = self._finish(acc, (6,))
        np.copyto(six, np.nan, where=~valid[..., None])
        return np.take(six, _FULL, axis=-1)  # (…, 3, 3) from the 6 independent components

    def _branch_products(self, start, end, forces):
        """The segments of the branches start -> end (their ends in grid coordinates) and, per force
        set (n, 3) in ``forces``, the products f (x) b (n, 9) in the grid's basis at the midpoints."""
        b = self.grid.domain.minimum_image(start - end)
        mid = start - 0.5 * b
        bq = self._rotate_vectors(mid, b)
        fbs = [np.einsum("ni,nj->nij", self._rotate_vectors(mid, f), bq).reshape(-1, 9) for f in forces]
        return self.grid.to_q(start), self.grid.to_q(start - b), fbs

    def _contact_stress(self, contacts, boundary):
        qa_list, qb_list, val_list = [], [], []
        love_weber = np.zeros((3, 3))
        for start, end, force in self._branches(contacts, boundary):
            qa, qb, (fb,) = self._branch_products(start, end, [force])
            qa_list.append(qa)
            qb_list.append(qb)
            val_list.append(fb)
            love_weber += fb.sum(axis=0).reshape(3, 3)
        if not qa_list:
            return np.zeros(self.grid.shape + (3, 3)), love_weber
        acc = self._segments(np.vstack(qa_list), np.vstack(qb_list), np.vstack(val_list))
        return self._finish(acc, (9,)).reshape(self.grid.shape + (3, 3)), love_weber

    def contact_stresses(self, position_i: np.ndarray, position_j: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """The contact stress (Pa, compression positive) of P force sets on the same pairs, in one
        pass over the pairs: ``forces`` (P, n, 3) N on i, positions (n, 3) m -> (P, *grid.shape, 3, 3).

        Deposition is linear in the force, so this is P ``contact_stress`` fields to round-off, at
        a fraction of their cost: the segments' geometry and kernel integrals are computed once."""
        forces = np.asarray(forces, dtype=float)
        P = forces.shape[0]
        if not len(position_i):
            return np.zeros((P,) + self.grid.shape + (3, 3))
        qa, qb, fbs = self._branch_products(position_i, position_j, forces)
        acc = self._segments(qa, qb, np.concatenate(fbs, axis=1))
        return np.moveaxis(self._finish(acc, (P * 9,)).reshape(self.grid.shape + (P, 3, 3)), -3, 0)

    @staticmethod
    def _branches(contacts, boundary):
        if contacts is not None and len(contacts.force):
            yield contacts.position_i, contacts.position_j, contacts.force
        if boundary is not None and len(boundary.force):
            yield boundary.position, boundary.contact_point, boundary.force
