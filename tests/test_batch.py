"""Batched exact DP: one vmapped program, equal to the per-sequence DP, no recompilation."""

import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import InputError, NoPathError, Result, exact_dp
from gaitjax._search.batch import batch_exact_dp, pad_batch
from gaitjax._search.batch import batch_scan as _batch_scan

DT = 1.0 / 25.0


def _seq(rng, n, m, forbid=0.3):
    ab = rng.normal(0.0, 0.3, (n, 17, 3, m))
    allowed = rng.random((n - 1, m, m)) >= forbid
    allowed[:, 0, 0] = True
    return ab, np.where(allowed, 0.0, np.inf), rng.random((n, m)) * 3.0


@pytest.mark.parametrize("how", ["map", "vmap"])
def test_batch_matches_per_sequence_dp_with_ragged_lengths_and_candidates(how):
    rng = np.random.default_rng(0)
    seqs = [_seq(rng, n, m) for n, m in [(6, 5), (3, 1), (8, 7), (4, 3), (8, 2)]]
    costs, paths = batch_exact_dp(pad_batch(seqs, DT), how=how)
    for (ab, pair, unary), cost, path in zip(seqs, costs, paths):
        ref_cost, ref_path = exact_dp(ab, pair, unary, DT)
        assert cost == pytest.approx(ref_cost, rel=1e-12)
        assert path.shape == (ab.shape[0],) and tuple(path) == tuple(ref_path)


def test_per_sequence_dt_and_infeasible_sequence():
    rng = np.random.default_rng(1)
    seqs = [_seq(rng, 5, 4), _seq(rng, 5, 4)]
    dead = list(_seq(rng, 5, 4))
    dead[1] = dead[1].copy()
    dead[1][2] = np.inf
    batch = pad_batch(seqs + [tuple(dead)], [DT, 2 * DT, DT])
    res = batch_exact_dp(batch, throw=False)
    costs, paths = res
    assert costs[0] == pytest.approx(exact_dp(*seqs[0], DT)[0], rel=1e-12)
    assert costs[1] == pytest.approx(exact_dp(*seqs[1], 2 * DT)[0], rel=1e-12)
    assert costs[2] == np.inf and paths[2].tolist() == [-1] * 5
    assert res.results == [Result.successful, Result.successful, Result.no_path]
    with pytest.raises(NoPathError, match=r"sequence 2: .*frame 3 from frame 2"):
        batch_exact_dp(batch)


def test_new_values_and_lengths_do_not_recompile():
    rng = np.random.default_rng(2)
    shape = dict(frames=7, candidates=6)
    first = pad_batch([_seq(rng, 7, 6), _seq(rng, 5, 4), _seq(rng, 6, 6)], DT, **shape)
    batch_exact_dp(first)
    compiled = _batch_scan._cache_size()
    for trial in range(3):
        seqs = [_seq(rng, 7 - trial, 6), _seq(rng, 4, 3 + trial), _seq(rng, 3 + trial, 5)]
        b = pad_batch(seqs, DT * (1 + trial), **shape)
        assert b.ab.shape == first.ab.shape
        costs, paths = batch_exact_dp(b)
        for s, cost in zip(seqs, costs):
            assert cost == pytest.approx(exact_dp(*s, DT * (1 + trial))[0], rel=1e-12)
    assert _batch_scan._cache_size() == compiled
    # A different padded shape is a new program (the count above can change).
    batch_exact_dp(pad_batch([_seq(rng, 4, 3)], DT, frames=9, candidates=6))
    assert _batch_scan._cache_size() == compiled + 1


def test_float32_batch():
    rng = np.random.default_rng(3)
    seqs = [_seq(rng, 5, 4) for _ in range(3)]
    b = pad_batch(seqs, DT, dtype=jnp.float32)
    assert b.ab.dtype == jnp.float32
    costs, paths = batch_exact_dp(b)
    for s, cost, path in zip(seqs, costs, paths):
        ref, ref_path = exact_dp(*s, DT, dtype=jnp.float32)
        assert cost == pytest.approx(ref, rel=1e-6) and tuple(path) == tuple(ref_path)


@pytest.mark.parametrize("bad", ["empty", "short", "pair", "dt", "frames"])
def test_bad_batches_raise_input_error(bad):
    rng = np.random.default_rng(4)
    seqs = [_seq(rng, 5, 4)]
    kw = {}
    if bad == "empty":
        seqs = []
    elif bad == "short":
        seqs = [_seq(rng, 2, 4)]
    elif bad == "pair":
        ab, pair, unary = seqs[0]
        seqs = [(ab, pair[:, :3], unary)]
    elif bad == "frames":
        kw = dict(frames=4)
    dt = -1.0 if bad == "dt" else DT
    with pytest.raises(InputError):
        pad_batch(seqs, dt, **kw)


def test_bad_mode_raises_input_error():
    rng = np.random.default_rng(5)
    with pytest.raises(InputError, match="how"):
        batch_exact_dp(pad_batch([_seq(rng, 4, 3)], DT), how="pmap")
