"""kernel_cubature: time to nu and lambda at 1e-8 relative error, cubature against adaptive quadrature.

Ours: the product cubature of ``continuum.kernel`` at the smallest node counts whose error against
the closed form is below 1e-8 (found first, then timed). Baseline: scipy's ``tplquad`` over the ball
in spherical coordinates for the same two quadratic fields, at epsrel = 1e-8 — what a user would
otherwise write.
Tiny mode (``run(tiny=True)``): the paper material's row, one timed call, tplquad at epsrel = 0.1
(scipy's Python integrand costs seconds per call even then).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import integrate

from benchmarks.timing import measure, protocol, record, timing_fields
from continuum.forcelaw import law_for_material
from continuum.kernel import closed_form, cubature_coefficients, kappa_for
from continuum.material import load_material


def _tplquad_nu(law, kappa, epsrel=1e-8):
    """nu by scipy tplquad of kappa Int [M(y) Dv]_x dy for v = (z^2/2, 0, 0)."""
    def integrand(phi, theta, s):
        yhat = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
        y = s * yhat
        dv = np.array([0.5 * y[2] ** 2, 0.0, 0.0])
        f = law.dissipative_force(y[None, :], dv[None, :])[0, 0]
        return float(f) * s * s * math.sin(theta)
    val, _ = integrate.tplquad(integrand, 0.0, law.support, 0.0, math.pi, 0.0, 2 * math.pi, epsabs=0, epsrel=epsrel)
    return kappa * val


def run(tiny: bool = False) -> list[dict]:
    out = []
    for name in ("paper",) if tiny else ("paper", "glass"):
        mat = load_material(f"dem_cases/materials/{name}.toml")
        law = law_for_material(mat)
        kappa, _ = kappa_for(mat)
        exact = closed_form(law, kappa)
        n = 2
        while abs(cubature_coefficients(law, kappa, n_radial=n, n_polar=3, n_azimuth=5).nu - exact.nu) > 1e-8 * exact.nu:
            n += 1
        ours = measure(lambda: cubature_coefficients(law, kappa, n_radial=n, n_polar=3, n_azimuth=5), **protocol(tiny, 7))
        epsrel = 1e-1 if tiny else 1e-8  # tiny: a second, not half a minute, per tplquad call
        last = []
        base = measure(lambda: last.append(_tplquad_nu(law, kappa, epsrel)), **protocol(tiny, 5, 0))
        base_err = abs(last[-1] - exact.nu) / exact.nu
        out.append(record(f"kernel_cubature[{name}]", "s", ours["median_s"], "scipy tplquad (nu only)",
                          base["median_s"], higher_is_better=False, **timing_fields(ours),
                          baseline_spread_s=base["spread_s"], baseline_repeat=base["repeat"], n_radial=n,
                          baseline_relative_error=base_err, baseline_epsrel=epsrel))
    return out
