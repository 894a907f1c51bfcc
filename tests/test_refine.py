"""The MAP refinement: its objective against an independent one, its exact banded solver, fixed
points, recovery from noise, outliers and gaps, long sequences, bad input, the CLI."""

import json
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _npz import npz_arrays
from gaitjax import InputError, synthetic_walk
from gaitjax._continuous.banded import banded_cholesky, banded_solve, frame_jacobians, gradient, normal_blocks
from gaitjax._continuous.refine import RefineError, blend, refine, windows
from gaitjax._continuous.refine_problem import HELD, residuals, stance_height
from gaitjax._continuous import refine as refine_module
from gaitjax._model.body import JOINT_INDEX, SEG_A, SEG_B, SEGMENT_NAMES
from gaitjax._settings import RefineSettings
from gaitjax.cli import main

#: The objective's pieces without the walker knowledge and the head (checked on their own below).
PLAIN = dict(knowledge=False, head=False, rounds=1)


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk("front-right", frames=24, noise_px=0.0)


def mpjpe_mm(x, t):
    return 1000 * np.linalg.norm(x - t, axis=-1).mean()


def objective_np(x, uv, conf, body, camera, fps, sigma, s: RefineSettings, accel_sigma):
    """Independent float64 numpy objective of the plain problem (reprojection with Huber, held
    lengths, accelerations): half the sum of squared residuals."""
    fx, fy, cx, cy = camera.as_array()
    proj = np.stack([fx * x[..., 0] / x[..., 2] + cx, fy * x[..., 1] / x[..., 2] + cy], -1)
    a = np.abs((proj - uv) / sigma)
    k = s.huber
    rho = np.where(a <= k, a * a, 2 * k * a - k * k)                 # twice the Huber loss
    total = (conf[..., None] * rho).sum()
    sig = np.full(len(HELD), s.bone_sigma)
    names = [SEGMENT_NAMES[i] for i in HELD]
    sig[names.index("NCK-PEL")] = s.neck_pelvis_sigma
    sig[names.index("RSH-LSH")] = s.shoulder_sigma
    ab = x[:, SEG_B[HELD]] - x[:, SEG_A[HELD]]
    total += (((np.linalg.norm(ab, axis=-1) - np.asarray(body.lengths)[HELD]) / sig) ** 2).sum()
    acc = (x[2:] - 2 * x[1:-1] + x[:-2]) * fps * fps / accel_sigma[None, :, None]
    total += (acc ** 2).sum()
    return 0.5 * total


def test_objective_matches_an_independent_computation(walk):
    """The optimised objective (JAX, banded residual layout) equals a numpy one, at a start
    with pixel errors inside and beyond the Huber threshold."""
    rng = np.random.default_rng(1)
    x0 = walk.joints3d * (1.0 + rng.normal(0, 0.004, walk.joints3d.shape[:2]))[..., None]
    conf = rng.uniform(0.5, 1.0, walk.joints2d.shape[:2])
    s = RefineSettings(pixel_sigma=1.5, speed_scaled=False, max_steps=1, **PLAIN)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = refine(x0, walk.joints2d, walk.body, walk.camera, walk.fps, s, confidence=conf)
    want = objective_np(x0, walk.joints2d, conf, walk.body, walk.camera, walk.fps, 1.5, s, refine_module.ACCEL_SIGMA)
    assert res.objective_before == pytest.approx(want, rel=1e-9)


def test_banded_solver_equals_a_dense_solve():
    """TimeBandedNormal's pieces: Jacobian probing, normal blocks, block Cholesky and solve give
    (J^T J + lam I)^{-1} J^T r to round-off, against the dense Jacobian of jax.jacfwd."""
    rng = np.random.default_rng(0)
    n, p, ru, rt = 9, 4, 5, 3
    A = jnp.asarray(rng.normal(size=(ru, p)))
    C = jnp.asarray(rng.normal(size=(rt, 3 * p)))

    def res(y):
        per_frame = jnp.tanh(y @ A.T) + 0.1 * y[:, :1] ** 2
        per_triple = jnp.sin(jnp.concatenate([y[:-2], y[1:-1], y[2:]], -1) @ C.T)
        return per_frame, per_triple

    y = jnp.asarray(rng.normal(size=(n, p)))
    lam = 0.3

    def mv(v):
        return jax.jvp(res, (y,), (v,))[1], jnp.sqrt(lam) * v

    ju, jt, _ = frame_jacobians(mv, n, p, y.dtype)
    r = res(y)
    x = banded_solve(*banded_cholesky(*normal_blocks(ju, jt, lam)), gradient(ju, jt, *r))
    J = jnp.concatenate([jax.jacfwd(lambda v: res(v)[0])(y).reshape(n * ru, n * p),
                         jax.jacfwd(lambda v: res(v)[1])(y).reshape((n - 2) * rt, n * p)], 0)
    rv = jnp.concatenate([r[0].ravel(), r[1].ravel()])
    dense = jnp.linalg.solve(J.T @ J + lam * jnp.eye(n * p), J.T @ rv)
    np.testing.assert_allclose(np.asarray(x).ravel(), np.asarray(dense), rtol=1e-9, atol=1e-11)


def test_banded_solver_with_linear_triples_equals_a_dense_solve():
    """With the per-triple rows linear, TimeBandedNormal(linear_triples(...)) reads the per-frame
    rows by P probes and the triples' part once, and its step is still (J^T J + lam I)^{-1} J^T r
    against jax.jacfwd's dense Jacobian; a wrong fixed part (the triples of another function)
    moves it."""
    import lineax as lx
    from gaitjax._continuous.banded import TimeBandedNormal, linear_triples
    rng = np.random.default_rng(1)
    n, p, ru, rt = 10, 4, 5, 3
    A = jnp.asarray(rng.normal(size=(ru, p)))
    C = jnp.asarray(rng.normal(size=(rt, 3 * p)))

    def res(y, C=C):
        per_frame = jnp.tanh(y @ A.T) + 0.1 * y[:, :1] ** 2
        per_triple = jnp.concatenate([y[:-2], y[1:-1], y[2:]], -1) @ C.T + 0.5
        return per_frame, per_triple

    y = jnp.asarray(rng.normal(size=(n, p)))
    lam = 0.3
    r = res(y)
    op = lx.FunctionLinearOperator(lambda v: (jax.jvp(res, (y,), (v,))[1], jnp.sqrt(lam) * v),
                                   jax.ShapeDtypeStruct((n, p), y.dtype))
    J = jnp.concatenate([jax.jacfwd(lambda v: res(v)[0])(y).reshape(n * ru, n * p),
                         jax.jacfwd(lambda v: res(v)[1])(y).reshape((n - 2) * rt, n * p)], 0)
    rv = jnp.concatenate([r[0].ravel(), r[1].ravel()])
    dense = jnp.linalg.solve(J.T @ J + lam * jnp.eye(n * p), J.T @ rv)
    # read at another point: the triples' Jacobian is the same everywhere
    solver = TimeBandedNormal(linear_triples(lambda v: res(v)[1], y + 1.0))
    state = solver.init(op, {})
    x, _, _ = solver.compute(state, (r, jnp.zeros_like(y)), {})
    np.testing.assert_allclose(np.asarray(x).ravel(), np.asarray(dense), rtol=1e-9, atol=1e-11)
    wrong = TimeBandedNormal(linear_triples(lambda v: res(v, 2.0 * C)[1], y))
    x2, _, _ = wrong.compute(wrong.init(op, {}), (r, jnp.zeros_like(y)), {})
    assert np.abs(np.asarray(x2).ravel() - np.asarray(dense)).max() > 1e-3


def test_refinement_triples_are_linear(walk):
    """What ``solve`` relies on to read the triples' Jacobian once: the refinement's per-triple
    residuals (accelerations, the level from frame to frame) have the same Jacobian at two
    different points."""
    from gaitjax._continuous.refine import _data, _problem
    s = RefineSettings(pixel_sigma=1.0)
    n = walk.joints2d.shape[0]
    d = _data(walk.joints2d, np.ones((n, 14)), None, None, None, None, False)
    up, fwd = np.array([0.0, -1.0, 0.0]), np.tile([0.0, 0.0, -1.0], (n, 1))
    y0 = np.concatenate([walk.joints3d.reshape(n, -1), stance_height(walk.joints3d, up)[:, None]], -1)
    p = _problem(0, n - 2, n, d, walk.body, walk.camera, walk.fps, 1.0, up, fwd, 1.0, y0, s)   # padded
    jac = jax.jacfwd(lambda y: residuals(y, p)[1])
    y1 = y0 + np.random.default_rng(0).normal(scale=0.05, size=y0.shape)
    a, b = np.asarray(jac(jnp.asarray(y0))), np.asarray(jac(jnp.asarray(y1)))
    assert np.abs(a).max() > 0
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


def test_noise_free_truth_is_a_fixed_point(walk):
    """Exact 2-D points, exact lengths, accelerations weighted off: the truth has objective ~0
    and the fit stays on it."""
    res = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps,
                 RefineSettings(pixel_sigma=1.0, accel_scale=1e6, **PLAIN))
    assert res.objective_before < 1e-9
    assert np.abs(res.joints3d - walk.joints3d).max() < 1e-7
    assert res.max_length_residual_mm < 1e-5 and res.reprojection_rms_px < 1e-6


def test_noise_free_default_refinement_stays_within_millimetres(walk):
    """With every prior on (the defaults, sigma estimated), noise-free input stays a few mm from
    the truth: the priors are tempered on precise points."""
    res = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps,
                 head=walk.head, head2d=walk.head2d, head_R=_true_head_R(walk))
    assert mpjpe_mm(res.joints3d, walk.joints3d) < 5.0
    assert res.converged and res.unreliable_frames == []
    assert res.stop["reason"] == "converged" and res.stop["least_trusted_frames"] == []


def _true_head_R(walk):
    from gaitjax._perception.headpose import estimate_head_pose
    return estimate_head_pose(walk.head2d, walk.head, walk.camera).R


@pytest.fixture(scope="module")
def noisy():
    return synthetic_walk("front-right", frames=24, noise_px=3.0, seed=2)


def _depth_jitter(x, seed, scale=0.03):
    """Postures pushed along the camera rays (the discrete stage's error is mostly depth)."""
    rng = np.random.default_rng(seed)
    return x * (1.0 + rng.normal(0, scale / 5.0, x.shape[:2]))[..., None]


#: In float64 Levenberg-Marquardt crawls over this fixture's last 0.04 mm (3 px, 24 frames): at
#: the default 1e-5 its third round takes 358 steps; at 1e-4 all three take 113.
TOL64 = 1e-4


def test_refinement_recovers_from_noise_and_never_increases_its_objective(noisy):
    x0 = _depth_jitter(noisy.joints3d, 3, scale=0.1)
    res = refine(x0, noisy.joints2d, noisy.body, noisy.camera, noisy.fps, tol=TOL64)
    assert res.objective_after <= res.objective_before
    assert 2.0 < res.sigma_px < 4.0                      # estimated from the tracks
    before, after = mpjpe_mm(x0, noisy.joints3d), mpjpe_mm(res.joints3d, noisy.joints3d)
    assert after < 0.5 * before and after < 35.0
    assert res.max_length_residual_mm < 10.0


def test_outliers_cannot_pull_and_gaps_are_filled(noisy):
    """3 points thrown 60 px off at low confidence and a joint missing for 4 frames: the answer
    stays within 8 mm of the clean answer (Huber; confidence 0 = missing)."""
    x0 = _depth_jitter(noisy.joints3d, 4)
    clean = refine(x0, noisy.joints2d, noisy.body, noisy.camera, noisy.fps, pixel_sigma=3.0, tol=TOL64).joints3d
    uv = noisy.joints2d.copy()
    conf = np.ones(uv.shape[:2])
    for f, j in ((3, 5), (10, 12), (17, 6)):
        uv[f, j] += 60.0
        conf[f, j] = 0.3
    uv[8:12, JOINT_INDEX["LKN"]] = np.nan
    conf[8:12, JOINT_INDEX["LKN"]] = 0.0
    res = refine(x0, uv, noisy.body, noisy.camera, noisy.fps, pixel_sigma=3.0, confidence=conf, tol=TOL64)
    assert np.isfinite(res.joints3d).all()
    assert mpjpe_mm(res.joints3d, noisy.joints3d) < mpjpe_mm(clean, noisy.joints3d) + 8.0
    # Without the robust loss the same outliers pull harder.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)       # a least-squares fit to outliers is slow too
        naive = refine(x0, uv, noisy.body, noisy.camera, noisy.fps, pixel_sigma=3.0,
                       confidence=np.where(conf > 0, 1.0, 0.0), huber=1e6)
    assert mpjpe_mm(naive.joints3d, noisy.joints3d) > mpjpe_mm(res.joints3d, noisy.joints3d)


def test_a_frame_the_fit_rejects_is_named(noisy):
    uv = noisy.joints2d.copy()
    uv[7] += np.random.default_rng(0).normal(0, 80.0, uv[7].shape)
    res = refine(_depth_jitter(noisy.joints3d, 5), uv, noisy.body, noisy.camera, noisy.fps, pixel_sigma=3.0)
    assert 7 in res.unreliable_frames
    assert "unreliable_frames" in res.summary()
    worst = res.stop["least_trusted_frames"][0]
    assert worst["frame"] == 7 and worst["reprojection_sigma"] > 3.0 and worst["objective_share"] > 4 / 24


@pytest.mark.parametrize("n, window, overlap", [(5, 256, 32), (256, 256, 32), (257, 256, 32), (1000, 256, 32),
                                                (700, 100, 10)])
def test_windows_cover_the_sequence_with_their_overlap(n, window, overlap):
    ws = windows(n, window, overlap)
    assert ws[0][0] == 0 and ws[-1][1] == n
    assert all(b - a == min(window, n) for a, b in ws)
    assert all(a2 <= b1 - overlap for (_, b1), (a2, _) in zip(ws, ws[1:]))
    # blending a sequence cut into its windows gives it back
    x = np.random.default_rng(0).normal(size=(n, 3))
    np.testing.assert_allclose(blend([(a, b, x[a:b]) for a, b in ws], n, overlap), x, atol=1e-12)


def test_long_sequences_are_refined_in_windows():
    seq = synthetic_walk("front-right", frames=300, noise_px=1.0, seed=1)
    x0 = _depth_jitter(seq.joints3d, 6, scale=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = refine(x0, seq.joints2d, seq.body, seq.camera, seq.fps, max_steps=20, rounds=1, window=128, overlap=16)
    assert res.joints3d.shape == (300, 14, 3) and np.isfinite(res.joints3d).all()
    assert mpjpe_mm(res.joints3d, seq.joints3d) < mpjpe_mm(x0, seq.joints3d)


def test_not_converging_warns_and_strict_raises(walk):
    """Two steps from a start 3 cm off in depth cannot converge: a warning (an error with strict)
    that says why, and the result's stop block: out of steps, still descending, what dominates."""
    x0 = _depth_jitter(walk.joints3d, 7)
    with pytest.warns(RuntimeWarning, match=r"without converging.*\(2 of 2 steps .*falling by"):
        res = refine(x0, walk.joints2d, walk.body, walk.camera, walk.fps, max_steps=2, rounds=1)
    assert not res.converged and res.objective_after <= res.objective_before
    stop = json.loads(json.dumps(res.summary()))["stop"]
    assert stop["reason"] == "max_steps" and not stop["converged"] and stop["mean_step_decrease"] > 0
    assert stop["dominant"] == max(stop["shares"], key=stop["shares"].get)
    with pytest.raises(RefineError, match="without converging"):
        refine(x0, walk.joints2d, walk.body, walk.camera, walk.fps, max_steps=2, rounds=1, strict=True)


@pytest.mark.parametrize("kw", [{"pixel_sigma": 0.0}, {"pixel_sigma": -2.0}, {"pixel_sigma": float("nan")},
                                {"huber": 0.0}, {"bone_sigma": -1.0}, {"max_steps": 0}, {"rounds": 0},
                                {"floor_sigma": 0.0}, {"window": 64, "overlap": 40}])
def test_bad_settings_are_input_errors(walk, kw):
    with pytest.raises(InputError):
        refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, **kw)


def test_bad_inputs_are_input_errors(walk):
    with pytest.raises(InputError, match="joints2d"):
        refine(walk.joints3d, walk.joints2d[:, :5], walk.body, walk.camera, walk.fps)
    behind = walk.joints3d.copy()
    behind[3, 4, 2] = -1.0
    with pytest.raises(InputError, match="frame 3, joint LEB"):
        refine(behind, walk.joints2d, walk.body, walk.camera, walk.fps)
    conf = np.ones(walk.joints2d.shape[:2])
    conf[2, 3] = 1.5
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, confidence=conf)


@pytest.mark.parametrize("argv", [["--pixel-sigma", "0"], ["--pixel-sigma", "-1"], ["--soft", "0"],
                                  ["--soft", "-0.5"], ["--soft", "nan"]])
def test_cli_bad_options_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--frames", "5", "--quiet", *argv])
    assert exc.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_cli_demo_refines_by_default_and_soft_json(tmp_path, capsys):
    rc = main(["demo", "--frames", "8", "--view", "front-right", "--solver", "dp", "--soft", "1.0",
               "--json", "--quiet", "--out", str(tmp_path / "out")])
    assert rc == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["refine"]) >= {"sigma_px", "objective_before", "objective_after", "iterations",
                                     "unreliable_frames", "max_length_residual_mm", "reprojection_rms_px", "stop"}
    assert result["refine"]["stop"]["reason"] in ("converged", "max_steps", "stalled")
    assert result["refine"]["objective_after"] <= result["refine"]["objective_before"]
    # the noise-free synthetic walker holds to its walking knowledge in every frame
    assert result["refine"]["knowledge"] == {"within": 3.0, "frames": 0, "by_item": {}, "per_frame": [[]] * 8}
    for name in ("discrete", "refined"):
        assert set(result[name]) >= {"mpjpe_mm", "rootrel_mpjpe_mm", "pa_mpjpe_mm", "root_error_mm", "budget"}
    assert result["refined"]["mpjpe_mm"] < 5.0                      # noise-free synthetic walker
    p = np.asarray(result["label_probability"])
    assert p.shape == (8, 13) and np.all(p >= -1e-12) and np.all(p <= 1 + 1e-9)
    # Noise-free: the soft value at a small temperature is at most the exact optimum.
    assert result["soft_value"] <= result["exact"]["cost"] + 1e-9
    saved = npz_arrays(tmp_path / "out" / "joints3d.npz")
    assert saved["joints3d_discrete"].shape == (8, 14, 3)
    rc = main(["demo", "--frames", "8", "--view", "front-right", "--solver", "dp", "--no-refine", "--json",
               "--quiet", "--out", str(tmp_path / "plain")])
    result = json.loads(capsys.readouterr().out)
    assert "refine" not in result and "refined" not in result


def test_residual_function_is_what_the_solver_sees(walk):
    """The residual function's two blocks have the banded layout TimeBandedNormal assumes: a
    change of frame n moves per-frame rows of frame n only, and per-triple rows n-2..n only."""
    from gaitjax._continuous.refine import _data, _problem
    s = RefineSettings(pixel_sigma=1.0)
    n = walk.joints2d.shape[0]
    d = _data(walk.joints2d, np.ones((n, 14)), None, None, None, None, False)
    up, fwd = np.array([0.0, -1.0, 0.0]), np.tile([0.0, 0.0, -1.0], (n, 1))
    level = stance_height(walk.joints3d, up)[:, None]                    # the floor's level column
    y0 = np.concatenate([walk.joints3d.reshape(n, -1), level], -1)
    p = _problem(0, n, n, d, walk.body, walk.camera, walk.fps, 1.0, up, fwd, 1.0, y0, s)
    jf = jax.jacfwd(lambda y: residuals(y, p)[0])(jnp.asarray(y0))       # [N, Ru, N, P]
    jt = jax.jacfwd(lambda y: residuals(y, p)[1])(jnp.asarray(y0))       # [N-2, Rt, N, P]
    touched_f = np.abs(np.asarray(jf)).sum((1, 3)) > 0                   # [row frame, unknown frame]
    touched_t = np.abs(np.asarray(jt)).sum((1, 3)) > 0
    assert not (touched_f & ~np.eye(n, dtype=bool)).any()
    band = np.zeros((n - 2, n), bool)
    for t in range(n - 2):
        band[t, t:t + 3] = True
    assert not (touched_t & ~band).any()


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_floor_holds_on_real_walks_and_sees_a_stance_ankle_moved_in_depth(walk_name):
    """The floor under the stance foot, as the fit sees it: seen head-on from 5 m, the lower
    ankle's height along the walker frame's up stays within 2.5 tolerances of its median on every
    real walk (the floor rows of ``residuals``, level = that median); the stance ankle pushed 0.25 m
    deeper along its own ray (the same pixel, so reprojection cannot tell) drops by about 55 mm
    and leaves the floor by more than 3 tolerances."""
    import pathlib
    from gaitjax._continuous.refine import _data, _problem
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._data.mocap import mocap_sequence
    from gaitjax._model.walker_priors import N_RESIDUALS
    from gaitjax._perception.walker_frame import frame_from_posture
    path = pathlib.Path(__file__).parent / "data" / "cmu" / f"{walk_name}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10, frames=60)
    seq, _ = mocap_sequence(bvh, "front", distance=5.0, height=1.2, focal_px=1000.0)
    x, n = seq.joints3d, seq.joints3d.shape[0]
    up, fwd = frame_from_posture(x)
    s = RefineSettings(pixel_sigma=1.0)
    d = _data(seq.joints2d, np.ones((n, 14)), None, None, None, None, False)
    column = 28 + len(HELD) + N_RESIDUALS                                # the floor's row of a frame

    def floor_rows(pos):
        level = np.full((n, 1), np.median(stance_height(x, up)))
        y = np.concatenate([pos.reshape(n, -1), level], -1)
        p = _problem(0, n, n, d, seq.body, seq.camera, 30.0, 1.0, up, fwd, 1.0, y, s)
        return np.asarray(residuals(jnp.asarray(y), p)[0])[:, column]

    r = floor_rows(x)
    assert np.abs(r).max() <= 2.5
    heights = x[:, [JOINT_INDEX["RAK"], JOINT_INDEX["LAK"]]] @ up
    stance = np.array([JOINT_INDEX["RAK"], JOINT_INDEX["LAK"]])[np.argmin(heights, 1)]
    moved = x.copy()
    moved[np.arange(n), stance] *= (x[np.arange(n), stance, 2] + 0.25)[:, None] / x[np.arange(n), stance, 2:3]
    assert np.all(r - floor_rows(moved) > 3.0)


# Not about convergence: with the head, this 12-frame walk once ended its 300 steps a hair from
# the stopping test (the next step 3e-8 % lower, a joint 0.07 mm; now "settled", counted as converged).
@pytest.mark.filterwarnings("ignore:refinement stopped without converging:RuntimeWarning")
@pytest.mark.parametrize("head", [True, False])
def test_interpret_compiles_the_refinement_before_the_search(monkeypatch, head):
    """Without a persistent compilation cache (as under pytest), ``interpret`` compiles every
    program its refinement will run (``compile_ahead``) before the search, while the heap is
    small: the refinement then compiles nothing of its own."""
    from gaitjax import Observations, Settings, interpret

    seq = synthetic_walk("front-right", frames=12, noise_px=1.0, seed=2)
    calls, ahead = [], [False]
    real_program, real_ahead = refine_module._program, refine_module.compile_ahead

    def program(args):
        calls.append(("ahead" if ahead[0] else "refine", refine_module._key(*args)))
        return real_program(args)

    def compile_ahead(*a, **kw):
        ahead[0] = True
        try:
            return real_ahead(*a, **kw)
        finally:
            ahead[0] = False

    monkeypatch.setattr(refine_module, "_persistent_cache", lambda: False)   # as under pytest
    monkeypatch.setattr(refine_module, "_PROGRAMS", {})      # nothing compiled by earlier tests
    monkeypatch.setattr(refine_module, "_program", program)
    monkeypatch.setattr("gaitjax._pipeline.compile_ahead", compile_ahead)
    # 300 steps: in float64 (these tests) this walk took more than 100 steps since the upper arms'
    # prior widened to 6 degrees; this test is about what is compiled when
    settings = Settings(refine=RefineSettings(head=head, rounds=1, max_steps=300))
    interp = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head, settings)
    assert interp.refined is not None and "refine_compile_s" in interp.timings
    kinds = [k for k, _ in calls]
    assert kinds[0] == "ahead" and "refine" in kinds and kinds.index("refine") > max(
        i for i, k in enumerate(kinds) if k == "ahead")
    assert {key for k, key in calls if k == "refine"} <= {key for k, key in calls if k == "ahead"}


def test_with_a_persistent_cache_nothing_is_compiled_ahead(monkeypatch, walk):
    """With the cache the refinement loads its programs from it; loading them ahead would hold
    them through the search."""
    monkeypatch.setattr(refine_module, "_persistent_cache", lambda: True)
    monkeypatch.setattr(refine_module, "_program", lambda args: pytest.fail("compiled ahead"))
    assert refine_module.compile_ahead(len(walk.joints3d), walk.body, walk.camera, walk.fps) == 0
