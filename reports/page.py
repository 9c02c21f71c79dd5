"""The campaign report: one self-contained HTML page (figures embedded), summary.json and a CSV table.

Reads only stored results — ``campaign.json`` and each case's ``status.json`` / ``record.json`` under
``<run dir>/cases/`` — so ``dcw report RUNDIR`` rebuilds the page without rerunning anything. Every
number and curve on the page comes from those files.

A case record (``reports.record.CaseRecord``, written by the scene's plug-in) holds the sections
every scene fills — ``kernel``, ``fits`` (``Estimate`` values with their units), ``comparisons``,
``profiles``, ``stability``, ``dem``, ``wall_time_s``, ``notes``, ``verdict`` — and the scene's own
``section`` and ``figures``: the figures are drawn by kind (``reports.figures``), the section by the
scene's template ``templates/scenes/<scene>.html.j2``, so that the page dispatches on no scene.
"""
from __future__ import annotations

import base64
import csv
import io
import json
import math
import platform
import time
from pathlib import Path

import jinja2
import matplotlib
import matplotlib.patches
import numpy as np

from continuum import extensions
from reports.environment import environment
from reports.errors import ReportInputError
from reports.damping import damping_sweeps, dashpot_coefficients
from reports.gap import gap_over_seeds
from reports.linear_vs_dem import linear_vs_dem
from reports.steady_window import TOLERANCE, evidence_text, steady_windows
from reports.figures import draw, png as _png, profile_figure
from reports.fits.common import combine_seeds
from reports.quantities import COMPARISON_UNITS, KERNEL_UNITS, pretty, unit_of
from reports.record import CaseRecord
from reports.verdicts import all_seeds_label, as_fit, verdict_table

matplotlib.use("Agg")  # pages are drawn without a display
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

TEMPLATE_DIR = Path(__file__).resolve().parent / "templates"


#: The state of a finished case whose stored files fail their check: listed, never shown.
DAMAGED = "damaged"


def load_results(run_dir: Path, verify=None) -> tuple[dict, list[dict]]:
    """(campaign dict, [case dicts with spec, status, record]) from a campaign directory.

    ``verify(case_dir, key) -> (whole, why not)``: the campaign's own check of a finished case's
    files against the checksums recorded when they were written (``dem_cases.campaign.reuse_check``,
    handed in: reports import nothing of ``dem_cases``). A done case that fails it, or whose record
    cannot be read, is not shown: its state becomes ``damaged`` and its error says why.
    """
    run_dir = Path(run_dir)
    meta_path = run_dir / "campaign.json"
    if not meta_path.is_file():
        raise ReportInputError(f"{run_dir}: no campaign.json; give a campaign output directory (runs/NAME)")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise ReportInputError(f"{meta_path}: malformed JSON ({exc})") from None
    except UnicodeDecodeError:
        raise ReportInputError(f"{meta_path}: not UTF-8 text (damaged); run the campaign again to rewrite it") from None
    cases = []
    for entry in meta.get("cases", []):
        d = run_dir / entry["dir"]
        case = {"spec": entry["spec"], "key": entry["key"], "dir": entry["dir"], "status": None, "record": None}
        for name, field in (("status.json", "status"), ("record.json", "record")):
            try:
                case[field] = json.loads((d / name).read_text())
            except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):  # damaged: said below
                pass
        why = _not_shown(case, d, verify)
        if why:
            case["record"] = None
            case["status"] = dict(case["status"], state=DAMAGED,
                                  error=f"not shown: {why}; run the campaign again to recompute it")
        if case["record"] is not None:
            try:
                case["record"] = CaseRecord.from_json(case["record"])
            except ReportInputError as exc:
                raise ReportInputError(f"{d / 'record.json'}: {exc}; written by another version of the workbench: "
                                       "rerun the campaign to refresh it") from None
        cases.append(case)
    return meta, cases


def _not_shown(case: dict, directory: Path, verify) -> str | None:
    """Why a done case's results cannot be shown (None: they can)."""
    if (case["status"] or {}).get("state") != "done":
        return None
    if verify is not None:
        whole, why = verify(directory, case["key"])
        if not whole:
            return why or "its status.json does not belong to this case"
    if not isinstance(case["record"], dict):
        return "record.json is missing or unreadable"
    return None


def _error_time_figure(points: list[dict]) -> str | None:
    """Relative error against the DEM versus run time: one colour per variant and one marker per
    scene, each named once in the legend. Points without a measured run time (> 0 s) are not drawn
    (each scene's continuum table lists every variant with its time); None when fewer than two points
    remain (a figure would then say nothing)."""
    drawn = [p for p in points if p.get("error") is not None and p.get("wall_time_s") and p["wall_time_s"] > 0
             and p["error"] > 0]
    if len(drawn) < 2:
        return None
    variants = list(dict.fromkeys(p["variant"] for p in drawn))
    scenes = list(dict.fromkeys(p["scene"] for p in drawn))
    colours = {v: f"C{i % 10}" for i, v in enumerate(variants)}
    markers = {sc: "osD^v<>px*"[i % 10] for i, sc in enumerate(scenes)}
    fig, ax = plt.subplots(figsize=(6.8, 3.8))
    for p in drawn:
        ax.loglog([p["wall_time_s"]], [p["error"]], markers[p["scene"]], color=colours[p["variant"]], ms=6)
    handles = ([matplotlib.patches.Patch(color=colours[v], label=v) for v in variants]  # colour: the variant
               + [plt.Line2D([], [], ls="", marker=markers[sc], color="0.3", label=sc) for sc in scenes])
    ax.legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.set_xlabel("run time (s)")
    ax.set_ylabel("relative error against the DEM")
    return _png(fig)


def _damping_figure(sweep: dict) -> str:
    """nu_DEM against nu_kernel on log-log axes, both kernels, with the identity line and the fits."""
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    lo, hi = math.inf, 0.0
    for key, label, marker in (("kernel_g1", "kernel, g = 1", "o"), ("kernel_measured", "kernel, measured contacts", "s")):
        if key not in sweep:
            continue
        pts, fit = sweep[key]["points"], sweep[key]["fit"]
        x = np.array([p["kernel"] for p in pts])
        y = np.array([p["dem"] for p in pts])
        e = np.array([p["dem_error"] for p in pts])
        # a line that chi^2 rejects is neither drawn nor quoted: its slope describes no sweep
        shown = fit.get("meaningful") and not fit.get("rejected")
        lbl = label + (f": slope {fit['slope']:.2f} ± {fit['slope_error']:.2f}" if shown else
                       f": no straight line (χ²/dof {fit['chi2_per_dof']:.3g})" if fit.get("meaningful") else "")
        line = ax.errorbar(x, y, yerr=e, fmt=marker, ms=4, capsize=2, label=lbl)
        if shown:
            xs = np.geomspace(x.min(), x.max(), 20)
            ax.plot(xs, np.exp(fit["intercept"]) * xs ** fit["slope"], "-", color=line[0].get_color(), lw=1)
        lo, hi = min(lo, x.min(), y.min()), max(hi, x.max(), y.max())
    if hi > 0:
        ax.plot([lo / 2, hi * 2], [lo / 2, hi * 2], "k:", lw=1, label="DEM = kernel")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("kernel ν (m²/s)")
    ax.set_ylabel("DEM ν (m²/s)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(sweep["scene"], fontsize=9)
    return _png(fig)


def _window_figures(windows: list, cases: list) -> list[str]:
    """The inclination sweep: the bulk stress ratio against tan(theta) (every material, the identity
    line and the required 2 % band), and per material the steady flows' u(y) and phi(y) profiles."""
    if not windows:
        return []
    figs = []
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    lo, hi = math.inf, 0.0
    for w in windows:
        rows = [r for r in w["rows"] if r["stress_ratio"] is not None]
        if rows:
            ax.errorbar([r["tan_theta"] for r in rows], [r["stress_ratio"] for r in rows],
                        yerr=[r["stress_ratio_error"] for r in rows], fmt="o", ms=4, capsize=2, label=w["material"])
        tans = [r["tan_theta"] for r in w["rows"]]
        lo, hi = min(lo, *tans), max(hi, *tans)
    xs = np.linspace(lo * 0.98, hi * 1.02, 2)
    ax.plot(xs, xs, "k-", lw=1, label="tan θ (steady uniform flow)")
    ax.fill_between(xs, xs * (1 - TOLERANCE), xs * (1 + TOLERANCE), color="0.85", label=f"±{TOLERANCE:.0%}")
    ax.set_xlabel("tan θ")
    ax.set_ylabel("bulk −σ_xz/σ_zz")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    figs.append(_png(fig))
    by_key = {c.get("key"): c for c in cases}
    for w in windows:
        steady = [r for r in w["rows"] if r["steady_state"] == "steady"]  # in order of angle
        if not steady:
            continue
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(8.0, 3.6), sharey=True)
        for r in steady:
            u, phi = by_key[r["case_key"]]["record"].profiles[:2]  # u(y), phi(y) (dem_cases.pipeline.inclined)
            label = f"{r['theta_deg']:g}°, seed {r['seed']}"
            a1.errorbar(u["dem"], 1e3 * np.asarray(u["x"]), xerr=u["dem_error"], fmt="-", lw=1, label=label)
            a2.plot(phi["dem"], 1e3 * np.asarray(phi["x"]), "-", lw=1, label=label)
        a1.set_xlabel("u (m/s)")
        a1.set_ylabel("z above the base (mm)")
        a2.set_xlabel("packing fraction φ")
        a2.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
        a1.set_title(f"{w['material']}: steady flows", fontsize=9)
        figs.append(_png(fig))
    return figs


def fmt(value, digits=4):
    """Numbers for the page: 4 significant digits, '—' for missing, 'n/a' for NaN, 0 for -0; a
    mapping (a record's nested entry) as 'key value; ...' rather than Python's repr."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "n/a"
        text = f"{value:.{digits}g}"
        return "0" if text == "-0" else text  # a negative zero is zero
    if isinstance(value, dict):
        return "; ".join(f"{k} {fmt(v, digits)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return ", ".join(fmt(v, digits) for v in value)
    return str(value)


BENCH_DIR = Path(__file__).resolve().parent.parent / "benchmarks"


#: The figures `make bench` draws, in the order the appendix shows them: (file, caption).
BENCH_FIGURES = (("scaling.png", "cost against size"),
                 ("work_precision_continuum.png", "continuum: error against wall time per integrator (work-precision)"),
                 ("work_precision_dem.png", "DEM: nu against LIGGGHTS wall time over time steps and sizes"))


def benchmark_appendix() -> dict | None:
    """The last `make bench` (benchmarks/results.json and its figures), if one was run here."""
    results = BENCH_DIR / "results.json"
    if not results.is_file():
        return None
    try:
        rows = json.loads(results.read_text())
    except json.JSONDecodeError:
        return None
    figures = [{"caption": caption, "src": "data:image/png;base64," + base64.b64encode((BENCH_DIR / name).read_bytes()).decode()}
               for name, caption in BENCH_FIGURES if (BENCH_DIR / name).is_file()]
    return {"rows": [r for r in rows if isinstance(r, dict) and "name" in r], "figures": figures,
            "when": time.strftime("%Y-%m-%d %H:%M", time.localtime(results.stat().st_mtime))}


def provenance() -> dict:
    """The page's set-up (``reports.environment``): the customer's packages by name, the lock, MPI."""
    env = environment()
    versions = {pkg: env["packages"].get(pkg.lower(), "not installed")
                for pkg in ("numpy", "scipy", "numba", "h5py", "MDAnalysis", "matplotlib", "jinja2")}
    return {"python": env["python"], "packages": versions, "git_commit": env["code_revision"],
            "openmpi": env["openmpi"], "liggghts_package": env["liggghts_package"],
            "lock": f"requirements/lock.txt {env['lock_sha256']}: "
                    + ("installed exactly" if env["matches_lock"] else
                       f"{len(env['lock_differences'])} packages differ ({', '.join(sorted(env['lock_differences'])[:5])})"),
            "machine": f"{platform.node()} {platform.machine()} {platform.system()} {platform.release()}",
            "built": time.strftime("%Y-%m-%d %H:%M:%S %Z")}


#: The verdict's quantities as the page writes them.
SYMBOLS = {"nu": "ν", "lambda": "λ", "nu_plus_lambda": "ν + λ"}


def headline(verdicts: list[dict]) -> str:
    """The one sentence above the verdict table: what the campaign found, per verdict row the DEM
    against the kernel (g = 1, at the DEM's packing fraction), and what it could not measure."""
    if not verdicts:
        return "No case of this campaign measures ν or λ."
    ratios, unresolved, unmeasured = [], [], []
    materials: dict = {}
    for v in verdicts:
        materials.setdefault(v["scene"], set()).add(v["material"])
    for v in verdicts:
        scene = v["scene"] + (f" ({v['material']})" if len(materials[v["scene"]]) > 1 else "")
        h, name = v["headline"], f"{scene} {SYMBOLS[v['quantity']]}"
        r, dem = h["ratio_g1"], h["dem"]
        if r.get("value") is not None:
            ratios.append((r["value"], f"{name} {fmt(r['value'], 2)}" + (f" ± {fmt(r['error'], 1)}" if r.get("error")
                                                                          else "")))
        elif dem.get("value") is not None and not dem.get("resolved", True):
            unresolved.append(f"{name} (|{SYMBOLS[v['quantity']]}| < {fmt(dem['bound'], 2)} m²/s)")
        else:
            unmeasured.append(name)
    parts = []
    if ratios:
        lo, hi = min(x for x, _ in ratios), max(x for x, _ in ratios)
        span = fmt(lo, 2) if fmt(lo, 2) == fmt(hi, 2) else f"{fmt(lo, 2)} to {fmt(hi, 2)}"
        parts.append(f"the DEM's coefficients are {span} times the kernel's at g = 1 ("
                     + ", ".join(text for _, text in ratios) + ")")
    if unresolved:
        parts.append("not resolved by the DEM: " + ", ".join(unresolved))
    if unmeasured:
        parts.append("not measured: " + ", ".join(unmeasured) + " (reasons in the table)")
    text = "; ".join(parts)
    return "Found: " + text + "."


def seed_members(cases: list[dict]) -> list[list[dict]]:
    """The cases grouped by everything but their seed (and ranks), in the campaign's order."""
    groups: dict = {}
    for case in cases:
        spec = dict(case["spec"])
        spec.pop("seed", None)
        spec.pop("np", None)
        groups.setdefault(json.dumps(spec, sort_keys=True), []).append(case)
    return list(groups.values())


def seed_groups(cases: list[dict]) -> list[dict]:
    """Cases that differ only in their seed, with every fitted quantity combined over the seeds
    (``reports.fits.common.combine_seeds``: mean, scatter over seeds, propagated error)."""
    out = []
    for members in seed_members(cases):
        records = [c["record"] for c in members if c["record"]]
        if len(members) < 2 or not records:
            continue
        names = [n for n in records[0].fits if all(n in r.fits for r in records)]
        rows = []
        for n in names:
            comb = combine_seeds([as_fit(n, r.fits[n]) for r in records],
                                 seeds=[c["spec"].get("seed") for c in members if c["record"]])
            par = comb.to_json()["parameters"][n]
            rows.append({"quantity": n, "mean": par["mean"], "stderr": par["stderr"], "se_seeds": par["se_seeds"],
                         "se_propagated": par["se_propagated"], "unit": par["unit"], "n_seeds": comb.n_seeds,
                         "n_meaningful": comb.n_meaningful, "meaningful": comb.meaningful,
                         "reason": comb.reason or "; ".join(comb.excluded)})
        label = (members[0]["status"] or {}).get("label", members[0]["spec"]["scene"])
        out.append({"scene": members[0]["spec"]["scene"], "label": all_seeds_label(label),
                    "seeds": [c["spec"].get("seed") for c in members], "rows": rows})
    return out


def dem_cost(rec) -> float | None:
    """The DEM's wall time (s) behind a case's numbers: its own LIGGGHTS time plus the preparation
    it shared with other cases (run once, needed by each)."""
    dem = rec.wall_time_s.get("dem")
    return None if dem is None else float(dem) + float(rec.wall_time_s.get("dem_preparation_shared") or 0.0)


def run_times(cases: list[dict]) -> list[dict]:
    """Per scene: the DEM's wall time and the continuum solves' (s), means over the scene's cases."""
    out = {}
    for case in cases:
        rec = case["record"]
        if rec is None:
            continue
        solves = [c["wall_time_s"] for c in rec.comparisons if c.get("wall_time_s") is not None]
        entry = out.setdefault(case["spec"]["scene"], {"dem_s": [], "continuum_s": []})
        if rec.wall_time_s.get("dem") is not None:
            entry["dem_s"].append(dem_cost(rec))
        if solves:
            entry["continuum_s"].append(max(solves))
    return [{"scene": k, "dem_s": float(np.mean(v["dem_s"])) if v["dem_s"] else None,
             "continuum_s": float(np.mean(v["continuum_s"])) if v["continuum_s"] else None}
            for k, v in out.items()]


def summarise(meta: dict, cases: list[dict]) -> dict:
    """summary.json: per scene the nu/lambda values under the page's names and each stage's wall time."""
    scenes: dict = {}
    for case in cases:
        rec, st = case["record"], case["status"] or {}
        entry = {"label": st.get("label") or case["spec"].get("scene"), "key": case["key"],
                 "state": st.get("state", "not run"), "error": st.get("error"), "rerun_reason": st.get("rerun_reason")}
        if rec:
            entry.update({"kernel": rec.kernel,
                          "fits": {k: {kk: v.to_json()[kk] for kk in ("value", "error", "unit", "meaningful", "reason")}
                                   for k, v in rec.fits.items()},
                          "comparisons": rec.comparisons, "wall_time_s": rec.wall_time_s, "dem": rec.dem})
        scenes.setdefault(case["spec"]["scene"], []).append(entry)
    return {"campaign": meta.get("name"), "n_cases": len(cases), "verdicts": verdict_table(cases),
            "units": {"kernel": KERNEL_UNITS, "comparisons": COMPARISON_UNITS}, "run_times": run_times(cases),
            "damping": damping_sweeps(cases),
            "dashpot_coefficients": dashpot_coefficients(cases),
            "ringdown_gap": gap_over_seeds(seed_members(cases)),
            "linear_vs_dem": linear_vs_dem(cases),
            "steady_windows": steady_windows(cases),
            "state_rule": next((c["record"].kernel.get("state") for c in cases if c["record"] is not None
                                and c["record"].kernel.get("state")), "the material file's packing fraction"),
            "over_seeds": seed_groups(cases),
            "done": sum(1 for c in cases if (c["status"] or {}).get("state") == "done"),
            "failed": sum(1 for c in cases if (c["status"] or {}).get("state") == "failed"),
            "damaged": [{"label": e["label"], "key": e["key"], "reason": e["error"]} for es in scenes.values()
                        for e in es if e["state"] == DAMAGED],
            "scenes": scenes}


#: The campaign's dense-flow comparison, written by the campaign (``dem_cases.mu_of_i.campaign_analysis``).
DENSE_FLOWS_FILE = Path("analyses") / "mu_of_i.json"


def dense_flows(run_dir: Path) -> dict | None:
    """The dense-flow comparison of the campaign in ``run_dir``, None when it has none; a file that
    is not readable JSON is shown as a failed analysis, not as numbers."""
    path = Path(run_dir) / DENSE_FLOWS_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        return {"error": f"{DENSE_FLOWS_FILE} is not readable ({exc})"}
    return data if isinstance(data, dict) else {"error": f"{DENSE_FLOWS_FILE} holds no comparison"}


def _plugin_section(name: str):
    """The page section of a plug-in scene (``continuum.extensions``: a module's ``SECTION``, the path
    of a ``<scene>.html.j2``), as ``scenes/<scene>.html.j2``; None for any other name."""
    for path in map(Path, extensions.defined("SECTION")):
        if name == f"scenes/{path.name}":
            return path.read_text(), str(path), lambda: True
    return None


def build_report(run_dir: str | Path, write_text_atomic, verify=None) -> dict:
    """Write report/index.html, report/summary.json and report/table.csv; return their paths.

    ``write_text_atomic(path, text)``: the workbench's one atomic writer (``dem_cases.atomic``), passed
    in because reports read stored results and import nothing of ``dem_cases``; ``verify``: the
    check of a finished case's files (:func:`load_results`).
    """
    run_dir = Path(run_dir)
    meta, cases = load_results(run_dir, verify)
    out = run_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(meta, cases)
    error_time = []
    sections = []
    for scene in dict.fromkeys(c["spec"]["scene"] for c in cases):  # in the campaign's order
        items = []
        for case in (c for c in cases if c["spec"]["scene"] == scene):
            rec = case["record"]
            fig = {}
            if rec:
                if rec.profiles:
                    fig["profiles"] = [profile_figure(p) for p in rec.profiles]
                fig["scene"] = [draw(f) for f in rec.figures]
                for comp in rec.comparisons:
                    if comp.get("error_kind", "relative") == "relative":  # a 0/1 score is no relative error
                        error_time.append({"scene": scene, "variant": comp["variant"],
                                           "error": comp.get("error_vs_dem"), "wall_time_s": comp.get("wall_time_s")})
                dem_time = dem_cost(rec)
                if dem_time:
                    error_time.append({"scene": scene, "variant": "DEM fit", "error": rec.dem_fit_error,
                                       "wall_time_s": dem_time})
            items.append({"case": case, "rec": rec, "fig": fig})
        sections.append({"scene": scene, "cases": items})
    dense = dense_flows(run_dir)
    for r in (dense or {}).get("comparison", []):
        error_time.append({"scene": r["scene"], "variant": r["model"], "error": r.get("rel_rms_error"),
                           "wall_time_s": r.get("wall_time_s")})
    bench = benchmark_appendix()
    env = jinja2.Environment(loader=jinja2.ChoiceLoader([jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
                                                        jinja2.FunctionLoader(_plugin_section)]),
                             autoescape=True, undefined=jinja2.StrictUndefined)
    env.filters["fmt"] = fmt
    env.filters["unit"] = lambda name: pretty(unit_of(name))
    env.filters["basename"] = lambda path: Path(str(path)).name  # the full path goes in a tooltip
    html = env.get_template("index.html.j2").render(
        meta=meta, summary=summary, sections=sections, bench=bench, dense=dense, headline=headline(summary["verdicts"]),
        damping_figures=[_damping_figure(sw) for sw in summary["damping"]],
        window_figures=_window_figures(summary["steady_windows"], cases), tolerance=TOLERANCE,
        evidence_text=evidence_text,
        provenance=dict(provenance(), liggghts=sorted({(c["record"].dem_store or {}).get("liggghts_version") or "unknown"
                                                       for c in cases if c["record"] is not None})),
        error_time=_error_time_figure(error_time))
    paths = {"html": out / "index.html", "summary": out / "summary.json", "csv": out / "table.csv"}
    write_text_atomic(paths["html"], html)
    write_text_atomic(paths["summary"], json.dumps(summary, indent=2, sort_keys=True, default=str))
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["scene", "case", "state", "quantity", "value", "error", "unit", "meaningful", "note"])
    for v in summary["verdicts"]:
        h = v["headline"]
        for what, entry in (("DEM", h["dem"]), ("DEM / kernel g = 1", h["ratio_g1"]),
                            ("DEM / kernel measured contacts", h["ratio_measured"])):
            writer.writerow([v["scene"], "all seeds", "verdict", f"{what}: {v['symbol']}", entry.get("value"),
                             entry.get("error"), "m^2/s" if what == "DEM" else "1",
                             entry.get("value") is not None and entry.get("resolved", True), entry.get("reason") or ""])
    for scene, entries in summary["scenes"].items():
        for e in entries:
            for name, f in e.get("fits", {}).items():
                writer.writerow([scene, e["label"], e["state"], name, f.get("value"), f.get("error"), f.get("unit"),
                                 f.get("meaningful"), f.get("reason") or ""])
            for name, value in e.get("kernel", {}).items():
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    writer.writerow([scene, e["label"], e["state"], f"kernel {name}", value, "", unit_of(name), True,
                                     ""])
            for c in e.get("comparisons", []):
                if c.get("error_vs_dem") is not None:
                    writer.writerow([scene, e["label"], e["state"], f"continuum {c['variant']}: error against DEM",
                                     c["error_vs_dem"], "", c.get("error_kind", "relative") == "relative" and "1"
                                     or c["error_kind"], True, ""])
    write_text_atomic(paths["csv"], buf.getvalue())
    return paths


#: Keys whose values are timings or facts of the host, not results: left out when two runs of the
#: same campaign are compared (determinism, resume, executors). The one list of them.
NONDETERMINISTIC_KEYS = frozenset({
    "wall_time_s", "liggghts_loop", "loop_time_s", "cpu", "built", "started", "finished", "pid",
    "created_utc", "started_utc", "machine", "git_commit", "cg_time_s", "cg_time_per_frame_s",
    "html", "summary", "csv", "error_time", "reused", "dir", "dem_s", "continuum_s", "shared_in",
    "production_wall_time_s", "dem_preparation_shared",
})


def comparable(obj):
    """``obj`` with every NONDETERMINISTIC_KEYS entry removed, recursively (for run-to-run comparison)."""
    if isinstance(obj, dict):
        return {k: comparable(v) for k, v in obj.items() if k not in NONDETERMINISTIC_KEYS}
    if isinstance(obj, (list, tuple)):
        return [comparable(v) for v in obj]
    return obj
