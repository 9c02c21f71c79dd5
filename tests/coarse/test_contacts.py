"""Base particles as boundary: the split of a contact list, contact points, sign of the forces."""
from __future__ import annotations

import numpy as np
import pytest

from coarse.contacts import contact_table, split_contacts
from coarse.errors import CoarseInputError
from coarse.grid import Domain

DOM = Domain((0, 0, 0), (0.01, 0.01, 0.01), (True, True, False))


def test_split_and_contact_points():
    ids = np.array([7, 3, 5, 9])            # not sorted: the split finds rows by id
    radius = np.array([0.001, 0.001, 0.0015, 0.001])
    base = np.array([False, False, True, True])
    # contact 0: 7–3 flowing pair; 1: flowing 3 (i) on base 5 (j); 2: base 5 (i) on flowing 7 (j);
    # 3: base–base, dropped; 4: flowing 7 on base 9 across the periodic x boundary
    id_i = np.array([7, 3, 5, 5, 7])
    id_j = np.array([3, 5, 7, 9, 9])
    pos = {7: [0.0095, 0.005, 0.004], 3: [0.0075, 0.005, 0.004], 5: [0.0075, 0.005, 0.0015], 9: [0.0005, 0.005, 0.004]}
    pos_i = np.array([pos[k] for k in id_i])
    pos_j = np.array([pos[k] for k in id_j])
    force = np.array([[1.0, 0, 0], [0, 0, 2.0], [0, 0, -3.0], [9.0, 9, 9], [-4.0, 0, 0]])
    delta = np.array([0.0, 1e-5, 2e-5, 0.0, 1e-5])
    s = split_contacts(DOM, ids, radius, base, id_i, id_j, pos_i, pos_j, force, delta)
    assert s.pair_mask.tolist() == [True, False, False, False, False]
    np.testing.assert_array_equal(s.flowing.force, [[1.0, 0, 0]])
    b = s.boundary  # rows: first the contacts with the flowing particle as i (1, 4), then as j (2)
    assert len(b.force) == 3
    np.testing.assert_allclose(b.position, [pos[3], pos[7], pos[7]], atol=0)
    # contact point a − δ/2 from the flowing centre towards the base particle
    np.testing.assert_allclose(b.force[0], [0, 0, 2.0])
    np.testing.assert_allclose(b.contact_point[0], [0.0075, 0.005, 0.004 - (0.001 - 0.5e-5)], rtol=1e-15)
    # periodic contact 7–9: the minimum image puts 9 at x = 0.0105, the point at x = 0.0095 + (a − δ/2)
    np.testing.assert_allclose(b.contact_point[1], [0.0095 + (0.001 - 0.5e-5), 0.005, 0.004], rtol=1e-14)
    np.testing.assert_allclose(b.force[1], [-4.0, 0, 0])
    # base particle 5 listed as i: the force on the flowing 7 is −force, the point on the centre line
    np.testing.assert_allclose(b.force[2], [0, 0, 3.0])
    n = np.array(pos[7]) - np.array(pos[5])
    n /= np.linalg.norm(n)
    np.testing.assert_allclose(b.contact_point[2], np.array(pos[7]) - (0.001 - 1e-5) * n, rtol=1e-14)


def test_contact_table_counts():
    ids = np.array([1, 2, 3, 4])
    radius = np.full(4, 0.001)
    mass = np.full(4, 1e-5)
    base = np.array([False, False, False, True])
    t = contact_table(DOM, ids, radius, mass, base, [1, 1, 2, 3], [2, 3, 3, 4], [1e-6, 2e-6, 3e-6, 4e-6])
    assert t.contacts_per_particle.tolist() == [2, 2, 2]   # the base contact 3–4 is left out
    np.testing.assert_allclose(t.distance, 0.002 - np.array([1e-6, 2e-6, 3e-6]), rtol=1e-15)
    assert t.mean_coordination == 2.0


def test_unknown_id():
    with pytest.raises(CoarseInputError, match="id_j = 8"):
        split_contacts(DOM, [1, 2], [1e-3, 1e-3], [False, False], [1], [8], [[0, 0, 0]], [[0, 0, 0.002]],
                       [[0, 0, 1.0]], [0.0])
