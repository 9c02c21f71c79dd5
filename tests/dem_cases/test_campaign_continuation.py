"""Inclination sweeps whose cases continue each other inside a campaign ([case.continuation]).

The claims: a sweep chains upwards along the named parameter, one chain per seed, material and
other parameter; a continued case's keys carry its source's, so a changed source reruns it; bad
tables are refused with the key named; the scheduler never starts a case before the one it
continues; with LIGGGHTS, a continued case's first frame is its source's last, its production is
the shorter one asked for, and a source that was not steady leaves the case to start from its own
poured bed, saying why.
"""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from dem_cases.campaign import campaign_from_dict, case_key, dem_key
from dem_cases.campaign_runner import next_case, run_campaign, source_keys, sources_first
from dem_cases.errors import DemInputError
from dem_cases.pipeline import validate_case
from tests.dem_cases.conftest import needs_liggghts


def _campaign(tmp_path, case: dict, **head):
    data = {"campaign": {"name": "chain", "output": str(tmp_path / "runs"), **head}, "case": [case]}
    return campaign_from_dict(data, validate_params=validate_case)


SWEEP = {"scene": "inclined", "material": "paper", "size": "small", "seeds": [1, 2],
         "sweep": {"theta_deg": [16.0, 14.0, 15.0]},
         "continuation": {"along": "theta_deg", "params": {"duration": 0.02}}}


def test_a_sweep_chains_upwards_per_seed(tmp_path):
    cases = _campaign(tmp_path, SWEEP).cases
    assert len(cases) == 6
    by = {(c.seed, c.params["theta_deg"]): c for c in cases}
    for seed in (1, 2):
        assert by[seed, 14.0].continuation is None
        assert by[seed, 15.0].source() == by[seed, 14.0]
        assert by[seed, 16.0].source() == by[seed, 15.0]  # the whole chain below it, recursively
        assert by[seed, 16.0].source().source() == by[seed, 14.0]
        assert by[seed, 16.0].continued_params()["duration"] == 0.02 and "duration" not in by[seed, 16.0].params
    assert by[1, 15.0].label().endswith("theta_deg=15.0,from theta_deg=14.0 (duration=0.02)]")


def test_a_continued_case_is_keyed_by_its_source(tmp_path):
    material = {"m": 1}
    unchained = {k: v for k, v in SWEEP.items() if k != "continuation"}
    plain = {c.params["theta_deg"]: c for c in _campaign(tmp_path, unchained).cases if c.seed == 1}
    chained = {c.params["theta_deg"]: c for c in _campaign(tmp_path, SWEEP).cases if c.seed == 1}
    assert dem_key(chained[14.0], material) == dem_key(plain[14.0], material)  # the start of the chain
    assert dem_key(chained[15.0], material) != dem_key(plain[15.0], material)
    assert case_key(chained[15.0], material, "c") != case_key(plain[15.0], material, "c")
    other = {c.params["theta_deg"]: c for c in _campaign(tmp_path, {**SWEEP, "params": {"depth": 0.009}}).cases
             if c.seed == 1}
    # a changed source (its depth) changes every case above it
    assert dem_key(other[16.0], material) != dem_key(chained[16.0], material)


@pytest.mark.parametrize("table, words", [
    ({"along": "phi"}, "continuation.along = 'phi': must be a parameter of the sweep (theta_deg)"),
    ({"along": "theta_deg", "step": 1}, "continuation.step: unknown key"),
    ({"along": "theta_deg", "params": {"theta_deg": 3}}, "continuation.params.theta_deg: the parameter continued"),
    ({"along": "theta_deg", "params": {"depth": 0.01}}, "continuation.params.depth: changes the preparation"),
    ({"along": "theta_deg", "params": {"duration": -1}}, "duration"),
    ("theta_deg", "continuation: must be a table"),
])
def test_bad_continuation_tables_are_refused(tmp_path, table, words):
    with pytest.raises(DemInputError, match=None) as exc:
        _campaign(tmp_path, {**SWEEP, "continuation": table})
    assert words in str(exc.value) and str(exc.value).count("\n") == 0, str(exc.value)


def test_only_a_continuable_scene_continues(tmp_path):
    case = {"scene": "tube", "material": "paper", "size": "small", "sweep": {"packing_fraction": [0.55, 0.56]},
            "continuation": {"along": "packing_fraction"}}
    with pytest.raises(DemInputError, match="scene tube cannot continue another run"):
        _campaign(tmp_path, case)


def test_the_scheduler_holds_a_case_until_its_source_is_done(tmp_path):
    cases = _campaign(tmp_path, SWEEP).cases
    todo = [(c, f"k{n}", None) for n, c in enumerate(cases)]
    sources = source_keys(todo)
    assert len(sources) == 4
    ordered = sources_first(list(reversed(todo)))
    seen = set()
    for s, k, _ in ordered:
        assert sources.get(k) is None or sources[k] in seen
        seen.add(k)
    blocked = {k for k, src in sources.items()}
    first = next_case(ordered, [], blocked)
    assert ordered[first][0].continuation is None
    assert next_case([x for x in ordered if x[1] in blocked], [], blocked) is None


def test_a_finished_source_holds_nothing_back(tmp_path):
    cases = [c for c in _campaign(tmp_path, SWEEP).cases if c.seed == 1]
    todo = [(c, c.label(), None) for c in cases if c.params["theta_deg"] != 14.0]  # 14 deg already done
    assert list(source_keys(todo).values()) == [next(c.label() for c in cases if c.params["theta_deg"] == 15.0)]


# ------------------------------------------------------------------------------------- LIGGGHTS
CHAIN = """
[campaign]
name = "chain"
output = "{out}"
np = 1

[[case]]
scene = "inclined"
material = "paper"
size = "small"
[case.params]
duration = {duration}
n_frames = 6
[case.sweep]
theta_deg = {angles}
[case.continuation]
along = "theta_deg"
params = {{duration = {continued}, n_frames = 3}}
"""


def _chain_run(tmp_path, duration: float, angles=(14.0, 15.0), continued=0.15):
    from dem_cases.campaign import load_campaign
    path = tmp_path / "chain.toml"
    path.write_text(CHAIN.format(out=tmp_path / "runs", duration=duration, angles=list(angles), continued=continued))
    campaign = load_campaign(path, validate_params=validate_case)
    summary = run_campaign(campaign, progress=False, build_report=False)
    records = {}
    for case in (tmp_path / "runs" / "cases").iterdir():
        rec = json.loads((case / "record.json").read_text())
        status = json.loads((case / "status.json").read_text())
        records[rec["spec"]["params"]["theta_deg"]] = (rec, status)
    return summary, records


def _frames(store):
    with h5py.File(store) as h5:
        return {k: h5["frames"][k][()] for k in ("position", "velocity", "step")}


@needs_liggghts
@pytest.mark.liggghts
def test_a_campaign_continues_the_next_angle_from_a_steady_flow(tmp_path):
    """Two workers, two angles: 15 deg waits for 14 deg (0.3 s, steady by then), starts from its
    end state, runs the 0.15 s asked for, and says so."""
    summary, records = _chain_run(tmp_path, 0.3)
    assert summary["done"] == 2, summary
    (low, low_status), (high, high_status) = records[14.0], records[15.0]
    assert low["dem_store"]["continuation"] is None
    cont = high["dem_store"]["continuation"]
    assert cont["continued"] is True and cont["from"] == 14.0 and "why" not in cont
    assert high_status["started"] >= low_status["finished"] - 1e-6  # held back until its source was done
    a, b = _frames(low["dem_store"]["path"]), _frames(high["dem_store"]["path"])
    assert np.array_equal(b["position"][0], a["position"][-1]) and np.array_equal(b["velocity"][0], a["velocity"][-1])
    assert len(b["step"]) == 4 and len(a["step"]) == 7  # 0.15 s in 3 frames (+ the first) against 0.3 s in 6
    prep = high["dem_store"]["preparation"]
    assert prep["continued_from"].endswith(low["dem_store"]["path"].split("/")[-2])
    assert high["wall_time_s"]["dem"] < low["wall_time_s"]["dem"]
    # the campaign's dense-flow comparison of its steady flows, and the page's table of it
    from dem_cases.campaign_runner import write_report
    from dem_cases.mu_of_i import campaign_analysis
    dense = json.loads(campaign_analysis(tmp_path / "runs").read_text())
    steady = [label for label, ok in dense["steady"].items() if ok]
    assert "inclined paper 14 deg small" in steady
    rows = {(r["label"], r["model"]): r for r in dense["comparison"]}
    kernel = rows[("inclined paper 14 deg small", "(27), kernel nu")]
    assert kernel["parameters"]["nu_m2_s"] == pytest.approx(low["kernel"]["nu_cubature"], rel=1e-12)
    assert np.isfinite(kernel["rel_rms_error"]) and kernel["wall_time_s"] > 0
    assert "paper" in dense["fits"] and dense["power_balance"][0]["label"] in steady
    page = write_report(tmp_path / "runs", "output")["html"].read_text()
    assert "Dense flows: which continuum model predicts the DEM" in page and "inclined paper 14 deg small" in page


@needs_liggghts
@pytest.mark.liggghts
def test_a_source_that_did_not_settle_leaves_the_case_to_its_own_start(tmp_path):
    """A 0.02 s production is no steady flow: the 15 deg case starts from its own poured bed with its
    own parameters, and its record says why."""
    summary, records = _chain_run(tmp_path, 0.02)
    assert summary["done"] == 2, summary
    high = records[15.0][0]
    cont = high["dem_store"]["continuation"]
    assert cont["continued"] is False and "no steady run below it (theta_deg = 14.0: its flow was" in cont["why"]
    assert not (high["dem_store"]["preparation"] or {}).get("continued_from")
    assert len(_frames(high["dem_store"]["path"])["step"]) == 7
    assert any("it started from its own preparation" in n for n in high["notes"])


@needs_liggghts
@pytest.mark.liggghts
def test_an_unsteady_step_is_passed_over_for_the_nearest_steady_one(tmp_path):
    """14 deg steady (0.3 s); 20 deg continued from it for 0.05 s has not settled at its new angle
    (measured: not_reached); 21 deg goes on from 14 deg's end state, and says that it passed 20 deg over."""
    summary, records = _chain_run(tmp_path, 0.3, angles=(14.0, 20.0, 21.0), continued=0.05)
    assert summary["done"] == 3, summary
    low, mid, top = (records[a][0] for a in (14.0, 20.0, 21.0))
    assert mid["dem_store"]["continuation"]["continued"] is True and mid["dem_store"]["continuation"]["from"] == 14.0
    assert mid["dem"]["steady_state"] != "steady"
    cont = top["dem_store"]["continuation"]
    assert cont["continued"] is True and cont["from"] == 14.0, cont
    assert len(cont["skipped"]) == 1 and cont["skipped"][0].startswith("theta_deg = 20.0: its flow was")
    a, c = _frames(low["dem_store"]["path"]), _frames(top["dem_store"]["path"])
    assert np.array_equal(c["position"][0], a["position"][-1])
    assert any("below it: theta_deg = 20.0" in n for n in top["notes"])
