"""Linear response of a granular packing about its prepared state: mass, stiffness and damping
matrices, the DEM's own time integration of M q'' + C q' + K q = f0, and the mode projections.

Arrays in, arrays out (SI units); reading a run store is ``dem_cases.linear_response_io``'s job.

Degrees of freedom. q = (u_1 .. u_N, theta_1 .. theta_N): 3 translations (m) per grain, and 3
rotations (rad) per grain when the material rotates (``rotation=True``, LIGGGHTS ``fix nve/sphere``);
without rotation (``fix nve``) the angular velocities stay exactly 0 and only the 3N translations
are kept. M is diagonal: m_i for translations, the solid sphere's I_i = (2/5) m_i r_i^2 (kg m^2) for
rotations.

One contact c between i and j (LIGGGHTS' conventions, ``continuum.forcelaw``): branch vector
d = x_i - x_j (minimum image in a periodic box), r = |d|, n = d/r, overlap delta = r_i + r_j - r,
lever arms c_i = r_i - delta/2, c_j = r_j - delta/2, P = I - n n^T. The relative motion at the
contact, linear in q:

    normal      s_n = n . (u_i - u_j)                                   B_n = [n^T, -n^T, 0, 0]
    tangential  s_t = P (u_i - u_j) + n x (c_i theta_i + c_j theta_j)    B_t = [P, -P, c_i [n]x, c_j [n]x]

(the rotational part is LIGGGHTS' v_tr = v_t + d x (c_i w_i + c_j w_j)/r, pinned against a
two-particle run to 2e-16; the torques on i and j are -c_i n x F_t and -c_j n x F_t, so that the
generalised force is B_t^T F_t and every matrix below is symmetric). The contact's matrices:

    K_c = k_n' B_n^T B_n + k_t B_t^T B_t - (F_n / r) G - T,   G = [[P, -P], [-P, P]] on (u_i, u_j)
    C_c = g_n  B_n^T B_n + g_t B_t^T B_t

* k_n' = dF_n/d delta, the tangent normal stiffness at the contact's overlap: the law's k_n times its
  force exponent p (Hooke: p = 1, k_n' = k_n; Hertz: F_n = k_n(delta) delta with k_n ~ sqrt(delta),
  p = 3/2, k_n' = 2 Y* sqrt(R* delta)); ``NormalLaw.force_exponent``.
* k_t: the ``tangential history`` spring as LIGGGHTS has it, F_t = -k_t(delta) xi (hooke/stiffness:
  kt; hertz: 8 G* sqrt(R* delta), Mindlin), at the reference overlap; 0 for ``no_history`` and ``off``.
* g_n = gamma_n, g_t = gamma_t (N s/m): the dashpots as LIGGGHTS computes them (the */stiffness laws'
  gamman m*, gammat m*; hertz's -2 sqrt(5/6) beta sqrt(S m*)), at the reference overlap; g_t = 0
  for ``off``.
* The prestress (geometric) terms: the elastic normal force F_n = k_n delta > 0 (repulsive) turns
  with the branch vector, dF_i = F_n dn = (F_n / r) P (du_i - du_j): a compressed contact softens
  the relative motion perpendicular to its branch. An elastic tangential force F (``history``)
  changes with the geometry as LIGGGHTS' algorithm makes it: the spring is projected onto the new
  tangent plane (dF = -n (F . du)/r), k_t follows the overlap (dF = -(d ln k_t/d delta) F (n . du):
  F/(2 delta) for Hertz-Mindlin, 0 for Hooke), and the torques -c n x F follow n, c and F
  (``_tangential_geometric``). These tangential terms make K non-symmetric (LIGGGHTS' spring update
  is not derived from a potential); they vanish for ``no_history``. ``prestress=False`` leaves all of
  them out (T above is the tangential part).

Left out, as second order: the change of the dashpot coefficients and of their directions with the
motion (velocity times displacement); contacts that open or close (the contact set of the reference
state is kept: an opening contact stays a spring in tension).

Sliding contacts (the Coulomb branch LIGGGHTS took, ``sliding``) are not linear. While a contact
slides LIGGGHTS applies |F_t| = mu |F_n| along the spring and no tangential dashpot (``history``), or
the capped viscous force (``no_history``): such a contact is taken as sliding on: its tangential
spring and dashpot are dropped (k_t = g_t = 0), its present tangential force stays in f0, and its
normal channel is kept. ``LinearSystem.n_sliding`` counts them.

Residual force f0: the elastic contact forces at the reference state (the packing is at rest but
not exactly in balance): M q'' = f0 - K q - C q'.

Time integration (``integrate``): LIGGGHTS' velocity Verlet, step for step as the DEM does it: half
kick, drift, force from the new positions and the *half-step* velocities (LIGGGHTS evaluates the
dashpots in the force loop between the two half kicks), half kick. For the same time step the
linear trajectory differs from the DEM's only by the linearisation.

Stability. Undamped, the scheme is stable if and only if h omega_max < 2, omega_max^2 the largest
eigenvalue of M^-1/2 K M^-1/2 (of K's symmetric part where the tangential terms make K
non-symmetric); with C = 0 it conserves the modified energy
E_h = 1/2 v^T M v + 1/2 q^T (K - (h^2/4) K M^-1 K) q to round-off. A pure dashpot is stable if and
only if h c_max <= 2, c_max the largest eigenvalue of M^-1/2 C M^-1/2. For one channel with both,
h omega <= 2 (sqrt(1 + zeta^2) - zeta) (``dem_cases/timestep.py``). ``stability_limits`` computes
the three numbers (the last at zeta = c_max/(2 omega_max), a guide only: K and C do not commute).
``integrate`` refuses a step above the first two and checks a posteriori that the energy
1/2 v^T M v + 1/2 q^T K q - f0.q never rose above its start by more than ``ENERGY_RISE_TOLERANCE``
of it (with C positive semi-definite and K symmetric positive semi-definite it cannot), and says by
how much it did. The dashpot on the half-step velocity biases a damped mode's rate: one mode of
rate Gamma decays by sqrt(1 - 2 h Gamma) per step, at -ln(1 - 2 h Gamma)/(2 h) ~ Gamma (1 + h Gamma);
the DEM, stepped alike, carries the same bias.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from continuum.errors import ContinuumInputError
from continuum.forcelaw import Pair, pair_coefficients
from continuum.material import Contact

#: Energy may not rise above its start by more than this fraction (a posteriori stability check): an
#: unstable step grows exponentially, by orders of magnitude within the run; a stable one only
#: fluctuates, by O((h omega)^2) of the share of the energy in the fastest modes.
ENERGY_RISE_TOLERANCE = 1e-3


@dataclass(frozen=True)
class ContactSet:
    """The linearised contacts: pairs (i, j) (row indices, C,), per contact the tangent normal
    stiffness ``k_normal_N_m`` (dF_n/d delta), the tangential spring ``k_tangential_N_m``, the dashpots
    ``c_normal_N_s_m`` and ``c_tangential_N_s_m``, the elastic normal force ``normal_force_N`` (k_n
    delta, > 0 repulsive), the elastic tangential force on i ``tangential_force_N`` (C, 3) (-k_t xi
    for ``history``; zeros otherwise), ``sliding`` (C,) bool (dropped tangential channel),
    ``log_kt_slope_1_m`` (C,) d ln k_t / d delta (1/m)."""

    i: np.ndarray
    j: np.ndarray
    k_normal_N_m: np.ndarray
    k_tangential_N_m: np.ndarray
    c_normal_N_s_m: np.ndarray
    c_tangential_N_s_m: np.ndarray
    normal_force_N: np.ndarray
    tangential_force_N: np.ndarray
    sliding: np.ndarray
    log_kt_slope_1_m: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.i)


def linearised_contacts(contact: Contact, i, j, radius_m, mass_kg, delta_m, sliding=None, spring_m=None,
                        tangential_force_N=None) -> ContactSet:
    """The ContactSet of particle-particle contacts of material law ``contact`` (LIGGGHTS coefficients).

    ``i``, ``j`` (C,) row indices into ``radius_m``/``mass_kg`` (N,); ``delta_m`` (C,) overlaps (m);
    ``sliding`` (C,) the Coulomb branch flag (default none). The elastic tangential force on i of a
    ``history`` contact (N, (C, 3)): ``tangential_force_N`` if given, else -k_t xi from the spring
    ``spring_m`` (C, 3) (m), else zero.
    """
    i, j = np.asarray(i, int), np.asarray(j, int)
    r, m = np.asarray(radius_m, float), np.asarray(mass_kg, float)
    delta = np.asarray(delta_m, float)
    if np.any(delta < 0):
        raise ContinuumInputError(f"delta_m: min {delta.min():.3g} m; a contact has a positive overlap")
    kn, kt, gn, gt = pair_coefficients(contact, Pair(r[i], m[i], r[j], m[j]), delta)
    p = contact.normal_law.force_exponent
    sliding = np.zeros(len(i), bool) if sliding is None else np.asarray(sliding, bool)
    hist = contact.tangential_model.history
    kt_law = kt
    kt = np.where(sliding, 0.0, kt if hist else 0.0)
    gt = np.where(sliding, 0.0, gt if contact.tangential_model.force else 0.0)
    ft = np.zeros((len(i), 3))
    if hist and tangential_force_N is not None:
        ft = np.array(tangential_force_N, float).reshape(len(i), 3)
    elif hist and spring_m is not None:
        ft = -kt_law[:, None] * np.asarray(spring_m, float)[:, :3]
        if np.any(sliding):  # on the Coulomb branch the force is the spring rescaled to mu |F_n|
            fn = kn * delta
            mag = np.linalg.norm(ft, axis=1)
            scale = np.where(sliding & (mag > 0), contact.friction * np.abs(fn) / np.where(mag > 0, mag, 1.0), 1.0)
            ft = ft * np.minimum(scale, 1.0)[:, None]
    # d ln k_t / d delta (1/m): k_t ~ delta^(p - 1) (Hertz-Mindlin sqrt(delta), Hooke constant)
    slope = np.where(delta > 0, (p - 1.0) / np.where(delta > 0, delta, 1.0), 0.0)
    return ContactSet(i, j, p * kn, kt, gn, gt, kn * delta, ft, sliding, slope)


@dataclass
class LinearSystem:
    """M q'' + C q' + K q = f0 about a reference state (module doc). ``mass`` (n,) the diagonal of M
    (kg, kg m^2); ``stiffness`` K (N/m, N, N m per unit of q) and ``damping`` C (N s/m ...), (n, n)
    CSR; ``f0`` (n,) the residual elastic forces and torques (N, N m); ``n_particles``,
    ``rotation``; ``position_m`` (N, 3) the reference positions; ``n_contacts``, ``n_sliding``."""

    mass: np.ndarray
    stiffness: sp.csr_matrix
    damping: sp.csr_matrix
    f0: np.ndarray
    n_particles: int
    rotation: bool
    position_m: np.ndarray
    n_contacts: int
    n_sliding: int
    info: dict = field(default_factory=dict)
    #: B_n (C, n_dof) and B_t (3C, n_dof): each contact's normal and tangential relative motion
    normal_operator: sp.csr_matrix | None = None
    tangential_operator: sp.csr_matrix | None = None

    @property
    def n_dof(self) -> int:
        return len(self.mass)

    def with_damping(self, damping: sp.csr_matrix | None) -> "LinearSystem":
        """The same system with another damping matrix (None: C = 0, pure transfer)."""
        c = sp.csr_matrix((self.n_dof, self.n_dof)) if damping is None else damping
        return LinearSystem(self.mass, self.stiffness, c, self.f0, self.n_particles, self.rotation, self.position_m,
                            self.n_contacts, self.n_sliding, dict(self.info), self.normal_operator,
                            self.tangential_operator)


    def without_residual_force(self) -> "LinearSystem":
        """The same system with f0 = 0: by linearity the motion from v(0) alone, without the packing's
        static relaxation under its residual forces (which the full system adds on top)."""
        return dataclasses.replace(self, f0=np.zeros_like(self.f0), info=dict(self.info))


def minimum_image(d, box_length_m, periodic):
    """Branch vectors d (C, 3) folded to the nearest image along the periodic axes (m)."""
    d = np.array(d, float)
    length = np.asarray(box_length_m, float)
    for k in np.flatnonzero(np.asarray(periodic, bool)):
        d[:, k] -= np.rint(d[:, k] / length[k]) * length[k]
    return d


def _cross_matrix(n):
    """[n]x (C, 3, 3): [n]x a = n x a."""
    z = np.zeros(len(n))
    return np.stack([np.stack([z, -n[:, 2], n[:, 1]], -1), np.stack([n[:, 2], z, -n[:, 0]], -1),
                     np.stack([-n[:, 1], n[:, 0], z], -1)], 1)


def assemble(position_m, radius_m, mass_kg, contacts: ContactSet, box_length_m, periodic, rotation: bool,
             prestress: bool = True) -> LinearSystem:
    """M, K, C and f0 (module doc) for N grains at ``position_m`` (N, 3) with ``radius_m``, ``mass_kg``
    (N,), the linearised ``contacts``, in a box of ``box_length_m`` (3,) periodic along ``periodic``
    (3,) bool (minimum image)."""
    x = np.asarray(position_m, float)
    rad, m = np.asarray(radius_m, float), np.asarray(mass_kg, float)
    n_p = len(x)
    if x.shape != (n_p, 3) or rad.shape != (n_p,) or m.shape != (n_p,):
        raise ContinuumInputError(f"position_m {x.shape}, radius_m {rad.shape}, mass_kg {m.shape}: expected "
                                  f"(N, 3), (N,), (N,)")
    if np.any(m <= 0) or np.any(rad <= 0):
        raise ContinuumInputError("mass_kg and radius_m must be > 0")
    i, j = contacts.i, contacts.j
    d = minimum_image(x[i] - x[j], box_length_m, periodic)
    r = np.linalg.norm(d, axis=1)
    n = d / r[:, None]
    delta = rad[i] + rad[j] - r
    nc = len(i)
    eye = np.broadcast_to(np.eye(3), (nc, 3, 3))
    P = eye - n[:, :, None] * n[:, None, :]
    nb = 12 if rotation else 6
    # B_n (C, 1, nb), B_t (C, 3, nb)
    bn = np.zeros((nc, 1, nb))
    bn[:, 0, 0:3], bn[:, 0, 3:6] = n, -n
    bt = np.zeros((nc, 3, nb))
    bt[:, :, 0:3], bt[:, :, 3:6] = P, -P
    if rotation:
        nx = _cross_matrix(n)
        bt[:, :, 6:9] = (rad[i] - 0.5 * delta)[:, None, None] * nx
        bt[:, :, 9:12] = (rad[j] - 0.5 * delta)[:, None, None] * nx
    btb = np.einsum("cki,ckj->cij", bt, bt)
    bnb = np.einsum("cki,ckj->cij", bn, bn)
    kb = contacts.k_normal_N_m[:, None, None] * bnb + contacts.k_tangential_N_m[:, None, None] * btb
    if prestress:
        g = (contacts.normal_force_N / r)[:, None, None] * P
        kb[:, 0:3, 0:3] -= g
        kb[:, 3:6, 3:6] -= g
        kb[:, 0:3, 3:6] += g
        kb[:, 3:6, 0:3] += g
    if prestress and np.any(contacts.tangential_force_N) and not np.all(contacts.sliding):
        kb = kb - _tangential_geometric(n, r, delta, rad[i] - 0.5 * delta, rad[j] - 0.5 * delta, contacts, rotation)
    cb = contacts.c_normal_N_s_m[:, None, None] * bnb + contacts.c_tangential_N_s_m[:, None, None] * btb
    ax = np.arange(3)
    dofs = [3 * i[:, None] + ax, 3 * j[:, None] + ax]
    if rotation:
        dofs += [3 * n_p + 3 * i[:, None] + ax, 3 * n_p + 3 * j[:, None] + ax]
    idx = np.concatenate(dofs, axis=1)  # (C, nb)
    rows = np.broadcast_to(idx[:, :, None], (nc, nb, nb)).ravel()
    cols = np.broadcast_to(idx[:, None, :], (nc, nb, nb)).ravel()
    n_dof = 6 * n_p if rotation else 3 * n_p
    K = sp.csr_matrix((kb.ravel(), (rows, cols)), shape=(n_dof, n_dof))
    C = sp.csr_matrix((cb.ravel(), (rows, cols)), shape=(n_dof, n_dof))
    K.sum_duplicates()
    C.sum_duplicates()
    mass = np.concatenate([np.repeat(m, 3)] + ([np.repeat(0.4 * m * rad**2, 3)] if rotation else []))
    # residual elastic forces (on i: F_n n + F_t, on j the opposite) and torques (-c n x F_t)
    fc = contacts.normal_force_N[:, None] * n + contacts.tangential_force_N
    f0 = np.zeros(n_dof)
    for a in range(3):
        f0[a:3 * n_p:3] += np.bincount(i, fc[:, a], n_p) - np.bincount(j, fc[:, a], n_p)
    if rotation:
        tq = np.cross(n, contacts.tangential_force_N)
        for a in range(3):
            f0[3 * n_p + a::3] += (-np.bincount(i, (rad[i] - 0.5 * delta) * tq[:, a], n_p)
                                   - np.bincount(j, (rad[j] - 0.5 * delta) * tq[:, a], n_p))
    info = {"largest_residual_force_N": float(np.max(np.abs(f0[:3 * n_p]))) if n_p else 0.0,
            "mean_normal_force_N": float(np.mean(contacts.normal_force_N)) if nc else 0.0,
            "prestress": bool(prestress),
            "rattlers": int(np.sum(np.bincount(np.concatenate([i, j]), minlength=n_p) == 0))}
    cr = np.arange(nc)
    Bn = sp.csr_matrix((bn[:, 0, :].ravel(), (np.repeat(cr, nb), idx.ravel())), shape=(nc, n_dof))
    Bt = sp.csr_matrix((bt.ravel(), ((3 * cr[:, None, None] + ax[None, :, None]).repeat(nb, 2).ravel(),
                                     np.broadcast_to(idx[:, None, :], (nc, 3, nb)).ravel())), shape=(3 * nc, n_dof))
    return LinearSystem(mass, K, C, f0, n_p, bool(rotation), x.copy(), nc, int(np.sum(contacts.sliding)), info, Bn, Bt)


def coulomb_excess(system: LinearSystem, contacts: ContactSet, friction: float, q, v) -> int:
    """How many contacts of the linear state (q, v) LIGGGHTS would put on the Coulomb branch (the
    ones still taken as sticking): its test compares mu |F_n|, F_n = F_n0 - k_n' s_n - g_n s_n', with the
    spring force |F_t0 - k_t s_t| (``history``; the dashpot is added after the test and may exceed the
    limit) or with the dashpot force |g_t s_t'| (``no_history``, no spring), s = B q. The linear model
    does not let them slide: this counts how far it is from that assumption along a trajectory."""
    sn, vn = system.normal_operator @ q, system.normal_operator @ v
    st = (system.tangential_operator @ q).reshape(-1, 3)
    vt = (system.tangential_operator @ v).reshape(-1, 3)
    fn = contacts.normal_force_N - contacts.k_normal_N_m * sn - contacts.c_normal_N_s_m * vn
    spring = np.any(contacts.k_tangential_N_m > 0) or np.any(contacts.tangential_force_N)
    ft = (contacts.tangential_force_N - contacts.k_tangential_N_m[:, None] * st if spring
          else -contacts.c_tangential_N_s_m[:, None] * vt)
    over = np.linalg.norm(ft, axis=1) > friction * np.abs(fn)
    return int(np.sum(over & ~contacts.sliding))


def _tangential_geometric(n, r, delta, ci, cj, contacts: ContactSet, rotation: bool) -> np.ndarray:
    """The generalised force per unit of q (C, nb, nb) from an existing elastic tangential force F
    (on i) as the geometry changes, to first order in du = u_i - u_j (module doc, "prestress"):
    LIGGGHTS projects the spring onto the new tangent plane (dF = -n (F . du)/r), k_t changes with
    the overlap (dF = -(d ln k_t/d delta) F (n . du)), and the torques -c n x F change with n, c and F
    (dc = n . du/2, dn = P du/r). Sliding contacts have none (their force is held)."""
    F = np.where(contacts.sliding[:, None], 0.0, contacts.tangential_force_N)
    slope = contacts.log_kt_slope_1_m if contacts.log_kt_slope_1_m is not None else np.zeros(len(n))
    nc = len(n)
    P = np.eye(3)[None] - n[:, :, None] * n[:, None, :]
    A = -(n[:, :, None] * F[:, None, :]) / r[:, None, None] - slope[:, None, None] * F[:, :, None] * n[:, None, :]
    nb = 12 if rotation else 6
    g = np.zeros((nc, nb, nb))
    g[:, 0:3, 0:3], g[:, 0:3, 3:6] = A, -A
    g[:, 3:6, 0:3], g[:, 3:6, 3:6] = -A, A
    if rotation:
        nxf = np.cross(n, F)
        fx, nx = _cross_matrix(F), _cross_matrix(n)
        for rows, c in ((slice(6, 9), ci), (slice(9, 12), cj)):
            T = (-0.5 * nxf[:, :, None] * n[:, None, :] + (c / r)[:, None, None] * np.einsum("cij,cjk->cik", fx, P)
                 - c[:, None, None] * np.einsum("cij,cjk->cik", nx, A))
            g[:, rows, 0:3], g[:, rows, 3:6] = T, -T
    return g


def _largest_eig(A: sp.csr_matrix, mass: np.ndarray) -> float:
    """Largest eigenvalue of M^-1/2 A_s M^-1/2, A_s = (A + A^T)/2 (A itself where it is symmetric)."""
    s = 1.0 / np.sqrt(mass)
    B = sp.diags(s) @ (0.5 * (A + A.T)) @ sp.diags(s)
    if B.nnz == 0:
        return 0.0
    if B.shape[0] <= 400:
        return float(np.linalg.eigvalsh(B.toarray())[-1])
    return float(spla.eigsh(B, k=1, which="LA", tol=1e-8, return_eigenvectors=False)[0])


def stability_limits(system: LinearSystem) -> dict:
    """Time-step limits of the Verlet integration (s): ``undamped_s`` = 2/omega_max (exact for C = 0),
    ``dashpot_s`` = 2/c_max (exact for K = 0), ``one_channel_s`` = 2 (sqrt(1 + zeta^2) - zeta)/omega_max
    at zeta = c_max/(2 omega_max) (a guide), with omega_max (rad/s) and c_max (1/s)."""
    w2 = _largest_eig(system.stiffness, system.mass)
    c = _largest_eig(system.damping, system.mass)
    w = math.sqrt(max(w2, 0.0))
    zeta = c / (2 * w) if w > 0 else math.inf
    return {"omega_max_rad_s": w, "c_max_1_s": c,
            "undamped_s": 2.0 / w if w > 0 else math.inf, "dashpot_s": 2.0 / c if c > 0 else math.inf,
            "one_channel_s": 2.0 * (math.sqrt(1 + zeta**2) - zeta) / w if w > 0 else math.inf}


@dataclass(frozen=True)
class Trajectory:
    """Sampled linear trajectory: ``step`` (S,), ``time_s`` (S,), ``modes`` (name -> (S,) m/s, the
    projections), ``energy_J`` (S,) kinetic + elastic (1/2 q^T K q - f0.q), ``dissipated_J`` (S,) the
    energy the dashpots removed since step 0, summed every half kick (``integrate``),
    ``dissipation_split`` (None, or "affine" and "other" (S,) J: ``integrate``'s ``split_shape``),
    ``stability`` (the limits and the a posteriori energy check)."""

    step: np.ndarray
    time_s: np.ndarray
    modes: dict
    energy_J: np.ndarray
    stability: dict
    final_q: np.ndarray
    final_v: np.ndarray
    dissipated_J: np.ndarray | None = None
    dissipation_split: dict | None = None


def mode_projection(position_m, velocity_m_s, box_lo_m, box_length_m, k_1_m, component: int):
    """LIGGGHTS' thermo projection A = 2 <v_c sin(k (z - z_lo))> (m/s), the number average over all
    grains, with the positions' current z (``dem_cases/templates/shear_wave.in``)."""
    z = np.asarray(position_m)[:, 2]
    return 2.0 * float(np.mean(np.asarray(velocity_m_s)[:, component] * np.sin(k_1_m * (z - box_lo_m[2]))))


def vector_dot(a, b) -> float:
    """a . b of two vectors without BLAS: OpenBLAS runs a dot product of this length (> 10^4) on its
    threads, and on a machine whose cores are busy one such product took 11 ms instead of 8 us
    (measured); einsum's own loop takes 17 us either way."""
    return float(np.einsum("i,i->", a, b))


class _DashpotWork:
    """The dashpots' work, half kick by half kick (``integrate``). With a ``shape`` phi it is also
    split by the M-orthogonal decomposition v = a phi + v_perp, a = phi^T M v / phi^T M phi: the
    shape's own part (a_h a_w phi^T C phi: the dashpots on the affine motion at its actual
    amplitude), the other motion's (v_perp,h^T C w_perp) and their cross terms (the rest). C is
    symmetric, so each part needs of a velocity state x only a(x) and (C phi).x (``state``), and of
    a kick only the dashpot force's products with its two end velocities: no vector is copied."""

    def __init__(self, damping, mass, shape=None):
        self.total = self.affine = self.other = 0.0
        self.split = shape is not None
        if self.split:
            phi = np.asarray(shape, float)
            self.c_phi = damping @ phi
            self.phi_c_phi = float(phi @ self.c_phi)
            m_phi = mass * phi
            self.m_phi_unit = m_phi / float(phi @ m_phi)

    def state(self, x) -> tuple:
        """(a(x), (C phi).x) of a velocity state, () without a shape."""
        return (vector_dot(self.m_phi_unit, x), vector_dot(self.c_phi, x)) if self.split else ()

    def kick(self, quarter_dt: float, cv_a: float, cv_b: float, at_h: tuple, at_a: tuple, at_b: tuple) -> None:
        """One half kick from v_a to v_b under the dashpot force -C v_h: ``cv_a``, ``cv_b`` its products
        with v_a and v_b, ``at_*`` the ``state`` of v_h, v_a, v_b."""
        tot = cv_a + cv_b
        self.total += quarter_dt * tot
        if self.split:
            a_h, a_w = at_h[0], at_a[0] + at_b[0]
            aff = a_h * a_w * self.phi_c_phi
            self.affine += quarter_dt * aff
            self.other += quarter_dt * (tot - a_h * (at_a[1] + at_b[1]) - a_w * at_h[1] + aff)


def integrate(system: LinearSystem, v0, dt_s: float, n_steps: int, sample_steps, projections: dict,
              q0=None, check_stability: bool = True, monitors: dict | None = None,
              split_shape=None) -> Trajectory:
    """Velocity Verlet of M q'' = f0 - K q - C q' as LIGGGHTS steps (module doc), from q0 (default 0)
    and the velocities ``v0`` (n_dof,) (m/s, rad/s) at step 0.

    ``sample_steps``: the steps (0 ... n_steps) at which ``projections`` are evaluated: name ->
    callable(position_m (N, 3), velocity_m_s (N, 3)) -> float, with the positions reference + u;
    ``monitors``: name -> callable(q, v) -> float on the full state, sampled alike (into ``modes``).
    Refuses ``dt_s`` above the undamped or the pure-dashpot limit (``stability_limits``) when
    ``check_stability``.

    The dashpots' work is summed at every half kick, exactly as the scheme applies it: a kick of
    h/2 that takes the velocity from v_a to v_b under the dashpot force -C v_{n+1/2} (evaluated with
    the half-step velocity, as LIGGGHTS does) changes the kinetic energy by
    -(h/4) (C v_{n+1/2}) . (v_a + v_b). ``dissipated_J`` is the sum of these, so the kinetic energy's
    change is exactly the springs' kicks plus it; E(t) + D(t) then moves only by the springs' own
    O(h^2) (the modified energy of the undamped scheme), which the tests measure. (The simpler
    h v_{n+1/2}^T C v_{n+1/2} per step is only first order: it errs by 1-2 % at a fifth of the step
    limit.) Sampling the dashpot power at the thermo's or the frames' steps and integrating by the
    trapezoid instead errs by about (2 Gamma dt_sample)^2 / 12 on a mode decaying at Gamma, and far
    more on the fast non-affine motion.
    ``split_shape`` (n_dof,): also split the work into that shape's own part, the other motion's and
    their cross terms (``_DashpotWork``; ``Trajectory.dissipation_split``).
    """
    n = system.n_dof
    v = np.array(v0, float).copy()
    if v.shape != (n,):
        raise ContinuumInputError(f"v0: shape {v.shape}, expected ({n},)")
    limits = _checked_limits(system, dt_s) if check_stability else {}
    q = np.zeros(n) if q0 is None else np.array(q0, float)
    minv = 1.0 / system.mass
    K, C, f0 = system.stiffness, system.damping, system.f0
    samples = np.unique(np.asarray(sample_steps, int))
    samples = samples[(samples >= 0) & (samples <= n_steps)]
    work = _DashpotWork(C, system.mass, split_shape)
    rec = _Recorder(system, samples, projections, monitors or {}, work)
    cv = C @ v
    a = minv * (f0 - K @ q - cv)
    si = 0
    if len(samples) and samples[0] == 0:
        rec.record(0, q, v)
        si = 1
    half, quarter = 0.5 * dt_s, 0.25 * dt_s
    # the velocity the dashpot force in ``a`` was evaluated with (v0 at the start) and the full step's
    at_h = at_full = work.state(v)
    cv_full = vector_dot(cv, v)
    for step in range(1, n_steps + 1):
        v += half * a  # the new half-step velocity, kicked by the force of the last one
        at_new = work.state(v)
        work.kick(quarter, cv_full, vector_dot(cv, v), at_h, at_full, at_new)
        q += dt_s * v
        cv = C @ v
        a = minv * (f0 - K @ q - cv)
        at_h = at_new
        cv_half = vector_dot(cv, v)
        v += half * a
        cv_full, at_full = vector_dot(cv, v), work.state(v)
        work.kick(quarter, cv_half, cv_full, at_h, at_h, at_full)
        if si < len(samples) and samples[si] == step:
            rec.record(si, q, v)
            si += 1
    stab = _energy_check(limits, rec.energy, dt_s)
    return Trajectory(samples, samples * dt_s, rec.out, rec.energy, stab, q, v, rec.dissipated, rec.split)


def _checked_limits(system: LinearSystem, dt_s: float) -> dict:
    """``stability_limits``, after refusing a step above the undamped or the pure-dashpot limit."""
    limits = stability_limits(system)
    if dt_s > min(limits["undamped_s"], limits["dashpot_s"]):
        raise ContinuumInputError(f"dt_s = {dt_s:.4g} s exceeds the Verlet limit of the linear system: "
                                  f"2/omega_max = {limits['undamped_s']:.4g} s, 2/c_max = {limits['dashpot_s']:.4g} s")
    return limits


def _energy_check(limits: dict, energy, dt_s: float) -> dict:
    """The limits with the a posteriori check: the energy's largest rise above its start (J)."""
    e0 = energy[0] if len(energy) else 0.0
    rise = float(np.max(energy) - e0) if len(energy) else 0.0
    scale = max(abs(e0), 1e-300)
    return dict(limits, dt_s=dt_s, energy_rise_J=rise, energy_rise_relative=rise / scale,
                energy_check_passed=bool(rise <= ENERGY_RISE_TOLERANCE * scale))


class _Recorder:
    """``integrate``'s samples: the projections (of positions reference + u and velocities), the
    monitors (of q and v), the energy 1/2 v'Mv + 1/2 q'Kq - f0.q and the dashpots' work so far."""

    def __init__(self, system: LinearSystem, samples, projections: dict, monitors: dict, work: _DashpotWork):
        self.system, self.projections, self.monitors, self.work = system, projections, monitors, work
        m = len(samples)
        self.out = {name: np.empty(m) for name in (*projections, *monitors)}
        self.energy, self.dissipated = np.empty(m), np.empty(m)
        self.split = {k: np.empty(m) for k in ("affine", "other")} if work.split else None

    def record(self, s: int, q, v) -> None:
        sy, npt = self.system, self.system.n_particles
        pos = sy.position_m + q[:3 * npt].reshape(npt, 3)
        vel = v[:3 * npt].reshape(npt, 3)
        for name, fn in self.projections.items():
            self.out[name][s] = fn(pos, vel)
        for name, fn in self.monitors.items():
            self.out[name][s] = fn(q, v)
        self.energy[s] = 0.5 * vector_dot(v, sy.mass * v) + 0.5 * vector_dot(q, sy.stiffness @ q) - vector_dot(sy.f0, q)
        self.dissipated[s] = self.work.total
        if self.split is not None:
            self.split["affine"][s], self.split["other"][s] = self.work.affine, self.work.other


def affine_damping_rate(system: LinearSystem, shape) -> dict:
    """The kernel's assumption: the motion stays the affine ``shape`` phi (n_dof,). Its one-degree
    oscillator m a'' + c a' + k a = 0 has m = phi^T M phi, c = phi^T C phi, k = phi^T K phi: the
    envelope rate ``gamma_1_s`` = c/(2m) (the Kelvin-Voigt reading of a ringing mode) and
    ``omega0_rad_s`` = sqrt(k/m) (imaginary part dropped if k < 0)."""
    phi = np.asarray(shape, float)
    mm = float(phi @ (system.mass * phi))
    cc = float(phi @ (system.damping @ phi))
    kk = float(phi @ (system.stiffness @ phi))
    return {"gamma_1_s": cc / (2 * mm), "omega0_rad_s": math.sqrt(max(kk, 0.0) / mm), "modal_mass_kg": mm,
            "modal_damping_N_s_m": cc, "modal_stiffness_N_m": kk}


def mode_shape(system: LinearSystem, box_lo_m, k_1_m: float, component: int):
    """phi (n_dof,): translation of every grain sin(k (z - z_lo)) along ``component``, no rotation."""
    phi = np.zeros(system.n_dof)
    z = system.position_m[:, 2]
    phi[component:3 * system.n_particles:3] = np.sin(k_1_m * (z - box_lo_m[2]))
    return phi
