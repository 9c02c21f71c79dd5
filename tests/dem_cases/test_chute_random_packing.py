"""The inclined scene's random rough base and random poured bed (real LIGGGHTS, small box, ~10 s).

The measure: the in-plane structure factor S(q) = |sum exp(i q.r)|^2 / N over the periodic cell's
wavevectors with 0.8 <= |q| d / (2 pi) <= 1.2. A lattice of N points has S = O(N) there (its
reciprocal vectors); a random arrangement has S = O(1). Each test also builds the arrangement the
scene used before (a jittered square grid of spacing d for the base, a simple-cubic lattice of
1.05 d for the bed) and checks that the same measure finds its peak, so the check can fail.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from dem_cases import packing
from dem_cases.errors import DemInputError
from dem_cases.scenes import base as scene_base
from dem_cases.scenes import get_scene
from dem_cases.store import RunStore
from tests.dem_cases.conftest import needs_liggghts, run_small

D = 0.002  # m, chute.toml's diameter


def _peak(xy, box_xy, d):
    return packing.in_plane_structure_factor(xy, box_xy, 0.8 * 2 * math.pi / d, 1.2 * 2 * math.pi / d)


@pytest.fixture(scope="module")
def chute_small(tmp_path_factory):
    """The classic chute material, small box (8 d x 6 d, bed 4 d), after a full preparation."""
    return run_small(tmp_path_factory, "inclined", dict(material="chute", duration=0.004, n_frames=1),
                     name="chute_small")


def _grains(out, atom_type: int) -> dict:
    """Box (x, y extent, m), and position, velocity, radius, mass of one atom type at the start of
    production (after the pour and the quench), the scene's attributes and ke_ref (J)."""
    with RunStore(out / "run.h5") as rs:
        sel = rs.types == atom_type
        fr = rs.frame(0)
        return dict(box_xy=(rs.box.hi - rs.box.lo)[:2], pos=fr.position[sel], vel=fr.velocity[sel],
                    radius=rs.radius[sel], mass=rs.mass[sel], attrs=rs.attrs["scene_attrs"],
                    ke_ref=rs.attrs["steady_state"]["ke_ref"])


@pytest.mark.liggghts
@needs_liggghts
def test_base_has_no_lattice_peak(chute_small):
    g = _grains(chute_small[3], 2)
    box_xy, base_pos, radius, attrs = g["box_xy"], g["pos"], g["radius"], g["attrs"]
    n = len(base_pos)
    np.testing.assert_allclose(radius, 0.5 * D)  # base_size_ratio 1
    s = _peak(base_pos, box_xy, D)
    assert n >= 100 and s["n_q"] >= 30
    # measured 7.9 of N = 119 at seed 1: of order 1; the grid the scene used before gives 0.9 N
    assert s["max"] < 20 and s["max"] < 0.15 * n
    nx, ny = (int(b / D) for b in box_xy)
    grid = np.stack(np.meshgrid((np.arange(nx) + 0.5) * box_xy[0] / nx, (np.arange(ny) + 0.5) * box_xy[1] / ny,
                                indexing="ij"), axis=-1).reshape(-1, 2)
    grid += np.random.default_rng(1).uniform(-0.1 * D, 0.1 * D, grid.shape)
    assert _peak(grid, box_xy, D)["max"] > 0.5 * len(grid)
    # the surface (mean of the upper envelope) is z = 0; the roughness is a fraction of a grain
    assert attrs["base_surface_z"] == pytest.approx(0.0, abs=1e-12)
    assert 0.1 * D < attrs["base_roughness_rms"] < 0.5 * D
    assert attrs["n_base"] == n and attrs["base_diameter"] == D


@pytest.mark.liggghts
@needs_liggghts
def test_bed_after_preparation_is_not_a_lattice(chute_small):
    _, params, material, out = chute_small
    g = _grains(out, 1)
    box_xy, pos, vel, mass, ke_ref = g["box_xy"], g["pos"], g["vel"], g["mass"], g["ke_ref"]
    s = _peak(pos, box_xy, D)
    assert len(pos) >= 200
    assert s["max"] < 20 and s["max"] < 0.1 * len(pos)  # measured 6.8 of N = 220
    lattice = scene_base.lattice([0, 0, 0], [box_xy[0], box_xy[1], 1.0], 1.05 * D, len(pos),
                                 np.random.default_rng(1), 0.02 * D)
    assert _peak(lattice, box_xy, D)["max"] > 0.5 * len(pos)
    # poured onto the base: every grain above the base's lowest grains, the bed packed and at rest
    z = pos[:, 2]
    assert z.min() > -D and z.max() < params.depth + 2 * D
    bulk = (z > 1.5 * D) & (z < params.depth - 1.5 * D)
    phi = bulk.sum() * material.particles.volume / (box_xy[0] * box_xy[1] * (params.depth - 3 * D))
    assert 0.5 < phi < 0.66
    assert 0.5 * np.sum(mass * (vel**2).sum(axis=1)) < 0.01 * ke_ref


def test_base_grain_size_follows_the_ratio(tmp_path):
    scene = get_scene("inclined")
    params, material = scene.make_params({"material": "chute", "base_size_ratio": "2"})
    prepared = scene.prepare(params, material, tmp_path)
    rows = np.loadtxt(tmp_path / "particles.data", skiprows=10)
    base_rows = rows[rows[:, 1] == 2]
    np.testing.assert_allclose(base_rows[:, 2], 2 * D)
    assert prepared.attrs["base_diameter"] == pytest.approx(2 * D)
    assert _peak(base_rows[:, 4:6], [params.length, params.width], 2 * D)["max"] < 0.3 * len(base_rows)
    # no two grains overlap by more than the pour's tolerance (a fraction of the smaller diameter)
    xyz, r = rows[:, 4:7], 0.5 * rows[:, 2]
    for k in range(len(xyz)):
        dv = xyz - xyz[k]
        dv[:, :2] -= np.array([params.length, params.width]) * np.round(dv[:, :2] / [params.length, params.width])
        gap = np.linalg.norm(dv, axis=1) - r - r[k]
        gap[k] = np.inf
        assert np.all(gap > -1.01 * packing.OVERLAP_TOL * 2 * np.minimum(r, r[k]))


@pytest.mark.parametrize("ratio", ["0.4", "2.5"])
def test_base_ratio_out_of_range_is_refused(ratio):
    with pytest.raises(DemInputError, match=rf"base_size_ratio = {ratio}: must lie in \[0.5, 2.0\]"):
        get_scene("inclined").make_params({"material": "chute", "base_size_ratio": ratio})


def test_random_gas_refuses_an_overfilled_slab():
    with pytest.raises(DemInputError, match="at most 0.35"):
        packing.random_gas(np.full(200, 0.5 * D), [5 * D, 5 * D], 0.0, 4 * D, np.random.default_rng(1))


def test_box_narrower_than_two_base_grains_is_refused_naming_the_key(tmp_path):
    scene = get_scene("inclined")
    params, material = scene.make_params({"material": "chute", "base_size_ratio": "2", "length": "0.007"})
    with pytest.raises(DemInputError, match=r"length = 0.007 m: must be at least 2 particle diameters \(0.008 m\), "
                                            r"here of the base grains"):
        scene.prepare(params, material, tmp_path)
    assert not (tmp_path / "particles.data").exists()
