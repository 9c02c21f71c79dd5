"""The shear wave's gap, decomposed (dem_cases/ringdown_gap.py), through the plug-in with the real LIGGGHTS:
a tiny ring-down (125 grains, modes 1 and 2, 1 mm/s, np 1).

* The first step is the kernel's nu (g = 1) at k^2 / 2, with k = 2 pi m / L of the stored box;
* the linear response from the DEM's initial state is the DEM's rate within 3 % (measured 0-2.6 % on
  small packings);
* the factors multiply to DEM / kernel;
* the affine share of the energy loss is, to the accuracy of a mode that is half kinetic on average,
  Gamma_affine / Gamma_linear: D_affine = phi'C phi int a'^2 dt = 2 Gamma_aff int 2 E_kin dt against
  Delta E_m = 2 Gamma int E_m dt, with E_kin ~ E_m / 2 over the window.
"""
from __future__ import annotations

import math

import pytest

from dem_cases.campaign import CaseSpec
from dem_cases.pipeline import run_case
from dem_cases.ringdown_gap import STEPS

pytestmark = pytest.mark.liggghts

TINY = {"n_particles": 125, "modes": "1,2", "compress_time": 0.01, "relax_time": 0.05, "duration": 0.004,
        "n_frames": 4, "amplitude": 0.001}


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    return run_case(CaseSpec("shear_wave", "paper", "small", 1, params=TINY, np=1),
                    tmp_path_factory.mktemp("gap") / "case")


def test_the_steps_from_the_kernel_to_the_dem(record):
    gap = record["section"]["gap"]
    assert gap["meaningful"], gap["reason"]
    L = record["dem"]["box_length_m"]
    for row, m in zip(gap["modes"], (1, 2)):
        k = 2 * math.pi * m / L
        assert row["k_1_m"] == pytest.approx(k, rel=1e-12)
        steps = {s["name"]: s for s in row["steps"]}
        assert list(steps) == list(STEPS)
        assert steps["kernel, g = 1"]["gamma_1_s"] == pytest.approx(record["kernel"]["nu_cubature"] * k * k / 2,
                                                                    rel=1e-12)
        assert steps["linear response, all modes"]["gamma_1_s"] == pytest.approx(steps["DEM"]["gamma_1_s"], rel=0.03)
        prod = math.prod(f["value"] for f in row["factors"])
        assert prod == pytest.approx(row["dem_over_kernel"], rel=1e-9)
        assert row["dem_over_kernel"] == pytest.approx(steps["DEM"]["gamma_1_s"] / steps["kernel, g = 1"]["gamma_1_s"],
                                                       rel=1e-12)
        share = row["shares"]["parameters"]["affine_dissipated_share"]["value"]
        ratio = (steps["dashpots on the affine motion"]["gamma_1_s"]
                 / steps["linear response, the mode alone"]["gamma_1_s"])
        assert share == pytest.approx(ratio, rel=0.25)
        assert all(f["error"] is not None and f["error"] >= 0 for f in row["factors"])


def test_the_all_modes_trajectory_counts_the_contacts_it_opens(record):
    # at 1 mm/s in a 125-grain packing no contact opens along the linear trajectory (the frame-by-frame
    # agreement of tests/dem_cases/test_linear_response_liggghts.py relies on the same)
    opened = record["section"]["gap"]["contacts_opened_all_modes"]
    assert opened["of"] > 125 and opened["max"] == 0 and opened["first_time_s"] is None


def test_opened_contacts_counts_a_pair_pulled_apart_across_the_periodic_boundary():
    # the all-modes test above sees no opening: here a counter that always said 0 would fail.
    # Two grains of radius 1 mm touch across the periodic x boundary (1.8 mm apart by the minimum
    # image, box 10 mm); a third contact is a pair 2.5 mm apart (open from the start)
    import numpy as np

    from dem_cases.linear_response_io import opened_contacts
    pk = {"i": np.array([0, 2]), "j": np.array([1, 3]), "radius": np.full(4, 1e-3),
          "box_lo": np.zeros(3), "box_hi": np.full(3, 1e-2), "periodic": (True, True, True)}
    pos = np.array([[0.4e-3, 5e-3, 5e-3], [9.6e-3 - 1e-3, 5e-3, 5e-3], [2e-3, 2e-3, 2e-3], [4.5e-3, 2e-3, 2e-3]])
    count = opened_contacts(pk)
    assert count(pos, None) == 1.0  # 0.4 mm + 1.4 mm across the boundary: 1.8 mm < 2 mm, closed
    pos[1, 0] = 9.6e-3 - 1.4e-3  # now 2.2 mm apart: open
    assert count(pos, None) == 2.0


def test_opened_summary_reads_the_first_opening_and_the_most():
    from dem_cases.linear_response_io import opened_summary
    assert opened_summary([0, 0, 3, 7, 2], [0.0, 1e-5, 2e-5, 3e-5, 4e-5]) == {"max": 7, "first_time_s": 2e-5}
    assert opened_summary([0, 0], [0.0, 1.0]) == {"max": 0, "first_time_s": None}


def test_the_frames_budget_is_judged_against_the_mode_oscillation(record):
    # 4 frames over 4 ms against mode 1 ringing at omega ~ 1e4 rad/s: the power (at 2 omega) is aliased,
    # so the record marks the frames' budget unresolved and the notes say it is no measurement
    (rd1, *_) = record["section"]["ringdowns"]
    budget = record["section"]["dissipation_budget"]
    omega = rd1["raw"]["parameters"]["omega_rad_s"]["value"]
    dt = budget["frame_interval_s"]
    assert (2 * omega * dt) ** 2 / 12 > 0.05
    assert budget["resolved"] is False and "2 omega" in budget["resolution"]
    assert any("dissipation budget is no measurement" in n for n in record["notes"])


def test_the_exponent_of_the_rates_enters_the_section_and_the_verdict(record):
    # two modes: the power law through them is exact, p = ln(Gamma_2/Gamma_1) / ln(k_2/k_1)
    steps = [{s["name"]: s for s in row["steps"]} for row in record["section"]["gap"]["modes"]]
    g1, g2 = (st["DEM"]["gamma_1_s"] for st in steps)
    k1, k2 = (row["k_1_m"] for row in record["section"]["gap"]["modes"])
    ex = record["section"]["exponent"]
    assert ex["meaningful"] and ex["p"] == pytest.approx(math.log(g2 / g1) / math.log(k2 / k1), rel=1e-9)
    (entry,) = record["verdict"]
    assert entry["exponent"]["p"] == ex["p"] and entry["exponent"]["verdict"] == ex["verdict"]
