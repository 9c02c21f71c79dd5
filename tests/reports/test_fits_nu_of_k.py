"""nu(k): per-mode nu against the local (27) (one constant) and the nonlocal (22) (the kernel's
symbol), one Kelvin-Voigt factor for both, and which describes the modes better (chi2 per dof)."""
import math

import numpy as np
import pytest

from continuum.forcelaw import ForceLaw
from continuum.kernel import closed_form
from continuum.nonlocal_model import decay_rates
from reports.fits.ringdown import READING_FACTORS, rates_vs_wavenumber

D_M = 0.002
KAPPA = 1e11


def _law():
    """A member of the paper's family with linear dashpots (as in the continuum tests)."""
    c0 = 0.05
    return ForceLaw(elastic=lambda s: 0.0 * s, normal_damping=lambda s: 2 * c0 * (1 - s / D_M),
                    tangential_damping=lambda s: c0 * (1 - s / D_M), support=D_M, mass=1e-5)


@pytest.mark.parametrize("reading", ["kelvin_voigt", "overdamped"])
def test_local_and_nonlocal_ratios_agree_as_k_goes_to_zero(reading):
    law = _law()
    nu_kernel = closed_form(law, KAPPA).nu
    k = np.array([1e-3, 1e-2, 1e-1, 1.0, 3.0]) / D_M            # k d from 1e-3 to 3
    sigma_t = decay_rates(law, KAPPA, k)[1]
    c = READING_FACTORS[reading]
    gamma = c * 1.3 * nu_kernel * k**2                           # a DEM 1.3 times the local model
    cmp = rates_vs_wavenumber(k, gamma, 0.02 * gamma, reading, nu_kernel, sigma_t)
    np.testing.assert_allclose(cmp.ratio_local, 1.3, rtol=1e-12)
    # the two ratios meet as k d -> 0 (the symbol's O((kd)^2) correction), whatever the reading
    assert cmp.ratio_nonlocal[0] == pytest.approx(cmp.ratio_local[0], rel=1e-6)
    assert cmp.ratio_nonlocal[1] == pytest.approx(cmp.ratio_local[1], rel=1e-4)
    # and part at k d ~ 1, where (22) decays slower than nu k^2
    assert cmp.ratio_nonlocal[-1] > 1.05 * cmp.ratio_local[-1]
    np.testing.assert_allclose(cmp.nonlocal_nu_m2_s, sigma_t / k**2)
    np.testing.assert_allclose(cmp.nu_m2_s, 1.3 * nu_kernel)


def _modes(shape, scale, rel_err, seed):
    rng = np.random.default_rng(seed)
    law = _law()
    k = 2 * math.pi * np.arange(1, 6) / (8 * D_M)                # five modes of an 8 d box: k d up to 3.9
    sigma_t = decay_rates(law, KAPPA, k)[1]
    nu_true = scale * (sigma_t / k**2 if shape == "nonlocal" else np.full(k.size, closed_form(law, KAPPA).nu))
    nu_meas = nu_true * (1 + rel_err * rng.normal(size=k.size))
    gamma = 0.5 * nu_meas * k**2                                 # ringing modes: Kelvin-Voigt
    return k, gamma, 0.5 * rel_err * nu_true * k**2, sigma_t, closed_form(law, KAPPA).nu


def test_nonlocal_shape_is_preferred_when_the_modes_follow_it():
    k, gamma, se, sigma_t, nu_k = _modes("nonlocal", 1.2, 0.02, 1)
    cmp = rates_vs_wavenumber(k, gamma, se, "kelvin_voigt", nu_k, sigma_t)
    assert cmp.nonlocal_fit.value("scale") == pytest.approx(1.2, rel=0.03)
    assert cmp.chi2_per_dof_nonlocal < 3.0 < cmp.chi2_per_dof_local
    assert cmp.preferred.startswith("nonlocal (22)")
    assert cmp.fit.dof == cmp.nonlocal_fit.dof == len(k) - 1
    j = cmp.to_json()
    assert j["chi2_per_dof_nonlocal"] == cmp.chi2_per_dof_nonlocal and len(j["nu_m2_s"]) == len(k)


def test_constant_nu_is_preferred_when_the_modes_are_local():
    k, gamma, se, sigma_t, nu_k = _modes("local", 0.8, 0.02, 2)
    cmp = rates_vs_wavenumber(k, gamma, se, "kelvin_voigt", nu_k, sigma_t)
    assert cmp.fit.value("nu_m2_s") == pytest.approx(0.8 * nu_k, rel=0.03)
    assert cmp.chi2_per_dof_local < 3.0 < cmp.chi2_per_dof_nonlocal
    assert cmp.preferred.startswith("local (27)")


def test_one_mode_has_no_shape():
    cmp = rates_vs_wavenumber([500.0], [10.0], [1.0], "kelvin_voigt", 1e-4, [20.0])
    assert cmp.chi2_per_dof_local is None and cmp.chi2_per_dof_nonlocal is None
    assert cmp.preferred.startswith("one mode")
    # the Kelvin-Voigt factor applies to the nonlocal rate as to the local one: 10 / (20 / 2) = 1
    assert cmp.ratio_nonlocal[0] == pytest.approx(1.0) and cmp.ratio_local[0] == pytest.approx(10 / (0.5 * 1e-4 * 500**2))
