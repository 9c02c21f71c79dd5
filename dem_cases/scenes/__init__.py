"""The scenes: one module per scene (parameters + input preparation) and one template each.

A scene registers itself by its files, as a LAMMPS style does: ``dem_cases/scenes/<name>.py``
defining ``SCENE`` (a :class:`dem_cases.scenes.base.Scene`), ``dem_cases/templates/<name>.in``,
``dem_cases/pipeline/<name>.py`` (its analysis in a campaign) and ``continuum/problems/<name>.py``
(its continuum problem). ``SCENES`` maps every name found here to its scene;
``tests/test_registry.py`` checks that each has all four files. A scene from outside the package
is a plug-in module's ``SCENE`` (``continuum.extensions``: the ``DCW_PLUGINS`` variable).
"""
from __future__ import annotations

import importlib
import pkgutil

from continuum import extensions
from dem_cases.errors import DemInputError
from dem_cases.params import suggest

#: Modules of this package that are not scenes.
NOT_SCENES = ("base",)
_SHIPPED = {}
for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    if _info.name not in NOT_SCENES and not _info.name.startswith("_"):
        _SHIPPED[_info.name] = importlib.import_module(f"{__name__}.{_info.name}").SCENE
#: Every scene by name: the shipped ones and the plug-ins' (looked up at first use).
SCENES = extensions.Registry(_SHIPPED, "SCENE", lambda scene: scene.name, "scene")


def get_scene(name: str):
    if name not in SCENES:
        raise DemInputError(f"unknown scene {name!r}{suggest(name, SCENES)}; scenes: {', '.join(SCENES)}")
    return SCENES[name]
