"""The vibrated bed's mean flow: its errors against the scatter over synthetic beds with the noise
structure of a CG'd DEM bed (correlated in time and in space, alternating from period to period),
the noise-corrected amplitude, the resolution criterion, the pattern correlation and the rolls."""
import math

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from reports.errors import ReportInputError
from reports.fits import bed_flow

NX, NY, BED = 24, 14, 10  # cells; the bed fills the lowest BED rows
PERIOD, PER_PERIOD = 0.05, 5  # s, frames per period
W, DY = 0.1, 0.004  # m


def _grid():
    x = (np.arange(NX) + 0.5) * W / NX - 0.5 * W
    y = (np.arange(NY) + 0.5) * DY
    return x, y


def _two_rolls(amplitude):
    """A divergence-free two-roll field inside the bed (m/s): psi = A sin(2 pi x'/W) sin(pi y/H)."""
    x, y = _grid()
    X, Y = np.meshgrid(x + 0.5 * W, y, indexing="ij")
    H = BED * DY
    u = amplitude * np.sin(2 * np.pi * X / W) * np.cos(np.pi * Y / H)
    v = -amplitude * (2 * H / W) * np.cos(2 * np.pi * X / W) * np.sin(np.pi * Y / H)
    inside = Y < H
    return np.where(inside, u, 0.0), np.where(inside, v, 0.0)


def _synthetic(rng, periods, amplitude, noise=0.01, ar=0.5, alternating=0.01):
    """Per-frame density and momentum of a bed whose mean flow is two rolls of ``amplitude`` (m/s),
    with noise AR(1) in time (coefficient ``ar`` from frame to frame), smoothed over ~2 cells in
    space, and a fixed pattern that changes sign every period (period doubling)."""
    F = periods * PER_PERIOD
    U, V = _two_rolls(amplitude)
    rho = np.zeros((F, NX, NY))
    rho[:, :, :BED] = 1500.0
    alt = gaussian_filter(rng.standard_normal((2, NX, NY)), (0, 2, 2)) * alternating / 0.14
    state = np.zeros((2, NX, NY))
    mx, my = np.empty((F, NX, NY)), np.empty((F, NX, NY))
    for k in range(F):
        fresh = gaussian_filter(rng.standard_normal((2, NX, NY)), (0, 2, 2)) / 0.14  # unit variance per cell
        state = ar * state + math.sqrt(1 - ar * ar) * noise * fresh
        sign = 1.0 if (k // PER_PERIOD) % 2 == 0 else -1.0
        mx[k] = rho[k] * (U + state[0] + sign * alt[0])
        my[k] = rho[k] * (V + state[1] + sign * alt[1])
    t = np.arange(F) * PERIOD / PER_PERIOD
    return t, rho, mx, my


def test_errors_match_the_scatter_over_synthetic_beds():
    """The mean's standard error per cell, and the amplitude's error, against their scatter over 150
    beds: the noise is AR(1) in time, smoothed in space, and alternates with the period."""
    rng = np.random.default_rng(3)
    x, y = _grid()
    U, V = _two_rolls(0.002)
    z, msq, msq_err = [], [], []
    for _ in range(150):
        f = bed_flow.block_mean_flow(x, y, *_synthetic(rng, 40, 0.002), PERIOD)
        bed = f.bed
        z.append((f.u - U)[bed] / f.se_u[bed])
        msq.append(f.mean_square_m2_s2)
        msq_err.append(f.mean_square_error_m2_s2)
    assert f.n_blocks == 20 and f.periods_per_block == 2
    # Student t with 19 degrees of freedom: standard deviation sqrt(19/17) = 1.057
    assert 0.93 < np.std(np.concatenate(z)) < 1.2
    # the noise-corrected amplitude is unbiased: its mean is the true mean square within 3 errors
    true = float(np.mean((U * U + (V - 0) ** 2)[bed]))
    assert abs(np.mean(msq) - true) < 3 * np.std(msq) / math.sqrt(len(msq))
    assert 0.75 < np.mean(msq_err) / np.std(msq) < 1.35


def test_one_period_blocks_would_be_biased_by_period_doubling():
    """With an alternating pattern twice the noise, one-period blocks carry the alternation (every
    second block shares its sign), which a two-period block averages out: their amplitude is biased."""
    rng = np.random.default_rng(5)
    x, y = _grid()
    one, two = [], []
    for _ in range(100):
        data = _synthetic(rng, 40, 0.0, alternating=0.02)
        one.append(bed_flow.block_mean_flow(x, y, *data, PERIOD, periods_per_block=1).mean_square_m2_s2)
        two.append(bed_flow.block_mean_flow(x, y, *data, PERIOD, periods_per_block=2).mean_square_m2_s2)
    assert abs(np.mean(one)) > 4 * np.std(one) / math.sqrt(len(one))  # biased by the alternation
    assert abs(np.mean(two)) < 3 * np.std(two) / math.sqrt(len(two))


def test_resolved_flow_rms_rolls_and_a_perfect_model():
    rng = np.random.default_rng(7)
    x, y = _grid()
    f = bed_flow.block_mean_flow(x, y, *_synthetic(rng, 40, 0.02, noise=0.005), PERIOD)
    assert f.resolved and f.resolved_fraction > 0.8
    U, V = _two_rolls(0.02)
    rms = bed_flow.rms_speed(f.mean_square_m2_s2, f.mean_square_error_m2_s2)
    true = math.sqrt(float(np.mean((U * U + V * V)[f.bed])))
    assert rms["resolved"] and abs(rms["value"] - true) < 3 * rms["error"]
    rolls, circ = bed_flow.roll_circulations(f)
    assert rolls.n_rolls == 2 and [c["sense"] for c in circ] == ["counterclockwise", "clockwise"]
    assert all(abs(c["circulation_m2_s"]) > 5 * c["circulation_error_m2_s"] for c in circ)
    # a model that is the true field, on its own finer grid of nodes in the DEM's coordinates
    cx = np.linspace(-0.5 * W, 0.5 * W, 33)
    cy = np.linspace(0.0, BED * DY, 9)
    X, Y = np.meshgrid(cx + 0.5 * W, cy, indexing="ij")
    H = BED * DY
    cu = 0.02 * np.sin(2 * np.pi * X / W) * np.cos(np.pi * Y / H)
    cv = -0.02 * (2 * H / W) * np.cos(2 * np.pi * X / W) * np.sin(np.pi * Y / H)
    good = bed_flow.pattern_correlation(f, cx, cy, cu, cv)
    flipped = bed_flow.pattern_correlation(f, cx, cy, -cu, -cv)
    assert good["correlation"] > 0.95 and flipped["correlation"] < -0.95
    assert good["dem_split_half"] > 0.95 and 0 < good["error"] < 0.05


def test_noise_only_is_not_resolved_and_gives_an_upper_bound():
    rng = np.random.default_rng(11)
    x, y = _grid()
    f = bed_flow.block_mean_flow(x, y, *_synthetic(rng, 40, 0.0), PERIOD)
    assert not f.resolved and f.resolved_fraction < 0.1
    rms = bed_flow.rms_speed(f.mean_square_m2_s2, f.mean_square_error_m2_s2)
    assert not rms["resolved"] and rms["value"] is None and 0 < rms["upper_bound"] < 0.01


def test_too_few_blocks_and_bad_input_are_refused():
    rng = np.random.default_rng(1)
    x, y = _grid()
    t, rho, mx, my = _synthetic(rng, 6, 0.0)
    with pytest.raises(ReportInputError, match=r"3 complete blocks of 2 periods .* need >= 4"):
        bed_flow.block_mean_flow(x, y, t, rho, mx, my, PERIOD)
    with pytest.raises(ReportInputError, match=r"period_s = 0.0: must be a positive finite period"):
        bed_flow.block_mean_flow(x, y, t, rho, mx, my, 0.0)
    with pytest.raises(ReportInputError, match=r"need equal \(frames, n_x, n_y\) arrays"):
        bed_flow.block_mean_flow(x, y, t, rho, mx[:-1], my, PERIOD)
