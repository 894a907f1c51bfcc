"""Camera placements and walks that turn: yaw, height and pitch of the virtual cameras, the curved
synthetic walker, and the walker frame estimated over time on it."""

import numpy as np
import pytest

from gaitjax import InputError, WalkerParams, synthetic_walk
from gaitjax._data.walker import camera_pose
from gaitjax._model.body import JOINT_INDEX, segment_vectors
from gaitjax._perception.headpose import estimate_head_pose
from gaitjax._perception.walker_frame import frame_from_head, frame_from_posture


@pytest.mark.parametrize("yaw", [0.0, 40.0, 90.0, 135.0, 180.0])
@pytest.mark.parametrize("height, pitch", [(1.0, 0.0), (2.5, "aim"), (2.5, 20.0)])
def test_camera_pose_is_a_rotation_looking_where_asked(yaw, height, pitch):
    target = np.array([1.0, 0.9, -0.3])
    R, centre = camera_pose(yaw, target, 5.0, height, pitch)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert centre[1] == height
    x_cam = R @ (target - centre)
    if pitch == "aim":                          # the target on the optical axis
        np.testing.assert_allclose(x_cam[:2], 0.0, atol=1e-12)
    else:                                       # looking pitch degrees below the horizontal
        assert np.degrees(np.arcsin(-R[2, 1])) == pytest.approx(pitch)
    assert R[0, 1] == pytest.approx(0.0, abs=1e-12)          # no roll: the image x axis is level
    with pytest.raises(InputError, match="pitch"):
        camera_pose(yaw, target, 5.0, height, 85.0)


def test_a_turning_walker_keeps_its_body_and_turns():
    seq = synthetic_walk("side", frames=90, params=WalkerParams(turn_deg_s=30.0), distance=6.0)
    lengths = np.linalg.norm(segment_vectors(seq.joints3d), axis=-1)
    assert np.ptp(lengths, axis=0).max() < 1e-12                   # rigid body parts, exact lengths
    straight = synthetic_walk("side", frames=90, distance=6.0)
    rel = lambda x: x - x[:, JOINT_INDEX["PEL"]][:, None]           # noqa: E731
    # the posture in the body's own frame is the straight walk's: same pairwise distances
    d = lambda x: np.linalg.norm(rel(x)[:, :, None] - rel(x)[:, None], axis=-1)   # noqa: E731
    np.testing.assert_allclose(d(seq.joints3d), d(straight.joints3d), atol=1e-9)
    up, fwd = frame_from_posture(seq.joints3d)
    heading = np.degrees(np.unwrap(np.arctan2(fwd @ np.cross(up, [0.0, 0.0, 1.0]), fwd @ [0.0, 0.0, 1.0])))
    assert 70 < np.ptp(heading) < 95                               # 87 degrees turned over the 3 s


def test_the_walking_direction_is_estimated_over_time_on_a_curved_walk():
    """The walker frame follows a 90-degree turn frame by frame, from the posture and before any
    posture is known, from the head pose's track."""
    seq = synthetic_walk("side", frames=90, params=WalkerParams(turn_deg_s=30.0), distance=6.0)
    pel = seq.joints3d[:, JOINT_INDEX["PEL"]]
    for up, fwd in (frame_from_posture(seq.joints3d),
                    frame_from_head(*(lambda p: (p.neck, p.R))(estimate_head_pose(seq.head2d, seq.head, seq.camera)))):
        v = np.gradient(pel, axis=0)
        v -= (v @ up)[:, None] * up
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        err = np.degrees(np.arccos(np.clip(np.sum(fwd * v, 1), -1, 1)))
        assert np.median(err) < 4.0 and err.max() < 12.0           # the ends lag by a few degrees
        assert abs(up @ np.array([0.0, -1.0, 0.0])) > 0.999        # level ground, level camera


def test_evaluate_takes_yaw_camera_height_and_pitch(tmp_path, capsys):
    import json
    import pathlib
    from gaitjax.cli import main
    cmu = pathlib.Path(__file__).parent / "data" / "07_03_short.bvh"
    assert main(["evaluate", str(cmu), "--yaw", "135", "--camera-height", "2.5", "--pitch", "aim", "--frames", "4",
                 "--solver", "dp", "--no-refine", "--quiet", "--json", "--out", str(tmp_path / "e")]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["view"] == "135" and r["camera_height_m"] == 2.5 and r["pitch_deg"] == "aim"
    assert r["candidate_recall"] == 1.0
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", str(cmu), "--pitch", "95", "--quiet"])
    assert exc.value.code == 2


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_the_walking_direction_of_a_straight_real_walk_does_not_follow_the_steps_sway(walk_name):
    """Each step sways the pelvis sideways; the heading fitted over 4/3 s, with whole windows at
    the ends, stays within 6 degrees of the straight travel line on every frame of the real walks
    (the 31-frame window truncated at the ends swayed 8.5 degrees on 07_03), also at 120 fps."""
    import pathlib
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._perception.walker_frame import window_half
    path = pathlib.Path(__file__).parent / "data" / "cmu" / f"{walk_name}.bvh"
    for fps, frames in ((30.0, 60), (120.0, 220)):
        bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=fps, start_frame=10 * int(fps // 30), frames=frames)
        x = np.asarray(bvh.joints)
        up, fwd = frame_from_posture(x, half=window_half(fps))
        pel = x[:, JOINT_INDEX["PEL"]]
        line = pel[-1] - pel[0]
        line -= (line @ up) * up
        err = np.degrees(np.arccos(np.clip(fwd @ (line / np.linalg.norm(line)), -1, 1)))
        assert err.max() < 6.0, (fps, err.max())


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_neck_ahead_holds_on_real_walks_and_sees_both_shoulders_at_their_other_depth(walk_name):
    """The one-sided shoulder rule (``neck_ahead``) costs nothing on any frame of a real walk, nor
    for a neck at the shoulders' midpoint (OpenPose, COCO), and sees the pair of shoulders taken at
    their other depth head-on from 2.5 m (which keeps every length) on every frame, by 2-4 cm."""
    import pathlib
    from gaitjax import default_knowledge
    from gaitjax._candidates.candidate_set import knowledge_context
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._data.mocap import mocap_sequence
    from gaitjax._model.geometry import two_depths, unit
    path = pathlib.Path(__file__).parent / "data" / "cmu" / f"{walk_name}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10, frames=60)
    seq, _ = mocap_sequence(bvh, 0.0, distance=5.0, height=2.5, pitch_deg="aim")
    x = seq.joints3d
    rule = next(k for k in default_knowledge(rules="walker") if k.name == "neck_ahead")
    assert rule.mode == "penalty" and rule.unit == "m"
    ctx = knowledge_context(len(x), walker_frame=frame_from_posture(x)[:2])
    body, res = seq.body, np.zeros((len(x), 1, 13))
    assert np.all(rule.violation(x[:, None], res, body, ctx) == 0.0)
    mid = x.copy()
    mid[:, JOINT_INDEX["NCK"]] = 0.5 * (x[:, JOINT_INDEX["RSH"]] + x[:, JOINT_INDEX["LSH"]])
    assert np.all(rule.violation(mid[:, None], res, body, ctx) == 0.0)
    flipped = x.copy()
    for s in ("RSH", "LSH"):
        ray, neck = unit(x[:, JOINT_INDEX[s]]), x[:, JOINT_INDEX["NCK"]]
        near, far, _ = two_depths(ray, neck, np.linalg.norm(x[:, JOINT_INDEX[s]] - neck, axis=-1))
        depth = np.linalg.norm(x[:, JOINT_INDEX[s]], axis=-1)
        flipped[:, JOINT_INDEX[s]] = np.where(np.abs(depth - near) < np.abs(depth - far), far, near)[:, None] * ray
    v = rule.violation(flipped[:, None], res, body, ctx)[:, 0]
    assert np.all((v > 0.02) & (v < 0.04)), (v.min(), v.max())
    assert np.all(rule.violation(x[:, None], res, body, {}) == 0.0)
