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
from collections.abc import Mapping
from pathlib import Path

from continuum.errors import ContinuumInputError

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
            raise ContinuumInputError(f"{VARIABLE} = {os.environ.get(VARIABLE)!r}: plug-in module {name!r} does not "
                                      f"import ({exc}); give importable module names separated by commas") from exc
    return out


def defined(attribute: str) -> list:
    """Every plug-in module's ``attribute`` (``SCENE``, ``PLUGIN``, ``PROBLEM``, ``SECTION``), where defined."""
    return [getattr(m, attribute) for m in modules() if hasattr(m, attribute)]


def source_files() -> list[Path]:
    """The files of the plug-in modules (the code hash of a case includes them)."""
    return sorted(Path(m.__file__).resolve() for m in modules() if getattr(m, "__file__", None))


class Registry(Mapping):
    """A registry's entries: the shipped ones (a dict, or a function returning one) and every plug-in
    module's ``attribute``, keyed by ``key(entry)``. The plug-ins are imported at the first look-up,
    not when the registry is made: a plug-in imports the workbench, which may at that moment still be
    importing the registry's own module. A plug-in entry with a shipped entry's name is an error."""

    def __init__(self, shipped, attribute: str, key, what: str):
        self._shipped, self._attribute, self._key, self._what = shipped, attribute, key, what
        self._entries = None

    def _all(self) -> dict:
        if self._entries is None:
            entries = dict(self._shipped() if callable(self._shipped) else self._shipped)
            for entry in defined(self._attribute):
                name = self._key(entry)
                if name in entries:
                    raise ContinuumInputError(f"{VARIABLE} = {os.environ.get(VARIABLE)!r}: a plug-in's {self._what} "
                                              f"{name!r} has the name of one already registered; choose another name")
                entries[name] = entry
            self._entries = entries
        return self._entries

    def __getitem__(self, name):
        return self._all()[name]

    def __iter__(self):
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())

    def __repr__(self) -> str:
        return f"<{self._what} registry: {', '.join(self)}>"
