"""Plug-ins from outside the package: modules named in the environment variable ``DCW_PLUGINS``.

``DCW_PLUGINS`` holds importable module names, separated by commas (the modules on ``PYTHONPATH``
or installed). Each registry of the workbench looks in them for its own attribute, as LAMMPS'
styles register themselves by what their files define:

- ``SCENE`` — a DEM scene (``dem_cases.scenes``), with its LIGGGHTS template (``Scene.template_file``);
- ``PLUGIN`` — its analysis in a campaign (``dem_cases.pipeline.ScenePlugin``);
- ``PROBLEM`` — its continuum problem: a module object with the interface of
  ``continuum/problems/<scene>.py`` (``continuum.problems``);
- ``SECTION`` — the path of its page section's template (``reports.page``).

A scene so added is run, analysed, solved and shown like the shipped four; its files enter the
code hash that keys its runs (``dem_cases.campaign.code_version``). An environment variable rather
than a list in the code: campaign workers in other processes load the same plug-ins.
"""
from __future__ import annotations

import importlib
import os
from pathlib import Path

VARIABLE = "DCW_PLUGINS"


def module_names() -> list[str]:
    """The plug-in modules named in ``DCW_PLUGINS`` (none when it is unset or empty)."""
    return [n.strip() for n in os.environ.get(VARIABLE, "").split(",") if n.strip()]


def modules() -> list:
    """The plug-in modules, imported; one that does not import is an error naming it and the variable."""
    out = []
    for name in module_names():
        try:
            out.append(importlib.import_module(name))
        except ImportError as exc:
            raise ImportError(f"{VARIABLE}: plug-in module {name!r} does not import ({exc}); the variable lists "
                              "importable module names separated by commas") from exc
    return out


def defined(attribute: str) -> list:
    """Every plug-in module's ``attribute`` (``SCENE``, ``PLUGIN``, ``PROBLEM``, ``SECTION``), where defined."""
    return [getattr(m, attribute) for m in modules() if hasattr(m, attribute)]


def source_files() -> list[Path]:
    """The files of the plug-in modules (the code hash of a case includes them)."""
    return sorted(Path(m.__file__).resolve() for m in modules() if getattr(m, "__file__", None))
