"""inclined fits: (37) with the vertex check (38), Bagnold, mu(I)."""
import math

import numpy as np
import pytest

from reports.errors import ReportInputError
from reports.fits.inclined import fit_bagnold, fit_inclined, mu_of_i
from tests.reports.helpers import assert_coverage, coverage

G, TH = 9.81, 24.0
NU, K, UINF = 2e-3, 150.0, 0.05     # m^2/s, 1/m, m/s
GS = G * math.sin(math.radians(TH))
H = K * NU * UINF / GS              # (38), m
Y = np.linspace(0.0, H, 16)


def u37(y):
    return -(GS / (2 * NU)) * y * y + UINF * (K * y + 1)


def test_exact_and_vertex():
    res = fit_inclined(Y, u37(Y), TH, G, h_m=H)
    assert res.meaningful and res.k_reason == ""
    p = res.physical
    assert p.value("nu_m2_s") == pytest.approx(NU, rel=1e-10)
    assert p.value("u_inf_m_s") == pytest.approx(UINF, rel=1e-10)
    assert p.value("k_1_m") == pytest.approx(K, rel=1e-10)
    assert p.value("vertex_m") == pytest.approx(H, rel=1e-10)
    assert res.vertex_consistent and abs(res.vertex_minus_h_m) < 1e-12
    off = fit_inclined(Y, u37(Y), TH, G, h_m=1.5 * H, h_se_m=0.01 * H)
    assert not off.vertex_consistent and off.vertex_check_sigma > 3


def test_coverage():
    sigma = np.full(Y.size, 2e-4)  # 1.5% of the velocity variation across the layer

    def once(rng):
        return fit_inclined(Y, u37(Y) + sigma * rng.normal(size=Y.size), TH, G, sigma=sigma).physical

    ratio, within, worst = coverage(once, [NU, UINF, K, H], ("nu_m2_s", "u_inf_m_s", "k_1_m", "vertex_m"),
                                    n_draws=400)
    # nu = -g sin/(2a) and k = b/c are ratios: at 2% noise on a the delta method is accurate to ~2%.
    assert_coverage(ratio, within, worst, n_draws=400)


def test_no_slip_drops_k():
    u = -(GS / (2 * NU)) * Y * Y + (GS / NU) * H * Y  # u_inf = 0, vertex at H
    res = fit_inclined(Y, u + 1e-4 * np.cos(40 * Y / H), TH, G, sigma=np.full(Y.size, 1e-4), h_m=H)
    assert res.meaningful and "k_1_m" not in res.physical.names and "not determined" in res.k_reason
    assert res.vertex_consistent


def test_not_meaningful():
    plug = fit_inclined(Y, np.full(Y.size, 0.2), TH, G, sigma=np.full(Y.size, 0.01))
    assert not plug.meaningful and "curvature" in plug.physical.reason
    assert not fit_inclined(Y, u37(Y), TH, G, steady=False).meaningful
    assert not fit_inclined(Y[:3], u37(Y[:3]), TH, G).meaningful
    with pytest.raises(ReportInputError, match="theta_deg"):
        fit_inclined(Y, u37(Y), 95.0)
    with pytest.raises(ReportInputError, match="y_m"):
        fit_inclined(-Y, u37(Y), TH)


def test_bagnold_and_misfits():
    A = 3.0
    ub = A * (H**1.5 - (H - Y) ** 1.5)
    yy = np.append(Y, 1.2 * H)  # a bin above the surface is excluded, not extrapolated
    fit = fit_bagnold(yy, np.append(ub, 0.0), H)
    assert fit.value("A_1_sqrt_m_s") == pytest.approx(A, rel=1e-10) and fit.n_points == Y.size
    assert "excluded" in fit.notes[0]
    slip = fit_bagnold(Y, ub + 0.01, H, slip=True)
    assert slip.value("u_s_m_s") == pytest.approx(0.01, rel=1e-9)
    # On a (37) profile the parabola wins, on a Bagnold profile Bagnold's one parameter does as well.
    sigma = np.full(Y.size, 1e-3)
    par, bag = fit_inclined(Y, u37(Y), TH, G, sigma=sigma).profile, fit_bagnold(Y, u37(Y), H, sigma=sigma, slip=True)
    assert par.chi2 < 1e-15 and bag.chi2 > 1.0
    assert fit_inclined(Y, ub, TH, G, sigma=sigma).profile.chi2 > fit_bagnold(Y, ub, H, sigma=sigma).chi2


def test_mu_of_i():
    rho_s, d, phi = 2500.0, 0.002, 0.58
    depth = H - Y[:-1]
    P = phi * rho_s * G * math.cos(math.radians(TH)) * depth      # lithostatic, Pa
    tau = P * math.tan(math.radians(TH))
    gd = np.gradient(u37(Y), Y)[:-1]
    res = mu_of_i(Y[:-1], gd, -tau, -P, d, rho_s, TH)              # compressive-negative convention
    assert res.meaningful and res.n_valid == Y.size - 1
    np.testing.assert_allclose(res.mu, math.tan(math.radians(TH)), rtol=1e-12)
    np.testing.assert_allclose(res.inertial_number, np.abs(gd) * d / np.sqrt(P / rho_s), rtol=1e-12)
    se = 0.02 * P
    rng = np.random.default_rng(5)
    noisy = mu_of_i(Y[:-1], gd, tau + se * rng.normal(size=P.size), P + se * rng.normal(size=P.size), d, rho_s, TH,
                    shear_stress_se_pa=se, normal_stress_se_pa=se)
    assert abs(noisy.deviation_sigma) < 3
    top = mu_of_i(Y, np.gradient(u37(Y), Y), np.append(tau, 0.0), np.append(P, 0.0), d, rho_s, TH)
    assert top.n_valid == Y.size - 1 and np.isnan(top.mu[-1])  # P = 0 at the surface: no mu there
    none = mu_of_i(Y[:1], gd[:1], tau[:1], P[:1], d, rho_s, TH)
    assert not none.meaningful


def test_mu_i_law():
    from reports.fits.inclined import fit_mu_i_law

    mu_s, mu_2, i0 = math.tan(math.radians(20.9)), math.tan(math.radians(32.8)), 0.279  # glass beads (Jop 2006)
    I = np.geomspace(1e-3, 3.0, 25)
    mu = mu_s + (mu_2 - mu_s) / (1 + i0 / I)
    fit = fit_mu_i_law(I, mu)
    np.testing.assert_allclose(fit.values, [mu_s, mu_2, i0], rtol=1e-9)
    se = np.full(I.size, 0.01)
    once = lambda rng: fit_mu_i_law(I, mu + se * rng.normal(size=I.size), se)  # noqa: E731
    assert_coverage(*coverage(once, [mu_s, mu_2, i0], ("mu_s", "mu_2", "I_0")))
    assert not fit_mu_i_law(I[:3], mu[:3]).meaningful
    with_bad = fit_mu_i_law(np.append(I, [0.0, np.nan]), np.append(mu, [0.3, 0.3]))
    assert with_bad.meaningful and "2 points" in with_bad.notes[0]
