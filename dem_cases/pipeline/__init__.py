"""The per-case pipeline of a campaign: DEM run -> run store -> CG -> fits -> continuum solves -> record.

Each scene's analysis is a plug-in (``dem_cases.pipeline.plugin.ScenePlugin``; ``dem_cases/pipeline/<scene>.py``
defines ``PLUGIN``): the CG of the fields its comparison needs, its fits, its continuum solves with
(a) nu, lambda from the kernel with g = 1, (b) from the kernel with the contacts measured in this
run, (c) the best fit, and the record the report reads. What every scene shares — running the DEM,
the kernel values, timing of stages, the parts of a record — lives here.
"""
from __future__ import annotations

import dataclasses
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from continuum.kernel import MeasuredContacts, kernel_report, measured_coefficients
from continuum.material import MAX_PACKING_FRACTION
from dem_cases.campaign import CaseSpec, dem_key
from dem_cases.errors import DemInputError
from dem_cases.pipeline.plugin import analyse_store, plugin_for
from dem_cases.runner import read_case_status, run_dem, verify_store
from dem_cases.scenes import get_scene
from dem_cases.steady import WINDOW_FRACTION
from dem_cases.store import RunStore
from reports.estimate import Estimate


def scene_overrides(spec: CaseSpec) -> dict:
    return {**spec.params, "material": spec.material, "seed": spec.seed}


def validate_case(spec: CaseSpec):
    """Build the scene's parameters for a case (raises the scene's input error on a bad value); a
    continued case's production parameters too, which may change only what acts after the
    preparation (its source and it share the preparation)."""
    scene = get_scene(spec.scene)
    if spec.continuation:
        if not scene.continuable:
            raise DemInputError(f"continuation: scene {scene.name} cannot continue another run (only inclined can)")
        extra = sorted(set(spec.continuation["params"]) - set(scene.after_preparation))
        if extra:
            raise DemInputError(f"continuation.params.{extra[0]}: changes the preparation, which a continued case "
                                f"shares with its source; allowed: {', '.join(sorted(scene.after_preparation))}")
        scene.make_params({**scene_overrides(spec), **spec.continued_params()}, spec.size)
    return scene.make_params(scene_overrides(spec), spec.size)


def continuation_start(spec: CaseSpec, dem_root: Path, material, stored: dict | None = None
                       ) -> tuple[Path | None, dict | None]:
    """Where a continued case starts: the DEM directory of the nearest case below it in its chain
    whose run is complete and steady (the one it continues, else the one that one continues, ...),
    with a record saying which; ``(None, record)`` when none is, and the case starts from its own
    preparation (the record says why); ``(None, None)`` for a case that does not continue.
    ``stored``: the status of the case's own finished DEM run, whose start is then the one recorded."""
    if not spec.continuation:
        return None, None
    source_dir, record = _nearest_steady_below(spec, dem_root, material)
    if stored is None:
        return source_dir, record
    prep = stored.get("preparation") or {}
    started = prep.get("continued_from")
    if started and Path(started).name != record.get("source_dem"):  # its sources changed since (rerun)
        record = {**record, "continued": True, "from": (prep.get("continued_from_params") or {}).get(
            spec.continuation["along"]), "source_dem": Path(started).name, "skipped": []}
        record.pop("why", None)
    elif not started and record["continued"]:
        record = {**record, "continued": False, "from": None, "source_dem": None, "skipped": [],
                  "why": "not continued: its stored run started from its own preparation"}
    return None, record


def _nearest_steady_below(spec: CaseSpec, dem_root: Path, material) -> tuple[Path | None, dict]:
    along = spec.continuation["along"]
    record = {"along": along, "params": spec.continuation["params"]}
    skipped = []
    source = spec.source()
    while source is not None:
        source_dir = dem_directory(source, dem_root, material)
        status = reusable_dem(source_dir)
        if status is None:
            why = "its DEM run did not complete"
        elif status.get("steady_state") != "steady":
            why = f"its flow was {status.get('steady_state')!r}, not steady"
        else:
            return source_dir, {**record, "continued": True, "from": source.params[along],
                                "source_dem": source_dir.name, "skipped": skipped}
        skipped.append(f"{along} = {source.params[along]}: {why}")
        source = source.source()
    return None, {**record, "continued": False, "from": None, "skipped": skipped,
                  "why": "not continued: no steady run below it (" + "; ".join(skipped) + ")"}


@dataclass
class CaseContext:
    """What a scene's ``analyse`` gets: the spec, the scene, its parameters and material, the store."""

    spec: CaseSpec
    directory: Path
    scene: object
    params: object
    material: object
    store_path: Path
    dem_summary: dict
    attrs: dict = field(default_factory=dict)  # the store's root attributes (JSON decoded), read once
    n_frames: int = 0  # stored frames
    box: object = None  # the store's dem_cases.store.Box (m)
    timings: dict = field(default_factory=dict)
    progress: bool = False
    system: object = None  # coarse.analysis.System of the store, set by the first pass

    @contextmanager
    def stage(self, name: str):
        """Time a stage (the record's ``wall_time_s`` collects them); say so when ``progress``."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            self.timings[name] = self.timings.get(name, 0.0) + dt
            if self.progress:
                print(f"    {self.spec.scene}: {name} {dt:.2f} s", flush=True)


def dem_directory(spec: CaseSpec, dem_root: Path, material) -> Path:
    """Where a case's DEM run lives: ``<dem_root>/<scene>-<dem key>``, shared by every analysis of it.

    The DEM run is keyed by its own inputs and code only (``campaign.dem_key``), so a change in the
    coarse-graining, the fits, the solvers or the page reruns the analysis but reuses the store.
    """
    return Path(dem_root) / f"{spec.scene}-{dem_key(spec, material.to_dict())}"


def reusable_dem(dem_dir: Path) -> dict | None:
    """The summary of a complete DEM run in ``dem_dir``: its status says complete and its store
    matches the checksum recorded when it was written (a damaged store is run again)."""
    status = read_case_status(dem_dir)
    if status and status.get("state") == "complete" and verify_store(dem_dir) is None:
        return status
    return None


def run_case(spec: CaseSpec, directory: Path, progress: bool = False, dem_root: Path | None = None,
             prepared_root: Path | None = None) -> dict:
    """Run the DEM for ``spec`` under ``dem_root`` (default ``directory/dem``; a campaign passes the
    directory its cases share), then the scene's analysis. ``prepared_root``: where the DEM
    preparations are shared with other cases (None: not shared; a campaign passes
    ``<output>/prepared``). Nothing is written outside ``directory``, ``dem_root`` and ``prepared_root``.

    ``progress``: LIGGGHTS' progress bar and one line per stage (for cases run one at a time).
    Returns the case's :class:`reports.record.CaseRecord` as ``record.json`` holds it.
    """
    scene = get_scene(spec.scene)
    params, material = scene.make_params(scene_overrides(spec), spec.size)
    dem_root = Path(directory) / "dem" if dem_root is None else Path(dem_root)
    dem_dir = dem_directory(spec, dem_root, material)
    timings = {}
    t0 = time.perf_counter()
    summary = reusable_dem(dem_dir)
    reused = summary is not None
    source_dir, continuation = continuation_start(spec, dem_root, material, summary)
    if continuation and continuation["continued"]:
        params, _ = scene.make_params({**scene_overrides(spec), **spec.continued_params()}, spec.size)
    if not reused:
        summary = run_dem(scene, params, material, dem_dir, n_procs=spec.np, progress=progress,
                          allow_oversubscribe=spec.allow_oversubscribe, prepared_root=prepared_root,
                          continue_from=source_dir)
        timings["dem"] = time.perf_counter() - t0
    else:
        timings["dem"] = float(summary.get("wall_time_s") or 0.0)  # what the stored run cost
    shared = summary.get("preparation") or {}
    if shared.get("reused"):
        # the DEM number cost this too: the page puts it beside the continuum's time
        timings["dem_preparation_shared"] = float(shared.get("wall_time_s") or 0.0)
    if progress:
        print(f"    {spec.scene}: dem {timings['dem']:.2f} s{' (stored run reused)' if reused else ''}"
              f"{' (shared preparation reused)' if shared.get('reused') else ''}", flush=True)
    store_path = dem_dir / "run.h5"
    with RunStore(store_path) as st:  # what the analysis needs of the store besides its frames, read once
        attrs, n_frames, box = st.attrs, st.n_frames, st.box
    timings["liggghts_loop"] = float(attrs.get("loop_time_s") or 0.0)
    ctx = CaseContext(spec=spec, directory=directory, scene=scene, params=params, material=material,
                      store_path=store_path, dem_summary=summary, attrs=attrs, n_frames=n_frames, box=box,
                      timings=timings, progress=progress)
    record = plugin_for(spec.scene).run(ctx)
    record.scene, record.label, record.spec = spec.scene, spec.label(), spec.to_dict()
    record.dem_store = {"path": str(store_path), "reused": reused, "liggghts_version": summary.get("liggghts_version"),
                        "preparation": summary.get("preparation"), "continuation": continuation}
    record.wall_time_s = {**ctx.timings, **record.wall_time_s}
    if continuation:
        record.notes.append(continuation_note(continuation))
    return record.to_json()


def continuation_note(continuation: dict) -> str:
    """The sentence the page shows under a case of a continued sweep."""
    instead = ", ".join(f"{k} = {v}" for k, v in sorted(continuation["params"].items()))
    if continuation["continued"]:
        passed = f" (below it: {'; '.join(continuation['skipped'])})" if continuation.get("skipped") else ""
        return (f"Continued from the steady flow at {continuation['along']} = {continuation['from']} (DEM run "
                f"{continuation['source_dem']}){passed}: its production started from that run's end state"
                f"{f' with {instead}' if instead else ''}, not from a poured bed.")
    return f"{continuation['why'][0].upper()}{continuation['why'][1:]}; it started from its own preparation."


# ------------------------------------------------------------------------------------ shared stages
def steady_frames(ctx: CaseContext) -> slice:
    """The frames of the steady window: the last half of the stored frames (the steady criterion's window)."""
    n = ctx.n_frames
    return slice(min(n - 1, int(round(n * (1.0 - WINDOW_FRACTION)))), None)


def frames_label(frames: slice) -> str:
    """A frame window as the record states it (``"A:"``)."""
    return f"{frames.start or 0}:" if frames.stop is None else f"{frames.start or 0}:{frames.stop}"


def steady_verdict(ctx: CaseContext) -> dict:
    """The DEM run's steady-state verdict with its evidence (``dem_cases.steady``), as stored."""
    verdict = ctx.attrs.get("steady_state") or {}
    return verdict if isinstance(verdict, dict) else {"verdict": str(verdict)}


def time_to_steady(ctx: CaseContext, verdict: dict) -> dict:
    """When the production became steady (``steady.steady_since``: s of simulated time) and what
    reaching it cost in LIGGGHTS wall time (s): the preparation plus that fraction of the production.
    None for both when the flow is not steady."""
    since = verdict.get("steady_since_s")
    summary = ctx.dem_summary or {}
    production = summary.get("production_wall_time_s")
    duration = float(ctx.params.duration)
    if since is None or production is None or not duration > 0:
        return {"steady_since_s": since, "wall_time_to_steady_s": None}
    prep = float((summary.get("preparation") or {}).get("wall_time_s") or 0.0)
    return {"steady_since_s": float(since), "wall_time_to_steady_s": prep + float(production) * float(since) / duration}


#: The second CG width (Lucy cutoff, diameters) against which the verdict's width trend compares the
#: default 1 d, for the values a CG profile gives (inclined, tube).
WIDE_CG_D = 2.0
#: Where the g = 1 kernel's number density comes from (3D scenes): the state the DEM ran at.
STATE_RULE = ("packing fraction of the DEM: the mean CG density over the analysed region (weighted by cell "
              "volume; with a free surface, its dense cells: density >= half the maximum) divided by the solid "
              "density")


def _state_cells(rho, cell_volume, dense_only: bool):
    """(cells of :data:`STATE_RULE`, their weights), or None when the field holds no grains."""
    w = np.ones_like(rho) if cell_volume is None else np.broadcast_to(np.asarray(cell_volume, float), rho.shape)
    keep = np.isfinite(rho)
    if not keep.any() or not rho[keep].max() > 0:
        return None
    if dense_only:
        keep &= rho >= 0.5 * rho[keep].max()
    return keep, w


def state_packing_fraction(density_kg_m3, solid_density_kg_m3: float, cell_volume=None,
                           dense_only: bool = True, error_kg_m3=None):
    """The packing fraction the DEM ran at (dimensionless): :data:`STATE_RULE` applied to a CG density
    field (``cell_volume``: the cells' volumes, any unit, default equal; ``dense_only``: keep only the
    cells at >= half the maximum density, for a layer with a free surface). Cell averages integrate
    the mass exactly, so the weighted mean over a whole region is its mass over its volume. None
    when the field holds no grains.

    ``error_kg_m3``: the density's errors per cell (time-average block errors); then the return is
    (phi, its error): the weighted mean of the cells' errors over the same cells / solid density,
    not reduced by their number (neighbouring cells share their particles and their errors)."""
    rho = np.asarray(density_kg_m3, dtype=float)
    cells = _state_cells(rho, cell_volume, dense_only)
    if cells is None:
        return None if error_kg_m3 is None else (None, None)
    keep, w = cells
    phi = float(np.sum(rho[keep] * w[keep]) / np.sum(w[keep]) / solid_density_kg_m3)
    if error_kg_m3 is None:
        return phi
    err = np.abs(np.asarray(error_kg_m3, dtype=float))
    ok = keep & np.isfinite(err)
    phi_err = float(np.sum(err[ok] * w[ok]) / np.sum(w[ok]) / solid_density_kg_m3) if ok.any() else None
    return phi, phi_err


def _measured_contacts(table, rows=slice(None), n_particles: int | None = None) -> MeasuredContacts:
    """The kernel's contact list from (``rows`` of) a ``coarse.contacts.ContactTable``; ``n_particles``
    defaults to the table's particle-frames."""
    return MeasuredContacts(table.radius_i[rows], table.radius_j[rows], table.mass_i[rows], table.mass_j[rows],
                            table.distance[rows], len(table.contacts_per_particle) if n_particles is None else n_particles)


#: Frame blocks over which the measured-contact kernel's scatter gives its error.
CONTACT_BLOCKS = 5


def measured_kernel_error(material, table, dimension: int) -> dict:
    """Standard errors (m^2/s) of the measured-contact nu and lambda: their scatter over up to
    :data:`CONTACT_BLOCKS` blocks of consecutive frames of the pooled table / sqrt(blocks). Empty
    with fewer than 2 frames (one frame gives no error)."""
    rows = table.frame_rows
    if rows is None or len(rows) < 2:
        return {}
    k = min(CONTACT_BLOCKS, len(rows))
    edges = np.concatenate([[0], np.cumsum(rows)])
    values = []
    for frames in np.array_split(np.arange(len(rows)), k):
        a, b = edges[frames[0]], edges[frames[-1] + 1]
        if b <= a:
            return {}
        block = _measured_contacts(table, slice(a, b), int(table.frame_particles[frames].sum()))
        c = measured_coefficients(material.contact, block, dimension)
        values.append((c.nu, c.lam))
    v = np.asarray(values)
    se = v.std(axis=0, ddof=1) / math.sqrt(k)
    return {"nu_measured_contacts_error": float(se[0]), "lambda_measured_contacts_error": float(se[1]),
            "measured_contacts_error_blocks": k}


def kernel_values(ctx: CaseContext, contacts, dimension: int = 3, packing_fraction: float | None = None,
                  packing_fraction_error: float | None = None) -> dict:
    """nu, lambda from the kernel: closed forms, cubature (g = 1), and the contacts measured in this
    run (``contacts``: the pooled ``coarse.contacts.ContactTable`` of the analysed frames, or None).

    ``packing_fraction``: the state the DEM ran at (:func:`state_packing_fraction`); the g = 1 kernel
    takes its number density from it instead of the material file's (3D only: the planar kernel keeps
    the file's areal fraction). The measured-contact kernel does not depend on it.
    """
    material = ctx.material
    if packing_fraction is not None and dimension == 3:
        material = dataclasses.replace(material, particles=dataclasses.replace(
            material.particles, packing_fraction=min(float(packing_fraction), MAX_PACKING_FRACTION)))
    table = None
    if contacts is not None and len(contacts.distance):
        table = _measured_contacts(contacts)
    with ctx.stage("kernel"):
        report = kernel_report(material, dimension, table)
    out = report.to_json()
    out["packing_fraction"] = material.particles.packing_fraction if dimension == 3 else None
    out["packing_fraction_error"] = packing_fraction_error if dimension == 3 else None
    out["packing_fraction_material_file"] = ctx.material.particles.packing_fraction
    out["state"] = (STATE_RULE if packing_fraction is not None and dimension == 3 else
                    "the material file's areal fraction (planar kernel; the bed's state is not measured)"
                    if dimension == 2 else "the material file's packing fraction")
    if table is not None:
        out["mean_coordination"] = table.coordination
        out["mean_overlap_m"] = float(np.mean(table.overlap))
        out.update(measured_kernel_error(material, contacts, dimension))
    return out


def verdict_entry(quantity: str, dem: dict, kernel: dict, cg_width_d: float | None, n_particles: int,
                  how: str) -> dict:
    """One quantity of the verdict table (``quantity``: ``nu`` or ``nu_plus_lambda``, m^2/s): the DEM's
    fitted value (a :func:`fit_entry`), the kernel's with g = 1 at the DEM's state and with the
    measured contacts, the CG width the DEM value depends on (diameters; None: no CG enters), the
    system size, and how the DEM value was measured."""
    def pick(name):
        if quantity == "nu":
            return kernel.get(f"nu_{name}")
        nu, lam = kernel.get(f"nu_{name}"), kernel.get(f"lambda_{name}")
        return None if nu is None or lam is None else nu + lam
    dem = dem.to_json() if isinstance(dem, Estimate) else dem
    return {"quantity": quantity, "unit": "m^2/s", "dem": {k: dem.get(k) for k in ("value", "error", "meaningful", "reason")},
            "kernel_g1": pick("cubature"), "kernel_measured": pick("measured_contacts"), "cg_width_d": cg_width_d,
            "n_particles": int(n_particles), "how": how}


def nu_lambda_rows(kernel: dict, fits: dict[str, tuple], sums: dict[str, tuple] | None = None) -> list[dict]:
    """The page's table of nu and lambda: kernel rows, then DEM fits ``{source: (nu, nu_err, lam, lam_err)}``,
    then DEM values of nu + lambda ``{source: (value, error)}`` (the longitudinal ring-down; their
    ``ratio`` is to the cubature's nu + lambda)."""
    ref = kernel["nu_cubature"]
    rows = [
        {"source": "kernel, closed form as printed (g = 1)" if kernel.get("closed_form_kind") == "printed"
         else "kernel, closed form, consistent (g = 1; planar: the paper prints none)",
         "nu": kernel["nu_closed_form"], "lam": kernel["lambda_closed_form"]},
        {"source": "kernel, cubature (g = 1" + (f", packing fraction {kernel['packing_fraction']:.3g} as in the DEM"
                                               if kernel.get("packing_fraction") else "") + ") — used",
         "nu": kernel["nu_cubature"], "lam": kernel["lambda_cubature"],
         "nu_error": kernel["cubature_error_estimate"]},
    ]
    if "nu_measured_contacts" in kernel:
        rows.append({"source": "kernel, measured contacts", "nu": kernel["nu_measured_contacts"],
                     "lam": kernel["lambda_measured_contacts"]})
    for source, (nu, nu_err, lam, lam_err) in fits.items():
        rows.append({"source": source, "nu": nu, "nu_error": nu_err, "lam": lam, "lam_error": lam_err})
    for r in rows:
        r.setdefault("nu_error", None)
        r.setdefault("lam_error", None)
        r["ratio"] = r["nu"] / ref if (r["nu"] is not None and ref) else None
    both = kernel["nu_cubature"] + kernel["lambda_cubature"]
    for source, (value, error) in (sums or {}).items():
        rows.append({"source": source, "nu": None, "nu_error": None, "lam": None, "lam_error": None,
                     "nu_plus_lambda": value, "nu_plus_lambda_error": error,
                     "ratio": value / both if (value is not None and both) else None})
    return rows


def variants(kernel: dict, best_nu: float | None, best_lam: float | None = None) -> list[tuple[str, float, float]]:
    """The continuum variants every scene solves: (a) kernel g = 1, (b) measured contacts, (c) best fit."""
    out = [("kernel g = 1", kernel["nu_cubature"], kernel["lambda_cubature"])]
    if "nu_measured_contacts" in kernel and kernel["nu_measured_contacts"] > 0:
        out.append(("kernel, measured contacts", kernel["nu_measured_contacts"], kernel["lambda_measured_contacts"]))
    if best_nu is not None and best_nu == best_nu and best_nu > 0:
        out.append(("best fit to DEM", best_nu, kernel["lambda_cubature"] if best_lam is None else best_lam))
    return out


def relative_rms(model, data, sigma=None) -> float:
    """sqrt(mean((model - data)^2)) / sqrt(mean(data^2)) over finite points (dimensionless)."""
    model, data = np.asarray(model, float), np.asarray(data, float)
    ok = np.isfinite(model) & np.isfinite(data)
    if not ok.any():
        return float("nan")
    scale = float(np.sqrt(np.mean(data[ok] ** 2)))
    err = float(np.sqrt(np.mean((model[ok] - data[ok]) ** 2)))
    return err / scale if scale > 0 else err


def profile(title: str, x, dem, dem_error, x_label: str, y_label: str, continuum: dict) -> dict:
    """A 1D profile for the page: DEM values with their errors (NaN errors drawn as 0) and continuum curves."""
    err = np.asarray(dem_error, float)
    return {"title": title, "x": np.asarray(x, float).tolist(), "dem": np.asarray(dem, float).tolist(),
            "dem_error": np.where(np.isfinite(err), err, 0.0).tolist(), "x_label": x_label, "y_label": y_label,
            "continuum": continuum}


def fit_entry(fit, name: str, unit: str | None = None) -> Estimate:
    """One fitted quantity for the record (``reports.estimate.Estimate.from_fit``)."""
    return Estimate.from_fit(fit, name, unit)
