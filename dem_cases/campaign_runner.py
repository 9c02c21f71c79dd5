"""Run a campaign: reuse finished cases, run the rest on an executor, record failures, build the report.

A case runs in its own directory ``<output>/cases/<scene>-<key>/``: ``case.json`` (its spec and key),
``status.json`` (running / done / failed, with the error and the stage timings), the stores it made
and ``record.json`` (the comparison record the report reads). Every file is written atomically, so a
campaign killed at any moment leaves only whole files: on resume a case is reused if and only if its
status says done with the same key and its record exists; anything else is run again from scratch.
A failed case is recorded with its one-line error and the campaign goes on.

Executors: ``local`` — a process pool of ``cores // ranks`` workers (each case may use several MPI
ranks), one case at a time when only one fits; ``dask`` — a ``distributed.Client`` connected to
``scheduler`` (or a given client), running the same case function.
"""
from __future__ import annotations

import json
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from dem_cases.atomic import write_text_atomic
from dem_cases.campaign import (RECORD_FILE, SPEC_FILE, STATUS_FILE, Campaign, CaseSpec, case_dir, case_key,
                                check_output_writable, code_version, is_finished, read_status)
from dem_cases.errors import DemInputError

CAMPAIGN_FILE = "campaign.json"


def _remove_partials(directory: Path) -> None:
    """Delete the temporaries (``.NAME.*.partial``, see ``dem_cases.atomic``) a killed writer left."""
    for p in directory.rglob(".*.partial"):
        if p.is_file():
            p.unlink(missing_ok=True)


def _write_json(path: Path, obj) -> None:
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True, default=str))


def _material_content(material: str) -> dict:
    from dem_cases.scenes.base import resolve_material
    return resolve_material(material).to_dict()


def plan(campaign: Campaign) -> list[tuple[CaseSpec, str, Path]]:
    """(spec, key, directory) of every case, in campaign order."""
    code = code_version()
    out = []
    for spec in campaign.cases:
        key = case_key(spec, _material_content(spec.material), code)
        out.append((spec, key, case_dir(campaign, spec, key)))
    return out


def execute_case(spec_dict: dict, directory: str, key: str, progress: bool = False) -> dict:
    """Run one case in ``directory``; never raises for a case failure — returns its status dict.

    This is the function every executor runs (a plain top-level function, so it pickles).
    """
    from dem_cases.pipeline import run_case

    spec = CaseSpec(**spec_dict)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    _remove_partials(directory)  # a killed earlier attempt's temporaries: this case reruns from scratch
    _write_json(directory / SPEC_FILE, {"spec": spec.to_dict(), "key": key})
    status = {"state": "running", "key": key, "label": spec.label(), "started": time.time(), "pid": os.getpid()}
    _write_json(directory / STATUS_FILE, status)
    t0 = time.perf_counter()
    try:
        record = run_case(spec, directory, progress=progress)
        record.setdefault("wall_time_s", {})["total"] = time.perf_counter() - t0
        _write_json(directory / RECORD_FILE, record)
        status.update(state="done", wall_time_s=record["wall_time_s"])
    except Exception as exc:  # a failed case is data, the campaign goes on
        (directory / "error.txt").write_text(traceback.format_exc())
        message = " ".join(str(exc).split()) or type(exc).__name__
        status.update(state="failed", error=f"{type(exc).__name__}: {message}",
                      wall_time_s={"total": time.perf_counter() - t0})
    status["finished"] = time.time()
    _write_json(directory / STATUS_FILE, status)
    return status


def run_campaign(campaign: Campaign, executor: str | None = None, scheduler: str | None = None,
                 client=None, cores: int | None = None, progress: bool = True, build_report: bool = True) -> dict:
    """Run every unfinished case, then write the report. Returns the campaign summary dict."""
    check_output_writable(campaign.output)
    executor = executor or campaign.executor
    cases = plan(campaign)
    campaign.output.mkdir(parents=True, exist_ok=True)
    _write_json(campaign.output / CAMPAIGN_FILE, {
        "name": campaign.name, "source": campaign.source, "executor": executor,
        "cases": [{"spec": s.to_dict(), "key": k, "dir": str(d.relative_to(campaign.output))} for s, k, d in cases]})
    todo = [(s, k, d) for s, k, d in cases if not is_finished(d, k)]
    reused = len(cases) - len(todo)
    say = print if progress else (lambda *a, **k: None)
    say(f"campaign {campaign.name}: {len(cases)} cases, {reused} reused, {len(todo)} to run ({executor})", flush=True)
    t0 = time.perf_counter()
    if todo:
        if executor == "dask":
            _run_dask(todo, scheduler or campaign.scheduler, client, say)
        else:
            _run_local(todo, cores or os.cpu_count() or 1, say)
    statuses = {k: read_status(d) or {"state": "missing"} for _, k, d in cases}
    summary = {
        "campaign": campaign.name,
        "n_cases": len(cases),
        "done": sum(1 for s in statuses.values() if s.get("state") == "done"),
        "failed": sum(1 for s in statuses.values() if s.get("state") == "failed"),
        "reused": reused,
        "wall_time_s": time.perf_counter() - t0,
        "cases": [{"label": s.label(), "key": k, "state": statuses[k].get("state"), "error": statuses[k].get("error")}
                  for s, k, _ in cases],
    }
    for row in summary["cases"]:
        if row["state"] == "failed":
            say(f"  failed: {row['label']}: {row['error']}", flush=True)
    if build_report:
        from reports.page import build_report as build
        if (campaign.output / "report").is_dir():
            _remove_partials(campaign.output / "report")
        paths = build(campaign.output)
        summary.update({k: str(v) for k, v in paths.items()})
    return summary


def _run_local(todo, cores: int, say):
    ranks = max(s.np for s, _, _ in todo)
    workers = max(1, min(len(todo), cores // ranks))
    if workers == 1:
        for n, (s, k, d) in enumerate(todo, 1):
            say(f"[{n}/{len(todo)}] {s.label()}", flush=True)
            st = execute_case(s.to_dict(), str(d), k, progress=say is print)
            say(f"[{n}/{len(todo)}] {s.label()}: {st['state']} ({st['wall_time_s']['total']:.1f} s)", flush=True)
        return
    with ProcessPoolExecutor(max_workers=workers, initializer=_pool_worker_init) as pool:
        futures = {pool.submit(execute_case, s.to_dict(), str(d), k): s for s, k, d in todo}
        for n, fut in enumerate(as_completed(futures), 1):
            st = fut.result()
            say(f"[{n}/{len(todo)}] {futures[fut].label()}: {st['state']} ({st['wall_time_s']['total']:.1f} s)", flush=True)


def _pool_worker_init():
    """A pool worker dies with the campaign (SIGKILL included), and its LIGGGHTS with it (runner)."""
    import signal

    from dem_cases.runner import _die_with_parent
    _die_with_parent(signal.SIGKILL)


def _run_dask(todo, scheduler: str, client, say):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - the test extra installs it
        raise DemInputError("executor = 'dask' needs the dask extra: pip install -e '.[dask]'") from None
    own = client is None
    if own:
        if not scheduler:
            raise DemInputError("executor = 'dask': give --scheduler ADDRESS (or campaign.scheduler)")
        client = Client(scheduler)
    try:
        futures = client.map(execute_case, [s.to_dict() for s, _, _ in todo], [str(d) for _, _, d in todo],
                             [k for _, k, _ in todo], pure=False)
        for n, (fut, (s, _, _)) in enumerate(zip(futures, todo), 1):
            st = fut.result()
            say(f"[{n}/{len(todo)}] {s.label()}: {st['state']}", flush=True)
    finally:
        if own:
            client.close()
