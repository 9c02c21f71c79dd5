"""Every benchmark runs: `python -m benchmarks.run --tiny --out DIR NAME` for each module of
benchmarks/ (seconds each), as `make bench` runs them but at the smallest sizes.

Asserted: exit 0; DIR/results.json is strict JSON (no NaN or Infinity); the module gives at least
one row, every row has the shared keys and a finite value and no error; the figures a module
draws land in DIR; nothing in benchmarks/ is written (results.json and the figures keep their
modification times, no file appears). The numbers themselves are not judged: tiny runs are one
call with compilation included.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks"
sys.path.insert(0, str(ROOT))
from benchmarks.run import KEYS, modules  # noqa: E402

FIGURES = {"scaling": ["scaling.png"], "work_precision_continuum": ["work_precision_continuum.png"]}


def _strict(text):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def _snapshot():
    """benchmarks/'s files, with the modification times of what a run writes (sources may be edited
    meanwhile)."""
    return {p.name: None if p.suffix == ".py" else p.stat().st_mtime_ns for p in BENCH.iterdir() if p.is_file()}


def _tiny(out, *names):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "benchmarks.run", "--tiny", "--out", str(out), *names], cwd=ROOT,
                          capture_output=True, text=True, env=env, timeout=600)


@pytest.mark.parametrize("name", modules())
def test_tiny_mode_gives_every_row_a_value(tmp_path, name):
    before = _snapshot()
    proc = _tiny(tmp_path, name)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    rows = _strict((tmp_path / "results.json").read_text())
    assert isinstance(rows, list) and rows
    for row in rows:
        assert "error" not in row, row.get("error")
        assert row["module"] == name and row["tiny"] is True
        assert all(k in row for k in KEYS), [k for k in KEYS if k not in row]
        assert isinstance(row["value"], (int, float)) and math.isfinite(row["value"]), (row["name"], row["value"])
    for fig in FIGURES.get(name, []):
        assert (tmp_path / fig).stat().st_size > 1000, fig
    assert _snapshot() == before, "a tiny run wrote into benchmarks/"


def test_tiny_needs_an_output_directory(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", "--tiny", "fd_stiff"], cwd=ROOT, capture_output=True,
                          text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["error: --tiny needs --out DIR (a tiny run never writes "
                                                "benchmarks/results.json)"]
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", "--tiny", "--out", str(tmp_path / "absent")],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith("error: --out ") and "not a directory" in proc.stderr


def test_cheapest_agreeing_step_respects_the_guard():
    """A step beyond the time-step guard (t_c/10) is never the pick, even when it agrees through a
    large scatter; the pick is the coarsest allowed step agreeing with the finest within 2 sigma."""
    from benchmarks.work_precision_dem import cheapest_agreeing
    pts = [{"fraction": 10, "nu_m2_s": 0.0135, "nu_error_m2_s": 0.0035},
           {"fraction": 20, "nu_m2_s": 0.0158, "nu_error_m2_s": 0.0003},
           {"fraction": 50, "nu_m2_s": 0.0150, "nu_error_m2_s": 0.0005},
           {"fraction": 100, "nu_m2_s": 0.0154, "nu_error_m2_s": 0.0004}]
    assert cheapest_agreeing(pts)["fraction"] == 20
    pts[1]["nu_m2_s"] = 0.0170  # 3 sigma off: the next allowed step
    assert cheapest_agreeing(pts)["fraction"] == 50


def _rung(fraction, nu, err, collision_ratio):
    return {"fraction": fraction, "timestep_s": 1.26e-4 / fraction, "nu_m2_s": nu, "nu_error_m2_s": err,
            "guard": {"collision_ratio": collision_ratio, "stability_ratio": 0.2}}


def test_pick_default_takes_the_largest_agreeing_step_inside_the_guard_margin():
    """t_c/20 sits on the guard's accuracy limit (ratio 1): passed over whatever its nu; t_c/25 (ratio
    0.8, the margin) agrees with t_c/100 within 2 combined errors (0.0005 off, sigma 0.00036 -> 1.4):
    the pick; 3 combined errors off, it is passed over for the next step, with the reason."""
    from benchmarks.work_precision_dem import pick_default
    rungs = [_rung(20, 0.0154, 0.0003, 1.0), _rung(25, 0.0159, 0.0003, 0.8), _rung(50, 0.0150, 0.0004, 0.4),
             _rung(100, 0.0154, 0.0002, 0.2)]
    pick = pick_default(rungs)
    assert pick["fraction"] == 25 and pick["deviation"] == pytest.approx(0.0005 / 0.0154)
    assert pick["deviation_sigma"] == pytest.approx(0.0005 / math.hypot(0.0003, 0.0002))
    assert pick["passed_over"] == [{"fraction": 20, "reason": "beyond the guard's margin"}]
    rungs[1]["nu_m2_s"] = 0.0154 + 3 * math.hypot(0.0003, 0.0002)
    pick = pick_default(rungs)
    assert pick["fraction"] == 50
    assert pick["passed_over"][1]["reason"] == "nu differs from the finest by 3 combined errors"


def test_pick_default_skips_a_rung_without_nu():
    from benchmarks.work_precision_dem import pick_default
    rungs = [_rung(25, None, None, 0.8), _rung(50, 0.0150, 0.0004, 0.4), _rung(100, 0.0152, 0.0002, 0.2)]
    assert pick_default(rungs)["fraction"] == 50
