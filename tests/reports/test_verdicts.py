"""The verdict table from stored records alone: seeds combined, lambda from the two polarizations,
trends with size and CG width, and words where the data cannot say."""
import math

import pytest

from reports.record import CaseRecord
from reports.verdicts import verdict_table


def _case(scene, quantity, value, error, seed, size="demo", n=4000, width=None, k_g1=1e-3, k_m=2e-3, ok=True,
          polarization=None):
    spec = {"scene": scene, "material": "paper", "size": size, "seed": seed, "params": {}}
    if polarization:
        spec["params"] = {"polarization": polarization}
    entry = {"quantity": quantity, "unit": "m^2/s", "dem": {"value": value if ok else None,
                                                            "error": error if ok else None, "meaningful": ok,
                                                            "reason": "" if ok else "plug flow: no curvature"},
             "kernel_g1": k_g1, "kernel_measured": k_m, "cg_width_d": width, "n_particles": n, "how": "test"}
    return {"spec": spec, "record": CaseRecord(verdict=[entry])}


def test_seeds_combine_and_lambda_is_the_difference():
    cases = [_case("shear_wave", "nu", v, 1e-4, s) for s, v in ((1, 0.010), (2, 0.012))]
    cases += [_case("shear_wave", "nu_plus_lambda", v, 2e-4, s, k_g1=1.8e-3, k_m=3.5e-3)
              for s, v in ((1, 0.015), (2, 0.016))]
    rows = {r["quantity"]: r for r in verdict_table(cases)}
    assert list(rows) == ["nu", "lambda", "nu_plus_lambda"]
    nu = rows["nu"]["headline"]
    assert nu["dem"]["value"] == pytest.approx(0.011, rel=1e-12)
    # two seeds 0.002 apart: scatter std/sqrt(2) = 0.001, times Student's t for one standard error at
    # 1 dof (a Cauchy quantile: tan(pi (Phi(1) - 1/2)) = 1.8373), beats the propagated 1e-4/sqrt(2)
    t1 = math.tan(math.pi * (0.5 * (1 + math.erf(1 / math.sqrt(2))) - 0.5))
    assert t1 == pytest.approx(1.8373, abs=1e-4)
    assert nu["dem"]["error"] == pytest.approx(0.001 * t1, rel=1e-9) and nu["dem"]["n_seeds"] == 2
    assert nu["ratio_g1"]["value"] == pytest.approx(11.0, rel=1e-12)
    assert nu["ratio_g1"]["error"] == pytest.approx(1.0 * t1, rel=1e-9)
    assert nu["ratio_measured"]["value"] == pytest.approx(5.5, rel=1e-12)
    lam = rows["lambda"]["headline"]
    # paired per seed: 0.015 - 0.010 = 0.005 and 0.016 - 0.012 = 0.004; their scatter std/sqrt(2) =
    # 0.0005 times t1 beats the propagated sqrt(2 (1e-4^2 + 2e-4^2))/2
    assert lam["dem"]["value"] == pytest.approx(0.0045, rel=1e-12)
    assert lam["dem"]["error"] == pytest.approx(0.0005 * t1, rel=1e-9) and lam["dem"]["n_seeds"] == 2
    assert lam["how"].startswith("per seed")
    assert lam["kernel_g1"] == pytest.approx(0.8e-3, rel=1e-12)
    assert rows["nu"]["trend_size"]["text"] == "one size: no trend"
    assert rows["nu"]["trend_width"]["text"] == "no CG enters this value: no width trend"


def test_lambda_is_paired_per_seed_and_not_resolved_within_two_errors():
    """Each seed's packing shifts both polarizations alike: paired, the shift cancels; unpaired it
    would be the error. Seeds' nu 0.010, 0.020, 0.030 with nu + lambda 0.0102, 0.0198, 0.0303."""
    nus, sums = (0.010, 0.020, 0.030), (0.0102, 0.0198, 0.0303)
    cases = [_case("shear_wave", "nu", v, 1e-4, s) for s, v in enumerate(nus, 1)]
    cases += [_case("shear_wave", "nu_plus_lambda", v, 1e-4, s) for s, v in enumerate(sums, 1)]
    lam = {r["quantity"]: r for r in verdict_table(cases)}["lambda"]["headline"]
    diffs = [b - a for a, b in zip(nus, sums)]  # 2e-4, -2e-4, 3e-4
    mean = sum(diffs) / 3
    t2 = 1.32128  # Student's t, 2 dof, one standard error (tables)
    se = t2 * math.sqrt(sum((d - mean) ** 2 for d in diffs) / 2) / math.sqrt(3)
    propagated = math.sqrt(3 * 2e-8) / 3
    assert lam["dem"]["value"] == pytest.approx(mean, rel=1e-12)
    assert lam["dem"]["error"] == pytest.approx(max(se, propagated), rel=1e-5)
    # |lambda| = 1e-4 within 2 errors of zero: not resolved, its bound given, no ratio to the kernel
    assert lam["dem"]["resolved"] is False
    assert lam["dem"]["bound"] == pytest.approx(abs(mean) + 2 * lam["dem"]["error"], rel=1e-12)
    assert lam["dem"]["reason"].startswith("not resolved: |lambda| < 2 errors of zero")
    assert lam["ratio_g1"]["value"] is None


def test_trends_with_size_and_width_and_words():
    cases = []
    for seed in (1, 2, 3):
        cases.append(_case("inclined", "nu", 0.010, 5e-4, seed, size="demo", n=4000, width=1.0))
        cases.append(_case("inclined", "nu", 0.011, 5e-4, seed, size="demo", n=4000, width=2.0))
        cases.append(_case("inclined", "nu", 0.008, 5e-4, seed, size="small", n=2000, width=1.0))
    row = verdict_table(cases)[0]
    assert row["size"] == "demo" and row["cg_width_d"] == 1.0
    # ratio 10 at demo, 8 at small: x2 particles changes it by +25 %
    assert row["trend_size"]["value"] == pytest.approx(0.25, rel=1e-12)
    assert row["trend_size"]["text"].startswith("x2 particles: +25")
    assert row["trend_width"]["value"] == pytest.approx(0.10, rel=1e-12)
    assert row["trend_width"]["text"].startswith("width 1 d -> 2 d: +10")
    one = verdict_table([_case("tube", "nu", 0.01, 1e-3, 1, width=1.0)])[0]
    assert one["headline"]["dem"]["reason"] == "one seed: no scatter (the error is the fit's own)"
    plug = verdict_table([_case("tube", "nu", 0.0, 0.0, 1, width=1.0, ok=False)])[0]
    assert plug["headline"]["dem"]["value"] is None
    assert "plug flow" in plug["headline"]["dem"]["reason"]


def test_the_shear_wave_row_carries_the_exponent_over_seeds_and_calls_it_an_attenuation():
    """Each seed's entry carries p of Gamma = a k^p; the cell combines them (inverse-variance mean,
    error the larger of the propagated one and the seeds' scatter x Student's t) and reads
    "attenuation" where p is more than 2 errors from 2, "viscosity" where it is not."""
    cases = []
    for seed, p in ((1, 1.70), (2, 1.74), (3, 1.72)):
        case = _case("shear_wave", "nu", 0.015, 1e-4, seed)
        case["record"].verdict[0]["exponent"] = {"p": p, "p_stderr": 0.02, "meaningful": True, "verdict": "x"}
        cases.append(case)
    (row,) = verdict_table(cases)
    ex = row["headline"]["exponent"]
    assert ex["p"] == pytest.approx(1.72, rel=1e-12) and ex["n_runs"] == 3
    # the seeds' scatter (s = 0.02) / sqrt(3) x Student's t at 2 dof (1.32128) beats the propagated 0.02 / sqrt(3)
    assert ex["p_stderr"] == pytest.approx(0.02 / math.sqrt(3) * 1.32128, rel=1e-4)
    assert ex["reading"] == "attenuation" and "standard errors from 2" in ex["verdict"]
    for case, p in zip(cases, (1.97, 2.01, 2.03)):
        case["record"].verdict[0]["exponent"]["p"] = p
    assert verdict_table(cases)[0]["headline"]["exponent"]["reading"] == "viscosity"


def test_a_row_without_exponents_has_none():
    (row,) = verdict_table([_case("tube", "nu", 0.01, 1e-3, 1)])
    assert "exponent" not in row["headline"]
