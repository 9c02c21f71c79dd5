"""The gap between the kernel's decay rate and the DEM's ring-down, decomposed step by step, per mode.

Every step is a decay rate Gamma (1/s) of the same mode, Kelvin-Voigt reading Gamma = nu k^2 / 2
(transverse; (nu + lambda) k^2 / 2 longitudinal), and each factor is the ratio of a step to the one
before; the factors multiply to Gamma_DEM / Gamma_kernel(g = 1) exactly:

1. **kernel, g = 1**: the paper's kernel integral with a uniform pair distribution;
2. **kernel, measured contacts**: the same integral over the contacts the run measured;
3. **dashpots on the affine motion**: the packing's own contact network, every contact's dashpot
   on the affine mode phi_i = sin(k z_i) (``continuum.linear_response.affine_damping_rate``): the
   kernel's assumption without its averaging;
4. **dashpots on the actual motion**: the rate at which the dashpots dissipate the mode's energy
   when the grains move as they do (non-affinely): Gamma_lin x (the dissipated share of the mode's
   energy loss, ``dem_cases.ringdown_energy``);
5. **linear response, the mode alone**: the packing's linear response from the mode alone, the full
   rate, which adds the energy the mode passes to other motion and that motion still holds (the
   transferred share);
6. **linear response, as the DEM started**: from the DEM's whole initial velocity field, all its
   modes at once (``contacts_opened_all_modes``: how many of the packing's contacts this linear
   trajectory opens, the assumption that fails first; where it gives no rate, the step says why).
   In a disordered packing the affine modes are not the packing's eigenmodes, so one mode's
   ring-down feeds the others' projections: the factor 5 -> 6 is that cross-talk of
   ringing several modes in one run (large in small boxes), not physics of one mode;
7. **DEM**: LIGGGHTS' ring-down; the factor 6 -> 7 is what the linearisation misses (contacts that
   open, sliding).

Errors: step 2's is the measured contacts' block error; steps 4-6 the ring-down fits' of the
linear runs (the shares' by the delta method); step 7 the DEM fit's. A factor's error combines its two
steps' relative errors in quadrature (independent), except 4 -> 5, which is one share of one fit
(1 / dissipated share, its own error). Steps 1 and 3 are sums, without a statistical error.

Cost: one linear run per mode and one of all modes over the production (``MAX_GRAINS`` bounds the packings this is done
for: 4000 grains take 10-40 s per mode on one core).
"""
from __future__ import annotations

import math
import time

import numpy as np

from continuum.linear_response import affine_damping_rate, integrate, mode_projection, mode_shape
from dem_cases.linear_response_io import build_system, initial_velocity, opened_contacts, opened_summary, read_packing
from dem_cases.ringdown_energy import ring_one_mode
from reports.fits.ringdown import fit_ringdown

#: Packings above this many grains get no decomposition (the linear runs' cost grows with N times steps).
MAX_GRAINS = 10_000
STEPS = ("kernel, g = 1", "kernel, measured contacts", "dashpots on the affine motion",
         "dashpots on the actual motion", "linear response, the mode alone", "linear response, all modes", "DEM")


def _ratio(num, den):
    """(num/den, its error) of two (value, error) pairs with independent errors."""
    (a, sa), (b, sb) = num, den
    if not (a and b) or not (math.isfinite(a) and math.isfinite(b)):
        return None, None
    r = a / b
    return r, abs(r) * math.hypot(sa / a if sa else 0.0, sb / b if sb else 0.0)


def _kernel_rates(kernel: dict, k: float, pol: str) -> list:
    """Steps 1 and 2: (Gamma, error) of the kernel's nu (+ lambda, longitudinal) at k."""
    def nu_of(kind):
        nu, lam = kernel.get(f"nu_{kind}"), kernel.get(f"lambda_{kind}")
        se_nu, se_lam = kernel.get(f"nu_{kind}_error") or 0.0, kernel.get(f"lambda_{kind}_error") or 0.0
        if nu is None or (pol != "transverse" and lam is None):
            return math.nan, math.nan
        return (nu, se_nu) if pol == "transverse" else (nu + lam, math.hypot(se_nu, se_lam))
    out = []
    for kind in ("cubature", "measured_contacts"):
        nu, se = nu_of(kind)
        out.append((nu * k * k / 2, se * k * k / 2))
    return out


def decompose(store_path, kernel: dict, dem_rates: list) -> dict:
    """The steps and factors per mode (module doc). ``dem_rates``: per mode of the store (in its
    order) the DEM's (Gamma, error) in 1/s. Returns {meaningful, reason, modes: [{mode, k_1_m,
    steps: [{name, gamma_1_s, error_1_s}], factors: [{name, value, error}], product, dem_over_kernel}],
    wall_time_s}."""
    t0 = time.perf_counter()
    pk = read_packing(store_path)
    n = len(pk["radius"])
    if n > MAX_GRAINS:
        return {"meaningful": False, "reason": f"{n} grains: the linear runs are made for at most {MAX_GRAINS}",
                "modes": []}
    system = build_system(pk)
    th = pk["thermo"]
    steps = np.asarray(th["step"], int)
    steps = steps[steps >= 0]
    comp = 0 if pk["polarization"] == "transverse" else 2
    lo, length = pk["box_lo"], pk["box_hi"] - pk["box_lo"]
    projections = {m: (lambda pos, vel, k=k: mode_projection(pos, vel, lo, length, k, comp))
                   for m, k in zip(pk["modes"], pk["wavenumbers"])}
    together = integrate(system, initial_velocity(pk, system), pk["dt"], int(steps.max()), steps,
                         {**projections, "opened": opened_contacts(pk)})
    opened = {**opened_summary(together.modes["opened"], together.time_s), "of": system.n_contacts}
    rows = []
    for (m, k), dem in zip(zip(pk["modes"], pk["wavenumbers"]), dem_rates):
        phi = mode_shape(system, lo, k, comp)
        a0 = mode_projection(pk["position"], pk["velocity"], lo, length, k, comp)
        rd, shares, _ = ring_one_mode(system, phi, a0, pk["dt"], steps, projections[m], k, pk["polarization"])
        all_modes = fit_ringdown(together.time_s, together.modes[m], k, polarisation=pk["polarization"])
        row = _mode_row(m, k, kernel, pk["polarization"], affine_damping_rate(system, phi)["gamma_1_s"],
                        rd, shares, _rate(all_modes), dem)
        if not all_modes.raw.meaningful:
            row["steps"][STEPS.index("linear response, all modes")]["reason"] = (
                f"no rate ({all_modes.raw.reason or all_modes.kind}); up to {opened['max']} of {opened['of']} "
                f"contacts open along this linear trajectory")
        rows.append(row)
    return {"meaningful": True, "reason": "", "modes": rows, "wall_time_s": time.perf_counter() - t0,
            "n_particles": n, "contacts_opened_all_modes": opened}


def _rate(rd) -> tuple:
    return (rd.raw.value("gamma_1_s"), rd.raw.error("gamma_1_s")) if rd.raw.meaningful else (math.nan, math.nan)


def _mode_row(m, k, kernel, pol, gamma_affine, rd, shares, together, dem) -> dict:
    g1, meas = _kernel_rates(kernel, k, pol)
    if rd.raw.meaningful and shares.meaningful:
        g_lin, se_lin = _rate(rd)
        diss, se_diss = 1.0 - shares.values[2], shares.stderr[2]  # dissipated = 1 - transferred, the same error
        lin_step = (g_lin, se_lin)
        diss_step = (g_lin * diss, abs(g_lin * diss) * math.hypot(se_lin / g_lin, se_diss / diss))
        transfer = (1.0 / diss, se_diss / diss**2)
    else:
        lin_step = diss_step = transfer = (math.nan, math.nan)
    values = [g1, meas, (gamma_affine, 0.0), diss_step, lin_step, together, tuple(dem)]
    steps = [{"name": name, "gamma_1_s": v, "error_1_s": e} for name, (v, e) in zip(STEPS, values)]
    factors = []
    for i in range(1, len(values)):
        value, error = transfer if i == 4 else _ratio(values[i], values[i - 1])
        factors.append({"name": f"{STEPS[i - 1]} -> {STEPS[i]}", "value": value, "error": error})
    finite = [f["value"] for f in factors if f["value"] is not None and math.isfinite(f["value"])]
    product = float(np.prod(finite)) if len(finite) == len(factors) else None
    dem_over_kernel, dem_over_kernel_error = _ratio(values[-1], values[0])
    return {"mode": m, "k_1_m": k, "steps": steps, "factors": factors, "product": product,
            "dem_over_kernel": dem_over_kernel, "dem_over_kernel_error": dem_over_kernel_error,
            "shares": shares.to_json()}
