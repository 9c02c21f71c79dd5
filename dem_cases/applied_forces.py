"""The contact forces LIGGGHTS applied, rebuilt from a frame's dumps (LIGGGHTS-PUBLIC 3.8).

Why: ``compute pair/gran/local`` (and ``wall/gran/local``) does not report the force that acted.
At dump time it evaluates the contact model again (``PairGran::compute_pgl``: no history update)
with the end-of-step velocities, while the force loop of that step ran with the velocities after
the first half kick of velocity Verlet. For ``tangential history`` that re-evaluation also takes
the wrong branch: the spring of a sliding contact was rescaled onto the Coulomb limit with no
dashpot (``tangential_model_history.h``), but at dump time the strict ``>`` test against the
re-evaluated normal force often fails and a dashpot ``-gamma_t v_t`` that never acted is added.
The dumped normal force differs too, by ``gamma_n`` times the half-kick change of ``v_n``.

What is exact instead: the per-atom dump holds, at full precision (``%.17g``), the positions
``x(n)``, velocities ``v(n)``, angular velocities, and the force ``f(n)`` and torque that the step
applied (``f`` is not cleared until the next step's force loop). The force loop of step n saw
``x(n)`` and the half-step velocities, which velocity Verlet (``fix nve`` / ``fix nve/sphere``)
makes exactly recoverable:

    v(n - 1/2) = v(n) - (dt / 2) f / m,     omega(n - 1/2) = omega(n) - (dt / 2) tau / (0.4 m r^2)

(frozen and prescribed-motion atoms are not integrated: their velocities are the dumped ones).
The contact dump's ``history`` column is the tangential spring *after* that step's update and
rescaling. With these, this module evaluates the law as the force loop did:

    F_n = k_n(delta) delta - gamma_n(delta) v_n                              (v_n from v(n-1/2))
    history:   capped  <=>  k_t |xi| >= mu |F_n| to round-off:  F_t = -k_t xi
               else                                                   F_t = -k_t xi - gamma_t v_tr
               (at step 0, the set-up: capped <=> k_t |xi| > mu |F_n|, F_t = -mu |F_n| xi / |xi|)
    no_history: F_t = -min(gamma_t, mu |F_n| / |v_tr|) v_tr
    off:        F_t = 0

with ``v_tr = v_t - w_r x (x_i - x_j)``, ``w_r = (c_i omega_i + c_j omega_j) / r``,
``c = r - delta / 2`` (``surface_model_default.h``) and ``m* = m_j`` when i is frozen (``m_i`` when
j is; ``pair_gran_base.h``); ``R*`` stays the pair's. A capped spring sits on the limit to
round-off after the rescaling and an uncapped one below it, so the branch is the engine's except
for springs within ``CAP_TOLERANCE`` of the limit that were not rescaled, where the two branches
differ by the dashpot of a contact that is on the verge of sliding.

``AppliedForces.balance`` is the check that this is the force that acted: for every integrated atom, the
sum of its stored contact forces plus gravity against the ``f`` LIGGGHTS applied.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from continuum.forcelaw import pair_coefficients
from continuum.material import Material
from dem_cases.errors import DemRunError

#: Prefix of the per-atom force a ``fix wall/gran ... store_force yes`` applied (``f_force_<fix id>[k]``).
WALL_FORCE_PREFIX = "f_force_"
#: A tangential spring counts as capped (rescaled onto the Coulomb limit by the step) when it lies
#: within this fraction of the limit's magnitudes below it: 1e-10 of the spring plus 1e-10 of
#: mu (|k_n delta| + |gamma_n v_n|), the scale F_n is computed to (it nearly cancels in an opening
#: contact, where a test relative to F_n alone took the wrong branch in a real run).
CAP_TOLERANCE = 1e-10
#: Moment of inertia of a solid sphere in units of m r^2 (``fix nve/sphere``'s INERTIA).
SPHERE_INERTIA = 0.4


@dataclass(frozen=True)
class AtomFrame:
    """One frame of the per-atom dump, rows sorted by id, SI units.

    ``x`` positions (m) as LIGGGHTS had them (not re-wrapped), ``v`` (m/s), ``omega`` (rad/s) or
    None without rotation, ``f`` (N) and ``torque`` (N m, None without rotation): what the step
    applied. ``integrated`` (N,) bool: the atoms velocity Verlet moves (not frozen or prescribed).
    """

    ids: np.ndarray
    types: np.ndarray
    x: np.ndarray
    v: np.ndarray
    omega: np.ndarray | None
    f: np.ndarray
    torque: np.ndarray | None
    radius: np.ndarray
    mass: np.ndarray
    integrated: np.ndarray

    def rows(self, ids) -> np.ndarray:
        """Row of each particle id (ids must be in the frame)."""
        return np.searchsorted(self.ids, np.asarray(ids).astype(np.int64))

    def half_step(self, dt: float) -> tuple[np.ndarray, np.ndarray | None]:
        """(v, omega) the force loop of this step saw: the end-of-step values less the second half
        kick. Pass ``dt = 0`` for step 0 of a run, whose forces the set-up computed from v(0)."""
        kick = np.where(self.integrated[:, None], 0.5 * dt / self.mass[:, None], 0.0)
        v = self.v - kick * self.f
        if self.omega is None:
            return v, None
        inertia = SPHERE_INERTIA * self.mass * self.radius**2
        spin = np.where(self.integrated[:, None], 0.5 * dt / inertia[:, None], 0.0)
        return v, self.omega - spin * self.torque


@dataclass(frozen=True)
class _Bodies:
    """What ``pair_coefficients`` reads of a pair, set as LIGGGHTS sets it (``pair_gran_base.h``):
    R* of the two spheres, m* the other body's mass when one is frozen, ``wall`` for a pair with a
    non-particle atom (it takes the [wall] restitution and moduli)."""

    r_eff: np.ndarray
    m_eff: np.ndarray
    wall: bool


def pair_laws(material: Material, types_i, types_j, particle_type: int = 1):
    """Per contact: (True where both atoms are particles, mu). A pair with a non-particle atom (base,
    container) has the [wall] law, as ``dem_cases.liggghts_input`` writes it."""
    both = (types_i == particle_type) & (types_j == particle_type)
    mu = np.where(both, material.contact.friction or 0.0, material.wall.friction or 0.0)
    return both, mu


def coefficients(material: Material, both, r_i, m_i, r_j, m_j, frozen_i, frozen_j, delta):
    """(k_n N/m, k_t N/m, gamma_n N s/m, gamma_t N s/m) per contact, as LIGGGHTS' force loop has them."""
    r_eff = r_i * r_j / (r_i + r_j)
    m_eff = np.where(frozen_i, m_j, np.where(frozen_j, m_i, m_i * m_j / (m_i + m_j)))
    out = [np.zeros_like(delta) for _ in range(4)]
    for mask, wall in ((both, False), (~both, True)):
        if mask.any():
            coeff = pair_coefficients(material.contact, _Bodies(r_eff[mask], m_eff[mask], wall), delta[mask],
                                      material.wall if wall else None)
            for k in range(4):
                out[k][mask] = coeff[k]
    return out


def applied_pair_forces(atoms: AtomFrame, contacts: dict, material: Material, dt: float, step: int, box_length,
                        periodic) -> dict:
    """The force on i from j that the force loop applied, per row of a ``pair/gran/local`` frame.

    ``contacts``: id_i, id_j (C,), delta (C,) m (the dumped overlap, LIGGGHTS' own number) and, for
    ``tangential history``, history (C, 3) m (the spring after the step's update). ``step``: the
    frame's step counted from the run's start (0: the set-up's forces, from v(0) and the unchanged
    spring). ``box_length`` (3,) m and ``periodic`` (3,) bool give the image LIGGGHTS used for a
    pair across a periodic boundary (the nearest one). Returns force, force_normal,
    force_tangential (C, 3) N, capped (C,) bool (the Coulomb branch was taken) and delta (C,) m.
    """
    law = material.contact
    i, j = atoms.rows(contacts["id_i"]), atoms.rows(contacts["id_j"])
    # LIGGGHTS' own arithmetic where it decides a branch: j's periodic image as x_j + L, rsq summed
    # in order, e_n = d / r as d * (1 / r), and the overlap it dumped (delta = r_i + r_j - r)
    length = np.asarray(box_length, float)
    xj = atoms.x[j].copy()
    for k in np.flatnonzero(np.asarray(periodic, bool)):
        xj[:, k] += np.rint((atoms.x[i, k] - xj[:, k]) / length[k]) * length[k]
    d = atoms.x[i] - xj
    r = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    en = d * (1.0 / r)[:, None]
    delta = np.asarray(contacts["delta"], float) if "delta" in contacts else atoms.radius[i] + atoms.radius[j] - r
    v, omega = atoms.half_step(dt if step else 0.0)
    vr = v[i] - v[j]
    vn = vr[:, 0] * en[:, 0] + vr[:, 1] * en[:, 1] + vr[:, 2] * en[:, 2]
    vt = vr - vn[:, None] * en
    if omega is not None:
        ci = atoms.radius[i] - 0.5 * delta
        cj = atoms.radius[j] - 0.5 * delta
        wr = (ci[:, None] * omega[i] + cj[:, None] * omega[j]) / r[:, None]
        vtr = vt - np.cross(wr, d)
    else:
        vtr = vt
    both, mu = pair_laws(material, atoms.types[i], atoms.types[j])
    frozen = ~atoms.integrated
    kn, kt, gn, gt = coefficients(material, both, atoms.radius[i], atoms.mass[i], atoms.radius[j], atoms.mass[j],
                                  frozen[i], frozen[j], delta)
    fn = -gn * vn + kn * delta
    limit = mu * np.abs(fn)
    # F_n is a difference of its elastic and damping parts, which nearly cancel as a contact opens:
    # what it is known to is a few ulps of their sum, not of F_n
    limit_error = CAP_TOLERANCE * mu * (np.abs(kn * delta) + np.abs(gn * vn))
    tangential = law.tangential_model
    if tangential.history:
        xi = np.asarray(contacts["history"], float)[:, :3]
        elastic = -kt[:, None] * xi
        spring = kt * np.sqrt(np.einsum("ij,ij->i", xi, xi))
        # A step tested the spring before its rescaling, which left it on the limit; the set-up of a
        # run (step 0) tests the stored spring itself, with LIGGGHTS' strict ">", and rescales only
        # the force (so with mu = 0 and no spring the dashpot acts there for one step).
        capped = spring >= limit - limit_error - CAP_TOLERANCE * spring if step else spring > limit
        ratio = np.where(capped, limit / np.where(spring > 0, spring, 1.0), 1.0)
        ft = np.where(capped[:, None], ratio[:, None] * elastic, elastic - gt[:, None] * vtr)
    elif tangential.force:
        speed = np.sqrt(np.einsum("ij,ij->i", vtr, vtr))
        capped = limit < gt * speed
        gamma = np.where(capped, limit / np.where(speed > 0, speed, 1.0), gt)
        ft = -gamma[:, None] * vtr
    else:
        capped = np.zeros(len(fn), bool)
        ft = np.zeros_like(vtr)
    fnv = fn[:, None] * en
    return dict(force=fnv + ft, force_normal=fnv, force_tangential=ft, capped=capped, delta=delta)


#: Largest relative imbalance of an atom's applied force against its stored forces: the difference
#: over the sum of the magnitudes of every force on the atom (contacts, walls, gravity, body force).
#: The rebuilt forces close it to round-off (~1e-15 in a two-particle run); a force the store does
#: not hold, or a contact force that did not act, shows as a relative imbalance of order 1e-4 and more.
BALANCE_TOLERANCE = 1e-9


def _norm(a):
    return np.sqrt(np.einsum("ij,ij->i", a, a))


class AppliedForces:
    """Frame by frame: the pair contacts' applied forces, and every integrated atom's force balance.

    ``gravity`` (3,) m/s^2 or None. The other forces are found in the per-atom dump by name: the
    walls' applied per-atom forces ``f_force_<wall>[1..3]`` (``fix wall/gran ... store_force yes``)
    and a body force along an axis ``v_body_x`` / ``_y`` / ``_z`` (N, a per-atom variable).
    """

    def __init__(self, material: Material, dt: float, box_length, periodic, gravity=None, particle_type: int = 1):
        self.material, self.dt = material, float(dt)
        self.box_length, self.periodic = np.asarray(box_length, float), np.asarray(periodic, bool)
        self.gravity = None if gravity is None else np.asarray(gravity, float)
        self.body_columns = (None, None, None)
        self.wall_columns = ()
        self.particle_type = particle_type
        self.worst = dict(imbalance=0.0, id=None, step=None)
        self.n_checked = 0
        self.dump = dict(n=0, max_relative_difference=0.0, sum_tangential_excess_N=0.0,
                         sum_tangential_applied_N=0.0)

    def atoms(self, frame) -> AtomFrame:
        """The :class:`AtomFrame` of a per-atom dump block sorted by id (``dem_cases.dumps.DumpFrame``)."""
        self.wall_columns = tuple(c for c in frame.columns if c.startswith(WALL_FORCE_PREFIX))
        self.body_columns = tuple(f"v_body_{a}" if f"v_body_{a}" in frame.columns else None for a in "xyz")
        missing = [c for c in ("fx", "fy", "fz") if c not in frame.columns]
        if self.material.contact.rotation:
            missing += [c for c in ("omegax", "omegay", "omegaz", "tqx", "tqy", "tqz") if c not in frame.columns]
        if missing:
            raise DemRunError(f"per-atom dump {frame.source}: no column {', '.join(missing)}: the applied forces "
                             f"cannot be rebuilt")
        types = frame.column("type").astype(np.int64)
        rot = self.material.contact.rotation
        return AtomFrame(frame.column("id").astype(np.int64), types, frame.columns_of("x", "y", "z"),
                         frame.columns_of("vx", "vy", "vz"),
                         frame.columns_of("omegax", "omegay", "omegaz") if rot else None,
                         frame.columns_of("fx", "fy", "fz"), frame.columns_of("tqx", "tqy", "tqz") if rot else None,
                         frame.column("radius"), frame.column("mass"), types == self.particle_type)

    def contacts(self, atoms: AtomFrame, step: int, cf: dict) -> dict:
        """The applied forces of one contact frame (fields as :func:`applied_pair_forces`), and the
        record of how far the dumped re-evaluation was from them."""
        out = applied_pair_forces(atoms, cf, self.material, self.dt, step, self.box_length, self.periodic)
        mag = _norm(out["force"])
        diff = _norm(np.asarray(cf["force"]) - out["force"])
        ok = mag > 0
        d = self.dump
        d["n"] += len(mag)
        if ok.any():
            d["max_relative_difference"] = max(d["max_relative_difference"], float((diff[ok] / mag[ok]).max()))
        d["sum_tangential_applied_N"] += float(_norm(out["force_tangential"]).sum())
        d["sum_tangential_excess_N"] += float((_norm(np.asarray(cf["force_tangential"]))
                                               - _norm(out["force_tangential"])).sum())
        return out

    def balance(self, atoms: AtomFrame, frame, pair: dict | None, cf: dict | None) -> None:
        """Adds one frame to the check: for each integrated atom, f against the sum of its pair
        contacts (``pair``: applied forces of the rows of ``cf``), walls, gravity and body force
        (``frame``: the per-atom dump block, sorted by id, which holds the walls' and body columns)."""
        step = frame.step
        total = np.zeros_like(atoms.f)
        scale = np.zeros(len(atoms.f))
        if pair is not None and len(pair["force"]):
            i, j = atoms.rows(cf["id_i"]), atoms.rows(cf["id_j"])
            np.add.at(total, i, pair["force"])
            np.add.at(total, j, -pair["force"])
            mag = _norm(pair["force"])
            np.add.at(scale, i, mag)
            np.add.at(scale, j, mag)
        if self.wall_columns:
            for k in range(0, len(self.wall_columns), 3):
                w = frame.columns_of(*self.wall_columns[k:k + 3])
                total += w
                scale += _norm(w)
        if self.gravity is not None:
            g = atoms.mass[:, None] * self.gravity
            total += g
            scale += _norm(g)
        for axis, col in enumerate(self.body_columns):
            if col is not None:
                b = frame.column(col)
                total[:, axis] += b
                scale += np.abs(b)
        rel = _norm(atoms.f - total) / np.where(scale > 0, scale, 1.0)
        rel = np.where(atoms.integrated, rel, 0.0)
        self.n_checked += int(atoms.integrated.sum())
        k = int(np.argmax(rel))
        if rel[k] > self.worst["imbalance"]:
            self.worst = dict(imbalance=float(rel[k]), id=int(atoms.ids[k]), step=int(step))

    def summary(self) -> dict:
        d = dict(self.dump)
        applied = d.pop("sum_tangential_applied_N")
        excess = d.pop("sum_tangential_excess_N")
        d["tangential_excess_fraction"] = excess / applied if applied > 0 else 0.0
        return dict(source="rebuilt from the per-atom dump (dem_cases.applied_forces)",
                    balance=dict(self.worst, atom_frames=self.n_checked, tolerance=BALANCE_TOLERANCE),
                    dumped_reevaluation=d)

    def check(self) -> None:
        """Raises DemRunError with a one-line reason when an atom's balance exceeds the tolerance."""
        w = self.worst
        if w["imbalance"] > BALANCE_TOLERANCE:
            raise DemRunError(f"force balance: particle {w['id']} at step {w['step']}: the force LIGGGHTS applied "
                             f"differs from its stored contacts, walls and body forces by {w['imbalance']:.3g} of "
                             f"their magnitude (tolerance {BALANCE_TOLERANCE:g}): a force acted that the store "
                             f"does not hold")
