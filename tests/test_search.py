"""Exact search oracles: gaitjax DP = A* = verify's numpy DP = brute force, with ties and masks."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gaitjax_verify as verify
from gaitjax import SEGMENTS, NoPathError, Result, astar, exact_dp, path_cost_np, stage_row_minima, to_kernel_layout

DT = 1.0 / 30


def _instance(seed, n, m, p_mask, p_forbid, ties):
    """Random candidate postures with masks, forbidden transitions, unary penalties and
    (optionally) exact duplicates, which make exactly tied paths."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(14, 3)) * 0.3
    pos = base + 0.05 * rng.normal(size=(n, m, 14, 3)) + np.arange(n)[:, None, None, None] * 0.01
    if ties and m > 1:
        pos[:, -1] = pos[:, 0]
    mask = rng.random((n, m)) > p_mask
    mask[:, 0] = True
    pos[~mask] = 0.0
    allowed = (rng.random((n - 1, m, m)) > p_forbid) & mask[:-1, :, None] & mask[1:, None, :]
    allowed[:, 0, 0] = True   # keep at least one feasible path
    unary = np.where(mask, rng.integers(0, 3, (n, m)) * 0.5, 0.0)
    pair = np.where(allowed, 0.0, np.inf)
    return pos, mask, allowed, unary, pair


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 5), m=st.integers(1, 4),
       p_mask=st.sampled_from([0.0, 0.3]), p_forbid=st.sampled_from([0.0, 0.4]), ties=st.booleans())
def test_dp_and_astar_equal_verify_and_brute_force(seed, n, m, p_mask, p_forbid, ties):
    pos, mask, allowed, unary, pair = _instance(seed, n, m, p_mask, p_forbid, ties)
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    ref_cost, ref_path = verify.dp_optimum(C)
    brute = verify.brute_force(C, k=1)[0]
    assert brute[0] == pytest.approx(ref_cost, rel=1e-12)

    ab = np.asarray(to_kernel_layout(pos))
    cost, path = exact_dp(ab, pair, unary, DT)
    assert cost == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
    # Under ties the paths may differ; the path must attain the optimum and be feasible.
    assert path_cost_np(pos, path, DT, unary) == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
    assert np.all(mask[np.arange(n), path]) and np.all(allowed[np.arange(n - 1), path[:-1], path[1:]])

    rowmin = stage_row_minima(ab, pair, unary, DT)
    for heuristic in ("paper", "chain"):
        res = astar(pos, pair, unary, DT, rowmin, heuristic=heuristic)
        assert res.cost == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
        assert path_cost_np(pos, res.path, DT, unary) == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
        assert 1 <= res.nodes_expanded <= res.nodes_generated


def test_dp_without_ties_returns_verify_path():
    pos, mask, allowed, unary, pair = _instance(7, 6, 5, 0.2, 0.3, ties=False)
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    _, ref_path = verify.dp_optimum(C)
    _, path = exact_dp(np.asarray(to_kernel_layout(pos)), pair, unary, DT)
    assert tuple(int(x) for x in path) == tuple(ref_path)


def test_dp_reports_infeasible():
    pos, mask, allowed, unary, pair = _instance(3, 4, 3, 0.0, 0.0, ties=False)
    pair[1] = np.inf
    cost, path = exact_dp(np.asarray(to_kernel_layout(pos)), pair, unary, DT, throw=False)
    assert cost == np.inf and path.tolist() == [-1] * 4
    ab = np.asarray(to_kernel_layout(pos))
    res = astar(pos, pair, unary, DT, stage_row_minima(ab, pair, unary, DT), throw=False)
    assert res.cost == np.inf and res.path.tolist() == [-1] * 4 and res.result is Result.no_path
    with pytest.raises(NoPathError, match="frame 2 from frame 1"):
        exact_dp(ab, pair, unary, DT)
    with pytest.raises(NoPathError, match="frame 2 from frame 1"):
        astar(pos, pair, unary, DT, stage_row_minima(ab, pair, unary, DT))


@pytest.mark.parametrize("kind", ["paper", "chain"])
def test_heuristic_is_admissible_and_monotone(kind):
    """h(node) <= the exact cost-to-go, and h(n) - h(n') <= f(n, n') on every edge; the chained
    h is never below the paper's, and above it somewhere."""
    from gaitjax._search.astar import heuristic, heuristic_tables

    pos, mask, allowed, unary, pair = _instance(11, 5, 3, 0.0, 0.3, ties=False)
    n, m = pos.shape[:2]
    ab = np.asarray(to_kernel_layout(pos))
    rowmin = stage_row_minima(ab, pair, unary, DT)
    tables = heuristic_tables(rowmin, kind=kind)
    paper = heuristic_tables(rowmin, kind="paper")
    fin = np.isfinite(paper[1])
    assert np.all(tables[1][fin] >= paper[1][fin] - 1e-12)
    if kind == "chain":
        assert np.any(tables[1][fin] > paper[1][fin] + 1e-9)
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    # Exact cost-to-go J_i(a, b) over stages i = 0..N-2 (edge costs exclude stage-0 unary).
    C_edge = C.copy()
    C_edge[0] -= (unary[0][:, None, None] + unary[1][None, :, None])
    J = np.zeros((n - 1, m, m))
    for i in range(n - 3, -1, -1):
        J[i] = np.min(C_edge[i] + J[i + 1][None, :, :], axis=2)

    def h(i, a, b):
        return heuristic(tables, n, i, a, b)

    for i in range(n - 1):
        for a in range(m):
            for b in range(m):
                if np.isfinite(J[i, a, b]) and np.isfinite(pair[i, a, b]):
                    assert h(i, a, b) <= J[i, a, b] + 1e-9
                    if i < n - 2:
                        for c in range(m):
                            if np.isfinite(C_edge[i, a, b, c]):
                                assert h(i, a, b) - h(i + 1, b, c) <= C_edge[i, a, b, c] + 1e-9


def test_the_chained_heuristic_over_the_reachable_candidates_only_is_the_same():
    """``heuristic_tables(..., counts)`` computes the chain over each frame's candidates with a
    transition only (``reachable_counts``): on frames padded with unreachable candidates, the
    same h on every node a search reaches as over all candidates, and the same optimum."""
    from gaitjax._search.astar import heuristic_tables
    from gaitjax._search.costs import reachable_counts

    pos, mask, allowed, unary, pair = _instance(4, 6, 5, 0.0, 0.3, ties=False)
    pair = pair.copy()
    pair[:, 3:, :] = np.inf                     # candidates 3.. of frames 0..N-2 lose their way out
    pair[:, :, 3:] = np.inf                     # and in
    counts = reachable_counts(pair)
    assert counts.max() <= 3
    rowmin = stage_row_minima(np.asarray(to_kernel_layout(pos)), pair, unary, DT)
    full, short = heuristic_tables(rowmin, kind="chain"), heuristic_tables(rowmin, kind="chain", counts=counts)
    # the same h on every node the search can reach; +inf (never read) on the others
    np.testing.assert_array_equal(short[1][:, :3], full[1][:, :3])
    assert np.isfinite(short[1][:, :3]).all() and np.isinf(short[1][:-1, 3:]).all()
    from gaitjax import astar
    assert astar(pos, pair, unary, DT, rowmin, heuristic="chain").cost == \
        pytest.approx(exact_dp(np.asarray(to_kernel_layout(pos)), pair, unary, DT)[0], rel=1e-6)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 5), m=st.integers(1, 4), p_forbid=st.sampled_from([0.0, 0.4]))
def test_transition_costs_are_added_by_every_search(seed, n, m, p_forbid):
    """Finite transition costs (the stance foot's, ``stance_cost``) on top of the triple costs:
    exact DP = bounded DP = A* = revised A*'s first path = verify's DP and brute force, with the
    pair costs added to verify's dense array by hand."""
    from gaitjax import bounded_dp, revised_astar
    from gaitjax._search.astar import heuristic_slack

    pos, mask, allowed, unary, _ = _instance(seed, n, m, 0.2, p_forbid, ties=False)
    rng = np.random.default_rng(seed + 1)
    pair = np.where(allowed, rng.uniform(0, 2.0, allowed.shape), np.inf)
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    C = C + np.where(allowed[1:], pair[1:], 0.0)[:, None]                  # pair[i+1, b, c]
    C[0] += np.where(allowed[0], pair[0], 0.0)[:, :, None]                 # pair[0, a, b], once
    ref_cost, _ = verify.dp_optimum(C)
    assert verify.brute_force(C, k=1)[0][0] == pytest.approx(ref_cost, rel=1e-12)

    ab = np.asarray(to_kernel_layout(pos))
    for cost, path in (exact_dp(ab, pair, unary, DT), bounded_dp(ab, pair, unary, DT)[:2]):
        assert cost == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
        assert path_cost_np(pos, path, DT, unary, pair) == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
    rowmin = stage_row_minima(ab, pair, unary, DT)
    res = astar(pos, pair, unary, DT, rowmin)
    assert res.cost == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
    assert path_cost_np(pos, res.path, DT, unary, pair) == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
    rev = revised_astar(pos, pair, unary, DT, rowmin, 2, None, heuristic_slack(1e-9))
    assert rev.costs[0] == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
