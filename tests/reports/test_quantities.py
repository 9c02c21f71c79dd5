"""The units the page, table.csv and summary.json print beside a record's plain keys: the kernel's
from their table, the rest from a suffix that names a unit, and none where a suffix names
something else (the normal direction, the second particle of a pair)."""
import pytest

from reports.quantities import pretty, unit_of


@pytest.mark.parametrize("key, unit", [
    ("nu_cubature", "m^2/s"), ("kappa", "1/(kg m^3)"), ("nu_m2_s", "m^2/s"), ("decay_rate_1_s", "1/s"),
    ("k_1_m", "1/m"), ("w_inf_m_s", "m/s"), ("bed_height_m", "m"), ("steady_since_s", "s"), ("theta_deg", "deg"),
    ("cg_width_d", "particle diameters"), ("density_kg_m3", "kg/m^3"), ("pressure_pa", "Pa"),
    # not units: the normal direction, the second particle, counts and names
    ("k_n", ""), ("gamma_n", ""), ("radius_j", ""), ("mass_j", ""), ("n_particles", ""), ("polarization", "")])
def test_unit_of_a_key(key, unit):
    assert unit_of(key) == unit


def test_pretty_units():
    assert pretty("m^2/s") == "m²/s" and pretty("kg/m^3") == "kg/m³" and pretty("1/s") == "1/s"
