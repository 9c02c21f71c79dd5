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


# ---- the shear wave's nu as a linear function of the dashpots (reports.damping.dashpot_coefficients)

SWEEP = [(1250.0, 1000.0), (5000.0, 1000.0), (20000.0, 1000.0), (5000.0, 250.0), (5000.0, 4000.0)]
K1 = 500.0  # mode 1's wavenumber (1/m)


def _gap_case(seed, gn, gt, nu_dem, se_dem, nu_lin, se_lin, pol="transverse"):
    steps = [{"name": n, "gamma_1_s": 1.0, "error_1_s": 0.0} for n in
             ("kernel, g = 1", "kernel, measured contacts", "dashpots on the affine motion",
              "dashpots on the actual motion", "linear response, the mode alone")]
    steps += [{"name": "linear response, all modes", "gamma_1_s": nu_lin * K1**2 / 2, "error_1_s": se_lin * K1**2 / 2},
              {"name": "DEM", "gamma_1_s": nu_dem * K1**2 / 2, "error_1_s": se_dem * K1**2 / 2}]
    gap = {"meaningful": True, "modes": [{"mode": 1, "k_1_m": K1, "steps": steps}],
           "dashpots": {"gamman": gn, "gammat": gt, "unit": "1/s"}}
    return {"spec": {"scene": "shear_wave", "material": f"gn{gn}-gt{gt}", "size": "demo", "seed": seed},
            "record": CaseRecord(section={"gap": gap}, dem={"polarization": pol})}


def _sweep_cases(rng, nu0=0.01, a_n=2e-7, a_t=1.5e-6, packing_sd=0.0015, rel_error=0.02, seeds=(1, 2, 3)):
    """Every seed rings all its materials down on one packing: the packing shifts all of that seed's
    nu alike (and scales the slopes by a few %), each fit adds its own independent error."""
    cases = []
    for s in seeds:
        offset, scale = rng.normal(0.0, packing_sd), 1 + rng.normal(0.0, 0.05)
        for gn, gt in SWEEP:
            true = nu0 + offset + scale * (a_n * gn + a_t * gt)
            se = rel_error * true
            cases.append(_gap_case(s, gn, gt, true + rng.normal(0.0, se), se, true + rng.normal(0.0, se), se))
    return cases


def test_dashpot_coefficients_recover_an_exact_linear_law():
    from reports.damping import dashpot_coefficients
    cases = []
    for s in (1, 2):
        for gn, gt in SWEEP:
            nu = 0.01 + 2e-7 * gn + 1.5e-6 * gt
            cases.append(_gap_case(s, gn, gt, nu, 0.02 * nu, 1.01 * nu, 0.02 * nu))
    (entry,) = dashpot_coefficients(cases)
    p = entry["dem"]["combined"]["parameters"]
    assert p["nu0_m2_s"]["mean"] == pytest.approx(0.01, rel=1e-9)
    assert p["a_n_m2"]["mean"] == pytest.approx(2e-7, rel=1e-9) and p["a_n_m2"]["unit"] == "m^2"
    assert p["a_t_m2"]["mean"] == pytest.approx(1.5e-6, rel=1e-9)
    assert all(s["chi2_per_dof"] == pytest.approx(0.0, abs=1e-12) for s in entry["dem"]["per_seed"])
    lin = entry["linear"]["combined"]["parameters"]
    assert lin["a_t_m2"]["mean"] == pytest.approx(1.01 * 1.5e-6, rel=1e-9)


def test_dashpot_coefficients_errors_match_the_scatter_over_realisations():
    """400 synthetic three-seed sweeps with the real data's noise structure (a packing offset and slope
    scale per seed, independent fit errors per point): the combined error of each coefficient against
    the scatter of its estimates. The combination takes the larger of the propagated error and the
    seeds' scatter x Student's t, so it may err high, never low: median error / scatter within
    0.8-1.6, and the 1-sigma coverage at least 0.6."""
    from reports.damping import dashpot_coefficients
    rng = np.random.default_rng(11)
    est, err = {n: [] for n in ("nu0_m2_s", "a_n_m2", "a_t_m2")}, {n: [] for n in ("nu0_m2_s", "a_n_m2", "a_t_m2")}
    truth = {"nu0_m2_s": 0.01, "a_n_m2": 2e-7, "a_t_m2": 1.5e-6}
    for _ in range(400):
        (entry,) = dashpot_coefficients(_sweep_cases(rng))
        p = entry["dem"]["combined"]["parameters"]
        for n in est:
            est[n].append(p[n]["mean"])
            err[n].append(p[n]["stderr"])
    for n in est:
        e, s = np.array(est[n]), np.array(err[n])
        ratio = np.median(s) / np.std(e, ddof=1)
        coverage = np.mean(np.abs(e - truth[n]) <= s)
        assert 0.8 < ratio < 1.6, (n, ratio)
        assert coverage >= 0.6, (n, coverage)
