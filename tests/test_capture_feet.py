"""A motion capture's feet: the BVH's toes and virtual heels (``bvh_joints.foot_points``), and
``evaluate --export-openpose`` writing them with the capture's foot lengths."""

import json
import pathlib

import numpy as np

from gaitjax._data.openpose import read_openpose
from gaitjax._model.body import FOOT_POINTS, JOINT_INDEX as J
from gaitjax.cli import main

CMU_DIR = pathlib.Path(__file__).parent / "data" / "cmu"


def test_a_capture_s_feet_are_its_toes_and_a_heel_rigid_in_the_foot():
    """CMU's toe is the foot chain's end site (forward kinematics by hand), the virtual heel keeps
    its distance from the ankle and from the toe in every frame, lies on the sole's side (below
    the ankle at stance, in the median: at push-off the heel rises), and the ankle angle stays in
    a walking range."""
    from gaitjax._data.bvh import forward_kinematics, parse_bvh
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._gait.angles import joint_angles
    path = CMU_DIR / "07_03.bvh"
    b = load_bvh_joints(path, fps=30, frames=60)
    assert b.feet is not None and b.feet.shape == (60, 4, 3)
    raw = parse_bvh(path)
    pos, _ = forward_kinematics(raw)
    idx = np.round(b.source_frames).astype(int)
    np.testing.assert_allclose(b.feet[:, 1], 0.01 * pos[idx, raw.names.index("rFoot_End")], atol=1e-12)
    ak = b.joints[:, J["RAK"]]
    for a, c in ((b.feet[:, 0], ak), (b.feet[:, 0], b.feet[:, 1])):
        d = np.linalg.norm(a - c, axis=-1)
        assert d.max() - d.min() < 1e-9
    up = b.up_axis
    low = (b.feet[:, 1] @ up) <= np.quantile(b.feet[:, 1] @ up, 0.3)
    assert np.median((b.feet[low, 0] - ak[low]) @ up) < -0.02          # the sole's side
    feet = {k: b.feet[:, i] for i, k in enumerate(FOOT_POINTS)}
    ang = joint_angles(b.joints, np.tile([1.0, 0.0, 0.0], (60, 1)), feet)
    assert -40 < ang["ankle_angle_r"].min() and ang["ankle_angle_r"].max() < 40
    # the preset's map given as a mapping is the same skeleton: the same feet; another map has none
    from gaitjax._data.bvh_joints import CMU_DAZ
    np.testing.assert_array_equal(load_bvh_joints(path, dict(CMU_DAZ), fps=30, frames=60).feet, b.feet)
    other = dict(CMU_DAZ, RWR="rIndex1")
    assert load_bvh_joints(path, other, fps=30, frames=60).feet is None


def test_evaluate_exports_the_feet_and_their_lengths(tmp_path, capsys):
    argv = ["evaluate", str(CMU_DIR / "07_03.bvh"), "--frames", "4", "--solver", "dp", "--no-refine", "--quiet",
            "--json", "--out", str(tmp_path / "eval"), "--export-openpose", str(tmp_path / "export")]
    capsys.readouterr()
    assert main(argv) == 0, capsys.readouterr().err
    cmd = json.loads(capsys.readouterr().out)["reconstruct_command"].split()
    lengths = [float(v) for v in cmd[cmd.index("--foot-lengths") + 1:][:3]]
    assert 0.03 < lengths[0] < lengths[1] < lengths[2] < 0.3
    kp = read_openpose(tmp_path / "export" / "keypoints")
    assert np.isfinite(kp.feet2d).all()
