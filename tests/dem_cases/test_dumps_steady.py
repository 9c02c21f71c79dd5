"""Dump readers, the MDAnalysis shift, the contact layout and the steady-state criterion (no LIGGGHTS)."""
from __future__ import annotations

import numpy as np
import pytest

from dem_cases import dumps, steady
from dem_cases.errors import DemInputError

DUMP = """ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp ff
-0.002 0.004
-0.001 0.005
-0.003 0.01
ITEM: ATOMS id type x y z vx vy vz radius mass
3 1 0.0031234567890123 0.001 -0.0025 0.1 0 0 0.001 1e-05
1 1 -0.0019876543210987 0.002 0.005 0 0.2 0 0.001 1e-05
2 2 0.0001 0.0042 0.009 0 0 0.30000000000000004 0.0011 1.2e-05
"""


def test_custom_dump_float64_and_mdanalysis_shift(tmp_path):
    path = tmp_path / "d.dump"
    path.write_text(DUMP)
    (frame,) = dumps.read_dump(path)
    frame = dumps.atoms_sorted(frame)
    assert frame.step == 100 and frame.kind == "atoms"
    np.testing.assert_array_equal(frame.column("id"), [1, 2, 3])
    assert frame.column("x")[2] == 0.0031234567890123  # full precision kept
    assert frame.column("vz")[1] == 0.30000000000000004
    np.testing.assert_array_equal(frame.box_lo, [-0.002, -0.001, -0.003])
    assert list(frame.periodic) == [True, True, False]
    # MDAnalysis shifts positions to the box origin and holds float32: undo the shift
    u = dumps.mda_universe(path, timestep=1e-5)
    pos = u.atoms.positions[np.argsort(u.atoms.ids)]
    raw_shift = pos[0] - frame.columns_of("x", "y", "z")[0]
    np.testing.assert_allclose(raw_shift, [0.002, 0.001, 0.003], atol=1e-8)  # the shift exists
    true = dumps.mda_true_positions(pos, dumps.dump_box_lo(path)[0])
    np.testing.assert_allclose(true, frame.columns_of("x", "y", "z"), atol=1e-9)
    assert abs(u.trajectory[0].time - 100 * 1e-5) < 1e-12


def test_truncated_dump_is_an_input_error(tmp_path):
    path = tmp_path / "d.dump"
    path.write_text(DUMP[:-40])
    with pytest.raises(DemInputError, match="data block|malformed|truncated"):
        dumps.read_dump(path)


def test_pair_layout_fixed_order_and_foreign_compute_id(tmp_path):
    # keywords in any order give LIGGGHTS' fixed column order
    lay = dumps.pair_gran_local_layout(["delta", "force", "id", "pos"])
    assert lay["pos_i"] == (0, 3) and lay["pos_j"] == (3, 6)
    assert lay["id_i"] == (6, 7) and lay["periodic"] == (8, 9)
    assert lay["force"] == (9, 12) and lay["delta"] == (12, 13)
    text = ("ITEM: TIMESTEP\n5\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
            "ITEM: ENTRIES " + " ".join(f"c_mine[{k}]" for k in range(1, 14)) + "\n"
            + " ".join(str(float(k)) for k in range(1, 14)) + "\n")
    path = tmp_path / "c.dump"
    path.write_text(text)
    (fr,) = dumps.read_dump(path)
    cf = dumps.contact_fields(fr, lay, compute_id="mine")
    np.testing.assert_array_equal(cf["pos_j"][0], [4, 5, 6])
    assert cf["id_j"][0] == 8 and cf["delta"][0] == 13
    with pytest.raises(DemInputError, match="needs columns"):
        dumps.contact_fields(fr, dumps.pair_gran_local_layout(["pos", "id", "force", "force_normal"]))
    with pytest.raises(DemInputError, match="unknown"):
        dumps.pair_gran_local_layout(["forces"])


def test_steady_state_verdicts():
    t = np.linspace(0, 1, 400)
    rng = np.random.default_rng(0)
    flat = 1.0 + 0.01 * rng.standard_normal(400)
    assert steady.assess(t, {"ke": flat}, ke_ref=1.0)["verdict"] == "steady"
    grow = 1.0 + 5 * t**2
    assert steady.assess(t, {"ke": grow}, ke_ref=1.0)["verdict"] == "accelerating"
    rest = 1e-9 * np.exp(-t)
    v = steady.assess(t, {"ke": rest}, ke_ref=1.0)
    assert v["verdict"] == "stopped" and v["reached"]
    decay = np.exp(-3 * t)
    assert steady.assess(t, {"ke": decay}, ke_ref=1e-3)["verdict"] == "not_reached"
    # one non-flat series spoils it
    v = steady.assess(t, {"ke": flat, "flux": 1 + t}, ke_ref=1.0)
    assert v["verdict"] == "not_reached" and not v["series"]["flux"]["flat"]
    assert "criterion" in v and v["window"][0] == pytest.approx(0.5, abs=0.01)


def test_steady_since_follows_the_transient():
    """An exponential approach u = 1 - exp(-t/tau) with 1 % noise: the flow is called steady from a
    time that grows with tau (about 2.5-3.5 tau: where the remaining drift falls below the noise
    and the 5 % tolerance); a steady series from the start gives 0; a ramp never becomes steady."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.5, 2000)
    since = {}
    for tau in (0.1, 0.2, 0.4):
        u = 1.0 - np.exp(-t / tau) + 0.01 * rng.normal(size=t.size)
        since[tau] = steady.steady_since(t, {"ke": u**2, "u": u}, 1.0)
        assert 2.0 * tau <= since[tau] <= 4.0 * tau, (tau, since[tau])
    assert since[0.1] < since[0.2] < since[0.4]
    flat = 1.0 + 0.01 * rng.normal(size=t.size)
    assert steady.steady_since(t, {"ke": flat, "u": flat}, 1.0) == 0.0
    ramp = 1.0 + t + 0.01 * rng.normal(size=t.size)
    assert steady.steady_since(t, {"ke": ramp, "u": ramp}, 1.0) is None
