"""The Python API (``import dcw``, dem_cases/api.py): one call coarse-grains a stored run with the
store's base type and gravity and returns fields with units; FIELDS.h5 reads back with the same
units and arrays; kernel and solve give the command line's numbers. Uses the stores shipped in
dem_cases/data/cg_reference (no LIGGGHTS run; dcw.run_dem runs in tests/test_notebook.py and
tests/test_readme_example.py)."""
from __future__ import annotations

import math
from importlib.resources import files

import numpy as np
import pytest

import dcw
from dem_cases import coarse_graining as cgl
from dem_cases.store import RunStore

INCLINED = files("dem_cases") / "data" / "cg_reference" / "inclined_small.run.h5"  # glass, 220 + 48 base, 6 frames
TUBE = files("dem_cases") / "data" / "cg_reference" / "tube_small.run.h5"


def test_import_name_maps_to_the_api_module():
    assert dcw.__file__.endswith("dem_cases/api.py")
    assert dcw.__version__ not in ("", "unknown")


def test_coarse_grain_one_call_with_units_and_the_store_base_type():
    cg = dcw.coarse_grain(INCLINED, geometry="profile:z", fields=("density", "velocity"), width="1d")
    assert cg.axes == ("z",)
    assert (cg["density"].unit, cg["velocity"].unit, cg.coordinates["z"].unit) == ("kg/m^3", "m/s", "m")
    assert cg["velocity"].components == "x y z" and cg["density"].components == ""
    n_z = len(cg.coordinates["z"].values)
    assert cg["density"].values.shape == (n_z,) and cg["velocity"].values.shape == (n_z, 3)
    assert cg["velocity"].error.shape == (n_z, 3)  # time average: block-averaged standard error
    with RunStore(INCLINED) as rs:
        base = rs.attrs["scene_attrs"]["base_type"]
        flowing_mass = float(rs.mass[rs.types != base].sum())
        n_base = int((rs.types == base).sum())
    # the base particles (the store's base type) are left out of density: the profile holds the flowing mass only
    assert cg.report["n_boundary_particles"] == n_base == 48
    assert cg.report["mass_integral"] == pytest.approx(flowing_mass, rel=1e-12)
    # the same arrays as the library the command line uses, with all its defaults
    ref = cgl.compute(cgl.parameters(input=str(INCLINED), fields=["density", "velocity"], average="time")).fields
    np.testing.assert_array_equal(cg["density"].values, ref.fields["density"])
    np.testing.assert_array_equal(cg["velocity"].values, ref.fields["velocity"])


def test_coarse_grain_uses_the_store_gravity():
    """The steady momentum balance closes better with the store's tilted gravity than with a vertical one."""
    kw = dict(fields=("density", "velocity", "contact_stress"), frames=slice(1, None))
    own = dcw.coarse_grain(INCLINED, **kw).report
    vertical = dcw.coarse_grain(INCLINED, gravity=(0.0, 0.0, -9.81), **kw).report
    assert own["n_frames"] == 5  # frames 1..5 of 6
    assert own["momentum_balance"]["relative_rms"] < 0.15  # measured 0.125
    assert vertical["momentum_balance"]["relative_rms"] > own["momentum_balance"]["relative_rms"] + 0.03  # measured 0.175
    assert dcw.coarse_grain(INCLINED, **kw)["contact_stress"].unit == "Pa"


def test_coarse_grain_per_frame_radial_and_options_in_python_spelling():
    cg = dcw.coarse_grain(TUBE, geometry="radial:z", fields=["density"], width=0.004, average="none", bins=12,
                          frames=slice(0, 3))
    assert cg.axes == ("frame", "r")
    assert cg["density"].values.shape == (3, 12) and cg["density"].error is None
    assert cg.time_s.shape == (3,)
    assert cg.parameters["bins"] == "12" and cg.parameters["frames"] == "0:3:"


def test_unknown_option_is_named():
    with pytest.raises(ValueError, match=r"'widht': unknown \(did you mean 'width'\?\)"):
        dcw.coarse_grain(INCLINED, widht="2d")


def test_fields_file_reads_back_with_units(tmp_path):
    out = tmp_path / "f.h5"
    cg = dcw.coarse_grain(INCLINED, geometry="plane:xz", fields=("density", "velocity", "kinetic_stress"), bins=(8, 20),
                          out=out)
    assert out.is_file() and out.with_suffix(".xdmf").is_file()
    back = dcw.load_fields(out)
    assert back.axes == cg.axes == ("x", "z")
    for name in ("density", "velocity", "kinetic_stress"):
        assert back[name].unit == cg[name].unit
        assert back[name].components == cg[name].components
        np.testing.assert_array_equal(back[name].values, cg[name].values)
        np.testing.assert_array_equal(back[name].error, cg[name].error)
    assert back["kinetic_stress"].unit == "Pa" and back["kinetic_stress"].values.shape == (8, 20, 3, 3)
    assert back.coordinates["x"].unit == "m"
    assert back.parameters["geometry"] == "plane:xz"
    assert back.report["n_boundary_particles"] == 48


def test_kernel_and_solve_give_the_command_line_numbers():
    k = dcw.kernel("paper")
    assert k.printed.nu == pytest.approx(1.92e-4, rel=1e-9) and k.cubature.nu == pytest.approx(1.728e-3, rel=1e-9)
    sol = dcw.solve("inclined", material="paper", theta_deg=14.0, h=0.008)
    assert "nu = 0.001728 m^2/s" in sol.extras["notes"][0]
    s = 9.81 * math.sin(math.radians(14.0))
    assert sol.fields["u"][-1] == pytest.approx(s * (0.008 / (500.0 * 1.728e-3) + 0.008**2 / (2 * 1.728e-3)), rel=1e-9)
    with pytest.raises(ValueError, match="theta_deg"):
        dcw.solve("inclined", theta_deg=95.0)


def test_objects_print_short_and_the_namespace_is_the_api():
    """dir(dcw) lists the API only; a store is a sequence of frames with a selection by type, and a
    store and its fields print as one line (as MDAnalysis prints <Universe with 220 atoms>)."""
    assert [n for n in dir(dcw) if not n.startswith("__")] == sorted(dcw.__all__)
    with dcw.RunStore(INCLINED) as rs:
        assert repr(rs) == "<RunStore inclined_small.run.h5: 6 frames of 268 particles (type 1: 220, type 2: 48)>"
        frames = list(rs)
        assert len(rs) == len(frames) == 6 and [f.index for f in frames] == list(range(6))
        assert np.array_equal(rs[-1].position, frames[-1].position)
        flowing = frames[-1].select(types=1)
        assert len(flowing) == 220 == rs.of_type(1).sum() and set(flowing.types) == {1}
        assert np.array_equal(flowing.velocity, frames[-1].velocity[rs.of_type(1)])
        assert len(frames[-1].select(types=(1, 2))) == 268
    cg = dcw.coarse_grain(INCLINED, geometry="plane:xz", bins=(4, 6), fields=("density", "contact_stress"))
    assert repr(cg) == "<Fields plane:xz on 4 × 6 cells (x, z), 6 frames: contact_stress [Pa], density [kg/m^3]>"
    assert cg["contact_stress"].components.startswith("xx xy xz yx yy yz zx zy zz ")
    assert len(cg) == 2
