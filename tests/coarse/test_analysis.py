"""The analysis pass itself (coarse.analysis.run), as MDAnalysis' test_base.py tests AnalysisBase:
which frames each analysis gets, that every wanted frame is read once and in order, the results
convention, named passes, and an analysis made from a function.

The frame source here is a counting one over synthetic frames (no file): the pass is the unit
under test, not a reader.
"""
from __future__ import annotations

import numpy as np
import pytest

from coarse.analysis import (Analysis, Frame, FunctionAnalysis, Results, System, frame_indices, run, run_named)
from coarse.errors import CoarseInputError
from coarse.grid import Domain

N_FRAMES = 7


class CountingSource:
    """N_FRAMES frames of 3 particles; frame k has every position equal to k (m). Counts reads."""

    def __init__(self, n_frames: int = N_FRAMES):
        self._n = n_frames
        self.reads: list[int] = []
        self.system = System(ids=np.arange(1, 4), types=np.ones(3, int), radius=np.full(3, 0.5e-3),
                             mass=np.full(3, 1e-6), domain=Domain(np.zeros(3), np.ones(3), (True, True, True)))

    @property
    def n_frames(self) -> int:
        return self._n

    def frame(self, k: int) -> Frame:
        self.reads.append(k)
        pos = np.full((3, 3), float(k))
        return Frame(index=k, time=0.1 * k, step=100 * k, position=pos, velocity=np.zeros((3, 3)), contacts={},
                     wall_contacts={})


class Recorder(Analysis):
    """Records what the pass hands it: the prepared frame list and the frames it got."""

    def __init__(self, frames=None):
        self.frames = frames

    def prepare(self, system, frames):
        self.prepared = list(frames)
        self.seen = []

    def single_frame(self, data):
        self.seen.append(data.frame.index)

    def conclude(self):
        return list(self.seen)


@pytest.mark.parametrize("selection, expected", [
    (None, list(range(N_FRAMES))), (slice(2, None), [2, 3, 4, 5, 6]), (slice(None, None, 3), [0, 3, 6]),
    ([0, -1], [0, 6]), ([5, 1], [5, 1]), (slice(-2, None), [5, 6])])
def test_frame_selection(selection, expected):
    assert frame_indices(selection, N_FRAMES) == expected


@pytest.mark.parametrize("selection, words", [
    (slice(0, 0), "selects no frame"), ([7], "out of range"), ([-8], "out of range"), (slice(None, None, 0), "step of 0"),
    ([1.5], "out of range")])
def test_bad_selections_are_refused_in_words(selection, words):
    with pytest.raises(CoarseInputError, match=words):
        frame_indices(selection, N_FRAMES)


def test_a_source_without_frames_is_refused():
    with pytest.raises(CoarseInputError, match="no frame"):
        run(CountingSource(0), [Recorder()])


def test_every_wanted_frame_is_read_once_in_order_and_each_analysis_gets_its_own():
    src = CountingSource()
    a, b, c = Recorder(slice(0, 3)), Recorder([5, 1]), Recorder(slice(4, None, 2))
    results = run(src, [a, b, c])
    assert src.reads == [0, 1, 2, 4, 5, 6]  # the union, once each, ascending
    assert a.prepared == [0, 1, 2] and b.prepared == [5, 1] and c.prepared == [4, 6]
    # each analysis sees its frames in the pass's (ascending) order
    assert results == [[0, 1, 2], [1, 5], [4, 6]]
    # the results convention: conclude's return, kept on the analysis too
    assert [x.results for x in (a, b, c)] == results


def test_unread_frames_are_not_read():
    src = CountingSource()
    run(src, [Recorder([3])])
    assert src.reads == [3]


def test_named_pass_returns_results_by_name_with_attribute_access():
    src = CountingSource()
    res = run_named(src, {"early": Recorder(slice(0, 2)), "late": Recorder([-1])})
    assert isinstance(res, Results) and list(res) == ["early", "late"]
    assert res.early == [0, 1] and res["late"] == [6]
    with pytest.raises(AttributeError, match="no result 'middle'; results: early, late"):
        res.middle


def test_an_analysis_from_a_function_of_one_frame():
    src = CountingSource()
    mean_x = FunctionAnalysis(lambda data: float(data.frame.position[:, 0].mean()), frames=slice(1, 4))
    stacked = FunctionAnalysis(lambda data: data.frame.position[0], frames=[0, 6], reduce=np.stack)
    first, second = run(src, [mean_x, stacked])
    assert first == [1.0, 2.0, 3.0]
    np.testing.assert_array_equal(second, [[0.0, 0.0, 0.0], [6.0, 6.0, 6.0]])
    assert src.reads == [0, 1, 2, 3, 6]


def test_flowing_particles_are_derived_once_per_frame_and_shared():
    """Two analyses asking for the flowing particles of one frame get the same object (FrameData
    computes it at most once)."""
    got = []
    src = CountingSource()
    run(src, [FunctionAnalysis(lambda d: got.append(d.particles), frames=[2]),
              FunctionAnalysis(lambda d: got.append(d.particles), frames=[2])])
    assert len(got) == 2 and got[0] is got[1]
    np.testing.assert_array_equal(got[0].position, np.full((3, 3), 2.0))
