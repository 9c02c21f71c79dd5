"""The page as a reader sees it: Debian's Chromium, headless, opens index.html; every image loads
and nothing is wider than a 1400 px window. The text a reader sees and the figures' legends are
checked for classes of defect rather than for given strings: a NaN printed as a number, a Python
dict or list printed raw, a negative zero, a number in a key-value table with neither a unit nor a
dimensionless name, a legend naming an entry twice, a file path where a name belongs.

Chromium is installed by ``make setup`` (Debian package ``chromium``); without it the test is
skipped with that reason.
"""
import base64
import csv
import html as html_lib
import json
import math
import re
import shutil
import subprocess
import zlib
from html.parser import HTMLParser

import numpy as np
import pytest

from dem_cases.atomic import write_text_atomic
from reports.environment import environment
from reports.page import build_report

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
WIDTH_PX = 1400
PROBE = """<script>
window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  const broken = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).length;
  const wide = Array.from(document.querySelectorAll('body *')).filter(e => e.getBoundingClientRect().right > %d + 1).length;
  const out = document.createElement('pre');
  out.id = 'probe';
  out.textContent = JSON.stringify({images: imgs.length, broken: broken, scroll_width: document.documentElement.scrollWidth,
                                    overflowing: wide});
  document.body.appendChild(out);
});
</script>""" % WIDTH_PX


def _record(scene):
    x = np.linspace(0.0, 0.02, 40)
    rec = {"kernel": {"nu_cubature": 2e-3, "lambda_cubature": 1.8e-3, "nu_measured_contacts": 4e-3,
                      "lambda_measured_contacts": 3e-3, "packing_fraction": 0.62, "packing_fraction_material_file": 0.6},
           "fits": {"nu (37)": {"value": 0.012, "error": 0.001, "unit": "m^2/s", "meaningful": True, "reason": ""}},
           "comparisons": [{"variant": "kernel g = 1", "nu": 2e-3, "lam": 1.8e-3, "error_vs_dem": 0.8,
                            "wall_time_s": 0.0, "verdict": "ok"},
                           {"variant": "best fit to DEM", "nu": 0.012, "lam": 1.8e-3, "error_vs_dem": 0.03,
                            "wall_time_s": 0.02, "verdict": "ok"}],
           "profiles": [{"title": "u(y)", "x": x.tolist(), "dem": (x * (0.04 - x)).tolist(), "dem_error": [1e-5] * 40,
                         "x_label": "y above base (m)", "y_label": "u (m/s)",
                         "continuum": {"kernel g = 1": {"x": x.tolist(), "y": (0.5 * x * (0.04 - x)).tolist()}}}],
           "figures": [{"kind": "width_sweep", "data": {"widths_d": [0.5, 1, 2, 4], "value": [0.1, 0.11, 0.11, 0.09],
                                                         "label": "amplitude (m/s)"}}],
           "wall_time_s": {"dem": 10.0, "cg": 1.0, "total": 12.0},
           "dem": {"n_particles": 1000}, "stability": {"grid": 64}, "notes": ["a note"],
           "verdict": [{"quantity": "nu", "unit": "m^2/s", "dem": {"value": 0.012, "error": 0.001, "meaningful": True,
                                                                  "reason": ""},
                        "kernel_g1": 2e-3, "kernel_measured": 4e-3, "cg_width_d": 1.0, "n_particles": 1000,
                        "how": "test"}]}
    if scene == "vibrating_bed":
        g = np.linspace(0, 1, 12)
        X, Y = np.meshgrid(g, g)
        rec["figures"] = [{"kind": "streamlines", "data": {
            name: {"x": g.tolist(), "y": g.tolist(), "u": np.sin(np.pi * X).tolist(), "v": np.cos(np.pi * Y).tolist(),
                   "x_label": "x / W", "y_label": "y / W"} for name in ("DEM (time average)", "paper form")}}]
        roll = {"sense": "clockwise", "centre_x_m": 0.02, "centre_y_m": 0.01, "peak_psi_m2_s": -1e-5, "area_m2": 1e-3,
                "circulation_m2_s": -2e-4, "circulation_error_m2_s": 3e-5}
        rec["section"] = {"bed_flow": {"measured": True, "reason": "", "resolved": True, "resolved_fraction": 0.8,
                           "criterion": "a test criterion", "n_blocks": 30, "periods_per_block": 2,
                           "split_half_correlation": 0.9, "limits": "what the scene cannot test",
                           "rms_roll_speed": {"value": 0.004, "error": 0.0005, "upper_bound": None, "resolved": True},
                           "rolls": [roll, dict(roll, sense="counterclockwise", centre_x_m=0.06,
                                                circulation_m2_s=2e-4)]}}
        rec["comparisons"] = [dict(c, rms_roll_speed_m_s=0.003, stream_correlation=0.7, stream_correlation_error=0.05)
                              for c in rec["comparisons"]]
    return rec


MATERIAL_PATH = "/home/user/dcw/dem_cases/campaigns/../materials/paper_sticky_wall.toml"


def _shear_wave(polarization):
    """A shear-wave record as its pipeline writes it: the longitudinal ring-down measures nu + lambda,
    here 9.9e-5 m^2/s more than nu with an error of 2.9e-3 m^2/s (lambda not resolved)."""
    rec = _record("shear_wave")
    value = 4.0e-3 if polarization == "transverse" else 4.0e-3 + 9.9e-5
    quantity = "nu" if polarization == "transverse" else "nu_plus_lambda"
    rec["verdict"] = [{"quantity": quantity, "unit": "m^2/s", "how": "ring-down",
                       "dem": {"value": value, "error": 2.0e-3, "meaningful": True, "reason": ""},
                       "kernel_g1": 2e-3 if quantity == "nu" else 3.8e-3, "kernel_measured": 4e-3,
                       "cg_width_d": None, "n_particles": 4000,
                       "exponent": {"p": 1.72, "p_stderr": 0.05, "meaningful": True, "verdict": "attenuation"}}]
    rec["nu_lambda_table"] = [{"source": "kernel, cubature", "nu": 2e-3, "nu_error": 1e-6, "lam": 1.8e-3,
                               "lam_error": None, "ratio": 1.0}]
    if polarization == "longitudinal":
        rec["nu_lambda_table"].append({"source": "DEM ring-down (pure decay), longitudinal", "nu": None, "nu_error": None,
                                       "lam": None, "lam_error": None, "nu_plus_lambda": value,
                                       "nu_plus_lambda_error": 2e-3, "ratio": value / 3.8e-3})
    else:
        rec["nu_lambda_table"].append({"source": "DEM ring-down (pure decay)", "nu": value, "nu_error": 2e-3,
                                       "lam": None, "lam_error": None, "ratio": value / 2e-3})
    rec["dem"] = {"n_particles": 4000, "polarization": polarization, "thermo_samples": 200, "loop_time_s": 3.5,
                  "shift_m": -0.0}
    return rec


def _campaign(root):
    cases = []
    for polarization in ("transverse", "longitudinal"):
        name = f"shear_wave-{polarization}"
        d = root / "cases" / name
        d.mkdir(parents=True)
        (d / "status.json").write_text(json.dumps({"state": "done", "label": f"shear_wave[paper_sticky_wall,{polarization}]"}))
        (d / "record.json").write_text(json.dumps(_shear_wave(polarization)))
        cases.append({"spec": {"scene": "shear_wave", "material": MATERIAL_PATH, "size": "demo", "seed": 1,
                               "params": {"polarization": polarization}, "np": 1}, "key": name, "dir": f"cases/{name}"})
    for i, scene in enumerate(("inclined", "vibrating_bed")):
        d = root / "cases" / scene
        d.mkdir(parents=True)
        (d / "status.json").write_text(json.dumps({"state": "done", "label": f"{scene}[paper,small,seed=1]"}))
        (d / "record.json").write_text(json.dumps(_record(scene)))
        cases.append({"spec": {"scene": scene, "material": "paper", "size": "small", "seed": 1, "params": {}, "np": 1},
                      "key": scene, "dir": f"cases/{scene}"})
    # an inclination sweep whose higher angles continued the steady flow below: the widest table
    for theta, start in ((24.0, None), (25.0, 24.0), (26.0, 25.0)):
        name = f"chute-{theta:g}"
        d = root / "cases" / name
        d.mkdir(parents=True)
        rec = _record("inclined")
        tan = math.tan(math.radians(theta))
        rec["dem"] = {"n_particles": 573, "theta_deg": theta, "steady_state": "steady", "steady_since_s": 0.6,
                      "wall_time_to_steady_s": 12.0, "packing_fraction_bulk": 0.559,
                      "steady_evidence": {s: {"mean": 0.17, "drift": 0.002, "fluctuation": 0.006, "flat": True}
                                          for s in ("ke", "flux_velocity", "base_force_x")}}
        rec["section"] = {"mu_of_i": {"meaningful": True, "mu_mean": 1.004 * tan, "mu_mean_se": 0.004, "reason": ""}}
        rec["dem_store"] = {"continuation": None if start is None else {"continued": True, "from": start}}
        u = rec["profiles"][0]
        rec["profiles"] = [u, dict(u, title="phi(y)", dem=[0.559] * len(u["x"]), y_label="phi")]  # as inclined writes
        (d / "status.json").write_text(json.dumps({"state": "done", "label": name}))
        (d / "record.json").write_text(json.dumps(rec))
        cases.append({"spec": {"scene": "inclined", "material": "chute", "size": "small", "seed": 1,
                               "params": {"theta_deg": theta}, "np": 1}, "key": name, "dir": f"cases/{name}"})
    (root / "campaign.json").write_text(json.dumps({"name": "browser", "cases": cases}))
    (root / "analyses").mkdir()
    (root / "analyses" / "mu_of_i.json").write_text(json.dumps(DENSE_FLOWS))


def _row(label, scene, model, rel, wall, verdict, **extra):
    return {"label": label, "scene": scene, "model": model, "rel_rms_error": rel, "dem_rel_error": 0.02,
            "chi2": 30.0, "chi2_expected": 12.0, "wall_time_s": wall, "verdict": verdict, **extra}


#: A dense-flow comparison as ``dem_cases.mu_of_i.campaign_analysis`` writes it (a model without a
#: steady solution has no error: NaN in the file, never on the page).
DENSE_FLOWS = {
    "fits": {"chute": {"on": "inclined", "verdict": "the mu(I) law fits within the errors",
                       "cases": [["inclined chute 24 deg", 30], ["inclined chute 25 deg", 31]],
                       "law": {"meaningful": True, "chi2": 40.2, "chi2_expected": 41.0, "p_value": 0.47,
                               "parameters": {"mu_s": {"value": 0.38, "stderr": 0.02, "unit": ""},
                                              "mu_2": {"value": 0.64, "stderr": 0.05, "unit": ""},
                                              "I_0": {"value": 0.28, "stderr": 0.09, "unit": ""}}},
                       "law_for_prediction": {"mu_s": 0.38, "mu_2": 0.64, "I_0": 0.28,
                                              "what": "the three-parameter fit"}}},
    "not_steady": ["inclined chute 26 deg"],
    "comparison": [_row("inclined chute 24 deg", "inclined", "(27), kernel nu", 3.1, 0.004, "fails: rel. rms error 3.1"),
                   _row("inclined chute 24 deg", "inclined", "(27), best constant nu", 0.06, 0.003, "close"),
                   _row("inclined chute 24 deg", "inclined", "mu(I), fitted on the inclined flows", 0.03, 0.05,
                        "consistent", prediction="in-sample (the flows of the fit)"),
                   _row("tube chute phi 0.59", "tube", "mu(I), fitted on the inclined flows", float("nan"), None,
                        "fails: no steady solution", prediction="held out (not in the fit)")],
    "power_balance": [{"label": "inclined chute 24 deg", "bulk": {"meaningful": True, "mean_flow_power_W": 0.0123,
                                                                 "dissipation_W": 0.0119, "closure": 0.97,
                                                                 "closure_se": 0.04}},
                      {"label": "tube chute phi 0.59", "bulk": {"meaningful": False, "reason": "fewer than 2 bins"}}],
}


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (make setup installs it)")
def test_every_image_loads_and_the_page_fits_1400_px(tmp_path):
    _campaign(tmp_path)
    paths = build_report(tmp_path, write_text_atomic)
    html = paths["html"].read_text()
    assert html.index('id="verdict"') < html.index('id="overview"')  # the answer first
    assert "from the steady flow at 25 deg" in html and 'id="steady-window"' in html
    # the dense-flow comparison: its fit, the three models (a failed one without a number), the balance
    text = _visible_text(html)
    dense = text[text.index("Dense flows: which continuum model predicts the DEM"):]
    assert "mu_s 0.38 0.02" in dense and "held out (not in the fit)" in dense and "fails: no steady solution" in dense
    assert "0.97 0.04" in dense and "no balance: fewer than 2 bins" in dense
    env = environment()  # provenance: the set-up beside the code revision
    assert f"Open MPI {env['openmpi']}" in html and env["liggghts_package"] in html
    assert f"requirements/lock.txt {env['lock_sha256']}" in html and env["code_revision"] in html
    result = _probe(tmp_path, html)
    n_images = html.count("<img ")
    assert result["images"] == n_images >= 5  # profile, width sweep, stream lines, budget-free error vs time ...
    assert result["broken"] == 0
    assert result["scroll_width"] <= WIDTH_PX
    assert result["overflowing"] == 0, result
    # the probe itself sees a broken image and an element wider than the window
    bad = _probe(tmp_path, html.replace("</h1>", '</h1><div style="width:2000px">wide</div>'
                                        '<img alt="missing" src="data:image/png;base64,AAAA">'))
    assert bad["broken"] == 1 and bad["overflowing"] >= 1 and bad["scroll_width"] > WIDTH_PX
    assert _defects(html) == []
    assert html.count(f'title="{MATERIAL_PATH}"') >= 1  # the material's path: in a tooltip
    # the checks see each class of defect
    for planted in ("<p>u nan m/s</p>", "<p>{'mean': 0.17}</p>", "<p>shift -0 m</p>",
                    '<table><tr><td class="l">closure</td><td class="l">13.1</td></tr></table>',
                    f"<p>{MATERIAL_PATH}</p>"):
        assert len(_defects(html.replace("</h1>", "</h1>" + planted))) == 1, planted
    assert _legend_duplicates(_figure('legend', ['a', 'b', 'a'])) == ["a"]


def test_an_unresolved_value_is_a_bound_not_a_number(tmp_path):
    """lambda = (nu + lambda) - nu within 2 errors of zero: "not resolved" with its bound on the page and
    meaningful = false in table.csv; the longitudinal row is labelled nu + lambda; one sentence says what
    was found before the verdict table."""
    _campaign(tmp_path)
    paths = build_report(tmp_path, write_text_atomic)
    text = _visible_text(paths["html"].read_text())
    assert "not resolved: |lambda| < 0.0058" in text  # |9.9e-5| + 2 * 2.8e-3
    headline = text[text.index("Found:"):text.index("scene quantity")]
    assert "shear_wave ν 2 ± 1" in headline and "not resolved by the DEM: shear_wave λ" in headline
    assert "longitudinal: ν + λ" in text and "(of ν + λ)" in text
    rows = list(csv.DictReader(paths["csv"].read_text().splitlines()))
    lam = next(r for r in rows if r["quantity"] == "DEM: lambda")
    assert lam["meaningful"] == "False" and lam["note"].startswith("not resolved")
    assert next(r for r in rows if r["quantity"] == "DEM: nu" and r["scene"] == "shear_wave")["meaningful"] == "True"


class _Text(HTMLParser):
    """The text a reader sees (no script or style), and each table's rows of cells."""

    def __init__(self):
        super().__init__()
        self.parts, self.rows, self._skip, self._cell = [], [], 0, None

    def handle_starttag(self, tag, attrs):
        self._skip += tag in ("script", "style")
        if tag == "tr":
            self.rows.append([])
        if tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        self._skip -= tag in ("script", "style")
        if tag in ("td", "th") and self._cell is not None and self.rows:
            self.rows[-1].append(" ".join("".join(self._cell).split()))
            self._cell = None

    def handle_data(self, data):
        if not self._skip:
            self.parts.append(data)
            if self._cell is not None:
                self._cell.append(data)


def _parsed(html: str) -> _Text:
    parser = _Text()
    parser.feed(html)
    return parser


def _visible_text(html: str) -> str:
    return " ".join(" ".join(_parsed(html).parts).split())


NUMBER = re.compile(r"^[-+]?\d+(\.\d+)?(e[-+]?\d+)?$")
#: Keys of a key-value table that name a count, a flag or a ratio (dimensionless by name).
DIMENSIONLESS = re.compile(r"(^n_|_count|frames|steps|samples|fraction|ratio|_rel_|phi|seed|grid|polarization|"
                           r"verdict|state|integrator|cg)", re.I)


def _defects(html: str) -> list[str]:
    """Every defect of the classes the module docstring names, in words."""
    parsed = _parsed(html)
    text = " ".join(" ".join(parsed.parts).split())
    found = [f"NaN printed: ...{m.group(0)}..." for m in re.finditer(r".{0,30}\bnan\b.{0,10}", text, re.I)]
    found += [f"raw Python value: {m.group(0)}" for m in re.finditer(r"[{\[]'[^']*'\s*[:,].{0,20}", text)]
    found += [f"negative zero: ...{m.group(0)}" for m in re.finditer(r".{0,20}(?<![\w.])-0(?![.\deE])", text)]
    found += [f"a file path: {m.group(0)}" for m in re.finditer(r"\S*/\S*\.toml\b", text)]
    for row in parsed.rows:  # key-value tables: a number needs a unit in its key or a dimensionless name
        if len(row) == 2 and NUMBER.match(row[1]) and "(" not in row[0] and not DIMENSIONLESS.search(row[0]):
            found.append(f"number without a unit: {row[0]} = {row[1]}")
    for src in re.findall(r'src="(data:image/png;base64,[^"]+)"', html):
        found += [f"legend names {label!r} twice" for label in _legend_duplicates(src)]
    return found


def _legend_duplicates(src: str) -> list[str]:
    """Labels a figure's legend (its PNG's ``Legend`` text, reports.page._png) names more than once."""
    png = base64.b64decode(src.split(",", 1)[1])
    labels, pos = [], 8
    while pos < len(png):
        n = int.from_bytes(png[pos:pos + 4], "big")
        kind, body = png[pos + 4:pos + 8], png[pos + 8:pos + 8 + n]
        if kind == b"tEXt" and body.startswith(b"Legend\0"):
            labels = json.loads(body.split(b"\0", 1)[1].decode("latin-1"))
        elif kind == b"zTXt" and body.startswith(b"Legend\0"):
            labels = json.loads(zlib.decompress(body.split(b"\0", 1)[1][1:]).decode("latin-1"))
        pos += 12 + n
    return sorted({x for x in labels if labels.count(x) > 1})


def _figure(kind, labels):
    """A PNG as the page embeds it, with a legend of ``labels`` (to show the legend check works)."""
    from reports.page import _png, plt
    fig, ax = plt.subplots()
    for label in labels:
        ax.plot([0, 1], [0, 1], label=label)
    ax.legend()
    return _png(fig)


def _probe(tmp_path, html: str) -> dict:
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("</body>", PROBE + "</body>"))
    out = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                          "--disable-background-networking", "--disable-component-update", "--disable-sync",
                          f"--user-data-dir={tmp_path / 'chromium-profile'}", f"--window-size={WIDTH_PX},1000",
                          "--virtual-time-budget=5000", "--dump-dom", probe.as_uri()],
                         capture_output=True, text=True, timeout=120)
    m = re.search(r'<pre id="probe">(.*?)</pre>', out.stdout)
    assert m, out.stderr[-2000:]
    result = json.loads(m.group(1).replace("&quot;", '"'))
    assert math.isfinite(result["scroll_width"])
    return result


def _gap(seed, scale):
    """A decomposition as ``dem_cases.ringdown_gap`` writes it: two modes, seven steps, six factors."""
    from dem_cases.ringdown_gap import STEPS
    modes = []
    for m, k in ((1, 494.0), (2, 988.0)):
        rates = [256.0 * m**2, 606.0 * m**2, 580.0 * m**1.8, 2412.0 * scale * m**1.4, 2027.0 * scale * m**1.4,
                 2058.0 * scale * m**1.4, 2053.0 * scale * m**1.4]
        errors = [0.0, 6.0, 0.0, 46.0, 40.0, 41.0, 60.0]
        steps = [{"name": n, "gamma_1_s": g, "error_1_s": e} for n, g, e in zip(STEPS, rates, errors)]
        factors = [{"name": f"{STEPS[i - 1]} -> {STEPS[i]}", "value": rates[i] / rates[i - 1],
                    "error": 0.02 * rates[i] / rates[i - 1]} for i in range(1, len(STEPS))]
        shares = {"meaningful": True, "parameters": {
            n: {"value": v, "stderr": 0.01, "unit": "1"} for n, v in
            (("affine_dissipated_share", 0.26), ("nonaffine_dissipated_share", 0.93), ("transferred_share", -0.19),
             ("mode_energy_lost_J", 1.6e-8))}}
        modes.append({"mode": m, "k_1_m": k, "steps": steps, "factors": factors,
                      "product": rates[-1] / rates[0], "dem_over_kernel": rates[-1] / rates[0],
                      "dem_over_kernel_error": 0.03 * rates[-1] / rates[0], "shares": shares})
    return {"meaningful": True, "reason": "", "modes": modes, "wall_time_s": 2.7, "n_particles": 343,
            "dashpots": {"gamman": 5000.0 * scale, "gammat": 1000.0, "unit": "1/s"}}


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (make setup installs it)")
def test_the_ringdown_gap_and_the_dashpot_coefficients_render_within_the_page(tmp_path):
    """Two seeds of a five-material shear-wave sweep: each case's gap section, the gap over seeds and
    the dashpot-coefficient table load, fit 1400 px and have none of the checked defects."""
    cases = []
    for seed in (1, 2):
        for i, scale in enumerate((0.25, 0.5, 1.0, 2.0, 4.0)):
            rec = _shear_wave("transverse")
            rec["section"] = {"gap": _gap(seed, scale)}
            if i >= 3:  # the gamma_t half of the sweep
                rec["section"]["gap"]["dashpots"].update(gamman=5000.0, gammat=1000.0 * scale)
            name = f"sw-{seed}-{i}"
            d = tmp_path / "cases" / name
            d.mkdir(parents=True)
            (d / "status.json").write_text(json.dumps({"state": "done", "label": f"shear_wave[m{i},demo,seed={seed}]"}))
            (d / "record.json").write_text(json.dumps(rec))
            cases.append({"spec": {"scene": "shear_wave", "material": f"m{i}", "size": "demo", "seed": seed,
                                   "params": {}, "np": 1}, "key": name, "dir": f"cases/{name}"})
    (tmp_path / "campaign.json").write_text(json.dumps({"name": "gap", "cases": cases}))
    paths = build_report(tmp_path, write_text_atomic)
    html = paths["html"].read_text()
    text = _visible_text(html)
    assert "From the kernel's rate to the DEM's ring-down, step by step" in text
    assert 'id="ringdown-gap"' in html and "shear_wave[m0,demo, all seeds]" in text
    assert "ν = ν₀ + a_n γ_n + a_t γ_t" in text
    summary = json.loads(paths["summary"].read_text())
    (dc,) = summary["dashpot_coefficients"]
    assert dc["dem"]["combined"]["n_meaningful"] == 2 and dc["linear"]["combined"]["n_meaningful"] == 2
    assert len(summary["ringdown_gap"]) == 5
    # the verdict row reads the exponent over the two seeds: p = 1.72 +- 0.05, 5.6 errors from 2
    assert "Γ ∝ k^p: attenuation, p = 1.72 ± 0.035" in text
    assert {g["polarization"] for g in summary["ringdown_gap"]} == {"transverse"}
    # the linear response against the DEM: 10 cases x 2 modes, lin / DEM = 2058 / 2053 in every row
    assert 'id="linear-vs-dem"' in html and "20 of 20 rows within 10 %" in text
    lv = summary["linear_vs_dem"]
    assert lv["n_rows"] == 20 and all(r["ratio"] == pytest.approx(2058.0 / 2053.0) for r in lv["rows"])
    result = _probe(tmp_path, html)
    assert result["broken"] == 0 and result["scroll_width"] <= WIDTH_PX and result["overflowing"] == 0, result
    assert _defects(html) == []
