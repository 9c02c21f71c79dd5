"""dcw solve / stability: the size estimates are the solve's own numbers, the limits act at them, a
material gives the kernel's nu, printed values carry units."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from continuum import exact
from continuum.kernel import kernel_report
from continuum.problems import BYTES_PER_UNKNOWN, problem
from dem_cases.params import build
from dem_cases.scenes.base import resolve_material

ROOT = Path(__file__).resolve().parent.parent


def dcw(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "dem_cases.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("scene, integrator, grid, sets", [
    ("tube", "euler", 12, {"t_end": "0.01"}),
    ("tube", "steady", 12, {}),
    ("inclined", "ssprk3", 16, {}),
    ("inclined", "imex", 16, {"t_end": "0.5"}),
    ("shear_wave", "ssprk3", 32, {}),
    ("shear_wave", "euler", 16, {"dim": "2"}),
    ("shear_wave", "imex", 32, {}),
    ("vibrating_bed", "imex", 17, {"t_end": "0.5", "form": "consistent"}),
])
def test_step_estimate_is_the_solve_step_count(scene, integrator, grid, sets):
    mod = problem(scene)
    p = build(mod.Params, sets)
    estimate = mod.steps(p, integrator, grid)
    solution = mod.solve(p, integrator, grid)
    assert solution.verdict == "ok"
    assert estimate == solution.n_steps
    assert (estimate == 0) == (integrator == "steady")


def test_unknowns_without_arrays():
    sw = problem("shear_wave")
    assert sw.unknowns(build(sw.Params, {}), 64) == 128
    assert sw.unknowns(build(sw.Params, {"dim": "2"}), 64) == 2 * 64 * 64
    vb = problem("vibrating_bed")
    assert vb.unknowns(build(vb.Params, {}), 65) == 2 * 65 * 65
    assert vb.unknowns(build(vb.Params, {"form": "consistent"}), 65) == 3 * 65 * 65
    # the paper's resolution, 2001^2 nodes, is counted, not allocated
    assert vb.unknowns(build(vb.Params, {"dx": "0.001"}), 65) == 2 * 2001 * 2001
    assert problem("tube").unknowns(build(problem("tube").Params, {}), 10**9) == 10**9


def test_max_steps_acts_at_the_estimate(tmp_path):
    p = build(problem("shear_wave").Params, {})
    n = problem("shear_wave").steps(p, "ssprk3", 64)
    refused = dcw("solve", "shear_wave", "--max-steps", str(n - 1), cwd=tmp_path)
    assert refused.returncode == 2
    assert refused.stderr == (f"error: ssprk3 on grid = 64: about {n:.3g} time steps, above --max-steps {n - 1:.3g}; "
                              f"shorten t_end, coarsen the grid, use imex or raise --max-steps\n")
    ran = dcw("solve", "shear_wave", "--max-steps", str(n), "--json", cwd=tmp_path)
    assert ran.returncode == 0, ran.stderr
    assert json.loads(ran.stdout)["n_steps"] == n
    assert list(tmp_path.iterdir()) == []


def test_max_memory_acts_at_the_estimate(tmp_path):
    gb = 2 * 1000 * BYTES_PER_UNKNOWN / 1e9  # shear wave, 1D, 1000 nodes, two components
    refused = dcw("solve", "shear_wave", "--grid", "1000", "--max-memory-gb", f"{gb * 0.99}", cwd=tmp_path)
    assert refused.returncode == 2 and f"about {gb:.3g} GB (2e+03 unknowns x {BYTES_PER_UNKNOWN} bytes)" in refused.stderr
    ran = dcw("solve", "shear_wave", "--grid", "1000", "--max-memory-gb", f"{gb * 1.01}", "--set", "t_end=1e-5",
              cwd=tmp_path)
    assert ran.returncode == 0, ran.stderr


def test_material_gives_the_kernel_nu(tmp_path):
    """--set material=paper: nu is the kernel's cubature value, the answer is (37)/(38) with it, and the
    output says where nu came from."""
    nu = kernel_report(resolve_material("paper"), 3).cubature.nu
    out = dcw("solve", "inclined", "--set", "material=paper", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["params"]["nu"] == nu
    p = s["params"]
    assert s["u_inf"] == pytest.approx(exact.inclined_u_inf(nu, p["g"], p["theta_deg"], p["k"], p["h"]), rel=1e-10)
    assert s["notes"][0] == f"nu = {nu:.6g} m^2/s from the kernel of material paper (cubature, g = 1)"
    assert s["notes"][1:] == [f"defaults (not given with --set): g = 9.81 m/s^2, h = {p['h']:g} m, k = {p['k']:g} 1/m, "
                              f"theta_deg = {p['theta_deg']:g} deg"]
    text = dcw("solve", "tube", "--set", "material=glass", cwd=tmp_path)
    nu_glass = kernel_report(resolve_material("glass"), 3).cubature.nu
    assert text.returncode == 0, text.stderr
    assert f"nu = {nu_glass:.6g} m^2/s from the kernel of material glass (cubature, g = 1)" in text.stdout


def test_printed_values_carry_units(tmp_path):
    inclined = dcw("solve", "inclined", cwd=tmp_path).stdout.splitlines()
    assert any(line.split()[0] == "u_inf" and line.endswith(" m/s") for line in inclined), inclined
    assert any(line.split()[0] == "depth_from_38" and line.endswith(" m") for line in inclined), inclined
    wave = dcw("solve", "shear_wave", cwd=tmp_path).stdout
    assert " of dt = " in wave.splitlines()[0] and wave.splitlines()[0].split(" of dt = ")[1].split(",")[0].endswith(" s")
    for key in ("decay_rate_measured_per_s", "decay_rate_exact_per_s"):
        assert any(line.split()[0] == key and line.endswith(" 1/s") for line in wave.splitlines()[1:])
    bed = dcw("stability", "vibrating_bed", cwd=tmp_path).stdout.splitlines()
    assert all(" s " not in line for line in bed if line.strip().startswith(("diffusion", "advective")))
    assert any(line.split()[0] == "dx" and line.endswith("(dimensionless)") for line in bed)


def test_stability_dt_checked(tmp_path):
    ok = dcw("stability", "tube", "--dt", "1e-7", "--json", cwd=tmp_path)
    rep = json.loads(ok.stdout)
    assert ok.returncode == 0 and rep["stable"] is True and rep["margin"] == pytest.approx(1e-7 / rep["dt_max"])
    unstable = dcw("stability", "tube", "--dt", "1e-5", "--json", cwd=tmp_path)
    assert unstable.returncode == 1 and json.loads(unstable.stdout)["stable"] is False
