"""The no-free-parameter prediction's table: nu_lin and nu_DEM from each case's gap decomposition,
their ratio with its error, and the 10 % verdict, checked against numbers worked out by hand."""
import math

import pytest

from reports.linear_vs_dem import TOLERANCE, linear_vs_dem
from reports.record import CaseRecord

K1 = 494.0  # 1/m


def _case(seed, gamman, lin, dem, pol="transverse"):
    """A case whose gap section has mode 1 with (Gamma, error) pairs in 1/s for the linear response and the DEM."""
    steps = [{"name": "kernel, g = 1", "gamma_1_s": 50.0, "error_1_s": 0.0},
             {"name": "linear response, all modes", "gamma_1_s": lin[0], "error_1_s": lin[1]},
             {"name": "DEM", "gamma_1_s": dem[0], "error_1_s": dem[1]}]
    gap = {"meaningful": True, "polarization": pol, "dashpots": {"gamman": gamman, "gammat": 1000.0, "unit": "1/s"},
           "modes": [{"mode": 1, "k_1_m": K1, "steps": steps}]}
    return {"spec": {"scene": "shear_wave", "seed": seed}, "status": {"label": f"sw[{gamman},seed={seed}]"},
            "record": CaseRecord(section={"gap": gap}, dem={"polarization": pol})}


def test_rates_become_viscosities_and_their_ratio_by_hand():
    out = linear_vs_dem([_case(1, 5000.0, (349.08, 4.02), (348.74, 3.10))])
    (row,) = out["rows"]
    assert row["nu_linear_m2_s"] == pytest.approx(2 * 349.08 / 494.0**2, rel=1e-12)  # 0.0028609 m^2/s
    assert row["nu_dem_m2_s"] == pytest.approx(0.00285812, rel=1e-5)
    assert row["nu_dem_error_m2_s"] == pytest.approx(2 * 3.10 / 494.0**2, rel=1e-12)
    assert row["ratio"] == pytest.approx(349.08 / 348.74, rel=1e-12)
    assert row["ratio_error_bound"] == pytest.approx((349.08 / 348.74) * math.sqrt((4.02 / 349.08)**2 + (3.10 / 348.74)**2),
                                               rel=1e-12)
    assert row["within"] and out["n_within"] == 1 and out["n_rows"] == 1


def test_the_tolerance_decides_by_the_value_not_by_its_error():
    # 12 % off with a 20 % error is still outside; 9 % off with a 0.1 % error is inside
    cases = [_case(1, 1250.0, (112.0, 22.0), (100.0, 1.0)), _case(2, 1250.0, (109.0, 0.1), (100.0, 0.1))]
    out = linear_vs_dem(cases)
    within = {r["seed"]: r["within"] for r in out["rows"]}
    assert TOLERANCE == 0.10 and within == {1: False, 2: True}
    assert out["n_within"] == 1
    assert out["worst"]["label"] == "sw[1250.0,seed=1]" and out["worst"]["ratio"] == pytest.approx(1.12)


def test_a_mode_without_a_linear_rate_is_a_row_with_its_reason_not_a_pass():
    out = linear_vs_dem([_case(1, 5000.0, (None, None), (348.7, 3.1)), _case(2, 5000.0, (-3.0, 1.0), (348.7, 3.1))])
    assert [r["reason"] for r in out["rows"]] == ["no linear-response rate"] * 2
    assert out["n_within"] == 0 and out["n_without_rate"] == 2 and out["worst"] is None


def test_rows_are_ordered_by_polarization_dashpots_mode_and_seed():
    cases = [_case(2, 5000.0, (1.0, 0.1), (1.0, 0.1), "longitudinal"), _case(1, 20000.0, (1.0, 0.1), (1.0, 0.1)),
             _case(2, 1250.0, (1.0, 0.1), (1.0, 0.1)), _case(1, 1250.0, (1.0, 0.1), (1.0, 0.1))]
    order = [(r["polarization"], r["dashpots"]["gamman"], r["seed"]) for r in linear_vs_dem(cases)["rows"]]
    assert order == [("longitudinal", 5000.0, 2), ("transverse", 1250.0, 1), ("transverse", 1250.0, 2),
                     ("transverse", 20000.0, 1)]


def test_no_decomposition_no_table():
    bare = {"spec": {"scene": "shear_wave", "seed": 1}, "record": CaseRecord(section={})}
    assert linear_vs_dem([bare, {"spec": {"scene": "tube"}, "record": None}]) is None
