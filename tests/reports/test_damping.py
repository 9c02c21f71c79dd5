"""The damping sweep's slope: log nu_DEM on log nu_kernel, from synthetic records."""
import math

import numpy as np
import pytest

from reports.damping import damping_sweeps, slope_fit
from reports.record import CaseRecord


def _cases(dem_of_kernel, rel_error=0.02):
    kernels = [1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2]
    cases = []
    for i, k in enumerate(kernels):
        nu = dem_of_kernel(k)
        entry = {"quantity": "nu", "unit": "m^2/s", "dem": {"value": nu, "error": rel_error * nu, "meaningful": True,
                                                           "reason": ""},
                 "kernel_g1": k, "kernel_measured": 2 * k, "cg_width_d": None, "n_particles": 343, "how": "test"}
        cases.append({"spec": {"scene": "shear_wave", "material": f"m{i}", "size": "small", "seed": 1},
                      "record": CaseRecord(verdict=[entry])})
    return cases


def test_dashpot_controlled_gives_slope_one():
    (sweep,) = damping_sweeps(_cases(lambda k: 7.0 * k))
    fit = sweep["kernel_g1"]["fit"]
    assert fit["slope"] == pytest.approx(1.0, abs=1e-12) and fit["intercept"] == pytest.approx(math.log(7.0), rel=1e-12)
    assert "dashpot-controlled" in fit["reading"]
    assert sweep["kernel_measured"]["fit"]["slope"] == pytest.approx(1.0, abs=1e-12)


def test_something_else_gives_slope_zero_and_the_error_follows_the_scatter():
    rng = np.random.default_rng(3)
    noise = iter(rng.normal(0.0, 0.02, 5))
    (sweep,) = damping_sweeps(_cases(lambda k: 0.01 * math.exp(next(noise))))
    fit = sweep["kernel_g1"]["fit"]
    assert abs(fit["slope"]) < 2 * fit["slope_error"]
    assert "something other than the dashpots" in fit["reading"]
    # the slope's error of 5 points spread over a factor 16 with 2 % errors: 0.02 / sqrt(sum (x - mean)^2)
    x = np.log([1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2])
    assert fit["slope_error"] >= 0.02 / math.sqrt(np.sum((x - x.mean()) ** 2)) * (1 - 1e-9)


def test_too_few_materials_is_no_sweep():
    assert damping_sweeps(_cases(lambda k: k)[:2]) == []
    assert slope_fit([(1e-3, 1e-2, 1e-4, "a"), (1e-3, 1.1e-2, 1e-4, "b")])["meaningful"] is False


def test_one_material_at_several_densities_is_no_sweep():
    """The verification campaign: one material, its kernel values differing by the density each
    DEM ran at. No damping section (it once built a page that crashed on the fit of no sweep)."""
    cases = _cases(lambda k: 7.0 * k)
    for c in cases:
        c["spec"]["material"] = "paper"
    assert damping_sweeps(cases) == []
    fit = slope_fit([(1e-3, 1e-2, 1e-4, "a"), (1e-3, 1.1e-2, 1e-4, "b")])
    assert fit["chi2_per_dof"] is None and fit["reading"] == "no sweep"  # what the page's table reads


def test_a_sweep_no_straight_line_fits_is_said_and_its_error_not_rescaled():
    """Two laws in one sweep (flat, then steep), 1 % errors: chi^2 rejects the line."""
    values = iter([0.010, 0.0101, 0.0102, 0.020, 0.040])
    (sweep,) = damping_sweeps(_cases(lambda k: next(values), rel_error=0.01))
    fit = sweep["kernel_g1"]["fit"]
    assert fit["rejected"] and fit["p_value"] < 0.01 and fit["reading"].startswith("no straight line: chi^2/dof = ")
    # the slope's error is the propagated one, by hand: 0.01 / sqrt(sum (x - mean)^2) for equal weights
    x = np.log([1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2])
    assert fit["slope_error"] == pytest.approx(0.01 / math.sqrt(np.sum((x - x.mean()) ** 2)), rel=1e-9)
