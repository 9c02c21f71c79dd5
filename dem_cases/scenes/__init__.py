"""The scenes: one module per scene (parameters + input preparation) and one template each.

``SCENES`` maps the scene name to its :class:`dem_cases.scenes.base.Scene` instance.
"""
from __future__ import annotations

import importlib

from dem_cases.errors import DemInputError
from dem_cases.params import suggest

_MODULES = ("shear_wave", "tube", "inclined", "vibrating_bed")
SCENES = {}
for _name in _MODULES:
    try:
        SCENES[_name] = importlib.import_module(f"{__name__}.{_name}").SCENE
    except ModuleNotFoundError as _exc:  # a scene not written yet
        if _exc.name != f"{__name__}.{_name}":
            raise


def get_scene(name: str):
    if name not in SCENES:
        raise DemInputError(f"unknown scene {name!r}{suggest(name, SCENES)}; scenes: {', '.join(SCENES)}")
    return SCENES[name]
