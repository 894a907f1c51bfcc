"""Progress of the long stages (``_progress``): every stage reports all its units, as it runs,
and listening changes no result."""

import numpy as np
import pytest

from gaitjax._continuous.refine import refine
from gaitjax._data.walker import synthetic_walk
from gaitjax._pipeline import Observations, interpret
from gaitjax._search.bounded_dp import bounded_dp
from gaitjax._search.dp import exact_dp
from gaitjax._search.windowed import spans
from gaitjax._settings import Settings


class Record:
    """A ``stage(name, total)`` listener that keeps every increment."""

    def __init__(self):
        self.stages = []

    def stage(self, name, total):
        self.stages.append((name, total, []))
        return self

    def __call__(self, n):
        self.stages[-1][2].append(n)


def _instance(n=14, m=12, seed=0):
    rng = np.random.default_rng(seed)
    ab = rng.normal(size=(n, 17, 3, m))
    pair = np.where(rng.random((n - 1, m, m)) < 0.3, np.inf, 0.0)
    pair[:, :, 0] = 0.0                                   # every candidate has a way on
    return ab, pair, rng.random((n, m))


@pytest.mark.parametrize("search", [exact_dp, bounded_dp])
def test_the_dp_reports_every_stage_as_it_runs_and_finds_the_same_optimum(search):
    ab, pair, unary = _instance()
    got = []
    with_bar = search(ab, pair, unary, 1 / 30, progress=got.append)
    without = search(ab, pair, unary, 1 / 30)
    assert sum(got) == ab.shape[0] - 2 and len(got) > 1 and all(k > 0 for k in got)
    assert with_bar[0] == without[0]
    np.testing.assert_array_equal(with_bar[1], without[1])


def test_the_refinement_reports_rounds_times_frames_window_by_window():
    seq = synthetic_walk("front-right", frames=50)
    got = []
    # 300 steps a round: in float64 (these tests) a window of the synthetic walker took 100-200
    # since the upper arms' prior widened to 6 degrees; this test is about the reports
    kw = dict(window=24, overlap=6, rounds=2, max_steps=300)
    a = refine(seq.joints3d, seq.joints2d, seq.body, seq.camera, seq.fps, progress=got.append, **kw)
    b = refine(seq.joints3d, seq.joints2d, seq.body, seq.camera, seq.fps, **kw)
    assert sum(got) == 2 * 50 and len(got) == 2 * 3           # three windows a round
    np.testing.assert_array_equal(a.joints3d, b.joints3d)


@pytest.mark.parametrize("window", [8, 32])
def test_interpret_opens_one_stage_each_and_a_bare_callable_hears_the_candidates(window):
    seq = synthetic_walk("front-right", frames=20)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    rec = Record()
    settings = Settings(window=window)
    a = interpret(obs, seq.body, seq.camera, seq.head, settings, progress=rec)
    # without a persistent compilation cache (pytest) the refinement is compiled first, unless
    # an earlier test of this process compiled its one program already
    compiled = [s for s in rec.stages if s[0] == "refinement's compilation"]
    assert [(s[1], sum(s[2])) for s in compiled] in ([], [(1, 1)]) and rec.stages[:len(compiled)] == compiled
    rec.stages = rec.stages[len(compiled):]
    names = [s[0] for s in rec.stages]
    assert names == ["candidates", "exact DP", "refinement"]
    for name, total, steps in rec.stages:
        assert sum(steps) == total, name
    assert [s[1] for s in rec.stages] == [20, 20, Settings().refine.rounds * 20]
    assert len(rec.stages[1][2]) == len(spans(20, window))           # the DP: once a window
    bare = []
    b = interpret(obs, seq.body, seq.camera, seq.head, settings, progress=bare.append)
    assert sum(bare) == 20
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(a.best, b.best)
    # the graph built a window at a time: one stage for both, the same answer
    rec = Record()
    c = interpret(obs, seq.body, seq.camera, seq.head, settings, progress=rec, keep_graph=False)
    assert [(s[0], s[1], sum(s[2])) for s in rec.stages] == [
        ("candidates and exact DP", 20, 20), ("refinement", Settings().refine.rounds * 20, Settings().refine.rounds * 20)]
    assert len(rec.stages[0][2]) == len(spans(20, window))
    np.testing.assert_array_equal(a.path, c.path)
    np.testing.assert_array_equal(a.best, c.best)
