"""Material ranges: inside them every derived number is a finite positive double; outside, one error naming the key.

The ranges (``continuum.material``) exist because finite values such as d = 1e308 m or Y = 1e-300 Pa
overflowed or divided by zero deep inside the kernel and the time-step guard. These tests walk the
corners of the ranges through everything a material feeds: the kernel (closed forms and cubature,
3D and planar), the collision and Rayleigh times, and each scene's parameters.
"""
import itertools
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from continuum import forcelaw
from continuum.errors import ContinuumInputError
from continuum.kernel import kernel_report
from continuum.material import (CHARACTERISTIC_VELOCITY_RANGE, DAMPING_MAX, DENSITY_RANGE, DIAMETER_RANGE,
                                MAX_MATERIAL_BYTES, STIFFNESS_RANGE, YOUNGS_MODULUS_RANGE, load_material,
                                material_from_dict)
from dem_cases.errors import DemInputError
from dem_cases.scenes.base import material_path, resolve_material, shipped_materials

ROOT = Path(__file__).resolve().parent.parent


def stiffness_material(d, rho, kn, gamman):
    return {"particles": {"diameter": d, "density": rho, "packing_fraction": 0.6},
            "contact": {"normal": "hooke/stiffness", "tangential": "no_history", "friction": 0.5,
                        "kn": kn, "kt": kn, "gamman": gamman, "gammat": gamman}}


def hertz_material(d, rho, youngs):
    return {"particles": {"diameter": d, "density": rho, "packing_fraction": 0.6},
            "contact": {"normal": "hertz", "tangential": "history", "friction": 0.5, "youngs_modulus": youngs,
                        "poisson_ratio": 0.3, "restitution": 0.5}}


def hooke_material(d, rho, youngs, v_char):
    data = hertz_material(d, rho, youngs)
    data["contact"].update(normal="hooke", characteristic_velocity=v_char)
    return data


def _finite_positive(x):
    return math.isfinite(x) and x > 0


def _check_derived(data):
    mat = material_from_dict(data)
    p = mat.particles
    for name in ("volume", "mass", "number_density", "areal_number_density"):
        assert _finite_positive(getattr(p, name)), (name, data)
    for dim in (3, 2):
        rep = kernel_report(mat, dim)
        for c in (rep.consistent, rep.cubature):
            assert math.isfinite(c.nu) and math.isfinite(c.lam), (dim, data)
        assert _finite_positive(rep.kappa)
    tc = forcelaw.collision_time(mat.contact, p, 1.0)
    assert _finite_positive(tc), data
    tr = forcelaw.rayleigh_time(mat.contact, p)
    assert tr is None or _finite_positive(tr)


@pytest.mark.parametrize("d, rho, kn, gamman", list(itertools.product(
    DIAMETER_RANGE, DENSITY_RANGE, STIFFNESS_RANGE, (0.0, DAMPING_MAX))))
def test_stiffness_model_corners_give_finite_numbers(d, rho, kn, gamman):
    _check_derived(stiffness_material(d, rho, kn, gamman))


@pytest.mark.parametrize("d, rho, youngs", list(itertools.product(DIAMETER_RANGE, DENSITY_RANGE, YOUNGS_MODULUS_RANGE)))
def test_hertz_and_hooke_corners_give_finite_numbers(d, rho, youngs):
    _check_derived(hertz_material(d, rho, youngs))
    for v in CHARACTERISTIC_VELOCITY_RANGE:
        _check_derived(hooke_material(d, rho, youngs, v))


@pytest.mark.parametrize("data, key, text", [
    (stiffness_material(1e308, 2500.0, 2000.0, 5000.0), "particles.diameter", "1e+308: must lie in [1e-06, 1.0] m"),
    (stiffness_material(1e-300, 2500.0, 2000.0, 5000.0), "particles.diameter", "1e-300: must lie in [1e-06, 1.0] m"),
    (stiffness_material(0.99e-6, 2500.0, 2000.0, 5000.0), "particles.diameter", "9.9e-07: must lie in"),
    (stiffness_material(0.002, 1e300, 2000.0, 5000.0), "particles.density", "must lie in [1.0, 100000.0] kg/m^3"),
    (stiffness_material(0.002, 0.5, 2000.0, 5000.0), "particles.density", "0.5: must lie in [1.0, 100000.0]"),
    (stiffness_material(0.002, 2500.0, 1e-300, 5000.0), "contact.kn", "1e-300: must lie in [1e-06, 1e+15] N/m"),
    (stiffness_material(0.002, 2500.0, 2e15, 5000.0), "contact.kn", "2000000000000000.0: must lie in [1e-06, 1e+15] N/m"),
    (stiffness_material(0.002, 2500.0, 2000.0, 1e308), "contact.gamman", "1e+308: must lie in [0.0, 1e+18] 1/s"),
    (hertz_material(0.002, 2500.0, 1e-300), "contact.youngs_modulus", "1e-300: must lie in [1000.0, 1e+13] Pa"),
    (hertz_material(0.002, 2500.0, 1e14), "contact.youngs_modulus", "100000000000000.0: must lie in [1000.0, 1e+13] Pa"),
    (hooke_material(0.002, 2500.0, 5e6, 1e-300), "contact.characteristic_velocity", "must lie in [1e-06, 10000.0] m/s"),
])
def test_outside_the_ranges_refused_naming_the_key(data, key, text):
    with pytest.raises(ContinuumInputError) as exc:
        material_from_dict(data)
    assert f"{key} = " in str(exc.value) and text in str(exc.value), str(exc.value)


def test_hertz_stiffness_units_in_the_message():
    data = stiffness_material(0.002, 2500.0, 1e16, 5000.0)
    data["contact"]["normal"] = "hertz/stiffness"
    with pytest.raises(ContinuumInputError, match=r"contact.kn = 1e\+16: must lie in \[1e-06, 1e\+15\] N/m\^1.5"):
        material_from_dict(data)


def test_files_that_are_no_material(tmp_path):
    os.mkfifo(tmp_path / "pipe.toml")
    (tmp_path / "big.toml").write_bytes(b"#" * (MAX_MATERIAL_BYTES + 1))
    (tmp_path / "exact.toml").write_bytes((ROOT / "dem_cases/materials/paper.toml").read_bytes().ljust(
        MAX_MATERIAL_BYTES, b"\n"))
    (tmp_path / "latin1.toml").write_bytes("# caf\xe9\n".encode("latin-1"))
    for name, text in (("pipe.toml", "not a regular file"), ("big.toml", f"larger than {MAX_MATERIAL_BYTES} bytes"),
                       ("latin1.toml", "not UTF-8 text")):
        with pytest.raises(ContinuumInputError, match=text):
            load_material(tmp_path / name)
    with pytest.raises(ContinuumInputError, match="/dev/zero: not a regular file"):
        load_material("/dev/zero")
    # a file of exactly the largest size is read (and is the paper material)
    assert load_material(tmp_path / "exact.toml").contact.kn == 2000.0


def test_fifo_refused_without_blocking(tmp_path):
    """Nothing writes to the FIFO: opening it for reading would block forever."""
    os.mkfifo(tmp_path / "pipe.toml")
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "kernel", "pipe.toml"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr == "error: material file pipe.toml: not a regular file (a device, FIFO or socket); give a TOML file\n"


def test_one_resolver_for_every_command(tmp_path, monkeypatch):
    """Shipped names resolve to the shipped files; a path that exists wins; dcw kernel takes names."""
    assert {"paper", "glass"} <= set(shipped_materials())
    assert material_path("paper") == ROOT / "dem_cases/materials/paper.toml"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text((ROOT / "dem_cases/materials/glass.toml").read_text())
    assert material_path("paper") == Path("paper")  # the user's file of that name, not the shipped one
    assert resolve_material("paper").contact.normal == "hertz"
    with pytest.raises(DemInputError, match=r"material file glas: not found \(did you mean 'glass'\?\)"):
        material_path("glas")
    by_name = subprocess.run([sys.executable, "-m", "dem_cases.cli", "kernel", "glass", "--json"], cwd=ROOT,
                             capture_output=True, text=True, timeout=120)
    by_path = subprocess.run([sys.executable, "-m", "dem_cases.cli", "kernel", "dem_cases/materials/glass.toml",
                              "--json"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert by_name.returncode == by_path.returncode == 0, by_name.stderr
    import json
    a, b = json.loads(by_name.stdout), json.loads(by_path.stdout)
    assert a["nu_cubature"] == b["nu_cubature"] > 0 and a["lambda_cubature"] == b["lambda_cubature"]


def test_a_byte_order_mark_is_accepted(tmp_path):
    """Some editors start a UTF-8 file with a byte-order mark; TOML readers can be told to skip it."""
    from dem_cases.scenes.base import MATERIALS_DIR
    text = (MATERIALS_DIR / "paper.toml").read_text(encoding="utf-8")
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert load_material(tmp_path / "bom.toml").to_dict() == load_material(MATERIALS_DIR / "paper.toml").to_dict()
