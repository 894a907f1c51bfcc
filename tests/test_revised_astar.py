"""Revised A* = list Viterbi = brute force: costs and order, ties and +inf masks included."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gaitjax_verify as verify
from gaitjax import (SEGMENTS, InputError, NoPathError, exact_dp, path_cost_np, stage_row_minima,
                     to_kernel_layout)
from gaitjax._search.revised_astar import revised_astar, revised_astar_dense

DT = 1.0 / 30


def _int_costs(seed, s, m, p_inf, hi):
    """Integer triple costs in [0, hi) (small hi: many exact ties) with +inf masks."""
    rng = np.random.default_rng(seed)
    C = rng.integers(0, hi, size=(s, m, m, m)).astype(np.float64)
    C[rng.random(C.shape) < p_inf] = np.inf
    return C


def _as_list(res):
    return [(float(c), tuple(int(x) for x in p)) for c, p in zip(res.costs, res.paths)]


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 100_000), s=st.integers(1, 4), m=st.integers(1, 4),
       p_inf=st.sampled_from([0.0, 0.2, 0.5]), hi=st.sampled_from([1, 2, 3, 10]),
       k=st.integers(1, 30))
def test_n_best_equals_list_viterbi_and_brute_force(seed, s, m, p_inf, hi, k):
    C = _int_costs(seed, s, m, p_inf, hi)
    brute = verify.brute_force(C)
    if not brute:
        with pytest.raises(NoPathError):
            revised_astar_dense(C, n=k)
        return
    got = _as_list(revised_astar_dense(C, n=k))
    assert got == brute[:k]                 # costs and order, ties by lexicographic path
    assert got == verify.k_best(C, k)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 100_000), s=st.integers(1, 4), m=st.integers(1, 4),
       p_inf=st.sampled_from([0.0, 0.3]), hi=st.sampled_from([2, 5, 10]), delta=st.integers(0, 6))
def test_delta_returns_every_path_within_delta(seed, s, m, p_inf, hi, delta):
    C = _int_costs(seed, s, m, p_inf, hi)
    brute = verify.brute_force(C)
    if not brute:
        return
    want = [x for x in brute if x[0] <= brute[0][0] + delta]
    assert _as_list(revised_astar_dense(C, delta=delta)) == want
    # n and delta together: the best n of those within delta
    assert _as_list(revised_astar_dense(C, n=3, delta=delta)) == want[:3]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 5), m=st.integers(1, 4), ties=st.booleans(),
       k=st.integers(1, 12))
def test_candidate_form_equals_dense_form_and_verify(seed, n, m, ties, k):
    """Real triple costs from postures: the same paths as the dense form and list Viterbi."""
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(14, 3)) * 0.3 + 0.05 * rng.normal(size=(n, m, 14, 3))
    if ties and m > 1:
        pos[:, -1] = pos[:, 0]            # duplicated candidates: exactly tied paths
    mask = rng.random((n, m)) > 0.2
    mask[:, 0] = True
    pos[~mask] = 0.0
    allowed = (rng.random((n - 1, m, m)) > 0.3) & mask[:-1, :, None] & mask[1:, None, :]
    allowed[:, 0, 0] = True
    unary = np.where(mask, rng.integers(0, 3, (n, m)) * 0.5, 0.0)
    pair = np.where(allowed, 0.0, np.inf)
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    ref = verify.k_best(C, k)
    # rowmin[i, a, b] = min_c f_i + P_{i+1} + u_{i+2}, in numpy (stage_row_minima would
    # recompile for every hypothesis shape; it is used on the walker below)
    f = np.stack([verify.numpy_triple_costs(pos[i], pos[i + 1], pos[i + 2], SEGMENTS, DT)
                  for i in range(n - 2)])
    rowmin = (f + pair[1:, None, :, :] + unary[2:, None, None, :]).min(axis=3)
    res = revised_astar(pos, pair, unary, DT, rowmin, n=k, slack=1e-9)
    chain = revised_astar(pos, pair, unary, DT, rowmin, n=k, slack=1e-9, heuristic="chain")
    np.testing.assert_allclose(chain.costs, res.costs, rtol=1e-9, atol=1e-9)   # the pipeline's heuristic
    assert len(res) == len(ref)
    np.testing.assert_allclose(res.costs, [c for c, _ in ref], rtol=1e-9, atol=1e-9)
    assert np.all(np.diff(res.costs) >= 0)
    for cost, path in zip(res.costs, res.paths):
        assert path_cost_np(pos, path, DT, unary) == pytest.approx(cost, rel=1e-9, abs=1e-9)
    dense = revised_astar_dense(C, n=k)
    np.testing.assert_allclose(dense.costs, res.costs, rtol=1e-9, atol=1e-9)
    if not ties:   # without duplicated candidates no two paths tie: same paths, same order
        assert [tuple(p) for p in res.paths] == [p for _, p in ref]


def test_n1_is_the_optimum_and_more_paths_expand_more():
    C = _int_costs(3, 5, 5, 0.2, 50)
    one = revised_astar_dense(C, n=1)
    assert _as_list(one) == [verify.dp_optimum(C)]
    many = revised_astar_dense(C, n=20)
    assert many.nodes_expanded > one.nodes_expanded
    assert many.distinct_nodes <= many.nodes_expanded <= many.nodes_generated


@pytest.mark.parametrize("kw, msg", [
    (dict(n=0), "n"), (dict(n=2.5), "n"), (dict(n=True), "n"), (dict(delta=-1.0), "delta"),
    (dict(delta=float("nan")), "delta"), (dict(delta="x"), "delta"), (dict(), "n"),
])
def test_bad_limits(kw, msg):
    with pytest.raises(InputError, match=msg):
        revised_astar_dense(np.zeros((1, 2, 2, 2)), **kw)


def test_bad_dense_costs():
    with pytest.raises(InputError, match="non-negative"):
        revised_astar_dense(-np.ones((1, 2, 2, 2)), n=1)
    with pytest.raises(InputError, match="shape"):
        revised_astar_dense(np.zeros((1, 2, 3, 2)), n=1)
    with pytest.raises(NoPathError):
        revised_astar_dense(np.full((2, 2, 2, 2), np.inf), n=1)


@pytest.fixture(scope="module")
def walker9():
    from gaitjax import Observations, Settings, interpret, synthetic_walk

    seq = synthetic_walk("front", frames=9)
    interp = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head,
                       Settings(solver="dp"), truth=seq.joints3d)
    return interp


def test_walker_path1_is_exact_dp_optimum(walker9):
    c = walker9.candidates
    ab = np.asarray(to_kernel_layout(c.positions))
    rowmin = stage_row_minima(ab, walker9.pair, c.unary, walker9.dt)
    res = revised_astar(c.positions, walker9.pair, c.unary, walker9.dt, rowmin, n=8, slack=1e-9)
    dp_cost, _ = exact_dp(ab, walker9.pair, c.unary, walker9.dt)
    assert len(res) == 8 and np.all(np.diff(res.costs) >= 0)
    assert res.costs[0] == pytest.approx(walker9.exact[0], rel=1e-9)
    assert res.costs[0] == pytest.approx(dp_cost, rel=1e-9)
    assert len({tuple(p) for p in res.paths}) == 8
    for cost, path in zip(res.costs, res.paths):
        assert path_cost_np(c.positions, path, walker9.dt, c.unary) == pytest.approx(cost, rel=1e-9)
