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


def _name_tests(tree, names):
    """(line, text) of every place in ``tree`` that tests a value against one of ``names``: a
    comparison (==, !=, in, not in) with such a string or a literal collection holding one, a
    table keyed by one ({"hertz": ...}.get(...)), or a ``case "hertz":``."""
    import ast

    def named(node):
        if isinstance(node, ast.Constant):
            return node.value in names
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            return any(named(e) for e in node.elts)
        return False

    for node in ast.walk(tree):
        if isinstance(node, ast.Compare) and any(named(n) for n in (node.left, *node.comparators)):
            yield node.lineno, ast.unparse(node)
        elif isinstance(node, ast.Dict) and any(k is not None and named(k) for k in node.keys):
            yield node.lineno, ast.unparse(node)[:80]
        elif isinstance(node, ast.MatchValue) and named(node.value):
            yield node.lineno, ast.unparse(node)


def test_no_law_name_is_tested_outside_its_record():
    """A contact law's traits live in its record (``continuum/laws/<law>.py``, the tangential models
    in ``continuum/laws/tangential/<model>.py``): code elsewhere asks the record (regularity, elastic
    modulus, tangential force, history), never compares a law's name."""
    import ast

    from continuum.laws import LAWS
    from continuum.laws.tangential import MODELS

    names = set(LAWS) | set(MODELS)
    found = []
    for pkg in ("coarse", "continuum", "dem_cases", "reports"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if path.is_relative_to(ROOT / "continuum" / "laws"):
                continue
            for line, text in _name_tests(ast.parse(path.read_text()), names):
                found.append(f"{path.relative_to(ROOT)}:{line}: {text}")
    assert not found, "\n".join(found)


def test_the_name_scan_sees_each_form():
    import ast

    source = ('if c.tangential == "off": pass\nif c.normal in ("hertz", "hooke"): pass\n'
              'r = {"hertz": 0.25}.get(c.normal, 0.0)\nmatch c.tangential:\n    case "history": pass\n'
              'x = contacts["history"]\nif c.tangential_model.force: pass\n')
    lines = [line for line, _ in _name_tests(ast.parse(source), {"off", "hertz", "hooke", "history"})]
    assert sorted(lines) == [1, 2, 3, 5]


def test_every_tangential_model_is_one_record():
    """Each tangential model names the tangential-only keys it uses, what it writes into LIGGGHTS'
    pair_style line and the traits the force law, the split and the DEM input read of it."""
    from continuum.laws import LAWS
    from continuum.laws.tangential import MODELS, TANGENTIAL_ONLY_KEYS
    from continuum.material import TANGENTIAL_MODELS

    assert sorted(MODELS) == ["history", "no_history", "off"]
    assert TANGENTIAL_MODELS == tuple(MODELS)
    for name, model in MODELS.items():
        assert model.name == name
        assert set(model.keys) <= set(TANGENTIAL_ONLY_KEYS)
        assert model.force == bool(model.keys)  # a force uses its friction, no force uses none
        assert model.history <= model.force and (model.history_columns > 0) == model.history
        assert model.pair_style == (f"tangential {name}" if model.force else "")
        assert model.paper_family == (not model.history)
    for law in LAWS.values():
        assert law.elastic_modulus == ("youngs_modulus" in law.keys)
        assert law.regularity >= 0.0
