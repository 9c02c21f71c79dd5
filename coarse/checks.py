"""Checks of coarse-grained fields: integrals against particle sums, continuity, momentum balance.

Each check returns plain numbers with the scale it is relative to, so the CLI can print them and
tests can assert them:

- conservation: ∫ρ dV against Σ m_i (total) and Σ m_i κ_i (kernel mass on the grid); the same for
  momentum. With cell sampling ∫ρ dV = Σ m κ to round-off; κ = 1 unless a kernel crosses a wall.
- continuity between two frames a, b: R = (ρ_b − ρ_a)/Δt + ∇·(j_a + j_b)/2, relative to
  max(rms ∂ρ/∂t, rms ∇·j). Finite differences: fourth-order central in space, the trapezoid in
  time; the residual measures their error and nothing else.
- momentum balance (steady): R = ∇·(ρV⊗V + σ^k + σ^c) − ρg − t, relative to
  max(rms ρg, rms ∇·σ^c). In a static packing R = −Σ m_i a_i φ (the particles' inertia).

Derivatives act on resolved coordinates only: fourth-order central differences (wrapped on
periodic axes; on walled axes the two outermost cells use ``numpy.gradient``'s second-order
one-sided formulas); on cylindrical grids the divergence has
the axisymmetric metric terms. Cells where ρ is masked count as empty (V = 0, σ^k = 0).
"""
from __future__ import annotations

import numpy as np

from coarse.errors import CoarseInputError
from coarse.grid import Grid


def integral(grid: Grid, field: np.ndarray) -> np.ndarray:
    """∫ field dV over the grid (the components kept), field in units/m³ → units."""
    vol = grid.cell_volume
    nd = vol.ndim
    f = np.nan_to_num(np.asarray(field, dtype=float))
    return np.tensordot(vol, f, axes=(list(range(nd)), list(range(nd))))


def conservation(grid: Grid, fields: dict, sums: dict) -> dict:
    """Mass and momentum integrals against the particle sums (relative differences, dimensionless)."""
    out = {}
    if "density" in fields:
        mi = float(integral(grid, fields["density"]))
        out.update(mass_integral=mi, total_mass=sums["total_mass"], mass_in_grid=sums["mass_in_grid"],
                   mass_rel_error=abs(mi - sums["mass_in_grid"]) / sums["mass_in_grid"],
                   mass_rel_error_total=abs(mi - sums["total_mass"]) / sums["total_mass"])
    if "momentum" in fields:
        ji = integral(grid, fields["momentum"])
        ref = np.asarray(sums["momentum_in_grid"])
        # relative to the momentum scale Σ m |v| would need velocities; use the largest component sum
        scale = max(np.abs(ref).max(), np.abs(sums["total_momentum"]).max(), 1e-300)
        out.update(momentum_integral=ji.tolist(), total_momentum=np.asarray(sums["total_momentum"]).tolist(),
                   momentum_in_grid=ref.tolist(), momentum_rel_error=float(np.abs(ji - ref).max() / scale))
    if "contact_stress" in fields and "love_weber" in sums:
        si = integral(grid, fields["contact_stress"])
        lw = np.asarray(sums["love_weber"])
        out.update(stress_integral=si.tolist(), love_weber=lw.tolist(),
                   love_weber_rel_error=float(np.abs(si - lw).max() / max(np.abs(lw).max(), 1e-300)))
    return out


# ------------------------------------------------------------------------------------ derivatives
def _d(grid: Grid, f: np.ndarray, k: int) -> np.ndarray:
    """∂f/∂q_k along grid axis k (resolved coordinate k), m⁻¹ × units."""
    h = grid.spacing[k]
    n = grid.shape[k]
    flags = grid.loop_geometry[3]
    q_axis = _q_axis(grid, k)
    periodic = bool(flags[q_axis] & 2)
    if n < 3:
        raise CoarseInputError(f"bins along {grid.coordinate_names[k]} = {n}: derivatives need at least 3 cells")
    if n < 5:
        return np.gradient(f, h, axis=k, edge_order=2) if not periodic else \
            (np.roll(f, -1, axis=k) - np.roll(f, 1, axis=k)) / (2 * h)
    # fourth-order central differences (the cell averages of a kernel sum are smooth on the scale
    # of the cutoff, so this makes the residuals measure the physics, not the differencing)
    if periodic:
        return (8 * (np.roll(f, -1, axis=k) - np.roll(f, 1, axis=k)) - (np.roll(f, -2, axis=k) - np.roll(f, 2, axis=k))) / (12 * h)
    out = np.gradient(f, h, axis=k, edge_order=2)
    ff = np.moveaxis(f, k, 0)
    o = np.moveaxis(out, k, 0)
    o[2:-2] = (8 * (ff[3:-1] - ff[1:-3]) - (ff[4:] - ff[:-4])) / (12 * h)
    return out


def _q_axis(grid: Grid, k: int) -> int:
    if grid.cylindrical:
        return 0 if k == 0 else 2
    return grid.axes[k]


def divergence_vector(grid: Grid, v: np.ndarray) -> np.ndarray:
    """∇·v (v grid shape + (3,), components x,y,z or r,θ,axis), units/m."""
    out = np.zeros(grid.shape)
    if grid.cylindrical:
        r = grid.centers[0].reshape((-1,) + (1,) * (len(grid.shape) - 1))
        out += _d(grid, r * v[..., 0], 0) / r
        if grid.geometry == "rz":
            out += _d(grid, v[..., 2], 1)
        return out
    for k, a in enumerate(grid.axes):
        out += _d(grid, v[..., a], k)
    return out


def divergence_tensor(grid: Grid, t: np.ndarray) -> np.ndarray:
    """(∇·T)_α = ∂_β T_αβ (divergence over the second index), grid shape + (3,), units/m."""
    out = np.zeros(grid.shape + (3,))
    if grid.cylindrical:
        r = grid.centers[0].reshape((-1,) + (1,) * (len(grid.shape) - 1))
        d_r = lambda f: _d(grid, f, 0)  # noqa: E731
        out[..., 0] = d_r(t[..., 0, 0]) + (t[..., 0, 0] - t[..., 1, 1]) / r
        out[..., 1] = d_r(t[..., 1, 0]) + (t[..., 1, 0] + t[..., 0, 1]) / r
        out[..., 2] = d_r(t[..., 2, 0]) + t[..., 2, 0] / r
        if grid.geometry == "rz":
            for a in range(3):
                out[..., a] += _d(grid, t[..., a, 2], 1)
        return out
    for k, b in enumerate(grid.axes):
        for a in range(3):
            out[..., a] += _d(grid, t[..., a, b], k)
    return out


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else 0.0


def continuity_residual(grid: Grid, rho_a, rho_b, j_a, j_b, dt: float) -> dict:
    """R = (ρ_b − ρ_a)/Δt + ∇·(j_a + j_b)/2 (kg/(m³ s)) and its size relative to the larger term."""
    if not dt > 0:
        raise CoarseInputError(f"dt = {dt}: frames must be in increasing time order (dt > 0 s)")
    drho = (np.asarray(rho_b) - np.asarray(rho_a)) / dt
    div = divergence_vector(grid, 0.5 * (np.asarray(j_a) + np.asarray(j_b)))
    res = drho + div
    scale = max(_rms(drho), _rms(div), 1e-300)
    return dict(residual=res, scale=scale, relative_rms=_rms(res) / scale,
                relative_max=float(np.nanmax(np.abs(res)) / scale), drho_dt_rms=_rms(drho), div_j_rms=_rms(div))


def convective_flux(density, momentum) -> np.ndarray:
    """ρV⊗V = j⊗j/ρ (Pa), 0 where ρ = 0."""
    rho = np.asarray(density, dtype=float)
    j = np.asarray(momentum, dtype=float)
    valid = np.isfinite(rho) & (rho > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(valid[..., None, None],
                        np.einsum("...a,...b->...ab", j, j) / np.where(valid, rho, 1.0)[..., None, None], 0.0)


def momentum_residual(grid: Grid, density, momentum, kinetic_stress, contact_stress, boundary_force, gravity,
                      dj_dt=None, convective=None) -> dict:
    """R = ∂j/∂t + ∇·(ρV⊗V + σ^k + σ^c) − ρg − t (N/m³) and its size relative to max(rms ρg, rms ∇·σ^c).

    ``gravity`` (3,) m/s² in the grid's component basis; ``dj_dt`` optional (steady: omitted);
    ``convective``: ρV⊗V if given (for time averages, the mean of the per-frame values, which
    keeps the temporal fluctuations that j̄⊗j̄/ρ̄ would drop), else j⊗j/ρ of the fields given.
    """
    rho = np.asarray(density, dtype=float)
    conv = convective_flux(rho, momentum) if convective is None else np.asarray(convective, dtype=float)
    sk = np.nan_to_num(np.asarray(kinetic_stress, dtype=float)) if kinetic_stress is not None else 0.0
    sc = np.asarray(contact_stress, dtype=float)
    t = np.asarray(boundary_force, dtype=float) if boundary_force is not None else 0.0
    g = np.asarray(gravity, dtype=float).reshape(3)
    div_c = divergence_tensor(grid, sc)
    body = rho[..., None] * g
    res = divergence_tensor(grid, conv + sk) + div_c - body - t
    if dj_dt is not None:
        res = res + np.asarray(dj_dt)
    scale = max(_rms(body), _rms(div_c), 1e-300)
    return dict(residual=res, scale=scale, relative_rms=_rms(res) / scale,
                relative_max=float(np.nanmax(np.abs(res)) / scale), body_force_rms=_rms(body),
                div_contact_stress_rms=_rms(div_c))
