"""Material files: defaults, strictness about keys, ranges."""
import math

import pytest

from continuum.errors import ContinuumInputError
from continuum.material import load_material, material_from_dict

BASE = {
    "particles": {"diameter": 0.002, "density": 2500.0, "packing_fraction": 0.6},
    "contact": {"normal": "hooke/stiffness", "tangential": "no_history", "friction": 0.5,
                "kn": 2000.0, "kt": 500.0, "gamman": 100.0, "gammat": 50.0},
}


def mat(**changes):
    data = {"particles": dict(BASE["particles"]), "contact": dict(BASE["contact"])}
    for dotted, value in changes.items():
        table, key = dotted.split("__")
        if value is None:
            data[table].pop(key)
        else:
            data.setdefault(table, {})[key] = value
    return data


def test_shipped_materials_and_defaults():
    paper = load_material("dem_cases/materials/paper.toml")
    assert paper.contact.rotation is False and paper.particles.polydispersity == 0.0
    assert paper.wall.friction == 0.5 and paper.contact.friction == 1e6
    assert paper.wall.kn == paper.contact.kn
    glass = load_material("dem_cases/materials/glass.toml")
    assert glass.contact.rotation is True and glass.wall == glass.contact
    m = material_from_dict(mat())
    assert m.contact.rotation is True
    assert m.particles.number_density == pytest.approx(0.6 / (math.pi * 0.002**3 / 6))
    assert material_from_dict(m.to_dict()) == m


@pytest.mark.parametrize("changes, key", [
    ({"contact__kn": None}, "contact.kn"),
    ({"particles__diameter": None}, "particles.diameter"),
    ({"contact__youngs_modulus": 5e6}, "contact.youngs_modulus"),
    ({"particles__diameter": -0.002}, "particles.diameter"),
    ({"particles__packing_fraction": 0.75}, "particles.packing_fraction"),
    ({"particles__packing_fraction": 0.0}, "particles.packing_fraction"),
    ({"contact__friction": -0.1}, "contact.friction"),
    ({"contact__normal": "hookee"}, "contact.normal"),
    ({"contact__tangential": "sticky"}, "contact.tangential"),
    ({"contact__kn": float("nan")}, "contact.kn"),
    ({"contact__kn": "stiff"}, "contact.kn"),
    ({"particles__diamter": 0.002}, "particles.diamter"),
    ({"wall__kn": -1.0}, "wall.kn"),
    ({"wall__youngs_modulus": 5e6}, "wall.youngs_modulus"),
])
def test_bad_values_name_the_key(changes, key):
    with pytest.raises(ContinuumInputError) as exc:
        material_from_dict(mat(**changes))
    assert key in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("restitution", [0.0, -0.5, 1.01])
def test_restitution_outside_0_1(restitution):
    data = {"particles": BASE["particles"],
            "contact": {"normal": "hertz", "tangential": "history", "friction": 0.5,
                        "youngs_modulus": 5e6, "poisson_ratio": 0.45, "restitution": restitution}}
    with pytest.raises(ContinuumInputError, match="contact.restitution"):
        material_from_dict(data)


def test_tangential_off_uses_no_friction():
    data = mat(contact__tangential="off")
    with pytest.raises(ContinuumInputError, match="contact.friction.*not used"):
        material_from_dict(data)
    ok = mat(contact__tangential="off", contact__friction=None, contact__kt=None, contact__gammat=None)
    assert material_from_dict(ok).contact.friction is None


def test_misspelled_key_gets_suggestion():
    with pytest.raises(ContinuumInputError, match="did you mean 'density'"):
        material_from_dict(mat(particles__densty=1.0))


def test_malformed_and_missing_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[particles\ndiameter = 1")
    with pytest.raises(ContinuumInputError, match="malformed TOML"):
        load_material(bad)
    with pytest.raises(ContinuumInputError, match="not found"):
        load_material(tmp_path / "missing.toml")


# ---- [integration]: the material's default DEM step, in steps per binary collision

def _paper_dict(**integration):
    from dem_cases.scenes.base import resolve_material
    data = resolve_material("paper").to_dict()
    data.pop("integration", None)
    if integration:
        data["integration"] = integration
    return data


def test_integration_defaults_to_fifty_steps_per_collision_and_is_not_written_then():
    from continuum.material import DEFAULT_STEPS_PER_COLLISION, material_from_dict
    m = material_from_dict(_paper_dict())
    assert m.integration.steps_per_collision == DEFAULT_STEPS_PER_COLLISION == 50.0
    assert "integration" not in m.to_dict()  # a file without it keeps its content (and its runs' keys)


def test_integration_round_trips_through_to_dict():
    from continuum.material import material_from_dict
    m = material_from_dict(_paper_dict(steps_per_collision=25))
    assert m.integration.steps_per_collision == 25.0
    assert material_from_dict(m.to_dict()) == m


@pytest.mark.parametrize("value, message", [
    (19.9, r"integration\.steps_per_collision = 19\.9: must lie in \[20\.0, 1e\+06\]"),
    ("25", r"integration\.steps_per_collision = '25': must be a number"),
    (float("nan"), r"integration\.steps_per_collision = nan: must be finite"),
])
def test_integration_refuses_a_step_the_guard_would_refuse_or_no_number(value, message):
    from continuum.material import material_from_dict
    with pytest.raises(ContinuumInputError, match=message):
        material_from_dict(_paper_dict(steps_per_collision=value), source="mine.toml")


def test_integration_unknown_key_and_non_table_are_one_line_errors():
    from continuum.material import material_from_dict
    with pytest.raises(ContinuumInputError, match=r"integration\.step_per_collision: unknown key \(did you mean "
                                                  r"'steps_per_collision'\?\)"):
        material_from_dict(_paper_dict(step_per_collision=25))
    data = _paper_dict()
    data["integration"] = 25
    with pytest.raises(ContinuumInputError, match=r"integration = 25: must be a table"):
        material_from_dict(data)
