"""Where the viscosity lives: the stress budget of a steady shear flow and the decomposition of
DEM / kernel(g = 1) into factors, for the scenes with a resolved shear (inclined; tube when sheared).

From a :class:`coarse.stress_budget.BudgetResult`, a region of the profile where the shear rate is
resolved (``mask``), the flow and gradient components (``component`` = (flow, gradient) indices of
the stress tensor in the grid's component basis), the shear rate (1/s, fitted there) and the bulk
density (kg/m^3). Stresses are positive in compression, so a viscous stress is -rho nu gamma_dot
and each part's effective viscosity is nu_part = -sigma_part / (rho gamma_dot) (m^2/s).

The decomposition (each factor a ratio of two measured or computed viscosities; their product is
nu_stress / nu_g1(file), nu_stress = -sigma_total / (rho gamma_dot) in the region):

    density    nu_g1(phi of the DEM) / nu_g1(phi of the material file)   = phi_DEM / phi_file
    contacts   nu_measured_contacts / nu_g1(phi of the DEM)              (Z and the overlaps: Z / Z_eff)
    fabric     nu_affine / nu_measured_contacts                          (the real contact orientations
                                                                          instead of isotropic ones)
    affinity   nu_dashpot / nu_affine                                    (the particles' own relative
                                                                          velocities instead of affine ones)
    dashpots   nu_stress / nu_dashpot                                    (1 / the dashpots' share of the stress)

against the measured ratio nu_DEM(fit) / nu_g1(file); their quotient - 1 is the residual (the fit
and the stress giving different nu). Errors: block-average errors of the region means, combined
to first order (the bins of a region are correlated: the mean of their errors is used, not its
reduction by the bin count); the packing fraction's from the density's block errors, the
measured-contact kernel's from its scatter over blocks of frames; the product's from the total
stress and the shear rate alone, since the factors telescope.
"""
from __future__ import annotations

import math

import numpy as np

from coarse.stress_budget import AFFINE, PARTS
from continuum.kernel import equivalent_coordination
from continuum.forcelaw import law_for_material
from reports.estimate import Estimate


def _region(b, name, mask, comp):
    a, g = comp
    values = b.parts[name][mask, a, g] if name in b.parts else b.total[mask, a, g]
    errors = b.errors[name][mask, a, g]
    return float(np.nanmean(values)), float(np.nanmean(np.abs(errors)))


def _ratio(num, den):
    (a, ea), (b, eb) = num, den
    if not (b and math.isfinite(a) and math.isfinite(b)):
        return {"value": None, "error": None}
    r = a / b
    return {"value": r, "error": abs(r) * math.hypot(ea / a if a else 0.0, eb / b)}


def budget_record(b, mask, comp: tuple, shear_rate_1_s: float, rho_bulk: float, kernel: dict, material,
                  nu_fit: Estimate, weight_pa=None, x_m=None, shown=None, coordinate: str = "y",
                  shear_rate_error_1_s: float | None = None) -> dict:
    """The record's ``stress_budget``: profiles, region means as stresses and viscosities, the
    non-affinity factors and the decomposition (module doc). ``x_m``: the profile's coordinate as
    the page shows it (default the grid's), ``shown``: the bins it shows (default all).
    ``shear_rate_error_1_s``: the fitted shear rate's error, which every viscosity (and the
    decomposition's product) carries besides its stress's."""
    if not (mask.any() and shear_rate_1_s and math.isfinite(shear_rate_1_s)):
        return {"meaningful": False, "reason": "no region with a resolved shear rate"}
    scale = -rho_bulk * shear_rate_1_s  # sigma = scale * nu for a viscous stress
    rel_rate = abs(shear_rate_error_1_s / shear_rate_1_s) if shear_rate_error_1_s is not None else 0.0
    region = {name: _region(b, name, mask, comp) for name in PARTS + AFFINE + ("total",)}
    contact_parts = ("elastic", "dashpot_normal", "dashpot_tangential", "sliding", "residual", "boundary")
    nu = {name: {"value": v / scale, "error": math.hypot(e / scale, rel_rate * v / scale)}
          for name, (v, e) in region.items()}
    dash = tuple(map(sum, zip(region["dashpot_normal"], region["dashpot_tangential"])))
    affine = tuple(map(sum, zip(region["affine_normal"], region["affine_tangential"])))
    total = region["total"]
    g1_state, measured = kernel.get("nu_cubature"), kernel.get("nu_measured_contacts")
    measured_err = kernel.get("nu_measured_contacts_error")
    phi, phi_file = kernel.get("packing_fraction"), kernel.get("packing_fraction_material_file")
    phi_err = kernel.get("packing_fraction_error")
    rel_phi = phi_err / phi if phi and phi_err is not None else None
    rel_measured = measured_err / measured if measured and measured_err is not None else None
    # None where an input has no error (one frame of contacts, a density without block errors):
    # an unknown error is not a zero one. The g = 1 kernel is linear in the number density, so the
    # contacts factor carries the density's error too.
    factors = {"density": {"value": phi / phi_file if phi and phi_file else None,
                           "error": abs(phi / phi_file) * rel_phi if phi and phi_file and rel_phi is not None else None},
               "contacts": {"value": measured / g1_state if measured and g1_state else None,
                            "error": (measured / g1_state) * math.hypot(rel_measured, rel_phi)
                            if measured and g1_state and rel_measured is not None and rel_phi is not None else None},
               "fabric": _ratio(affine, (scale * measured, abs(scale) * (measured_err or 0.0)))
               if measured else {"value": None, "error": None},
               "affinity": _ratio(dash, affine), "dashpots": _ratio(total, dash)}
    if measured and measured_err is None:
        factors["fabric"]["error"] = None
    vals = [f["value"] for f in factors.values()]
    product = float(np.prod(vals)) if all(v is not None for v in vals) else None
    # the factors telescope: their product is sigma_total / (scale nu_g1(file)) whatever the
    # intermediate kernels are, so its error is the total stress's and the shear rate's (the
    # factors' errors are correlated through the quantities two neighbouring factors share)
    product_error = abs(product) * math.hypot(total[1] / total[0], rel_rate) if product and total[0] else None
    g1_file = g1_state * phi_file / phi if g1_state and phi and phi_file else None
    measured_ratio = (nu_fit.value / g1_file) if nu_fit.meaningful and g1_file else None
    measured_ratio_error = (nu_fit.error / g1_file) if measured_ratio is not None and nu_fit.error else None
    x = np.asarray(next(iter(b.coords.values())) if x_m is None else x_m, dtype=float)
    keep = np.ones(len(x), dtype=bool) if shown is None else np.asarray(shown, dtype=bool)
    z_eff = None
    if phi and material is not None:
        law = law_for_material(material)
        try:
            n = phi / material.particles.volume
            s_ref = material.particles.diameter - (kernel.get("mean_overlap_m") or 0.0)
            z_eff = equivalent_coordination(law, n, s_ref=s_ref)[0]
        except ValueError:
            z_eff = None
    out = {
        "meaningful": True, "component": list(comp), "shear_rate_1_s": shear_rate_1_s, "rho_bulk_kg_m3": rho_bulk,
        "region_stress_pa": {k: {"value": v, "error": e} for k, (v, e) in region.items()},
        "effective_viscosity_m2_s": nu,
        "non_affinity": {"normal": _ratio(region["dashpot_normal"], region["affine_normal"]),
                         "tangential": _ratio(region["dashpot_tangential"], region["affine_tangential"])},
        "shares_of_total": {k: _ratio(region[k], total)["value"] for k in ("kinetic",) + contact_parts},
        "decomposition": {"factors": factors, "product": product, "product_error": product_error,
                          "measured_ratio": measured_ratio, "measured_ratio_error": measured_ratio_error,
                          "residual": (measured_ratio / product - 1.0) if measured_ratio and product else None,
                          "z_measured": kernel.get("mean_coordination"), "z_eff": z_eff},
        "closure": b.closure,
        "profiles": {"x": x[keep].tolist(), "x_label": coordinate,
                     **{k: np.nan_to_num(b.parts[k][keep, comp[0], comp[1]]).tolist() for k in PARTS + AFFINE},
                     "total": np.nan_to_num(b.total[keep, comp[0], comp[1]]).tolist(),
                     "weight": None if weight_pa is None else np.nan_to_num(np.asarray(weight_pa)[keep]).tolist()},
    }
    if weight_pa is not None:
        w = np.asarray(weight_pa)[mask]
        out["total_over_weight"] = float(np.nanmean(b.total[mask, comp[0], comp[1]]) / np.nanmean(w)) \
            if np.nanmean(w) else None
    return out


def _integral(t, y) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))) if len(t) > 1 else 0.0


#: The frames resolve the budget when the trapezoid's relative error, about (r dt)^2 / 12 for the
#: power's fastest rate r, stays below this.
RESOLVED_ERROR = 0.05


def dissipation_record(b, decay_rate_1_s: float | None, omega_rad_s: float | None = None) -> dict:
    """The dissipation budget of a transient (the ring-down): the energy each dissipative part took
    between the first and the last frame (trapezoidal rule over the frames, J), against the loss of
    kinetic plus stored elastic energy, and the affine flow's dashpot dissipation on the same
    contacts part by part. ``decay_rate_1_s`` and ``omega_rad_s``: the slowest mode's envelope rate
    and angular frequency, to state how well the frames resolve the power: it decays as e^(-2 Gamma t)
    and, in an oscillating mode, oscillates at 2 omega; the trapezoid's relative error is about
    (r dt)^2 / 12 with r = max(2 Gamma, 2 omega). Above ``RESOLVED_ERROR`` the record says
    ``resolved = False``: the frames alias the power and the budget measures nothing (the per-step
    dissipation of ``dem_cases.ringdown_energy`` does)."""
    t, p = b.times_s, b.powers
    if len(t) < 2 or not np.all(np.isfinite(t)):
        return {"meaningful": False, "reason": "fewer than two frames with times"}
    energy = p["kinetic_energy_J"] + p["elastic_energy_J"]
    parts = {k: _integral(t, p[f"power_{k}_W"]) for k in ("normal", "tangential", "sliding")}
    affine = {k: _integral(t, p[f"affine_power_{k}_W"]) for k in ("normal", "tangential")}
    dissipated = sum(parts.values())
    loss = float(energy[0] - energy[-1])
    dt = float(np.mean(np.diff(t)))
    out = {"meaningful": True, "frames": len(t), "frame_interval_s": dt, "energy_loss_J": loss,
           "dissipated_J": dissipated, "closure": dissipated / loss if loss else None,
           "dissipated_by_part_J": parts, "affine_dissipated_J": affine,
           "non_affinity": {k: (parts[k] / affine[k] if affine[k] else None) for k in affine},
           "times_s": t.tolist(), "power_W": {k: p[f"power_{k}_W"].tolist() for k in ("normal", "tangential", "sliding")},
           "energy_J": energy.tolist()}
    if decay_rate_1_s:
        rate = max(2 * decay_rate_1_s, 2 * (omega_rad_s or 0.0))
        error = (rate * dt) ** 2 / 12
        what = (f"a power oscillating at 2 omega = {2 * omega_rad_s:.3g} rad/s" if omega_rad_s and omega_rad_s > decay_rate_1_s
                else f"an envelope decay time 1/Gamma = {1 / decay_rate_1_s:.3g} s")
        out["resolved"] = bool(error <= RESOLVED_ERROR)
        out["resolution"] = (f"frames {dt:.3g} s apart against {what}: the trapezoid errs by about {error:.2g} relative"
                             if out["resolved"] else
                             f"frames {dt:.3g} s apart do not resolve {what} (r dt = {rate * dt:.2g})")
    return out
