"""From a contact dump to what the fields need: flowing contacts, boundary contacts, the contact table.

Frozen base particles (``boundary_types``) behave like a wall: they are left out of ρ and j, and
each of their contacts with a flowing particle becomes a boundary contact at the contact point
c = r_f − (a_f − δ/2) n, n the unit vector from the base particle to the flowing one (a_f the
flowing particle's radius, δ the overlap from the float64 contact dump), carrying the force on
the flowing particle (−force if the flowing particle is j in the dump). Contacts between two base
particles are dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coarse.errors import CoarseInputError
from coarse.fields import BoundaryContacts, Contacts
from coarse.grid import Domain


def _index_of(ids_sorted, order, query, what):
    k = np.searchsorted(ids_sorted, query)
    k = np.clip(k, 0, len(ids_sorted) - 1)
    bad = ids_sorted[k] != query
    if np.any(bad):
        raise CoarseInputError(f"{what} = {int(np.asarray(query)[bad][0])}: no particle with this id in the frame")
    return order[k]


@dataclass(frozen=True)
class SplitContacts:
    """Result of :func:`split_contacts`: ``flowing`` particle pairs, ``boundary`` contacts, the
    particle-pair indices (``index_i``, ``index_j`` into the frame's particle arrays) and
    ``pair_mask`` (C,), which input contacts are flowing pairs."""

    flowing: Contacts
    boundary: BoundaryContacts
    index_i: np.ndarray
    index_j: np.ndarray
    pair_mask: np.ndarray


def split_contacts(domain: Domain, ids, radius, is_boundary, id_i, id_j, pos_i, pos_j, force, delta) -> SplitContacts:
    """Separate particle-pair contacts into flowing pairs and boundary (base) contacts.

    ``ids``, ``radius`` (m), ``is_boundary`` are per particle of the frame; the rest per contact
    (``force`` N on i from j, ``delta`` overlap m, positions m).
    """
    ids = np.asarray(ids)
    order = np.argsort(ids, kind="stable")
    ids_sorted = ids[order]
    id_i = np.asarray(id_i).astype(np.int64)
    id_j = np.asarray(id_j).astype(np.int64)
    pos_i = np.asarray(pos_i, dtype=np.float64).reshape(-1, 3)
    pos_j = np.asarray(pos_j, dtype=np.float64).reshape(-1, 3)
    force = np.asarray(force, dtype=np.float64).reshape(-1, 3)
    delta = np.asarray(delta, dtype=np.float64).ravel()
    if not len(id_i) == len(id_j) == len(pos_i) == len(pos_j) == len(force) == len(delta):
        raise CoarseInputError("contacts: id_i/id_j/pos_i/pos_j/force/delta row counts differ")
    ii = _index_of(ids_sorted, order, id_i, "contacts id_i")
    jj = _index_of(ids_sorted, order, id_j, "contacts id_j")
    bi = np.asarray(is_boundary, dtype=bool)[ii]
    bj = np.asarray(is_boundary, dtype=bool)[jj]
    both_flow = ~bi & ~bj
    flowing = Contacts(pos_i[both_flow], pos_j[both_flow], force[both_flow])
    # Boundary contacts: the flowing partner f, the base partner o.
    fi = ~bi & bj          # i flows, j is base
    fj = bi & ~bj          # j flows, i is base
    pf = np.vstack([pos_i[fi], pos_j[fj]])
    po = np.vstack([pos_j[fi], pos_i[fj]])
    ff = np.vstack([force[fi], -force[fj]])
    af = np.concatenate([np.asarray(radius)[ii[fi]], np.asarray(radius)[jj[fj]]])
    dd = np.concatenate([delta[fi], delta[fj]])
    n = domain.minimum_image(pf - po)
    dist = np.linalg.norm(n, axis=1)
    if np.any(dist <= 0):
        raise CoarseInputError("contacts: a base contact with coincident centres; cannot place its contact point")
    n /= dist[:, None] if len(dist) else 1.0
    cp = pf - (af - 0.5 * dd)[:, None] * n
    return SplitContacts(flowing=flowing, boundary=BoundaryContacts(pf, cp, ff),
                         index_i=ii[both_flow], index_j=jj[both_flow], pair_mask=both_flow)


def merge_boundary(*parts: BoundaryContacts) -> BoundaryContacts:
    """One :class:`BoundaryContacts` from several (base particles, mesh walls)."""
    parts = [p for p in parts if p is not None]
    if not parts:
        return BoundaryContacts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    return BoundaryContacts(np.vstack([p.position for p in parts]), np.vstack([p.contact_point for p in parts]),
                            np.vstack([p.force for p in parts]))


@dataclass(frozen=True)
class ContactTable:
    """Per contact (flowing pairs only): ids, radii (m), masses (kg), centre distance (m), overlap δ
    from the contact dump (m); per particle: contact counts (coordination numbers)."""

    id_i: np.ndarray
    id_j: np.ndarray
    radius_i: np.ndarray
    radius_j: np.ndarray
    mass_i: np.ndarray
    mass_j: np.ndarray
    distance: np.ndarray
    overlap: np.ndarray
    contacts_per_particle: np.ndarray
    #: a pooled table's frames, in order: contact rows and particles of each (None: one frame)
    frame_rows: np.ndarray | None = None
    frame_particles: np.ndarray | None = None

    @property
    def mean_coordination(self) -> float:
        return float(self.contacts_per_particle.mean()) if len(self.contacts_per_particle) else 0.0


def contact_table(domain: Domain, ids, radius, mass, is_boundary, id_i, id_j, delta) -> ContactTable:
    """The per-contact table of flowing particle pairs, distances from the float64 overlaps:
    distance = a_i + a_j − δ (never from float32 positions). Counts cover flowing particles."""
    ids = np.asarray(ids)
    order = np.argsort(ids, kind="stable")
    ids_sorted = ids[order]
    ii = _index_of(ids_sorted, order, np.asarray(id_i).astype(np.int64), "contacts id_i")
    jj = _index_of(ids_sorted, order, np.asarray(id_j).astype(np.int64), "contacts id_j")
    keep = ~np.asarray(is_boundary, dtype=bool)[ii] & ~np.asarray(is_boundary, dtype=bool)[jj]
    ii, jj = ii[keep], jj[keep]
    radius = np.asarray(radius, dtype=float)
    mass = np.asarray(mass, dtype=float)
    d = np.asarray(delta, dtype=float)[keep]
    counts = np.bincount(np.concatenate([ii, jj]), minlength=len(ids))[~np.asarray(is_boundary, dtype=bool)]
    return ContactTable(ids[ii], ids[jj], radius[ii], radius[jj], mass[ii], mass[jj],
                        radius[ii] + radius[jj] - d, d, counts)


def pool_tables(parts) -> ContactTable:
    """Several frames' contact tables as one: contacts concatenated, per-particle counts stacked
    (so ``len(contacts_per_particle)`` is the number of particle-frames the contacts belong to)."""
    parts = list(parts)
    if not parts:
        raise CoarseInputError("contact table: no frames to pool")
    return ContactTable(*(np.concatenate([getattr(t, f) for t in parts]) for f in
                          ("id_i", "id_j", "radius_i", "radius_j", "mass_i", "mass_j", "distance", "overlap",
                           "contacts_per_particle")),
                        frame_rows=np.array([len(t.distance) for t in parts]),
                        frame_particles=np.array([len(t.contacts_per_particle) for t in parts]))
