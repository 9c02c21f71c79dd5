"""The model comparison and the power balance on synthetic steady profiles whose answers are known:
(27)'s steady inclined profile against its parabola, the best constant nu recovered from a (31)
profile, mu(I) reproducing a Bagnold profile made from the same law, a mu(I) without a steady state
reported as failing, and a power balance that closes by construction."""
import math

import numpy as np
import pytest

from continuum.rheology import MuILaw
from reports.errors import ReportInputError
from reports.mu_of_i import MODELS, SteadyProfile, compare_models, power_balance, solve_27_inclined

D, RHO_S, G = 0.002, 2500.0, 9.81
C, H = 0.002, 0.0005
LAW = MuILaw(0.2, 0.5, 0.3, D, RHO_S)


def _inclined(theta=20.0, h=0.02, phi=0.58, ub=0.01, n=48, se=1e-4):
    y = H * (np.arange(n) + 0.5) - 0.002
    tan = math.tan(math.radians(theta))
    I = 0.3 * (tan - 0.2) / (0.5 - tan)
    c = (2 / 3) * I / D * math.sqrt(phi * G * math.cos(math.radians(theta)))
    u = ub + c * (h**1.5 - np.clip(h - y, 0, None) ** 1.5)  # smooth through the base's surface y = 0
    rho = np.full(n, phi * RHO_S)
    p = rho * G * math.cos(math.radians(theta)) * np.clip(h - y, 0, None)
    tau = p * tan
    rate = np.gradient(u, y)
    return SteadyProfile(scene="inclined", label="synthetic", material="m", coordinate_m=y, velocity_m_s=u,
                         velocity_se_m_s=np.full(n, se), shear_stress_pa=tau, shear_stress_se_pa=0.01 * tau + 1e-3,
                         normal_stress_pa=p, normal_stress_se_pa=0.01 * p + 1e-3, density_kg_m3=rho,
                         density_se_kg_m3=np.full(n, 5.0), dissipation_w_m3=tau * rate,
                         dissipation_se_w_m3=0.01 * np.abs(tau * rate) + 1e-6, diameter_m=D, solid_density_kg_m3=RHO_S,
                         gravity_m_s2=G, kernel_cutoff_m=C, bin_width_m=H, nu_kernel_m2_s=1.7e-3, steady=True,
                         theta_deg=theta, surface_m=h, cross_section_m2=2e-4)


def test_27_inclined_solve_is_the_parabola():
    y, u, wall = solve_27_inclined(0.01, G, 20.0, 0.02, 0.005, grid=33)
    s = G * math.sin(math.radians(20.0))
    np.testing.assert_allclose(u, 0.005 + s / 0.01 * (0.02 * y - 0.5 * y * y), rtol=1e-12)
    assert wall >= 0


def test_mu_i_reproduces_its_own_bagnold_profile_and_27_does_not():
    prof = _inclined()
    rows = {r["model"]: r for r in compare_models(prof, LAW, "synthetic", regularisation_1_s=0.0)}
    assert set(rows) == set(MODELS)
    mui = rows[MODELS[2]]
    assert mui["rel_rms_error"] < 5e-3  # the grid's midpoint error and the bins' interpolation only
    assert mui["prediction"].startswith("in-sample")
    assert rows[MODELS[0]]["verdict"].startswith("fails")
    best = rows[MODELS[1]]
    assert rows[MODELS[2]]["rel_rms_error"] < best["rel_rms_error"] < rows[MODELS[0]]["rel_rms_error"]
    assert best["parameters"]["nu_m2_s"] > 0 and best["parameters"]["nu_se_m2_s"] > 0
    assert all(r["wall_time_s"] is not None for r in rows.values())


def _tube(nu=0.05, R=0.01, wb=-0.003, n=40, se=2e-5, p=200.0):
    r = H * (np.arange(n) + 0.5)
    w = G / (4 * nu) * (r * r - R * R) + wb
    w = np.where(r <= R, w, np.nan)
    rho = np.where(r <= R, 0.59 * RHO_S, np.nan)
    tau = 0.59 * RHO_S * G * r / 2
    rate = G * r / (2 * nu)
    return SteadyProfile(scene="tube", label="tube", material="m", coordinate_m=r, velocity_m_s=w,
                         velocity_se_m_s=np.full(n, se), shear_stress_pa=tau, shear_stress_se_pa=0.01 * tau + 1e-3,
                         normal_stress_pa=np.full(n, p), normal_stress_se_pa=np.full(n, 2.0), density_kg_m3=rho,
                         density_se_kg_m3=np.full(n, 5.0), dissipation_w_m3=tau * rate,
                         dissipation_se_w_m3=0.01 * tau * rate + 1e-6, diameter_m=D, solid_density_kg_m3=RHO_S,
                         gravity_m_s2=G, kernel_cutoff_m=C, bin_width_m=H, nu_kernel_m2_s=1.7e-3, steady=True,
                         radius_m=R, length_m=0.03)


def test_best_constant_nu_recovers_the_tube_nu():
    prof = _tube()
    rows = {r["model"]: r for r in compare_models(prof, None)}
    assert MODELS[2] not in rows  # no law given: no mu(I) row
    best = rows[MODELS[1]]
    # the models' wall value is the outermost bin's (r_b = R - h/2), imposed at R: the one-parameter
    # least-squares nu of w - w_b = a (r^2 - R^2) with equal errors, computed here
    inside = prof.coordinate_m <= 0.01
    r, w = prof.coordinate_m[inside], prof.velocity_m_s[inside]
    col = r * r - 0.01**2
    a = col @ (w - w[-1]) / (col @ col)
    assert best["parameters"]["nu_m2_s"] == pytest.approx(G / (4 * a), rel=1e-9)
    assert best["parameters"]["nu_m2_s"] == pytest.approx(0.05, rel=0.1)


def test_a_profile_no_positive_nu_gives_has_no_best_nu_and_its_reason():
    """The tube's centre slower than its wall (nu < 0 in w = g (r^2 - R^2) / (4 nu) + w_b): no constant
    nu, said in words, for the whole section and for the bulk with its own boundary value alike."""
    from reports.mu_of_i import best_constant_nu

    prof = _tube(nu=-0.05)
    for fit in (best_constant_nu(prof), best_constant_nu(prof, prof.coordinate_m <= 0.008, (0.008, -0.003))):
        assert fit.names == ("nu_m2_s",) and not fit.meaningful and "sign no positive nu gives" in fit.reason
    rows = {r["model"]: r for r in compare_models(prof, LAW, "synthetic", models=(MODELS[1], MODELS[2] + ", bulk"),
                                                  wall_layer_d=1.0)}
    assert rows[MODELS[1] + ", bulk r <= R - 1 d"]["verdict"].startswith("no fit: the profile's curvature")


def test_mu_i_without_steady_state_fails_with_the_reason():
    prof = _tube(p=20.0)  # rho g R / (2 p) = 3.6 > mu_2
    rows = {r["model"]: r for r in compare_models(prof, LAW, "synthetic")}
    assert rows[MODELS[2]]["verdict"].startswith("fails: no steady solution") and "mu_2" in rows[MODELS[2]]["verdict"]


def test_power_balance_closes_by_construction():
    for prof in (_inclined(), _tube()):
        pb = power_balance(prof)
        assert pb["bulk"]["meaningful"]
        assert pb["bulk"]["closure"] == pytest.approx(1.0, rel=0.02)  # tau * (measured vs gradient) rate
        assert 0 < pb["bulk"]["closure_se"] < 0.1
    with pytest.raises(ReportInputError, match="theta_deg"):
        SteadyProfile(**{**_inclined().__dict__, "theta_deg": None})
