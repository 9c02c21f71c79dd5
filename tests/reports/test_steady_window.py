"""The inclination sweep's steady window on the page, from stored records alone."""
import json
import math

import pytest

from dem_cases.atomic import write_text_atomic
from reports.page import build_report
from reports.steady_window import TOLERANCE, evidence_text, steady_windows


def _case(root, material, theta, verdict, mu=None, se=None, since=None, continuation=None):
    name = f"{material}-{theta:g}"
    d = root / "cases" / name
    d.mkdir(parents=True)
    spec = {"scene": "inclined", "material": material, "size": "small", "seed": 1, "params": {"theta_deg": theta},
            "np": 1}
    (d / "status.json").write_text(json.dumps({"state": "done", "label": name}))
    mui = ({"meaningful": True, "mu_mean": mu, "mu_mean_se": se, "tan_theta": math.tan(math.radians(theta)),
            "reason": ""} if mu is not None else
           {"meaningful": False, "mu_mean": None, "mu_mean_se": None, "reason": f"the flow is not steady ({verdict})"})
    dem = {"steady_state": verdict, "theta_deg": theta, "steady_since_s": since,
           "wall_time_to_steady_s": None if since is None else 100.0 * since, "packing_fraction_bulk": 0.58,
           "steady_evidence": {"ke": {"mean": 1e-6, "drift": 2e-8, "fluctuation": 3e-8, "flat": verdict == "steady"}}}
    y = [0.001 * k for k in range(10)]
    profiles = [{"title": "u", "x": y, "dem": [0.1 * k for k in range(10)], "dem_error": [0.01] * 10, "x_label": "y",
                 "y_label": "u", "continuum": {}},
                {"title": "phi", "x": y, "dem": [0.58] * 10, "dem_error": [0.0] * 10, "x_label": "y", "y_label": "phi",
                 "continuum": {}}]
    (d / "record.json").write_text(json.dumps({"dem": dem, "section": {"mu_of_i": mui}, "profiles": profiles,
                                               "fits": {"Bagnold A": {"value": 310.0, "error": 5.0, "unit": "m^-0.5/s",
                                                                      "meaningful": True, "reason": ""}},
                                               "wall_time_s": {"total": 1.0},
                                               "dem_store": {"continuation": continuation}}))
    return {"spec": spec, "key": name, "dir": f"cases/{name}"}


@pytest.fixture
def sweep(tmp_path):
    t24, t26 = math.tan(math.radians(24)), math.tan(math.radians(26))
    cases = [_case(tmp_path, "chute", 22.0, "stopped"),
             _case(tmp_path, "chute", 24.0, "steady", mu=t24 * 1.003, se=0.004, since=1.1),
             _case(tmp_path, "chute", 26.0, "steady", mu=t26 * 1.05, se=0.004, since=0.9),
             _case(tmp_path, "glass", 23.0, "steady", mu=math.tan(math.radians(23)) * 0.99, se=0.005, since=1.4),
             _case(tmp_path, "glass", 24.0, "accelerating")]
    (tmp_path / "campaign.json").write_text(json.dumps({"name": "chute", "cases": cases}))
    return tmp_path


def test_rows_window_and_the_two_percent_check(sweep):
    paths = build_report(sweep, write_text_atomic)
    summary = json.loads(paths["summary"].read_text())
    chute, glass = summary["steady_windows"]
    assert chute["material"] == "chute" and chute["window"] == "24-26 deg" and chute["steady_angles_deg"] == [24.0, 26.0]
    assert (chute["checked"], chute["passed"]) == (2, 1)  # 26 deg is 5 % off: outside the 2 % band
    r22, r24, r26 = chute["rows"]
    assert r22["stress_ratio"] is None and "not steady (stopped)" in r22["reason"]
    assert r24["deviation"] == pytest.approx(0.003, rel=1e-9) and r24["within_tolerance"] is True
    assert r24["deviation_error"] == pytest.approx(0.004 / math.tan(math.radians(24)), rel=1e-12)
    assert r26["within_tolerance"] is False and TOLERANCE == 0.02
    assert glass["window"] == "23-23 deg" and (glass["checked"], glass["passed"]) == (1, 1)
    html = paths["html"].read_text()
    assert "The steady window of the inclination sweep" in html
    assert "chute: steady at 24-26 deg; stress ratio within 2 % at 1 of 2 steady angles" in html
    assert "(outside)" in html and "ke drift 2e-08 / fluct. 3e-08" in html
    # the ratio figure and one profile figure per material with a steady angle
    section = html[html.index('id="steady-window"'):html.index("</section>", html.index('id="steady-window"'))]
    assert section.count("<img") == 3


def test_one_angle_is_no_sweep():
    case = {"spec": {"scene": "inclined", "material": "paper", "seed": 1, "params": {}}, "record": None}
    assert steady_windows([case]) == []
    assert evidence_text({"ke": {"drift": float("nan"), "fluctuation": 1.0}}) == ""


def test_continued_angles_are_marked_as_the_flowing_branch(tmp_path):
    """A sweep whose angles went on from a steady flow below says so per row and on the window (its
    steady angles are the flowing branch's, which a poured bed need not reach)."""
    t = {a: math.tan(math.radians(a)) for a in (24, 25, 26)}
    cases = [_case(tmp_path, "chute", 24.0, "steady", mu=t[24], se=0.004, since=0.5),
             _case(tmp_path, "chute", 25.0, "steady", mu=t[25], se=0.004, since=0.6,
                   continuation={"continued": True, "from": 24.0, "along": "theta_deg"}),
             _case(tmp_path, "chute", 26.0, "steady", mu=t[26], se=0.004, since=0.8,
                   continuation={"continued": False, "from": None, "why": "not continued: no steady run below it"})]
    (tmp_path / "campaign.json").write_text(json.dumps({"name": "c", "cases": cases}))
    paths = build_report(tmp_path, write_text_atomic)
    (w,) = json.loads(paths["summary"].read_text())["steady_windows"]
    assert [r["start"] for r in w["rows"]] == ["poured bed", "from the steady flow at 24 deg",
                                               "poured bed (no steady flow below)"]
    assert w["continued"] is True and w["window"].startswith("24-26 deg (some angles continued")
    html = paths["html"].read_text()
    assert "<th class=\"l\">start</th>" in html and "from the steady flow at 24 deg" in html
