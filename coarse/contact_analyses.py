"""Analyses of the pass over contacts and particle pairs: the contact table, the wall force, g(s)."""
from __future__ import annotations

import warnings

import numpy as np

from coarse.analysis import Analysis, FrameData, System
from coarse.contacts import ContactTable, contact_table, pool_tables
from coarse.errors import CoarseInputError
from coarse.grid import Domain


class ContactTableAnalysis(Analysis):
    """The per-contact table of flowing particle pairs (:class:`coarse.contacts.ContactTable`),
    pooled over the selected frames that have contacts; None when none has."""

    def __init__(self, frames=None):
        self.frames = frames

    def prepare(self, system: System, frames: list[int]) -> None:
        self.system, self.parts = system, []

    def single_frame(self, data: FrameData) -> None:
        if data.has_contacts:
            s, c = self.system, data.frame.contacts
            self.parts.append(contact_table(s.domain, s.ids, s.radius, s.mass, s.is_boundary, c["id_i"], c["id_j"],
                                            data.delta))

    def conclude(self) -> ContactTable | None:
        return pool_tables(self.parts) if self.parts else None


class WallForceAnalysis(Analysis):
    """The total force (N, (3,)) the mesh walls exert on the grains, per selected frame that has
    wall contacts: ``conclude`` gives an (F, 3) array (F may be 0)."""

    def __init__(self, frames=None):
        self.frames = frames

    def prepare(self, system: System, frames: list[int]) -> None:
        self.totals = []

    def single_frame(self, data: FrameData) -> None:
        w = data.frame.wall_contacts
        if w and "force" in w and len(w["force"]):
            f = np.asarray(w["force"], dtype=float)
            # per column, not f.sum(axis=0): a 1-D sum is pairwise (the rounding the stored references
            # hold), an axis-0 sum of a row-major array adds row by row and rounds differently
            self.totals.append([float(np.sum(f[:, k])) for k in range(3)])

    def conclude(self) -> np.ndarray:
        return np.asarray(self.totals, dtype=float).reshape(-1, 3)


class RadialDistributionAnalysis(Analysis):
    """g(s) of the flowing particle centres up to ``r_max_d`` diameters in ``n_bins`` bins, by
    MDAnalysis' InterRDF (for the report only: see :func:`radial_distribution`)."""

    #: float64 arrays of n_bins that InterRDF and g(s) hold at once (counts, edges, centres, g, shell volumes)
    ARRAYS_PER_BIN = 5

    def __init__(self, n_bins: int, r_max_d: float = 3.0, frames=None, max_memory_gb: float = 4.0):
        if int(n_bins) < 2:
            raise CoarseInputError(f"rdf bins = {n_bins}: need at least 2 bins")
        self.n_bins, self.r_max_d, self.frames = int(n_bins), float(r_max_d), frames
        self.max_memory_gb = float(max_memory_gb)

    def prepare(self, system: System, frames: list[int]) -> None:
        # the frames' positions are kept (float64, and a float32 copy for MDAnalysis) and the bins allocated
        # at the end: bound both before the pass starts
        positions_b = len(frames) * len(system.ids) * 3 * (8 + 4)
        gb = (positions_b + self.n_bins * self.ARRAYS_PER_BIN * 8) / 1e9
        if gb > self.max_memory_gb:
            raise CoarseInputError(f"--rdf {self.n_bins}: g(s) over {len(frames)} frames would need about {gb:.3g} GB, "
                                   f"more than the limit {self.max_memory_gb:g} GB; use fewer bins or frames, or "
                                   f"raise --max-memory-gb")
        self.system, self.positions, self.overlaps = system, [], []

    def single_frame(self, data: FrameData) -> None:
        if data.split is not None:
            self.overlaps.append(np.asarray(data.delta)[data.split.pair_mask])
        self.positions.append(data.particles.position)

    def conclude(self):
        """(bin centres m, g, info dict)."""
        return radial_distribution(np.stack(self.positions), self.system.domain, self.r_max_d * self.system.diameter,
                                   self.n_bins, np.concatenate(self.overlaps) if self.overlaps else np.zeros(0))


def radial_distribution(positions, domain: Domain, r_max: float, n_bins: int, overlaps=np.zeros(0)):
    """g(s) of particle centres (F,N,3 m) by MDAnalysis' InterRDF, for the report only.

    Walled axes are padded by r_max so that InterRDF's minimum image does not wrap them, and g
    is rescaled from the padded to the true box volume. MDAnalysis keeps float32 positions and
    the bins are r_max/n_bins wide, far wider than the overlaps (stated next to it): g(s) cannot
    resolve the overlap shell; the contact table (float64 overlaps from the contact dump) can.
    """
    # Imported here on purpose: MDAnalysis takes seconds to import and only g(s) needs it.
    import MDAnalysis as mda
    from MDAnalysis.analysis.rdf import InterRDF
    from MDAnalysis.coordinates.memory import MemoryReader

    if n_bins < 2:
        raise CoarseInputError(f"rdf bins = {n_bins}: need at least 2 bins")
    L = domain.length.copy()
    padded = np.where(domain.periodic, L, L + 2 * r_max)
    shifted = (positions - np.asarray(domain.lo)) + np.where(domain.periodic, 0.0, r_max)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = mda.Universe.empty(positions.shape[1], trajectory=True)
        u.load_new(shifted.astype(np.float32), format=MemoryReader, dimensions=[*padded, 90.0, 90.0, 90.0])
        res = InterRDF(u.atoms, u.atoms, nbins=n_bins, range=(0.0, r_max), exclusion_block=(1, 1)).run().results
    g = res.rdf * np.prod(L) / np.prod(padded)
    k = int(np.argmax(g))
    info = dict(r_max_m=r_max, n_bins=n_bins, bin_width_m=r_max / n_bins, peak_s_m=float(res.bins[k]),
                peak_g=float(g[k]), mean_overlap_m=float(overlaps.mean()) if overlaps.size else None,
                note="MDAnalysis InterRDF (float32 positions, minimum image), normalised by the whole box volume "
                     "(empty space included); bins wider than the overlaps: "
                     "the overlap shell is not resolved")
    return res.bins, g, info
