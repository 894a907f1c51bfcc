"""The whole chain on the noise-free synthetic walker (docs/design.md, "Evaluation protocol")."""

import numpy as np
import pytest

from gaitjax import (InputError, NoCandidateError, Observations, RefineSettings, Settings, build_candidates,
                     default_knowledge, evaluate, interpret, synthetic_walk)
from gaitjax._candidates.knowledge import _rule1


def _run(view, frames, **settings):
    seq = synthetic_walk(view, frames=frames)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    interp = interpret(obs, seq.body, seq.camera, seq.head, Settings(**settings), truth=seq.joints3d)
    return seq, interp, evaluate(interp, seq.joints3d)


@pytest.mark.parametrize("view", ["front", "front-right"])
def test_default_demo_recovers_the_walk(view):
    """The issue's Done-when, on the demo's default settings (30 frames), with the A* cross-check."""
    seq, interp, m = _run(view, 30, solver="both")
    assert m["candidate_recall"] == 1.0
    assert m["gross_error_rate"] == 0.0
    assert m["mpjpe_mm"] <= 5.0
    assert abs(m["astar"]["cost"] - m["exact"]["cost"]) <= 1e-6 * m["exact"]["cost"]
    assert m["true_path_cost"] is not None and m["true_path_cost"] >= m["exact"]["cost"] * (1 - 1e-9)
    # The head pose is exact on noise-free data, so the root is too.
    np.testing.assert_allclose(interp.neck, seq.joints3d[:, 0], atol=1e-8)


def test_unmerged_truth_is_a_candidate_and_is_recovered_exactly():
    """Without merging, the true postures are candidates (1e-6 m); front-right's cheapest
    path is the true one, and it comes back to 1e-6 m."""
    seq, interp, m = _run("front-right", 9, merge_below=0.0)
    assert np.max(interp.candidates.truth["best_error"]) < 1e-6
    assert m["label_accuracy"] == 1.0
    assert np.abs(interp.joints3d - seq.joints3d).max() < 1e-6


@pytest.mark.parametrize("view", ["front", "front-right", "side"])
def test_truth_survives_every_filter(view):
    """Noise-free, 60 frames (more than a gait cycle): no filter ever removes the truth."""
    seq = synthetic_walk(view, frames=60)
    k = default_knowledge()
    cands = build_candidates(seq.camera.rays(seq.joints2d), seq.joints3d[:, 0], seq.body, k,
                             truth=seq.joints3d, forward=np.array([0.0, 0.0, 0.0]) + _facing(seq))
    assert cands.truth["tree_best_survives"].all()
    # Every filter reports what it removed; the counts add up.
    removed = sum(v for v in cands.report.values())
    np.testing.assert_array_equal(cands.tree_counts - removed, cands.counts)
    # And each hard filter's violation on the true postures is zero.
    for piece in k:
        if piece.mode == "filter":
            v = piece.violation(seq.joints3d, np.zeros((60, 13)), seq.body, {"forward": _facing(seq)})
            assert np.all(v == 0), piece.name


def _facing(seq):
    """The head's forward axis in the camera frame (head frame x)."""
    h = seq.head3d
    f = (h[:, 1] - h[:, 0])  # neck -> nose
    f = f - np.sum(f * _unit(h[:, 4] - h[:, 5]), -1, keepdims=True) * _unit(h[:, 4] - h[:, 5])
    up = _unit(seq.joints3d[:, 0] - seq.joints3d[:, 7])
    f = f - np.sum(f * up, -1, keepdims=True) * up
    return _unit(f.mean(0))


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_rule1_catches_both_arms_forward():
    seq = synthetic_walk("front", frames=1 + 2)
    pos = seq.joints3d[0].copy()
    # Swing both upper arms 30 degrees forward (towards the camera, -z) about the shoulders.
    for sh, eb, wr in ((1, 3, 5), (2, 4, 6)):
        for j in (eb, wr):
            d = pos[j] - pos[sh]
            pos[j] = pos[sh] + np.array([d[0], d[1] * np.cos(0.5), d[1] * np.sin(0.5)])
    assert _rule1(pos, None, seq.body, 10.0, {}) > 0
    assert _rule1(seq.joints3d[0], None, seq.body, 10.0, {}) == 0


def test_empty_frame_names_frame_and_filter():
    seq = synthetic_walk("front", frames=4)
    wrong = seq.body.as_dict()
    wrong["RSH-LSH"] *= 1.3
    from gaitjax import BodyModel
    with pytest.raises(NoCandidateError, match=r"frame 0: .*'rigid_torso'"):
        build_candidates(seq.camera.rays(seq.joints2d), seq.joints3d[:, 0], BodyModel.from_dict(wrong),
                         default_knowledge())


def test_noisy_walk_completes():
    seq = synthetic_walk("front-right", frames=12, noise_px=1.0, seed=3)
    # float64's Levenberg-Marquardt crawls here: 356 steps in three rounds at the default 1e-5
    interp = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head,
                       Settings(solver="dp", refine=RefineSettings(tol=1e-4)), truth=seq.joints3d)
    m = evaluate(interp, seq.joints3d)
    assert np.isfinite(m["mpjpe_mm"]) and 0 <= m["label_accuracy"] <= 1
    assert interp.refined.converged


@pytest.mark.parametrize("change, message", [
    (lambda j, h: (j[:, :13], h), "expected shape"),
    (lambda j, h: (j[:2], h[:2]), "at least 3 frames"),
    (lambda j, h: (np.where(np.arange(14)[None, :, None] == 5, np.nan, j), h), "joint RWR is missing in every frame"),
])
def test_observation_errors(change, message):
    seq = synthetic_walk("front", frames=5)
    j, h = change(seq.joints2d.copy(), seq.head2d.copy())
    with pytest.raises(InputError, match=message):
        Observations(j, h, 30.0)
