"""Campaign files: parsing, up-front validation, sweep expansion, case keys, and the case directory.

A campaign file (TOML; commented example in ``dem_cases/campaigns/default.toml``)::

    [campaign]
    name = "default"            # optional; default: the file's stem (letters, digits, . _ -)
    output = "runs/default"     # optional; relative paths are relative to this file's directory;
                                # default: runs/<name> in the working directory
    np = 1                      # optional: MPI ranks per case (default 1; at most the cores)
    allow_oversubscribe = false # optional: allow np above the cores (up to 4 per core)
    max_cases = 1000            # optional: refuse a campaign that expands to more cases
    executor = "local"          # optional: local | dask
    scheduler = ""              # optional: dask scheduler address (executor = "dask")

    [[case]]
    scene = "inclined"          # shear_wave | tube | inclined | vibrating_bed
    material = ["paper", "glass"]   # a shipped name or a path (relative to this file); a list sweeps
    size = "demo"               # small | demo | paper
    seeds = [1, 2, 3]           # optional (default [1]): one case per seed
    np = 2                      # optional: overrides [campaign] np
    [case.params]               # optional: fixed scene parameters (`dcw dem --list`)
    depth = 0.01
    [case.sweep]                # optional: cartesian product of lists
    theta_deg = [21, 23, 25]
    [case.continuation]         # optional (inclined): each angle starts from the end state of the
    along = "theta_deg"         #   nearest lower one that ended steady instead of a poured bed
    params = {duration = 1.5}   #   what a continued production runs with instead (s)

Everything is validated before anything runs (each expanded case builds its scene parameters), so
a typo fails in a second with the key named, not an hour into the campaign; the number of cases is
counted before they are expanded, so a sweep of a million cases is refused at once. Two values of
a list that are equal as numbers (``[2, 2.0]``) are one case, given twice: refused. Each expanded case is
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
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from continuum import extensions
from continuum.errors import ContinuumInputError
from continuum.material import read_text_file
from dem_cases.atomic import LOCK_FILE, refuse_links
from dem_cases.errors import DemInputError
from dem_cases.params import suggest
from dem_cases.runner import check_ranks as check, sha256_file
from dem_cases.scenes import SCENES
from dem_cases.scenes.base import MATERIALS_DIR

CAMPAIGN_KEYS = ("name", "output", "np", "allow_oversubscribe", "max_cases", "executor", "scheduler")
#: Default limit on the number of cases of one campaign (campaign.max_cases or --max-cases raises it).
MAX_CASES = 1000
#: The most cases one campaign can hold, whatever the limit asked for: its plan is held in memory and
#: every case is validated before the first runs (measured ~10 KB and ~1 ms a case, so this is
#: ~1 GB and minutes); a larger study is several campaigns.
MAX_CASES_CEILING = 100_000
#: campaign.json of a campaign output directory written by the runner.
CAMPAIGN_FORMAT = "dcw-campaign 1"
#: Wall time (s) of the smallest case (size small: LIGGGHTS and analysis, measured 3-4 s on one
#: core): the lower bound in the message refusing too many cases.
SMALL_CASE_S = 3.0
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
#: a campaign name names a directory: well below the 255 bytes a file system allows a name
MAX_NAME_CHARS = 128
CASE_KEYS = ("scene", "material", "size", "seeds", "np", "params", "sweep", "continuation")
CONTINUATION_KEYS = ("along", "params")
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
            "dem_cases/packing.py", "dem_cases/timestep.py", "dem_cases/conversion.py", "continuum/material.py",
            "continuum/forcelaw.py", "continuum/laws")
STATUS_FILE = "status.json"
SPEC_FILE = "case.json"
RECORD_FILE = "record.json"
ERROR_FILE = "error.txt"
#: What a campaign keeps in its output directory, and in each case directory: never a symbolic link.
OWN_NAMES = ("campaign.json", LOCK_FILE, "cases", "dem", "prepared", "report", "analyses")
CASE_NAMES = (SPEC_FILE, STATUS_FILE, RECORD_FILE, ERROR_FILE)


@dataclass(frozen=True)
class CaseSpec:
    """One expanded case: everything needed to run it, and nothing else."""

    scene: str
    material: str
    size: str
    seed: int
    params: dict = field(default_factory=dict)
    np: int = 1
    allow_oversubscribe: bool = False  # ranks above the cores; a run setting, not in any key
    #: {"along": swept parameter, "source": the spec (as a dict) of the case one step lower along it,
    #: "params": what a continued production runs with instead}: start from the source's steady end
    #: state (see :func:`_chain`); None: from the scene's own preparation
    continuation: dict | None = None

    def label(self) -> str:
        sweep = ",".join(f"{k}={v}" for k, v in sorted(self.params.items()))
        mat = Path(self.material).stem
        cont = ""
        if self.continuation:
            along = self.continuation["along"]
            instead = ",".join(f"{k}={v}" for k, v in sorted(self.continuation["params"].items()))
            cont = f",from {along}={self.continuation['source']['params'][along]}{f' ({instead})' if instead else ''}"
        return f"{self.scene}[{mat},{self.size},seed={self.seed}{',' if sweep else ''}{sweep}{cont}]"

    def source(self) -> "CaseSpec | None":
        """The case this one continues (None: it prepares its own start)."""
        return None if not self.continuation else CaseSpec(**self.continuation["source"])

    def continued_params(self) -> dict:
        """The parameters of the production when it does continue its source."""
        return {**self.params, **(self.continuation or {}).get("params", {})}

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
    allow_oversubscribe: bool = False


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


def load_campaign(path: str | Path, validate_params=None, max_cases: int | None = None) -> Campaign:
    """Read, validate and expand a campaign file. ``validate_params(spec)`` checks a case (scene side).

    Relative paths in the file (``output``, material files) are relative to the file's directory.
    ``max_cases`` overrides ``campaign.max_cases``.
    """
    path = Path(path)
    try:
        data = tomllib.loads(read_text_file(path, "campaign file"))
    except ContinuumInputError as exc:  # not a regular file, too large, not UTF-8, unreadable
        raise DemInputError(str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise DemInputError(f"campaign file {path}: malformed TOML ({exc})") from None
    return campaign_from_dict(data, source=str(path), default_name=path.stem, validate_params=validate_params,
                              base_dir=Path(os.path.abspath(path.parent)), max_cases=max_cases)


def campaign_from_dict(data: dict, source: str = "", default_name: str = "campaign", validate_params=None,
                       base_dir: Path | None = None, max_cases: int | None = None) -> Campaign:
    """Validate and expand a parsed campaign; relative paths resolve against ``base_dir`` (if given)."""
    _check_keys(data, ("campaign", "case"), _where(source, "campaign file"))
    head = data.get("campaign", {})
    if not isinstance(head, dict):
        raise DemInputError(f"{_where(source, 'campaign')}: must be a table")
    _check_keys(head, CAMPAIGN_KEYS, _where(source, "campaign"))
    # a name taken from the file's stem is made safe; one given in the file must be safe as it is
    name = head["name"] if "name" in head else (re.sub(r"[^A-Za-z0-9._-]", "_", default_name).lstrip("._-")
                                                 or "campaign")
    if not isinstance(name, str) or not _NAME.match(name) or len(name) > MAX_NAME_CHARS:
        raise DemInputError(f"{_where(source, 'campaign.name')} = {name!r}: must be a name of letters, digits, "
                            f"'.', '_' and '-' that starts with a letter or digit, at most {MAX_NAME_CHARS} characters (it names "
                            f"runs/<name>)")
    output = _output_path(head, name, source, base_dir)
    default_np = _positive_int(head.get("np", 1), _where(source, "campaign.np"))
    allow = head.get("allow_oversubscribe", False)
    if not isinstance(allow, bool):
        raise DemInputError(f"{_where(source, 'campaign.allow_oversubscribe')} = {allow!r}: must be true or false")
    limit = max_cases if max_cases is not None else _positive_int(head.get("max_cases", MAX_CASES),
                                                                  _where(source, "campaign.max_cases"))
    if limit > MAX_CASES_CEILING:
        where = "--max-cases" if max_cases is not None else _where(source, "campaign.max_cases")
        raise DemInputError(f"{where} = {limit:,}: above the most one campaign holds ({MAX_CASES_CEILING:,}; its "
                            f"plan is kept in memory and checked before the first case runs); split the study "
                            f"into campaigns")
    executor = head.get("executor", "local")
    if executor not in EXECUTORS:
        raise DemInputError(f"{_where(source, 'campaign.executor')} = {executor!r}: must be one of {', '.join(EXECUTORS)}")
    scheduler = head.get("scheduler", "")
    if not isinstance(scheduler, str):
        raise DemInputError(f"{_where(source, 'campaign.scheduler')} = {scheduler!r}: must be an address string "
                            f"(tcp://host:8786)")
    cases_raw = data.get("case")
    if not cases_raw:
        raise DemInputError(f"{_where(source, 'case')}: no [[case]] given; a campaign needs at least one case")
    if not isinstance(cases_raw, list):
        raise DemInputError(f"{_where(source, 'case')}: must be an array of tables ([[case]])")
    _check_size(cases_raw, _where(source, "case"), limit)
    cases = []
    for index, raw in enumerate(cases_raw):
        cases += _expand(raw, f"{_where(source, 'case')}[{index}]", default_np, base_dir, allow)
    seen = {}
    for spec in cases:
        key = json.dumps(_canonical(dataclasses.asdict(spec)), sort_keys=True)
        if key in seen:
            raise DemInputError(f"duplicate case {spec.label()}: given by {seen[key]} and again; remove one")
        seen[key] = spec.label()
    if validate_params is not None:
        # seconds for thousands of cases: say what it is doing, on a terminal only
        bar = tqdm(cases, desc="checking cases", unit="case", file=sys.stderr, leave=False,
                   disable=len(cases) < 2000 or not sys.stderr.isatty())
        for spec in bar:
            try:
                validate_params(spec)
            except DemInputError as exc:
                raise DemInputError(f"{_where(source, 'case')} {spec.label()}: {exc}") from None
            except ValueError as exc:  # the material's or a leaf's input error
                raise DemInputError(f"{_where(source, 'case')} {spec.label()}: {exc}") from None
    return Campaign(name=name, output=output, cases=tuple(cases), executor=executor,
                    scheduler=scheduler, source=source, allow_oversubscribe=allow)


def _output_path(head: dict, name: str, source: str, base_dir: Path | None) -> Path:
    if "output" not in head:
        return Path("runs") / name  # not a path of the file's: the working directory's runs/
    output = head["output"]
    where = _where(source, "campaign.output")
    if not isinstance(output, str):
        raise DemInputError(f"{where} = {output!r}: must be a directory path (a string)")
    if not output.strip() or "\0" in output:
        raise DemInputError(f"{where} = {output!r}: must be a non-empty directory path (it would write into "
                            f"the current directory)")
    path = Path(output).expanduser()
    return path if path.is_absolute() or base_dir is None else Path(base_dir) / path


def _canonical(value):
    """``value`` with numbers as floats (2 and 2.0 are one value), for comparing cases."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return value


def _as_list(value, where):
    if isinstance(value, list):
        if not value:
            raise DemInputError(f"{where} = []: an empty sweep gives no case; give at least one value")
        seen = {}
        for v in value:
            c = json.dumps(_canonical(v), sort_keys=True, default=str)
            if c in seen:
                raise DemInputError(f"{where} = {value!r}: {seen[c]!r} and {v!r} are the same value (one case, "
                                    f"given twice); remove one")
            seen[c] = v
        return value
    return [value]


def _count(raw) -> int:
    """Cases a [[case]] table expands to (product of its list lengths), without expanding it."""
    if not isinstance(raw, dict):
        return 1
    n = 1
    lists = [raw.get(k) for k in ("scene", "material", "size", "seeds")]
    sweep = raw.get("sweep")
    if isinstance(sweep, dict):
        lists += list(sweep.values())
    for v in lists:
        if isinstance(v, list):
            n *= len(v)
    return n


def _check_size(cases_raw: list, where: str, limit: int):
    counts = [_count(raw) for raw in cases_raw]
    total = sum(counts)
    if total > limit:
        biggest = max(range(len(counts)), key=counts.__getitem__)
        raise DemInputError(
            f"{where}: the campaign expands to {total:,} cases ({where}[{biggest}] alone to {counts[biggest]:,}), "
            f"above the limit of {limit:,}; at seconds to hours each that is at least {_duration(total)} of "
            f"runs — shrink the sweep, or " + ("raise the limit with campaign.max_cases or --max-cases"
                                              if total <= MAX_CASES_CEILING else
                                              f"split it (one campaign holds at most {MAX_CASES_CEILING:,})"))


def _duration(n_cases: int) -> str:
    seconds = n_cases * SMALL_CASE_S
    for unit, s in (("days", 86400), ("hours", 3600), ("minutes", 60)):
        if seconds >= s:
            return f"{seconds / s:.3g} {unit}"
    return f"{seconds:.3g} s"


def _material_path(material: str, base_dir: Path | None) -> str:
    """A material given as a relative path resolves against the campaign file's directory."""
    p = Path(material).expanduser()
    if base_dir is None or p.is_absolute() or (not p.suffix and (MATERIALS_DIR / f"{material}.toml").exists()):
        return material if not p.is_absolute() else str(p)
    return str(Path(base_dir) / p)


def _expand(raw, where, default_np, base_dir=None, allow_oversubscribe=False) -> list[CaseSpec]:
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
    for material in materials:
        if not isinstance(material, str) or not material.strip():
            raise DemInputError(f"{where}.material = {material!r}: must be a name or a path")
    materials = [_material_path(m, base_dir) for m in materials]
    sweep_keys = sorted(sweep)
    sweep_values = [_as_list(sweep[k], f"{where}.sweep.{k}") for k in sweep_keys]
    out = []
    for scene, material, size, seed, combo in itertools.product(scenes, materials, sizes, seeds,
                                                                 itertools.product(*sweep_values)):
        p = dict(params)
        p.update(zip(sweep_keys, combo))
        out.append(CaseSpec(scene=str(scene), material=material, size=str(size), seed=int(seed), params=p, np=np_,
                            allow_oversubscribe=allow_oversubscribe))
    if "continuation" in raw:
        out = _chain(out, raw["continuation"], sweep, params, f"{where}.continuation")
    return out


def _chain(specs: list, table, sweep: dict, params: dict, where: str) -> list:
    """The cases of a sweep chained along one swept parameter, upwards: each case after the lowest
    value continues the case one value lower (the same in everything else) from its end state.

    Upwards only: an inclination sweep climbs from a flowing state to a faster one. A step
    downwards would end near the angle at which a poured bed stops, where a flowing layer keeps
    flowing and the continued case is not the experiment a poured bed is (hysteresis). Where the
    case starts is decided when it runs (``dem_cases.pipeline.continuation_start``): from the
    nearest run below it in the chain that ended steady, else from its own preparation.
    """
    if not isinstance(table, dict):
        raise DemInputError(f"{where}: must be a table (along = \"theta_deg\", params = {{duration = 1.0}})")
    _check_keys(table, CONTINUATION_KEYS, where)
    along = table.get("along")
    if along not in sweep:
        raise DemInputError(f"{where}.along = {along!r}: must be a parameter of the sweep "
                            f"({', '.join(sorted(sweep)) or 'none swept'})")
    values = _as_list(sweep[along], f"{where.rsplit('.', 1)[0]}.sweep.{along}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise DemInputError(f"{where}.along = {along!r}: its sweep values {values!r} must be numbers (the "
                            f"cases continue upwards)")
    cont_params = table.get("params", {})
    if not isinstance(cont_params, dict):
        raise DemInputError(f"{where}.params: must be a table of scene parameters (e.g. duration = 1.0)")
    if along in cont_params:
        raise DemInputError(f"{where}.params.{along}: the parameter continued along; it is set by the sweep")
    chains: dict = {}
    for spec in specs:
        rest = {k: v for k, v in spec.params.items() if k != along}
        chains.setdefault(json.dumps(_canonical([spec.scene, spec.material, spec.size, spec.seed, rest]),
                                     sort_keys=True), []).append(spec)
    chained = {}  # id of an expanded case -> the case with its continuation
    for chain in chains.values():
        previous = None
        for spec in sorted(chain, key=lambda c: c.params[along]):
            new = spec if previous is None else dataclasses.replace(
                spec, continuation={"along": along, "source": previous.to_dict(), "params": dict(cont_params)})
            chained[id(spec)] = previous = new
    return [chained[id(s)] for s in specs]


def check_ranks(campaign: Campaign):
    """Refuse, before anything runs, a case's ``np`` above this machine's cores (local executor)."""
    for spec in campaign.cases:
        check(spec.np, spec.allow_oversubscribe, key=f"{_where(campaign.source, 'np')} of {spec.label()}")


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
    for path in _plugin_files():  # a plug-in scene's code keys its runs as the shipped code does
        h.update(str(path).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _plugin_files() -> list[Path]:
    """The plug-in modules (``continuum.extensions``) and the templates of their scenes."""
    templates = [Path(s.template_file).resolve() for s in SCENES.values() if getattr(s, "template_file", None)]
    return sorted(set(extensions.source_files()) | set(templates))


def _continuation_payload(spec: CaseSpec, material_content: dict) -> dict:
    """A continued case's run depends on its source's (and so on down the chain): its DEM key."""
    if not spec.continuation:
        return {}
    return {"continues": dem_key(spec.source(), material_content), "continued_params": spec.continuation["params"]}


def dem_key(spec: "CaseSpec", material_content: dict) -> str:
    """Hash of what the DEM run of a case depends on: scene, parameters, size, seed, material, DEM code,
    and for a continued case the DEM run it continues."""
    payload = {"scene": spec.scene, "size": spec.size, "seed": spec.seed, "params": spec.params,
               "material": material_content, "code": code_version(only=DEM_CODE),
               **_continuation_payload(spec, material_content)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:12]


def case_key(spec: CaseSpec, material_content: dict, code: str) -> str:
    """Hash of the case's full input; ranks (``np``) excluded (see module docstring)."""
    payload = {"scene": spec.scene, "size": spec.size, "seed": spec.seed, "params": spec.params,
               "material": material_content, "code": code, **_continuation_payload(spec, material_content)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:12]


def case_dir(campaign: Campaign, spec: CaseSpec, key: str) -> Path:
    return campaign.output / "cases" / f"{spec.scene}-{key}"


def read_status(directory: Path) -> dict | None:
    """The case's status.json, or None when absent or unreadable (a killed write is never half-read)."""
    try:
        data = json.loads((directory / STATUS_FILE).read_text())
    except (FileNotFoundError, json.JSONDecodeError, NotADirectoryError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None


def reuse_check(directory: Path, key: str) -> tuple[bool, str | None]:
    """(reusable, why not) for a case directory: done, same key, and every file whole.

    A done status lists the SHA-256 of every file the case wrote and of the DEM store it read
    (``checksums``, paths relative to the case directory); a file that is missing or no longer
    matches makes the case damaged — the reason is returned and the case is run again. A case that
    is not done (never run, running when killed, failed) gives (False, None).
    """
    status = read_status(directory)
    if not (status and status.get("state") == "done" and status.get("key") == key):
        return False, None
    sums = status.get("checksums")
    if not isinstance(sums, dict) or RECORD_FILE not in sums:
        return False, "no checksums recorded (finished by an earlier version)"
    for rel, digest in sorted(sums.items()):
        path = directory / rel
        if not path.is_file():
            return False, f"{rel} is missing"
        if sha256_file(path) != digest:
            return False, f"{rel} does not match the checksum recorded when it was written (damaged)"
    return True, None


def is_campaign_output(output: Path) -> bool:
    """Does ``output`` hold the campaign.json of a campaign run (ours, any campaign)?"""
    try:
        data = json.loads((Path(output) / "campaign.json").read_text())
    except (OSError, ValueError):
        return False
    # earlier versions wrote no "format": their campaign.json has a name and a list of cases
    return isinstance(data, dict) and (data.get("format") == CAMPAIGN_FORMAT or
                                       ("format" not in data and "name" in data and isinstance(data.get("cases"), list)))


def damaged_campaign_json(output: Path) -> str | None:
    """Why ``output/campaign.json`` is there but cannot be read at all ("empty", "truncated or not
    JSON", "not UTF-8"), when everything else in ``output`` is a campaign's own (None otherwise, and
    for a whole JSON file that is not a campaign's: that one is foreign): a campaign output whose
    index was damaged, not a directory of someone else's."""
    path = Path(output) / "campaign.json"
    if not path.is_file() or path.is_symlink() or is_campaign_output(output):
        return None
    if any(p.name not in OWN_NAMES for p in Path(output).iterdir()):
        return None
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        return "not UTF-8 text"
    except OSError as exc:
        return exc.strerror or "unreadable"
    if not text.strip():
        return "empty"
    try:
        json.loads(text)
    except ValueError:
        return "truncated or not JSON"
    return None  # whole JSON of someone else's: foreign, not damaged


def check_output_writable(output: Path):
    """Refuse an output that is a file, cannot be created/written, or is a directory of someone else's.

    An existing output directory must be empty or a campaign output (``campaign.json`` of ours): a
    campaign never writes into a directory that holds files it did not make (e.g. ``output = "."``).
    """
    probe = output
    while not probe.exists():
        probe = probe.parent
    if probe != output and not probe.is_dir():
        raise DemInputError(f"campaign.output = {str(output)!r}: {probe} is a file, not a directory")
    if output.exists() and not output.is_dir():
        raise DemInputError(f"campaign.output = {str(output)!r}: is a file, not a directory")
    if not os.access(probe, os.W_OK):
        raise DemInputError(f"campaign.output = {str(output)!r}: {probe} is not writable")
    if output.is_dir():
        refuse_links(output, OWN_NAMES, "campaign.output =")
    # a damaged campaign.json beside the campaign's own files only: the run rewrites it, and every
    # case is checked against its own checksums as on any rerun
    if output.is_dir() and not is_campaign_output(output) and damaged_campaign_json(output) is None:
        entries = sorted(p.name for p in output.iterdir() if p.name != LOCK_FILE)
        if entries:
            shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
            raise DemInputError(f"campaign.output = {str(output)!r}: an existing directory that is not a campaign "
                                f"output (it holds {shown}; no campaign.json); nothing was changed — choose a new "
                                f"or empty directory")
