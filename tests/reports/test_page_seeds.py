"""The page combines the fits of cases that differ only in their seed (from stored records alone)."""
import json
import math

import pytest

from dem_cases.atomic import write_text_atomic
from reports.page import build_report


def _case(root, name, seed, nu, err, meaningful=True):
    d = root / "cases" / name
    d.mkdir(parents=True)
    spec = {"scene": "inclined", "material": "paper", "size": "small", "seed": seed, "params": {}, "np": 1}
    (d / "status.json").write_text(json.dumps({"state": "done", "label": f"inclined[paper,small,seed={seed}]"}))
    fit = {"value": nu if meaningful else None, "error": err if meaningful else None, "unit": "m^2/s",
           "meaningful": meaningful, "reason": "" if meaningful else "flow stopped"}
    (d / "record.json").write_text(json.dumps({"fits": {"nu (37)": fit}, "wall_time_s": {"total": 1.0}}))
    return {"spec": spec, "key": name, "dir": f"cases/{name}"}


def test_seed_combination_on_the_page(tmp_path):
    cases = [_case(tmp_path, "a", 1, 0.010, 0.001), _case(tmp_path, "b", 2, 0.014, 0.001),
             _case(tmp_path, "c", 3, 0.0, 0.0, meaningful=False)]
    (tmp_path / "campaign.json").write_text(json.dumps({"name": "seeds", "cases": cases}))
    paths = build_report(tmp_path, write_text_atomic)
    summary = json.loads(paths["summary"].read_text())
    (group,) = summary["over_seeds"]
    (row,) = group["rows"]
    assert group["seeds"] == [1, 2, 3] and row["n_meaningful"] == 2 and row["n_seeds"] == 3
    assert row["mean"] == pytest.approx(0.012, rel=1e-12)
    assert row["se_seeds"] == pytest.approx(0.004 / math.sqrt(2) / math.sqrt(2), rel=1e-12)  # std(ddof=1)/sqrt(n)
    assert row["se_propagated"] == pytest.approx(math.sqrt(2) * 0.001 / 2, rel=1e-12)
    t1 = math.tan(math.pi * (0.5 * (1 + math.erf(1 / math.sqrt(2))) - 0.5))  # Student's t at 1 dof (Cauchy)
    assert row["stderr"] == pytest.approx(max(t1 * row["se_seeds"], row["se_propagated"]), rel=1e-9)
    assert "flow stopped" in row["reason"]
    html = paths["html"].read_text()
    assert "Over seeds" in html and "0.012" in html
