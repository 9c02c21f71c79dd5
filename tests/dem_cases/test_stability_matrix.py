"""The extreme cases, tried (real LIGGGHTS, a tiny shear wave each): every case runs stable at its
default step and passes the energy checks, or is refused before it runs with the reason; a step
above the guard's limit blows up within the stated factor of it."""
from __future__ import annotations

import pytest

from dem_cases.errors import DemInputError, DemRunError
from dem_cases.runner import run_dem
from dem_cases.scenes import get_scene
from dem_cases.timestep import timestep_limits
from tests.dem_cases.conftest import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts]

TINY = dict(n_particles="125", modes="1", compress_time="0.01", relax_time="0.05", duration="0.005", n_frames="2")


def _hertz(e=0.5, mu=0.5, youngs=5.0e6, pd=0.1):
    return (f'[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\npolydispersity = {pd}\n'
            f'[contact]\nnormal = "hertz"\ntangential = "history"\nrotation = true\nfriction = {mu}\n'
            f'youngs_modulus = {youngs}\npoisson_ratio = 0.45\nrestitution = {e}\n')


def _hooke(gamman=5000.0, gammat=1000.0):
    return ('[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\npolydispersity = 0.3\n'
            '[contact]\nnormal = "hooke/stiffness"\ntangential = "history"\nrotation = true\nfriction = 0.5\n'
            f'kn = 2000.0\nkt = 571.4\ngamman = {gamman}\ngammat = {gammat}\n')


# m* = 5.236e-6 kg (two nominal grains), k_n = 2000 N/m: omega = 19544 rad/s. e = 0.01 needs
# zeta = -ln e / sqrt(pi^2 + ln^2 e) = 0.826, gamman = 2 zeta omega = 32280 1/s. The tangential
# channel (kt = 571.4 N/m, m_eff = 2 m*/7) is critical at gammat = 2 sqrt(kt 2m*/7)/m* = 11170 1/s.
STABLE = {
    "restitution 0.01 (hooke/stiffness, gamman 32280 1/s)": (_hooke(gamman=32280.0), {}),
    "restitution 0.06 (hertz)": (_hertz(e=0.06), {}),
    "restitution 0.99 (hertz)": (_hertz(e=0.99), {}),
    "stiff hertz, Y = 1e9 Pa": (_hertz(youngs=1.0e9), dict(compress_time="0.005", relax_time="0.01",
                                                             duration="0.002")),
    "tangential critically damped (gammat 11170 1/s)": (_hooke(gammat=11170.0), {}),
    "tangential overdamped (gammat 40000 1/s, zeta_t 3.6)": (_hooke(gammat=40000.0), {}),
    "polydispersity 0.5": (_hertz(pd=0.5), {}),
    "friction 0": (_hertz(mu=0.0), {}),
    "friction 10": (_hertz(mu=10.0), {}),
}


def _case(tmp_path, text, sets):
    path = tmp_path / "m.toml"
    path.write_text(text)
    scene = get_scene("shear_wave")
    params, material = scene.make_params({**TINY, "material": str(path), **sets}, "small")
    return scene, params, material


@pytest.mark.parametrize("name", list(STABLE))
def test_extreme_case_runs_stable(tmp_path, name):
    scene, params, material = _case(tmp_path, *STABLE[name])
    lim = timestep_limits(material, scene.impact_speed(params, material), scene.max_overlap(params, material))
    assert params.timestep <= lim["stability_limit_s"]
    summary = run_dem(scene, params, material, tmp_path / "out", progress=False)
    checks = summary["energy_checks"]
    assert checks["passed"] and checks["rest_ratio"] < 1e-2 and checks["largest_gain_over_scale"] <= 0.05


def test_restitution_0_01_hertz_is_refused_before_it_runs(tmp_path):
    with pytest.raises(DemInputError, match=r"^contact\.restitution = 0\.01: LIGGGHTS requires 0\.05 < e <= 1"):
        _case(tmp_path, _hertz(e=0.01), {})


@pytest.mark.slow
@pytest.mark.parametrize("which", ["glass e=0.06", "chute"])
def test_blow_up_begins_within_3_5x_of_the_limit(tmp_path, which):
    """At the guard's limit the small packing rings down cleanly; at 3.5x it is caught (the measured
    onset lies 1.14-3.4x above the limit, dem_cases/timestep.py)."""
    material_name = "chute"
    if which != "chute":
        material_name = str(tmp_path / "m.toml")
        (tmp_path / "m.toml").write_text(_hertz(e=0.06))
    scene = get_scene("shear_wave")
    params, material = scene.make_params({"material": material_name}, "small")
    lim = timestep_limits(material, scene.impact_speed(params, material), scene.max_overlap(params, material))
    for name, factor in (("at", 0.999), ("above", 3.5)):
        sets = {"material": material_name, "timestep": repr(factor * lim["stability_limit_s"])}
        params, material = scene.make_params(sets, "small")
        if name == "at":  # (forced: the stability limit may lie above collision_time/20, an accuracy limit)
            assert run_dem(scene, params, material, tmp_path / name, force=True,
                           progress=False)["energy_checks"]["passed"]
        else:
            with pytest.raises(DemRunError, match=r"did not come to rest|gained energy|Lost atoms"):
                run_dem(scene, params, material, tmp_path / name, force=True, progress=False)
