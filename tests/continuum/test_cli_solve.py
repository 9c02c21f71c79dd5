"""`dcw solve` and `dcw stability`: JSON keys, verdicts, exit codes, solution files."""
import json

from dem_cases.cli import main
from dem_cases.solution_io import read_solution


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_solve_tube_json(capsys):
    rc, out, _ = run(capsys, "solve", "tube", "--set", "nu=0.01", "--set", "R=0.01", "--grid", "64", "--json")
    d = json.loads(out)
    assert rc == 0
    assert {"error_vs_exact", "wall_time_s", "n_steps", "dt", "integrator", "verdict"} <= set(d)
    assert d["error_vs_exact"] < 1e-13 and d["verdict"] == "ok" and d["integrator"] == "steady"


def test_solve_writes_solution_file(capsys, tmp_path):
    out_file = tmp_path / "bed.h5"
    rc, out, _ = run(capsys, "solve", "vibrating_bed", "--set", "form=consistent", "--set", "t_end=0.1",
                     "--grid", "9", "--integrator", "ssprk3", "--out", str(out_file), "--json")
    assert rc == 0 and out_file.exists()
    f = read_solution(out_file)
    assert f["scene"] == "vibrating_bed" and f["fields"]["v1"].shape == (9, 9)
    assert f["params"]["form"] == "consistent" and f["n_steps"] == json.loads(out)["n_steps"]


def test_solve_paper_form_reports_growth(capsys):
    rc, out, _ = run(capsys, "solve", "vibrating_bed", "--set", "a=0", "--set", "t_end=4", "--grid", "17",
                     "--integrator", "ssprk3", "--json")
    d = json.loads(out)
    assert rc == 0 and d["verdict"] == "grows" and d["growth_rate_linear"] > 0


def test_solve_refused_step_json_and_exit_2(capsys):
    rc, out, _ = run(capsys, "solve", "vibrating_bed", "--set", "dt=0.01", "--grid", "17", "--integrator", "euler",
                     "--json")
    d = json.loads(out)
    assert rc == 2 and d["verdict"] == "refused" and "diffusion" in d["message"]


def test_solve_ill_posed_plain_error(capsys):
    rc, _, err = run(capsys, "solve", "tube", "--set", "nu=-1")
    assert rc == 2 and err.startswith("error: nu = -1.0: ill-posed") and len(err.strip().splitlines()) == 1


def test_solve_unknown_key_and_bad_form(capsys):
    rc, _, err = run(capsys, "solve", "inclined", "--set", "theta=10")
    assert rc == 2 and "did you mean 'theta_deg'" in err
    rc, _, err = run(capsys, "solve", "vibrating_bed", "--set", "form=printed")
    assert rc == 2 and "form = 'printed'" in err


def test_stability_json(capsys):
    rc, out, _ = run(capsys, "stability", "vibrating_bed", "--set", "dx=0.001", "--set", "dt=1e-5", "--json")
    d = json.loads(out)
    assert rc == 1
    assert {"dt_max_explicit", "limiting_term", "ill_posed", "stable", "message"} <= set(d)
    assert d["limiting_term"] == "diffusion" and d["stable"] is False and d["ill_posed"] is False
    rc, out, _ = run(capsys, "stability", "shear_wave", "--set", "nu=1e-3", "--set", "lam=-2e-3", "--json")
    d = json.loads(out)
    assert rc == 2 and d["ill_posed"] is True and "ill-posed" in d["message"]
    rc, out, _ = run(capsys, "stability", "inclined", "--dt", "1e-6", "--json")
    assert rc == 0 and json.loads(out)["stable"] is True


def test_solve_shear_wave_nonlocal_table(capsys):
    rc, out, _ = run(capsys, "solve", "shear_wave", "--set", "model=nonlocal", "--set",
                     "material=dem_cases/materials/paper.toml", "--set", "L=0.02", "--set", "dt=1e-5", "--grid", "16")
    assert rc == 0 and "sigma_T (22)" in out and "nu k^2" in out


def test_ladder_json_orders(capsys, tmp_path):
    out_file = tmp_path / "ladder.json"
    rc, out, _ = run(capsys, "solve", "shear_wave", "--ladder", "16,32,64", "--out", str(out_file), "--json")
    d = json.loads(out)
    assert rc == 0 and json.loads(out_file.read_text()) == d
    assert {r["integrator"] for r in d["rows"]} == {"euler", "ssprk3", "imex"}
    for integ, orders in d["orders"].items():
        assert all(abs(o - 2.0) < 0.15 for o in orders), (integ, orders)


def test_the_defaults_an_answer_depends_on_are_printed(capsys):
    """The inclined answer depends on the base's slip coefficient k: its default (500 1/m) is in the
    help and in the output with its unit, with every other default; a given value is not listed."""
    rc, out, _ = run(capsys, "solve", "inclined", "--set", "theta_deg=14")
    defaults = next(line for line in out.splitlines() if "defaults (not given with --set)" in line)
    assert rc == 0 and "k = 500 1/m" in defaults and "h = 0.02 m" in defaults and "theta_deg" not in defaults
    rc, out, _ = run(capsys, "solve", "inclined", "--set", "k=200", "--json")
    assert rc == 0 and not any("k = " in note for note in json.loads(out)["notes"])
    from dem_cases.commands.solve import DESCRIPTION
    assert "default 500" in DESCRIPTION
