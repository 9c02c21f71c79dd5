"""Shared fixtures: each scene's small case is run once per test session (real LIGGGHTS)."""
from __future__ import annotations

import shutil

import pytest

from dem_cases.runner import run_dem
from dem_cases.scenes import get_scene

HAVE_LIGGGHTS = shutil.which("liggghts") is not None
needs_liggghts = pytest.mark.skipif(not HAVE_LIGGGHTS, reason="liggghts not installed")


def run_small(tmp_path_factory, scene_name, sets=None, size="small", name=None, **kw):
    scene = get_scene(scene_name)
    params, material = scene.make_params({k: str(v) for k, v in (sets or {}).items()}, size)
    out = tmp_path_factory.mktemp(name or scene_name)
    summary = run_dem(scene, params, material, out, progress=False, **kw)
    return summary, params, material, out


@pytest.fixture(scope="session")
def small_runs(tmp_path_factory):
    """name -> (summary, params, material, out) of each scene's small case (default material)."""
    cache = {}

    def get(scene_name):
        if scene_name not in cache:
            cache[scene_name] = run_small(tmp_path_factory, scene_name)
        return cache[scene_name]
    return get
