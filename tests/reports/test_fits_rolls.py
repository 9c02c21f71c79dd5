"""Roll counter on analytic stream functions psi = psi0 sin(m pi x/L) sin(n pi y/H)."""
import math

import numpy as np
import pytest

from reports.errors import ReportInputError
from reports.fits.rolls import find_rolls, stream_function, vorticity
from reports.fits.units import container_scales

L, H, PSI0 = 0.2, 0.1, 0.01   # m, m, m^2/s


def cells(m, n, nx=81, ny=41, psi0=PSI0):
    x, y = np.linspace(0, L, nx), np.linspace(0, H, ny)
    X, Y = np.meshgrid(x, y, indexing="ij")
    a, b = m * math.pi / L, n * math.pi / H
    psi = psi0 * np.sin(a * X) * np.sin(b * Y)
    u = psi0 * b * np.sin(a * X) * np.cos(b * Y)     # dpsi/dy
    v = -psi0 * a * np.cos(a * X) * np.sin(b * Y)    # -dpsi/dx
    circ = psi0 * (a * a + b * b) * (2 / a) * (2 / b)  # |integral of omega| over one cell
    return x, y, u, v, psi, circ


@pytest.mark.parametrize("m, n, senses", [
    (1, 1, ("counterclockwise",)),
    (2, 1, ("counterclockwise", "clockwise")),
    (2, 2, ("counterclockwise", "clockwise", "clockwise", "counterclockwise")),
])
def test_analytic_rolls(m, n, senses):
    x, y, u, v, psi, circ = cells(m, n)
    res = find_rolls(x, y, u, v)
    assert res.meaningful and res.n_rolls == m * n and res.senses == senses and res.n_rejected == 0
    np.testing.assert_allclose(res.stream_function_m2_s, psi, atol=2e-3 * PSI0)
    for roll in res.rolls:
        sign = 1 if roll.sense == "counterclockwise" else -1
        assert roll.circulation_m2_s == pytest.approx(sign * circ, rel=1e-2)
        assert abs(roll.peak_psi_m2_s) == pytest.approx(PSI0, rel=3e-3)  # O(h^2) of the Poisson solve
        assert roll.area_m2 == pytest.approx(L * H / (m * n), rel=0.06)
    # centres at the cell centres
    cx = sorted({round(r.centre_x_m, 6) for r in res.rolls})
    np.testing.assert_allclose(cx, (np.arange(m) + 0.5) * L / m, atol=1e-9)


def test_circulation_converges_second_order():
    errs = []
    for nx, ny in ((41, 21), (81, 41), (161, 81)):
        x, y, u, v, psi, circ = cells(2, 1, nx, ny)
        errs.append(abs(find_rolls(x, y, u, v).rolls[0].circulation_m2_s - circ) / circ)
    assert errs[0] / errs[1] > 3.5 and errs[1] / errs[2] > 3.5


def test_vorticity_and_stream_function():
    x, y, u, v, psi, _ = cells(1, 1, 161, 81)
    omega = vorticity(x, y, u, v)
    expect = ((math.pi / L) ** 2 + (math.pi / H) ** 2) * psi
    assert np.max(np.abs(omega - expect)) < 2e-3 * np.max(np.abs(expect))
    np.testing.assert_allclose(stream_function(x, y, expect), psi, atol=2e-4 * PSI0)


def test_noise_blobs_rejected_and_nan():
    x, y, u, v, psi, circ = cells(1, 1)
    rng = np.random.default_rng(2)
    u2 = u + 0.02 * np.abs(u).max() * rng.normal(size=u.shape)
    v2 = v + 0.02 * np.abs(v).max() * rng.normal(size=v.shape)
    res = find_rolls(x, y, u2, v2)
    assert res.n_rolls == 1 and res.senses == ("counterclockwise",)
    assert res.rolls[0].circulation_m2_s == pytest.approx(circ, rel=0.05)
    u3 = u.copy()
    u3[5, 5] = np.nan
    assert not find_rolls(x, y, u3, v).meaningful
    assert find_rolls(x, y, u3, v, nan_as_zero=True).n_rolls == 1
    still = find_rolls(x, y, 0 * u, 0 * v)
    assert not still.meaningful and "no flow" in still.reason


def test_bad_input():
    x, y, u, v, _, _ = cells(1, 1)
    with pytest.raises(ReportInputError, match="u_m_s: shape"):
        find_rolls(x, y, u.T, v)
    with pytest.raises(ReportInputError, match="uniform"):
        find_rolls(x ** 2, y, u, v)
    with pytest.raises(ReportInputError, match="min_peak_fraction"):
        find_rolls(x, y, u, v, min_peak_fraction=1.5)
