"""The branch-and-bound DP: its bound is a lower bound, and its optimum is the exact one."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gaitjax_verify as verify
from gaitjax import (
    LABELLED_JOINTS, SEGMENTS, Observations, RefineSettings, Settings, bounded_dp, exact_dp, interpret,
    path_cost_np, synthetic_walk, to_kernel_layout,
)
from gaitjax._model.body import PARENT
from gaitjax._search.bounded_dp import GROUPS, MAX_STATES, bounds_matrix, stage_bounds

DT = 1.0 / 30


def _tree_instance(seed, n, m, p_forbid):
    """Postures built like the interpretation tree: every labelled joint has two possible
    offsets from its parent per frame, and each candidate is a random label vector, so
    candidates share group states as real ones do.  Random masks, forbidden transitions and
    unary penalties; candidate 0 is duplicated into the last slot (exact ties)."""
    rng = np.random.default_rng(seed)
    offsets = 0.2 * rng.normal(size=(14, 2, 3)) + 0.02 * rng.normal(size=(n, 14, 2, 3))
    labels = rng.integers(0, 2, size=(n, m, 13))
    if m > 2:
        labels[:, -1] = labels[:, 0]
    pos = np.zeros((n, m, 14, 3))
    pos[:, :, 0] = np.array([0.0, -0.5, 5.0])
    for col, j in enumerate(LABELLED_JOINTS):                           # parents first
        off = offsets[np.arange(n)[:, None], j, labels[:, :, col]]            # [n, m, 3]
        pos[:, :, j] = pos[:, :, PARENT[j]] + off
    mask = rng.random((n, m)) > 0.2
    mask[:, 0] = True
    pos[~mask] = 0.0
    allowed = (rng.random((n - 1, m, m)) > p_forbid) & mask[:-1, :, None] & mask[1:, None, :]
    allowed[:, 0, 0] = True
    unary = np.where(mask, rng.integers(0, 3, (n, m)) * 0.5, 0.0)
    return pos, mask, allowed, unary, np.where(allowed, 0.0, np.inf)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.sampled_from([3, 5]), m=st.sampled_from([1, 12]),
       p_forbid=st.sampled_from([0.0, 0.5]), block=st.sampled_from([1, 4]))
def test_bounded_dp_equals_exact_dp_and_verify(seed, n, m, p_forbid, block):
    pos, mask, allowed, unary, pair = _tree_instance(seed, n, m, p_forbid)
    ab = np.asarray(to_kernel_layout(pos))
    cost, path, _ = bounded_dp(ab, pair, unary, DT, block=block)
    ref_cost, ref_path = exact_dp(ab, pair, unary, DT)
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    v_cost, _ = verify.dp_optimum(C)
    assert cost == pytest.approx(v_cost, rel=1e-10)
    assert path_cost_np(pos, path, DT, unary) == pytest.approx(v_cost, rel=1e-10)
    np.testing.assert_array_equal(path, ref_path)            # same tie rule: smallest index
    assert cost == pytest.approx(ref_cost, rel=1e-12)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 5), m=st.integers(2, 12))
def test_bound_is_below_every_triple(seed, n, m):
    """L(b, c) <= min_a f(a, b, c) over the valid a, with equality possible; and it is not
    vacuous: somewhere it is positive."""
    pos, mask, allowed, _, _ = _tree_instance(seed, n, m, 0.0)
    ab = np.asarray(to_kernel_layout(pos), np.float64)
    tables, maps = stage_bounds(ab, mask, DT)
    assert len(tables) == len(GROUPS)                       # every group small enough here
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT)  # no transitions: pure costs
    for i in range(n - 2):
        lb = bounds_matrix(tables, maps, i)
        best = C[i].min(axis=0)                             # min over a -> [b, c]
        ok = np.isfinite(best)
        assert np.all(lb[ok] <= best[ok] * (1 + 1e-12) + 1e-12)
        assert lb[ok].max() > 0


def test_groups_with_many_states_drop_out_and_stay_exact():
    """Random postures share no group states; above MAX_STATES a group is left out of the bound
    (0 is still a lower bound) and the result is still exact."""
    rng = np.random.default_rng(3)
    n, m = 4, MAX_STATES + 4
    pos = rng.normal(size=(14, 3)) * 0.3 + 0.05 * rng.normal(size=(n, m, 14, 3))
    pair = np.zeros((n - 1, m, m))
    unary = np.zeros((n, m))
    ab = np.asarray(to_kernel_layout(pos), np.float64)
    tables, _ = stage_bounds(ab, np.ones((n, m), bool), DT)
    assert tables == []
    cost, path, _ = bounded_dp(ab, pair, unary, DT)
    ref_cost, ref_path = exact_dp(ab, pair, unary, DT)
    assert cost == pytest.approx(ref_cost, rel=1e-12)
    np.testing.assert_array_equal(path, ref_path)


def test_bounded_dp_on_the_walker_prunes_and_matches():
    """Real candidate sets (front view, 1 px: up to ~200 candidates a frame): the same optimum
    as the full enumeration while evaluating well under half of the triples."""
    seq = synthetic_walk(frames=8, view="front", noise_px=1.0, seed=2)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    interp = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp", refine=RefineSettings(enabled=False)))
    c = interp.candidates
    ab = np.asarray(to_kernel_layout(c.positions), np.float64)
    cost, path, stats = bounded_dp(ab, interp.pair, c.unary, interp.dt)
    ref_cost, ref_path = exact_dp(ab, interp.pair, c.unary, interp.dt)
    np.testing.assert_array_equal(path, ref_path)
    assert cost == pytest.approx(ref_cost, rel=1e-12)
    assert stats.fraction < 0.5
    assert stats.visited.shape == (len(path) - 2,)


def _group_states_per_frame(ab, valid, group):
    """``group_states`` as it was written first: np.unique of each frame's rows (the reference)."""
    n, _, _, m = ab.shape
    per_frame, index = [], np.zeros((n, m), np.int32)
    for t in range(n):
        keys = np.moveaxis(ab[t, list(group)], -1, 0).reshape(m, -1)
        ok = np.flatnonzero(valid[t])
        if ok.size == 0:
            per_frame.append(np.zeros((1, keys.shape[1])))
            continue
        uniq, inv = np.unique(keys[ok], axis=0, return_inverse=True)
        if len(uniq) > MAX_STATES:
            return None
        index[t, ok] = inv.reshape(-1)
        per_frame.append(uniq)
    u = max(len(s) for s in per_frame)
    states, state_ok = np.zeros((n, u, len(group), 3)), np.zeros((n, u), bool)
    for t, s in enumerate(per_frame):
        states[t, : len(s)] = s.reshape(len(s), len(group), 3)
        state_ok[t, : len(s)] = valid[t].any()
    return states, state_ok, index


@pytest.mark.parametrize("seed", range(4))
def test_group_states_sorts_all_frames_at_once_as_each_frame_alone(seed):
    """``group_states`` (one lexsort over every frame) gives what np.unique per frame gives:
    the same states in the same order, the same map, the same flags; a frame with no valid
    candidate and a frame over ``MAX_STATES`` included."""
    from gaitjax._search.bounded_dp import group_states
    pos, mask, *_ = _tree_instance(seed, 7, 40, 0.3)
    mask[3] = False                                               # a frame with none valid
    ab = np.asarray(to_kernel_layout(pos), np.float64)
    for g in GROUPS:
        got, want = group_states(ab, mask, g), _group_states_per_frame(ab, mask, g)
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(seed)
    wide = rng.normal(size=(3, 17, 3, MAX_STATES + 5))            # every candidate its own state
    assert group_states(wide, np.ones((3, MAX_STATES + 5), bool), GROUPS[0]) is None
    assert group_states(wide[..., :MAX_STATES], np.ones((3, MAX_STATES), bool), GROUPS[0]) is not None


def test_argsort_t_ranks_each_column_stably_with_ties_and_pruned_values():
    """The stage's predecessor order: for each b, the a in increasing V(a, b), ties and +inf
    (pruned) in increasing a.  Against numpy's stable column sort, transposed."""
    from gaitjax._search.bounded_dp import _argsort_t

    rng = np.random.default_rng(5)
    for dtype in (np.float32, np.float64):
        v = rng.integers(0, 6, size=(48, 40)).astype(dtype)      # many ties
        v[rng.random(v.shape) < 0.6] = np.inf
        got = _argsort_t(v)
        assert got.dtype == np.int32 and got.shape == (40, 48) and got.flags.c_contiguous
        np.testing.assert_array_equal(got, np.argsort(v, axis=0, kind="stable").T)
