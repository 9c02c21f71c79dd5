"""Which stress carries the viscosity: each contact force split into elastic, dashpot and sliding parts.

From the per-contact data of one frame (LIGGGHTS ``compute pair/gran/local``: positions, velocities,
overlap, ids; radii and masses joined from the atom dump) and the contact law (a :class:`ContactLaw`:
its tangential model, friction and pair coefficients, e.g. ``continuum.forcelaw.PairLaw``), with
LIGGGHTS' conventions (/work/shared/notes/liggghts-3.8.md): e_n = (x_i - x_j)/|x_i - x_j|,
v_n = (v_i - v_j).e_n, the force on i is

    F_i = k_n delta e_n  -  gamma_n v_n e_n  +  F_t,       (k_n, k_t, gamma_n, gamma_t) = pair_coefficients(...)

* elastic:   k_n delta e_n (+ for ``history`` the tangential spring -k_t xi while sticking);
* dashpot:   -gamma_n v_n e_n  and  -gamma_t v_tr (while the Coulomb cap does not act);
* sliding:   the tangential force while the Coulomb cap acts, -mu |F_n| v_tr/|v_tr|: dissipative but
  rate-independent friction, not a dashpot, so it is kept apart (``dissipative`` = dashpot + sliding).

v_tr is the tangential relative velocity at the contact point, v_t + (x_i - x_j) x w_r with
w_r = (c_ri omega_i + c_rj omega_j)/r, c_r = r - delta/2 (LIGGGHTS' ``vt - (delz*wr2 - dely*wr3)``);
angular velocities default to zero (``rotation = false``, fix nve, as the paper assumes).

Tangential laws. ``no_history``: F_t = -min(gamma_t, mu|F_n|/|v_tr|) v_tr; the cap acts when
gamma_t |v_tr| > mu |F_n| and the contact is then "sliding". ``off``: no tangential force.
``history`` (Mindlin-like spring, not a member of the paper's family): F_t depends on the contact's
past, so the measured tangential force is required. LIGGGHTS 3.8 (tangential_model_history.h): if
k_t |xi| > mu |F_n| the spring is rescaled to the cap and no damping is applied, so |F_t| = mu |F_n|
exactly; otherwise F_t = -k_t xi - gamma_t v_tr, not re-capped (|F_t| may exceed the cap). Hence a
contact is sliding when | |F_t| - mu |F_n| | <= ``SLIDING_RTOL`` mu |F_n| (F_t is then all sliding),
else sticking: dashpot = -gamma_t v_tr and elastic = F_t - dashpot. A sticking contact within
SLIDING_RTOL of the cap would be misread as sliding; the tolerance is set by the dump precision.

Stress (Pa) of a region of volume V, positive in compression like every stress of the workbench
(``coarse.fields``): sigma_ab = (1/V) sum_c f_a (x_i - x_j)_b with f the force on i (minimum image
in periodic boxes), so -d(sigma_ab)/dx_b is the force density. In simple shear u_x = gamma_dot y
the kernel of (27) gives sigma_xy = -rho nu gamma_dot and sigma_yx = -rho lambda gamma_dot / 2
(isotropic contacts). Density convention: rho is the bulk
density, particle mass per unit volume of the region, rho = n m = phi rho_s, the one for which
continuum.kernel's kappa = n/m makes rho nu = n^2 (2 pi/15) Int [c_n + 4 c_t] s^4 ds, and for which
rho nu with nu from ``continuum.kernel.measured_coefficients`` equals (2/V) sum_c w_nu.
Only particle-particle contacts are split; wall and base contacts are not in ``pair/gran/local``.
``pair/gran/local`` writes the wrapped position of j for a periodic contact (pass ``box_lengths_m``)
and the atom's own velocity; in a box sheared with ``fix deform ... remap v`` (Lees-Edwards) the
image's velocity differs by the box's shear velocity, which the caller must add to ``v_j``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from coarse.analysis import Analysis, FrameData, System
from coarse.errors import CoarseInputError

#: ``history``: a contact is sliding when |F_t| equals mu |F_n| to this relative tolerance (a 6-digit
#: ``%g`` dump gives ~1e-5; dump with ``%.10g`` or better).
SLIDING_RTOL = 2e-5
#: |b| must match r_i + r_j - delta to this fraction of r_i + r_j (else positions and overlap disagree,
#: e.g. a periodic image not taken).
BRANCH_RTOL = 1e-2


def _vec(name, a, n):
    arr = np.asarray(a, dtype=float)
    if arr.shape == (3,) and n == 1:  # one contact given as plain 3-vectors
        arr = arr[None, :]
    if arr.size == 0 and n == 0:  # a frame without contacts
        arr = arr.reshape(0, 3)
    if arr.shape != (n, 3):
        raise CoarseInputError(f"{name}: shape {arr.shape}; must be ({n}, 3)")
    if not np.all(np.isfinite(arr)):
        raise CoarseInputError(f"{name}: contains non-finite values")
    return arr


def _col(name, a, n, positive=False):
    arr = np.asarray(a, dtype=float)
    if arr.shape != (n,):
        raise CoarseInputError(f"{name}: shape {arr.shape}; must be ({n},)")
    if not np.all(np.isfinite(arr)):
        raise CoarseInputError(f"{name}: contains non-finite values")
    if positive and np.any(arr <= 0):
        raise CoarseInputError(f"{name}: min {arr.min()!r}; must be > 0")
    return arr


@dataclass(frozen=True)
class ContactData:
    """Particle-particle contacts of one frame, each pair once, SI units.

    ``x_i``, ``x_j`` (n, 3) m; ``v_i``, ``v_j`` (n, 3) m/s; ``delta`` overlap (n,) m (take it from the
    dump, never from float32 positions); ``r_i``, ``r_j`` m; ``m_i``, ``m_j`` kg; optional ``id_i``,
    ``id_j``; ``omega_i``, ``omega_j`` (n, 3) rad/s (None: no rotation); ``force_tangential`` (n, 3) N,
    LIGGGHTS' tangential force on i (required for ``history``); ``force`` (n, 3) N, its total force on
    i (optional, for the check ``max_force_mismatch``); ``force_normal`` (n, 3) N, its normal force on i
    (optional: when given, the Coulomb cap mu |F_n| is taken from it, as LIGGGHTS applied it).

    Measured on a stored glass inclined run (hertz + history, rotation, 6 frames): the reconstructed
    force equals LIGGGHTS' to 3e-15 for every non-periodic contact; for contacts across a periodic
    boundary ``pair/gran/local`` used the ghost atom's velocity from the start of the step while
    the dump has the end-of-step one, so those differ by O(dt a) (up to 2% of their force there).
    The split uses the dumped velocities for both atoms (consistent); the cap test prefers the
    dumped normal force because that is the one LIGGGHTS capped with.
    """

    x_i: np.ndarray
    x_j: np.ndarray
    v_i: np.ndarray
    v_j: np.ndarray
    delta: np.ndarray
    r_i: np.ndarray
    r_j: np.ndarray
    m_i: np.ndarray
    m_j: np.ndarray
    id_i: np.ndarray | None = None
    id_j: np.ndarray | None = None
    omega_i: np.ndarray | None = None
    omega_j: np.ndarray | None = None
    force_tangential: np.ndarray | None = None
    force: np.ndarray | None = None
    force_normal: np.ndarray | None = None

    def __post_init__(self):
        d = np.atleast_1d(np.asarray(self.delta, dtype=float))
        n = d.shape[0]
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("delta", _col("delta", d, n))
        for k in ("x_i", "x_j", "v_i", "v_j"):
            set_(k, _vec(k, getattr(self, k), n))
        for k in ("r_i", "r_j", "m_i", "m_j"):
            set_(k, _col(k, np.broadcast_to(np.asarray(getattr(self, k), dtype=float), (n,)), n, positive=True))
        for k in ("omega_i", "omega_j", "force_tangential", "force", "force_normal"):
            if getattr(self, k) is not None:
                set_(k, _vec(k, getattr(self, k), n))
        if (self.omega_i is None) != (self.omega_j is None):
            raise CoarseInputError("omega_i, omega_j: give both or neither")

    @property
    def n(self) -> int:
        return len(self.delta)


@dataclass(frozen=True)
class ContactSplit:
    """Per-contact forces on i (N, (n, 3)): ``elastic``, ``dashpot`` (of which ``dashpot_normal``),
    ``sliding`` (their sum is the contact force), the dashpot coefficients ``gamma_n``, ``gamma_t``
    (N s/m), the branch vectors ``branch_m`` = x_j - x_i (minimum image), contact midpoints,
    ``sliding_mask`` (the Coulomb cap acts), and ``max_force_mismatch``: max |F_ours - F_LIGGGHTS| /
    max |F_LIGGGHTS| when the measured force was given (None otherwise)."""

    elastic_N: np.ndarray
    dashpot_N: np.ndarray
    sliding_N: np.ndarray
    branch_m: np.ndarray
    midpoint_m: np.ndarray
    sliding_mask: np.ndarray
    tangential: str
    max_force_mismatch: float | None
    notes: tuple = field(default_factory=tuple)
    dashpot_normal_N: np.ndarray | None = None  # the normal dashpot's share of dashpot_N
    gamma_n: np.ndarray | None = None  # N s/m, per contact
    gamma_t: np.ndarray | None = None  # N s/m, per contact
    #: W per contact: the power each dissipative part takes out of the pair's motion, -F_part . v_rel
    #: at the contact point (gamma_n v_n^2, gamma_t |v_t|^2, mu |F_n| |v_t|)
    power_normal_W: np.ndarray | None = None
    power_tangential_W: np.ndarray | None = None
    power_sliding_W: np.ndarray | None = None
    #: J per contact: the energy stored in the normal spring (|F_el,n| delta / (p + 1)) and, for
    #: ``history`` while sticking, in the tangential spring (|F_t,el|^2 / (2 k_t))
    elastic_energy_J: np.ndarray | None = None

    @property
    def total_N(self) -> np.ndarray:
        return self.elastic_N + self.dashpot_N + self.sliding_N

    @property
    def n_sliding(self) -> int:
        return int(self.sliding_mask.sum())


class ContactLaw(Protocol):
    """What the split needs of a contact law (``continuum.forcelaw.PairLaw`` is one)."""

    tangential: str  # the tangential model's name ("no_history", "history", "off"), as reported
    tangential_force: bool  # is there a tangential force at all (False: "off")
    tangential_history: bool  # does it depend on the contact's past (a spring: "history"), so is measured
    friction: float  # Coulomb coefficient mu
    elastic_energy_factor: float  # E = factor |F_elastic,n| delta (1/2 for a linear spring, 2/5 for Hertz)

    def coefficients(self, r_i, m_i, r_j, m_j, delta):
        """(k_n N/m, k_t N/m, gamma_n N s/m, gamma_t N s/m) per contact, elementwise over arrays."""


def _coefficients(contact: ContactLaw, data: ContactData):
    """(k_n, k_t, gamma_n, gamma_t) per contact from the law's pair coefficients.

    One call per distinct (r_i, m_i, r_j, m_j) with the overlaps as an array (one call in a
    monodisperse packing); in a polydisperse one, where every pair differs, one call with the radii
    and masses as arrays (Pair's reduced radius and mass are elementwise), else per contact.
    """
    n = data.n
    out = [np.empty(n) for _ in range(4)]
    if n == 0:
        return out
    keys = np.column_stack([data.r_i, data.m_i, data.r_j, data.m_j])
    if np.all(keys == keys[0]):  # monodisperse: one group, without np.unique's sort of the rows
        uniq, inverse = keys[:1], np.zeros(n, dtype=np.intp)
    else:
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = np.asarray(inverse).reshape(-1)
    if len(uniq) > 64:
        try:
            vals = contact.coefficients(data.r_i, data.m_i, data.r_j, data.m_j, data.delta)
            return [np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for v in vals]
        except TypeError:  # a model whose formula takes scalars only (hooke's math.sqrt): per group below
            pass
    for g, (ri, mi, rj, mj) in enumerate(uniq):
        sel = inverse == g
        vals = contact.coefficients(float(ri), float(mi), float(rj), float(mj), data.delta[sel])
        for arr, v in zip(out, vals):
            arr[sel] = np.broadcast_to(np.asarray(v, dtype=float), (int(sel.sum()),))
    return out


def _on_the_cap(ft_mag, cap):
    """Sliding ``history`` contacts: |F_t| on the cap mu |F_n|; with a zero cap (mu = 0, or no normal
    force) the capped spring and force are zero, not a sticking spring cancelling the dashpot."""
    return ((np.abs(ft_mag - cap) <= SLIDING_RTOL * cap) & (cap > 0)) | ((cap == 0) & (ft_mag == 0))


def split_forces(contact: ContactLaw, data: ContactData, box_lengths_m=None) -> ContactSplit:
    """Split every contact force into elastic, dashpot and sliding parts (module doc).

    ``box_lengths_m``: (3,) periodic lengths (m; None or inf for non-periodic directions) for the
    minimum-image branch vector. Raises CoarseInputError if a branch length disagrees with
    r_i + r_j - delta by more than ``BRANCH_RTOL`` (wrong image or mismatched columns), or if the
    law is ``history`` and ``force_tangential`` is missing.
    """
    traits = (getattr(contact, "tangential_force", None), getattr(contact, "tangential_history", None))
    if not all(isinstance(t, bool) for t in traits):
        raise CoarseInputError(f"contact: {type(contact).__name__}; must be a contact law with tangential "
                               "no_history, history or off (e.g. continuum.forcelaw.PairLaw)")
    n = data.n
    b = data.x_j - data.x_i
    if box_lengths_m is not None:
        L = np.asarray(box_lengths_m, dtype=float)
        if L.shape != (3,) or np.any(~(L > 0)):
            raise CoarseInputError(f"box_lengths_m = {box_lengths_m!r}: must be 3 lengths > 0 (m; inf: not periodic)")
        per = np.isfinite(L)
        b[:, per] -= L[per] * np.round(b[:, per] / L[per])
    dist = np.linalg.norm(b, axis=1)
    expect = data.r_i + data.r_j - data.delta
    off = np.abs(dist - expect) > BRANCH_RTOL * (data.r_i + data.r_j)
    if off.any():
        k = int(np.argmax(off))
        raise CoarseInputError(f"contact {k}: |x_j - x_i| = {dist[k]!r} m but r_i + r_j - delta = {expect[k]!r} m; "
                               "positions and overlap disagree (periodic image? pass box_lengths_m)")
    history = contact.tangential_force and contact.tangential_history
    if history and data.force_tangential is None:
        raise CoarseInputError(f"force_tangential: required for tangential = {contact.tangential!r} (the spring force "
                               "depends on the contact's past); dump it with compute pair/gran/local force_tangential")
    e_n = -b / dist[:, None]
    kn, kt, gn, gt = _coefficients(contact, data)
    v_rel = data.v_i - data.v_j
    v_n = np.sum(v_rel * e_n, axis=1)
    v_t = v_rel - v_n[:, None] * e_n
    if data.omega_i is not None:
        c_i = (data.r_i - 0.5 * data.delta)[:, None]
        c_j = (data.r_j - 0.5 * data.delta)[:, None]
        w_r = (c_i * data.omega_i + c_j * data.omega_j) / dist[:, None]
        v_t = v_t + np.cross(-b, w_r)  # (x_i - x_j) x w_r
    f_n = kn * data.delta - gn * v_n
    elastic = (kn * data.delta)[:, None] * e_n
    dashpot = (-gn * v_n)[:, None] * e_n
    sliding = np.zeros((n, 3))
    mask = np.zeros(n, dtype=bool)
    notes = []
    mu = contact.friction
    speed = np.linalg.norm(v_t, axis=1)
    # LIGGGHTS' cap is mu |F_n| with its own F_n; ours differs by the half-step velocity (see ContactData).
    fn_cap = np.abs(f_n) if data.force_normal is None else np.linalg.norm(data.force_normal, axis=1)
    if contact.tangential_force and not history:
        cap = mu * fn_cap
        mask = gt * speed > cap
        with np.errstate(divide="ignore", invalid="ignore"):
            unit = np.where(speed[:, None] > 0, v_t / speed[:, None], 0.0)
        dashpot = dashpot + np.where(mask[:, None], 0.0, -gt[:, None] * v_t)
        sliding = np.where(mask[:, None], -cap[:, None] * unit, 0.0)
    elif history:
        ft = data.force_tangential
        cap = mu * fn_cap
        mask = _on_the_cap(np.linalg.norm(ft, axis=1), cap)
        damp_t = -gt[:, None] * v_t
        dashpot = dashpot + np.where(mask[:, None], 0.0, damp_t)
        elastic = elastic + np.where(mask[:, None], 0.0, ft - damp_t)
        sliding = np.where(mask[:, None], ft, 0.0)
        notes.append("tangential = history: the spring -k_t xi is elastic while sticking (not in the paper's family); "
                     f"sliding when |F_t| = mu |F_n| to {SLIDING_RTOL:g}")
    # no tangential force (tangential = off): nothing to add.
    mismatch = None
    if data.force is not None:
        scale = float(np.max(np.linalg.norm(data.force, axis=1))) if n else 0.0
        diff = float(np.max(np.linalg.norm(elastic + dashpot + sliding - data.force, axis=1))) if n else 0.0
        mismatch = diff / scale if scale > 0 else diff
    mid = data.x_i + 0.5 * b
    dashpot_normal = (-gn * v_n)[:, None] * e_n
    dashpot_tangential = dashpot - dashpot_normal
    # the tangential parts act at the contact point, whose relative velocity is v_t (with rotation)
    power = {name: -np.sum(force * v, axis=1) for name, force, v in (
        ("normal", dashpot_normal, v_rel), ("tangential", dashpot_tangential, v_t), ("sliding", sliding, v_t))}
    f_el_n = np.abs(kn * data.delta)
    energy = getattr(contact, "elastic_energy_factor", 0.5) * f_el_n * data.delta
    if history:
        spring_t = elastic - (kn * data.delta)[:, None] * e_n
        with np.errstate(divide="ignore", invalid="ignore"):
            energy = energy + np.where(kt > 0, np.sum(spring_t * spring_t, axis=1) / (2.0 * kt), 0.0)
    return ContactSplit(elastic, dashpot, sliding, b, mid, mask, contact.tangential, mismatch, tuple(notes),
                        dashpot_normal_N=dashpot_normal, gamma_n=np.asarray(gn, float), gamma_t=np.asarray(gt, float),
                        power_normal_W=power["normal"], power_tangential_W=power["tangential"],
                        power_sliding_W=power["sliding"], elastic_energy_J=energy)


# --------------------------------------------------------------------------------------------------
# Stresses of a region and the comparison with the kernel
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StressParts:
    """Contact stress tensors (Pa, (3, 3), sigma_ab = (1/V) sum f_a (x_i - x_j)_b, compression positive) of a region:
    ``elastic``, ``dashpot``, ``sliding``, their sum ``total``; ``dissipative`` = dashpot + sliding."""

    elastic_pa: np.ndarray
    dashpot_pa: np.ndarray
    sliding_pa: np.ndarray
    volume_m3: float
    n_contacts: int
    n_sliding: int

    @property
    def total_pa(self) -> np.ndarray:
        return self.elastic_pa + self.dashpot_pa + self.sliding_pa

    @property
    def dissipative_pa(self) -> np.ndarray:
        return self.dashpot_pa + self.sliding_pa


def region_stress(split: ContactSplit, volume_m3: float, mask=None) -> StressParts:
    """Contact stress parts of the contacts selected by ``mask`` (bool (n,), e.g. midpoints inside the
    region; None: all, for a periodic box whose volume is ``volume_m3``) over the region volume (m^3).

    Assigning each contact wholly to the region holding its midpoint is exact for the whole box
    and, for a slab, accurate when the slab is many diameters thick.
    """
    V = float(volume_m3)
    if not (V > 0 and math.isfinite(V)):
        raise CoarseInputError(f"volume_m3 = {volume_m3!r}: must be a finite volume > 0 (m^3)")
    n = split.branch_m.shape[0]
    sel = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if sel.shape != (n,):
        raise CoarseInputError(f"mask: shape {sel.shape}; must be ({n},)")
    b = -split.branch_m[sel]  # x_i - x_j: compression positive

    def tensor(f):
        return np.einsum("ca,cb->ab", f[sel], b) / V

    return StressParts(tensor(split.elastic_N), tensor(split.dashpot_N), tensor(split.sliding_N), V,
                       int(sel.sum()), int(split.sliding_mask[sel].sum()))


def viscous_stress(nu_m2_s: float, rho_kg_m3: float, strain_rate_1_s: float) -> float:
    """-rho nu gamma_dot (Pa): the shear stress sigma_xy (27) predicts in simple shear u_x = gamma_dot y
    (compression positive: a positive shear rate gives a negative sigma_xy).

    ``rho_kg_m3`` is the bulk density (particle mass per unit volume of the region, phi rho_s), the
    convention of continuum.kernel (kappa = n/m); ``nu_m2_s`` the kernel's kinematic nu.
    """
    for name, v in (("nu_m2_s", nu_m2_s), ("rho_kg_m3", rho_kg_m3)):
        if not (math.isfinite(float(v)) and float(v) >= 0):
            raise CoarseInputError(f"{name} = {v!r}: must be a finite number >= 0")
    if not math.isfinite(float(strain_rate_1_s)):
        raise CoarseInputError(f"strain_rate_1_s = {strain_rate_1_s!r}: must be finite (1/s)")
    return -(float(rho_kg_m3) * float(nu_m2_s) * float(strain_rate_1_s))


@dataclass(frozen=True)
class ShearComparison:
    """The dissipative shear stress of the DEM against the kernel's viscous stress (Pa).

    ``dashpot_pa`` = sigma^dashpot_{flow,gradient}; ``dissipative_pa`` adds sliding; ``elastic_pa`` the
    elastic part of the same component; ``predicted_pa`` = -rho nu gamma_dot (compression positive,
    as every stress here); ``ratio`` = dashpot /
    predicted (with ``ratio_se`` from the strain-rate error when given). ``transposed_*``:
    sigma_{gradient,flow}, predicted -rho lambda gamma_dot / 2 when lambda is given."""

    flow_axis: int
    gradient_axis: int
    strain_rate_1_s: float
    rho_kg_m3: float
    nu_m2_s: float
    dashpot_pa: float
    dissipative_pa: float
    elastic_pa: float
    predicted_pa: float
    ratio: float
    ratio_se: float | None
    transposed_dashpot_pa: float
    transposed_predicted_pa: float | None
    n_contacts: int
    n_sliding: int
    meaningful: bool
    reason: str = ""


def compare_dissipative_shear(parts: StressParts, flow_axis: int, gradient_axis: int, strain_rate_1_s: float,
                              nu_m2_s: float, rho_kg_m3: float, strain_rate_se_1_s: float | None = None,
                              lambda_m2_s: float | None = None) -> ShearComparison:
    """sigma^dashpot_{flow,gradient} against -rho nu gamma_dot for the measured strain rate d u_flow/d x_gradient.

    Not meaningful if the strain rate is zero (nothing to compare) or the region has no contacts.
    """
    for name, ax in (("flow_axis", flow_axis), ("gradient_axis", gradient_axis)):
        if ax not in (0, 1, 2):
            raise CoarseInputError(f"{name} = {ax!r}: must be 0, 1 or 2 (x, y, z)")
    if flow_axis == gradient_axis:
        raise CoarseInputError(f"gradient_axis = {gradient_axis!r}: must differ from flow_axis")
    f, g = flow_axis, gradient_axis
    pred = viscous_stress(nu_m2_s, rho_kg_m3, strain_rate_1_s)
    tpred = None if lambda_m2_s is None else 0.5 * viscous_stress(lambda_m2_s, rho_kg_m3, strain_rate_1_s)
    dash = float(parts.dashpot_pa[f, g])
    ok, why = True, ""
    if parts.n_contacts == 0:
        ok, why = False, "no contacts in the region"
    elif strain_rate_1_s == 0 or pred == 0:
        ok, why = False, "zero strain rate or zero nu: no viscous stress to compare"
    ratio = dash / pred if ok else math.nan
    rse = None
    if ok and strain_rate_se_1_s is not None:
        rse = abs(ratio) * abs(float(strain_rate_se_1_s) / float(strain_rate_1_s))
    return ShearComparison(f, g, float(strain_rate_1_s), float(rho_kg_m3), float(nu_m2_s), dash,
                           float(parts.dissipative_pa[f, g]), float(parts.elastic_pa[f, g]), pred, ratio, rse,
                           float(parts.dashpot_pa[g, f]), tpred, parts.n_contacts, parts.n_sliding, ok, why)


# --------------------------------------------------------------------------------------------------
# The split as an analysis of the pass
# --------------------------------------------------------------------------------------------------
def frame_contact_data(data: FrameData) -> ContactData | None:
    """The flowing particle pairs of a frame as :class:`ContactData` (None without contacts)."""
    split = data.split
    if split is None:
        return None
    s, f, c = data.system, data.frame, data.frame.contacts
    keep = split.pair_mask
    ii, jj = split.index_i, split.index_j
    opt = lambda key: c[key][keep] if c.get(key) is not None else None  # noqa: E731
    return ContactData(x_i=c["pos_i"][keep], x_j=c["pos_j"][keep], v_i=f.velocity[ii], v_j=f.velocity[jj],
                       delta=data.delta[keep], r_i=s.radius[ii], r_j=s.radius[jj], m_i=s.mass[ii], m_j=s.mass[jj],
                       omega_i=None if f.omega is None else f.omega[ii], omega_j=None if f.omega is None else f.omega[jj],
                       force_tangential=opt("force_tangential"), force=opt("force"),
                       # LIGGGHTS' own |F_n| for the cap test (ghost velocities across periodic
                       # boundaries are those of the start of the step)
                       force_normal=opt("force_normal"))
