"""Soft relaxation: limit gamma -> 0 against the verifier, marginals, gradients by finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import gaitjax_verify as verify
from gaitjax import InputError, Observations, RefineSettings, Settings, interpret, synthetic_walk
from gaitjax._model.body import SEGMENTS
from gaitjax._continuous.soft_dp import relax, soft_value, soft_value_from_points
from gaitjax._model.geometry import labels_for_geometry, tree_positions, unit_rays


@pytest.fixture(scope="module")
def case():
    seq = synthetic_walk("front-right", frames=6, noise_px=0.5, seed=2)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    it = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp", refine=RefineSettings(enabled=False)),
                   truth=seq.joints3d, neck=seq.joints3d[:, 0])          # the relaxation needs no refinement
    return seq, obs, it


def dense_optimum(it):
    c = it.candidates
    C = verify.dense_triple_costs(c.positions, c.mask, SEGMENTS, it.dt, allowed=np.isfinite(it.pair),
                                  unary=np.where(c.mask, c.unary, 0.0))
    return verify.dp_optimum(C)


def test_soft_value_tends_to_the_verified_optimum(case):
    _, _, it = case
    c = it.candidates
    opt_cost, opt_path = dense_optimum(it)
    assert opt_cost == pytest.approx(it.cost, rel=1e-9)
    gaps = []
    for g in (1e-1, 1e-2, 1e-4):
        v = float(soft_value(c.positions, c.mask, it.pair, np.where(c.mask, c.unary, 0.0), it.dt, g * opt_cost))
        # soft-min <= min (up to float rounding)
        assert v <= opt_cost * (1 + 1e-7)
        gaps.append(opt_cost - v)
    assert gaps[0] >= gaps[1] >= gaps[2] >= -1e-7 * opt_cost
    assert gaps[2] <= 1e-4 * opt_cost               # the target: 1e-4 relative at gamma = 1e-4 x optimum


def test_marginals_are_probabilities_and_the_derivative_of_the_soft_value(case):
    _, _, it = case
    c = it.candidates
    gamma = 0.05 * it.cost
    res = relax(c, it.pair, it.dt, gamma)
    assert np.all(res.marginals >= 0) and np.all(res.marginals[~c.mask] == 0)
    np.testing.assert_allclose(res.marginals.sum(1), 1.0, atol=1e-9)
    np.testing.assert_allclose(res.label_probability.sum(-1), 1.0, atol=1e-9)
    unary = np.where(c.mask, c.unary, 0.0)
    h = 1e-4 * gamma
    rng = np.random.default_rng(0)
    frames = rng.integers(0, c.frames, 6)
    for n in frames:
        m = int(np.argmax(res.marginals[n])) if n % 2 else int(rng.integers(0, c.counts[n]))
        up, dn = unary.copy(), unary.copy()
        up[n, m] += h
        dn[n, m] -= h
        fd = (float(soft_value(c.positions, c.mask, it.pair, up, it.dt, gamma))
              - float(soft_value(c.positions, c.mask, it.pair, dn, it.dt, gamma))) / (2 * h)
        assert fd == pytest.approx(res.marginals[n, m], abs=1e-6)
    # As gamma -> 0 the marginals concentrate on the exact optimum's path.
    cold = relax(c, it.pair, it.dt, 1e-4 * it.cost)
    np.testing.assert_array_equal(cold.marginals.argmax(1), it.path)


def test_tree_positions_match_the_candidates(case):
    seq, obs, it = case
    c = it.candidates
    rays = unit_rays(jnp.asarray(obs.joints2d), seq.camera.fx, seq.camera.fy, seq.camera.cx, seq.camera.cy)
    pos = np.asarray(tree_positions(rays, jnp.asarray(it.neck), jnp.asarray(seq.body.tree_lengths),
                                    jnp.asarray(labels_for_geometry(c.labels))))
    np.testing.assert_allclose(pos[c.mask], c.positions[c.mask], atol=1e-9)


def test_gradients_match_finite_differences(case):
    seq, obs, it = case
    c = it.candidates
    gamma = 0.05 * it.cost
    labels = labels_for_geometry(c.labels)
    unary = np.where(c.mask, c.unary, 0.0)
    focal = np.array([seq.camera.fx, seq.camera.fy])

    @jax.jit
    def f(j2, lengths, foc):
        return soft_value_from_points(j2, it.neck, lengths, foc, seq.camera, labels, c.mask, it.pair, unary,
                                      it.dt, gamma)

    args = (jnp.asarray(obs.joints2d), jnp.asarray(seq.body.lengths), jnp.asarray(focal))
    grads = jax.jit(jax.grad(f, argnums=(0, 1, 2)))(*args)
    rng = np.random.default_rng(1)
    # Small steps: near-degenerate joints (disc ~ 0) make the soft value strongly curved.
    checks = [(0, (int(rng.integers(0, 6)), int(rng.integers(1, 14)), int(rng.integers(0, 2))), 1e-5),
              (0, (2, 10, 0), 1e-5), (1, (9,), 1e-7), (1, (3,), 1e-7), (2, (0,), 1e-2), (2, (1,), 1e-2)]
    for which, idx, h in checks:
        up = [np.array(a) for a in args]
        dn = [np.array(a) for a in args]
        up[which][idx] += h
        dn[which][idx] -= h
        fd = (float(f(*up)) - float(f(*dn))) / (2 * h)
        g = float(np.asarray(grads[which])[idx])
        assert g == pytest.approx(fd, rel=2e-4, abs=1e-8)
    # The four rigid distances do not enter the postures.
    np.testing.assert_array_equal(np.asarray(grads[1])[13:], 0.0)


@pytest.mark.parametrize("gamma", [0.0, -1.0, float("nan"), float("inf"), "x"])
def test_bad_gamma_is_an_input_error(case, gamma):
    _, _, it = case
    with pytest.raises(InputError, match="gamma"):
        relax(it.candidates, it.pair, it.dt, gamma)


def test_gradients_are_finite_on_noise_free_data_in_float32():
    """Noise-free, the default float32: the trunk (NCK-PEL) of the true posture translates without
    rotating, so some cross-product differences of the triple costs are exactly zero; the soft
    value's gradient must still be finite (a plain sqrt has an infinite derivative at zero, and
    inf x 0 is NaN even for triples of zero Gibbs weight)."""
    seq = synthetic_walk("front-right", frames=8, noise_px=0.0)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    with jax.enable_x64(False):
        # The discrete stage alone: the candidates, transitions, cost and neck this test uses are
        # the same with the refinement on (which only compiled a float32 program no test needs).
        it = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp", refine=RefineSettings(enabled=False)))
        c = it.candidates
        unary = np.where(c.mask, c.unary, 0.0)
        gamma = 0.05 * it.cost
        labels = labels_for_geometry(c.labels)
        value, grad = jax.value_and_grad(
            lambda p: soft_value(p, c.mask, it.pair, unary, it.dt, gamma))(jnp.asarray(c.positions))
        assert grad.dtype == jnp.float32
        assert np.isfinite(float(value)) and np.all(np.isfinite(np.asarray(grad)))
        # The candidates' marginal weights still reach the positions: a non-trivial gradient.
        assert np.abs(np.asarray(grad)[c.mask]).max() > 0
        grads = jax.grad(
            lambda j2, ln, foc: soft_value_from_points(j2, it.neck, ln, foc, seq.camera, labels, c.mask, it.pair,
                                                       unary, it.dt, gamma), argnums=(0, 1, 2))(
            jnp.asarray(obs.joints2d), jnp.asarray(seq.body.lengths), jnp.asarray([seq.camera.fx, seq.camera.fy]))
        for g in grads:
            assert np.all(np.isfinite(np.asarray(g)))


def test_gradients_are_finite_with_several_blocks_under_nested_checkpoints():
    """Lengths 10 % short (the self-calibration's case): 18 candidates a frame, two blocks per
    stage.  With the block's checkpoint nested in the step's and JAX's default CSE barrier,
    every real candidate's gradient was NaN here (frames 8-10), though the value was finite."""
    from gaitjax import BodyModel, default_knowledge

    seq = synthetic_walk("front-right", frames=15)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    body = BodyModel(seq.body.lengths * 0.9)
    it = interpret(obs, body, seq.camera, seq.head,
                   Settings(solver="dp", knowledge=default_knowledge(length_tol=0.2, rigid_tol=0.1),
                            refine=RefineSettings(enabled=False)),
                   neck=seq.joints3d[:, 0])
    c, w = it.candidates, slice(8, 11)
    assert c.size > 9                                      # several blocks per stage
    unary = jnp.asarray(np.where(c.mask, c.unary, 0.0)[w])
    gamma = 0.05 * it.cost

    def value(p):
        return soft_value(p, c.mask[w], it.pair[8:10], unary, it.dt, gamma)

    g = np.asarray(jax.grad(value)(jnp.asarray(c.positions[w])))
    assert np.isfinite(float(value(jnp.asarray(c.positions[w]))))
    assert np.all(np.isfinite(g))
    assert np.abs(g[c.mask[w]]).max() > 0


# ---- issue 15: the same value and gradient jitted and not; finite differences; ties and zeros ----

@pytest.fixture(scope="module")
def short_lengths():
    """Lengths 10 % short (the self-calibration's case): 18 candidates a frame, two blocks a
    stage, forbidden transitions and masked candidates."""
    from gaitjax import BodyModel, default_knowledge

    seq = synthetic_walk("front-right", frames=15)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    it = interpret(obs, BodyModel(seq.body.lengths * 0.9), seq.camera, seq.head,
                   Settings(solver="dp", knowledge=default_knowledge(length_tol=0.2, rigid_tol=0.1),
                            refine=RefineSettings(enabled=False)),
                   neck=seq.joints3d[:, 0])
    assert it.candidates.size > 9 and np.isinf(it.pair).any() and not it.candidates.mask.all()
    return it


@pytest.mark.parametrize("x64", [True, False])
def test_jit_and_eager_agree(short_lengths, x64):
    """``jit(value_and_grad(soft_value))`` with gamma a constant of the trace was -inf with NaN
    gradients here: the forbidden cost 1e30 / gamma lost ~1e13 to rounding between XLA's two
    fusions of one log-sum-exp."""
    it = short_lengths
    c = it.candidates
    gamma = 0.05 * it.cost
    with jax.enable_x64(x64):
        dtype = jnp.float64 if x64 else jnp.float32
        unary = jnp.asarray(np.where(c.mask, c.unary, 0.0), dtype)
        pos = jnp.asarray(c.positions, dtype)

        def value(p, u):
            return soft_value(p, c.mask, it.pair, u, it.dt, gamma)

        fn = jax.value_and_grad(value, argnums=(0, 1))
        v0, (gp0, gu0) = fn(pos, unary)
        v1, (gp1, gu1) = jax.jit(fn)(pos, unary)
        for x in (v0, v1, gp0, gp1, gu0, gu1):
            assert x.dtype == dtype and np.all(np.isfinite(np.asarray(x)))
        rtol = 1e-9 if x64 else 2e-4
        assert float(v1) == pytest.approx(float(v0), rel=rtol)
        scale = float(jnp.abs(gp0).max())
        np.testing.assert_allclose(np.asarray(gp1), np.asarray(gp0), rtol=rtol, atol=rtol * scale)
        np.testing.assert_allclose(np.asarray(gu1), np.asarray(gu0), rtol=rtol, atol=rtol)
        # The unary gradient is the marginals: rows sum to 1, zero on masked candidates.
        np.testing.assert_allclose(np.asarray(gu1).sum(1), 1.0, atol=1e-9 if x64 else 1e-4)
        assert np.all(np.asarray(gu1)[~c.mask] == 0)


def _tiny_instance(seed=0, n=5, m=4):
    """Random postures with exact ties (candidate 1 duplicates candidate 0 in every frame) and
    exact zeros (frames 0-1 equal: zero cross-product differences), one forbidden transition
    per stage and one masked candidate."""
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, m, 14, 3)) * 0.3 + np.array([0.0, 0.0, 4.0])
    pos[:, 1] = pos[:, 0]
    pos[1] = pos[0]
    pos[:, :, 1] = pos[:, :, 0] + np.array([0.0, 0.5, 0.0])       # a segment that only translates
    mask = np.ones((n, m), bool)
    mask[2, m - 1] = False
    pair = np.zeros((n - 1, m, m))
    pair[:, 0, m - 1] = np.inf
    unary = rng.uniform(0.0, 1.0, size=(n, m))
    unary[:, 1] = unary[:, 0]
    unary[3] = 0.0
    return pos, mask, pair, unary


def _brute_soft_value(pos, mask, pair, unary, dt, gamma):
    """Every path's cost by ``path_cost_np``, then ``-gamma log sum exp(-cost / gamma)`` (numpy)."""
    import itertools

    from gaitjax._search.costs import path_cost_np

    n, m = mask.shape
    costs = []
    for path in itertools.product(range(m), repeat=n):
        if all(mask[i, k] for i, k in enumerate(path)):
            costs.append(path_cost_np(pos, path, dt, unary=unary, pair=pair))
    costs = -np.asarray(costs) / gamma
    top = costs[np.isfinite(costs)].max()
    return -gamma * (top + np.log(np.exp(costs - top).sum()))


@pytest.mark.parametrize("seed", [0, 1])
def test_tiny_instances_match_enumeration_and_finite_differences(seed):
    pos, mask, pair, unary = _tiny_instance(seed)
    dt, gamma = 0.1, 2.0
    ref = _brute_soft_value(pos, mask, pair, unary, dt, gamma)

    def value(p, u):
        return soft_value(p, mask, pair, u, dt, gamma)

    v, (gp, gu) = jax.jit(jax.value_and_grad(value, argnums=(0, 1)))(jnp.asarray(pos), jnp.asarray(unary))
    assert float(v) == pytest.approx(ref, rel=1e-10)
    assert np.all(np.isfinite(np.asarray(gp))) and np.all(np.isfinite(np.asarray(gu)))
    gp, gu = np.asarray(gp), np.asarray(gu)
    np.testing.assert_array_equal(gp[~mask], 0.0)
    # Central differences in positions (the tied candidates included; away from the exact zeros,
    # where the norm has a kink and the gradient is the subgradient 0) and in the unaries.
    rng = np.random.default_rng(seed)
    h = 1e-6
    idx = [(3, 0, 5, 0), (3, 1, 5, 0), (4, 2, 9, 1)] + [
        (int(rng.integers(2, 5)), int(rng.integers(0, 3)), int(rng.integers(2, 14)), int(rng.integers(0, 3)))
        for _ in range(5)]
    for i in idx:
        up, dn = pos.copy(), pos.copy()
        up[i] += h
        dn[i] -= h
        fd = (_brute_soft_value(up, mask, pair, unary, dt, gamma) - _brute_soft_value(dn, mask, pair, unary, dt, gamma)) / (2 * h)
        assert gp[i] == pytest.approx(fd, rel=1e-5, abs=1e-6 * np.abs(gp).max())
    for i in [(0, 0), (0, 1), (3, 2), (4, 3)]:
        up, dn = unary.copy(), unary.copy()
        up[i] += h
        dn[i] -= h
        fd = (_brute_soft_value(pos, mask, pair, up, dt, gamma) - _brute_soft_value(pos, mask, pair, dn, dt, gamma)) / (2 * h)
        assert gu[i] == pytest.approx(fd, rel=1e-6, abs=1e-9)
    assert gu[0, 0] == pytest.approx(gu[0, 1], rel=1e-12)           # the exact tie splits evenly


def test_no_path_is_inf_and_an_input_error(case):
    _, _, it = case
    c = it.candidates
    pair = np.full_like(it.pair, np.inf)
    v = soft_value(c.positions, c.mask, pair, np.where(c.mask, c.unary, 0.0), it.dt, 1.0)
    assert float(v) == np.inf
    g = jax.grad(lambda u: soft_value(c.positions, c.mask, pair, u, it.dt, 1.0))(jnp.asarray(np.where(c.mask, c.unary, 0.0)))
    assert np.all(np.asarray(g) == 0)
    with pytest.raises(InputError, match="no feasible path"):
        relax(c, pair, it.dt, 1.0)


# ---- issue 15, part 2: memory.  The custom reverse mode of the stages against plain autodiff
# of the formulation it replaced, and the compiled program's temporary memory. ----

def _kernel_instance(seed, n=6, m=12, forbid=0.2, masked=2, dtype=np.float64):
    """Kernel-layout inputs with forbidden transitions, masked candidates and an exact tie."""
    from gaitjax._continuous.soft_dp import _kernel_inputs

    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, m, 14, 3)) * 0.3 + np.array([0.0, 0.0, 4.0])
    pos[:, 1] = pos[:, 0]                                          # candidates 0 and 1 tie
    mask = np.ones((n, m), bool)
    for k in range(masked):
        mask[1 + k % (n - 1), m - 1 - k] = False
    pair = np.where(rng.random((n - 1, m, m)) < forbid, np.inf, 0.0)
    pair[:, 0, :] = 0.0                                            # always a path
    pair[:, :, 0] = 0.0
    unary = rng.uniform(0.0, 1.0, size=(n, m))
    unary[:, 1] = unary[:, 0]
    ab, pair, unary, _ = _kernel_inputs(pos.astype(dtype), mask, pair.astype(dtype), unary.astype(dtype))
    return ab, pair, unary


@pytest.mark.parametrize("seed, block", [(0, 1), (1, 3), (2, 12)])
def test_custom_reverse_mode_equals_plain_autodiff(seed, block):
    """Value and gradient (segment vectors, transitions, unaries) of ``_soft_scan`` equal those of
    ``_soft_scan_autodiff``, JAX's reverse mode through checkpointed stages, to 1e-9 in float64:
    12 candidates in 12, 4 and 1 blocks a stage, forbidden transitions, masked candidates, ties."""
    from gaitjax._continuous.soft_dp import _soft_scan, _soft_scan_autodiff

    ab, pair, unary = _kernel_instance(seed)
    dt, gamma = jnp.asarray(0.1), jnp.asarray(3.0)
    fn = lambda scan: jax.value_and_grad(lambda a, p, u: scan(a, p, u, dt, gamma, block=block), argnums=(0, 1, 2))
    v_new, g_new = fn(_soft_scan)(ab, pair, unary)
    v_old, g_old = fn(_soft_scan_autodiff)(ab, pair, unary)
    assert np.isfinite(float(v_new)) and float(v_new) == pytest.approx(float(v_old), rel=1e-12)
    for new, old in zip(g_new, g_old):
        new, old = np.asarray(new), np.asarray(old)
        assert np.all(np.isfinite(new))
        np.testing.assert_allclose(new, old, rtol=1e-9, atol=1e-9 * np.abs(old).max())
    assert np.abs(np.asarray(g_new[0])).max() > 0


def test_custom_reverse_mode_in_dt_and_gamma():
    """All transitions allowed (the old formulation's gamma derivative is NaN where a state has no
    allowed predecessor): d/d dt and d/d gamma against autodiff and central differences."""
    from gaitjax._continuous.soft_dp import _soft_scan, _soft_scan_autodiff

    ab, pair, unary = _kernel_instance(2, forbid=0.0, masked=0)
    assert np.all(np.isfinite(np.asarray(pair)))

    def value(scan, dt, gamma):
        return scan(ab, pair, unary, dt, gamma, block=4)

    dt, gamma = 0.1, 3.0
    g_new = jax.grad(lambda d, g: value(_soft_scan, d, g), argnums=(0, 1))(jnp.asarray(dt), jnp.asarray(gamma))
    g_old = jax.grad(lambda d, g: value(_soft_scan_autodiff, d, g), argnums=(0, 1))(jnp.asarray(dt), jnp.asarray(gamma))
    h = 1e-6
    fd_dt = (float(value(_soft_scan, dt + h, gamma)) - float(value(_soft_scan, dt - h, gamma))) / (2 * h)
    fd_gamma = (float(value(_soft_scan, dt, gamma + h)) - float(value(_soft_scan, dt, gamma - h))) / (2 * h)
    for new, old, fd in zip(g_new, g_old, (fd_dt, fd_gamma)):
        assert float(new) == pytest.approx(float(old), rel=1e-9)
        assert float(new) == pytest.approx(fd, rel=1e-6)


def test_custom_reverse_mode_matches_finite_differences_in_positions():
    """Through the public ``soft_value``: central differences in a few coordinates, and the
    unary gradient (the marginals) sums to 1 per frame, 0 on masked candidates."""
    rng = np.random.default_rng(3)
    n, m = 5, 9
    pos = rng.normal(size=(n, m, 14, 3)) * 0.3 + np.array([0.0, 0.0, 4.0])
    mask = np.ones((n, m), bool)
    mask[2, 4] = False
    pair = np.where(rng.random((n - 1, m, m)) < 0.2, np.inf, 0.0)
    pair[:, 0, :] = pair[:, :, 0] = 0.0
    unary = rng.uniform(0.0, 1.0, size=(n, m))
    dt, gamma = 0.1, 2.0

    def value(p, u):
        return soft_value(p, mask, pair, u, dt, gamma)

    gp, gu = (np.asarray(g) for g in jax.grad(value, argnums=(0, 1))(jnp.asarray(pos), jnp.asarray(unary)))
    np.testing.assert_allclose(gu.sum(1), 1.0, atol=1e-12)
    assert np.all(gu[~mask] == 0) and np.all(gp[~mask] == 0)
    h = 1e-6
    for i in [(0, 0, 3, 0), (2, 1, 7, 2), (4, 8, 13, 1), (1, 5, 9, 0)]:
        up, dn = pos.copy(), pos.copy()
        up[i] += h
        dn[i] -= h
        fd = (float(value(up, unary)) - float(value(dn, unary))) / (2 * h)
        assert gp[i] == pytest.approx(fd, rel=1e-6, abs=1e-8 * np.abs(gp).max())


def test_reverse_mode_memory_is_bounded():
    """Compile only: the temporary memory XLA assigns to ``jit(grad(soft value))`` at N = 20
    frames, M = 120 candidates (18 a block), float32, is within ``soft_value``'s bound
    ``(N + 160 + 8 block) M^2 + 153 N M`` floats (19.2 MiB here; about 14 MiB measured).  The
    formulation before issue 15 needed 170 MiB: XLA kept pair-tensor-sized buffers of every stage."""
    from gaitjax._continuous.soft_dp import _soft_scan
    from gaitjax._search.dp import block_size

    n, m = 20, 120
    block = block_size(m)
    f32 = jnp.float32
    shapes = (jax.ShapeDtypeStruct((n, 17, 3, m), f32), jax.ShapeDtypeStruct((n - 1, m, m), f32),
              jax.ShapeDtypeStruct((n, m), f32))

    def value(ab, pair, unary):
        return _soft_scan(ab, pair, unary, jnp.asarray(0.033, f32), jnp.asarray(1.0, f32), block=block)

    compiled = jax.jit(jax.grad(value, argnums=(0, 2))).lower(*shapes).compile()
    stats = compiled.memory_analysis()
    assert stats is not None
    bound = ((n + 160 + 8 * block) * m * m + 153 * n * m) * 4
    assert stats.temp_size_in_bytes <= bound, (stats.temp_size_in_bytes / 2**20, bound / 2**20)
