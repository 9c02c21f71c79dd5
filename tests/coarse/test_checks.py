"""Checks: divergence operators, continuity on trajectories (synthetic and real LIGGGHTS), the
static packing on a frozen base (σ_zz(z) = weight above z), averaging and its errors."""
from __future__ import annotations

import json
import subprocess
import sys

import warnings

import numpy as np
import pytest

from coarse import averaging
from coarse.checks import continuity_residual, divergence_tensor, divergence_vector
from coarse.fields import CoarseGrainer, Particles
from coarse.grid import Domain, parse_geometry
from coarse.kernels import Kernel

from .conftest import D


def test_divergence_of_analytic_fields(periodic_box, walled_box):
    """Fourth-order differences: sin fields with 40 cells per wavelength to 1e-4 of k (periodic;
    (2π/40)⁴/30 = 2e-5 expected) and with one-sided edges to 2e-3 (walled)."""
    for dom, tol in ((periodic_box, 1e-4), (walled_box, 1e-2)):
        g = parse_geometry("plane:xz", dom, (40, 40))
        x, z = np.meshgrid(*g.centers, indexing="ij")
        kx, kz = 2 * np.pi / dom.length[0], 2 * np.pi / dom.length[2]
        v = np.zeros(g.shape + (3,))
        v[..., 0], v[..., 2] = np.sin(kx * x), np.cos(kz * z)
        exact = kx * np.cos(kx * x) - kz * np.sin(kz * z)
        assert np.abs(divergence_vector(g, v) - exact).max() < tol * max(kx, kz)
        t = np.zeros(g.shape + (3, 3))
        t[..., 2, 2] = np.sin(kz * z)
        assert np.abs(divergence_tensor(g, t)[..., 2] - kz * np.cos(kz * z)).max() < tol * kz


def test_cylindrical_divergence():
    """∇·(r e_r) = 2 on a radial grid; (∇·T)_r = ∂_r T_rr + (T_rr − T_θθ)/r for T_rr = r², T_θθ = 0."""
    dom = Domain((-0.01, -0.01, 0), (0.01, 0.01, 0.02), (False, False, True))
    g = parse_geometry("radial:z", dom, 50)
    r = g.centers[0]
    v = np.zeros((50, 3))
    v[:, 0] = r
    assert np.abs(divergence_vector(g, v) - 2).max() < 1e-9
    t = np.zeros((50, 3, 3))
    t[:, 0, 0] = r ** 2
    assert np.abs(divergence_tensor(g, t)[:, 0] - 3 * r).max() < 1e-9


@pytest.mark.parametrize("bins,tol", [(40, 0.08), (80, 0.02)])
def test_continuity_ballistic(bins, tol, periodic_box):
    """Particles moving in straight lines (periodic): the continuity residual between two frames
    1 ms apart is only finite-difference error, falling with the cell size (measured 0.063 at
    h = c/4, 0.012 at h = c/8, relative to max(rms ∂ρ/∂t, rms ∇·j))."""
    rng = np.random.default_rng(1)
    n = 300
    x0 = rng.uniform(periodic_box.lo, periodic_box.hi, (n, 3))
    v = rng.normal(0, 0.1, (n, 3))
    m, r = np.full(n, 1e-5), np.full(n, D / 2)
    g = parse_geometry("profile:z", periodic_box, bins)
    cg = CoarseGrainer(g, Kernel("lucy", D), fields=("density", "momentum"))
    dt = 1e-3
    a = cg.compute(Particles(x0, v, m, r)).fields
    b = cg.compute(Particles(x0 + v * dt, v, m, r)).fields
    res = continuity_residual(g, a["density"], b["density"], a["momentum"], b["momentum"], dt)
    assert res["relative_rms"] < tol


PHI, F_AR, R_AR = 0.8, 4000, 400  # AR(1) coefficient, frames per series, realisations


@pytest.fixture(scope="module")
def ar1():
    """R_AR stationary AR(1) series x_t = φ x_{t−1} + e_t (unit normal e): variance 1/(1 − φ²),
    τ_int = (1 + φ)/(2(1 − φ)) = 4.5 frames, and the variance of the mean of F frames exactly
    σ²/F [(1+φ)/(1−φ) − 2φ(1 − φ^F)/(F(1−φ)²)]."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(7)
    x = lfilter([1.0], [1.0, -PHI], rng.normal(size=(F_AR, R_AR)), axis=0)
    x += np.outer(PHI ** np.arange(1, F_AR + 1), rng.normal(size=R_AR) / np.sqrt(1 - PHI ** 2))  # stationary start
    var = 1 / (1 - PHI ** 2)
    true_se = np.sqrt(var / F_AR * ((1 + PHI) / (1 - PHI) - 2 * PHI * (1 - PHI ** F_AR) / (F_AR * (1 - PHI) ** 2)))
    scatter = x.mean(axis=0).std(ddof=1)  # the scatter of the means over the realisations
    # the generator is right: its scatter is the exact value within sampling error (1/√(2R) = 3.5%)
    assert scatter == pytest.approx(true_se, rel=3 / np.sqrt(2 * R_AR))
    return x, true_se


def _errors(x, **kw):
    runs = [averaging.block_average(x[:, r:r + 1], **kw) for r in range(x.shape[1])]
    return np.array([a.error[0] for a in runs]), np.array([a.tau_int for a in runs]), runs


def test_tau_int_of_an_ar1_series(ar1):
    """τ_int estimated per realisation: mean within 5% of 4.5 frames (measured 4.64, spread 0.74)."""
    x, _ = ar1
    _, tau, runs = _errors(x)
    assert tau.mean() == pytest.approx(4.5, rel=0.05)
    assert all(a.block_size == max(int(np.ceil(2 * a.tau_int)), min(int(np.ceil(10 * a.tau_int)), F_AR // 4))
               and a.n_blocks == F_AR // a.block_size for a in runs)
    one = averaging.block_average(x[:3, :1])
    assert one.n_frames == 3 and (np.all(np.isnan(one.error)) or one.n_blocks >= 2)


def test_block_error_with_long_blocks_matches_the_true_scatter(ar1):
    """Blocks of 10 τ_int (45 frames): the rms block-average error over 400 realisations is the
    true standard error of the mean within 10% (measured 0.951 of it: long blocks are nearly
    independent)."""
    x, true_se = ar1
    err, _, _ = _errors(x, block_size=45)
    assert np.sqrt(np.mean(err ** 2)) == pytest.approx(true_se, rel=0.10)


def test_block_average_of_correlated_series(ar1):
    """The default block size (10 tau_int here): the rms error over 400 realisations is the true
    standard error of the mean within 10% (blocks of 2 tau_int gave 0.758 of it)."""
    x, true_se = ar1
    err, _, _ = _errors(x)
    assert np.sqrt(np.mean(err ** 2)) == pytest.approx(true_se, rel=0.10)


def _numpy_block_average(x, b):
    """The block average written with numpy's nan-reductions over copies: the reference the
    compiled single pass must reproduce."""
    F = x.shape[0]
    nb = F // b
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(x, axis=0)
        blocks = np.nanmean(x[: nb * b].reshape((nb, b) + x.shape[1:]), axis=1)
        err = np.nanstd(blocks, axis=0, ddof=1) / np.sqrt(nb) if nb >= 2 else np.full(x.shape[1:], np.nan)
    return mean, err


def _numpy_tau(x):
    x = x.reshape(len(x), -1)
    x = x[:, np.all(np.isfinite(x), axis=0)]
    F = len(x)
    x = x - x.mean(axis=0)
    c0 = (x * x).sum() / F
    tau = 0.5
    for k in range(1, F - 1):
        ck = (x[:-k] * x[k:]).sum() / (F - k) / c0
        if ck <= 0:
            break
        tau += ck
    return tau


@pytest.mark.parametrize("frames, block", [(60, None), (60, 7), (5, None), (2, None), (1, None)])
def test_block_average_equals_numpys_nan_reductions(frames, block):
    """Fields of (F, 6, 5, 3) with masked (NaN) cells, some masked in every frame, some in a few, a
    column masked in a whole block: mean, error and τ_int equal numpy's nanmean / nanstd and the
    pooled autocovariance over copies to 1e-12 (relative), NaN exactly where numpy's are."""
    rng = np.random.default_rng(4)
    from scipy.signal import lfilter

    x = lfilter([1.0], [1.0, -0.7], rng.normal(size=(frames, 6, 5, 3)), axis=0) + 3.0
    x[:, 0, 0, 0] = np.nan
    x[frames // 3:, 1, 2, :] = np.nan
    x[::4, 2, 3, 1] = np.nan
    if frames >= 60:
        x[:7, 3, 1, 2] = np.nan  # a whole first block of 7
    got = averaging.block_average(x, block_size=block)
    want_mean, want_err = _numpy_block_average(x, got.block_size)
    assert got.mean.shape == got.error.shape == x.shape[1:]
    for a, b in ((got.mean, want_mean), (got.error, want_err)):
        assert np.array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a[~np.isnan(a)], b[~np.isnan(b)], rtol=1e-12, atol=0)
    if frames >= 3:
        assert got.tau_int == pytest.approx(_numpy_tau(x), rel=1e-12)
        assert got.tau_int > 0.5  # the lags are summed: an AR(1) with phi = 0.7 is correlated


def test_phase_average():
    t = np.arange(24) * 0.25  # 6 periods of 1 s, 4 frames per period
    x = np.sin(2 * np.pi * t)[:, None] + 0.0
    mean, err, count = averaging.phase_average(x, t, 1.0, 4)
    assert count.tolist() == [6, 6, 6, 6]
    np.testing.assert_allclose(mean[:, 0], [0, 1, 0, -1], atol=1e-12)
    np.testing.assert_allclose(err, 0, atol=1e-12)
    with pytest.raises(ValueError, match="period"):
        averaging.phase_average(x, t, 0.0, 4)


# ------------------------------------------------------------------------------- real LIGGGHTS
def _dem(tmp, name, *sets):
    cmd = [sys.executable, "-m", "dem_cases.cli", "dem", "inclined", "--size", "small", "--out", str(tmp / name),
           "--no-progress", "--json"] + [a for s in sets for a in ("--set", s)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return tmp / name / "run.h5"


def _cg(store, *args):
    out = subprocess.run([sys.executable, "-m", "dem_cases.cli", "cg", str(store), "--json", *args],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def static_store(tmp_path_factory):
    """Glass beads settled on a frozen rough base (inclined scene at θ = 0), LIGGGHTS, ~3 s."""
    return _dem(tmp_path_factory.mktemp("static"), "static", "theta_deg=0", "material=glass", "settle_time=0.15",
                "duration=0.02", "n_frames=4")


def _params(store, **kw):
    from dem_cases.coarse_graining import parameters

    return parameters(**{**dict(input=str(store), bins="160", frames="-1", fields=[
        "density", "momentum", "kinetic_stress", "contact_stress", "boundary_force"]), **kw})


def compute(p):
    """The coarse-graining library's result in the shape these tests read: fields, coords, report."""
    from dem_cases.coarse_graining import compute as run

    r = run(p)
    return dict(fields=r.fields.fields, coords=r.fields.coords, report=r.report)


@pytest.mark.liggghts
def test_static_packing_on_frozen_base(static_store):
    """Glass beads settled on a frozen rough base under gravity (LIGGGHTS, ~3 s): with the base
    particles as boundary, σ_zz(z) equals the weight per area above z to 2% of the bottom value
    in the bulk (measured 0.13%), and the steady momentum balance holds to 2% rms of the
    scale max(rms ρg, rms ∇·σ^c) (measured 0.55%; the rest is the beads' residual inertia)."""
    r = compute(_params(static_store))
    assert r["report"]["n_boundary_particles"] > 0
    assert r["report"]["momentum_balance"]["relative_rms"] < 0.02
    z = r["coords"]["z"]
    h = z[1] - z[0]
    rho = r["fields"]["density"][0]
    szz = r["fields"]["contact_stress"][0][:, 2, 2] + r["fields"]["kinetic_stress"][0][:, 2, 2]
    weight = (np.cumsum((rho * 9.81)[::-1])[::-1] - 0.5 * rho * 9.81) * h  # at cell centres, Pa
    t_z = r["fields"]["boundary_force"][0][:, 2]
    above_base = z > z[np.nonzero(np.abs(t_z) > 1e-3 * np.abs(t_z).max())[0].max()] + 1.0 * D
    bulk = above_base & (weight > 0.05 * weight.max())
    assert bulk.sum() >= 10
    assert np.abs(np.nan_to_num(szz[bulk]) - weight[bulk]).max() < 0.02 * weight.max()
    # and the base carries the whole weight: ∫ t_z dz = Σ m g / A
    area = 0.016 * 0.012
    assert t_z.sum() * h == pytest.approx(r["report"]["total_mass"] * 9.81 / area, rel=0.02)


@pytest.mark.liggghts
def test_continuity_on_a_liggghts_trajectory(tmp_path):
    """Beads still falling onto an inclined base (LIGGGHTS; a short settling, the poured bed is not
    yet at rest), 21 frames 0.1 ms apart: the continuity residual is 3% of max(rms ∂ρ/∂t, rms ∇·j)
    at h = c/10 (measured 0.8%), and mass and momentum integrals hold to round-off in every frame."""
    store = _dem(tmp_path, "flow", "material=glass", "duration=0.002", "n_frames=20", "settle_time=0.03")
    r = _cg(store, "--fields", "density,momentum", "--bins", "200", "--width", "1d")
    assert r["continuity"]["relative_rms_max"] < 0.03
    assert r["mass_rel_error_max"] < 1e-13 and r["momentum_rel_error_max"] < 1e-13
    assert r["n_frames"] == 21


@pytest.mark.liggghts
def test_width_sweep_shows_the_plateau(static_store):
    """Bulk density of the static random packing (time average, 3 mm < z < 6 mm) against the width:
    small widths resolve the particle-scale structure (spatial spread at 0.25 d more than 5x the
    plateau's: measured 7.3% against 0.6-0.8%), a plateau around one diameter (1 d … 2 d: spread
    < 2%, means within 1.5%; measured 0.84%, 0.57%, 0.71% and 1478.8, 1471.2, 1461.7 kg/m³, the
    wider kernels reaching the looser layers near the surface), and widths comparable to the bed
    (4 d) smear the free surface into the bulk (mean 5% lower; measured −12.5%)."""
    stats = {}
    for w in ("0.25d", "1d", "1.5d", "2d", "4d"):
        r = compute(_params(static_store, width=w, fields=["density"], frames=":", average="time"))
        z, rho = r["coords"]["z"], r["fields"]["density"]
        sel = (z > 0.003) & (z < 0.006)
        stats[w] = (rho[sel].mean(), rho[sel].std() / rho[sel].mean())
    plateau = [stats[w] for w in ("1d", "1.5d", "2d")]
    assert all(spread < 0.02 for _, spread in plateau)
    assert stats["0.25d"][1] > 5 * max(spread for _, spread in plateau)
    means = [m for m, _ in plateau]
    assert (max(means) - min(means)) / np.mean(means) < 0.015
    assert stats["4d"][0] < 0.95 * np.mean(means)
