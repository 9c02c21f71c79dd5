"""The vibrated bed's pipeline with the real LIGGGHTS: the DEM's mean flow from whole-period blocks
against both continuum forms, and a window too short for blocks said in words, on the page too."""
import math

import pytest

from dem_cases.campaign import CaseSpec
from dem_cases.pipeline import run_case
from dem_cases.scenes import get_scene
from reports.fits.bed_flow import MIN_BLOCKS, PERIODS_PER_BLOCK

pytestmark = pytest.mark.liggghts


def test_small_bed_mean_flow_against_both_forms(tmp_path):
    # 16 periods of 20 Hz: the steady half holds 8 periods, 4 blocks of 2
    rec = run_case(CaseSpec("vibrating_bed", "paper", "small", 1, params={"duration": 0.8, "n_frames": 80}, np=1),
                   tmp_path / "case")
    bf = rec["section"]["bed_flow"]
    assert bf["measured"] and bf["n_blocks"] == MIN_BLOCKS and bf["periods_per_block"] == PERIODS_PER_BLOCK
    assert 0.0 <= bf["resolved_fraction"] <= 1.0 and -1.0 <= bf["split_half_correlation"] <= 1.0
    rms = bf["rms_roll_speed"]
    assert (rms["value"] > 0 and rms["error"] > 0) if rms["resolved"] else 0 < rms["upper_bound"] < 1.0
    forms = {c["variant"].split()[0]: c for c in rec["comparisons"]}
    assert set(forms) == {"paper", "consistent"}
    for c in forms.values():
        assert c["rms_roll_speed_m_s"] >= 0 and math.isfinite(c["rms_roll_speed_m_s"])
        assert ("tested" in c["verdict"] or "refuted" in c["verdict"] or "DEM's rms" in c["verdict"])
    # the box is the bed: its height from the DEM, within the container
    width = get_scene("vibrating_bed").make_params({}, "small")[0].width
    assert 0 < rec["dem"]["bed_height_m"] < width
    assert rec["section"]["continuum"]["consistent"]["average_steps"] > 0
    assert [f["kind"] for f in rec["figures"]] == ["streamlines"]


def test_too_short_a_window_is_said_not_measured(tmp_path):
    rec = run_case(CaseSpec("vibrating_bed", "paper", "small", 1, np=1), tmp_path / "case")
    bf = rec["section"]["bed_flow"]
    assert not bf["measured"] and f"need >= {MIN_BLOCKS}" in bf["reason"]
    assert rec["fits"]["DEM rms roll speed"]["meaningful"] is False
    assert all("not measured" in c["verdict"] for c in rec["comparisons"] if c["error_vs_dem"] is None)
