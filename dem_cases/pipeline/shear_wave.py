"""Shear wave: ring-down of sinusoidal modes in a jammed periodic packing against (27) and (22).

DEM data: the mode projections A_m(t) = 2 <v_c sin(k_m (z - z_lo))> the scene records in thermo at
a high rate. Fits: each A_m(t) to a damped oscillator (Kelvin-Voigt reading, nu = 2 Gamma/k^2, and the
elastic wave speed (27) does not have) or, when no oscillation is resolved, to a pure decay ((27)
reading, nu = Gamma/k^2); the rates against the local nu k^2 and the nonlocal kernel's rates. CG:
the velocity profile of the first frame against the imposed mode, and a CG width sweep of its
mode-1 amplitude (the plateau). Continuum: the decay rate of mode 1 by (27) for each nu variant
(transverse: nu k^2; longitudinal, with the pressure and the DEM's wave speed: (nu + lambda) k^2 / 2 when it
oscillates) against the DEM's envelope rate Gamma. The gap between the kernel's rate and the DEM's,
decomposed per mode through the packing's linear response (``dem_cases.ringdown_gap``).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from coarse.contact_analyses import ContactTableAnalysis
from coarse.field_analysis import FieldsAnalysis, FieldsOptions
from coarse.stress_budget import StressBudgetAnalysis
from continuum import exact
from continuum.forcelaw import PairLaw, law_for_material
from continuum.kernel import kappa_for
from continuum.laws import LAWS
from continuum.nonlocal_model import decay_rates
from coarse.analysis import Results
from dem_cases.pipeline import (CaseContext, fit_entry, kernel_values, nu_lambda_rows, relative_rms,
                                state_packing_fraction, variants, verdict_entry)
from dem_cases import ringdown_gap
from dem_cases.pipeline.budget import dissipation_record
from dem_cases.pipeline.plugin import ScenePlugin
from reports.estimate import Estimate
from dem_cases.store import RunStore
from reports.fits.dispersion import fit_power_law
from reports.fits.ringdown import fit_ringdown, rates_vs_wavenumber
from reports.record import CaseRecord

WIDTHS_D = (0.5, 1.0, 2.0, 4.0)  # CG width sweep, in particle diameters (Lucy cutoff)


def _mode_series(ctx: CaseContext):
    """The thermo series of the store (the mode projections among them) and their times (s)."""
    with RunStore(ctx.store_path) as st:
        th = st.thermo()
    return np.asarray(th["step"], float) * float(ctx.attrs["timestep_s"]), th


def _wave(ctx: CaseContext) -> Results:
    """The box length L (m), the modes and their wavenumbers k (1/m), the polarization and the
    velocity component it moves (0: x, transverse; 2: z, longitudinal)."""
    p = ctx.params
    L = float(ctx.attrs["scene_attrs"]["box_length"])
    modes = list(p.mode_list)
    pol = p.polarization
    return Results(L=L, modes=modes, ks=[2 * math.pi * m / L for m in modes], pol=pol,
                   comp=0 if pol == "transverse" else 2)


def _all_modes(fits: dict, ringdowns: list, rates: list, rate_se: list, kinds: list, ks: list, nu_name: str,
               kref: float, nonlocal_rates: list) -> tuple[str, str, dict | None]:
    """One reading for all modes (its fit added to ``fits``): Kelvin-Voigt (Gamma = nu k^2/2) when
    every mode oscillates, (27) (Gamma = nu k^2) when none does. Mixed kinds have no common reading:
    the modes' own nu are then averaged (inverse-variance weights) and the rate law is not fitted.
    Returns (reading, the fit's key, the rate law's block or None)."""
    good = [i for i, r in enumerate(rates) if math.isfinite(r) and math.isfinite(rate_se[i]) and rate_se[i] > 0]
    kinds_good = {kinds[i] for i in good}
    reading = {frozenset({"oscillatory"}): "kelvin_voigt", frozenset({"overdamped"}): "overdamped"}.get(
        frozenset(kinds_good), "mixed")
    all_key = f"{nu_name.replace('_m2_s', '')} from all modes ({reading})"
    rate_block = None
    if good and reading != "mixed":
        rc = rates_vs_wavenumber(np.array(ks)[good], np.array(rates)[good], np.array(rate_se)[good], reading, kref,
                                 [nonlocal_rates[i] for i in good])
        fits[all_key] = fit_entry(rc.fit, "nu_m2_s")
        # per-mode nu with errors, the local (constant nu) and nonlocal (kernel symbol) fits of nu(k)
        # with their chi^2 per dof, and the ratios to both kernels with the one Kelvin-Voigt factor
        rate_block = {"reading": reading, **rc.to_json()}
    elif good:
        per_mode = [fit_entry(ringdowns[i].physical, nu_name) for i in good]
        per_mode = [e for e in per_mode if e.meaningful and e.error]
        if per_mode:
            w = np.array([1.0 / e.error ** 2 for e in per_mode])
            vals = np.array([e.value for e in per_mode])
            fits[all_key] = Estimate.of(float(np.sum(w * vals) / np.sum(w)), float(1.0 / math.sqrt(np.sum(w))), "m^2/s",
                                        note="modes of different kinds: inverse-variance mean of their own nu")
    return reading, all_key, rate_block


def _mode1_omega(ringdowns: list) -> float | None:
    """Mode 1's fitted angular frequency (rad/s) where it oscillates, else None."""
    rd = ringdowns[0] if ringdowns else None
    if rd is None or rd.kind != "oscillatory" or not rd.raw.meaningful:
        return None
    return float(rd.raw.value("omega_rad_s"))


def _notes(kernel: dict, dissipation: dict, rate_block: dict | None, reading: str, best_nu, pol: str, c1,
           gamma1, comparisons: list) -> list[str]:
    notes = [kernel["message"]]
    if dissipation["meaningful"] and dissipation.get("resolved") is False:
        notes.append(f"The stored frames' dissipation budget is no measurement: {dissipation['resolution']}. "
                     "The per-step dissipation of the packing's linear response (the gap's shares) replaces it.")
    elif dissipation["meaningful"] and dissipation["closure"] is not None:
        na = dissipation["non_affinity"]
        notes.append(f"Dissipation budget over the stored frames: the dashpots and sliding dissipated "
                     f"{dissipation['closure']:.3g} times the kinetic plus elastic energy lost (1 closes the budget) "
                     f"({dissipation.get('resolution', '')}); measured / affine dissipation: normal "
                     + (f"{na['normal']:.3g}" if na["normal"] is not None else "n/a") + ", tangential "
                     + (f"{na['tangential']:.3g}" if na["tangential"] is not None else "n/a") + ".")
    if rate_block and rate_block.get("preferred"):
        notes.append(f"nu(k): {rate_block['preferred']}")
    if reading in ("kelvin_voigt", "mixed"):
        notes.append("The modes oscillate while they decay: the packing is an elastic solid, which (27) is not; "
                     "nu is read as 2 Gamma/k^2 (Kelvin-Voigt), and the wave speed is reported apart.")
    if reading in ("kelvin_voigt", "mixed") and best_nu and pol == "transverse":
        notes.append("(27) has no shear elasticity: with the Kelvin-Voigt nu = 2 Gamma/k^2 its transverse mode decays "
                     "at 2 Gamma, twice the DEM envelope's rate; the 'best fit' row shows that mismatch, not a fitting "
                     "error.")
    if pol == "longitudinal":
        notes.append("Longitudinal: (27) linearised with its pressure gives s^2 + (nu + lambda) k^2 s + c^2 k^2 = 0; "
                     + (f"with c = {c1:.4g} m/s, the DEM's mode-1 wave speed, it oscillates and its envelope decays at "
                        "(nu + lambda) k^2 / 2 (the rows of (27) and (22) use that)." if c1 is not None else
                        "no wave speed was measured, so the rows of (27) use it without the pressure, "
                        "(nu + lambda) k^2."))
    if gamma1:
        notes.append(f"Mode 1 envelope rate {gamma1:.4g} 1/s against (27) with the kernel's nu: "
                     f"{comparisons[0]['decay_rate_1_s']:.4g} 1/s.")
    return notes


class ShearWavePlugin(ScenePlugin):
    scene = "shear_wave"

    def analyses(self, ctx: CaseContext) -> dict:
        wave = _wave(ctx)
        d = ctx.material.particles.diameter
        widths = [wd for wd in WIDTHS_D if 2 * wd * d <= wave.L]  # the kernel must fit in the periodic box
        profile_options = FieldsOptions(geometry="profile:z", fields=("density", "velocity"), average="none")
        return {"first": FieldsAnalysis(profile_options, [0]), "table": ContactTableAnalysis([0]),
                "budget": StressBudgetAnalysis(replace(profile_options, fields=("density", "velocity")),
                                               PairLaw(ctx.material.contact)),
                **{f"width {wd}": FieldsAnalysis(replace(profile_options, width=f"{wd}d"), [0]) for wd in widths}}

    def fit(self, ctx: CaseContext, cg: Results) -> Results:
        wave = _wave(ctx)
        t, th = _mode_series(ctx)
        kernel = kernel_values(ctx, cg.table, packing_fraction=state_packing_fraction(
            cg.first.fields["density"][0], ctx.material.particles.density))
        nu_name = "nu_m2_s" if wave.pol == "transverse" else "nu_plus_lambda_m2_s"
        fits, rates, rate_se, kinds, ringdowns = {}, [], [], [], []
        with ctx.stage("fit"):
            keep = t >= 0
            for m, k in zip(wave.modes, wave.ks):
                y = np.asarray(th[f"mode{m}_sin"], float)[keep]
                rd = fit_ringdown(t[keep], y, k, polarisation=wave.pol)
                ringdowns.append(rd)
                kinds.append(rd.kind)
                fits[f"mode {m}: {nu_name.replace('_m2_s', '')} ({rd.kind})"] = fit_entry(rd.physical, nu_name)
                if rd.kind == "oscillatory" and rd.physical.meaningful:
                    fits[f"mode {m}: wave speed"] = fit_entry(rd.physical, "phase_speed_m_s")
                g_ok = rd.raw.meaningful
                rates.append(rd.raw.value("gamma_1_s") if g_ok else math.nan)
                rate_se.append(rd.raw.error("gamma_1_s") if g_ok else math.nan)
        law = law_for_material(ctx.material)
        kappa, _ = kappa_for(ctx.material)
        sig_l, sig_t = decay_rates(law, kappa, wave.ks)
        nonlocal_rates = [float(r) for r in (sig_t if wave.pol == "transverse" else sig_l)]
        nu_k, lam_k = kernel["nu_cubature"], kernel["lambda_cubature"]
        reading, all_key, rate_block = _all_modes(fits, ringdowns, rates, rate_se, kinds, wave.ks, nu_name,
                                                  nu_k if wave.pol == "transverse" else nu_k + lam_k, nonlocal_rates)
        best = fits.get(all_key, Estimate.missing("m^2/s", "no mode's fit"))
        # Gamma(k) = a k^p: p = 2 is a viscosity, anything else beyond its error an attenuation
        exponent = fit_power_law(wave.ks, rates, rate_se).to_json()
        return Results(wave=wave, t=t, th=th, kernel=kernel, fits=fits, rates=rates, rate_se=rate_se, kinds=kinds,
                       ringdowns=ringdowns, nonlocal_rates=nonlocal_rates, reading=reading, rate_block=rate_block,
                       best=best, best_nu=best.value if best.meaningful else None, exponent=exponent)

    def solve(self, ctx: CaseContext, cg: Results, f: Results) -> Results:
        """(27): transverse, the mode decays at nu k^2 ((27) has no shear elasticity); longitudinal,
        the pressure is the restoring force: with the DEM's wave speed as (27)'s sound speed the mode
        oscillates and its envelope decays at (nu + lambda) k^2 / 2, as the DEM's envelope does."""
        wave, kernel, rates, ringdowns, kinds = f.wave, f.kernel, f.rates, f.ringdowns, f.kinds
        ks, pol = wave.ks, wave.pol
        comparisons = []
        gamma1 = rates[0] if rates and math.isfinite(rates[0]) else None
        c1 = ringdowns[0].physical.value("phase_speed_m_s") if (
            pol == "longitudinal" and kinds[0] == "oscillatory" and ringdowns[0].physical.meaningful) else None
        for name, nu, lam in variants(kernel, f.best_nu if pol == "transverse" else None):
            rate = (exact.mode_decay(nu, lam, ks[0], pol) if pol == "transverse" else
                    exact.longitudinal_envelope_rate(nu + lam, ks[0], c1))
            comparisons.append({"variant": name + " (27)", "nu": nu, "lam": lam,
                                "error_vs_dem": abs(rate - gamma1) / gamma1 if gamma1 else None,
                                "wall_time_s": 0.0, "verdict": "ok", "decay_rate_1_s": rate})
        if f.nonlocal_rates:
            # (22)'s longitudinal symbol sigma_L(k) takes the place of (nu + lambda) k^2, with the same pressure
            rate22 = (f.nonlocal_rates[0] if pol == "transverse" else
                      exact.longitudinal_envelope_rate(f.nonlocal_rates[0] / ks[0] ** 2, ks[0], c1))
            comparisons.append({"variant": "kernel g = 1, nonlocal (22)", "nu": kernel["nu_cubature"],
                                "lam": kernel["lambda_cubature"],
                                "error_vs_dem": abs(rate22 - gamma1) / gamma1 if gamma1 else None,
                                "wall_time_s": ctx.timings.get("kernel", 0.0), "verdict": "ok",
                                "decay_rate_1_s": rate22})
        gap = {"meaningful": False, "reason": "a body-force run has no ring-down to decompose", "modes": []}
        if ctx.params.driving == "ringdown":
            with ctx.stage("linear response"):
                gap = ringdown_gap.decompose(ctx.store_path, kernel, list(zip(rates, f.rate_se)))
        c = ctx.material.contact
        gap["dashpots"] = {"gamman": c.gamman, "gammat": c.gammat, "unit": LAWS[c.normal].keys.get("gamman", "1/s")}
        return Results(comparisons=comparisons, gamma1=gamma1, c1=c1, gap=gap)

    def record(self, ctx: CaseContext, cg: Results, f: Results, s: Results) -> CaseRecord:
        wave, kernel, best, best_nu, t, th = f.wave, f.kernel, f.best, f.best_nu, f.t, f.th
        ks, modes, pol, comp = wave.ks, wave.modes, wave.pol, wave.comp
        first = cg.first
        # CG of the first frame against the imposed mode, and the width sweep
        z = np.asarray(first.coords["z"])
        z_lo = float(ctx.box.lo[2])
        v0 = np.asarray(first.fields["velocity"])[0][:, comp]
        imposed = ctx.params.amplitude * sum(np.sin(k * (z - z_lo)) for k in ks)
        widths, sweep = [], []
        for name, res in cg.items():
            if name.startswith("width "):
                widths.append(float(name.split()[1]))
                vz = np.asarray(res.fields["velocity"])[0][:, comp]
                zz = np.asarray(res.coords["z"])
                sweep.append(float(2 * np.nanmean(vz * np.sin(ks[0] * (zz - z_lo)))))
        width_sweep = {"widths_d": widths, "value": sweep, "label": "CG mode-1 amplitude at t = 0 (m/s)"}
        dissipation = dissipation_record(cg.budget, s.gamma1, _mode1_omega(f.ringdowns))
        comparisons, reading = s.comparisons, f.reading
        a1 = np.asarray(th[f"mode{modes[0]}_sin"])
        return CaseRecord(
            kernel=kernel,
            fits=f.fits,
            nu_lambda_table=(nu_lambda_rows(kernel, {f"DEM ring-down ({reading})": (best_nu, best.error, None, None)})
                             if pol == "transverse" else
                             nu_lambda_rows(kernel, {}, {f"DEM ring-down ({reading}), longitudinal":
                                                         (best_nu, best.error)})),
            comparisons=comparisons,
            dem_fit_error=(best.error / best_nu) if best_nu and best.error else None,
            profiles=[
                {"title": f"mode 1 ring-down, k = {ks[0]:.4g} 1/m", "x": t.tolist(), "dem": a1.tolist(),
                 "x_label": "t (s)", "y_label": "A_1 (m/s)",
                 "continuum": {c["variant"]: {"x": t.tolist(), "y": (a1[0] * np.exp(-c["decay_rate_1_s"] * t)).tolist()}
                               for c in comparisons}},
                {"title": "CG velocity profile at t = 0 against the imposed mode", "x": z.tolist(), "dem": v0.tolist(),
                 "x_label": "z (m)", "y_label": f"v_{'xz'[comp // 2]} (m/s)",
                 "continuum": {"imposed mode": {"x": z.tolist(), "y": imposed.tolist()}}},
            ],
            figures=[{"kind": "width_sweep", "data": width_sweep}],
            section={"rates": f.rate_block, "ringdowns": [r.to_json() for r in f.ringdowns],
                     "cg_initial_mode_error": relative_rms(v0, imposed), "width_sweep": width_sweep,
                     "dissipation_budget": dissipation, "gap": s.gap, "exponent": f.exponent},
            stability={"integrator": "closed-form decay rate of (27); nonlocal (22) by the exact kernel symbol",
                       "cg": first.report["width_convention"], "cg_grid": first.report["grid"]},
            dem={"n_particles": first.report["n_particles"], "box_length_m": wave.L, "modes": modes,
                 "polarization": pol, "thermo_samples": int(len(t))},
            notes=_notes(kernel, dissipation, f.rate_block, reading, best_nu, pol, s.c1, s.gamma1, comparisons),
            verdict=[verdict_entry("nu" if pol == "transverse" else "nu_plus_lambda", best, kernel, None,
                                   first.report["n_particles"], f"ring-down of modes {', '.join(map(str, modes))} "
                                   f"({reading} reading), from the mode projections LIGGGHTS records (no CG)")
                     | {"exponent": {k: f.exponent[k] for k in ("p", "p_stderr", "meaningful", "verdict")}}],
        )


PLUGIN = ShearWavePlugin()
