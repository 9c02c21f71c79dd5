"""The stress budget: its parts add up to the total CG stress to round-off, and an affine flow's
dashpots are what the affine prediction says (non-affinity factor 1)."""
from pathlib import Path

import numpy as np
import pytest

from coarse.analysis import Frame, System, run
from coarse.field_analysis import FieldsOptions
from coarse.grid import Domain
from coarse.stress_budget import PARTS, StressBudgetAnalysis
from continuum.forcelaw import PairLaw
from continuum.material import material_from_dict
from dem_cases.frame_sources import StoreSource

STORE = Path(__file__).resolve().parents[2] / "dem_cases" / "data" / "cg_reference" / "inclined_small.run.h5"


def test_budget_closes_to_round_off_on_a_stored_run():
    """A glass inclined run (hertz + history, rotation, frozen base): kinetic + elastic + normal and
    tangential dashpot + sliding + residual + boundary = the total stress, frame by frame, to 1e-13
    of its largest value; the residual (LIGGGHTS' force minus the reconstructed one) is below 1e-3
    of the total, and every part is finite."""
    with StoreSource(STORE) as src:
        law = PairLaw(material_from_dict(src.store.attrs["material"]).contact)
        (b,) = run(src, [StressBudgetAnalysis(FieldsOptions(geometry="profile:z"), law)])
    assert b.n_frames == 6
    assert b.closure < 1e-13
    scale = np.nanmax(np.abs(b.total))
    assert np.nanmax(np.abs(b.parts["residual"])) < 1e-3 * scale
    assert np.nanmax(np.abs(b.parts["sliding"])) > 0 and np.nanmax(np.abs(b.parts["boundary"])) > 0
    for name in PARTS:
        assert np.isfinite(b.parts[name]).any(), name


class _AffineShear:
    """A simple-cubic lattice in uniform shear v_x = rate z (no rotation), every nearest-neighbour
    pair in contact, each force exactly the law's: the dashpots then see the affine velocity."""

    def __init__(self, law, contact, rate=20.0, n=8, d=0.002, overlap=1e-6):
        a = d - overlap
        idx = np.array([(i, j, k) for k in range(n) for j in range(n) for i in range(n)], float)
        self.pos = (idx + 0.5) * a
        self.vel = np.zeros_like(self.pos)
        self.vel[:, 0] = rate * self.pos[:, 2]
        m = 2500.0 * np.pi * d**3 / 6
        L = n * a
        self.system = System(ids=np.arange(1, n**3 + 1), types=np.ones(n**3, int), radius=np.full(n**3, d / 2),
                             mass=np.full(n**3, m), domain=Domain(np.zeros(3), np.full(3, L),
                                                                  np.array([True, True, False])),
                             has_contacts=True)
        pairs = [(p, q) for p in range(n**3) for q in range(n**3) if q > p
                 and np.isclose(np.linalg.norm(self._mi(self.pos[q] - self.pos[p], L)), a)]
        i, j = np.array(pairs).T
        e = self._mi(self.pos[i] - self.pos[j], L) / a
        dv = self.vel[i] - self.vel[j]
        vn = np.sum(dv * e, axis=1)
        kn, kt, gn, gt = law.coefficients(d / 2, m, d / 2, m, np.full(len(i), overlap))
        force = (kn * overlap - gn * vn)[:, None] * e - gt[:, None] * (dv - vn[:, None] * e)
        self.contacts = dict(id_i=i + 1, id_j=j + 1, pos_i=self.pos[i], pos_j=self.pos[j], force=force,
                             delta=np.full(len(i), overlap))

    @staticmethod
    def _mi(b, L):
        b = np.array(b, float)
        b[..., :2] -= L * np.round(b[..., :2] / L)
        return b

    n_frames = 1

    def frame(self, k):
        return Frame(index=0, time=0.0, step=0, position=self.pos, velocity=self.vel, contacts=self.contacts,
                     wall_contacts={})


def test_affine_flow_has_non_affinity_factor_one():
    """Every particle moves with v_x = rate z: the tangential dashpots of the z-bonds carry the
    affine stress (the normal ones carry none: no bond is stretched). Measured / affine = 1 to the
    accuracy of the CG velocity between the layers (interpolated between cell centres; 1e-2)."""
    contact = material_from_dict({"particles": {"diameter": 0.002, "density": 2500.0, "packing_fraction": 0.6},
                                  "contact": {"normal": "hooke/stiffness", "tangential": "no_history",
                                              "rotation": False, "friction": 1e6, "kn": 2000.0, "kt": 571.4,
                                              "gamman": 5000.0, "gammat": 1000.0}}).contact
    law = PairLaw(contact)
    src = _AffineShear(law, contact)
    (b,) = run(src, [StressBudgetAnalysis(FieldsOptions(geometry="profile:z", width="1d"), law)])
    assert b.closure < 1e-13
    z = b.coords["z"]
    L = src.system.domain.length[2]
    interior = (z > 2.0 * 0.002) & (z < L - 2.0 * 0.002)  # a kernel width and a layer from the open faces
    assert interior.sum() >= 10
    assert np.abs(b.parts["dashpot_normal"][interior, 0, 2]).max() == 0.0
    assert np.abs(b.parts["affine_normal"][interior, 0, 2]).max() < 1e-12 * np.abs(b.total).max()
    measured, predicted = b.parts["dashpot_tangential"][interior, 0, 2], b.parts["affine_tangential"][interior, 0, 2]
    assert np.abs(predicted).min() > 0
    ratio = measured.sum() / predicted.sum()
    assert ratio == pytest.approx(1.0, abs=1e-2)


def test_dissipation_density_is_the_mean_flows_power_in_an_affine_flow():
    """The pairs' dissipation deposited as a density (W/m^3): in uniform shear every z-bond's
    tangential dashpot takes gamma_t (rate a)^2, so the density is gamma_t rate^2 a^2 / a^3 in the
    interior, which is also -sigma_xz rate of the dashpot stress (the power balance of an affine
    flow, exact); the normal dashpots take nothing; summed over the cells it is the summed power."""
    contact = material_from_dict({"particles": {"diameter": 0.002, "density": 2500.0, "packing_fraction": 0.6},
                                  "contact": {"normal": "hooke/stiffness", "tangential": "no_history",
                                              "rotation": False, "friction": 1e6, "kn": 2000.0, "kt": 571.4,
                                              "gamman": 5000.0, "gammat": 1000.0}}).contact
    law = PairLaw(contact)
    rate, d, overlap = 20.0, 0.002, 1e-6
    src = _AffineShear(law, contact, rate=rate)
    (b,) = run(src, [StressBudgetAnalysis(FieldsOptions(geometry="profile:z", width="1d"), law)])
    a = d - overlap
    m = 2500.0 * np.pi * d**3 / 6
    gt = law.coefficients(d / 2, m, d / 2, m, np.array([overlap]))[3][0]
    expected = gt * (rate * a) ** 2 / a**3
    z = b.coords["z"]
    L = src.system.domain.length[2]
    interior = (z > 2.0 * d) & (z < L - 2.0 * d)
    dis = b.dissipation["dissipation_tangential"]
    assert dis[interior] == pytest.approx(expected, rel=1e-2)
    assert -b.parts["dashpot_tangential"][interior, 0, 2] * rate == pytest.approx(dis[interior], rel=1e-2)
    assert np.abs(b.dissipation["dissipation_normal"]).max() < 1e-12 * expected
    cell = (z[1] - z[0]) * src.system.domain.length[0] * src.system.domain.length[1]
    # all but the kernel's tail beyond the box's open faces in z, which lies outside the grid
    assert np.nansum(dis) * cell == pytest.approx(b.powers["power_tangential_W"][0], rel=3e-3)
