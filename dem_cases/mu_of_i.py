"""mu(I) from stored steady DEM runs, and which continuum model predicts them.

    python -m dem_cases.mu_of_i runs/mu_of_i [more campaign or case directories] [--json] [--figure F.png]

Reads the finished cases of campaign outputs (``dcw campaign``, e.g. ``dem_cases/campaigns/mu_of_i.toml``):
for every steady inclined and tube case, one pass over its run store (the steady window, the last
half of the frames) for the CG profile (density, velocity, kinetic + contact stress, 1 d Lucy
kernel, bins of d/4) and the stress budget (the pairs' dissipation density), then
``reports.mu_of_i``: the local mu(I) and phi(I), the law fitted per material on its inclined flows,
the three models on every flow (the tube's mu(I) a prediction from the same material's inclined
fit), and the power balance. Prints the fits with errors and chi2, the comparison table and the
power-balance closure. Stores are read, never written.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from coarse.analysis import run as run_pass
from coarse.averaging import block_average
from coarse.field_analysis import FieldsAnalysis, FieldsOptions
from coarse.stress_budget import DISSIPATION, StressBudgetAnalysis
from continuum.forcelaw import PairLaw
from continuum.rheology import MuILaw
from dem_cases.atomic import write_text_atomic
from dem_cases.campaign import CaseSpec
from dem_cases.errors import DemInputError
from dem_cases.frame_sources import StoreSource
from dem_cases.pipeline import scene_overrides
from dem_cases.scenes import get_scene
from dem_cases.steady import WINDOW_FRACTION
from dem_cases.store import RunStore
from reports.fits.mu_of_i import fit_mu_i
from reports.mu_of_i import (MODELS, SteadyProfile, compare_models, figure, format_fit, format_power, format_table,
                             local_rheology, power_balance)

#: The free surface: the highest bin whose density is at least this fraction of the bulk density
#: (as ``dem_cases.pipeline.inclined``).
SURFACE_FRACTION = 0.5
SCENES = ("inclined", "tube")


@dataclass
class Case:
    label: str
    scene: str
    material: str
    store: Path
    record: dict
    spec: CaseSpec


def find_cases(paths) -> list[Case]:
    """The finished inclined and tube cases under campaign output directories (their campaign.json)
    or case directories (their case.json and record.json)."""
    cases = []
    for p in map(Path, paths):
        dirs = []
        if (p / "campaign.json").is_file():
            meta = json.loads((p / "campaign.json").read_text())
            dirs = [p / c["dir"] for c in meta["cases"]]
            root = p
        elif (p / "record.json").is_file():
            dirs, root = [p], p.parent.parent
        else:
            raise SystemExit(f"error: {p}: neither a campaign output (campaign.json) nor a case directory (record.json)")
        for d in dirs:
            rec_path = d / "record.json"
            if not rec_path.is_file():
                print(f"  skipped {d.name}: not finished (no record.json)", file=sys.stderr)
                continue
            rec = json.loads(rec_path.read_text())
            if rec.get("scene") not in SCENES:
                continue
            spec = CaseSpec(**rec["spec"])
            # the campaign's DEM runs live in <output>/dem/<scene>-<key>/ (the record holds the path
            # as the campaign was started, relative to its working directory)
            store = root / "dem" / Path(rec["dem_store"]["path"]).parent.name / "run.h5"
            if not store.is_file():
                print(f"  skipped {d.name}: its run store {store} is missing", file=sys.stderr)
                continue
            cases.append(Case(rec["label"], rec["scene"], Path(str(spec.material)).stem, store, rec, spec))
    return cases


def short_label(case: Case) -> str:
    """e.g. ``inclined paper 14 deg`` or ``tube paper_sticky_wall phi 0.59`` (then the seed when not 1, the
    size when not demo): unique among a campaign's cases, which the analysis keys by it."""
    p = case.spec.params
    # a parameter the case left at its default is the one its record states
    theta = p.get("theta_deg", (case.record.get("dem") or {}).get("theta_deg"))
    what = (f"{theta:g} deg" if case.scene == "inclined" else
            f"phi {p['packing_fraction']}" if "packing_fraction" in p else "default phi")
    seed = f" seed {case.spec.seed}" if case.spec.seed != 1 else ""
    seed += f" {case.spec.size}" if case.spec.size != "demo" else ""  # one label per case of a campaign
    cont = " (continued)" if case.spec.continuation else ""
    return f"{case.scene} {case.material} {what}{seed}{cont}"


def _base_centres_z(store: Path) -> float:
    """Mean height (m) of the frozen base particles' centres in the store's first frame."""
    with StoreSource(store) as src:
        return float(np.mean(src.frame(0).position[src.system.is_boundary, 2]))


def ratio_errors(tau_t: np.ndarray, p_t: np.ndarray, rate_t: np.ndarray, diameter_m: float,
                 solid_density_kg_m3: float, coordinate_m: np.ndarray, support_m: float) -> dict:
    """:func:`_ratio_errors` with the warnings of bins that are empty in some frames silenced (NaN there
    is expected and left out)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _ratio_errors(tau_t, p_t, rate_t, diameter_m, solid_density_kg_m3, coordinate_m, support_m)


def _ratio_errors(tau_t: np.ndarray, p_t: np.ndarray, rate_t: np.ndarray, diameter_m: float,
                  solid_density_kg_m3: float, coordinate_m: np.ndarray, support_m: float) -> dict:
    """mu = <tau>/<p> and I = |<gamma_dot>| d / sqrt(<p>/rho_s) per bin: their errors and covariance
    from the frames (F, n) linearised about the means, mu' = (tau - mu p)/<p> and
    I' = I (gamma_dot/<gamma_dot> - p/(2 <p>)), block-averaged with one block size for both (so that
    the block means give the covariance): the fluctuations tau and p share are seen.

    ``common_mode``: the correlation of mu's block means between bins further apart than the CG
    kernel's support (``support_m``, where the kernel alone correlates nothing), averaged over those
    pairs, in [0, 1): the part of the error the whole profile shares (the layer's collective
    fluctuations). None with fewer than 3 blocks."""
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # bins without grains in some frames: NaN, left out
        tm, pm, gm = (np.nanmean(a, axis=0) for a in (tau_t, p_t, rate_t))
        mu = tm / pm
        I = np.abs(gm) * diameter_m / np.sqrt(pm / solid_density_kg_m3)
        mu_t = (tau_t - mu * p_t) / pm
        I_t = I * (rate_t / gm - 0.5 * p_t / pm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # bins without grains in some frames: NaN, left out
        a, b = block_average(mu_t), block_average(I_t)
        size = max(a.block_size, b.block_size)
        a, b = block_average(mu_t, size), block_average(I_t, size)
    nb = a.n_blocks
    F = nb * size
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ma = np.nanmean(mu_t[:F].reshape((nb, size) + mu_t.shape[1:]), axis=1)
        mb = np.nanmean(I_t[:F].reshape((nb, size) + I_t.shape[1:]), axis=1)
        cov = np.nansum((ma - ma.mean(axis=0)) * (mb - mb.mean(axis=0)), axis=0) / (nb - 1) / nb if nb >= 2 else \
            np.full(mu.shape, np.nan)
    common = common_mode(ma, coordinate_m, support_m)
    return {"mu_se": a.error, "inertial_number_se": b.error, "cov_mu_I": cov, "common_mode": common}


def common_mode(block_means: np.ndarray, coordinate_m: np.ndarray, support_m: float) -> float | None:
    """The correlation of block means (n_blocks, n_bins) between bins further apart than ``support_m``
    (where the CG kernel alone correlates nothing), averaged over those pairs and clipped to [0, 0.99]:
    the part of the error the whole profile shares. None with fewer than 3 blocks or no such pair."""
    if block_means.shape[0] < 3:
        return None
    ok = np.all(np.isfinite(block_means), axis=0) & (np.nanstd(block_means, axis=0) > 0)
    if ok.sum() < 2:
        return None
    C = np.corrcoef(block_means[:, ok], rowvar=False)
    x = coordinate_m[ok]
    far = np.abs(x[:, None] - x[None, :]) > support_m
    return float(np.clip(np.mean(C[far]), 0.0, 0.99)) if far.any() else None


def _velocity_common_mode(series: np.ndarray, coordinate_m: np.ndarray, support_m: float, flowing) -> float | None:
    """:func:`common_mode` of the flow velocity's block means (series (F, n)), over the flowing bins."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        b = block_average(series).block_size
        nb = series.shape[0] // b
        if nb < 3:
            return None
        means = np.nanmean(series[: nb * b].reshape((nb, b) + series.shape[1:]), axis=1)
        return common_mode(means[:, flowing], coordinate_m[flowing], support_m)


def analyses(scene: str, material, frames) -> list:
    """The three analyses of one pass a :class:`SteadyProfile` is built from (a pipeline adds them to its
    own pass): the time-averaged CG profile (density, velocity, kinetic + contact stress), the stress
    budget (the pairs' dissipation density, the total stress per frame) and the velocity per frame."""
    geometry = "profile:z" if scene == "inclined" else "radial:z"
    options = FieldsOptions(geometry=geometry, fields=("density", "velocity", "kinetic_stress", "contact_stress"),
                            average="time")
    return [FieldsAnalysis(options, frames), StressBudgetAnalysis(options, PairLaw(material.contact), frames),
            FieldsAnalysis(replace(options, fields=("velocity",), average="none"), frames)]


def profile_from_results(scene: str, label: str, material_name: str, material, params, attrs: dict, system,
                         results: list, nu_kernel_m2_s: float, base_surface_z: float | None = None) -> SteadyProfile:
    """The :class:`SteadyProfile` of one steady flow from the results of :func:`analyses` (in their
    order). ``params``: the scene's parameters (theta_deg; radius, length); ``attrs``: the store's root
    attributes (its steady-state verdict, the base's surface); ``system``: the pass's
    ``coarse.analysis.System``; ``nu_kernel_m2_s`` the kernel's nu at the DEM's state;
    ``base_surface_z`` (m) for stores that do not record it."""
    prof, budget, each = results
    verdict = attrs.get("steady_state") or {}
    steady = (verdict.get("verdict") if isinstance(verdict, dict) else str(verdict)) == "steady"
    d = material.particles.diameter
    rho_s = material.particles.density
    coord = np.asarray(prof.coords["z" if scene == "inclined" else "r"], dtype=float)
    rho, rho_se = np.asarray(prof.fields["density"]), np.asarray(prof.errors["density"])
    vel, vel_se = np.asarray(prof.fields["velocity"]), np.asarray(prof.errors["velocity"])
    stress, stress_se = budget.total, budget.errors["total"]
    dis = sum(budget.dissipation[k] for k in DISSIPATION)
    dis_se = np.sqrt(sum(budget.dissipation_errors[k] ** 2 for k in DISSIPATION))
    g = float(np.linalg.norm(system.gravity))
    # the shear rate frame by frame, then its time mean and block error (module doc of reports.fits.mu_of_i)
    flow = 0 if scene == "inclined" else 2
    per_frame = np.gradient(np.asarray(each.fields["velocity"])[:, :, flow], coord, axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # bins without grains in some frames: NaN, left out
        rate = block_average(per_frame)
    tau_t = -budget.total_per_frame[:, :, flow, 2 if scene == "inclined" else 0]
    p_t = budget.total_per_frame[:, :, 2, 2] if scene == "inclined" else budget.total_per_frame[:, :, 0, 0]
    errors = ratio_errors(tau_t, p_t, per_frame, d, rho_s, coord, 2.0 * float(prof.kernel.cutoff) + float(coord[1] - coord[0]))
    support = 2.0 * float(prof.kernel.cutoff) + float(coord[1] - coord[0])
    u_t = np.asarray(each.fields["velocity"])[:, :, flow]
    u_common = _velocity_common_mode(u_t, coord, support, np.all(np.isfinite(u_t), axis=0))
    # the profile relative to the models' boundary value, frame by frame: its errors are those a
    # comparison with a model that takes its boundary value from the same profile must use
    x_b = 0.0 if scene == "inclined" else coord[coord <= float(params.radius)].max()
    z_b = x_b + (float((attrs.get("scene_attrs") or {}).get("base_surface_z", base_surface_z or 0.0))
                 if scene == "inclined" else 0.0)
    rel_t = np.stack([row - np.interp(z_b, coord[np.isfinite(row)], row[np.isfinite(row)])
                      if np.isfinite(row).sum() >= 2 else np.full(row.shape, np.nan) for row in u_t])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        shape_se = block_average(rel_t).error
    shape_common = _velocity_common_mode(rel_t, coord, support, np.all(np.isfinite(rel_t), axis=0))
    common = dict(label=label, material=material_name, diameter_m=d, solid_density_kg_m3=rho_s, gravity_m_s2=g,
                  velocity_common_mode=u_common, velocity_shape_se_m_s=shape_se,
                  velocity_shape_common_mode=shape_common,
                  kernel_cutoff_m=float(prof.kernel.cutoff), bin_width_m=float(coord[1] - coord[0]),
                  nu_kernel_m2_s=float(nu_kernel_m2_s), steady=steady,
                  density_kg_m3=rho, density_se_kg_m3=rho_se, dissipation_w_m3=dis, dissipation_se_w_m3=dis_se,
                  shear_rate_1_s=rate.mean, shear_rate_se_1_s=rate.error, **errors)
    if scene == "inclined":
        recorded = (attrs.get("scene_attrs") or {}).get("base_surface_z", base_surface_z)
        if recorded is None:
            raise DemInputError("base_surface_z = None: the store does not record the base's surface; give it (m)")
        y = coord - float(recorded)
        inside = (y > 0) & np.isfinite(rho)
        rho_bulk = float(np.median(rho[inside & (rho > 0.1 * np.nanmax(rho))]))
        dense = inside & (rho >= SURFACE_FRACTION * rho_bulk)
        h = float(y[dense].max())
        length = system.domain.length
        return SteadyProfile(scene="inclined", coordinate_m=y, velocity_m_s=vel[:, 0], velocity_se_m_s=vel_se[:, 0],
                             shear_stress_pa=-stress[:, 0, 2], shear_stress_se_pa=stress_se[:, 0, 2],
                             normal_stress_pa=stress[:, 2, 2], normal_stress_se_pa=stress_se[:, 2, 2],
                             theta_deg=float(params.theta_deg), surface_m=h,
                             cross_section_m2=float(length[0] * length[1]), **common)
    return SteadyProfile(scene="tube", coordinate_m=coord, velocity_m_s=vel[:, 2], velocity_se_m_s=vel_se[:, 2],
                         shear_stress_pa=-stress[:, 2, 0], shear_stress_se_pa=stress_se[:, 2, 0],
                         normal_stress_pa=stress[:, 0, 0], normal_stress_se_pa=stress_se[:, 0, 0],
                         radius_m=float(params.radius), length_m=float(params.length), **common)


def steady_profile(case: Case) -> SteadyProfile:
    """One pass over the case's store (the steady window, the last half of the frames): :func:`analyses`,
    then :func:`profile_from_results`."""
    scene = get_scene(case.scene)
    params, material = scene.make_params(scene_overrides(case.spec), case.spec.size)
    with RunStore(case.store) as st:
        attrs, n_frames = st.attrs, st.n_frames
    frames = slice(min(n_frames - 1, int(round(n_frames * (1.0 - WINDOW_FRACTION)))), None)
    with StoreSource(case.store) as src:
        system = src.system
        results = run_pass(src, analyses(case.scene, material, frames))
    base = None
    if case.scene == "inclined" and "base_surface_z" not in (attrs.get("scene_attrs") or {}):
        # older stores: the mean base-centre height of the first frame + d/2 (as dem_cases.pipeline.inclined)
        base = _base_centres_z(case.store) + 0.5 * material.particles.diameter
    return profile_from_results(case.scene, short_label(case), case.material, material, params, attrs, system, results,
                                float(case.record["kernel"]["nu_cubature"]), base)


def analyse(paths, figure_path=None, progress=True) -> dict:
    """Everything the command prints, as a JSON-ready dict (module doc)."""
    say = (lambda *a: print(*a, file=sys.stderr, flush=True)) if progress else (lambda *a: None)
    cases = find_cases(paths)
    profiles, dem_times = [], {}
    for c in cases:
        t0 = time.perf_counter()
        profiles.append(steady_profile(c))
        status = json.loads((c.store.parent / "status.json").read_text()) if (c.store.parent / "status.json").is_file() else {}
        dem_times[short_label(c)] = {"case": c.label, "dem_wall_time_s": status.get("wall_time_s"),
                              "preparation_wall_time_s": (status.get("preparation") or {}).get("wall_time_s"),
                              "preparation_reused": (status.get("preparation") or {}).get("reused"),
                              "n_procs": status.get("n_procs"), "n_atoms": status.get("n_atoms"),
                              "analysis_s": time.perf_counter() - t0}
        say(f"  read {c.label}: {time.perf_counter() - t0:.1f} s")
    locals_ = [local_rheology(p) for p in profiles]
    fits, laws, out_fits = {}, {}, {}
    for mat in sorted({p.material for p in profiles}):
        incl = [l for p, l in zip(profiles, locals_) if p.material == mat and p.scene == "inclined"]
        if incl:
            fits[mat] = fit_mu_i(incl)
            out_fits[mat] = {"on": "inclined", **fits[mat].to_json()}
            used = [float(np.nanmax(l.inertial_number[l.used])) for l in incl if l.n_used]
            # no bin of any inclined flow in the fit: no law to predict with (the fit says why)
            chosen = fits[mat].law_for_prediction(max(used)) if used else None
            if chosen is not None:
                mp = next(p for p in profiles if p.material == mat)
                laws[mat] = MuILaw(*chosen[:3], mp.diameter_m, mp.solid_density_kg_m3)
                out_fits[mat]["law_for_prediction"] = {"mu_s": chosen[0], "mu_2": chosen[1], "I_0": chosen[2],
                                                       "what": chosen[3]}
    # the pair law decides which mu(I) applies: the tube's material differs from paper only at the wall
    law_of = {m: laws.get(m) or laws.get(_pair_material(m)) for m in {p.material for p in profiles}}
    # every scene of one pair law on one curve: the collapse (or not); only where there is more than one scene
    collapse = {}
    for mat in sorted({_pair_material(p.material) for p in profiles}):
        mine = [l for p, l in zip(profiles, locals_) if _pair_material(p.material) == mat]
        if len({l.scene for l in mine}) > 1:
            collapse[mat] = fit_mu_i(mine)
    rows, powers, unsteady = [], [], [p.label for p in profiles if not p.steady]
    for p in profiles:
        if not p.steady:  # the models and the balance describe steady flows
            continue
        law = law_of.get(p.material)
        src = p.material if p.material in laws else _pair_material(p.material)
        source = f"inclined flows of {src}: " + ", ".join(
            f"{q.theta_deg:g} deg" for q in profiles if q.scene == "inclined" and q.material == src and q.steady)
        mine = compare_models(p, law, source)
        rows += mine
        fit = fits.get(src)
        if law is not None and p.scene == "tube":  # the wall layer as a boundary condition, the bulk as mu(I)
            rows += compare_models(p, law, source, models=(MODELS[1], MODELS[2] + ", bulk r <= R - 1 d"),
                                   wall_layer_d=1.0)
        if (law is not None and fit is not None and fit.law.meaningful and mine[-1]["verdict"].startswith("fails: no steady")):
            # how close the prediction is to having one: the same law with mu_2 one standard error higher
            up = MuILaw(law.mu_s, law.mu_2 + fit.law.error("mu_2"), law.I_0, law.diameter_m, law.solid_density_kg_m3)
            rows += compare_models(p, up, source + " (mu_2 + 1 se)",
                                   models=(MODELS[2] + " (sensitivity: mu_2 + 1 se)",))
        powers.append(power_balance(p))
    if figure_path:
        figure(locals_, {f"{m} (inclined)": l for m, l in laws.items()}, figure_path)
    return {"cases": [p.label for p in profiles], "not_steady": unsteady, "dem": dem_times, "fits": out_fits,
            "fit_all_scenes": {m: f.to_json() for m, f in collapse.items()}, "comparison": rows, "power_balance": powers,
            "local": [l.to_json() for l in locals_], "steady": {p.label: p.steady for p in profiles},
            "_fit_objects": (fits, collapse)}


#: Where a campaign keeps its dense-flow comparison (``<output>/analyses/mu_of_i.json``), which the page shows.
ANALYSIS_FILE = Path("analyses") / "mu_of_i.json"


def campaign_analysis(output: Path) -> Path | None:
    """The dense-flow comparison of a campaign's steady inclined and tube flows (:func:`analyse`),
    written to ``output/analyses/mu_of_i.json`` (atomically; the per-bin data left out) for the
    page's table of the three models. None, and an earlier file removed, when the campaign has no
    steady inclined or tube case (the models describe steady flows)."""
    output = Path(output)
    target = output / ANALYSIS_FILE
    steady = []
    for c in json.loads((output / "campaign.json").read_text()).get("cases", []):
        rec_path = output / c["dir"] / "record.json"
        if c["spec"]["scene"] in SCENES and rec_path.is_file():
            rec = json.loads(rec_path.read_text())
            steady.append((rec.get("dem") or {}).get("steady_state") == "steady")
    if not any(steady):
        target.unlink(missing_ok=True)
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)  # empty bins (NaN) in the per-frame means
        res = analyse([output], progress=False)
    res.pop("_fit_objects")
    res.pop("local")
    for row in res["comparison"]:  # the curves stay in the command's --json, not on the page
        row.pop("x_m", None)
        row.pop("u_m_s", None)
    target.parent.mkdir(exist_ok=True)
    write_text_atomic(target, json.dumps(res, indent=1, default=_json_default))
    return target


def _pair_material(material: str) -> str:
    """A material whose pair law is another's with only its wall changed (``paper_sticky_wall``: paper)."""
    return material.split("_sticky_wall")[0]


def main(argv=None) -> int:
    warnings.filterwarnings("ignore", category=RuntimeWarning)  # empty bins (NaN) in the per-frame means
    ap = argparse.ArgumentParser(prog="python -m dem_cases.mu_of_i", description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="+", help="campaign output or case directories")
    ap.add_argument("--json", metavar="FILE", help="write every number (and the per-bin data) as JSON")
    ap.add_argument("--figure", metavar="FILE", help="mu against I of every case and the fitted laws (PNG/SVG)")
    args = ap.parse_args(argv)
    res = analyse(args.paths, args.figure)
    fits, collapse = res.pop("_fit_objects")
    for mat, fit in fits.items():
        print(format_fit(f"the inclined flows of {mat}", fit, fit.cases))
    for mat, fit in collapse.items():
        print(format_fit(f"every scene of the {mat} pair law (the collapse check)", fit, fit.cases))
    if res["not_steady"]:
        print("not steady (no comparison, no power balance): " + ", ".join(res["not_steady"]))
    for mat, f in res["fits"].items():
        if "law_for_prediction" in f:
            lp = f["law_for_prediction"]
            print(f"mu(I) of {mat} for the predictions: mu_s = {lp['mu_s']:.4g}, mu_2 = {lp['mu_2']:.4g}, "
                  f"I_0 = {lp['I_0']:.4g} ({lp['what']})")
    print()
    print(format_table(res["comparison"]))
    print()
    for pb in res["power_balance"]:
        print(format_power(pb))
    print()
    for label, t in res["dem"].items():
        print(f"DEM {label}: {t['dem_wall_time_s']:.0f} s on {t['n_procs']} rank(s), {t['n_atoms']} atoms"
              + (f" (preparation {t['preparation_wall_time_s']:.0f} s, shared)" if t.get("preparation_reused") else ""))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1, default=_json_default))
    return 0


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(type(o))


if __name__ == "__main__":
    sys.exit(main())
