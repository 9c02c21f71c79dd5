"""Inclined-plane profile errors under kernel-smoothed white noise: (37), Bagnold and the mean mu.

200 realisations of a CG depth profile: bins h = c/4 (the CG default) over a 20 d layer, Lucy kernel
of cutoff c = d, each bin the cell average of white particle noise (``tests.reports.uncertainty``).
The per-bin errors given to the fits are the true per-bin standard deviations (what block averaging
estimates); the bins' correlation comes from the kernel cutoff and the bin width. The fits that
count the bins as independent are checked to fail the same criterion.
"""
import math

import numpy as np
import pytest

from reports.fits.inclined import fit_bagnold, fit_inclined, mu_of_i
from tests.reports.uncertainty import N_REALISATIONS, check_fits, check_uncertainty, error_ratio, kernel_noise

D_M = 0.002                    # particle diameter, m
C_M = D_M                      # Lucy cutoff (CG width 1 d)
H_M = C_M / 4                  # bin width, the CG default cutoff/4
LAYER_M = 20 * D_M
EDGES_M = np.arange(0.0, LAYER_M + 0.5 * H_M, H_M)
Y_M = 0.5 * (EDGES_M[1:] + EDGES_M[:-1])
THETA_DEG, G = 25.0, 9.81
NU, U_INF, K_1_M = 2.0e-3, 0.05, 40.0   # m^2/s, m/s, 1/m
GS = G * math.sin(math.radians(THETA_DEG))


def _noise(seed: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Realisations (n, bins) scaled so that the per-bin std is ``scale``, and that std per bin."""
    rng = np.random.default_rng(seed)
    raw = kernel_noise(rng, N_REALISATIONS, EDGES_M, C_M, particles_per_m=40 / D_M)
    sd = raw.std(axis=0, ddof=1)
    return scale * raw / sd.mean(), scale * sd / sd.mean()


def _u37(y):
    return -GS / (2 * NU) * y**2 + U_INF * (K_1_M * y + 1)


def test_parabola_37_errors_match_scatter():
    noise, sd = _noise(1, 2.0e-3)
    data = _u37(Y_M) + noise
    fits = [fit_inclined(Y_M, u, THETA_DEG, G, sigma=sd, kernel_cutoff_m=C_M, bin_width_m=H_M) for u in data]
    assert all(f.meaningful for f in fits)
    for name, truth in (("nu_m2_s", NU), ("u_inf_m_s", U_INF)):
        check_fits([f.physical for f in fits], name, truth, f"(37) {name}, Lucy c = d, h = c/4")
    # chi2 against its expectation under the correlation: mean reduced chi2 near 1.
    assert np.mean([f.profile.reduced_chi2 for f in fits]) == pytest.approx(1.0, rel=0.15)
    assert "kernel overlap" in fits[0].profile.noise
    # Independent bins: the same data, errors about half the scatter.
    naive = [fit_inclined(Y_M, u, THETA_DEG, G, sigma=sd) for u in data]
    assert error_ratio([f.physical for f in naive], "nu_m2_s") < 0.65


def test_parabola_37_without_sigma():
    noise, _ = _noise(2, 2.0e-3)
    data = _u37(Y_M) + noise
    fits = [fit_inclined(Y_M, u, THETA_DEG, G, kernel_cutoff_m=C_M, bin_width_m=H_M) for u in data]
    check_fits([f.physical for f in fits], "nu_m2_s", NU, "(37) nu, scale from the residuals")


def test_bagnold_errors_match_scatter():
    noise, sd = _noise(3, 2.0e-3)
    h = LAYER_M
    a_true, us_true = 30.0, 0.01
    data = a_true * (h**1.5 - (h - Y_M) ** 1.5) + us_true + noise
    fits = [fit_bagnold(Y_M, u, h, sigma=sd, slip=True, kernel_cutoff_m=C_M, bin_width_m=H_M) for u in data]
    for name, truth in (("A_1_sqrt_m_s", a_true), ("u_s_m_s", us_true)):
        check_fits(fits, name, truth, f"Bagnold {name}")


def test_mean_mu_errors_match_scatter():
    noise, sd = _noise(4, 0.05)
    mu0, P = 0.47, 200.0                                  # friction coefficient, normal stress (Pa)
    ones = np.ones_like(Y_M)
    res = [mu_of_i(Y_M, 10.0 * ones, P * (mu0 + n), P * ones, D_M, 2500.0, THETA_DEG,
                   shear_stress_se_pa=P * sd, normal_stress_se_pa=1e-9 * P * ones,
                   kernel_cutoff_m=C_M, bin_width_m=H_M) for n in noise]
    check_uncertainty([r.mu_mean for r in res], [r.mu_mean_se for r in res], mu0, "mean mu, weighted")
    res_plain = [mu_of_i(Y_M, 10.0 * ones, P * (mu0 + n), P * ones, D_M, 2500.0, THETA_DEG,
                         kernel_cutoff_m=C_M, bin_width_m=H_M) for n in noise]
    check_uncertainty([r.mu_mean for r in res_plain], [r.mu_mean_se for r in res_plain], mu0, "mean mu, plain")
