"""Coarse-graining kernels: one-dimensional factors, their antiderivatives, and the width convention.

Every kernel here but ``lucy_radial`` is a *tensor product* of one 1D kernel per resolved direction,
φ(r) = Π_a φ₁(r_a), each factor normalised to ∫φ₁ dx = 1. That choice is what lets fields meet
the grid exactly: the integral of φ over a grid cell is the product of 1D integrals, each a
difference of the closed-form antiderivative W(x) = ∫_{-∞}^x φ₁, so cell averages (the default
sampling, see :mod:`coarse.grid`) make the mass and momentum integrals exact to round-off in 1, 2
and 3 dimensions, and the 1D profile of a product kernel is exactly the average over the other
directions of the 2D or 3D field. The second antiderivative W₂(x) = ∫_{-∞}^x W gives the
line integral ψ of a 1D kernel along a branch vector in closed form.

Width convention (stated in the API, the CLI help and every output file):

- ``lucy`` and ``heaviside``: ``width`` is the **cutoff radius** c (m); φ₁ = 0 for |x| ≥ c.
  Lucy: φ₁(x) = 5/(4c) (1 + 3q)(1 − q)³, q = |x|/c, per-axis standard deviation c·√(2/21) ≈ 0.309c.
  Heaviside: φ₁ = 1/(2c) on |x| < c, standard deviation c/√3.
- ``gauss``: ``width`` is the **standard deviation** σ (m) of the untruncated Gaussian; it is cut
  at ``truncation`` standard deviations (cutoff c = truncation·σ, default 3) and renormalised so
  that ∫φ₁ = 1 exactly (no mass lost, unlike a plain cut at 3σ which keeps 97.07% in 3D).
- ``lucy_radial``: ``width`` is the cutoff radius c of the spherical Lucy kernel over the resolved
  dimensions (MercuryCG's Lucy, see :class:`Kernel`). Its support is a ball, π/6 of the cube of a
  product kernel with the same cutoff in 3D (π/4 of the square in 2D), so it touches ~1.9× (1.27×)
  fewer grid points; being no product, it has no closed-form cell average: on planes and volumes it
  gives point values at the nodes, whose integrals carry a quadrature error; on a profile it is
  the 1D Lucy factor itself, with exact cell averages.
"""
from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass

import numba
import numba.core.event
import numpy as np

from coarse.errors import CoarseInputError

KERNELS = ("lucy", "gauss", "heaviside", "lucy_radial")
#: lucy_radial runs the product loops with the Lucy factor where it equals them (one resolved axis)
_CODE = {"lucy": 0, "gauss": 1, "heaviside": 2, "lucy_radial": 0}
#: N_d of the radial Lucy kernel N_d/c^d (1 + 3q)(1 − q)³ in d = 1, 2, 3 dimensions (index d)
LUCY_NORM = (1.0, 1.25, 5.0 / math.pi, 105.0 / (16.0 * math.pi))
_SQRT2 = math.sqrt(2.0)
_SQRT_2_OVER_PI = math.sqrt(2.0 / math.pi)


@dataclass(frozen=True)
class Kernel:
    """A coarse-graining kernel.

    Parameters
    ----------
    name : ``"lucy"`` (default), ``"gauss"``, ``"heaviside"`` (tensor products of 1D factors) or
        ``"lucy_radial"``: the spherical Lucy kernel φ(r) = N_d/c^d (1 + 3q)(1 − q)³, q = r/c, r the
        distance over the d resolved axes (N_1 = 5/4, N_2 = 5/π, N_3 = 105/(16π); MercuryCG's Lucy).
        On one resolved axis it is the 1D Lucy factor, with exact cell averages; on planes and
        volumes it is sampled at the nodes (point values, ``sampling="node"``): no closed-form cell
        average exists for it, and its grid integrals carry a quadrature error that decays with h/c.
    width : m. Cutoff radius for lucy/lucy_radial/heaviside, standard deviation for gauss.
    truncation : gauss only: cutoff in standard deviations (the kernel is renormalised), > 0.
    """

    name: str = "lucy"
    width: float = 0.0
    truncation: float = 3.0

    def __post_init__(self):
        if self.name not in KERNELS:
            raise CoarseInputError(f"kernel = {self.name!r}: unknown kernel; allowed: {', '.join(KERNELS)}")
        if not (isinstance(self.width, (int, float, np.floating)) and math.isfinite(self.width) and self.width > 0):
            raise CoarseInputError(f"width = {self.width!r}: must be a finite length > 0 (m)")
        if not (math.isfinite(self.truncation) and 0.5 <= self.truncation <= 10.0):
            raise CoarseInputError(f"truncation = {self.truncation!r}: must lie in [0.5, 10] standard deviations")

    @property
    def radial(self) -> bool:
        """True for the spherical kernel (not a product of 1D factors)."""
        return self.name == "lucy_radial"

    @property
    def cutoff(self) -> float:
        """Support half-width c (m): φ₁(x) = 0 for |x| ≥ c."""
        return self.width * self.truncation if self.name == "gauss" else self.width

    @property
    def std(self) -> float:
        """Per-axis standard deviation of the (truncated, renormalised) 1D factor, m."""
        c = self.width
        if self.name in ("lucy", "lucy_radial"):  # radial: of its 1D form (one resolved axis)
            return c * math.sqrt(2.0 / 21.0)
        if self.name == "heaviside":
            return c / math.sqrt(3.0)
        k = self.truncation
        pdf = math.exp(-0.5 * k * k) / math.sqrt(2.0 * math.pi)
        return c * math.sqrt(1.0 - 2.0 * k * pdf / math.erf(k / _SQRT2))

    @property
    def convention(self) -> str:
        """One-line statement of what ``width`` means, written into every output file."""
        if self.name == "gauss":
            return (f"gauss: width = standard deviation {self.width:.6g} m, truncated at "
                    f"{self.truncation:g} sd (cutoff {self.cutoff:.6g} m) and renormalised; tensor product over resolved axes")
        if self.radial:
            return (f"lucy_radial: width = cutoff radius {self.width:.6g} m; spherical Lucy in the resolved dimensions "
                    "(point values at the nodes on planes and volumes)")
        return f"{self.name}: width = cutoff radius {self.width:.6g} m; tensor product of 1D factors over resolved axes"

    @property
    def params(self) -> np.ndarray:
        """Packed parameters for the compiled loops: [code, cutoff, sigma, erf(k/√2)]."""
        sigma = self.width if self.name == "gauss" else 0.0
        e = math.erf(self.truncation / _SQRT2) if self.name == "gauss" else 1.0
        return np.array([_CODE[self.name], self.cutoff, sigma, e], dtype=np.float64)

    def radial_value(self, r, dim: int) -> np.ndarray:
        """lucy_radial: φ(r) in ``dim`` (1, 2, 3) dimensions at distances r (m), 1/m^dim."""
        if not self.radial or dim not in (1, 2, 3):
            raise CoarseInputError(f"radial_value: kernel {self.name}, dim {dim}: needs lucy_radial and dim 1, 2 or 3")
        q = np.minimum(np.abs(np.asarray(r, dtype=np.float64)) / self.width, 1.0)
        return LUCY_NORM[dim] / self.width ** dim * (1.0 + 3.0 * q) * (1.0 - q) ** 3

    def value(self, x) -> np.ndarray:
        """φ₁(x), 1/m."""
        return _vectorised(0, self.params, np.asarray(x, dtype=np.float64))

    def cdf(self, x) -> np.ndarray:
        """W(x) = ∫_{-∞}^x φ₁, dimensionless."""
        return _vectorised(1, self.params, np.asarray(x, dtype=np.float64))

    def cdf_integral(self, x) -> np.ndarray:
        """W₂(x) = ∫_{-∞}^x W, m."""
        return _vectorised(2, self.params, np.asarray(x, dtype=np.float64))


def parse_width(text: str | float, diameter: float | None = None, key: str = "width") -> float:
    """A width in metres from ``"0.004"`` or ``"2d"`` (particle diameters; needs ``diameter`` in m)."""
    if isinstance(text, (int, float)):
        value = float(text)
    else:
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*(d?)\s*", str(text))
        if not m:
            raise CoarseInputError(f"{key} = {text!r}: expected a length in m (e.g. 0.004) or diameters (e.g. 2d)")
        try:
            value = float(m.group(1))
        except ValueError:
            raise CoarseInputError(f"{key} = {text!r}: expected a length in m (e.g. 0.004) or diameters (e.g. 2d)") from None
        if m.group(2):
            if diameter is None or not diameter > 0:
                raise CoarseInputError(f"{key} = {text!r}: a 'd' suffix needs the particle diameter, which is unknown")
            value *= diameter
    if not (math.isfinite(value) and value > 0):
        raise CoarseInputError(f"{key} = {text!r}: must be a length > 0 (m)")
    return value


# ---------------------------------------------------------------------------------------------
# Compiled code is cached on disk (``cache=True``: numba's cache, next to the sources or in
# NUMBA_CACHE_DIR), so only the first process after an install or a code change compiles.

class _CompileNotice(numba.core.event.Listener):
    """Logs once per process (logger ``coarse.compile``, INFO) when a loop of this package is
    compiled instead of loaded from the cache: the command line shows it on a terminal, so that the
    tens of seconds of a cold start are not silent. numba raises the event on cache misses only."""

    def __init__(self):
        self.said = False

    def on_start(self, event):
        # The listener is process-wide: it sees every library's compilations (py-pde's have
        # ``__module__`` None), so it reads nothing it cannot be sure of.
        func = getattr(event.data.get("dispatcher"), "py_func", None)
        module = getattr(func, "__module__", None)
        if not self.said and isinstance(module, str) and module.split(".")[0] == "coarse":
            self.said = True
            logging.getLogger("coarse.compile").info(
                "compiling the coarse-graining loops for this machine (once after an install or a code change, "
                "typically 10-40 s; later runs load them from numba's cache)")

    def on_end(self, event):
        pass


numba.core.event.register("numba:compile", _CompileNotice())


# ---------------------------------------------------------------------------------------------
# Compiled scalar primitives. p = Kernel.params = [code, c, sigma, E]. All take x in metres.

@numba.njit(cache=True)
def phi1(p, x):
    """φ₁(x): the normalised 1D factor, 1/m."""
    code = int(p[0])
    c = p[1]
    ax = abs(x)
    if ax >= c:
        return 0.0
    if code == 0:
        q = ax / c
        return 1.25 / c * (1.0 + 3.0 * q) * (1.0 - q) ** 3
    if code == 1:
        s = p[2]
        return math.exp(-0.5 * (x / s) ** 2) / (s * math.sqrt(2.0 * math.pi) * p[3])
    return 0.5 / c


@numba.njit(cache=True)
def cdf1(p, x):
    """W(x) = ∫_{-∞}^x φ₁: 0 below −c, 1 above c."""
    code = int(p[0])
    c = p[1]
    if x <= -c:
        return 0.0
    if x >= c:
        return 1.0
    if code == 0:
        q = abs(x) / c
        g = 1.25 * q * (1.0 + q * q * (-2.0 + q * (2.0 - 0.6 * q)))
        return 0.5 + g if x >= 0.0 else 0.5 - g
    if code == 1:
        return 0.5 * (math.erf(x / (p[2] * _SQRT2)) + p[3]) / p[3]
    return 0.5 * (x + c) / c


@numba.njit(cache=True)
def cdf2(p, x):
    """W₂(x) = ∫_{-∞}^x W: 0 below −c, x above c (the kernel is symmetric)."""
    code = int(p[0])
    c = p[1]
    if x <= -c:
        return 0.0
    if x >= c:
        return x
    if code == 0:
        q = x / c
        q2 = q * q
        h = 1.25 * q2 * (0.5 + q2 * (-0.5 + abs(q) * (0.4 - 0.1 * abs(q))))
        return 0.5 * (x + c) + c * (h - 0.375)
    if code == 1:
        s = p[2]
        e = p[3]
        k = c / s
        u = x / (s * _SQRT2)
        return (x * (math.erf(u) + e) + s * _SQRT_2_OVER_PI * (math.exp(-u * u) - math.exp(-0.5 * k * k))) / (2.0 * e)
    return 0.25 * (x + c) ** 2 / c


@numba.njit(cache=True)
def _vectorised(which, p, x):
    flat = x.ravel()
    out = np.empty(flat.size)
    for i in range(flat.size):
        if which == 0:
            out[i] = phi1(p, flat[i])
        elif which == 1:
            out[i] = cdf1(p, flat[i])
        else:
            out[i] = cdf2(p, flat[i])
    return out.reshape(x.shape)
