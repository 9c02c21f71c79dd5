"""The analysis pass: one loop over the frames of a run, each frame read once and handed to every analysis.

Modelled on MDAnalysis' ``AnalysisBase``: an :class:`Analysis` writes ``prepare`` (once, with the
run's static particle data), ``single_frame`` (once per selected frame) and ``conclude`` (once,
returning its result); :func:`run` owns frame selection, the loop and the progress bar. Several
analyses share one pass, each over its own frames (the union is read once, in order), and share
the per-frame work they have in common — the flowing particles, the split of the contacts into
flowing pairs and boundary contacts — through :class:`FrameData`, computed at most once per frame.

A frame source is anything with ``system`` (:class:`System`), ``n_frames`` and ``frame(k)``
returning a :class:`Frame` (SI units, particle rows in the order of ``system.ids``). The run store
and a LIGGGHTS dump pair provide one (``dem_cases.frame_sources``); this package reads no file.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Iterable, Protocol, Sequence

import numpy as np
from tqdm import tqdm

from coarse.contacts import SplitContacts, merge_boundary, split_contacts
from coarse.errors import CoarseInputError
from coarse.fields import BoundaryContacts, Particles
from coarse.grid import Domain


@dataclass(frozen=True)
class System:
    """What does not change between frames (SI): particle ids, types, radii (m), masses (kg), the
    domain, the frozen boundary (base) particle types, gravity (m/s², None: unknown) and the period
    of a periodic driving (s, None: none); ``has_contacts``: whether the frames carry contacts."""

    ids: np.ndarray
    types: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    domain: Domain
    boundary_types: tuple = ()
    gravity: np.ndarray | None = None
    period_s: float | None = None
    has_contacts: bool = False

    @cached_property
    def is_boundary(self) -> np.ndarray:
        return np.isin(self.types, self.boundary_types)

    @cached_property
    def flowing(self) -> np.ndarray:
        return ~self.is_boundary

    @cached_property
    def diameter(self) -> float:
        """Median diameter of the flowing particles (m): the unit of widths given in diameters."""
        return float(2 * np.median(self.radius[self.flowing]))

    def with_boundary_types(self, types: Sequence[int], key: str = "boundary types") -> "System":
        """The same system with other boundary types; each must have a particle (``key``: the
        name the user gave them, for the message)."""
        types = tuple(int(t) for t in types)
        present = set(np.unique(self.types).tolist())
        for t in types:
            if t not in present:
                raise CoarseInputError(f"{key}: type {t} has no particle; types present: "
                                       f"{', '.join(map(str, sorted(present)))}")
        if np.isin(self.types, types).all():
            raise CoarseInputError(f"{key} = {','.join(map(str, types))}: every particle is a boundary particle; "
                                   "nothing flows")
        return replace(self, boundary_types=types)


@dataclass(frozen=True)
class Frame:
    """One frame (SI): positions (N,3) m and velocities (N,3) m/s in the rows of ``System.ids``,
    angular velocities (N,3) rad/s or None, particle contacts and mesh-wall contacts (dicts of
    per-contact arrays: ``id_i``, ``id_j``, ``pos_i``, ``pos_j``, ``force`` N on i, ``delta`` m, ...;
    walls: ``pos``, ``contact_point``, ``force``; empty dicts when there are none)."""

    index: int
    time: float
    step: int
    position: np.ndarray
    velocity: np.ndarray
    contacts: dict
    wall_contacts: dict
    omega: np.ndarray | None = None


class FrameSource(Protocol):
    system: System

    @property
    def n_frames(self) -> int: ...

    def frame(self, k: int) -> Frame: ...


class FrameData:
    """A frame and what several analyses derive from it, each computed at most once."""

    def __init__(self, system: System, frame: Frame):
        self.system = system
        self.frame = frame

    @cached_property
    def particles(self) -> Particles:
        """The flowing particles (boundary particles are left out of ρ and j)."""
        s, f = self.system, self.frame
        return Particles(f.position[s.flowing], f.velocity[s.flowing], s.mass[s.flowing], s.radius[s.flowing])

    @property
    def has_contacts(self) -> bool:
        return bool(self.frame.contacts) and len(self.frame.contacts.get("id_i", [])) > 0

    @cached_property
    def delta(self) -> np.ndarray:
        """Overlaps (m) of the particle contacts; zeros when the input has none and no base needs them."""
        c = self.frame.contacts
        if c.get("delta") is not None:
            return c["delta"]
        if self.system.is_boundary.any():
            raise CoarseInputError("contact columns: base contacts need the 'delta' keyword for their contact points")
        return np.zeros(len(c["id_i"]))

    @cached_property
    def split(self) -> SplitContacts | None:
        """Particle contacts split into flowing pairs and boundary (base) contacts; None without contacts."""
        if not self.has_contacts:
            return None
        s, c = self.system, self.frame.contacts
        return split_contacts(s.domain, s.ids, s.radius, s.is_boundary, c["id_i"], c["id_j"], c["pos_i"], c["pos_j"],
                              c["force"], self.delta)

    @cached_property
    def boundary(self) -> BoundaryContacts | None:
        """Base-particle and mesh-wall contacts together (None when there are neither)."""
        boundary = self.split.boundary if self.split is not None else None
        w = self.frame.wall_contacts
        if w and len(w.get("force", [])):
            boundary = merge_boundary(boundary, BoundaryContacts(w["pos"], w["contact_point"], w["force"]))
        return boundary


class Results(dict):
    """Named results with attribute access (``results.profile`` is ``results["profile"]``), as
    MDAnalysis' ``Results``: what a pass of named analyses returns (:func:`run_named`)."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"no result {name!r}; results: {', '.join(self) or 'none'}") from None


class Analysis:
    """Base of an analysis of the pass. Subclasses set ``frames`` (which frames they want: None for
    every frame, a slice or indices) and write :meth:`prepare`, :meth:`single_frame`, :meth:`conclude`.

    The results convention: :meth:`conclude` returns the analysis' result, and the pass also keeps
    it on the analysis as ``results`` (None before the pass has run)."""

    frames: slice | Sequence[int] | None = None
    results = None

    def prepare(self, system: System, frames: list[int]) -> None:
        """Once, before the loop, with the frame indices this analysis will get."""

    def single_frame(self, data: FrameData) -> None:
        raise NotImplementedError

    def conclude(self):
        """Once, after the loop; returns the analysis' result."""
        raise NotImplementedError


class FunctionAnalysis(Analysis):
    """An analysis made from a function of one frame (as MDAnalysis' ``AnalysisFromFunction``):
    ``function(data: FrameData)`` is called on each selected frame, and the result is the list of
    its returns in frame order, or ``reduce`` of that list when given (e.g. ``numpy.stack``)."""

    def __init__(self, function, frames: slice | Sequence[int] | None = None, reduce=None):
        self.function, self.frames, self.reduce = function, frames, reduce

    def prepare(self, system: System, frames: list[int]) -> None:
        self.values = []

    def single_frame(self, data: FrameData) -> None:
        self.values.append(self.function(data))

    def conclude(self):
        return self.reduce(self.values) if self.reduce is not None else self.values


def frame_indices(selection: slice | Sequence[int] | int | None, n_frames: int) -> list[int]:
    """Frame indices of a selection (negative indices count from the end); an error if it is empty or out of range."""
    if n_frames < 1:
        raise CoarseInputError("frames: the input has no frame")
    if selection is None:
        return list(range(n_frames))
    if isinstance(selection, slice):
        if selection.step == 0:
            raise CoarseInputError("frames: a slice step of 0 selects nothing; use A:B or A:B:S with S != 0")
        idx = list(range(n_frames))[selection]
    else:
        idx = []
        for k in np.atleast_1d(selection).tolist():
            if not isinstance(k, int) or not -n_frames <= k < n_frames:
                raise CoarseInputError(f"frames: frame {k!r} out of range; the input has {n_frames} frames")
            idx.append(k % n_frames)
    if not idx:
        raise CoarseInputError(f"frames: {selection!r} selects no frame out of {n_frames}")
    return idx


def run(source: FrameSource, analyses: Iterable[Analysis], progress: bool = False) -> list:
    """One pass over ``source``: every frame any analysis wants is read once and handed, in frame
    order, to each analysis that wants it. Returns the analyses' results, in their order.

    ``progress``: a bar over the frames on stderr when it is a terminal (on a file a bar's redraws
    are noise).
    """
    analyses = list(analyses)
    system = source.system
    wanted = [frame_indices(a.frames, source.n_frames) for a in analyses]
    for a, idx in zip(analyses, wanted):
        a.prepare(system, idx)
    sets = [set(idx) for idx in wanted]
    union = sorted(set().union(*sets)) if sets else []
    bar = tqdm(union, unit="frame", desc="coarse-graining", file=sys.stderr, leave=False,
               disable=not (progress and sys.stderr.isatty()))
    for k in bar:
        data = FrameData(system, source.frame(k))
        for a, s in zip(analyses, sets):
            if k in s:
                a.single_frame(data)
    for a in analyses:
        a.results = a.conclude()
    return [a.results for a in analyses]


def run_named(source: FrameSource, analyses: dict[str, Analysis], progress: bool = False) -> Results:
    """:func:`run` over named analyses; their results under the same names."""
    return Results(zip(analyses, run(source, analyses.values(), progress)))
