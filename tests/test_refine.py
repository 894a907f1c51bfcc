"""Continuous refinement: fixed points, monotonicity, long sequences, bad input, CLI."""

import json
import warnings

import numpy as np
import pytest

from gaitjax import Camera, InputError, synthetic_walk
from gaitjax._body import SEGMENTS
from gaitjax._cli import main
from gaitjax._refine import RefineError, refine

A = np.array([s[0] for s in SEGMENTS])
B = np.array([s[1] for s in SEGMENTS])


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk("front-right", frames=12, noise_px=0.0)


def objective_np(x, body, fps, w, sigma=0.001, rigid=0.003, root_z=None, root_sigma=0.02):
    """Independent float64 numpy objective (depth-only refinement)."""
    sig = np.full(17, sigma)
    sig[13:] = rigid
    ab = x[:, B] - x[:, A]
    length = ((np.linalg.norm(ab, axis=-1) - body.lengths) / sig) ** 2
    cr = np.cross(ab[:-1], ab[1:])
    smooth = w * ((cr[1:] - cr[:-1]) * fps * fps) ** 2
    root = 0.0 if root_z is None else (((x[:, 0, 2] - root_z) / root_sigma) ** 2).sum()
    return length.sum() + smooth.sum() + root


def test_noise_free_truth_is_a_fixed_point(walk):
    res = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, smooth_weight=0.0)
    assert res.objective_before < 1e-12
    assert np.abs(res.joints3d - walk.joints3d).max() < 1e-9
    assert res.max_length_residual_mm < 1e-6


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
                                {"smooth_weight": float("nan")}, {"max_steps": 0}])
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
