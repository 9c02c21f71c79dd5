"""`dcw solve --tol`: the run chosen meets the tolerance against the exact solutions, and is the
cheapest grid that does; the exact start-up flows; IMEX reaches the time it is asked for."""
import json
import math

import numpy as np
import pytest

from continuum import exact
from continuum.problems import inclined, tube
from dem_cases.cli import main
from dem_cases.solution_io import read_solution


def solve(capsys, tmp_path, scene, *argv):
    out = tmp_path / f"{scene}.h5"
    rc = main(["solve", scene, *argv, "--out", str(out), "--json"])
    assert rc == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out), read_solution(out)


def profile_error(x, u, exact_fn):
    """max |linear interpolant of the nodes - exact| / max |exact| over mid-cells and nodes (the
    interpolation error of a parabola peaks at mid-cell)."""
    mid = 0.5 * (x[1:] + x[:-1])
    points = np.sort(np.concatenate([x, mid]))
    ref = exact_fn(points)
    return float(np.max(np.abs(np.interp(points, x, u) - ref)) / np.max(np.abs(ref)))


CASES = {
    "tube": ([], lambda p: (lambda r: exact.tube_steady(r, p["nu"], p["g"], p["R"], p["w_inf"], p["k"])), "r", "w"),
    "tube navier": (["--set", "k=300", "--set", "nu=0.02"],
                    lambda p: (lambda r: exact.tube_steady(r, p["nu"], p["g"], p["R"], p["w_inf"], p["k"])), "r", "w"),
    "inclined": ([], lambda p: (lambda y: exact.inclined_steady(y, p["nu"], p["g"], p["theta_deg"], p["k"], p["h"])),
                 "y", "u"),
    "inclined shallow": (["--set", "theta_deg=8", "--set", "k=120", "--set", "h=0.01"],
                         lambda p: (lambda y: exact.inclined_steady(y, p["nu"], p["g"], p["theta_deg"], p["k"], p["h"])),
                         "y", "u"),
}


@pytest.mark.parametrize("tol", [1e-3, 1e-5])
@pytest.mark.parametrize("case", sorted(CASES))
def test_tol_meets_the_exact_profile_with_the_fewest_nodes(capsys, tmp_path, case, tol):
    sets, exact_for, xname, uname = CASES[case]
    scene = case.split()[0]
    summary, sol = solve(capsys, tmp_path, scene, "--tol", str(tol), *sets)
    chosen = summary["tolerance"]
    assert chosen["tol"] == tol and chosen["integrator"] == "steady" == summary["integrator"]
    exact_fn = exact_for(sol["params"])
    x, u = sol["coords"][xname], sol["fields"][uname]
    assert len(x) == chosen["grid"]
    err = profile_error(x, u, exact_fn)
    assert err <= tol
    assert err == pytest.approx(chosen["predicted_error"], rel=1e-3)
    # one node fewer no longer meets it: the grid chosen is the cheapest
    _, coarser = solve(capsys, tmp_path, scene, "--grid", str(chosen["grid"] - 1), *sets)
    assert profile_error(coarser["coords"][xname], coarser["fields"][uname], exact_fn) > tol


def test_tol_on_the_shear_wave_meets_the_exact_mode(capsys, tmp_path):
    summary, _ = solve(capsys, tmp_path, "shear_wave", "--tol", "1e-4")
    assert summary["error_vs_exact"] <= 1e-4
    assert summary["error_vs_exact"] == pytest.approx(summary["tolerance"]["predicted_error"], rel=1e-6)
    assert summary["integrator"] == summary["tolerance"]["integrator"]


@pytest.mark.parametrize("argv, words", [
    (["tube", "--tol", "0"], ["--tol", "'0'", "[1e-12, 1)"]),
    (["tube", "--tol", "x"], ["--tol", "'x'", "number"]),
    (["tube", "--tol", "1e-11"], ["--tol", "1e-11", "double precision", "larger tol"]),
    (["tube", "--tol", "1e-3", "--grid", "9"], ["--tol", "--grid 9", "one of them"]),
    (["vibrating_bed", "--tol", "1e-3"], ["--tol", "vibrating_bed", "no exact solution"]),
])
def test_tol_bad_input_is_one_line(capsys, argv, words):
    rc = main(["solve", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: ")
    assert all(w in err[0] for w in words), err[0]


@pytest.mark.parametrize("mod", [tube, inclined])
def test_startup_series_starts_from_the_initial_state_and_ends_steady(mod):
    p = mod.Params()
    length = p.R if mod is tube else p.h
    x = np.linspace(0.0, length, 41)
    start = mod.transient_exact(p, x, 0.0)
    initial = -p.w_inf if mod is tube else 0.0
    scale = np.max(np.abs(mod.transient_exact(p, x, 1e9)))
    # the series of a discontinuity (tube: plug against the wall) converges slowly at the wall only
    assert np.max(np.abs(start[1:-1] - initial)) < 1e-3 * scale
    late = mod.transient_exact(p, x, 50.0 / mod._slowest_rate(p))
    steady = exact.tube_steady(x, p.nu, p.g, p.R, p.w_inf) if mod is tube else \
        exact.inclined_steady(x, p.nu, p.g, p.theta_deg, p.k, p.h)
    assert np.max(np.abs(late - steady)) < 1e-12 * scale


@pytest.mark.parametrize("mod", [tube, inclined])
def test_imex_and_ssprk3_reach_the_startup_flow_at_t_end(mod):
    """SBDF2 once ran as implicit Euler at dt/1.5 on these 1D systems (its previous state was a view
    of the current one) and stopped at 2/3 of t_end: 24 % off. Now both integrators agree with the
    exact start-up flow to the grid's own error."""
    p = mod.Params()
    t_star = 1.0 / mod._slowest_rate(p)
    errors = {}
    for integ, dt in (("imex", t_star / 400), ("ssprk3", None)):
        s = mod.solve(mod.Params(t_end=t_star, dt=dt), integ, 65)
        errors[integ] = s.error_vs_exact
    assert errors["imex"] < 3e-5 and errors["ssprk3"] < 3e-5
    assert math.isclose(errors["imex"], errors["ssprk3"], rel_tol=0.5)
