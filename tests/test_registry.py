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
        assert callable(importlib.import_module(f"dem_cases.pipeline.{name}").analyse)
        assert callable(importlib.import_module(f"continuum.problems.{name}").solve)
