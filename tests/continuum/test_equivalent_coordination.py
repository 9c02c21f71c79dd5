"""Z_eff: g = 1 at number density n is Z_eff contacts per particle at s = d (to round-off)."""
import math

import numpy as np
import pytest

from continuum.forcelaw import law_for_material
from continuum.kernel import MeasuredContacts, cubature_coefficients, equivalent_coordination, kappa_for, \
    measured_coefficients
from continuum.material import material_from_dict

PAPER = {"particles": {"diameter": 0.002, "density": 2500.0, "packing_fraction": 0.625},
         "contact": {"normal": "hooke/stiffness", "tangential": "no_history", "rotation": False, "friction": 1e6,
                     "kn": 2000.0, "kt": 571.4, "gamman": 5000.0, "gammat": 1000.0}}


def test_closed_form_for_overlap_independent_dashpots():
    m = material_from_dict(PAPER)
    z_nu, z_lam = equivalent_coordination(law_for_material(m), m.particles.number_density)
    assert z_nu == pytest.approx(24 * 0.625 / 5, rel=1e-10)  # = 3 at phi = 0.625
    assert z_lam == pytest.approx(z_nu, rel=1e-10)


def test_a_table_of_z_eff_contacts_at_d_gives_the_g1_kernel():
    """1000 identical spheres with Z_eff = 3 contacts each, all at s = d (1500 contacts): the
    measured-contact nu and lambda equal the g = 1 cubature's to round-off."""
    m = material_from_dict(PAPER)
    p = m.particles
    law = law_for_material(m)
    n_particles = 1000
    z = equivalent_coordination(law, p.number_density)[0]
    n_contacts = round(z * n_particles / 2)
    assert n_contacts == 1500
    ones = np.ones(n_contacts)
    table = MeasuredContacts(p.radius * ones, p.radius * ones, p.mass * ones, p.mass * ones, p.diameter * ones,
                             n_particles)
    measured = measured_coefficients(m.contact, table)
    kappa, _ = kappa_for(m)
    g1 = cubature_coefficients(law, kappa)
    assert measured.nu == pytest.approx(g1.nu, rel=1e-12)
    assert measured.lam == pytest.approx(g1.lam, rel=1e-12)


def test_hertz_needs_a_reference_distance_inside_the_overlap():
    glass = {"particles": {"diameter": 0.002, "density": 2500.0, "packing_fraction": 0.6},
             "contact": {"normal": "hertz", "tangential": "no_history", "friction": 0.5, "youngs_modulus": 5e6,
                         "poisson_ratio": 0.45, "restitution": 0.5}}
    m = material_from_dict(glass)
    law = law_for_material(m)
    with pytest.raises(ValueError, match="vanishes"):
        equivalent_coordination(law, m.particles.number_density)
    z_nu, _ = equivalent_coordination(law, m.particles.number_density, s_ref=m.particles.diameter * (1 - 1e-3))
    assert math.isfinite(z_nu) and z_nu > 0
