"""Run a campaign: reuse finished cases, run the rest on an executor, record failures, build the report.

A case runs in its own directory ``<output>/cases/<scene>-<key>/``: ``case.json`` (its spec and key),
``status.json`` (running / done / failed, with the error, the stage timings and the SHA-256 of every
file it wrote and of the DEM store it read), the stores it made and ``record.json`` (the comparison
record the report reads). Every file is written atomically, so a campaign killed at any moment
leaves only whole files: on resume a case is reused if and only if its status says done with the
same key and every checksum still matches (``campaign.reuse_check``); a damaged case (and its
damaged DEM store) is run again, and the summary lists it under ``rerun_damaged``. A failed case is
recorded with its one-line error and the campaign goes on.

One campaign at a time per output directory: ``run_campaign`` holds ``<output>/.dcw.lock``
(``atomic.directory_lock``); a second process is refused with the holder's pid, host and start time.

Executors: ``local`` — ``cores // ranks`` worker processes, one fresh process per case (a worker
killed by a signal fails its case only: the others finish and the page is written), or the cases
one after the other in this process when only one fits; ``dask`` — a ``distributed.Client``
connected to ``scheduler`` (or a given client), running the same case function (a lost worker's
case is run again by the scheduler on another worker).
"""
from __future__ import annotations

import functools
import json
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
import traceback
from pathlib import Path

from dem_cases.atomic import directory_lock, refuse_links, remove_stale_partials, sha256_file, write_text_atomic
from dem_cases.campaign import (CAMPAIGN_FORMAT, CASE_NAMES, Campaign, CaseSpec, ERROR_FILE, RECORD_FILE, SPEC_FILE,
                                STATUS_FILE, case_dir, case_key, check_output_writable, check_ranks, code_version,
                                read_status, reuse_check)
from dem_cases.errors import DemInputError, Terminated
from dem_cases.mu_of_i import ANALYSIS_FILE as MU_OF_I_FILE, campaign_analysis
from dem_cases.pipeline import dem_directory, run_case
from dem_cases.runner import _die_with_parent, mark_not_complete, read_case_status, verify_store
from dem_cases.scenes import get_scene
from dem_cases.scenes.base import resolve_material

CAMPAIGN_FILE = "campaign.json"
CASE_FORMAT = "dcw-campaign-case 1"
#: Files of a case directory that are not results (not checksummed).
_NOT_RESULTS = (STATUS_FILE, ERROR_FILE)


def _write_json(path: Path, obj) -> None:
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True, default=str))


def _material_content(material: str) -> dict:
    return resolve_material(material).to_dict()


def plan(campaign: Campaign) -> list[tuple[CaseSpec, str, Path]]:
    """(spec, key, directory) of every case, in campaign order. Two specs with one key (a material
    given by name and by path, two files of the same content, cases that differ in ranks only) are
    one case in one directory: refused, naming both, before anything runs."""
    code = code_version()
    out, seen = [], {}
    for spec in campaign.cases:
        key = case_key(spec, _material_content(spec.material), code)
        if key in seen:
            raise DemInputError(f"case {spec.label()} is the case {seen[key]} again (the same scene, size, seed, "
                                f"parameters and material content; ranks do not make a case): give it once")
        seen[key] = spec.label()
        out.append((spec, key, case_dir(campaign, spec, key)))
    return out


def _checksums(directory: Path, record: dict) -> dict:
    """SHA-256 of every result file of the case and of the DEM store it read (paths relative to it)."""
    sums = {}
    for path in sorted(directory.rglob("*")):
        if path.is_file() and path.name not in _NOT_RESULTS and not path.name.startswith("."):
            sums[path.relative_to(directory).as_posix()] = sha256_file(path)
    store = (record.get("dem_store") or {}).get("path")
    if store and Path(store).is_file():
        sums[os.path.relpath(store, directory)] = sha256_file(Path(store))
    return sums


def campaign_dem_root(case_dir: Path) -> Path:
    """Where a campaign keeps its DEM runs: ``<output>/dem``, beside ``<output>/cases/<case>``, so that
    cases differing only in their analysis share one run."""
    return Path(case_dir).parent.parent / "dem"


def campaign_prepared_root(case_dir: Path) -> Path:
    """Where a campaign shares its DEM preparations: ``<output>/prepared``
    (:mod:`dem_cases.prepared_states`), so that cases differing only after the preparation run it once."""
    return Path(case_dir).parent.parent / "prepared"


def execute_case(spec_dict: dict, directory: str, key: str, progress: bool = False,
                 rerun_reason: str | None = None, after=None) -> dict:
    """Run one case in ``directory``; never raises for a case failure — returns its status dict.

    This is the function every executor runs (a plain top-level function, so it pickles).
    ``rerun_reason``: why a finished case is run again (it was damaged), kept in its status.
    ``after``: not used; the status of the case this one continues, which a dask scheduler hands
    over once that case is done (the dependency orders them).
    """
    spec = CaseSpec(**spec_dict)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    remove_stale_partials(directory)  # a killed earlier attempt's temporaries: this case reruns from scratch
    _write_json(directory / SPEC_FILE, {"format": CASE_FORMAT, "spec": spec.to_dict(), "key": key})
    status = {"format": CASE_FORMAT, "state": "running", "key": key, "label": spec.label(), "started": time.time(),
              "pid": os.getpid()}
    if rerun_reason:
        status["rerun_reason"] = rerun_reason
    _write_json(directory / STATUS_FILE, status)
    t0 = time.perf_counter()
    try:
        record = run_case(spec, directory, progress=progress, dem_root=campaign_dem_root(directory),
                          prepared_root=campaign_prepared_root(directory))
        record.setdefault("wall_time_s", {})["total"] = time.perf_counter() - t0
        _write_json(directory / RECORD_FILE, record)
        status.update(state="done", wall_time_s=record["wall_time_s"], checksums=_checksums(directory, record))
    except Exception as exc:  # a failed case is data, the campaign goes on
        write_text_atomic(directory / ERROR_FILE, traceback.format_exc())
        message = " ".join(str(exc).split()) or type(exc).__name__
        status.update(state="failed", error=f"{type(exc).__name__}: {message}",
                      wall_time_s={"total": time.perf_counter() - t0})
    status["finished"] = time.time()
    _write_json(directory / STATUS_FILE, status)
    return status


def run_campaign(campaign: Campaign, executor: str | None = None, scheduler: str | None = None,
                 client=None, cores: int | None = None, progress: bool = True, build_report: bool = True) -> dict:
    """Run every unfinished case, then write the report. Returns the campaign summary dict.

    Holds the output directory's lock throughout: a second campaign on it is refused (exit 2).
    """
    executor = executor or campaign.executor
    check_output_writable(campaign.output)
    if executor == "local":
        check_ranks(campaign)
    cases = plan(campaign)
    own_client = executor == "dask" and client is None
    if own_client:  # connect before anything is written: an unreachable scheduler leaves no trace
        client = _connect(scheduler or campaign.scheduler)
    try:
        campaign.output.mkdir(parents=True, exist_ok=True)
        with directory_lock(campaign.output, "campaign", key="campaign.output"):
            remove_stale_partials(campaign.output)  # of writers killed in an earlier run (this host)
            return _run_locked(campaign, executor, client, cores, progress, build_report, cases)
    finally:
        if own_client:
            client.close()


def _run_locked(campaign, executor, client, cores, progress, build_report, cases) -> dict:
    check_output_writable(campaign.output)  # (again, now that no one else writes it)
    for _, _, d in cases:  # before anything is written: no case writes through a link
        refuse_links(d.parent, (d.name,), "campaign.output =")
        if d.is_dir():
            refuse_links(d, CASE_NAMES, "campaign.output =")
    _write_json(campaign.output / CAMPAIGN_FILE, {
        "format": CAMPAIGN_FORMAT, "name": campaign.name, "source": campaign.source, "executor": executor,
        "cases": [{"spec": s.to_dict(), "key": k, "dir": str(d.relative_to(campaign.output))} for s, k, d in cases]})
    todo, damaged = [], {}
    for s, k, d in cases:
        ok, why = reuse_check(d, k)
        if not ok:
            todo.append((s, k, d))
            if why:
                damaged[k] = why
    damaged.update(_invalidate_damaged_dem(todo, damaged))
    reused = len(cases) - len(todo)
    say = print if progress else (lambda *a, **k: None)
    say(f"campaign {campaign.name}: {len(cases)} cases, {reused} reused, {len(todo)} to run ({executor})", flush=True)
    for s, k, _ in todo:
        if k in damaged:
            say(f"  rerun (damaged): {s.label()}: {damaged[k]}", flush=True)
    t0 = time.perf_counter()
    todo = sources_first(interleave_groups(todo))
    if todo:
        if executor == "dask":
            _run_dask(todo, client, say, damaged)
        else:
            _run_local(todo, cores or os.cpu_count() or 1, say, damaged)
    statuses = {k: read_status(d) or {"state": "missing"} for _, k, d in cases}
    summary = {
        "campaign": campaign.name,
        "n_cases": len(cases),
        "done": sum(1 for s in statuses.values() if s.get("state") == "done"),
        "failed": sum(1 for s in statuses.values() if s.get("state") == "failed"),
        "reused": reused,
        "rerun_damaged": [{"label": s.label(), "key": k, "reason": damaged[k]} for s, k, _ in todo if k in damaged],
        "wall_time_s": time.perf_counter() - t0,
        "cases": [{"label": s.label(), "key": k, "state": statuses[k].get("state"), "error": statuses[k].get("error")}
                  for s, k, _ in cases],
    }
    for row in summary["cases"]:
        if row["state"] == "failed":
            say(f"  failed: {row['label']}: {row['error']}", flush=True)
    if build_report:
        dense_flows(campaign.output, say)
        paths = write_report(campaign.output, "campaign.output =")
        summary.update({k: str(v) for k, v in paths.items()})
    return summary


def dense_flows(output: Path, say) -> None:
    """The campaign's dense-flow comparison (``dem_cases.mu_of_i.campaign_analysis``: (27) with the
    kernel's nu, with the best constant nu, and mu(I) fitted on the inclined flows), for the page.
    A failure is said in one line and in the file the page reads; the cases keep their results."""
    t0 = time.perf_counter()
    try:
        path = campaign_analysis(output)
    except Exception as exc:  # noqa: BLE001 - one analysis across the cases must not lose the campaign's page
        target = Path(output) / MU_OF_I_FILE
        target.parent.mkdir(exist_ok=True)
        write_text_atomic(target, json.dumps({"error": f"{type(exc).__name__}: {exc}"}))
        say(f"  dense-flow comparison failed: {type(exc).__name__}: {exc}", flush=True)
        return
    if path is not None:
        say(f"  dense-flow comparison (mu(I) against (27)): {path} ({time.perf_counter() - t0:.1f} s)", flush=True)


#: What a campaign's report directory holds.
REPORT_DIR, REPORT_FILES = "report", ("index.html", "summary.json", "table.csv")


def write_report(output: Path, key: str) -> dict:
    """Write ``output/report/`` (page, summary.json, table.csv) from the stored results; return the paths.

    Never through a link (a ``report/`` linked elsewhere is refused: ``key``, one line), and only
    what is whole: every finished case's files are checked against their recorded checksums
    (:func:`dem_cases.campaign.reuse_check`, the check a rerun makes); a case that fails it is
    listed with the reason instead of shown. ``dcw campaign`` and ``dcw report`` both write here.
    """
    from reports.page import build_report  # matplotlib and jinja2 only when a page is built
    output = Path(output)
    refuse_links(output, (REPORT_DIR,), key)
    if (output / REPORT_DIR).is_dir():
        refuse_links(output / REPORT_DIR, REPORT_FILES, key)
    return build_report(output, write_text_atomic, verify=reuse_check)


def _invalidate_damaged_dem(todo, damaged: dict) -> dict:
    """Mark as damaged every complete DEM run of ``todo`` whose store fails its checksum, so the case
    reruns the DEM instead of reusing a truncated store. Returns {case key: reason} for those."""
    out = {}
    for spec, key, d in todo:
        dem_dir = dem_directory(spec, campaign_dem_root(d), resolve_material(spec.material))
        status = read_case_status(dem_dir)
        if not status or status.get("state") != "complete":
            continue
        why = verify_store(dem_dir)
        if why:
            mark_not_complete(dem_dir, "damaged", why)
            out[key] = damaged.get(key) or f"its DEM store {dem_dir.name}/run.h5: {why}"
    return out


def preparation_group(spec: CaseSpec) -> tuple:
    """What a case's preparation depends on, as far as the spec tells before anything is run: the
    spec without the parameters that act only after the preparation (``Scene.after_preparation``),
    and the material the preparation runs with (``Scene.preparation_material``: a damping sweep's
    shear waves share one). Cases of one group will share a preparation; a hint for the order of
    dispatch only."""
    after = get_scene(spec.scene).after_preparation
    return (spec.scene, _preparation_material(spec.scene, spec.material), spec.size, spec.seed, spec.np,
            tuple(sorted((k, str(v)) for k, v in spec.params.items() if k not in after)))


@functools.lru_cache(maxsize=None)
def _preparation_material(scene: str, material: str) -> str:
    """The material a scene's preparation runs with, as JSON: read once per material file, not on
    every look of the scheduler at its pending cases."""
    return json.dumps(get_scene(scene).preparation_material(resolve_material(material)).to_dict(), sort_keys=True)


def interleave_groups(todo: list) -> list:
    """``todo`` reordered so that the first case of every preparation group comes before the second
    of any (groups in order of first appearance): cases that would share a preparation are not
    started side by side, where one would only wait for the other."""
    groups: dict = {}
    for item in todo:
        groups.setdefault(preparation_group(item[0]), []).append(item)
    rounds = max((len(g) for g in groups.values()), default=0)
    return [g[r] for r in range(rounds) for g in groups.values() if r < len(g)]


def next_case(pending: list, running_groups: list, blocked=frozenset()) -> int | None:
    """Index of the pending case to start next: the first whose preparation group no running case
    has (a worker that would wait for another's preparation is better used on a different one);
    the first pending case if every one would wait. Cases whose keys are in ``blocked`` (they
    continue a case not finished yet) are not started: None when only they are left."""
    free = [i for i, (_, k, _) in enumerate(pending) if k not in blocked]
    busy = set(running_groups)
    return next((i for i in free if preparation_group(pending[i][0]) not in busy), free[0] if free else None)


def source_keys(todo: list) -> dict:
    """{key of a case: key of the case it continues}, for the continued cases whose source is
    among ``todo`` (a finished source, not to be run, does not hold a case back)."""
    key_of = {_spec_id(s): k for s, k, _ in todo}
    sources = {k: _spec_id(s.source()) for s, k, _ in todo if s.continuation}
    return {k: key_of[src] for k, src in sources.items() if src in key_of}


def _spec_id(spec: CaseSpec) -> str:
    return json.dumps(spec.to_dict(), sort_keys=True, default=str)


def sources_first(todo: list) -> list:
    """``todo`` with every continued case moved after the case it continues (otherwise in order)."""
    sources = source_keys(todo)
    done, out, left = set(), [], list(todo)
    while left:
        n = next(i for i, (_, k, _) in enumerate(left) if sources.get(k) is None or sources[k] in done)
        item = left.pop(n)
        done.add(item[1])
        out.append(item)
    return out


def _run_local(todo, cores: int, say, damaged: dict):
    ranks = max(s.np for s, _, _ in todo)
    workers = max(1, min(len(todo), cores // ranks))
    if workers == 1:
        for n, (s, k, d) in enumerate(todo, 1):
            say(f"[{n}/{len(todo)}] {s.label()}", flush=True)
            st = execute_case(s.to_dict(), str(d), k, progress=say is print, rerun_reason=damaged.get(k))
            say(f"[{n}/{len(todo)}] {s.label()}: {st['state']} ({st['wall_time_s']['total']:.1f} s)", flush=True)
        return
    # One fresh process per case (forked: nothing to import again). A worker that dies — killed by
    # a signal, out of memory — fails its own case only; a process pool would break as a whole.
    ctx = multiprocessing.get_context("fork")
    pending = list(todo)
    running: dict = {}
    finished = 0
    sources = source_keys(todo)
    try:
        while pending or running:
            while pending and len(running) < workers:
                unfinished = {k for _, k, _ in pending} | {r[2] for r in running.values()}
                n = next_case(pending, [preparation_group(r[1]) for r in running.values()],
                              {k for k, src in sources.items() if src in unfinished})
                if n is None:  # only continuations of running cases are left: wait for one
                    break
                s, k, d = pending.pop(n)
                p = ctx.Process(target=_worker_main, args=(s.to_dict(), str(d), k, damaged.get(k)), daemon=True)
                p.start()
                running[p.sentinel] = (p, s, k, d)
                say(f"  started {s.label()} ({len(running)} running)", flush=True)
            for sentinel in multiprocessing.connection.wait(list(running)):
                p, s, k, d = running.pop(sentinel)
                p.join()
                st = read_status(d) or {}
                if p.exitcode != 0 or st.get("pid") != p.pid or st.get("state") not in ("done", "failed"):
                    st = _worker_died(s, k, d, p.pid, p.exitcode)
                finished += 1
                say(f"[{finished}/{len(todo)}] {s.label()}: {st['state']} "
                    f"({(st.get('wall_time_s') or {}).get('total', 0.0):.1f} s)", flush=True)
    finally:
        for p, *_ in running.values():  # interrupted: stop the other cases (their LIGGGHTS die with them)
            p.terminate()
        for p, *_ in running.values():
            p.join(timeout=10)


def _worker_main(spec_dict: dict, directory: str, key: str, rerun_reason: str | None):
    _pool_worker_init()
    try:
        execute_case(spec_dict, directory, key, rerun_reason=rerun_reason)
    except Terminated as exc:  # stopped by SIGTERM/SIGHUP (its DEM run recorded as interrupted): say so
        signal.signal(exc.signum, signal.SIG_DFL)
        os.kill(os.getpid(), exc.signum)
        raise SystemExit(128 + exc.signum) from None
    except KeyboardInterrupt:  # Ctrl-C reaches the whole group: the campaign process reports it, once
        raise SystemExit(130) from None


def _worker_died(spec: CaseSpec, key: str, directory: Path, pid: int, exitcode: int | None) -> dict:
    """Record the case of a dead local worker as failed (and its DEM run, if it was running it)."""
    how = (f"was killed by signal {signal.Signals(-exitcode).name}" if exitcode is not None and exitcode < 0
           else f"exited with code {exitcode}")
    return _record_lost(spec, key, directory, f"WorkerDied: the worker process {pid} {how} while running the case; "
                                              f"run the campaign again to retry it", pid)


def _record_lost(spec: CaseSpec, key: str, directory: Path, error: str, pid: int | None = None) -> dict:
    """Write the failed status of a case whose worker is gone; fail the DEM run it left running."""
    old = read_status(directory) or {}
    pid = pid if pid is not None else old.get("pid")
    status = {"format": CASE_FORMAT, "state": "failed", "key": key, "label": spec.label(), "pid": pid,
              "started": old.get("started"), "finished": time.time(), "error": error,
              "wall_time_s": {"total": time.time() - old["started"] if old.get("started") else 0.0}}
    _write_json(directory / STATUS_FILE, status)
    dem_root = campaign_dem_root(directory)
    for dem_status in dem_root.glob("*/status.json") if dem_root.is_dir() else ():
        st = read_case_status(dem_status.parent)
        if st and st.get("state") == "running" and st.get("pid") == pid:
            mark_not_complete(dem_status.parent, "failed", error)
            remove_stale_partials(dem_status.parent)
    remove_stale_partials(directory)
    return status


def _pool_worker_init():
    """A worker dies with the campaign (SIGKILL included), and its LIGGGHTS with it (runner)."""
    _die_with_parent(signal.SIGKILL)


def _connect(scheduler: str):
    """A ``distributed.Client`` of the scheduler at ``scheduler`` (input errors: no dask, no address, unreachable)."""
    try:
        from distributed import Client  # an optional dependency: only the dask executor needs it
    except ImportError:  # pragma: no cover - the test extra installs it
        raise DemInputError("executor = 'dask' needs the dask extra: pip install -e '.[dask]'") from None
    if not scheduler:
        raise DemInputError("executor = 'dask': give --scheduler ADDRESS (or campaign.scheduler)")
    try:
        return Client(scheduler, timeout=30)
    except (OSError, TimeoutError, ValueError) as exc:
        raise DemInputError(f"campaign.scheduler = {scheduler!r}: cannot connect to the Dask scheduler "
                            f"({' '.join(str(exc).split())[:200]})") from None


def _run_dask(todo, client, say, damaged: dict):
    # absolute paths: a worker runs in its own working directory (on another host: the same path
    # on a shared file system, see docs/cluster.md)
    # a continued case is given its source's future: the scheduler starts it once that one is done
    sources, by_key, futures = source_keys(todo), {}, []
    for s, k, d in todo:  # (sources first)
        by_key[k] = client.submit(execute_case, s.to_dict(), os.path.abspath(d), k, False, damaged.get(k),
                                  after=by_key.get(sources.get(k)), pure=False)
        futures.append(by_key[k])
    for n, (fut, (s, k, d)) in enumerate(zip(futures, todo), 1):
        try:
            st = fut.result()
        except Exception as exc:  # the scheduler gave up (its workers died running it: KilledWorker)
            st = _record_lost(s, k, d, f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}")
        say(f"[{n}/{len(todo)}] {s.label()}: {st['state']}", flush=True)
