"""Where a ring-down's energy goes (dem_cases/ringdown_energy.py).

* An exact eigenmode (a simple-cubic lattice, whose sine modes are affine, ``test_linear_response``):
  everything the mode loses is dissipated on its own affine motion, nothing elsewhere, nothing held
  in other motion. The shares' deviation is the Verlet rate bias O(h Gamma), halving with the step.
* A real LIGGGHTS ring-down (tiny shear wave, np 1): the linear run's dashpot work at every frame
  equals the DEM's own energy loss there (kinetic + elastic from the stored frames) to 1 %, the
  linear energy balance closes, and the shares add up.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from continuum.linear_response import assemble, linearised_contacts, mode_projection, mode_shape
from continuum.material import Contact
from dem_cases.ringdown_energy import main, over_seeds, ring_one_mode, ringdown_energy
from tests.continuum.test_linear_response import _lattice
from tests.dem_cases.conftest import needs_liggghts, run_small

LAW = Contact(normal="hooke/stiffness", tangential="history", friction=1e6, rotation=False, kn=2000.0, kt=571.4,
              gamman=5000.0, gammat=1000.0)


@pytest.mark.parametrize("polarisation", ["transverse", "longitudinal"])
def test_an_eigenmode_loses_its_energy_to_its_own_dashpots_only(polarisation):
    n_side, rad, delta = 6, 1e-3, 2e-5
    a = 2 * rad - delta
    x, i, j = _lattice(n_side, a, rad)
    m = np.full(len(x), 2500.0 * 4 / 3 * math.pi * rad**3)
    s = assemble(x, np.full(len(x), rad), m, linearised_contacts(LAW, i, j, np.full(len(x), rad), m,
                                                                  np.full(len(i), delta)),
                 np.full(3, n_side * a), np.array([True] * 3), rotation=False)
    L = n_side * a
    k = 2 * math.pi / L
    comp = 0 if polarisation == "transverse" else 2
    phi = mode_shape(s, np.zeros(3), k, comp)
    gamma = (LAW.gammat if polarisation == "transverse" else LAW.gamman) * math.sin(k * a / 2) ** 2
    deviation = []
    for dt in (2e-7, 1e-7):
        steps = np.arange(0, int(round(0.004 / dt)) + 1, int(round(4e-6 / dt)))
        rd, sh, tr = ring_one_mode(s, phi, 1e-3, dt, steps,
                                   lambda pos, vel: mode_projection(pos, vel, np.zeros(3), np.full(3, L), k, comp),
                                   k, polarisation)
        assert sh.meaningful
        aff, nonaff, held, lost = sh.values
        assert abs(nonaff) < 1e-9
        assert abs(aff - 1) < 2 * dt * gamma and abs(held) < 2 * dt * gamma
        assert aff + nonaff + held == pytest.approx(1.0, abs=1e-12)
        # the energy lost over the window is most of what the mode had: the term under test is large
        assert lost > 0.5 * 0.5 * (phi @ (s.mass * phi)) * 1e-6
        deviation.append(abs(aff - 1))
    assert 1.6 < deviation[0] / deviation[1] < 2.4
    # the stored packing's residual forces are no part of the mode: a system carrying some gives the same
    s.f0[:] = np.random.default_rng(2).normal(size=s.n_dof) * 1e-3 * LAW.kn * delta
    _, again, _ = ring_one_mode(s, phi, 1e-3, dt, steps,
                                lambda pos, vel: mode_projection(pos, vel, np.zeros(3), np.full(3, L), k, comp),
                                k, polarisation)
    assert np.allclose(again.values, sh.values, rtol=1e-12, atol=0)


@pytest.fixture(scope="module")
def tiny_energy(tmp_path_factory):
    tiny = dict(n_particles=125, modes="1,2", compress_time=0.01, relax_time=0.05, duration=0.004, n_frames=8,
                amplitude=0.001)
    summary, *_ = run_small(tmp_path_factory, "shear_wave", tiny, name="energy_tiny")
    return summary["store"], ringdown_energy(summary["store"])


@pytest.mark.liggghts
@needs_liggghts
def test_the_linear_dashpots_take_what_the_dem_loses_frame_by_frame(tiny_energy):
    store, res = tiny_energy
    c = res["dem_check"]
    dem, lin = np.array(c["dem_energy_loss_J"]), np.array(c["linear_dissipated_J"])
    assert len(dem) >= 5 and dem[-1] > 0
    moving = dem > 0.05 * dem[-1]
    assert np.all(np.abs(lin[moving] / dem[moving] - 1) < 0.01), (lin, dem)
    assert c["linear_balance_residual"] < 1e-6
    assert c["ratio_at_half_loss"] == pytest.approx(1.0, abs=0.01)
    for row in res["modes"]:
        assert row["balance_residual"] < 1e-6
        sh = row["shares"]
        assert sh.meaningful, sh.reason
        assert sum(sh.values[:3]) == pytest.approx(1.0, abs=1e-12)
        assert 0 < sh.values[0] < 1 and sh.values[3] > 0
        assert abs(sh.values[2]) < 0.5  # what other motion holds at the window's ends: a part, not a multiple
    combined = over_seeds([res])
    assert set(combined) == {("transverse", 1), ("transverse", 2)}


@pytest.mark.liggghts
@needs_liggghts
def test_command_prints_the_shares_and_the_dem_check(tiny_energy, capsys):
    store, _ = tiny_energy
    assert main([str(store)]) == 0
    out = capsys.readouterr().out
    assert "non-affine" in out and "of the DEM's energy loss" in out
    assert main([str(store), "--json", "--no-dem-check"]) == 0
    doc = json.loads(capsys.readouterr().out)
    row = doc["runs"][0]["modes"][0]
    assert row["shares"]["parameters"]["affine_dissipated_share"]["unit"] == "1"
    assert "dem_check" not in doc["runs"][0]
