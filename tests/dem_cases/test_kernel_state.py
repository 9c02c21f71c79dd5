"""The g = 1 kernel is evaluated at the state the DEM ran at, not at the material file's packing fraction."""
import time
from contextlib import contextmanager
from types import SimpleNamespace

import numpy as np
import pytest

from dem_cases.pipeline import kernel_values, state_packing_fraction
from dem_cases.scenes import get_scene


class _Ctx(SimpleNamespace):
    @contextmanager
    def stage(self, name):
        t0 = time.perf_counter()
        yield
        self.timings[name] = time.perf_counter() - t0


def test_state_packing_fraction_is_the_mean_over_the_region():
    rho_s = 2500.0
    rho = np.array([0.0, 10.0, 0.70 * rho_s, 0.72 * rho_s, 0.74 * rho_s, 0.70 * rho_s, np.nan, 300.0])
    # dense cells: >= half the maximum (0.37 rho_s): 0.70, 0.72, 0.74, 0.70 -> mean 0.715
    assert state_packing_fraction(rho, rho_s) == pytest.approx(0.715, rel=1e-14)
    assert state_packing_fraction(np.zeros(5), rho_s) is None
    # a radial profile: cell volumes grow with r; the whole section counts (its mass over its volume)
    r = np.array([0.5, 1.5, 2.5, 3.5])
    ring = np.array([1.6, 0.6, 0.6, 0.6]) * rho_s  # a biased first cell
    expected = np.sum(ring * r) / np.sum(r) / rho_s
    assert state_packing_fraction(ring, rho_s, cell_volume=r, dense_only=False) == pytest.approx(expected, rel=1e-14)
    assert expected == pytest.approx(0.6625, rel=1e-12)


def test_shear_wave_kernel_at_072_is_072_over_06_of_the_material_files():
    """The shear-wave box runs at 0.72 while paper.toml says 0.6: the g = 1 nu and lambda scale with
    the number density, so they are 0.72/0.6 of the file's (to round-off); the file's value is kept."""
    scene = get_scene("shear_wave")
    params, material = scene.make_params({"material": "paper"}, "small")
    assert params.packing_fraction == 0.72 and material.particles.packing_fraction == 0.6
    ctx = _Ctx(material=material, timings={})
    at_file = kernel_values(ctx, None)
    at_state = kernel_values(ctx, None, packing_fraction=params.packing_fraction)
    assert at_state["nu_cubature"] / at_file["nu_cubature"] == pytest.approx(0.72 / 0.6, rel=1e-12)
    assert at_state["lambda_cubature"] / at_file["lambda_cubature"] == pytest.approx(0.72 / 0.6, rel=1e-12)
    assert at_state["packing_fraction"] == 0.72 and at_state["packing_fraction_material_file"] == 0.6
    assert "mean CG density" in at_state["state"] and "material file" in at_file["state"]
