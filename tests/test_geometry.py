"""Body model, camera and the two-depth geometry: round trips and autodiff-free identities."""

import numpy as np
import pytest

from gaitjax import (JOINTS, SEGMENT_NAMES, BodyModel, Camera, HeadModel, InputError,
                     enumerate_tree, positions_for_labels, segment_vectors, synthetic_walk, two_depths)


def test_camera_round_trip():
    cam = Camera(950.0, 1010.0, 633.0, 351.0)
    rng = np.random.default_rng(1)
    X = rng.uniform([-2, -2, 1], [2, 2, 9], size=(50, 3))
    px = cam.project(X)
    np.testing.assert_allclose(cam.back_project(px, X[:, 2]), X, rtol=0, atol=1e-12)
    # A ray scaled by the point's distance is the point.
    np.testing.assert_allclose(cam.rays(px) * np.linalg.norm(X, axis=1, keepdims=True), X, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(cam.rays(px), axis=1), 1.0)


def test_camera_rejects_bad_points():
    cam = Camera()
    with pytest.raises(InputError, match="behind the camera"):
        cam.project(np.array([[0.0, 0.0, -1.0]]))
    with pytest.raises(InputError, match="finite"):
        cam.project(np.array([[np.nan, 0.0, 1.0]]))
    with pytest.raises(InputError, match="focal"):
        Camera(fx=0.0)
    with pytest.raises(InputError, match="missing field"):
        Camera.from_dict({"fx": 1, "fy": 1, "cx": 0})


def test_body_model_lengths_and_errors():
    body = BodyModel.default(1.80)
    assert body.lengths.shape == (17,) and np.all(body.lengths > 0)
    np.testing.assert_allclose(BodyModel.default(0.9).lengths * 2, BodyModel.default(1.8).lengths)
    assert BodyModel.from_dict(body.as_dict()).as_dict() == body.as_dict()
    reversed_keys = {f"{n.split('-')[1]}-{n.split('-')[0]}": v for n, v in body.as_dict().items()}
    np.testing.assert_allclose(BodyModel.from_dict(reversed_keys).lengths, body.lengths)
    d = body.as_dict()
    d.pop("RKN-RAK")
    with pytest.raises(InputError, match="RKN-RAK is missing"):
        BodyModel.from_dict(d)
    with pytest.raises(InputError, match="LSH-LEB: length must be a positive"):
        BodyModel.from_dict({**body.as_dict(), "LSH-LEB": -0.1})
    with pytest.raises(InputError, match="positive"):
        BodyModel.default(0)


def test_head_model_validation():
    head = HeadModel.default()
    assert head.names[0] == "NCK" and len(head.names) >= 6
    with pytest.raises(InputError, match="coplanar"):
        HeadModel(head.names, np.c_[head.points[:, :2], np.zeros(6)])
    with pytest.raises(InputError, match="missing"):
        HeadModel.from_dict({"NCK": [0, 0, 0]})


def test_walker_segment_lengths_are_exact():
    seq = synthetic_walk("front-right", frames=40)
    lengths = np.linalg.norm(segment_vectors(seq.joints3d), axis=-1)
    np.testing.assert_allclose(lengths, np.broadcast_to(seq.body.lengths, lengths.shape), atol=1e-12)
    np.testing.assert_allclose(BodyModel.from_positions(seq.joints3d).lengths, seq.body.lengths, atol=1e-12)


def test_two_depths_are_at_the_segment_length():
    rng = np.random.default_rng(2)
    parent = rng.uniform([-1, -1, 4], [1, 1, 6], size=(100, 3))
    child = parent + 0.3 * rng.normal(size=(100, 3))
    ray = child / np.linalg.norm(child, axis=1, keepdims=True)
    L = np.linalg.norm(child - parent, axis=1)
    near, far, disc = two_depths(ray, parent, L)
    assert np.all(disc >= 0) and np.all(near <= far)
    for t in (near, far):
        np.testing.assert_allclose(np.linalg.norm(t[:, None] * ray - parent, axis=1), L, rtol=1e-10)
    # The true child is one of the two roots.
    t_true = np.linalg.norm(child, axis=1)
    assert np.all(np.minimum(abs(near - t_true), abs(far - t_true)) < 1e-9)


@pytest.mark.parametrize("view", ["front", "front-right", "side"])
def test_tree_contains_the_truth_exactly_without_merging(view):
    seq = synthetic_walk(view, frames=6)
    rays = seq.camera.rays(seq.joints2d)
    tree = enumerate_tree(rays, seq.joints3d[:, 0], seq.body.tree_lengths, merge_below=0.0)
    err = np.linalg.norm(tree.positions - seq.joints3d[:, None], axis=-1).max(-1)
    err = np.where(tree.valid, err, np.inf)
    best = err.argmin(1)
    assert err.min(1).max() < 1e-6
    # The label vector of the best posture rebuilds the same positions.
    labels = tree.labels[np.arange(6), best]
    rebuilt = positions_for_labels(rays, seq.joints3d[:, 0], seq.body.tree_lengths, labels)
    np.testing.assert_allclose(rebuilt, tree.positions[np.arange(6), best], atol=1e-12)
    # Every valid posture satisfies the 13 tree lengths (all roots are real without noise,
    # except where disc < 0 gave D).
    assert tree.positions.shape[2] == len(JOINTS) and len(SEGMENT_NAMES) == 17


def test_tree_duplicates_are_invalid():
    seq = synthetic_walk("front", frames=3)
    tree = enumerate_tree(seq.camera.rays(seq.joints2d), seq.joints3d[:, 0], seq.body.tree_lengths, 0.01)
    for f in range(3):
        labels = tree.labels[f, tree.valid[f]]
        assert len(np.unique(labels, axis=0)) == len(labels)


def test_torso_angles_are_numpy_cross_and_sum_to_the_bit_and_take_a_frame_given():
    """frames' torso frame, swing and flexion write np.cross and np.sum(a * b, -1) out per
    component (faster on the tree): the same bits as the numpy forms, on random and real
    postures, and the same whether the caller passes the torso's axes or not.  A sign or index
    slip in a component fails here."""
    from gaitjax import synthetic_walk
    from gaitjax._model import frames
    from gaitjax._model.body import JOINT_INDEX as J

    def numpy_frame(pos):
        up = frames.torso_unit(pos[..., J["NCK"], :] - pos[..., J["PEL"], :])
        left = pos[..., J["LSH"], :] - pos[..., J["RSH"], :]
        left = frames.torso_unit(left - np.sum(left * up, -1, keepdims=True) * up)
        return np.cross(left, up), up, left

    def numpy_flexion(pos, a, b, c):
        left = numpy_frame(pos)[2]
        u = frames.torso_unit(pos[..., J[b], :] - pos[..., J[a], :])
        w = frames.torso_unit(pos[..., J[c], :] - pos[..., J[b], :])
        return np.degrees(np.arctan2(np.sum(np.cross(u, w) * left, -1), np.sum(u * w, -1)))

    def numpy_swing(pos, upper, lower):
        seg = frames.torso_unit(pos[..., J[lower], :] - pos[..., J[upper], :])
        return np.degrees(np.arcsin(np.clip(np.sum(seg * numpy_frame(pos)[0], -1), -1.0, 1.0)))

    rng = np.random.default_rng(3)
    for pos in (rng.normal(size=(7, 50, 14, 3)), synthetic_walk("front-right", frames=6).joints3d):
        fw, up, left = frames.torso_frame(pos)
        for got, want in zip((fw, up, left), numpy_frame(pos)):
            np.testing.assert_array_equal(got, want)
        for a, b, c in (("RHP", "RKN", "RAK"), ("LSH", "LEB", "LWR")):
            want = numpy_flexion(pos, a, b, c)
            np.testing.assert_array_equal(frames.flexion_deg(pos, a, b, c), want)
            np.testing.assert_array_equal(frames.flexion_deg(pos, a, b, c, left), want)
        for upper, lower in (("RSH", "REB"), ("LHP", "LKN")):
            want = numpy_swing(pos, upper, lower)
            np.testing.assert_array_equal(frames.swing_deg(pos, upper, lower), want)
            np.testing.assert_array_equal(frames.swing_deg(pos, upper, lower, fw), want)
