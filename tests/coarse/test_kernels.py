"""Kernels: normalisation, antiderivatives, width convention, line integrals against fine quadrature."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from coarse.errors import CoarseInputError
from coarse.kernels import Kernel, parse_width
from coarse.scatter import CELL, NODE, axis_range, axis_weights

KERNELS = [Kernel("lucy", 0.002), Kernel("gauss", 0.0007), Kernel("gauss", 0.0007, truncation=2.0),
           Kernel("heaviside", 0.002)]


@pytest.mark.parametrize("k", KERNELS, ids=lambda k: f"{k.name}-{k.truncation}")
def test_normalised_and_antiderivatives(k):
    c = k.cutoff
    total, _ = integrate.quad(lambda x: float(k.value(x)), -c, c, points=[0.0], epsabs=1e-14, epsrel=1e-13, limit=200)
    assert total == pytest.approx(1.0, abs=1e-12)
    xs = np.linspace(-1.2 * c, 1.2 * c, 37)
    for x in xs:
        w, _ = integrate.quad(lambda t: float(k.value(t)), -c, min(max(x, -c), c), points=[0.0] if -c < 0 < x else None,
                              epsabs=1e-14, epsrel=1e-13, limit=200)
        assert float(k.cdf(x)) == pytest.approx(w, abs=1e-12)
        w2, _ = integrate.quad(lambda t: float(k.cdf(t)), -c, x, points=[0.0] if -c < 0 < x else None,
                               epsabs=1e-16, epsrel=1e-13, limit=200) if x > -c else (0.0, 0.0)
        assert float(k.cdf_integral(x)) == pytest.approx(w2, abs=1e-13 * c)


@pytest.mark.parametrize("k", KERNELS, ids=lambda k: f"{k.name}-{k.truncation}")
def test_std_property(k):
    c = k.cutoff
    var, _ = integrate.quad(lambda x: x * x * float(k.value(x)), -c, c, points=[0.0], epsabs=1e-18, limit=200)
    assert k.std == pytest.approx(math.sqrt(var), rel=1e-10)


def test_width_convention():
    assert Kernel("lucy", 0.003).cutoff == 0.003
    assert Kernel("gauss", 0.001).cutoff == pytest.approx(0.003)        # 3 sd by default
    assert Kernel("lucy", 1.0).std == pytest.approx(math.sqrt(2 / 21))  # 0.309 c
    assert "standard deviation" in Kernel("gauss", 0.001).convention
    assert "cutoff radius" in Kernel("lucy", 0.001).convention
    assert parse_width("2d", 0.002) == pytest.approx(0.004)
    assert parse_width("0.004") == 0.004


@pytest.mark.parametrize("bad", [dict(name="cubic", width=1.0), dict(width=0.0), dict(width=-1.0),
                                 dict(width=float("nan")), dict(name="gauss", width=1.0, truncation=0.1)])
def test_bad_kernel(bad):
    with pytest.raises(CoarseInputError) as e:
        Kernel(**bad)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("text", ["0", "-1d", "abc", "1e"])
def test_bad_width(text):
    with pytest.raises(CoarseInputError, match="width"):
        parse_width(text, 0.002)
    with pytest.raises(CoarseInputError, match="diameter"):
        parse_width("2d", None)


def _segment_weights(k, mode, x, u, lo=0.0, h=0.0007):
    k0, m = axis_range(k.cutoff, x, x + u, lo, h, 1)
    w = np.zeros(m)
    axis_weights(k.params, mode, x, u, lo, h, 1, k0, m, w)
    return k0, w


def _reference_weight(k, mode, x, u, e0, e1):
    """ψ̄ of one cell [e0, e1] (CELL) or h·ψ at its centre (NODE) by adaptive quadrature in s,
    split where the integrand has kinks or jumps (arguments 0, ±c)."""
    c, h = k.cutoff, e1 - e0
    if mode == CELL:
        def f(s):
            return float(k.cdf(e1 - x - s * u) - k.cdf(e0 - x - s * u))
        anchors = (e0, e1)
    else:
        def f(s):
            return h * float(k.value(0.5 * (e0 + e1) - x - s * u))
        anchors = (0.5 * (e0 + e1),)
    pts = sorted(s for s in {(e - x - t) / u for e in anchors for t in (-c, 0.0, c)} if 0.0 < s < 1.0)
    edges = [0.0] + pts + [1.0]
    return sum(integrate.quad(f, a, b, epsabs=1e-16, epsrel=1e-13, limit=200)[0] for a, b in zip(edges[:-1], edges[1:]))


@pytest.mark.parametrize("k", KERNELS, ids=lambda k: f"{k.name}-{k.truncation}")
@pytest.mark.parametrize("u", [0.0017, -0.0011, 0.00013, -2e-6, 3e-9])
@pytest.mark.parametrize("mode", [CELL, NODE])
def test_line_integral_closed_form_against_fine_quadrature(k, u, mode):
    """ψ of a 1D kernel along a branch (closed form via W₂; exact piecewise Gauss–Legendre for
    short branches) against adaptive quadrature split at the kernel's breakpoints: 1e-11."""
    x, h = 0.00731, 0.0007
    k0, w = _segment_weights(k, mode, x, u, h=h)
    ref = np.array([_reference_weight(k, mode, x, u, (k0 + j) * h, (k0 + j + 1) * h) for j in range(len(w))])
    assert np.abs(w - ref).max() < 1e-11
    if mode == CELL:
        assert w.sum() == pytest.approx(1.0, abs=2e-15)  # telescoping: exact


def test_gauss_renormalised_keeps_all_mass():
    """A radial Gaussian cut at 3 sd keeps 97.07% of the mass in 3D unless renormalised; ours
    (a product of renormalised 1D factors) keeps all of it."""
    from scipy.stats import chi2
    k = Kernel("gauss", 1.0, truncation=3.0)
    assert float(k.cdf(3.0) - k.cdf(-3.0)) == 1.0
    assert chi2.cdf(9.0, 3) == pytest.approx(0.9707, abs=1e-4)


@pytest.mark.parametrize("geom,bins", [("volume", (16, 12, 20)), ("plane:xz", (16, 20))])
def test_line_integral_3d_against_fine_quadrature(geom, bins):
    """On 2D/3D grids ψ is integrated along the branch by Gauss–Legendre (2 + ⌈2|b_a|/h⌉ nodes by
    default): against 30× more nodes per cell the contact stress agrees to 2e-4 of its largest
    value for Lucy and Gauss (measured 4e-5 … 1e-4) and 1e-2 for Heaviside (measured 7e-3)."""
    from coarse.fields import CoarseGrainer
    from coarse.grid import Domain, parse_geometry

    from .conftest import random_contacts, random_particles

    rng = np.random.default_rng(5)
    dom = Domain((0, 0, 0), (0.016, 0.012, 0.02), (True, True, True))
    P = random_particles(rng, dom, 200)
    C = random_contacts(rng, dom, P, 300)
    g = parse_geometry(geom, dom, bins)
    for k, tol in ((Kernel("lucy", 0.002), 2e-4), (Kernel("gauss", 0.0007), 2e-4), (Kernel("heaviside", 0.002), 1e-2)):
        fine = CoarseGrainer(g, k, fields=("contact_stress",), segment_resolution=60, max_segment_nodes=64)
        ref = fine.compute(P, C).fields["contact_stress"]
        got = CoarseGrainer(g, k, fields=("contact_stress",)).compute(P, C).fields["contact_stress"]
        assert np.abs(got - ref).max() < tol * np.abs(ref).max(), k.name
