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
    it = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp"), truth=seq.joints3d,
                   neck=seq.joints3d[:, 0])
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
        it = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp"))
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
