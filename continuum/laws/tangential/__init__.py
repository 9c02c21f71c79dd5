"""Tangential contact models: one module per LIGGGHTS tangential model, each a :class:`TangentialModel`.

LIGGGHTS composes a contact model from parts, ``ContactModel<Normal, Tangential, ...>``; the
workbench does the same: a material's ``[contact]`` names a normal law (``continuum.laws``) and a
tangential model (here). A model registers by its file: ``continuum/laws/tangential/<name>.py``
defining ``MODEL`` makes ``tangential = "<name>"`` valid in material files, and ``MODELS`` maps the
name to its record. The record holds every trait the workbench branches on, so that no code
outside these files tests a model's name.
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

#: Material keys that only a tangential force uses (Coulomb coefficient, spring, dashpot); a
#: model's ``keys`` are those of them it uses, and a material naming another one is refused.
TANGENTIAL_ONLY_KEYS = ("friction", "kt", "gammat")


@dataclass(frozen=True)
class TangentialModel:
    """A tangential contact model of LIGGGHTS (``pair_style gran model N tangential <name>``).

    ``keys``: the entries of ``TANGENTIAL_ONLY_KEYS`` it uses. ``force``: it exerts a tangential
    force at all (False: k_t and gamma_t are zero and LIGGGHTS gets no friction coefficient).
    ``history``: the force depends on the contact's past (a spring on the accumulated tangential
    displacement xi), so it is not a function of the present state; ``history_columns`` is the
    number of such values per contact in ``compute pair/gran/local ... history``. ``paper_family``:
    the force is the paper's viscous form (5) with delta = 1, or absent. ``pair_style``: the words
    after ``model N`` in LIGGGHTS' ``pair_style gran`` and ``fix wall/gran`` lines ("" for none).
    ``kernel_note``: what the kernel integrals say of the model wherever it is used ("" for nothing).
    """

    name: str
    keys: tuple
    force: bool
    history: bool
    history_columns: int
    paper_family: bool
    pair_style: str
    kernel_note: str = ""


MODELS: dict = {}
for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    if not _info.name.startswith("_"):
        _model = importlib.import_module(f"{__name__}.{_info.name}").MODEL
        MODELS[_model.name] = _model
