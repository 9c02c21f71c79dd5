"""linear_response: wall time of the linear response of a 4000-grain packing (the shear wave's demo size).

The packing: 4000 equal grains (d = 2 mm, 2500 kg/m^3) on a face-centred cubic lattice of 10^3
cells in a periodic cube, compressed to an overlap of 2 % of d (12 contacts each, 24 000
contacts: more than the 8.4 per grain of the prepared demo packings, so an upper bound) and
displaced at random by 0.3 % of d (so that the residual forces and the prestress are not those of
a perfect lattice), with the paper material (hooke/stiffness, no_history, no rotation: 12 000
unknowns) and with the same packing rotating under Hooke with a history spring (24 000 unknowns).
Timed: building M, K, C (``assemble``, median of 5 after a warm-up) and integrating the demo's
production, 0.03 s at the DEM's step 2.52e-6 s (11 905 Verlet steps), from the transverse mode
sum_m 5 mm/s sin(k_m z), m = 1, 2, 3, with the three mode projections at the thermo's interval
(every 7 steps): one timed run after one untimed warm-up of 200 steps (one run costs 1-2 minutes
on the shared 2-core machine; ``repeat_note``). No baseline is measured in the same run:
the DEM production of the same size costs minutes (docs/dem-cases.md).
Tiny mode (``run(tiny=True)``): 2^3 cells (32 grains), 200 steps, one call each.
"""
from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.timing import measure, protocol, record, timing_fields
from continuum.linear_response import assemble, integrate, linearised_contacts, mode_projection
from continuum.material import Contact

PAPER = Contact(normal="hooke/stiffness", tangential="no_history", friction=1e6, rotation=False, kn=2000.0,
                kt=571.4, gamman=5000.0, gammat=1000.0)
ROTATING = Contact(normal="hooke/stiffness", tangential="history", friction=0.5, rotation=True, kn=2000.0,
                   kt=571.4, gamman=5000.0, gammat=1000.0)
D, RHO, DT, DURATION, THERMO_EVERY = 2e-3, 2500.0, 2.52e-6, 0.03, 7


def fcc_packing(cells: int, seed: int = 1):
    """Positions (m), radii, masses, contact pairs and overlaps of the module doc's packing; box side (m)."""
    a_nn = 0.98 * D
    a = a_nn * math.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.array(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij")).reshape(3, -1).T
    x = ((g[:, None, :] + basis[None]) * a).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    x += rng.normal(scale=0.003 * D, size=x.shape)
    side = cells * a
    n = len(x)
    # neighbours: the 12 nearest sites of the lattice (minimum image)
    cell = np.floor(x / (side / cells)).astype(int) % cells
    pairs = []
    key = {tuple(c): [] for c in np.unique(cell, axis=0)}
    for k, c in enumerate(map(tuple, cell)):
        key[c].append(k)
    for c, members in key.items():
        near = []
        for dc in np.array(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij")).reshape(3, -1).T:
            near += key.get(tuple((np.array(c) + dc) % cells), [])
        near = np.array(sorted(set(near)))
        for k in members:
            pairs.append(np.column_stack([np.full(len(near), k), near])[near > k])
    ij = np.unique(np.concatenate(pairs), axis=0)
    d = x[ij[:, 0]] - x[ij[:, 1]]
    d -= np.rint(d / side) * side
    delta = D - np.linalg.norm(d, axis=1)
    keep = delta > 0
    radius = np.full(n, D / 2)
    mass = RHO * math.pi * D**3 / 6 * np.ones(n)
    return x, radius, mass, ij[keep, 0], ij[keep, 1], delta[keep], side


def _case(law: Contact, cells: int, n_steps: int, tiny: bool):
    x, rad, m, i, j, delta, side = fcc_packing(cells)
    box, per = np.full(3, side), np.array([True] * 3)
    cs = linearised_contacts(law, i, j, rad, m, delta)
    build = measure(lambda: assemble(x, rad, m, cs, box, per, law.rotation), **protocol(tiny))
    system = assemble(x, rad, m, cs, box, per, law.rotation)
    ks = [2 * math.pi * k / side for k in (1, 2, 3)]
    v0 = np.zeros(system.n_dof)
    v0[0:3 * len(x):3] = sum(0.005 * np.sin(k * x[:, 2]) for k in ks)
    steps = np.arange(0, n_steps + 1, THERMO_EVERY)
    proj = {mm: (lambda pos, vel, k=k: mode_projection(pos, vel, np.zeros(3), box, k, 0)) for mm, k in enumerate(ks, 1)}
    if not tiny:
        integrate(system, v0, DT, 200, steps[steps <= 200], proj)  # warm-up
    t0, c0 = time.perf_counter(), time.process_time()
    tr = integrate(system, v0, DT, n_steps, steps, proj)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return system, build, wall, cpu, tr


def run(tiny: bool = False) -> list[dict]:
    cells = 2 if tiny else 10
    n_steps = 200 if tiny else int(round(DURATION / DT))
    rows = []
    for name, law in (("paper", PAPER), ("hooke-history-rotation", ROTATING)):
        system, build, wall, cpu, tr = _case(law, cells, n_steps, tiny)
        common = dict(n_particles=system.n_particles, n_dof=system.n_dof, n_contacts=system.n_contacts,
                      n_steps=n_steps, timestep_s=DT, nnz_stiffness=int(system.stiffness.nnz),
                      stability_undamped_s=tr.stability["undamped_s"], stability_dashpot_s=tr.stability["dashpot_s"],
                      energy_check_passed=tr.stability["energy_check_passed"])
        rows.append(record(f"linear_response_build[{name},{system.n_particles}]", "s", build["median_s"], None, None,
                           higher_is_better=False, **timing_fields(build), **common))
        rows.append(record(f"linear_response_ringdown[{name},{system.n_particles}]", "s", wall, None, None,
                           higher_is_better=False, repeat=1, cpu_median_s=cpu,
                           repeat_note="one run costs 1-2 minutes on the shared 2-core machine",
                           per_step_s=wall / n_steps, **common))
    return rows
