"""Motion capture -> virtual camera: walking direction, views, rigid head, lengths, noise."""

import dataclasses
import pathlib

import numpy as np
import pytest

from gaitjax._model.body import JOINT_INDEX as J
from gaitjax._model.body import SEGMENT_NAMES, segment_vectors
from gaitjax._data.bvh_joints import load_bvh_joints
from gaitjax._errors import InputError
from gaitjax._data.mocap import head_attachment, mocap_sequence, segment_length_spread
from gaitjax._model.frames import world_to_walker as walking_frame
from gaitjax._data.walker import VIEWS, synthetic_walk

CMU = pathlib.Path(__file__).parent / "data" / "07_03_short.bvh"


@pytest.fixture(scope="module")
def capture():
    return load_bvh_joints(CMU, fps=30, start_frame=10, frames=20)


def rot_y(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def travel_in_camera(joints3d):
    t = joints3d[-1, J["PEL"]] - joints3d[0, J["PEL"]]
    return t / np.linalg.norm(t)


@pytest.mark.parametrize("view", list(VIEWS))
def test_views_agree_with_the_synthetic_walker(capture, view):
    """The pelvis travels the same way through each view's camera as the synthetic walker's."""
    seq, _ = mocap_sequence(capture, view)
    walker = synthetic_walk(view, frames=20)
    assert travel_in_camera(seq.joints3d) @ travel_in_camera(walker.joints3d) > 0.97
    # and the subject's right side: in the side view the right shoulder is nearer the camera
    if view == "side":
        assert np.all(seq.joints3d[:, J["RSH"], 2] < seq.joints3d[:, J["LSH"], 2])
    if view == "front":
        assert np.all(seq.joints3d[:, J["RSH"], 0] < seq.joints3d[:, J["LSH"], 0])  # facing us


def test_result_does_not_depend_on_where_the_capture_walks(capture):
    """Turning the capture about the vertical and moving it on the floor changes nothing."""
    Q = rot_y(123.0)
    moved = dataclasses.replace(capture, joints=capture.joints @ Q.T + np.array([3.0, 0.0, -7.0]),
                                neck_rotation=Q @ capture.neck_rotation)
    a, _ = mocap_sequence(capture, "front-right", noise_px=0.5, seed=3)
    b, _ = mocap_sequence(moved, "front-right", noise_px=0.5, seed=3)
    np.testing.assert_allclose(b.joints3d, a.joints3d, atol=1e-9)
    np.testing.assert_allclose(b.head3d, a.head3d, atol=1e-9)
    np.testing.assert_allclose(b.joints2d, a.joints2d, atol=1e-6)


def test_z_up_capture_is_handled(capture):
    """A Z-up world (up axis +Z) gives the same camera-frame joints as the Y-up original."""
    P = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])       # Y-up -> Z-up
    z_up = dataclasses.replace(capture, joints=capture.joints @ P.T, neck_rotation=P @ capture.neck_rotation,
                               up_axis=np.array([0.0, 0.0, 1.0]))
    a, _ = mocap_sequence(capture, "side")
    b, _ = mocap_sequence(z_up, "side")
    np.testing.assert_allclose(b.joints3d, a.joints3d, atol=1e-9)


def test_walking_direction_is_the_pelvis_travel(capture):
    W = walking_frame(capture.joints, capture.up_axis)
    np.testing.assert_allclose(W @ W.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(W) == pytest.approx(1.0)
    t = capture.joints[-1, J["PEL"]] - capture.joints[0, J["PEL"]]
    t[1] = 0
    np.testing.assert_allclose(W[0], t / np.linalg.norm(t), atol=1e-12)
    np.testing.assert_allclose(W[1], [0, 1, 0])
    # standing still: the torso's facing is used instead (CMU 07_03 walks towards +Z)
    still = np.repeat(capture.joints[:1], 5, axis=0)
    assert walking_frame(still, capture.up_axis)[0] @ np.array([0, 0, 1.0]) > 0.9


def test_head_is_rigid_in_the_neck_frame_and_faces_forward(capture):
    seq, view = mocap_sequence(capture, "front-right")
    rel = seq.head3d - seq.joints3d[:, :1]
    np.testing.assert_allclose(rel[:, 0], 0.0, atol=1e-12)        # head's NCK is the joint
    # in the neck joint's own frame the head points do not move
    Rc = view.R                                                    # capture world -> camera
    local = np.einsum("fji,fpj->fpi", Rc @ capture.neck_rotation, rel)
    np.testing.assert_allclose(local, np.broadcast_to(local[:1], local.shape), atol=1e-12)
    C = head_attachment(capture.joints, capture.neck_rotation, capture.up_axis)
    np.testing.assert_allclose(local[0], seq.head.points @ C.T, atol=1e-12)
    # the nose is ahead of the neck along the walking direction, and above it
    walk_cam = Rc @ view.walking
    assert np.all((rel[:, 1] @ walk_cam) > 0.05)
    assert np.all(rel[:, 1, 1] < -0.1)                            # camera y is down


def test_projection_noise_and_lengths(capture):
    seq, _ = mocap_sequence(capture, "front", focal_px=800.0)
    np.testing.assert_allclose(seq.joints2d, seq.camera.project(seq.joints3d), atol=1e-9)
    assert seq.camera.fx == 800.0 and (seq.camera.cx, seq.camera.cy) == (640.0, 360.0)
    noisy, _ = mocap_sequence(capture, "front", focal_px=800.0, noise_px=2.0, seed=1)
    again, _ = mocap_sequence(capture, "front", focal_px=800.0, noise_px=2.0, seed=1)
    np.testing.assert_array_equal(noisy.joints2d, again.joints2d)
    d = (noisy.joints2d - seq.joints2d).ravel()
    assert 1.6 < d.std() < 2.4
    np.testing.assert_array_equal(noisy.head2d[:, 0], noisy.joints2d[:, 0])   # one neck detection
    # segment lengths: the mean over frames (rotation-invariant, so camera frame = world frame)
    L = np.linalg.norm(segment_vectors(seq.joints3d), axis=-1)
    np.testing.assert_allclose(seq.body.lengths, L.mean(0), rtol=1e-12)
    spread = segment_length_spread(capture.joints)
    assert set(spread) == set(SEGMENT_NAMES)
    assert spread["RSH-PEL"] > 0.005              # the CMU torso is not rigid (docs/design.md) ...
    assert max(spread.values()) < 0.03            # ... but nearly so
    assert spread["RHP-RKN"] < 1e-9 and spread["NCK-RSH"] < 1e-9   # bones and the shoulder girdle


def test_camera_distance_and_errors(capture):
    near, _ = mocap_sequence(capture, "side", distance=4.0, height=1.0)
    far, _ = mocap_sequence(capture, "side", distance=6.0, height=1.0)
    mid = lambda s: 0.5 * (s.joints3d[0, J["PEL"]] + s.joints3d[-1, J["PEL"]])  # noqa: E731
    assert mid(near)[2] == pytest.approx(4.0) and mid(far)[2] == pytest.approx(6.0)
    # camera at 1.0 m: the ground (y = 0 in the capture) is 1.0 m below the optical centre
    lowest_ankle = np.max(near.joints3d[:, [J["RAK"], J["LAK"]], 1])      # camera y is down
    assert 0.85 < lowest_ankle < 1.0
    with pytest.raises(InputError, match="distance must be a positive"):
        mocap_sequence(capture, "side", distance=0.0)
    with pytest.raises(InputError, match="behind the camera"):
        mocap_sequence(capture, "front", distance=0.3)
    with pytest.raises(InputError, match="unknown view"):
        mocap_sequence(capture, "above")
