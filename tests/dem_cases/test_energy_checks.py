"""The energy checks of every run: the bounds by hand, and a too-large step caught in a real run."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dem_cases.energy_checks import (GAIN_TOLERANCE, MOVING_FRACTION, REST_FRACTION, SETTLED_FRACTION, Driving,
                                     driving_of, gain_check, rest_check, rest_fraction, supply_bound)
from dem_cases.errors import DemInputError, DemRunError
from dem_cases.runner import run_dem
from dem_cases.scenes import get_scene
from tests.dem_cases.conftest import needs_liggghts


def test_rest_check_threshold():
    assert (REST_FRACTION, SETTLED_FRACTION, MOVING_FRACTION) == (1e-2, 1.0, 1e2)
    assert rest_fraction(Driving("undriven")) == 1e-2 and rest_fraction(Driving("body_force", body=1.0)) == 1e-2
    assert rest_fraction(Driving("gravity", gravity=(0.0, 0.0, -9.81))) == 1.0
    assert rest_fraction(Driving("gravity", gravity=(0.0, 0.0, -9.81)), at_rest=False) == 1e2
    assert rest_check(2.3e-23, 4.5e-8, 1e-2) is None
    assert rest_check(0.99e-2 * 4.5e-8, 4.5e-8, 1e-2) is None
    why = rest_check(6.6e-5, 4.5e-8, 1e-2)  # the blown-up packing of a glass shear wave
    assert why.startswith("the preparation did not come to rest") and "ratio 1.47e+03" in why
    assert rest_check(float("nan"), 1.0, 1e-2) is None  # a continuation: no preparation ran


def test_supply_bound_by_hand():
    t = np.array([0.0, 0.1, 0.2])
    assert supply_bound(2.0, t, Driving("undriven"), 1.0).tolist() == [2.0, 2.0, 2.0]
    # body force A = 3 m/s^2 on M = 2 kg from E(0) = 4 J: (2 + 3 t)^2 = 4, 5.29, 6.76 J
    assert supply_bound(4.0, t, Driving("body_force", body=3.0), 2.0) == pytest.approx([4.0, 5.29, 6.76], rel=1e-12)


def _energy(total, t=None):
    total = np.asarray(total, float)
    return {"time_s": np.arange(len(total)) * 0.01 if t is None else np.asarray(t, float), "total_J": total}


def test_gain_check_undriven_and_gravity():
    scale = 1e-3
    assert GAIN_TOLERANCE == 0.05
    # a ring-down on a large stored elastic energy: losing energy, or gaining 4 % of the scale, passes
    assert gain_check(_energy([10.0, 9.9, 10.0 + 0.04 * scale]), {}, Driving("undriven"), 1.0, scale) is None
    why = gain_check(_energy([10.0, 9.9, 10.0 + 0.06 * scale]), {}, Driving("undriven"), 1.0, scale)
    assert why.startswith("the production gained energy: kinetic + elastic energy") and "t = 0.02 s" in why
    why = gain_check(_energy([1.0, 2.0]), {}, Driving("gravity", gravity=(0.0, 0.0, -9.81)), 1.0, scale)
    assert "+ potential" in why and "gravity can supply" in why


def test_gain_check_body_force_uses_the_thermo_between_frames():
    drive, scale = Driving("body_force", body=3.0), 1e-3
    energy = _energy([4.0, 5.0], t=[0.0, 0.1])  # bound at 0.1 s: 5.29 J
    assert gain_check(energy, {}, drive, 2.0, scale) is None
    thermo = {"time": np.array([0.0, 0.05, 0.1]), "ke": np.array([1.0, 6.0, 5.0])}  # 6 J > (2 + 0.15)^2 = 4.62 J
    why = gain_check(energy, thermo, drive, 2.0, scale)
    assert why.startswith("the production gained energy: kinetic energy 6 J at t = 0.05 s")


def test_driving_of_each_scene():
    assert driving_of("shear_wave", {"driving": "ringdown"}, {}).kind == "undriven"
    assert driving_of("shear_wave", {"driving": "body_force", "body_amplitude": 2.0}, {}).body == 2.0
    assert driving_of("inclined", {}, {"gravity": [1.0, 0.0, -9.0]}).kind == "gravity"
    bed = driving_of("vibrating_bed", {}, {"gravity": [0, 0, -9.81], "amplitude": 1e-3, "omega": 100.0})
    assert bed.kind == "container" and bed.container == (1e-3, 100.0, 2) and bed.body == pytest.approx(10.0)


# ---------------------------------------------------------------------------------------- LIGGGHTS
@pytest.mark.liggghts
@needs_liggghts
def test_too_large_step_is_refused_and_when_forced_caught(tmp_path):
    """glass with e = 0.06 (the tangential dashpot overdamped, zeta_t = 1.14): 2.4e-5 s is 3.7x the
    guard's limit 6.48e-6 s (blow-up begins between 2.0e-5 and 2.2e-5 s); forced, the ring-down's
    energy grows by 4e6 mode energies and the run fails."""
    material = tmp_path / "glass_e006.toml"
    material.write_text('[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\n'
                        'polydispersity = 0.1\n[contact]\nnormal = "hertz"\ntangential = "history"\n'
                        'rotation = true\nfriction = 0.5\nyoungs_modulus = 5.0e6\npoisson_ratio = 0.45\n'
                        'restitution = 0.06\n')
    scene = get_scene("shear_wave")
    params, mat = scene.make_params({"material": str(material), "timestep": "2.4e-5"}, "small")
    with pytest.raises(DemInputError, match=r"limit for stability = 6\.48e-06 s .*particle tangential channel"):
        run_dem(scene, params, mat, tmp_path / "refused", progress=False)
    out = tmp_path / "forced"
    with pytest.raises(DemRunError, match=r"^the production gained energy: kinetic \+ elastic energy"):
        run_dem(scene, params, mat, out, force=True, progress=False)
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "failed" and "gained energy" in status["error"]
    assert not (out / "run.h5").exists() and (out / "work" / "run.h5").exists()  # kept for a look, not published


NOT_AT_REST = """
[campaign]
name = "restless"
output = "{out}"
np = 1

[[case]]
scene = "shear_wave"
material = "paper"
size = "small"
[case.params]
relax_time = 0.01
compress_time = 0.005
duration = 0.002
"""


@pytest.mark.liggghts
@needs_liggghts
def test_campaign_case_failed_by_an_energy_check_has_no_fit_and_the_page_says_why(tmp_path):
    """A shear wave relaxed for 0.01 s only is still rearranging (its kinetic energy ~50 mode energies):
    the case fails with the one line, no record (fit) is made, and the page shows the line."""
    from dem_cases.campaign import load_campaign
    from dem_cases.campaign_runner import run_campaign
    from dem_cases.pipeline import validate_case

    path = tmp_path / "c.toml"
    path.write_text(NOT_AT_REST.format(out=tmp_path / "runs"))
    summary = run_campaign(load_campaign(path, validate_params=validate_case), progress=False)
    assert summary["failed"] == 1
    page = (tmp_path / "runs" / "report" / "index.html").read_text()
    assert "No result: DemRunError: the preparation did not come to rest" in page
    report = json.loads((tmp_path / "runs" / "report" / "summary.json").read_text())
    (case,) = report["scenes"]["shear_wave"]
    assert case["state"] == "failed" and "fits" not in case
