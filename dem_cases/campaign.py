"""Campaign files: parsing, up-front validation, sweep expansion, case keys, and the case directory.

A campaign file (TOML; commented example in ``dem_cases/campaigns/default.toml``)::

    [campaign]
    name = "default"            # optional; default: the file's stem
    output = "runs/default"     # optional; default: runs/<name> (relative to the working directory)
    np = 1                      # optional: MPI ranks per case (default 1)
    executor = "local"          # optional: local | dask
    scheduler = ""              # optional: dask scheduler address (executor = "dask")

    [[case]]
    scene = "inclined"          # shear_wave | tube | inclined | vibrating_bed
    material = ["paper", "glass"]   # a shipped name or a path; a list sweeps
    size = "demo"               # small | demo | paper
    seeds = [1, 2, 3]           # optional (default [1]): one case per seed
    np = 2                      # optional: overrides [campaign] np
    [case.params]               # optional: fixed scene parameters (`dcw dem --list`)
    depth = 0.01
    [case.sweep]                # optional: cartesian product of lists
    theta_deg = [21, 23, 25]

Everything is validated before anything runs (each expanded case builds its scene parameters), so
a typo fails in a second with the key named, not an hour into the campaign. Each expanded case is
keyed by a hash of its full input — scene, parameters, size, seed, the material's parsed content
and the code version of the packages it runs — so finished cases are reused and a changed input
reruns only what changed. Ranks per case are an input to the run but not to the physics, and are
left out of the key (say so: results across rank counts are not bit-identical, see README).
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from dem_cases.errors import DemInputError
from dem_cases.params import suggest

CAMPAIGN_KEYS = ("name", "output", "np", "executor", "scheduler")
CASE_KEYS = ("scene", "material", "size", "seeds", "np", "params", "sweep")
EXECUTORS = ("local", "dask")
#: Files whose content is the "code version" of a case (everything a case runs) ...
CODE_PACKAGES = ("dem_cases", "coarse", "continuum", "reports")
CODE_SUFFIXES = (".py", ".in", ".toml")
#: ... except what only presents finished results (the page) or schedules cases: changing those
#: must not invalidate stored cases.
CODE_EXCLUDED = ("reports/page.py", "reports/templates", "dem_cases/commands/report.py",
                 "dem_cases/commands/campaign.py", "dem_cases/campaigns",
                 "dem_cases/campaign.py", "dem_cases/campaign_runner.py", "dem_cases/cli.py")
#: The files a DEM run depends on: a change elsewhere (CG, fits, solvers, the page) reuses the store.
DEM_CODE = ("dem_cases/scenes", "dem_cases/templates", "dem_cases/runner.py", "dem_cases/store.py",
            "dem_cases/dumps.py", "dem_cases/liggghts_input.py", "dem_cases/steady.py", "dem_cases/params.py",
            "continuum/material.py", "continuum/forcelaw.py")
STATUS_FILE = "status.json"
SPEC_FILE = "case.json"
RECORD_FILE = "record.json"


@dataclass(frozen=True)
class CaseSpec:
    """One expanded case: everything needed to run it, and nothing else."""

    scene: str
    material: str
    size: str
    seed: int
    params: dict = field(default_factory=dict)
    np: int = 1

    def label(self) -> str:
        sweep = ",".join(f"{k}={v}" for k, v in sorted(self.params.items()))
        mat = Path(self.material).stem
        return f"{self.scene}[{mat},{self.size},seed={self.seed}{',' if sweep else ''}{sweep}]"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Campaign:
    name: str
    output: Path
    cases: tuple
    executor: str = "local"
    scheduler: str = ""
    source: str = ""


def _where(source, table):
    return f"{source}: {table}" if source else table


def _check_keys(table: dict, allowed, where: str):
    for key in table:
        if key not in allowed:
            raise DemInputError(f"{where}.{key}: unknown key{suggest(key, allowed)}; allowed: {', '.join(allowed)}")


def _positive_int(value, where):
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise DemInputError(f"{where} = {value!r}: must be a positive integer")
    return value


def load_campaign(path: str | Path, validate_params=None) -> Campaign:
    """Read, validate and expand a campaign file. ``validate_params(spec)`` checks a case (scene side)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise DemInputError(f"campaign file {path}: not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise DemInputError(f"campaign file {path}: cannot be read ({type(exc).__name__})") from None
    except tomllib.TOMLDecodeError as exc:
        raise DemInputError(f"campaign file {path}: malformed TOML ({exc})") from None
    return campaign_from_dict(data, source=str(path), default_name=path.stem, validate_params=validate_params)


def campaign_from_dict(data: dict, source: str = "", default_name: str = "campaign", validate_params=None) -> Campaign:
    _check_keys(data, ("campaign", "case"), _where(source, "campaign file"))
    head = data.get("campaign", {})
    if not isinstance(head, dict):
        raise DemInputError(f"{_where(source, 'campaign')}: must be a table")
    _check_keys(head, CAMPAIGN_KEYS, _where(source, "campaign"))
    name = head.get("name", default_name)
    if not isinstance(name, str) or not name or "/" in name:
        raise DemInputError(f"{_where(source, 'campaign.name')} = {name!r}: must be a non-empty name without '/'")
    output = Path(head.get("output", f"runs/{name}"))
    default_np = _positive_int(head.get("np", 1), _where(source, "campaign.np"))
    executor = head.get("executor", "local")
    if executor not in EXECUTORS:
        raise DemInputError(f"{_where(source, 'campaign.executor')} = {executor!r}: must be one of {', '.join(EXECUTORS)}")
    cases_raw = data.get("case")
    if not cases_raw:
        raise DemInputError(f"{_where(source, 'case')}: no [[case]] given; a campaign needs at least one case")
    if not isinstance(cases_raw, list):
        raise DemInputError(f"{_where(source, 'case')}: must be an array of tables ([[case]])")
    cases = []
    for index, raw in enumerate(cases_raw):
        cases += _expand(raw, f"{_where(source, 'case')}[{index}]", default_np)
    seen = {}
    for spec in cases:
        key = json.dumps(dataclasses.asdict(spec), sort_keys=True)
        if key in seen:
            raise DemInputError(f"duplicate case {spec.label()}: given by {seen[key]} and again; remove one")
        seen[key] = spec.label()
    if validate_params is not None:
        for spec in cases:
            try:
                validate_params(spec)
            except DemInputError as exc:
                raise DemInputError(f"{_where(source, 'case')} {spec.label()}: {exc}") from None
            except ValueError as exc:  # the material's or a leaf's input error
                raise DemInputError(f"{_where(source, 'case')} {spec.label()}: {exc}") from None
    return Campaign(name=name, output=output, cases=tuple(cases), executor=executor,
                    scheduler=str(head.get("scheduler", "")), source=source)


def _as_list(value, where):
    if isinstance(value, list):
        if not value:
            raise DemInputError(f"{where} = []: an empty sweep gives no case; give at least one value")
        return value
    return [value]


def _expand(raw, where, default_np) -> list[CaseSpec]:
    if not isinstance(raw, dict):
        raise DemInputError(f"{where}: must be a table")
    _check_keys(raw, CASE_KEYS, where)
    for key in ("scene", "size"):
        if key not in raw:
            raise DemInputError(f"{where}.{key}: missing key")
    scenes = _as_list(raw["scene"], f"{where}.scene")
    materials = _as_list(raw.get("material", "paper"), f"{where}.material")
    sizes = _as_list(raw["size"], f"{where}.size")
    seeds = _as_list(raw.get("seeds", [1]), f"{where}.seeds")
    for s in seeds:
        _positive_int(s, f"{where}.seeds")
    np_ = _positive_int(raw.get("np", default_np), f"{where}.np")
    params = raw.get("params", {})
    sweep = raw.get("sweep", {})
    for key, table in (("params", params), ("sweep", sweep)):
        if not isinstance(table, dict):
            raise DemInputError(f"{where}.{key}: must be a table")
    overlap = set(params) & set(sweep)
    if overlap:
        k = sorted(overlap)[0]
        raise DemInputError(f"{where}.sweep.{k}: also fixed in {where}.params; give it in one place")
    for forbidden in ("material", "seed"):
        if forbidden in params or forbidden in sweep:
            raise DemInputError(f"{where}: give {forbidden!r} as case.{'material' if forbidden == 'material' else 'seeds'}, "
                                f"not in params/sweep")
    sweep_keys = sorted(sweep)
    sweep_values = [_as_list(sweep[k], f"{where}.sweep.{k}") for k in sweep_keys]
    out = []
    for scene, material, size, seed, combo in itertools.product(scenes, materials, sizes, seeds,
                                                                 itertools.product(*sweep_values)):
        if not isinstance(material, str):
            raise DemInputError(f"{where}.material = {material!r}: must be a name or a path")
        p = dict(params)
        p.update(zip(sweep_keys, combo))
        out.append(CaseSpec(scene=str(scene), material=material, size=str(size), seed=int(seed), params=p, np=np_))
    return out


# -------------------------------------------------------------------------------------- keys
def code_version(root: Path | None = None, only=None) -> str:
    """Hash of the source a case runs (changes when any of it changes); ``only``: those paths alone."""
    root = root or Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for pkg in CODE_PACKAGES:
        for path in sorted((root / pkg).rglob("*")):
            rel = path.relative_to(root).as_posix()
            if (path.suffix in CODE_SUFFIXES and "__pycache__" not in path.parts
                    and not any(rel == e or rel.startswith(e + "/") for e in CODE_EXCLUDED)
                    and (only is None or any(rel == e or rel.startswith(e + "/") for e in only))):
                h.update(rel.encode())
                h.update(path.read_bytes())
    return h.hexdigest()[:16]


def dem_key(spec: "CaseSpec", material_content: dict) -> str:
    """Hash of what the DEM run of a case depends on: scene, parameters, size, seed, material, DEM code."""
    payload = {"scene": spec.scene, "size": spec.size, "seed": spec.seed, "params": spec.params,
               "material": material_content, "code": code_version(only=DEM_CODE)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:12]


def case_key(spec: CaseSpec, material_content: dict, code: str) -> str:
    """Hash of the case's full input; ranks (``np``) excluded (see module docstring)."""
    payload = {"scene": spec.scene, "size": spec.size, "seed": spec.seed, "params": spec.params,
               "material": material_content, "code": code}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:12]


def case_dir(campaign: Campaign, spec: CaseSpec, key: str) -> Path:
    return campaign.output / "cases" / f"{spec.scene}-{key}"


def read_status(directory: Path) -> dict | None:
    """The case's status.json, or None when absent or unreadable (a killed write is never half-read)."""
    try:
        return json.loads((directory / STATUS_FILE).read_text())
    except (FileNotFoundError, json.JSONDecodeError, NotADirectoryError):
        return None


def is_finished(directory: Path, key: str) -> bool:
    """Done, with its record present and its key matching: reuse it."""
    status = read_status(directory)
    return bool(status and status.get("state") == "done" and status.get("key") == key
                and (directory / RECORD_FILE).is_file())


def check_output_writable(output: Path):
    """Refuse an output that is a file or cannot be created/written, before anything is written."""
    probe = output
    while not probe.exists():
        probe = probe.parent
    if probe != output and not probe.is_dir():
        raise DemInputError(f"campaign.output = {str(output)!r}: {probe} is a file, not a directory")
    if output.exists() and not output.is_dir():
        raise DemInputError(f"campaign.output = {str(output)!r}: is a file, not a directory")
    if not os.access(probe, os.W_OK):
        raise DemInputError(f"campaign.output = {str(output)!r}: {probe} is not writable")
