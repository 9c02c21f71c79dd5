"""One registration per extension point: a scene is its files, on both sides.

Every DEM scene has its template, its campaign pipeline and its continuum problem, and every
continuum problem a DEM scene; a scene module without ``SCENE`` is an error, not skipped.
"""
import importlib
from pathlib import Path

from continuum.problems import SCENES as PROBLEMS
from dem_cases.scenes import SCENES

ROOT = Path(__file__).resolve().parents[1]


def test_every_scene_has_its_four_files():
    assert sorted(SCENES) == ["inclined", "shear_wave", "tube", "vibrating_bed"]
    assert sorted(PROBLEMS) == sorted(SCENES)
    for name, scene in SCENES.items():
        assert scene.name == name
        assert (ROOT / "dem_cases" / "templates" / f"{name}.in").is_file()
        assert importlib.import_module(f"dem_cases.pipeline.{name}").PLUGIN.scene == name
        assert callable(importlib.import_module(f"continuum.problems.{name}").solve)


def test_every_contact_law_is_one_record():
    """Each law names its keys with units, writes LIGGGHTS properties only from its own keys, and is
    what the material schema, the force law and the DEM input all see."""
    from continuum.laws import LAWS
    from continuum.material import MODEL_KEYS, NORMAL_MODELS

    assert sorted(LAWS) == ["hertz", "hertz/stiffness", "hooke", "hooke/stiffness"]
    assert NORMAL_MODELS == tuple(LAWS)
    for name, law in LAWS.items():
        assert MODEL_KEYS[name] == tuple(law.keys)
        assert all(unit for unit in law.keys.values())
        assert {p.key for p in law.properties} <= set(law.keys)
        assert {p.style for p in law.properties} <= {"peratomtype", "peratomtypepair", "scalar"}
