"""The classic chute-flow material on the random rough base reaches a steady uniform flow inside
its window, and there the bulk stress ratio -sigma_xz / sigma_zz equals tan(theta) (the momentum
balance of a steady uniform flow down a plane). Slow: about 3-6 min of LIGGGHTS on one rank.

The case is the chute campaign's (dem_cases/campaigns/chute.toml): 10 d x 5 d periodic box, bed
10 d deep, theta = 24 deg, 2.5 s of production (175 sqrt(d/g)), time step t_c/25.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from dem_cases.coarse_graining import compute, parameters
from dem_cases.store import RunStore
from tests.dem_cases.conftest import needs_liggghts, run_small

pytestmark = [pytest.mark.liggghts, pytest.mark.slow, needs_liggghts]

D = 0.002  # m
THETA = 24.0  # deg, inside the window found for chute.toml (docs/chute.md)
CASE = dict(material="chute", theta_deg=THETA, depth=10 * D, length=10 * D, width=5 * D, settle_time=0.1,
            duration=2.5, n_frames=400, timestep=2.84e-6)


def bulk_stress_ratio(store, t_from: float) -> tuple[float, float, int]:
    """-sigma_xz / sigma_zz (compression positive) of the bulk, kinetic + contact stress, per frame
    from ``t_from`` (s) on: (mean, standard error of the mean, frames).

    Stress profile along z (Lucy kernel of width 1 d, 200 bins over the box height, about 0.2 d);
    the bulk is 2 d above the base's surface (z = 0) up to 2 d below the free surface h, where h is
    the highest point at which the time-averaged density is half its maximum. Per frame, the ratio
    of the bulk sums (the depth average); frames 6.25 ms = 0.44 sqrt(d/g) apart, taken as independent
    (lag-1 autocorrelation of the per-frame ratio measured -0.01 at 12.5 ms).
    """
    with RunStore(store) as rs:
        first = int(np.searchsorted(rs.h5["frames/time"][()], t_from))
    res = compute(parameters(input=str(store), geometry="profile:z", bins="200", kernel="lucy", width="1d",
                             fields=["density", "kinetic_stress", "contact_stress"], frames=f"{first}:")).fields
    z = res.coords["z"]
    rho = np.asarray(res.fields["density"]).mean(axis=0)
    h = z[np.nonzero(rho > 0.5 * rho.max())[0].max()]
    bulk = (z >= 2 * D) & (z <= h - 2 * D)
    sigma = np.asarray(res.fields["kinetic_stress"]) + np.asarray(res.fields["contact_stress"])
    ratio = -sigma[:, bulk, 0, 2].sum(axis=1) / sigma[:, bulk, 2, 2].sum(axis=1)
    return float(ratio.mean()), float(ratio.std(ddof=1) / math.sqrt(len(ratio))), len(ratio)


def test_chute_material_steady_and_stress_ratio(tmp_path_factory):
    summary, params, material, out = run_small(tmp_path_factory, "inclined", CASE, name="chute24")
    with RunStore(out / "run.h5") as rs:
        ss = rs.attrs["steady_state"]
    assert ss["verdict"] == "steady", ss
    mean, err, n = bulk_stress_ratio(out / "run.h5", ss["window"][0])
    tan = math.tan(math.radians(THETA))
    assert n >= 180
    assert err < 0.015 * tan  # the error is small enough for the 2 % check to mean something (measured 1.5 % at 200 frames)
    assert abs(mean / tan - 1) < 0.02, (mean, err, tan)
