"""Campaigns end to end with the real LIGGGHTS: a two-case campaign, resume after a kill, Dask, the page."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from html.parser import HTMLParser
from pathlib import Path

import pytest

from dem_cases.campaign import load_campaign
from dem_cases.campaign_runner import run_campaign
from dem_cases.pipeline import validate_case
from reports.page import comparable
from tests.reports.test_page_browser import _defects

pytestmark = pytest.mark.liggghts

CAMPAIGN = """
[campaign]
name = "tiny"
output = "{out}"
np = 1

[[case]]
scene = ["tube", "inclined"]
material = "paper"
size = "small"
"""


def write_campaign(tmp: Path, out: Path) -> Path:
    path = tmp / f"{out.name}.toml"
    path.write_text(CAMPAIGN.format(out=out))
    return path


def same(a, b, path="summary", rtol=1e-9):
    """Recursive equality with a relative tolerance on floats (sums in the CG may reorder)."""
    if isinstance(a, dict):
        assert set(a) == set(b), f"{path}: keys differ: {set(a) ^ set(b)}"
        for k in a:
            same(a[k], b[k], f"{path}.{k}", rtol)
    elif isinstance(a, list):
        assert len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]", rtol)
    elif isinstance(a, float) and isinstance(b, float):
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=rtol, abs=1e-300), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reference")
    out = tmp / "runs"
    campaign = load_campaign(write_campaign(tmp, out), validate_params=validate_case)
    summary = run_campaign(campaign, progress=False)
    return tmp, out, summary


def test_two_case_campaign_end_to_end(reference):
    """The numbers of the two-case report, each against a value worked out here. Paper material
    (hooke/stiffness, constant dashpots c = γ m/2 with γ_n = 5000, γ_t = 1000 1/s, d = 2 mm):
    kernel ν = 432 d², λ = 384 d², printed ν = 48 d² at the material file's packing fraction 0.6,
    scaled by φ/0.6 to the packing fraction the DEM ran at (recorded); from Z measured contacts per grain at
    distance s ≈ d − δ̄: ν = 150 Z s², λ = (400/3) Z s² (measured ν 2.634e-3 and 3.649e-3 m²/s
    at Z = 4.39 and 6.21). The particle counts are the stores' grains, the CG mass is exact, the
    inclined layer's momentum balance closes to 5% (measured 1.3%) and the tube wall carries the
    weight within 10% (measured 0.961 ± 0.030 on this short, not yet steady run)."""
    from dem_cases.store import RunStore

    _, out, summary = reference
    assert summary["n_cases"] == 2 and summary["done"] == 2 and summary["failed"] == 0
    report = json.loads((out / "report" / "summary.json").read_text())
    assert set(report["scenes"]) == {"tube", "inclined"}
    d = 0.002
    for scene, entries in report["scenes"].items():
        (entry,) = entries
        assert entry["state"] == "done"
        k = entry["kernel"]
        assert k["packing_fraction_material_file"] == 0.6 and 0.3 < k["packing_fraction"] < 0.74
        state = k["packing_fraction"] / 0.6
        assert k["nu_cubature"] == pytest.approx(432 * d ** 2 * state, rel=1e-9)
        assert k["lambda_cubature"] == pytest.approx(384 * d ** 2 * state, rel=1e-9)
        assert k["nu_closed_form"] == pytest.approx(48 * d ** 2 * state, rel=1e-12)
        s2 = (d - k["mean_overlap_m"]) ** 2
        assert k["nu_measured_contacts"] == pytest.approx(150 * k["mean_coordination"] * s2, rel=1e-3)
        assert k["lambda_measured_contacts"] == pytest.approx(400 / 3 * k["mean_coordination"] * s2, rel=1e-3)
        assert 3.0 < k["mean_coordination"] < 8.0
        (store,) = (out / "dem").glob(f"{scene}-*/run.h5")
        with RunStore(store) as rs:
            assert entry["dem"]["n_particles"] == int((rs.types == 1).sum())
        assert entry["wall_time_s"]["dem"] > 0 and entry["wall_time_s"]["cg"] > 0
        variants = {c["variant"]: (c["nu"], c["lam"]) for c in entry["comparisons"]}
        if not variants:  # no continuum solve on an unsteady flow or with an undetermined slip: said why
            record = json.loads(next((out / "cases").glob(f"{scene}-*/record.json")).read_text())
            assert any(n.startswith("No continuum solve:") for n in record["notes"]), record["notes"]
            continue
        assert variants["kernel g = 1"] == (k["nu_cubature"], k["lambda_cubature"])
        assert variants["kernel, measured contacts"] == (k["nu_measured_contacts"], k["lambda_measured_contacts"])
        assert all(c["verdict"] == "ok" and math.isfinite(c["error_vs_dem"]) for c in entry["comparisons"])
    assert report["scenes"]["tube"][0]["dem"]["mass_rel_error_max"] < 1e-13
    assert report["scenes"]["inclined"][0]["dem"]["momentum_balance_rel_rms"] < 0.05
    assert report["scenes"]["tube"][0]["fits"]["wall force / weight"]["value"] == pytest.approx(1.0, abs=0.1)
    # a rerun reuses both cases and recomputes nothing
    again = run_campaign(load_campaign(next(out.parent.glob("*.toml")), validate_params=validate_case), progress=False)
    assert again["reused"] == 2
    same(comparable(again), comparable(summary))


class _Sections(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids, self.tables, self.imgs, self.text = [], 0, 0, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.ids.append(a.get("id"))
        self.tables += tag == "table"
        self.imgs += tag == "img" and a.get("src", "").startswith("data:image/png;base64,")

    def handle_data(self, data):
        self.text.append(data)


def test_page_parses_with_every_section_and_numbers(reference):
    _, out, _ = reference
    html = (out / "report" / "index.html").read_text()
    parser = _Sections()
    parser.feed(html)
    optional = ("appendix-speed", "dense-flows")  # the dense-flow section only when a flow was steady
    assert [i for i in parser.ids if i not in optional] == ["verdict", "overview", "scene-tube", "scene-inclined",
                                                            "provenance"]
    assert _defects(html) == []  # nan, raw dicts, -0, paths, unit-less numbers (the browser test's checks)
    assert parser.tables >= 10 and parser.imgs >= 3
    text = " ".join(parser.text)
    summary = json.loads((out / "report" / "summary.json").read_text())
    nu = summary["scenes"]["tube"][0]["kernel"]["nu_cubature"]
    assert f"{nu:.4g}" in text  # the page shows the stored number
    csv = (out / "report" / "table.csv").read_text().splitlines()
    assert csv[0].startswith("scene,case,state,quantity") and len(csv) > 5
    # dcw report rebuilds the page from stored results alone
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "report", str(out), "--json"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["done"] == 2


def test_resume_after_kill_mid_case(reference, tmp_path):
    _, _, ref_summary = reference
    out = tmp_path / "runs"
    path = write_campaign(tmp_path, out)
    proc = subprocess.Popen([sys.executable, "-m", "dem_cases.cli", "campaign", str(path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    killed_running = False
    while time.time() < deadline and proc.poll() is None:
        states = [json.loads(p.read_text()).get("state") for p in out.glob("cases/*/status.json") if p.stat().st_size]
        if "done" in states and "running" in states:
            os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its LIGGGHTS, mid-case
            killed_running = True
            break
        time.sleep(0.05)
    proc.wait(timeout=30)
    assert killed_running, "the campaign finished before a kill point was reached"
    done_before = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("cases/*/record.json")}
    assert len(done_before) == 1
    summary = run_campaign(load_campaign(path, validate_params=validate_case), progress=False)
    # a killed atomic write leaves only its temporary, never a half-written final file; the resume removes it
    assert not list(out.rglob("*.partial")), "a temporary was left after the resume"
    assert summary["reused"] == 1 and summary["done"] == 2
    for name, mtime in done_before.items():
        assert (out / "cases" / name / "record.json").stat().st_mtime_ns == mtime  # not recomputed
    same(comparable(summary), comparable(ref_summary))


def test_dask_local_cluster_gives_the_same_summary(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, _, ref_summary = reference
    out = tmp_path / "runs"
    campaign = load_campaign(write_campaign(tmp_path, out), validate_params=validate_case)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        summary = run_campaign(campaign, executor="dask", client=client, progress=False)
    assert summary["done"] == 2
    same(comparable(summary), comparable(ref_summary))
    ref = json.loads((reference[1] / "report" / "summary.json").read_text())
    got = json.loads((out / "report" / "summary.json").read_text())
    same(comparable(got), comparable(ref))


def test_analysis_rerun_reuses_the_stored_dem_run(reference, tmp_path):
    """Records gone (as after a change of the CG, fits or solvers): the analysis reruns, the DEM does not."""
    import shutil

    src_tmp, out, ref_summary = reference
    copy = tmp_path / "runs"
    shutil.copytree(out, copy)
    stores = {p: p.stat().st_mtime_ns for p in copy.glob("dem/*/run.h5")}
    assert len(stores) == 2
    shutil.rmtree(copy / "cases")
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(out=copy))
    summary = run_campaign(load_campaign(path, validate_params=validate_case), progress=False)
    assert summary["done"] == 2 and summary["reused"] == 0
    for p, mtime in stores.items():
        assert p.stat().st_mtime_ns == mtime
    for rec in copy.glob("cases/*/record.json"):
        assert json.loads(rec.read_text())["dem_store"]["reused"] is True
    same(comparable(summary), comparable(ref_summary))
