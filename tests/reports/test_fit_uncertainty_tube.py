"""Tube profile errors under kernel-smoothed white noise: (31) on a radial CG profile.

200 realisations of w(r) in a tube of radius 10 d: radial bins h = c/4 from the axis to the wall,
Lucy kernel of cutoff c = d with its mirror image at -r (as the CG does), particles uniform in the
cross-section, each bin the kernel-weighted sum of white particle noise over its shell. Near the axis
the bins hold few particles, so their errors are larger: the per-bin errors given to the fit are the
true per-bin standard deviations. The fit that counts the bins as independent is checked to fail.
"""
import numpy as np

from reports.fits.tube import fit_tube
from tests.reports.uncertainty import N_REALISATIONS, check_fits, error_ratio, kernel_noise

D_M = 0.002
C_M = D_M
H_M = C_M / 4
R_M = 10 * D_M
EDGES_M = np.arange(0.0, R_M + 0.5 * H_M, H_M)
R_BINS_M = 0.5 * (EDGES_M[1:] + EDGES_M[:-1])
G, NU, W_INF = 9.81, 5.0e-3, 0.02   # m/s^2, m^2/s, m/s


def _data(seed: int, scale: float):
    rng = np.random.default_rng(seed)
    raw = kernel_noise(rng, N_REALISATIONS, EDGES_M, C_M, particles_per_m=60 / D_M, radial=True, wall_m=R_M)
    sd = raw.std(axis=0, ddof=1)
    noise, sd = scale * raw / np.median(sd), scale * sd / np.median(sd)
    w = G / (4 * NU) * (R_BINS_M**2 - R_M**2) - W_INF
    return w[None, :] + noise, sd


def test_tube_31_errors_match_scatter():
    data, sd = _data(5, 1.0e-3)
    fits = [fit_tube(R_BINS_M, w, R_M, G, sigma=sd, kernel_cutoff_m=C_M, bin_width_m=H_M) for w in data]
    assert all(f.meaningful for f in fits)
    for name, truth in (("nu_m2_s", NU), ("w_inf_m_s", W_INF)):
        check_fits([f.physical for f in fits], name, truth, f"(31) {name}, radial Lucy c = d, h = c/4")
    naive = [fit_tube(R_BINS_M, w, R_M, G, sigma=sd) for w in data]
    assert error_ratio([f.physical for f in naive], "nu_m2_s") < 0.65


def test_tube_31_without_sigma():
    data, _ = _data(6, 1.0e-3)
    fits = [fit_tube(R_BINS_M, w, R_M, G, kernel_cutoff_m=C_M, bin_width_m=H_M) for w in data]
    check_fits([f.physical for f in fits], "nu_m2_s", NU, "(31) nu, unweighted, scale from the residuals")
