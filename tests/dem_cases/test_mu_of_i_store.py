"""dem_cases.mu_of_i on a stored run: the profile read in one pass, the pairs' dissipation density
integrating to the summed power the budget measures, and the comparison and balance running on it."""
from pathlib import Path

import numpy as np
import pytest

from coarse.stress_budget import StressBudgetAnalysis
from dem_cases.campaign import CaseSpec
from dem_cases.mu_of_i import Case, steady_profile
from reports.mu_of_i import MODELS, compare_models, local_rheology, power_balance

STORE = Path(__file__).resolve().parents[2] / "dem_cases" / "data" / "cg_reference" / "inclined_small.run.h5"


def test_profile_of_a_stored_run(monkeypatch):
    params = dict(timestep=5.45e-06, duration=0.05, n_frames=5, theta_deg=24.0, depth=0.008, length=0.016,
                  width=0.012, settle_time=0.04)  # the store's parameters (its old base_roughness is gone)
    spec = CaseSpec(scene="inclined", material="glass", size="small", seed=1, params=params)
    case = Case("inclined glass 24", "inclined", "glass", STORE, {"kernel": {"nu_cubature": 6.7e-3}}, spec)
    budgets = []
    original = StressBudgetAnalysis.conclude
    monkeypatch.setattr(StressBudgetAnalysis, "conclude", lambda self: budgets.append(original(self)) or budgets[-1])
    prof = steady_profile(case)
    assert prof.steady is False  # the stored small run was still accelerating
    assert prof.theta_deg == 24.0 and prof.surface_m > 0 and prof.cross_section_m2 == pytest.approx(0.016 * 0.012)
    b = budgets[0]
    summed = np.mean(b.powers["power_normal_W"] + b.powers["power_tangential_W"] + b.powers["power_sliding_W"])
    assert np.nansum(prof.dissipation_w_m3 * prof.cell_volumes_m3()) == pytest.approx(summed, rel=1e-9)
    assert not local_rheology(prof).meaningful  # not steady: no mu(I) from it
    rows = compare_models(prof, None)
    assert [r["model"] for r in rows] == list(MODELS[:2])
    assert power_balance(prof)["gravity_power_W"] > 0
