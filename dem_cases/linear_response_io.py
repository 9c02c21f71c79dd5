"""The linear response of a stored shear-wave packing: store -> arrays -> ``continuum.linear_response``
-> the ring-down fit of ``reports.fits.ringdown``, beside the DEM's own fit. SI units.

From the first frame of the production (t = 0: the prepared packing with the imposed mode's
velocities) the reader takes positions, radii, masses, the contact list with overlaps, Coulomb
flags and (``tangential history``) springs, the velocities and the angular velocities, the box and
the material as the run used it. The linear system is integrated with the DEM's own time step from
the DEM's own velocities, and each mode is projected as LIGGGHTS' thermo does
(A_m = 2 <v_c sin(k_m (z - z_lo))>) at the thermo's steps; the series is fitted by ``fit_ringdown``
exactly as the shear-wave pipeline fits the DEM's. Three variants:

* ``full``: K (springs with the law's tangent stiffness, prestress) and C (dashpots);
* ``no_damping``: C = 0, so every decay of the mode is transfer into the packing's other vibrations;
* ``affine``: the damping matrix alone on the affine motion (the kernel's assumption):
  Gamma = phi^T C phi / (2 phi^T M phi) for phi_i = sin(k z_i) along the polarisation, no rotation.

``python -m dem_cases.linear_response_io RUN.h5 [--json]`` prints Gamma per mode (1/s) and its nu
(Kelvin-Voigt reading nu = 2 Gamma/k^2, or (27)'s Gamma/k^2 for an overdamped fit) for the DEM and the
three variants, and the frame-by-frame agreement of the full linear series with the DEM's.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from continuum.linear_response import (LinearSystem, affine_damping_rate, assemble, coulomb_excess, integrate,
                                       linearised_contacts, minimum_image, mode_projection, mode_shape)
from continuum.forcelaw import Pair, pair_coefficients
from continuum.material import material_from_dict
from dem_cases.errors import DemInputError
from dem_cases.store import RunStore
from reports.fits.dispersion import PowerLaw, at_matched_frequency, combine_exponents, fit_power_law
from reports.fits.ringdown import fit_ringdown

VARIANTS = ("full", "no_damping", "affine")


def read_packing(store_path, frame: int = 0) -> dict:
    """The arrays of one stored frame that the linear system needs (module doc), SI units."""
    with RunStore(store_path) as rs:
        attrs = rs.attrs
        if attrs.get("scene") != "shear_wave":
            raise DemInputError(f"{store_path}: scene {attrs.get('scene')!r}; the linear response reads a shear_wave "
                                f"run store")
        f = rs.frame(frame)
        c = rs.contacts(frame)
        th = rs.thermo()
        box = rs.box
    material = material_from_dict(attrs["material"], source=str(store_path))
    row = {int(a): k for k, a in enumerate(f.ids)}
    i = np.array([row[int(a)] for a in c["id_i"]], int)
    j = np.array([row[int(a)] for a in c["id_j"]], int)
    params = attrs["params"]
    sa = attrs["scene_attrs"]
    return dict(material=material, position=f.position, velocity=f.velocity, omega=f.omega, radius=f.radius,
                mass=f.mass, types=f.types, i=i, j=j, delta_dump=np.asarray(c["delta"], float),
                capped=np.asarray(c["capped"], bool), box_lo=box.lo, box_hi=box.hi,
                periodic=box.periodic, dt=float(attrs["timestep_s"]), thermo=th, step=f.step,
                force_tangential=np.asarray(c["force_tangential"], float),
                modes=list(sa["mode_numbers"]), wavenumbers=[float(k) for k in sa["wavenumbers"]],
                polarization=params["polarization"], params=params, force=np.asarray(c["force"], float))


def build_system(pk: dict, prestress: bool = True, with_contacts: bool = False):
    """The LinearSystem of a ``read_packing`` result: overlaps from the float64 positions (minimum
    image), the material's particle law, the stored Coulomb flags and springs."""
    length = pk["box_hi"] - pk["box_lo"]
    x, rad = pk["position"], pk["radius"]
    i, j = pk["i"], pk["j"]
    d = minimum_image(x[i] - x[j], length, pk["periodic"])
    delta = rad[i] + rad[j] - np.linalg.norm(d, axis=1)
    law = pk["material"].contact
    delta = np.clip(delta, 0.0, None)
    ft_el = elastic_tangential_force(pk, d, delta) if law.tangential_model.history else None
    contacts = linearised_contacts(law, i, j, rad, pk["mass"], delta, pk["capped"], tangential_force_N=ft_el)
    system = assemble(x, rad, pk["mass"], contacts, length, pk["periodic"], law.rotation, prestress)
    system.info.update(overlap_difference_to_dump_m=float(np.max(np.abs(delta - pk["delta_dump"]))) if len(delta) else 0.0,
                       non_positive_overlaps=int(np.sum(delta <= 0)))
    return (system, contacts) if with_contacts else system


def elastic_tangential_force(pk: dict, d, delta) -> np.ndarray:
    """The elastic part -k_t xi of each ``history`` contact's tangential force at t = 0 (N, on i).

    The store does not keep the spring; it keeps the force that acted at step 0, which LIGGGHTS
    evaluated with v(0): -k_t xi - gamma_t v_tr below the Coulomb cap, the spring rescaled to the
    cap (no dashpot) on it. So the elastic part is the stored force plus gamma_t v_tr(0) where the
    contact was not capped, and the stored force where it was."""
    law = pk["material"].contact
    i, j = pk["i"], pk["j"]
    rad, m = pk["radius"], pk["mass"]
    r = np.linalg.norm(d, axis=1)
    n = d / r[:, None]
    v = pk["velocity"]
    vr = v[i] - v[j]
    vt = vr - np.einsum("ij,ij->i", vr, n)[:, None] * n
    if law.rotation and pk["omega"] is not None:
        w = pk["omega"]
        wr = ((rad[i] - 0.5 * delta)[:, None] * w[i] + (rad[j] - 0.5 * delta)[:, None] * w[j]) / r[:, None]
        vt = vt - np.cross(wr, d)
    gt = pair_coefficients(law, Pair(rad[i], m[i], rad[j], m[j]), delta)[3]
    stored = np.asarray(pk["force_tangential"], float)
    return np.where(pk["capped"][:, None], stored, stored + gt[:, None] * vt)


def opened_contacts(pk: dict):
    """A projection (positions, velocities) -> how many of the packing's contacts are open at those
    positions (exact overlaps, minimum image): the one nonlinearity the linear model cannot follow
    (it keeps an opened contact as a spring in tension)."""
    ci, cj = pk["i"], pk["j"]
    r_sum = pk["radius"][ci] + pk["radius"][cj]
    length = pk["box_hi"] - pk["box_lo"]

    def opened(pos, vel):
        dd = minimum_image(pos[ci] - pos[cj], length, pk["periodic"])
        return float(np.sum(np.linalg.norm(dd, axis=1) > r_sum))
    return opened


def opened_summary(counts, time_s) -> dict:
    """{max, first_time_s} of an ``opened_contacts`` series sampled at ``time_s`` (s)."""
    counts = np.asarray(counts)
    first = np.flatnonzero(counts > 0)
    return {"max": int(counts.max()) if len(counts) else 0,
            "first_time_s": float(np.asarray(time_s)[first[0]]) if len(first) else None}


def initial_velocity(pk: dict, system: LinearSystem) -> np.ndarray:
    v = pk["velocity"].ravel()
    if system.rotation:
        w = pk["omega"] if pk["omega"] is not None else np.zeros_like(pk["velocity"])
        v = np.concatenate([v, w.ravel()])
    return v.astype(float)


def _fit_entry(rd, k):
    ok = rd.raw.meaningful
    g = rd.raw.value("gamma_1_s") if ok else math.nan
    se = rd.raw.error("gamma_1_s") if ok else math.nan
    factor = 0.5 if rd.kind == "oscillatory" else 1.0
    return {"kind": rd.kind, "meaningful": bool(ok), "gamma_1_s": g, "gamma_se_1_s": se,
            "omega_rad_s": rd.raw.value("omega_rad_s") if ok and rd.kind == "oscillatory" else None,
            "nu_m2_s": g / (factor * k * k) if ok else math.nan, "nu_se_m2_s": se / (factor * k * k) if ok else math.nan,
            "reason": rd.raw.reason, "gamma_fitted_1_s": _fitted_rate(rd)}


def _fitted_rate(rd) -> float | None:
    """The fitted rate (1/s) even where the fit gives no viscosity (e.g. a mode that does not decay)."""
    for f in (rd.raw, rd.oscillator if rd.kind == "oscillatory" else rd.decay):
        if f is not None and f.meaningful:
            return float(f.value("gamma_1_s"))
    return None


def linear_ringdown(store_path, prestress: bool = True, variants=VARIANTS) -> dict:
    """Per mode the DEM fit and the linear response's, for each of ``variants`` (module doc).

    Returns dict(modes=[{mode, k_1_m, dem, full, no_damping, affine}], agreement (the full linear
    series against the DEM's, per mode: the largest |A_lin - A_DEM| over the largest |A_DEM|, and the
    rms relative to the rms of A_DEM), system info, stability, wall times (s))."""
    t0 = time.perf_counter()
    pk = read_packing(store_path)
    system, contacts = build_system(pk, prestress, with_contacts=True)
    t_build = time.perf_counter() - t0
    th = pk["thermo"]
    steps = np.asarray(th["step"], int)
    keep = steps >= 0
    steps = steps[keep]
    dt = pk["dt"]
    t = steps * dt
    comp = 0 if pk["polarization"] == "transverse" else 2
    lo, length = pk["box_lo"], pk["box_hi"] - pk["box_lo"]
    proj = {m: (lambda pos, vel, k=k: mode_projection(pos, vel, lo, length, k, comp))
            for m, k in zip(pk["modes"], pk["wavenumbers"])}
    opened = opened_contacts(pk)
    v0 = initial_velocity(pk, system)
    trajectories, walls, stab = {}, {}, {}
    for name in variants:
        if name == "affine":
            continue
        sysv = system if name == "full" else system.with_damping(None)
        t1 = time.perf_counter()
        mu = pk["material"].contact.friction
        mon = {} if mu is None or not pk["material"].contact.tangential_model.force else {
            "over_cap": lambda q, v: coulomb_excess(sysv, contacts, mu, q, v)}
        tr = integrate(sysv, v0, dt, int(steps.max()), steps, {**proj, "opened": opened}, monitors=mon)
        walls[name] = time.perf_counter() - t1
        trajectories[name], stab[name] = tr, tr.stability
    rows, agreement = [], {}
    for m, k in zip(pk["modes"], pk["wavenumbers"]):
        y_dem = np.asarray(th[f"mode{m}_sin"], float)[keep]
        row = {"mode": m, "k_1_m": k, "dem": _fit_entry(fit_ringdown(t, y_dem, k, polarisation=pk["polarization"]), k)}
        for name, tr in trajectories.items():
            row[name] = _fit_entry(fit_ringdown(t, tr.modes[m], k, polarisation=pk["polarization"]), k)
        if "affine" in variants:
            a = affine_damping_rate(system, mode_shape(system, lo, k, comp))
            row["affine"] = {"kind": "affine", "meaningful": True, "gamma_1_s": a["gamma_1_s"], "gamma_se_1_s": 0.0,
                             "omega_rad_s": a["omega0_rad_s"], "nu_m2_s": 2 * a["gamma_1_s"] / k**2,
                             "nu_se_m2_s": 0.0, "reason": "Kelvin-Voigt reading of the affine oscillator"}
        if "full" in trajectories:
            diff = trajectories["full"].modes[m] - y_dem
            agreement[m] = {"max_abs_over_max_dem": float(np.max(np.abs(diff)) / np.max(np.abs(y_dem))),
                            "rms_over_rms_dem": float(np.sqrt(np.mean(diff**2)) / np.sqrt(np.mean(y_dem**2)))}
        rows.append(row)
    contacts_opened = {}
    for name, tr in trajectories.items():
        contacts_opened[name] = opened_summary(tr.modes["opened"], t)
        if "over_cap" in tr.modes:
            over = tr.modes["over_cap"]
            k_over = np.flatnonzero(over > 0)
            contacts_opened[name].update(over_coulomb_max=int(over.max()),
                                         over_coulomb_first_time_s=float(t[k_over[0]]) if len(k_over) else None)
    exponents = {}
    for name in ("dem", "full", "no_damping"):
        if all(name in r for r in rows):
            pl = fit_power_law([r["k_1_m"] for r in rows], [r[name]["gamma_1_s"] for r in rows],
                               [r[name]["gamma_se_1_s"] for r in rows])
            exponents[name] = pl.to_json()
            exponents[name]["_fit"] = pl
    return {"store": str(store_path), "polarization": pk["polarization"], "exponents": exponents,
            "seed": pk["params"].get("seed"), "material": pk["params"].get("material"),
            "contacts_opened": contacts_opened, "n_particles": system.n_particles,
            "n_dof": system.n_dof, "n_contacts": system.n_contacts, "n_sliding": system.n_sliding,
            "rotation": system.rotation, "timestep_s": dt, "n_steps": int(steps.max()), "modes": rows,
            "agreement": agreement, "info": system.info, "stability": stab,
            "wall_time_s": {"build": t_build, **walls}}


def _fmt(e):
    if not e["meaningful"]:
        g = e.get("gamma_fitted_1_s")
        return f"{g:9.4g} {'(no nu)':>10s} {e['kind'][:4]:>4s}" if g is not None else f"{'n/a':>25s}"
    return f"{e['gamma_1_s']:9.4g} {e['nu_m2_s']:10.4g} {e['kind'][:4]:>4s}"


def render(res: dict) -> str:
    lines = [f"{res['store']}: {res['n_particles']} grains, {res['n_dof']} unknowns, {res['n_contacts']} contacts "
             f"({res['n_sliding']} sliding, {res['info']['rattlers']} rattlers), {res['polarization']}, "
             f"{res['n_steps']} steps of {res['timestep_s']:.4g} s",
             f"{'mode':>4s} {'k (1/m)':>9s} | " + " | ".join(f"{n:^25s}" for n in ("DEM", "linear, full",
                                                                                  "linear, C = 0", "affine C only")),
             f"{'':>4s} {'':>9s} | " + " | ".join(f"{'Gamma 1/s':>9s} {'nu m2/s':>10s} {'kind':>4s}" for _ in range(4))]
    for r in res["modes"]:
        lines.append(f"{r['mode']:4d} {r['k_1_m']:9.4g} | " + " | ".join(
            _fmt(r[n]) if n in r else f"{'-':>25s}" for n in ("dem", "full", "no_damping", "affine")))
    for m, a in res["agreement"].items():
        lines.append(f"mode {m}: full linear vs DEM, frame by frame: max |diff| = {100 * a['max_abs_over_max_dem']:.3g} % "
                     f"of max |A_DEM|, rms {100 * a['rms_over_rms_dem']:.3g} %")
    op = res.get("contacts_opened", {}).get("full")
    if op:
        lines.append(f"contacts opened along the full linear trajectory: at most {op['max']} of {res['n_contacts']}"
                     + (f", the first at t = {op['first_time_s']:.3g} s" if op["first_time_s"] is not None else ""))
        if "over_coulomb_max" in op:
            lines.append(f"sticking contacts above the Coulomb limit along it: at most {op['over_coulomb_max']}"
                         + (f", the first at t = {op['over_coulomb_first_time_s']:.3g} s"
                            if op["over_coulomb_first_time_s"] is not None else ""))
    for name, e in res.get("exponents", {}).items():
        lines.append(f"Gamma = a k^p, {name}: {e['verdict']}")
    st = res["stability"].get("full")
    if st:
        lines.append(f"stability: dt = {st['dt_s']:.4g} s, 2/omega_max = {st['undamped_s']:.4g} s, 2/c_max = "
                     f"{st['dashpot_s']:.4g} s, energy rise {st['energy_rise_relative']:.2g} of E(0) "
                     f"({'passed' if st['energy_check_passed'] else 'FAILED'})")
    w = res["wall_time_s"]
    lines.append("wall time: " + ", ".join(f"{k} {v:.3g} s" for k, v in w.items()))
    return "\n".join(lines)


def over_seeds(results: list[dict]) -> dict:
    """The exponent p of Gamma = a k^p combined over runs (seeds) of one polarisation, per variant
    (``reports.fits.dispersion.combine_exponents``)."""
    out = {}
    for pol in sorted({r["polarization"] for r in results}):
        runs = [r for r in results if r["polarization"] == pol]
        for name in ("dem", "full", "no_damping"):
            fits = [r["exponents"][name]["_fit"] for r in runs if name in r["exponents"]]
            if fits:
                out[f"{pol}, {name}"] = combine_exponents(fits)
    return out


def matched_frequency(transverse: dict, longitudinal: dict, variant: str = "dem") -> dict:
    """The two polarisations of one packing (two ``linear_ringdown`` results) at one frequency:
    c = omega/k of each polarisation's mode 1, omega where the transverse law's highest mode meets
    the longitudinal law's lowest (the geometric mean of c_T k_max and c_L k_min: the laws overlap
    in frequency only if c_L k_min < c_T k_max), ``reports.fits.dispersion.at_matched_frequency``."""
    def speed(res):
        row = res["modes"][0][variant]
        return row["omega_rad_s"] / res["modes"][0]["k_1_m"] if row["meaningful"] and row["omega_rad_s"] else None
    ct, cl = speed(transverse), speed(longitudinal)
    ft = transverse["exponents"].get(variant, {}).get("_fit")
    fl = longitudinal["exponents"].get(variant, {}).get("_fit")
    if not (ct and cl and ft is not None and fl is not None and ft.meaningful and fl.meaningful):
        return {"meaningful": False, "reason": "a polarisation has no wave speed or no power law"}
    omega = float(np.sqrt(ct * max(ft.k_1_m) * cl * min(fl.k_1_m)))
    return {"c_transverse_m_s": ct, "c_longitudinal_m_s": cl, "speed_ratio": cl / ct,
            **at_matched_frequency(ft, ct, fl, cl, omega)}


def _public(res: dict) -> dict:
    """``res`` without the fit objects (JSON)."""
    return {**res, "exponents": {k: {kk: vv for kk, vv in v.items() if not isinstance(vv, PowerLaw)}
                                 for k, v in res["exponents"].items()}}


def analyse_stores(stores, analyse) -> list | None:
    """``analyse(Path)`` of every store, in order; None once one is refused, after its one error line
    on stderr (the commands then exit with 2)."""
    try:
        return [analyse(Path(s)) for s in stores]
    except DemInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dem_cases.linear_response_io",
                                 description="linear response of stored shear-wave packings against their DEM ring-downs")
    ap.add_argument("stores", nargs="+", help="shear_wave run.h5 files (seeds: the exponent is combined over them)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--no-prestress", action="store_true", help="leave the geometric term of the contact forces out")
    a = ap.parse_args(argv)
    results = analyse_stores(a.stores, lambda path: linear_ringdown(path, prestress=not a.no_prestress))
    if results is None:
        return 2
    combined = over_seeds(results) if len(results) > 1 else {}
    pairs = {}
    for r in results:
        pairs.setdefault((r["seed"], r["material"]), {})[r["polarization"]] = r
    matched = {f"seed {key[0]}, {v}": matched_frequency(p["transverse"], p["longitudinal"], v)
               for key, p in pairs.items() if len(p) == 2 for v in ("dem", "full")}
    if a.json:
        print(json.dumps({"runs": [_public(r) for r in results], "over_seeds": combined, "matched_frequency": matched},
                         indent=1, default=float))
        return 0
    print("\n\n".join(render(r) for r in results))
    for name, c in combined.items():
        if c["n_runs"] > 1:
            print(f"over {c['n_runs']} runs, {name}: {c['verdict']}")
    for name, mf in matched.items():
        if mf.get("meaningful"):
            print(f"{name}: at omega = {mf['omega_rad_s']:.4g} rad/s (c_L/c_T = {mf['speed_ratio']:.3g}) Gamma_T = "
                  f"{mf['gamma_transverse_1_s']:.4g} +- {mf['gamma_transverse_se_1_s']:.2g}, Gamma_L = "
                  f"{mf['gamma_longitudinal_1_s']:.4g} +- {mf['gamma_longitudinal_se_1_s']:.2g} 1/s, L/T = "
                  f"{mf['ratio_longitudinal_to_transverse']:.3g} +- {mf['ratio_se']:.2g}"
                  + (" (extrapolated)" if mf["extrapolated"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
