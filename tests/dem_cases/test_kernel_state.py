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


def test_packing_fraction_error_is_the_mean_cell_error_over_the_same_cells():
    rho_s = 2500.0
    rho = np.array([0.0, 10.0, 0.70 * rho_s, 0.72 * rho_s, 0.74 * rho_s, 0.70 * rho_s])
    err = np.array([99.0, 99.0, 10.0, 20.0, 30.0, 20.0])  # the dilute cells' errors do not count
    phi, phi_err = state_packing_fraction(rho, rho_s, error_kg_m3=err)
    assert phi == pytest.approx(0.715, rel=1e-14) and phi_err == pytest.approx(20.0 / rho_s, rel=1e-14)
    assert state_packing_fraction(np.zeros(3), rho_s, error_kg_m3=np.ones(3)) == (None, None)


def _table(rng, frames, per_frame=400, n_particles=150):
    """A pooled contact table of independent frames: monodisperse spheres, random overlaps."""
    from coarse.contacts import pool_tables, ContactTable

    parts = []
    for _ in range(frames):
        n = int(rng.poisson(per_frame))
        r = np.full(n, 0.001)
        m = np.full(n, 1.05e-5)
        dist = 0.002 - rng.uniform(0.0, 4e-5, n)
        parts.append(ContactTable(np.zeros(n, int), np.ones(n, int), r, r, m, m, dist, 0.002 - dist,
                                  np.full(n_particles, 2 * n / n_particles)))
    return pool_tables(parts)


def test_measured_kernel_error_matches_the_scatter_over_tables():
    """The measured-contact nu's error (scatter over frame blocks) against the scatter of the pooled
    nu over 200 tables of 10 independent frames each, whose contact numbers and overlaps vary."""
    from continuum.kernel import MeasuredContacts, measured_coefficients
    from dem_cases.pipeline import measured_kernel_error

    rng = np.random.default_rng(2)
    _, material = get_scene("shear_wave").make_params({"material": "paper"}, "small")
    pooled, errors = [], []
    for _ in range(200):
        t = _table(rng, 10)
        table = MeasuredContacts(t.radius_i, t.radius_j, t.mass_i, t.mass_j, t.distance, len(t.contacts_per_particle))
        pooled.append(measured_coefficients(material.contact, table).nu)
        e = measured_kernel_error(material, t, 3)
        assert e["measured_contacts_error_blocks"] == 5
        errors.append(e["nu_measured_contacts_error"])
    # the mean of a standard error of 5 blocks is c4(5) = 0.94 of the true one
    assert 0.8 < np.mean(errors) / np.std(pooled) < 1.15
    assert measured_kernel_error(material, _table(rng, 1), 3) == {}
