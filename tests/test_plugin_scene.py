"""A scene added from outside the package, one file per side, with no edit of the workbench: a
toy ring-down scene (its DEM scene and LIGGGHTS template, its campaign plug-in, its continuum
problem, its page section) in a temporary directory, named in ``DCW_PLUGINS``, run as a campaign
with the real LIGGGHTS and shown on the page.

Asserted: ``dcw dem --list`` lists the scene; the campaign runs it (the DEM, the plug-in's CG pass,
fit, solve and record); the record holds the plug-in's own section and figure; the page shows its
section (from the plug-in's template) and its figure; summary.json carries its fit with the unit
the plug-in gave (1/s, not guessed from a name); the plug-in's files enter the code hash that keys
its cases (an edit of the plug-in changes it).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.liggghts

SCENE = '''
"""The toy scene: the shipped shear wave's ring-down under another name, from its own template."""
from pathlib import Path

from dem_cases.scenes.shear_wave import ShearWave


class ToyWave(ShearWave):
    name = "toy_wave"
    template_file = Path(__file__).with_name("toy_wave.in")


SCENE = ToyWave()
'''

PROBLEM = '''
"""The toy's continuum problem: a transverse mode of (27) decays at nu k^2 (exact)."""
import sys
from dataclasses import asdict, dataclass

from continuum.problems import Solution

NAME = "toy_wave"


@dataclass(frozen=True)
class Params:
    nu: float  # m^2/s
    k: float  # 1/m


def solve(p: Params) -> Solution:
    return Solution(scene=NAME, params=asdict(p), integrator="exact", dt=None, n_steps=0, wall_time_s=0.0,
                    verdict="ok", error_vs_exact=0.0, coords={}, fields={}, extras={"decay_rate_1_s": p.nu * p.k ** 2})


PROBLEM = sys.modules[__name__]
'''

PLUGIN = '''
"""The toy's campaign plug-in: the mode-1 ring-down's rate against (27) with the kernel's nu."""
import math
from pathlib import Path

import numpy as np

from coarse.analysis import Results
from coarse.field_analysis import FieldsAnalysis, FieldsOptions
from continuum.problems import problem
from dem_cases.pipeline import fit_entry, kernel_values, variants
from dem_cases.pipeline.plugin import ScenePlugin
from dem_cases.store import RunStore
from reports.fits.ringdown import fit_ringdown
from reports.record import CaseRecord

SECTION = str(Path(__file__).with_name("toy_wave.html.j2"))


class ToyPlugin(ScenePlugin):
    scene = "toy_wave"

    def analyses(self, ctx):
        return {"first": FieldsAnalysis(FieldsOptions(geometry="profile:z", fields=("density", "velocity"),
                                                      average="none"), [0])}

    def fit(self, ctx, cg):
        with RunStore(ctx.store_path) as st:
            th = st.thermo()
        t = np.asarray(th["step"], float) * float(ctx.attrs["timestep_s"])
        k = 2 * math.pi / float(ctx.attrs["scene_attrs"]["box_length"])
        a = np.asarray(th["mode1_sin"], float)
        rd = fit_ringdown(t, a, k, polarisation="transverse")
        return Results(t=t, a=a, k=k, rate=fit_entry(rd.raw, "gamma_1_s"), kernel=kernel_values(ctx, None))

    def solve(self, ctx, cg, f):
        toy = problem("toy_wave")
        rates = {name: toy.solve(toy.Params(nu=nu, k=f.k)).extras["decay_rate_1_s"]
                 for name, nu, _ in variants(f.kernel, None)}
        return Results(rates=rates)

    def record(self, ctx, cg, f, s):
        gamma = f.rate.value
        return CaseRecord(
            kernel=f.kernel, fits={"toy rate": f.rate},
            comparisons=[{"variant": name, "nu": f.kernel["nu_cubature"], "lam": 0.0, "wall_time_s": 0.0,
                          "verdict": "ok", "error_vs_dem": abs(r - gamma) / gamma if gamma else None,
                          "decay_rate_1_s": r} for name, r in s.rates.items()],
            figures=[{"kind": "profile", "data": {"title": "toy ring-down", "x": f.t.tolist(), "dem": f.a.tolist(),
                                                  "x_label": "t (s)", "y_label": "A_1 (m/s)", "continuum": {}}}],
            section={"toy": {"message": f"toy section: {len(f.t)} samples of the mode, "
                                        f"{cg.first.report['n_particles']} particles"}},
            dem={"n_particles": cg.first.report["n_particles"]}, notes=["a toy scene"])


PLUGIN = ToyPlugin()
'''

SECTION = '''<p class="toy-section">{{ rec.section.toy.message }}</p>
'''

CAMPAIGN = '''
[campaign]
name = "toy"
output = "out"
np = 1

[[case]]
scene = "toy_wave"
material = "paper"
size = "small"
[case.params]
duration = 0.005
n_frames = 2
n_particles = 125
modes = "1"
compress_time = 0.01
relax_time = 0.05
'''


@pytest.fixture
def plugin_dir(tmp_path):
    d = tmp_path / "plugins"
    d.mkdir()
    (d / "toy_wave_scene.py").write_text(textwrap.dedent(SCENE))
    (d / "toy_wave_problem.py").write_text(textwrap.dedent(PROBLEM))
    (d / "toy_wave_plugin.py").write_text(textwrap.dedent(PLUGIN))
    (d / "toy_wave.html.j2").write_text(SECTION)
    shutil.copy(ROOT / "dem_cases" / "templates" / "shear_wave.in", d / "toy_wave.in")
    return d


def _env(plugin_dir: Path) -> dict:
    return {**os.environ, "DCW_PLUGINS": "toy_wave_scene,toy_wave_problem,toy_wave_plugin",
            "PYTHONPATH": os.pathsep.join([str(plugin_dir), str(ROOT), os.environ.get("PYTHONPATH", "")])}


def _dcw(args, plugin_dir, cwd, timeout=600):
    return subprocess.run([sys.executable, "-m", "dem_cases.cli", *args], capture_output=True, text=True,
                          env=_env(plugin_dir), cwd=cwd, timeout=timeout)


def _code_version(plugin_dir) -> str:
    out = subprocess.run([sys.executable, "-c", "from dem_cases.campaign import code_version; print(code_version())"],
                         capture_output=True, text=True, env=_env(plugin_dir), check=True)
    return out.stdout.strip()


def test_a_toy_scene_from_a_temporary_module_runs_and_shows_on_the_page(plugin_dir, tmp_path):
    listing = _dcw(["dem", "--list"], plugin_dir, tmp_path)
    assert listing.returncode == 0, listing.stderr
    assert "toy_wave" in listing.stdout

    campaign = tmp_path / "toy.toml"
    campaign.write_text(CAMPAIGN)
    proc = _dcw(["campaign", str(campaign)], plugin_dir, tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]

    out = tmp_path / "out"
    (case_dir,) = (out / "cases").iterdir()
    record = json.loads((case_dir / "record.json").read_text())
    assert record["scene"] == "toy_wave"
    assert record["section"]["toy"]["message"].startswith("toy section: ")
    assert [f["kind"] for f in record["figures"]] == ["profile"]
    rate = record["fits"]["toy rate"]
    assert rate["unit"] == "1/s" and rate["meaningful"] and rate["value"] > 0

    summary = json.loads((out / "report" / "summary.json").read_text())
    (entry,) = summary["scenes"]["toy_wave"]
    assert entry["state"] == "done" and entry["fits"]["toy rate"]["unit"] == "1/s"
    # the continuum rows come from the plug-in's problem: (27)'s rate nu k^2 at the kernel's nu
    k = entry["comparisons"][0]["decay_rate_1_s"] / entry["kernel"]["nu_cubature"]
    assert k > 0

    page = (out / "report" / "index.html").read_text()
    assert 'id="scene-toy_wave"' in page
    assert '<p class="toy-section">toy section: ' in page
    assert page.count('alt="profile"') >= 1

    before = _code_version(plugin_dir)
    with open(plugin_dir / "toy_wave_plugin.py", "a") as fh:
        fh.write("# an edit\n")
    assert _code_version(plugin_dir) != before


def test_a_plug_in_that_does_not_import_is_one_line_naming_the_variable(tmp_path):
    env = {**os.environ, "DCW_PLUGINS": "no_such_plugin_module"}
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "dem", "--list"], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: DCW_PLUGINS = 'no_such_plugin_module': plug-in module 'no_such_plugin_module' does not import "
        "(No module named 'no_such_plugin_module'); give importable module names separated by commas"]


def test_a_plug_in_scene_with_a_shipped_name_is_refused(tmp_path):
    (tmp_path / "clash.py").write_text("from dem_cases.scenes.tube import SCENE as _tube\nSCENE = _tube\n")
    env = {**os.environ, "DCW_PLUGINS": "clash",
           "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "dem", "--list"], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "a plug-in's scene 'tube' has the name of one already registered; choose another name" in proc.stderr
