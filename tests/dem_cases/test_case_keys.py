"""Every input that changes a result changes the key, and distinct cases get distinct directories.

A key that lost a field would let a sweep's later cases reuse the first one's DEM run or results
without a word: the directory exists, its checksums match, and the case is "done". The inputs here
are generated, one field at a time, from every field of a case and of its material (the material
goes into the keys as ``Material.to_dict()``, so a field that does not reach the dict is lost
too); the keys of all of them must differ pairwise. Ranks are the one input left out on purpose.
"""
from __future__ import annotations

import dataclasses
import itertools
import os
from pathlib import Path


from continuum.material import material_from_dict
from dem_cases import campaign
from dem_cases.campaign import CaseSpec, campaign_from_dict, case_dir, case_key, dem_key
from dem_cases.campaign_runner import plan
from dem_cases.pipeline import dem_directory
from dem_cases.prepared_states import preparation_key
from dem_cases.scenes.base import resolve_material

BASE = CaseSpec("inclined", "paper", "small", 1, {"theta_deg": 21.0, "h": 0.008})


def _material_variants():
    """paper and glass, and each with one field of [particles], [contact] or [wall] changed."""
    out = {}
    for name in ("paper", "glass"):
        mat = resolve_material(name)
        out[name] = mat
        for table, obj in (("particles", mat.particles), ("contact", mat.contact)):
            for f in dataclasses.fields(obj):
                value = getattr(obj, f.name)
                if isinstance(value, bool):
                    new = not value
                elif f.name == "poisson_ratio" and value is not None:
                    new = value - 0.05
                elif isinstance(value, float):
                    new = value * 1.1 if value else 0.05
                else:  # a law's name, or a key this law does not use
                    continue
                try:
                    changed = dataclasses.replace(obj, **{f.name: new})
                except ValueError:  # a value the schema refuses for this law: not a material
                    continue
                if table == "particles":
                    out[f"{name} particles.{f.name}"] = dataclasses.replace(mat, particles=changed)
                else:  # a contact field changes the wall's law too, unless the wall overrides it
                    out[f"{name} contact.{f.name}"] = dataclasses.replace(
                        mat, contact=changed, wall=dataclasses.replace(mat.wall, **{f.name: new}))
    # [wall] overrides: the same particles and pair law, the wall alone differs
    paper = resolve_material("paper").to_dict()
    for key, value in (("friction", 0.3), ("gammat", 2000.0), ("kn", 4000.0)):
        out[f"paper wall.{key}"] = material_from_dict({**paper, "wall": {**paper.get("wall", {}), key: value}})
    return out


def _spec_variants():
    """The base case with one field changed: scene, size, seed, a parameter's value, a parameter
    added, and a continuation from another source or with other continued parameters."""
    out = {"base": BASE}
    out["scene tube"] = dataclasses.replace(BASE, scene="tube")
    out["size demo"] = dataclasses.replace(BASE, size="demo")
    out["seed 2"] = dataclasses.replace(BASE, seed=2)
    out["theta 23"] = dataclasses.replace(BASE, params={**BASE.params, "theta_deg": 23.0})
    out["h 0.010"] = dataclasses.replace(BASE, params={**BASE.params, "h": 0.010})
    out["k added"] = dataclasses.replace(BASE, params={**BASE.params, "k": 500.0})
    out["h dropped"] = dataclasses.replace(BASE, params={"theta_deg": 21.0})
    src = dataclasses.replace(BASE, params={**BASE.params, "theta_deg": 20.0}).to_dict()
    cont = {"along": "theta_deg", "source": src, "params": {}}
    out["continued"] = dataclasses.replace(BASE, continuation=cont)
    out["continued, other source"] = dataclasses.replace(
        BASE, continuation={**cont, "source": {**src, "params": {**src["params"], "theta_deg": 19.0}}})
    out["continued, longer"] = dataclasses.replace(BASE, continuation={**cont, "params": {"duration": 1.5}})
    return out


def _distinct(keys: dict) -> None:
    by_key = {}
    for label, key in keys.items():
        by_key.setdefault(key, []).append(label)
    shared = [labels for labels in by_key.values() if len(labels) > 1]
    assert not shared, f"inputs with one key: {shared}"


def test_every_input_changes_both_keys(monkeypatch):
    """All (case variant x material variant) pairs: ~300 inputs, every DEM key and every case key
    distinct (and 12 hex digits: 48 bits, so that even this many never collide by chance). The DEM
    code's hash is held fixed (it hashes the source tree on every call; it is not the input varied)."""
    monkeypatch.setattr(campaign, "code_version", lambda root=None, only=None: "dem-code")
    specs, materials = _spec_variants(), _material_variants()
    assert len(materials) > 25
    contents = {name: m.to_dict() for name, m in materials.items()}
    dem, case = {}, {}
    for (s_name, spec), (m_name, content) in itertools.product(specs.items(), contents.items()):
        dem[(s_name, m_name)] = dem_key(spec, content)
        case[(s_name, m_name)] = case_key(spec, content, "code-a")
    _distinct(dem)
    _distinct(case)
    assert all(len(k) == 12 and int(k, 16) >= 0 for k in dem.values())
    # the code version reaches the case key
    assert case_key(BASE, contents["paper"], "code-b") != case["base", "paper"]


def test_what_does_not_change_a_result_does_not_change_the_key():
    """Ranks and the oversubscription switch are run settings, not inputs; nor is the order in which
    the parameters were given, or a material's file name (only its content counts)."""
    content = resolve_material("paper").to_dict()
    same = [dataclasses.replace(BASE, np=2), dataclasses.replace(BASE, allow_oversubscribe=True),
            dataclasses.replace(BASE, params={"h": 0.008, "theta_deg": 21.0}),
            dataclasses.replace(BASE, material="/somewhere/paper.toml")]
    for spec in same:
        assert dem_key(spec, content) == dem_key(BASE, content)
        assert case_key(spec, content, "c") == case_key(BASE, content, "c")


def test_a_sweeps_cases_get_distinct_directories(tmp_path):
    """A campaign sweeping angles, seeds, sizes and materials, with a tube sweep beside it: every
    case has its own case directory and its own DEM directory (none reuses another's)."""
    camp = campaign_from_dict({"campaign": {"name": "keys", "output": str(tmp_path / "out")},
                               "case": [{"scene": "inclined", "size": ["small", "demo"], "material": ["paper", "glass"],
                                         "seeds": [1, 2], "sweep": {"theta_deg": [20, 22, 24]}},
                                        {"scene": "tube", "size": "small", "sweep": {"k": [100.0, 500.0]}},
                                        {"scene": "inclined", "size": "small", "sweep": {"theta_deg": [21, 23]},
                                         "continuation": {"along": "theta_deg"}}]})
    cases = plan(camp)
    assert len(cases) == 2 * 2 * 2 * 3 + 2 + 2
    dirs = [d for _, _, d in cases]
    assert len(set(dirs)) == len(dirs)
    assert all(d == case_dir(camp, s, k) and d.parent == camp.output / "cases" for s, k, d in cases)
    dem_dirs = [dem_directory(s, tmp_path / "dem", resolve_material(s.material)) for s, _, _ in cases]
    assert len(set(dem_dirs)) == len(dem_dirs)


PREPARE = """# a preparation
units si
read_data data.txt
fix walls all wall/gran model hooke primitive type 1 zplane 0.0
run 1000
"""


def test_every_input_of_a_shared_preparation_changes_its_key(tmp_path):
    """The preparation key: its significant lines, the content of each file it reads, the ranks and
    the LIGGGHTS binary; not its comments and blank lines."""
    (tmp_path / "data.txt").write_text("3 atoms\n")
    binary = tmp_path / "liggghts"
    binary.write_text("#!/bin/sh\n")
    key = lambda text=PREPARE, ranks=2: preparation_key(text, tmp_path, ranks, str(binary))  # noqa: E731
    base = key()
    variants = {"a line": key(PREPARE.replace("run 1000", "run 2000")),
                "ranks": key(ranks=1),
                "a line added": key(PREPARE + "run 10\n")}
    (tmp_path / "data.txt").write_text("4 atoms\n")
    variants["the data file"] = key()
    (tmp_path / "data.txt").write_text("3 atoms\n")
    assert key() == base
    binary.write_text("#!/bin/sh\n# another build\n")
    variants["the binary"] = key()
    os.utime(binary, ns=(0, 0))
    variants["the binary's time"] = key()
    _distinct({"base": base, **variants})
    binary.write_text("#!/bin/sh\n")
    os.utime(binary, ns=(0, 0))
    base2 = key()
    assert key("# another comment\n\n" + PREPARE.replace("units si", "units si   # SI")) == base2
    assert Path(binary).exists()
