"""The linear response of a small random packing against a real LIGGGHTS ring-down (np 1, seconds).

A tiny shear wave (125 grains, mode 1, the paper material: Hooke spring and dashpot, viscous
tangential force, no rotation) at a small amplitude (1 mm/s, no contact opens), and the same with
rotating frictional grains (Hooke with a history spring; Hertz-Mindlin, marked slow), whose loaded
tangential springs and rotations the linear system must carry: integrated from the
stored packing at t = 0 with the DEM's own time step and velocities, the linear system's mode
projection must match LIGGGHTS' thermo projection at every thermo sample to within 1 % of the
mode's largest amplitude, and its fitted decay rate the DEM's to within 1 %. The other variants are
checked for what they are: without damping the mode decays more slowly than the DEM's, and the
affine dashpot rate is the kernel-like one, phi^T C phi / (2 phi^T M phi), computed here by hand
from the stored contacts.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from dem_cases.linear_response_io import linear_ringdown, read_packing
from tests.dem_cases.conftest import needs_liggghts, run_small

pytestmark = [pytest.mark.liggghts, needs_liggghts]

TINY = dict(n_particles=125, modes="1", compress_time=0.01, relax_time=0.05, duration=0.005, n_frames=2,
            amplitude=0.001)


ROTATING = {
    "hooke-history": 'normal = "hooke/stiffness"\nkn = 2000.0\nkt = 571.4\ngamman = 5000.0\ngammat = 1000.0\n',
    "hertz-mindlin": 'normal = "hertz"\nyoungs_modulus = 5.0e6\npoisson_ratio = 0.45\nrestitution = 0.5\n',
}


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    # t_c/50 of the paper material (its default is t_c/25): at t_c/25 this 125-grain packing ends its
    # preparation with 1.06 % of the mode's energy, just above the rest check's 1 %, and the run is failed
    summary, params, material, out = run_small(tmp_path_factory, "shear_wave", {**TINY, "timestep": 2.52e-6},
                                               name="lin_tiny")
    return summary["store"]


def _rotating_store(tmp_path_factory, name):
    path = tmp_path_factory.mktemp("mat") / f"{name}.toml"
    path.write_text('[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\npolydispersity = 0.3\n'
                    '[contact]\ntangential = "history"\nrotation = true\nfriction = 0.5\n' + ROTATING[name])
    summary, *_ = run_small(tmp_path_factory, "shear_wave", {**TINY, "material": str(path)}, name=f"lin_{name}")
    return summary["store"]


@pytest.mark.parametrize("name", [pytest.param("hooke-history"),
                                  pytest.param("hertz-mindlin", marks=pytest.mark.slow)])
def test_rotating_frictional_packing_matches_liggghts(tmp_path_factory, name):
    """Loaded tangential springs (the packing holds itself with them: without their force the
    residual force is of the order of the contact forces) and rotations: the same 1 % (measured:
    3e-6 and 1.3e-5 of the largest amplitude)."""
    res = linear_ringdown(_rotating_store(tmp_path_factory, name))
    assert res["rotation"] and res["n_dof"] == 6 * res["n_particles"]
    assert res["contacts_opened"]["full"]["max"] == 0
    for m, a in res["agreement"].items():
        assert a["max_abs_over_max_dem"] < 0.01, (m, a)
    row = res["modes"][0]
    assert row["full"]["gamma_1_s"] == pytest.approx(row["dem"]["gamma_1_s"], rel=0.01)


@pytest.fixture(scope="module")
def tiny_result(tiny_store):
    return linear_ringdown(tiny_store)


def test_linear_trajectory_matches_liggghts_frame_by_frame(tiny_result):
    res = tiny_result
    assert res["n_sliding"] == 0 and res["contacts_opened"]["full"]["max"] == 0
    for m, a in res["agreement"].items():
        assert a["max_abs_over_max_dem"] < 0.01, (m, a)
    row = res["modes"][0]
    assert row["dem"]["meaningful"] and row["full"]["meaningful"]
    assert row["full"]["gamma_1_s"] == pytest.approx(row["dem"]["gamma_1_s"], rel=0.01)
    assert row["full"]["omega_rad_s"] == pytest.approx(row["dem"]["omega_rad_s"], rel=0.01)
    assert res["stability"]["full"]["energy_check_passed"]
    # the pure transfer decays more slowly than the DEM's ring-down (fitted rate, with or without a nu)
    assert row["no_damping"]["gamma_fitted_1_s"] < 0.8 * row["dem"]["gamma_1_s"]


def test_affine_dashpot_rate_by_hand(tiny_store):
    """Gamma_aff = sum_c [gn (n.dphi)^2 + gt |P dphi|^2] / (2 sum_i m_i phi_i^2), dphi = phi_i - phi_j,
    phi_i = sin(k (z_i - z_lo)) x, with gn = gamman m*, gt = gammat m* of the paper material."""
    pk = read_packing(tiny_store)
    x, m = pk["position"], pk["mass"]
    L = pk["box_hi"] - pk["box_lo"]
    k = pk["wavenumbers"][0]
    phi = np.zeros_like(x)
    phi[:, 0] = np.sin(k * (x[:, 2] - pk["box_lo"][2]))
    i, j = pk["i"], pk["j"]
    d = x[i] - x[j]
    d -= np.rint(d / L) * L
    n = d / np.linalg.norm(d, axis=1)[:, None]
    dphi = phi[i] - phi[j]
    dn = np.einsum("ij,ij->i", dphi, n)
    dt2 = np.einsum("ij,ij->i", dphi, dphi) - dn**2
    mstar = m[i] * m[j] / (m[i] + m[j])
    c = pk["material"].contact
    expected = np.sum(c.gamman * mstar * dn**2 + c.gammat * mstar * dt2) / (2 * np.sum(m * phi[:, 0] ** 2))
    res = linear_ringdown(tiny_store, variants=("affine",))
    assert res["modes"][0]["affine"]["gamma_1_s"] == pytest.approx(expected, rel=1e-12)
    assert res["modes"][0]["affine"]["nu_m2_s"] == pytest.approx(2 * expected / k**2, rel=1e-12)
    assert math.isfinite(expected) and expected > 0


def test_command_prints_every_variant(tiny_store, tiny_result, capsys):
    import json

    from dem_cases.linear_response_io import _public, main, render
    text = render(tiny_result)
    assert "linear, full" in text and "linear, C = 0" in text and "affine C only" in text
    assert "frame by frame" in text and "stability: dt = 2.52e-06 s" in text  # the fixture's step
    doc = json.loads(json.dumps(_public(tiny_result), default=float))
    assert doc["modes"][0]["full"]["meaningful"]
    assert main([str(tiny_store), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"][0]["n_particles"] == 125
