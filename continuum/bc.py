"""Boundary conditions on node-centred grids, imposed through one ghost node per side.

Every condition is written with the outward normal n of the side it sits on, as (40) does:

- ``dirichlet``: u = value.
- ``neumann``:   du/dn = value.
- ``navier``:    du/dn = -k (u - value), k >= 0 (1/m), ``value`` the wall's tangential velocity;
  this is (40) and, read with u_inf = u(0), (36). k = 0 is free slip (Neumann), k -> inf no slip
  (Dirichlet); k = inf is accepted and means Dirichlet.
- ``antislip``:  du/dn = +k (u - value): the sign (50) prints on the bottom and left walls of the
  vibrating bed (form=paper only). It admits modes that grow like e^{nu k^2 t}.
- ``periodic``.

The ghost value u_g beyond a boundary node u_b (inner neighbours u_1, u_2) is
  Robin kinds:   u_g = u_1 + 2h (-beta u_b + gamma),  (du/dn)(b) = (u_g - u_1)/(2h) exactly,
  Dirichlet:     u_g = 3u_b - 3u_1 + u_2 (quadratic extrapolation), used only by first and mixed
                 derivatives of a component whose boundary value is held; the central first
                 difference then equals the one-sided second-order formula (-3u_b + 4u_1 - u_2)/2h,
with beta = k (navier), -k (antislip), 0 (neumann) and gamma = beta * value (navier/antislip) or value
(neumann). The same ghost rule feeds the sparse matrices (``continuum.operators``) and the compiled
2D stencil (``continuum.stencil``), so the two agree to round-off (tested).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from continuum.errors import ContinuumInputError

KINDS = ("dirichlet", "neumann", "navier", "antislip", "periodic")
# integer codes understood by the compiled stencil
CODE_DIRICHLET, CODE_ROBIN, CODE_PERIODIC, CODE_EXTRAPOLATE = 0, 1, 2, 3


@dataclass(frozen=True)
class BC:
    """One boundary condition on one side for one component (see the module docstring)."""

    kind: str
    value: float = 0.0
    k: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ContinuumInputError(f"boundary kind = {self.kind!r}: must be one of {', '.join(KINDS)}")
        if not math.isfinite(self.value):
            raise ContinuumInputError(f"boundary value = {self.value!r}: must be finite")
        if self.kind in ("navier", "antislip"):
            if math.isnan(self.k) or self.k < 0:
                raise ContinuumInputError(
                    f"k = {self.k!r}: the slip coefficient must be >= 0 (1/m); k = 0 is free slip, "
                    f"k = inf no slip (the anti-slip sign is the kind 'antislip', not a negative k)")
            if self.kind == "antislip" and math.isinf(self.k):
                raise ContinuumInputError("k = inf with kind 'antislip': must be finite")

    @property
    def held(self) -> bool:
        """True if the boundary node's value is prescribed (Dirichlet, or Navier with k = inf)."""
        return self.kind == "dirichlet" or (self.kind == "navier" and math.isinf(self.k))

    @property
    def beta(self) -> float:
        """Coefficient of u in du/dn = -beta u + gamma (1/m)."""
        return {"navier": self.k, "antislip": -self.k}.get(self.kind, 0.0)

    @property
    def gamma(self) -> float:
        """Constant in du/dn = -beta u + gamma (units of u per m)."""
        if self.kind == "neumann":
            return self.value
        return self.beta * self.value if self.kind in ("navier", "antislip") else 0.0

    @property
    def homogeneous(self) -> bool:
        return self.value == 0.0

    def code(self) -> int:
        if self.kind == "periodic":
            return CODE_PERIODIC
        return CODE_DIRICHLET if self.held else CODE_ROBIN


DIRICHLET0 = BC("dirichlet")
PERIODIC = BC("periodic")


def navier(k: float, value: float = 0.0) -> BC:
    """Navier slip du/dn = -k (u - value) of (40); k = inf gives the no-slip Dirichlet condition."""
    return BC("navier", value, float(k))


@dataclass(frozen=True)
class VectorBCs:
    """Conditions for a 2D vector field (v1, v2) on the sides of a rectangle.

    Each side holds (condition on v1, condition on v2). Walls: the normal component is held (the
    wall's normal velocity, 0 in the frame where the wall is at rest), the tangential one obeys the
    given condition. Only homogeneous conditions (value 0) are used in 2D.
    """

    left: tuple
    right: tuple
    bottom: tuple
    top: tuple

    def __post_init__(self):
        for side in ("left", "right", "bottom", "top"):
            pair = getattr(self, side)
            if len(pair) != 2 or not all(isinstance(b, BC) for b in pair):
                raise ContinuumInputError(f"{side}: must be a pair of BC (v1, v2)")
            if not all(b.homogeneous for b in pair):
                raise ContinuumInputError(f"{side}: 2D conditions must be homogeneous (value = 0); "
                                          f"write the problem in the frame where the wall is at rest")
        px = [b.kind == "periodic" for b in (*self.left, *self.right)]
        py = [b.kind == "periodic" for b in (*self.bottom, *self.top)]
        if any(px) != all(px) or any(py) != all(py):
            raise ContinuumInputError("periodic sides must come in opposite pairs for both components")

    @classmethod
    def walls(cls, left: BC, right: BC, bottom: BC, top: BC) -> "VectorBCs":
        """Rigid walls at rest: normal component 0, tangential component as given per side."""
        return cls((DIRICHLET0, left), (DIRICHLET0, right), (bottom, DIRICHLET0), (top, DIRICHLET0))

    @classmethod
    def periodic(cls) -> "VectorBCs":
        p = (PERIODIC, PERIODIC)
        return cls(p, p, p, p)

    @property
    def is_periodic(self) -> bool:
        return self.left[0].kind == "periodic" and self.bottom[0].kind == "periodic"

    def axis(self, component: int, axis: int) -> tuple[BC, BC]:
        """(low side, high side) conditions of ``component`` (0: v1, 1: v2) along ``axis`` (0: x, 1: y)."""
        lo, hi = (self.left, self.right) if axis == 0 else (self.bottom, self.top)
        return lo[component], hi[component]
