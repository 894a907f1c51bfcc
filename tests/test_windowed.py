"""The windowed DP: the whole sequence's optimum, a window at a time, whatever the windows."""

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gaitjax_verify as verify
from gaitjax import (
    SEGMENTS, InputError, NoCandidateError, NoPathError, Observations, RefineSettings, Settings, exact_dp,
    interpret, path_cost_np, synthetic_walk, to_kernel_layout,
)
from gaitjax._model.body import LABELLED_JOINTS, PARENT
from gaitjax._search import windowed
from gaitjax._search.windowed import bucket, spans, windowed_dp

DT = 1.0 / 30


def _instance(seed, n, m, p_forbid):
    """Tree-like postures (two offsets per joint and frame, as in test_bounded_dp) with a
    different candidate count per frame, the real candidates first as in a CandidateSet."""
    rng = np.random.default_rng(seed)
    offsets = 0.2 * rng.normal(size=(14, 2, 3)) + 0.02 * rng.normal(size=(n, 14, 2, 3))
    labels = rng.integers(0, 2, size=(n, m, 13))
    pos = np.zeros((n, m, 14, 3))
    pos[:, :, 0] = np.array([0.0, -0.5, 5.0])
    for col, j in enumerate(LABELLED_JOINTS):
        pos[:, :, j] = pos[:, :, PARENT[j]] + offsets[np.arange(n)[:, None], j, labels[:, :, col]]
    counts = rng.integers(1, m + 1, size=n)
    mask = np.arange(m)[None, :] < counts[:, None]
    pos[~mask] = 0.0
    allowed = (rng.random((n - 1, m, m)) > p_forbid) & mask[:-1, :, None] & mask[1:, None, :]
    allowed[:, 0, 0] = True
    unary = np.where(mask, rng.integers(0, 3, (n, m)) * 0.5, 0.0)
    pair = np.where(allowed, rng.integers(0, 2, (n - 1, m, m)) * 0.25, np.inf)
    return pos, mask, allowed, unary, pair, counts


def _builder(pos, pair, unary, counts, calls=None):
    ab = np.asarray(to_kernel_layout(pos))

    def build(s, e):
        if calls is not None:
            calls.append((s, e))
        m = int(counts[s:e].max())
        return ab[s:e, ..., :m], pair[s:e - 1, :m, :m], unary[s:e, :m], {"s": s, "m": m}

    return ab, build


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 13), m=st.sampled_from([1, 3, 9]),
       p_forbid=st.sampled_from([0.0, 0.4]), length=st.sampled_from([3, 4, 5, 32]),
       budget=st.sampled_from([0, 10**9]), method=st.sampled_from(["full", "bounded"]))
def test_windowed_equals_exact_dp_and_verify(seed, n, m, p_forbid, length, budget, method):
    pos, mask, allowed, unary, pair, counts = _instance(seed, n, m, p_forbid)
    ab, build = _builder(pos, pair, unary, counts)
    ref = exact_dp(ab, pair, unary, DT, throw=False)
    pieces = {}
    res = windowed_dp(n, build, DT, length=length, method=method, budget=budget, throw=False,
                      take=lambda s, e, extra, p: pieces.setdefault((s, e), (extra, p)))
    np.testing.assert_array_equal(res.path, ref.path)            # same tie rule: smallest index
    assert res.cost == pytest.approx(ref.cost, rel=1e-12)
    if not np.isfinite(ref.cost):
        return
    C = verify.dense_triple_costs(pos, mask, SEGMENTS, DT, allowed=allowed, unary=unary)
    cost_of = np.where(allowed, pair, 0.0)                      # the transitions' own costs
    C[0] += cost_of[0][:, :, None]
    C += cost_of[1:][:, None, :, :]
    v_cost, _ = verify.dp_optimum(C)
    assert res.cost == pytest.approx(v_cost, rel=1e-10)
    assert path_cost_np(pos, res.path, DT, unary, pair) == pytest.approx(v_cost, rel=1e-10)
    # take: each window once, with its own extra and its piece of the path
    assert sorted(pieces) == spans(n, length)
    for (s, e), (extra, p) in pieces.items():
        assert extra["s"] == s
        np.testing.assert_array_equal(p, res.path[s:e])
        assert (p < extra["m"]).all()
    assert res.stats.rebuilt == (0 if budget else len(pieces))


@pytest.mark.parametrize("group", [1, 3, 8])
@pytest.mark.parametrize("kept_windows", [0, 2])
def test_windows_beyond_the_budget_are_rebuilt_once_by_groups_and_agree(monkeypatch, group, kept_windows):
    monkeypatch.setattr(windowed, "GROUP", group)
    monkeypatch.setattr(windowed, "_pack", lambda kept, size, budget: size)     # the raw sizes count
    pos, mask, allowed, unary, pair, counts = _instance(3, 60, 9, 0.2)
    counts[:] = 9                                        # equal windows: the budget counts windows
    calls = []
    ab, build = _builder(pos, pair, unary, counts, calls)
    ref = exact_dp(ab, pair, unary, DT)
    n_windows = len(spans(60, 8))
    whole = windowed_dp(60, build, DT, length=8)
    assert len(calls) == n_windows and whole.stats.rebuilt == 0
    calls.clear()
    v_bytes = 9 * 9 * np.dtype(jnp.result_type(float)).itemsize      # a window's entry values
    per_window = 6 * 9 * 9 * 2 + v_bytes                # int16 back-pointers; the extra is a dict of ints
    got = []
    again = windowed_dp(60, build, DT, length=8, budget=kept_windows * per_window,
                        take=lambda s, e, extra, p: got.append((s, extra["s"])))
    rebuilt = n_windows - kept_windows
    assert again.stats.rebuilt == rebuilt and len(calls) == n_windows + rebuilt
    assert sorted(calls[n_windows:]) == spans(60, 8)[:rebuilt]         # the first ones, each once
    assert [s for s, _ in got] == [s for s, _ in reversed(spans(60, 8))] and all(s == x for s, x in got)
    # the kept windows are freed before a group is rebuilt, and the groups' entry values wait on
    # disk: the budget (plus the new window before the oldest is dropped) or a group, not both
    assert again.stats.held <= max(kept_windows + 1, group) * per_window
    assert again.stats.held >= max(min(kept_windows, 1), group if rebuilt else 0) * 6 * 9 * 9 * 2
    for r in (whole, again):
        np.testing.assert_array_equal(r.path, ref.path)
        assert r.cost == pytest.approx(ref.cost, rel=1e-12)


def test_packed_back_pointers_round_trip_and_keep_windows_beyond_the_raw_budget():
    """Past the budget the kept windows' back-pointers are compressed before any is dropped: the
    same optimum, fewer windows rebuilt, and the bytes held within the budget."""
    rng = np.random.default_rng(0)
    a = np.where(rng.random((6, 40, 40)) < 0.9, 0, rng.integers(0, 40, (6, 40, 40))).astype(np.int16)
    p = windowed.Packed(a)
    np.testing.assert_array_equal(p.array(), a)
    assert p.array().dtype == np.int16 and p.nbytes < a.nbytes / 3
    pos, mask, allowed, unary, pair, counts = _instance(3, 60, 9, 0.2)
    counts[:] = 9
    ab, build = _builder(pos, pair, unary, counts)
    ref = exact_dp(ab, pair, unary, DT)
    n_windows = len(spans(60, 8))
    per_window = 6 * 9 * 9 * 2 + 9 * 9 * np.dtype(jnp.result_type(float)).itemsize
    budget = 3 * per_window
    packed = windowed_dp(60, build, DT, length=8, budget=budget)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(windowed, "_pack", lambda kept, size, budget: size)
        raw = windowed_dp(60, build, DT, length=8, budget=budget)
    assert raw.stats.rebuilt == n_windows - 3
    assert packed.stats.rebuilt < raw.stats.rebuilt and packed.stats.held <= budget + per_window
    for r in (packed, raw):
        np.testing.assert_array_equal(r.path, ref.path)
        assert r.cost == pytest.approx(ref.cost, rel=1e-12)


def test_windows_pad_to_their_own_count():
    """A frame with many candidates pads only its own windows, not the whole sequence's."""
    pos, mask, allowed, unary, pair, counts = _instance(5, 30, 40, 0.0)
    counts[:] = 3
    counts[20] = 40
    keep = np.arange(40)[None, :] < counts[:, None]
    pos[~keep] = 0.0
    pair = np.where(keep[:-1, :, None] & keep[1:, None, :], pair, np.inf)
    unary = np.where(keep, unary, 0.0)
    ab, build = _builder(pos, pair, unary, counts)
    res = windowed_dp(30, build, DT, length=8)
    ref = exact_dp(ab, pair, unary, DT)
    np.testing.assert_array_equal(res.path, ref.path)
    big = [p for (s, e), p in zip(res.stats.spans, res.stats.padded) if s <= 20 < e]
    small = [p for (s, e), p in zip(res.stats.spans, res.stats.padded) if not s <= 20 < e]
    assert min(big) >= 40 and max(small) == bucket(3) == 8


def test_no_path_names_the_frame_in_a_later_window():
    pos, mask, allowed, unary, pair, counts = _instance(1, 20, 4, 0.0)
    pair = pair.copy()
    pair[13] = np.inf                                  # nothing gets from frame 13 to frame 14
    ab, build = _builder(pos, pair, unary, counts)
    with pytest.raises(NoPathError, match="reaches frame 14 from frame 13"):
        windowed_dp(20, build, DT, length=6)
    with pytest.raises(NoPathError, match="reaches frame 14 from frame 13"):
        exact_dp(ab, pair, unary, DT)
    res = windowed_dp(20, build, DT, length=6, throw=False)
    assert res.cost == np.inf and (res.path == -1).all() and not res.result.ok


def test_spans_and_bucket():
    for n in range(3, 40):
        for length in (3, 4, 7, 32):
            w = spans(n, length)
            assert w[0][0] == 0 and w[-1][1] == n
            assert all(e - s >= 3 and e - s <= length for s, e in w)
            assert all(b[0] == a[1] - 2 for a, b in zip(w, w[1:]))
    with pytest.raises(ValueError):
        spans(10, 2)
    for m in range(1, 3000):
        b = bucket(m)
        assert b >= m and (b <= 8 or b < 1.25 * m + 1)
    assert [bucket(m) for m in (1, 8, 9, 11, 15, 17, 200, 257)] == [8, 8, 10, 12, 16, 20, 224, 288]


def _front_walk(frames=40):
    seq = synthetic_walk(frames=frames, view="front", noise_px=1.0, seed=2)
    return seq, Observations(seq.joints2d, seq.head2d, seq.fps)


@pytest.mark.parametrize("budget", [None, 0])
def test_interpret_window_by_window_equals_the_whole_graph(monkeypatch, budget):
    """The DP on slices of the kept graph, and on a graph built a window at a time (and built
    again in the backtrack, with no budget), give the one-window optimum: the same path, cost,
    postures, labels and candidate report."""
    if budget is not None:
        monkeypatch.setattr(windowed, "BUDGET", budget)
    seq, obs = _front_walk()
    args = (obs, seq.body, seq.camera, seq.head)
    one = interpret(*args, Settings(solver="dp", window=1000, refine=RefineSettings(enabled=False)))
    st = Settings(solver="dp", window=8, refine=RefineSettings(enabled=False))
    kept = interpret(*args, st)
    built = interpret(*args, st, keep_graph=False)
    c = one.candidates
    assert c.counts.min() < c.size // 2                   # windows do pad to less than the whole
    ref = exact_dp(np.asarray(to_kernel_layout(c.positions)), one.pair, c.unary, one.dt)
    np.testing.assert_array_equal(one.path, ref.path)
    assert built.candidates is None and built.pair is None and kept.candidates is not None
    for x in (kept, built):
        np.testing.assert_array_equal(x.path, ref.path)
        assert x.cost == pytest.approx(one.cost, rel=1e-12)
        np.testing.assert_array_equal(x.joints3d, one.joints3d)
        np.testing.assert_array_equal(x.labels, one.labels)
        np.testing.assert_array_equal(x.summary.counts, c.counts)
        np.testing.assert_array_equal(x.summary.tree_counts, c.tree_counts)
        for k in c.report:
            np.testing.assert_array_equal(x.summary.report[k], c.report[k])
            np.testing.assert_array_equal(x.summary.relaxed.get(k, 0), c.relaxed.get(k, 0))


def test_a_window_names_the_sequence_frame_without_candidates():
    seq, obs = _front_walk(30)
    j2 = obs.joints2d.copy()
    j2[21, 1] += 80.0                                     # RSH far off: no rigid torso fits frame 21
    bad = Observations(j2, obs.head2d, obs.fps)
    st = Settings(solver="dp", window=8, strict=True, refine=RefineSettings(enabled=False))
    for keep in (True, False):
        with pytest.raises(NoCandidateError, match=r"^frame 21: "):
            interpret(bad, seq.body, seq.camera, seq.head, st, keep_graph=keep)


def test_window_setting_is_checked():
    for bad in (2, 0, 3.5, True):
        with pytest.raises(InputError, match="window"):
            Settings(window=bad)


def test_cached_keeps_every_window_while_they_fit_and_none_once_they_do_not():
    """``Cached`` builds each window once while all fit its budget; past it, it keeps none from
    then on (a long recording's memory stays bounded), and every call gives the same arrays, the
    transitions cast to the kernel's dtype."""
    pos, mask, allowed, unary, pair, counts = _instance(3, 20, 6, 0.3)
    calls = []
    ab, build = _builder(pos, pair, unary, counts, calls)
    windows = spans(20, 6)
    per_window = max(windowed._nbytes(build(s, e)) for s, e in windows)
    for budget, rebuilt in ((10 * per_window, False), (2 * per_window, True)):
        calls.clear()
        cached = windowed.Cached(build, budget=budget, dtype=np.float32)
        first = [cached(s, e) for s, e in windows]
        again = [cached(s, e) for s, e in windows]
        assert cached.on is not rebuilt
        assert calls == windows * (2 if rebuilt else 1)
        for a, b in zip(first, again):
            assert b[1].dtype == np.float32
            for x, y in zip(a[:3], b[:3]):
                np.testing.assert_array_equal(x, y)
        res = windowed_dp(20, cached, DT, length=6)
        np.testing.assert_array_equal(res.path, exact_dp(ab, pair, unary, DT)[1])
