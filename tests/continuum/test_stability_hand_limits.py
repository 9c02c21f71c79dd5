"""The continuum solver's step limits at the workbench's own magnitudes, each by a hand formula.

The growth tests (test_stability.py) bracket the diffusion limit with the real scheme, at nu of
order one; the advective and forcing limits and the wall's stiffening are stated formulas
(``continuum/stability.py``), checked here with nu ~ 2.5e-3 m^2/s, speeds ~ 0.1 m/s and cells of
0.1-1 mm, where a term of the wrong dimension changes the number by orders of magnitude.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from continuum.stability import analyse, wall_stiffening

NU, LAM = 2.496e-3, 1.152e-3  # m^2/s: the kernel's values for mine.toml (README)


def _ssprk3_real_interval():
    """The real stability interval of SSP-RK3: where its amplification 1 - x + x^2/2 - x^3/6 = -1."""
    roots = np.roots([-1.0 / 6.0, 0.5, -1.0, 2.0])  # 1 - x + x^2/2 - x^3/6 + 1 = 0
    return float(min(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0))


def test_periodic_diffusion_limit_by_hand():
    """Periodic 2D, h_x = h_y = h: rho = (8 nu + 4 lam)/h^2 for lam >= 0; Euler dt = 2/rho, SSP-RK3
    2.5127/rho (h = 0.5 mm: rho = 9.8304e4 1/s, dt = 2.03451e-5 s for Euler)."""
    h = 5e-4
    rho = (8 * NU + 4 * LAM) / h**2
    euler = analyse(NU, LAM, h, h, integrator="euler")
    assert euler.limiting_term == "diffusion"
    assert euler.dt_max == pytest.approx(2.0 / rho, rel=1e-6)
    assert euler.dt_max == pytest.approx(2.03451e-5, rel=1e-5)
    rk = analyse(NU, LAM, h, h, integrator="ssprk3")
    assert _ssprk3_real_interval() == pytest.approx(2.5127453, rel=1e-7)
    assert rk.dt_max == pytest.approx(_ssprk3_real_interval() / rho, rel=1e-6)


def test_advective_limits_by_hand():
    """V = sum |v| / h_i over both axes. Euler with central differences: dt <= min(1/V', 2 nu / v^2)
    with V' = v (1/h_x + 1/h_y); SSP-RK3: sqrt(3) / V'. At v = 0.5 m/s and h = 1 mm the Euler
    condition 2 nu / v^2 = 0.02 s is the weaker; at v = 20 m/s it is 1.25e-5 s, below h/V = 2.5e-5 s."""
    h = 1e-3
    for v, euler_dt in ((0.5, 1e-3), (20.0, 2 * NU / 20.0**2)):
        rep = analyse(NU, LAM, h, h, integrator="euler", speed=v)
        lim = {x.name: x.dt_max for x in rep.limits}
        assert lim["advective CFL"] == pytest.approx(min(1.0 / (2 * v / h), 2 * NU / v**2), rel=1e-12)
        assert lim["advective CFL"] == pytest.approx(euler_dt, rel=1e-12)
        rk = {x.name: x.dt_max for x in analyse(NU, LAM, h, h, integrator="ssprk3", speed=v).limits}
        assert rk["advective CFL"] == pytest.approx(math.sqrt(3.0) * h / (2 * v), rel=1e-12)
    assert 2 * NU / 20.0**2 == pytest.approx(1.248e-5, rel=1e-12)


def test_forcing_period_limit_by_hand():
    """A vibrated bed at 50 Hz: T = 0.02 s, resolved by 20 steps: dt <= 1e-3 s, whatever the grid."""
    rep = analyse(NU, LAM, 0.01, 0.01, integrator="ssprk3", omega=2 * math.pi * 50.0)
    lim = {x.name: x.dt_max for x in rep.limits}
    assert lim["forcing period"] == pytest.approx(1e-3, rel=1e-12)
    assert rep.limiting_term == "forcing period"  # diffusion at h = 1 cm: 2.5127 h^2/(8 nu + 4 lam) = 0.0105 s


def test_wall_stiffening_by_hand():
    """A Navier wall adds 2 nu (sqrt(1 + h^2 k^2) - 1)/h^2 to the 1D radius: ~ nu k^2 for k h << 1,
    ~ 2 nu k / h for k h >> 1 (the slip length 1/k = 2 mm and the cell 0.1 mm, then 1 cm)."""
    k = 500.0
    for h in (1e-4, 1e-2):
        hand = 2 * NU * (math.sqrt(1 + (h * k) ** 2) - 1) / h**2
        assert wall_stiffening(NU, h, k) == pytest.approx(hand, rel=1e-12)
    assert wall_stiffening(NU, 1e-4, k) == pytest.approx(NU * k**2, rel=2e-3)
    assert wall_stiffening(NU, 1e-2, k) == pytest.approx(2 * NU * k / 1e-2, rel=0.25)
    rep = analyse(NU, 0.0, 1e-4, integrator="euler", k_slip=k)  # 1D: 4 nu/h^2 + the wall's term
    assert rep.dt_max == pytest.approx(2.0 / (4 * NU / 1e-4**2 + wall_stiffening(NU, 1e-4, k)), rel=1e-9)
