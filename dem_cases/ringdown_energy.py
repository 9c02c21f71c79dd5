"""Where a ring-down's energy goes: dissipated by the dashpots, or moved into the packing's other
motion. SI units (J, 1/s).

A shear-wave mode imposed on a prepared packing loses energy at 2 Gamma E_m (the ring-down fit's
rate). Two things take it: the dashpots, which remove it from the grains' motion for good, and the
springs, which pass it to motion that is not the mode (the long wave scatters and dephases in a
disordered packing); that motion is then damped in turn. Over the ring-down fit's window
[t_s, t_e] the balance is exact:

    E_m(t_s) - E_m(t_e) = [D(t_e) - D(t_s)] + [E_o(t_e) - E_o(t_s)]

with D the dashpots' work (all motion) and E_o the energy of the other motion. The *dissipated
share* is Delta D / Delta E_m, the *transferred share* 1 - Delta D / Delta E_m: the part of the
mode's loss that the window ends holding in other motion (negative when the other motion is
damped faster than it is fed).

How each term is measured, per mode and polarisation:

* **D** from the packing's linear response (``continuum.linear_response``; it reproduces the DEM's
  ring-down rates to 0-2.6 %, ``docs/linear-response.md``), started from the mode alone: the
  imposed velocity field A_m(0) phi_m (phi_m = sin(k_m (z - z_lo)) along the polarisation, A_m(0)
  the DEM's own mode amplitude at t = 0), without the residual forces of the stored packing (by
  linearity their static relaxation adds on top; in the mode's coordinate it is a drift, not the
  mode). The dashpots' work is summed at every half kick of the
  DEM's own time step (the DEM's resolution: nothing is sampled, so nothing is left to converge;
  the energy balance E(0) - E(t) = D(t) closes to the scheme's O(h^2), printed as
  ``balance_residual``). One linear run per mode keeps the modes apart, which the DEM, ringing all
  modes at once, cannot.
* **Delta E_m** from the ring-down fit of that run's mode amplitude, fitted exactly as the DEM's:
  E_m(t) = 1/2 m_phi (A^2 + B^2) e^(-2 Gamma t), m_phi = phi^T M phi, the lightly damped
  oscillator's energy (its oscillation at 2 omega, of relative size ~Gamma/omega, averages out over
  a window of several periods); for an overdamped fit 1/2 m_phi A^2 e^(-2 Gamma t). Its error is the
  fit's, by the delta method (``reports.fits.common.derive``); Delta D carries none (a sum of the
  run's own numbers).
* **Against the DEM**: the linear run from the DEM's whole initial velocity field (all modes and
  the packing's residual motion) gives D at the frames' steps; the DEM's own dissipation there is
  its energy loss E(0) - E(t) (kinetic + elastic, ``dem_cases.energy_checks``: an undriven periodic
  box has no other sink). ``dem_check`` compares them at the frames where 5-95 % of the energy
  is gone (by the end nearly all of it is, on both sides) and at half the loss.

Over seeds (``over_seeds``) the shares combine as every DEM number does: the mean, its error the
larger of the propagated and the seeds' scatter times Student's t (``combine_seeds``).

``python -m dem_cases.ringdown_energy RUN.h5 [RUN2.h5 ...] [--json]``
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from continuum.forcelaw import PairLaw
from continuum.linear_response import integrate, mode_projection, mode_shape, vector_dot
from dem_cases.energy_checks import driving_of, energies
from dem_cases.frame_sources import StoreSource
from dem_cases.linear_response_io import analyse_stores, build_system, initial_velocity, read_packing
from reports.fits.common import FitResult, combine_seeds, derive, not_meaningful
from reports.fits.ringdown import RingdownResult, fit_ringdown

SHARE_NAMES = ("affine_dissipated_share", "nonaffine_dissipated_share", "transferred_share", "mode_energy_lost_J")
SHARE_UNITS = ("1", "1", "1", "J")
_MODEL = "shares of the mode's energy loss over the ring-down window (module doc)"


def window_shares(rd: RingdownResult, run, modal_mass_kg: float) -> FitResult:
    """The shares of the mode's energy loss over ``rd``'s fit window (module doc) and that loss (J),
    with the error the fit's omega and Gamma give the mode's elastic energy. ``run``: the linear
    run's samples at the fit's times (t = 0 at the first): ``time_s``, ``a_m`` and ``adot_m_s``
    (the mode's M-weighted coordinate and its rate), ``dissipated_J`` and ``affine_J``
    (the dashpots' work and its affine part, ``continuum.linear_response.integrate``)."""
    raw = rd.raw
    if not raw.meaningful or not rd.window.get("n_samples"):
        return not_meaningful(_MODEL, SHARE_NAMES, SHARE_UNITS, raw.n_points, raw.reason or "no fit window")
    t = np.asarray(run["time_s"], float)
    ends = [int(np.argmin(np.abs(t - rd.window[key]))) for key in ("t_start_s", "t_end_s")]

    def over_window(name):
        y = np.asarray(run[name], float)
        return float(y[ends[1]] - y[ends[0]])
    dd, d_aff = over_window("dissipated_J"), over_window("affine_J")
    a2 = [float(run["a_m"][e]) ** 2 for e in ends]
    v2 = [float(run["adot_m_s"][e]) ** 2 for e in ends]
    ig = raw.index("gamma_1_s")
    iw = raw.index("omega_rad_s") if "omega_rad_s" in raw.names else None

    def omega0_sq(p):
        return p[ig] ** 2 + (p[iw] ** 2 if iw is not None else 0.0)

    def lost(p):
        w2 = omega0_sq(p)
        return 0.5 * modal_mass_kg * ((v2[0] + w2 * a2[0]) - (v2[1] + w2 * a2[1]))

    def func(p):
        de = lost(p)
        return [d_aff / de, (dd - d_aff) / de, 1.0 - dd / de, de]

    def jac(p):
        de = lost(p)
        g = np.zeros(len(p))
        dw = 0.5 * modal_mass_kg * (a2[0] - a2[1])  # d(lost)/d(omega0^2)
        g[ig] = dw * 2 * p[ig]
        if iw is not None:
            g[iw] = dw * 2 * p[iw]
        return np.array([-d_aff / de**2 * g, -(dd - d_aff) / de**2 * g, dd / de**2 * g, g])
    notes = (f"window {t[ends[0]]:.4g}-{t[ends[1]]:.4g} s; the dashpots' work over it {dd:.4g} J, "
             f"{d_aff:.4g} J of it on the mode's own affine motion",)
    return derive(raw, func, jac, SHARE_NAMES, SHARE_UNITS, model=_MODEL, notes=notes)


def _dem_check(path, pk, system, v0, frame_steps) -> dict:
    """The linear run from the DEM's whole initial state: its dashpots' work at the frames against
    the DEM's energy loss there (module doc)."""
    steps = np.asarray(frame_steps, int)
    tr = integrate(system, v0, pk["dt"], int(steps.max()), steps, {})
    with StoreSource(path) as source:
        attrs = source.store.attrs
        driving = driving_of(attrs["scene"], attrs.get("params") or {}, attrs.get("scene_attrs") or {})
        e = energies(source, PairLaw(pk["material"].contact), driving)
    dem_loss = e["total_J"][0] - e["total_J"]
    at = np.searchsorted(tr.time_s, e["time_s"] - e["time_s"][0])
    at = np.clip(at, 0, len(tr.time_s) - 1)
    lin = tr.dissipated_J[at]
    # the frames while the energy is still going: by the end nearly all of it is gone on both sides,
    # so the last frame alone would agree whatever happened on the way
    final = float(dem_loss[-1])
    going = (dem_loss > 0.05 * final) & (dem_loss < 0.95 * final) if final > 0 else np.zeros(len(dem_loss), bool)
    half = int(np.argmin(np.abs(dem_loss - 0.5 * final))) if final > 0 else 0
    return {"time_s": (e["time_s"] - e["time_s"][0]).tolist(), "dem_energy_loss_J": dem_loss.tolist(),
            "linear_dissipated_J": lin.tolist(), "frames_compared": int(going.sum()),
            "max_relative_deviation": float(np.max(np.abs(lin[going] / dem_loss[going] - 1))) if going.any() else None,
            "ratio_at_half_loss": float(lin[half] / dem_loss[half]) if dem_loss[half] > 0 else None,
            "time_at_half_loss_s": float(e["time_s"][half] - e["time_s"][0]),
            "linear_balance_residual": _residual(tr)}


def _residual(tr) -> float:
    """|E(0) - E(t) - D(t)| at the last sample over E(0) - E(t): the scheme's own energy balance."""
    loss = tr.energy_J[0] - tr.energy_J[-1]
    return float(abs(loss - tr.dissipated_J[-1]) / abs(loss)) if loss else math.nan


def ring_one_mode(system, phi, amplitude_m_s: float, dt_s: float, steps, projection, k_1_m: float,
                  polarisation: str):
    """The linear run from the mode alone, v(0) = amplitude phi and no residual force (the packing's
    static relaxation under it would enter the mode's coordinate as a drift that is not the mode):
    (its ring-down fit of ``projection``(pos, vel) at ``steps``, its ``window_shares``, the trajectory)."""
    system = system.without_residual_force()
    m_phi = system.mass * phi
    modal_mass = float(phi @ m_phi)
    unit = m_phi / modal_mass
    monitors = {"a_m": lambda q, v: vector_dot(unit, q), "adot_m_s": lambda q, v: vector_dot(unit, v)}
    steps = np.asarray(steps, int)
    tr = integrate(system, amplitude_m_s * phi, dt_s, int(steps.max()), steps, {"mode": projection}, monitors=monitors,
                   split_shape=phi)
    rd = fit_ringdown(tr.time_s, tr.modes["mode"], k_1_m, polarisation=polarisation)
    run = {"time_s": tr.time_s, "a_m": tr.modes["a_m"], "adot_m_s": tr.modes["adot_m_s"],
           "dissipated_J": tr.dissipated_J, "affine_J": tr.dissipation_split["affine"]}
    return rd, window_shares(rd, run, modal_mass), tr


def ringdown_energy(store_path, with_dem_check: bool = True) -> dict:
    """Per mode of a stored shear wave: the shares of its energy loss (``window_shares``), the rate
    of its own linear run, the energy balance's residual; and ``dem_check`` (module doc)."""
    t0 = time.perf_counter()
    pk = read_packing(store_path)
    system = build_system(pk)
    th = pk["thermo"]
    keep = np.asarray(th["step"], int) >= 0
    steps = np.asarray(th["step"], int)[keep]
    comp = 0 if pk["polarization"] == "transverse" else 2
    lo, length = pk["box_lo"], pk["box_hi"] - pk["box_lo"]
    rows = []
    for m, k in zip(pk["modes"], pk["wavenumbers"]):
        a0 = mode_projection(pk["position"], pk["velocity"], lo, length, k, comp)
        proj = (lambda pos, vel, k=k: mode_projection(pos, vel, lo, length, k, comp))
        rd, shares, tr = ring_one_mode(system, mode_shape(system, lo, k, comp), a0, pk["dt"], steps, proj, k,
                                       pk["polarization"])
        rows.append({"mode": m, "k_1_m": k, "amplitude_m_s": a0, "kind": rd.kind,
                     "gamma_1_s": rd.raw.value("gamma_1_s") if rd.raw.meaningful else math.nan,
                     "gamma_se_1_s": rd.raw.error("gamma_1_s") if rd.raw.meaningful else math.nan,
                     "shares": shares, "balance_residual": _residual(tr)})
    out = {"store": str(store_path), "polarization": pk["polarization"], "seed": pk["params"].get("seed"),
           "material": pk["params"].get("material"), "timestep_s": pk["dt"], "n_steps": int(steps.max()),
           "modes": rows}
    if with_dem_check:
        with StoreSource(store_path) as source:
            frame_steps = np.asarray(source.store.steps, int) - int(source.store.steps[0])
        out["dem_check"] = _dem_check(store_path, pk, system, initial_velocity(pk, system), frame_steps)
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def over_seeds(results: list[dict]) -> dict:
    """Shares per (polarisation, mode) combined over the runs (seeds) given: ``combine_seeds``."""
    out = {}
    for pol in sorted({r["polarization"] for r in results}):
        runs = [r for r in results if r["polarization"] == pol]
        for m in sorted({row["mode"] for r in runs for row in r["modes"]}):
            fits = [row["shares"] for r in runs for row in r["modes"] if row["mode"] == m]
            out[(pol, m)] = combine_seeds(fits, seeds=[r["seed"] for r in runs])
    return out


def render(res: dict) -> str:
    lines = [f"{res['store']}: {res['polarization']}, seed {res['seed']}, {res['n_steps']} steps of "
             f"{res['timestep_s']:.4g} s (the dashpots' work summed at every half kick)",
             "shares of the mode's energy loss over its fit window: dissipated on the mode's own affine motion "
             "(the kernel's picture), dissipated elsewhere (non-affine), held in other motion (transferred)",
             f"{'mode':>4s} {'Gamma 1/s':>16s} {'mode energy lost J':>21s} {'affine':>15s} {'non-affine':>15s} "
             f"{'transferred':>15s} {'balance':>8s}"]
    for r in res["modes"]:
        s = r["shares"]
        if not s.meaningful:
            lines.append(f"{r['mode']:4d} no share: {s.reason}")
            continue
        v, e = s.values, s.stderr
        lines.append(f"{r['mode']:4d} {r['gamma_1_s']:8.4g} +- {r['gamma_se_1_s']:<5.2g} {v[3]:10.4g} +- {e[3]:<7.2g} "
                     + " ".join(f"{v[i]:7.3f} +- {e[i]:<5.3f}" for i in range(3)) + f" {r['balance_residual']:8.1e}")
    c = res.get("dem_check")
    if c and c["ratio_at_half_loss"] is not None:
        lines.append(f"all modes together: the linear dashpots' work is {c['ratio_at_half_loss']:.5f} of the DEM's energy "
                     f"loss at t = {c['time_at_half_loss_s']:.3g} s (half of the {c['dem_energy_loss_J'][-1]:.4g} J lost by "
                     f"the end)" + (f"; within {100 * c['max_relative_deviation']:.2g} % over the "
                                    f"{c['frames_compared']} frames between 5 % and 95 % of the loss"
                                    if c["max_relative_deviation"] is not None else ""))
    lines.append(f"wall time {res['wall_time_s']:.3g} s")
    return "\n".join(lines)


def _jsonable(res: dict) -> dict:
    return {**res, "modes": [{**r, "shares": r["shares"].to_json()} for r in res["modes"]]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dem_cases.ringdown_energy",
                                 description="the shares of a shear-wave mode's energy loss that the dashpots "
                                             "dissipate and that move into the packing's other motion")
    ap.add_argument("stores", nargs="+", help="shear_wave run.h5 files (seeds: the shares are combined over them)")
    ap.add_argument("--json", action="store_true", help="print every number as JSON instead of the tables")
    ap.add_argument("--no-dem-check", action="store_true",
                    help="skip the comparison with the DEM's energy loss (one linear run fewer per store)")
    a = ap.parse_args(argv)
    results = analyse_stores(a.stores, lambda path: ringdown_energy(path, with_dem_check=not a.no_dem_check))
    if results is None:
        return 2
    combined = over_seeds(results) if len(results) > 1 else {}
    if a.json:
        print(json.dumps({"runs": [_jsonable(r) for r in results],
                          "over_seeds": {f"{p} mode {m}": c.to_json() for (p, m), c in combined.items()}},
                         indent=1, default=float))
        return 0
    print("\n\n".join(render(r) for r in results))
    for (pol, m), c in combined.items():
        if c.meaningful and c.n_meaningful > 1:
            print(f"over {c.n_meaningful} seeds, {pol} mode {m}: " + ", ".join(
                f"{n.replace('_share', '')} {c.mean[i]:.3f} +- {c.stderr[i]:.3f}" for i, n in enumerate(SHARE_NAMES[:3])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
