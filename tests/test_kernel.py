"""The fused triple-cost kernel and the streamed DP against the independent ``verify`` oracle."""

import jax.numpy as jnp
import numpy as np
import pytest

import gaitjax_verify as verify
from gaitjax import SEGMENTS, NoPathError, Result, exact_dp, path_cost_np, stage_row_minima, to_kernel_layout
from gaitjax._search import dp as _dp
from gaitjax._search.costs import pair_tensor, triple_costs, triple_rows
from gaitjax._search.dp import block_size, pad_to, prepare
from gaitjax.cli._cache import enable_compilation_cache

DT = 1.0 / 30.0


def _positions(rng, n, m):
    return rng.normal(0.0, 0.3, (n, m, 14, 3)) + np.array([0.0, 0.0, 3.0])


def _instance(rng, n, m, forbid=0.3):
    pos = _positions(rng, n, m)
    allowed = rng.random((n - 1, m, m)) >= forbid
    allowed[:, 0, 0] = True
    unary = rng.random((n, m)) * 3.0
    return pos, allowed, unary


def test_triple_costs_match_numpy_and_loop_oracle():
    rng = np.random.default_rng(0)
    pos = _positions(rng, 3, 6)
    ab = to_kernel_layout(pos)
    got = np.asarray(triple_costs(ab[0], ab[1], ab[2], DT))
    ref = verify.numpy_triple_costs(pos[0], pos[1], pos[2], SEGMENTS, DT)
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    for a, b, c in [(0, 0, 0), (5, 2, 3), (1, 4, 5)]:
        one = verify.triple_cost_reference(pos[0, a], pos[1, b], pos[2, c], SEGMENTS, DT)
        assert got[a, b, c] == pytest.approx(one, rel=1e-12)
    got32 = np.asarray(triple_costs(*(to_kernel_layout(pos, jnp.float32)[i] for i in range(3)), DT))
    assert got32.dtype == np.float32
    np.testing.assert_allclose(got32, ref, rtol=2e-5)


def test_triple_rows_block_is_a_slice_of_the_cube_and_pair_tensor_is_the_cross_product():
    rng = np.random.default_rng(1)
    pos = _positions(rng, 3, 7)
    ab = to_kernel_layout(pos)
    w0, w1 = pair_tensor(ab[0], ab[1]), pair_tensor(ab[1], ab[2])
    ab_np = np.moveaxis(np.asarray(ab), -1, -3)                   # [3, M, 17, 3]
    cross = np.cross(ab_np[0][:, None], ab_np[1][None, :])        # [M, M, 17, 3]
    np.testing.assert_allclose(np.asarray(w0), np.transpose(cross, (2, 3, 0, 1)), rtol=1e-12, atol=1e-15)
    cube = np.asarray(triple_costs(ab[0], ab[1], ab[2], DT))
    np.testing.assert_allclose(np.asarray(triple_rows(w0[:, :, 2:5], w1, DT)), cube[2:5], rtol=1e-14)


@pytest.mark.parametrize("m", [1, 2, 3, 5, 7, 16, 130])
def test_block_size_pads_little_and_splits(m):
    b = block_size(m)
    mp = pad_to(m, b)
    nblk = mp // b
    assert mp >= m and mp % b == 0
    assert mp - m < nblk                                           # less than one row per block
    assert m == 1 or nblk >= 2                                     # never a single block
    assert b == 1 or b * m * m <= _dp.BLOCK_BUDGET


def test_prepare_pads_with_forbidden_candidates():
    rng = np.random.default_rng(2)
    n, m = 4, 5
    ab = rng.normal(size=(n, 17, 3, m))
    ab_j, pair_j, unary_j, blk = prepare(ab, np.zeros((n - 1, m, m)), np.ones((n, m)))
    mp = ab_j.shape[-1]
    assert mp == pad_to(m, blk) and mp > m                         # 5 is not a multiple of 3
    assert np.all(np.isinf(np.asarray(pair_j)[:, m:, :])) and np.all(np.isinf(np.asarray(pair_j)[:, :, m:]))
    assert np.all(np.asarray(pair_j)[:, :m, :m] == 0)


@pytest.mark.parametrize("n,m", [(3, 1), (4, 2), (6, 5), (5, 7)])
def test_exact_dp_matches_verify_dp_and_brute_force(n, m):
    rng = np.random.default_rng(10 * n + m)
    pos, allowed, unary = _instance(rng, n, m)
    C = verify.dense_triple_costs(pos, np.ones((n, m), bool), SEGMENTS, DT, allowed, unary)
    v_cost, v_path = verify.dp_optimum(C)
    ab = np.asarray(to_kernel_layout(pos))
    cost, path = exact_dp(ab, np.where(allowed, 0.0, np.inf), unary, DT)
    assert tuple(path) == v_path
    assert cost == pytest.approx(v_cost, rel=1e-12)
    assert path_cost_np(pos, path, DT, unary) == pytest.approx(v_cost, rel=1e-12)
    if m ** n <= 5000:
        b_cost, b_path = verify.brute_force(C, k=1)[0]
        assert b_cost == pytest.approx(cost, rel=1e-12) and b_path == tuple(path)


def test_exact_dp_infeasible_raises_or_returns_inf():
    rng = np.random.default_rng(3)
    pos, _, unary = _instance(rng, 5, 4)
    pair = np.zeros((4, 4, 4))
    pair[2] = np.inf
    res = exact_dp(np.asarray(to_kernel_layout(pos)), pair, unary, DT, throw=False)
    assert res.cost == np.inf and res.path.tolist() == [-1] * 5 and res.result is Result.no_path
    with pytest.raises(NoPathError, match="frame 3 from frame 2"):
        exact_dp(np.asarray(to_kernel_layout(pos)), pair, unary, DT)


def test_stage_row_minima_match_numpy():
    rng = np.random.default_rng(4)
    n, m = 5, 6
    pos, allowed, unary = _instance(rng, n, m)
    pair = np.where(allowed, 0.0, np.inf)
    got = stage_row_minima(np.asarray(to_kernel_layout(pos)), pair, unary, DT)
    for i in range(n - 2):
        f = verify.numpy_triple_costs(pos[i], pos[i + 1], pos[i + 2], SEGMENTS, DT)
        ref = (f + pair[i + 1][None] + unary[i + 2][None, None]).min(axis=2)
        np.testing.assert_allclose(got[i], ref, rtol=1e-12)


def _walker_instance(seed, frames=8, m=24):
    """Candidates with the pipeline's geometry: the walker's rays, neck and segment lengths,
    each candidate one random F/R/D label vector (the true labels are candidate 0)."""
    from gaitjax import positions_for_labels, synthetic_walk

    seq = synthetic_walk("front-right", frames=frames, noise_px=1.0, seed=seed)
    rays = seq.camera.rays(seq.joints2d)
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 3, (m, frames, 13))
    pos = np.stack([positions_for_labels(rays, seq.joints3d[:, 0], seq.body.lengths[:13], lab)
                    for lab in labels], axis=1)                   # [frames, m, 14, 3]
    allowed = rng.random((frames - 1, m, m)) >= 0.5
    allowed[:, 0, 0] = True
    return pos, np.where(allowed, 0.0, np.inf), rng.random((frames, m)) * 2.0, 1.0 / seq.fps


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_float32_optimum_agrees_with_float64_on_walker_geometry(seed):
    pos, pair, unary, dt = _walker_instance(seed)
    ab = np.asarray(to_kernel_layout(pos))
    cost64, path64 = exact_dp(ab, pair, unary, dt, dtype=jnp.float64)
    cost32, path32 = exact_dp(ab, pair, unary, dt, dtype=jnp.float32)
    true64 = path_cost_np(pos, path64, dt, unary)
    true32 = path_cost_np(pos, path32, dt, unary)
    C = verify.dense_triple_costs(pos, np.ones(unary.shape, bool), SEGMENTS, dt, np.isfinite(pair), unary)
    assert tuple(path64) == verify.dp_optimum(C)[1]
    assert true64 == pytest.approx(cost64, rel=1e-10)
    assert cost32 == pytest.approx(cost64, rel=1e-5)
    # The float32 search's answer, re-costed in float64, is the float64 optimum.
    assert true32 <= true64 * (1 + 1e-6)
    assert tuple(path32) == tuple(path64)


def test_compilation_cache_is_off_in_tests_and_with_the_opt_out(monkeypatch, tmp_path):
    import jax

    monkeypatch.delenv("GAITJAX_CACHE_DIR", raising=False)
    assert enable_compilation_cache() is None                      # under pytest, no folder named
    monkeypatch.setenv("GAITJAX_NO_CACHE", "1")
    assert enable_compilation_cache(str(tmp_path)) is None
    monkeypatch.delenv("GAITJAX_NO_CACHE")
    old = jax.config.jax_compilation_cache_dir
    old_t = jax.config.jax_persistent_cache_min_compile_time_secs
    try:
        assert enable_compilation_cache(str(tmp_path / "c")) == str(tmp_path / "c")
        assert (tmp_path / "c").is_dir() and jax.config.jax_compilation_cache_dir == str(tmp_path / "c")
        # every program is kept: at 0.2 s a warm 60-frame reconstruct recompiled a second of them
        assert jax.config.jax_persistent_cache_min_compile_time_secs == 0.0
    finally:
        jax.config.update("jax_compilation_cache_dir", old)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", old_t)


def test_plane_basis_gives_the_cross_product_length():
    """|E(u) w| = |u x w| for any u (axis-aligned and zero included), and the stage tensors
    reproduce the cross-product form of the cost."""
    import jax.numpy as jnp

    from gaitjax._search.costs import pair_tensor, plane_basis, stage_tensors, triple_rows, triple_rows_plane

    rng = np.random.default_rng(5)
    u = rng.normal(size=(17, 3, 9))
    u[0, :, 0] = 0.0                                   # zero vector
    u[1, :, 1] = (0.0, 0.0, 2.0)                       # along an axis
    u[2, :, 2] = (1e-3, 0.0, 0.0)
    w = rng.normal(size=(17, 3, 9))
    E = np.asarray(plane_basis(jnp.asarray(u)))        # [17, 2, 3, M]
    lhs = np.linalg.norm(np.einsum("skjm,sjm->skm", E, w), axis=1)
    rhs = np.linalg.norm(np.cross(u, w, axis=1), axis=1)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-15)

    ab = jnp.asarray(rng.normal(size=(3, 17, 3, 6)))
    p, q = stage_tensors(ab[0], ab[1], ab[2])
    plane = triple_rows_plane(p, q, 0.1)
    cross = triple_rows(pair_tensor(ab[0], ab[1]), pair_tensor(ab[1], ab[2]), 0.1)
    np.testing.assert_allclose(np.asarray(plane), np.asarray(cross), rtol=1e-12)
