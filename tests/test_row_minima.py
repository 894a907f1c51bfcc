"""The A* heuristic's row minima by branch and bound: equal to the enumeration and to verify's
dense tensor; and the A* built on them finds the exact optimum."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_bounded_dp import _tree_instance

import gaitjax_verify as verify
from gaitjax import (
    SEGMENTS, Observations, RefineSettings, Settings, astar, bounded_row_minima, exact_dp, interpret,
    path_cost_np, stage_row_minima, synthetic_walk, to_kernel_layout, triple_costs,
)
from gaitjax._search.costs import TripleRows, reachable_counts

DT = 1.0 / 30


def _live(pair):
    """[N-2, M, M]: both candidates of the stage's node are within their frame's count (the
    entries ``bounded_row_minima`` computes; it leaves the rest +inf)."""
    counts = reachable_counts(pair)
    live = np.arange(pair.shape[1])
    return (live[None, :, None] < counts[:-2, None, None]) & (live[None, None, :] < counts[1:-1, None, None])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.sampled_from([3, 5]), m=st.sampled_from([1, 5, 12]),
       p_forbid=st.sampled_from([0.0, 0.5]), block=st.sampled_from([1, 4, 8]))
def test_bounded_row_minima_equal_the_enumeration_and_verify(seed, n, m, p_forbid, block):
    """Every allowed node's minimum equals ``min_c C[i, a, b, c]`` of verify's dense tensor (less
    the start's unary terms), and the whole array equals ``stage_row_minima``; M = 5 and 12 are
    not multiples of every block, so the padding is exercised."""
    pos, mask, allowed, unary, pair = _tree_instance(seed, n, m, p_forbid)
    ab = np.asarray(to_kernel_layout(pos), np.float64)
    got, fraction = bounded_row_minima(ab, pair, unary, DT, block=block)
    ref = stage_row_minima(ab, pair, unary, DT)
    assert got.shape == ref.shape == (n - 2, m, m)
    live = _live(pair)
    np.testing.assert_array_equal(np.isfinite(got[live]), np.isfinite(ref[live]))
    fin = live & np.isfinite(ref)
    np.testing.assert_allclose(got[fin], ref[fin], rtol=1e-10, atol=1e-9)
    assert np.all(np.isinf(got[~live]))
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    want = C.min(axis=3)
    want[0] -= unary[0][:, None] + unary[1][None, :]
    node = allowed[: n - 2] & np.isfinite(want)        # stage i's node (a, b) exists and has a c
    np.testing.assert_allclose(got[node], want[node], rtol=1e-10, atol=1e-9)
    assert 0.0 < fraction <= 1.0 + 1e-12


def test_bounded_row_minima_prune_the_walker_and_give_the_astar_optimum():
    """Real candidate sets (front view, 1 px): the minima of the enumeration while evaluating
    under half of the rows, and the A* on them returns the DP's optimum."""
    seq = synthetic_walk(frames=8, view="front", noise_px=1.0, seed=2)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    interp = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp", refine=RefineSettings(enabled=False)))
    c = interp.candidates
    ab = np.asarray(to_kernel_layout(c.positions), np.float64)
    got, fraction = bounded_row_minima(ab, interp.pair, c.unary, interp.dt)
    ref = stage_row_minima(ab, interp.pair, c.unary, interp.dt)
    live = _live(interp.pair)
    fin = live & np.isfinite(ref)
    np.testing.assert_array_equal(np.isfinite(got[live]), fin[live])
    np.testing.assert_allclose(got[fin], ref[fin], rtol=1e-10)
    assert fraction < 0.5
    cost, path = exact_dp(ab, interp.pair, c.unary, interp.dt)
    res = astar(c.positions, interp.pair, c.unary, interp.dt, got)
    assert res.cost == pytest.approx(cost, rel=1e-10)
    assert path_cost_np(c.positions, res.path, interp.dt, c.unary, interp.pair) == pytest.approx(cost, rel=1e-10)


@pytest.mark.parametrize("seed", [0, 1])
def test_triple_rows_are_the_kernels_rows(seed):
    """``TripleRows(i, a, b)`` (the A*'s float64 rows) equals the JAX kernel's ``F[a, b, :]``."""
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(4, 7, 14, 3))
    rows = TripleRows(pos, DT)
    ab = to_kernel_layout(pos)
    for i in range(2):
        F = np.asarray(triple_costs(ab[i], ab[i + 1], ab[i + 2], DT))
        for a, b in ((0, 0), (3, 6), (6, 2)):
            np.testing.assert_allclose(rows(i, a, b), F[a, b], rtol=1e-12)


@pytest.mark.parametrize("budget", [0, 3000, None])
def test_triple_rows_kept_halves_give_the_same_rows(budget):
    """The rows from the kept ``Q(i, b)`` and the parent's ``Q(i - 1, a)[b]`` equal the kernel's
    in any order of requests, whatever memory they may keep (none, a few entries, all); the
    memory kept stays within the budget."""
    rng = np.random.default_rng(5)
    pos = rng.normal(size=(5, 6, 14, 3))
    counts = np.array([6, 5, 6, 4, 6])
    rows = TripleRows(pos, DT, counts, cache_bytes=budget)
    ab = to_kernel_layout(pos)
    F = [np.asarray(triple_costs(ab[i], ab[i + 1], ab[i + 2], DT)) for i in range(3)]
    keys = [(i, a, b) for i in range(3) for a in range(6) for b in range(6)]
    for t in rng.permutation(len(keys)):
        i, a, b = keys[t]
        got = rows.head(i, a, b)
        assert got.shape == (counts[i + 2],)
        np.testing.assert_allclose(got, F[i][a, b, :counts[i + 2]], rtol=1e-12)
    kept = sum(q.nbytes for q in rows._kept.values())
    assert kept <= (TripleRows.CACHE_BYTES if budget is None else budget)
    assert (kept > 0) == (budget != 0)


def test_stages_grouped_by_their_own_counts_give_the_same_minima(monkeypatch):
    """A long sequence whose frames keep 5 candidates except one that keeps 130: the stages run
    in groups padded to their own counts (more than one shape), with the enumeration's minima."""
    import gaitjax._search.row_minima as rm

    n, m = 40, 130
    pos, mask, allowed, unary, _ = _tree_instance(5, n, m, 0.0)
    few = np.ones(n, bool)
    few[20] = False
    mask[few, 5:] = False
    pos[~mask] = 0.0
    allowed &= mask[:-1, :, None] & mask[1:, None, :]
    pair = np.where(allowed, 0.0, np.inf)
    ab = np.asarray(to_kernel_layout(pos), np.float64)
    shapes = []
    real = rm._stages

    def spy(*args, **kw):
        shapes.append(args[0].shape[-1])
        return real(*args, **kw)

    monkeypatch.setattr(rm, "_stages", spy)
    got, _ = rm.bounded_row_minima(ab, pair, unary, DT)
    assert len(set(shapes)) > 1 and min(shapes) < m
    ref = stage_row_minima(ab, pair, unary, DT)
    live = _live(pair)
    fin = live & np.isfinite(ref)
    np.testing.assert_array_equal(np.isfinite(got[live]), fin[live])
    np.testing.assert_allclose(got[fin], ref[fin], rtol=1e-10, atol=1e-9)
    assert np.all(np.isinf(got[~live]))
