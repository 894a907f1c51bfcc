"""Continuous refinement: fixed points, monotonicity, long sequences, bad input, CLI."""

import json
import warnings

import numpy as np
import pytest

from gaitjax import Camera, InputError, synthetic_walk
from gaitjax._model.body import JOINTS, SEGMENTS
from gaitjax.cli import main
from gaitjax._continuous.refine import RefineError, refine

A = np.array([s[0] for s in SEGMENTS])
B = np.array([s[1] for s in SEGMENTS])


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk("front-right", frames=12, noise_px=0.0)


NAMES = [f"{JOINTS[a]}-{JOINTS[b]}" for a, b in SEGMENTS]


def objective_np(x, body, fps, w, sigma=0.001, rigid=0.003, root_z=None, root_sigma=0.1, root_accel=5.0):
    """Independent float64 numpy objective (depth-only refinement)."""
    sig = np.full(17, sigma)
    sig[[NAMES.index("RSH-PEL"), NAMES.index("LSH-PEL"), NAMES.index("RSH-LSH")]] = rigid   # soft torso
    ab = x[:, B] - x[:, A]
    length = ((np.linalg.norm(ab, axis=-1) - body.lengths) / sig) ** 2
    cr = np.cross(ab[:-1], ab[1:])
    smooth = w * ((cr[1:] - cr[:-1]) * fps * fps) ** 2
    root = 0.0 if root_z is None else (((x[:, 0, 2] - root_z) / root_sigma) ** 2).sum()
    acc = x[2:, 0] - 2 * x[1:-1, 0] + x[:-2, 0]
    root_smooth = 0.0 if root_accel is None else ((acc * fps * fps / root_accel) ** 2).sum()
    # Default body: PEL midway between the hips.
    J = {n: i for i, n in enumerate(JOINTS)}
    line = (((x[:, J["PEL"]] - 0.5 * (x[:, J["RHP"]] + x[:, J["LHP"]])) / sigma) ** 2).sum()
    return length.sum() + smooth.sum() + root + root_smooth + line


def test_noise_free_truth_is_a_fixed_point(walk):
    # Without the two smoothness priors (angular and root acceleration) the truth is exact.
    res = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, smooth_weight=0.0,
                 root_accel_sigma=None)
    assert res.objective_before < 1e-12
    assert np.abs(res.joints3d - walk.joints3d).max() < 1e-9
    assert res.max_length_residual_mm < 1e-6
    # The root-acceleration prior alone (default tolerance) barely moves the true walk, whose
    # neck accelerates by up to 2.7 m/s^2.
    res = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, smooth_weight=0.0, move_2d=True)
    assert res.objective_before > 0 and res.objective_after <= res.objective_before
    assert np.linalg.norm(res.joints3d - walk.joints3d, axis=-1).mean() < 2e-3
    assert res.max_length_residual_mm < 0.5


def test_objective_before_matches_independent_computation(walk):
    rng = np.random.default_rng(1)
    x0 = walk.joints3d * (1.0 + rng.normal(0, 0.002, walk.joints3d.shape[:2]))[..., None]
    res = refine(x0, walk.joints2d, walk.body, walk.camera, walk.fps, smooth_weight=0.2)
    ref = objective_np(x0, walk.body, walk.fps, 0.2, root_z=x0[:, 0, 2])
    assert res.objective_before == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("seed, move_2d", [(0, False), (1, True), (2, True)])
def test_refinement_never_increases_its_objective(walk, seed, move_2d):
    rng = np.random.default_rng(seed)
    # Joints slid along their rays by up to a few cm: lengths broken, the truth nearby.
    x0 = walk.joints3d * (1.0 + rng.normal(0, 0.004, walk.joints3d.shape[:2]))[..., None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = refine(x0, walk.joints2d, walk.body, walk.camera, walk.fps, move_2d=move_2d, pixel_noise=1.0)
    assert res.objective_after <= res.objective_before
    if res.accepted:
        assert res.objective_after < 0.5 * res.objective_before
        # Closer to the truth than the start.
        err0 = np.linalg.norm(x0 - walk.joints3d, axis=-1).mean()
        err1 = np.linalg.norm(res.joints3d - walk.joints3d, axis=-1).mean()
        assert err1 < err0
    else:
        np.testing.assert_array_equal(res.joints3d, x0)


def test_lengths_hold_under_noise_from_the_true_depths():
    """Noisy rays (1 px), starting at the true depths: every segment, the pelvis RHP-LHP included
    (a degenerate triangle with PEL-RHP and PEL-LHP, whose length alone barely resists folding
    the pelvis), ends within 5 mm of its length, and within 3 cm of the truth on average."""
    seq = synthetic_walk("front-right", frames=12, noise_px=1.0, seed=0)
    res = refine(seq.joints3d, seq.joints2d, seq.body, seq.camera, seq.fps, move_2d=True, pixel_noise=1.0)
    assert res.accepted
    assert res.max_length_residual_mm < 5.0
    assert res.residuals_after["collinear_mm"]["max"] < 5.0
    assert np.linalg.norm(res.joints3d - seq.joints3d, axis=-1).mean() < 0.03


def test_root_smoothness_averages_a_noisy_root_depth():
    """The root's start (the head-pose neck) jitters in depth by 5 cm: the root-acceleration term
    pulls it back towards the smooth true track; without the term it stays put."""
    seq = synthetic_walk("front-right", frames=12, noise_px=0.0)
    rng = np.random.default_rng(5)
    x0 = seq.joints3d * (1.0 + 0.05 * rng.standard_normal(12) / seq.joints3d[:, 0, 2])[:, None, None]
    err0 = np.abs(x0[:, 0, 2] - seq.joints3d[:, 0, 2]).mean()
    errs = {}
    for accel in (None, 5.0):
        res = refine(x0, seq.joints2d, seq.body, seq.camera, seq.fps, move_2d=True, root_accel_sigma=accel)
        assert res.accepted
        errs[accel] = np.abs(res.joints3d[:, 0, 2] - seq.joints3d[:, 0, 2]).mean()
    assert errs[5.0] < 0.5 * err0
    assert errs[5.0] < 0.7 * errs[None]


def test_non_convergence_keeps_the_start_and_warns_or_raises(walk):
    rng = np.random.default_rng(3)
    x0 = walk.joints3d * (1.0 + rng.normal(0, 0.01, walk.joints3d.shape[:2]))[..., None]
    with pytest.warns(RuntimeWarning, match="did not converge"):
        res = refine(x0, walk.joints2d, walk.body, walk.camera, walk.fps, max_steps=1)
    assert not res.converged and not res.accepted and res.result
    np.testing.assert_array_equal(res.joints3d, x0)
    assert res.objective_after == res.objective_before
    with pytest.raises(RefineError, match="did not converge"):
        refine(x0, walk.joints2d, walk.body, walk.camera, walk.fps, max_steps=1, strict=True)


def test_thousand_frames_fit_in_memory():
    seq = synthetic_walk("front", frames=1000, noise_px=0.0)
    rng = np.random.default_rng(0)
    x0 = seq.joints3d * (1.0 + rng.normal(0, 0.002, seq.joints3d.shape[:2]))[..., None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = refine(x0, seq.joints2d, seq.body, seq.camera, seq.fps, move_2d=True, max_steps=3, cg_steps=10)
    assert res.joints3d.shape == (1000, 14, 3)
    assert res.objective_after <= res.objective_before
    assert 1 <= res.iterations <= 3


@pytest.mark.parametrize("kw", [{"smooth_weight": -1.0}, {"length_sigma": 0.0}, {"pixel_noise": -2.0},
                                {"smooth_weight": float("nan")}, {"max_steps": 0}, {"root_accel_sigma": 0.0},
                                {"root_sigma": -1.0}])
def test_bad_weights_are_input_errors(walk, kw):
    with pytest.raises(InputError):
        refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, **kw)


def test_bad_shapes_are_input_errors(walk):
    with pytest.raises(InputError, match="joints2d"):
        refine(walk.joints3d, walk.joints2d[:, :5], walk.body, walk.camera, walk.fps)
    behind = walk.joints3d.copy()
    behind[3, 4, 2] = -1.0
    with pytest.raises(InputError, match="frame 3, joint LEB"):
        refine(behind, walk.joints2d, walk.body, walk.camera, walk.fps)


@pytest.mark.parametrize("argv", [["--refine", "--refine-weight", "-1"], ["--soft", "0"], ["--soft", "-0.5"],
                                  ["--soft", "nan"]])
def test_cli_bad_options_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--frames", "5", "--quiet", *argv])
    assert exc.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_cli_demo_refine_and_soft_json(tmp_path, capsys):
    rc = main(["demo", "--frames", "6", "--view", "front-right", "--solver", "dp", "--refine", "--soft", "1.0",
               "--json", "--quiet", "--out", str(tmp_path / "out")])
    assert rc == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["refine"]) >= {"objective_before", "objective_after", "iterations", "max_length_residual_mm"}
    assert result["refine"]["objective_after"] <= result["refine"]["objective_before"]
    assert "mpjpe_refined_mm" in result and "soft_value" in result
    p = np.asarray(result["label_probability"])
    assert p.shape == (6, 13) and np.all(p >= -1e-12) and np.all(p <= 1 + 1e-9)
    # Noise-free: the soft value at a small temperature is at most the exact optimum.
    assert result["soft_value"] <= result["exact"]["cost"] + 1e-9
    saved = np.load(tmp_path / "out" / "joints3d.npz")
    assert saved["joints3d_refined"].shape == (6, 14, 3)
