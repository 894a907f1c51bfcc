"""BVH loader: parsing, forward kinematics, resampling, units, joint maps, errors, real CMU data."""

import itertools
import json
import pathlib
import re
import warnings

import numpy as np
import pytest

from gaitjax._model.body import JOINTS, TREE_EDGES
from gaitjax._data.bvh import forward_kinematics, parse_bvh
from gaitjax._data.bvh_joints import CMU_DAZ, PRESETS, _slerp, load_bvh_joints, load_joint_map
from gaitjax._errors import InputError
from _extras import extra

DATA = pathlib.Path(__file__).parent / "data"
CMU = DATA / "07_03_short.bvh"


def rot(axis, deg):
    """Rotation about a coordinate axis by Rodrigues' formula (independent of the module)."""
    u = np.eye(3)["XYZ".index(axis)]
    a = np.deg2rad(deg)
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


# Tabs, several statements on a line, braces glued to names, a zero-channel joint.
TREE = """HIERARCHY
ROOT root
{\tOFFSET 0 0 0 CHANNELS 6 Xposition Yposition Zposition
  Zrotation Xrotation Yrotation
JOINT a { OFFSET\t0 10 0
 CHANNELS 3 Yrotation Xrotation Zrotation JOINT b
{ OFFSET 0 1 0 CHANNELS 3 Zrotation Yrotation Xrotation End Site { OFFSET 0 0 2 } }
JOINT c{OFFSET 5 0 0 CHANNELS 0 End Site{OFFSET 1 0 0}}}}
MOTION
Frames:\t2
Frame Time:\t0.0333333
0 0 0 0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 90 90 0 0 0 90
"""


def test_tokenised_header_and_hand_computed_fk():
    bvh = parse_bvh(TREE)
    assert bvh.names == ("root", "a", "b", "b_End", "c", "c_End")
    assert bvh.parents == (-1, 0, 1, 2, 1, 4)
    assert bvh.channels[1] == ("Yrotation", "Xrotation", "Zrotation") and bvh.channels[4] == ()
    assert bvh.motion.shape == (2, 12) and bvh.frame_time == pytest.approx(1 / 30, rel=1e-5)
    pos, R = forward_kinematics(bvh)
    rest = [(0, 0, 0), (0, 10, 0), (0, 11, 0), (0, 11, 2), (5, 10, 0), (6, 10, 0)]
    np.testing.assert_allclose(pos[0], rest, atol=1e-12)
    # Frame 1: root at (1,2,3) turned Rz(90); a = Ry(90) Rx(90) in listed order; b = Rx(90).
    moved = [(1, 2, 3), (-9, 2, 3), (-9, 3, 3), (-9, 1, 3), (-9, 2, -2), (-9, 2, -3)]
    np.testing.assert_allclose(pos[1], moved, atol=1e-12)
    Ra = rot("Z", 90) @ rot("Y", 90) @ rot("X", 90)
    np.testing.assert_allclose(R[1, 1], Ra, atol=1e-12)
    np.testing.assert_allclose(R[1, 2], Ra @ rot("X", 90), atol=1e-12)
    np.testing.assert_allclose(R[1, 3], R[1, 2], atol=1e-12)  # end site: its parent's frame


def one_joint(chans, values, offset="0 10 0", end="3 4 5"):
    return (f"HIERARCHY ROOT r {{ OFFSET 0 0 0 CHANNELS 0 JOINT j {{ OFFSET {offset}\n"
            f"CHANNELS {len(chans)} {' '.join(chans)} End Site {{ OFFSET {end} }} }} }}\n"
            f"MOTION\nFrames: 1\nFrame Time: 0.01\n{' '.join(map(str, values))}\n")


@pytest.mark.parametrize("order", list(itertools.permutations("XYZ")))
def test_every_rotation_order_is_intrinsic_in_listed_order(order):
    angles = (30.0, -50.0, 70.0)
    pos, R = forward_kinematics(parse_bvh(one_joint([a + "rotation" for a in order], angles)))
    expected = rot(order[0], angles[0]) @ rot(order[1], angles[1]) @ rot(order[2], angles[2])
    np.testing.assert_allclose(R[0, 1], expected, atol=1e-12)
    np.testing.assert_allclose(pos[0, 2], np.array([0, 10, 0]) + expected @ [3, 4, 5], atol=1e-12)


def test_position_channels_replace_the_offset():
    chans = ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    pos, _ = forward_kinematics(parse_bvh(one_joint(chans, [3, 0, 0, 90, 0, 0])))
    np.testing.assert_allclose(pos[0, 1], [3, 0, 0], atol=1e-12)  # not (0, 10, 0)
    np.testing.assert_allclose(pos[0, 2], [3 - 4, 3, 5], atol=1e-12)
    # A subset replaces only its own components.
    pos, _ = forward_kinematics(parse_bvh(one_joint(["Yposition"], [4], offset="1 10 1")))
    np.testing.assert_allclose(pos[0, 1], [1, 4, 1])


CLEAN = """HIERARCHY
ROOT hip
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT thigh
  {
    OFFSET 0 -10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.01
0 90 0 0 0 0 0 0 0
1 90 0 0 0 0 10 0 0
"""


def mutate(line, old, new, text=CLEAN):
    lines = text.split("\n")
    assert old in lines[line - 1]
    lines[line - 1] = lines[line - 1].replace(old, new)
    return "\n".join(lines)


@pytest.mark.parametrize("text, line, words", [
    (mutate(14, "}", ""), 16, "missing '}' closing joint 'hip'"),
    (mutate(15, "}", "}}"), 15, "expected 'MOTION', found '}'"),
    (mutate(8, "-10", "-1O"), 8, "'-1O'"),
    (mutate(5, "Zrotation", "Wrotation"), 5, "unknown channel 'Wrotation'"),
    (mutate(9, "CHANNELS 3", "CHANNELS 4"), 10, "unknown channel 'End'"),
    (mutate(19, " 0 0 0 0 0 0 0", " 0 0 x 0 0 0 0"), 19, "non-numeric value 'x'"),
    (mutate(20, " 10 0 0", " 10 0"), 20, "has 8 values, expected 9"),
    (mutate(20, "1 90 0 0", "1"), 20, "has 6 values, expected 9"),
    (mutate(17, "2", "3"), 21, "ends after 2 motion lines, 'Frames:' says 3"),
    (mutate(17, "2", "1"), 20, "beyond 'Frames: 1'"),
    (mutate(17, "2", "two"), 17, "Frames: must be a number"),
    (mutate(18, "0.01", "nan"), 18, "not finite"),
    (mutate(16, "MOTION", "ROOT x { OFFSET 0 0 0 }\nMOTION"), 16, "second ROOT"),
    (CLEAN[:CLEAN.index("End Site")], 9, "end of file: missing '}' closing joint 'thigh'"),
    (CLEAN[:CLEAN.index("Frame Time")], 17, "unexpected end of file, expected 'Frame'"),
])
def test_errors_name_file_and_line(text, line, words):
    with pytest.raises(InputError, match=re.escape(f"walk.bvh:{line}:") + ".*" + re.escape(words)):
        parse_bvh(text, source="walk.bvh")


def test_paths_and_unreadable_file(tmp_path):
    p = tmp_path / "x.bvh"
    p.write_text(CLEAN)
    assert parse_bvh(p).names == parse_bvh(str(p)).names == ("hip", "thigh", "thigh_End")
    p.write_text(mutate(20, " 10 0 0", " 10 0"))
    with pytest.raises(InputError, match=re.escape(f"{p}:20:")):
        parse_bvh(p)
    with pytest.raises(InputError, match="missing.bvh: cannot read"):
        parse_bvh(tmp_path / "missing.bvh")


def write_bvh(orders, offsets, parents, motion, frame_time):
    """A BVH writer for the round trip: one chain per parents list, 6-channel root."""
    def block(j, depth):
        pad, kind = "  " * depth, "ROOT" if j == 0 else "JOINT"
        pos = "Xposition Yposition Zposition " if j == 0 else ""
        chans = " ".join(a + "rotation" for a in orders[j])
        lines = [f"{pad}{kind} j{j}", pad + "{", f"{pad}  OFFSET {' '.join(map(repr, offsets[j]))}",
                 f"{pad}  CHANNELS {6 if j == 0 else 3} {pos}{chans}"]
        kids = [k for k, p in enumerate(parents) if p == j]
        for k in kids:
            lines += block(k, depth + 1)
        if not kids:
            lines += [f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 1 0", pad + "  }"]
        return lines + [pad + "}"]
    rows = [" ".join(repr(float(v)) for v in row) for row in motion]
    return "\n".join(["HIERARCHY", *block(0, 0), "MOTION", f"Frames: {len(motion)}",
                      f"Frame Time: {frame_time!r}", *rows]) + "\n"


def test_round_trip_reproduces_known_rotations():
    rng = np.random.default_rng(0)
    parents = [-1, 0, 1, 1, 3]
    orders = ["ZYX", "YXZ", "XZY", "ZXY", "XYZ"]
    offsets = rng.normal(size=(5, 3)).tolist()
    F = 7
    angles = rng.uniform(-180, 180, size=(F, 5, 3))
    root = rng.normal(size=(F, 3)) * 50
    motion = np.concatenate([root, angles.reshape(F, 15)], axis=1)
    bvh = parse_bvh(write_bvh(orders, offsets, parents, motion, 1 / 120))
    np.testing.assert_array_equal(bvh.motion, motion)
    pos, R = forward_kinematics(bvh)
    col = {j: bvh.names.index(f"j{j}") for j in range(5)}
    for f in range(F):
        gpos, grot = {}, {}
        for j, p in enumerate(parents):
            local = np.linalg.multi_dot([rot(a, d) for a, d in zip(orders[j], angles[f, j])])
            if p < 0:
                gpos[j], grot[j] = root[f], local
            else:
                gpos[j], grot[j] = gpos[p] + grot[p] @ offsets[j], grot[p] @ local
                # the local rotation is recovered from the global ones
                np.testing.assert_allclose(R[f, col[p]].T @ R[f, col[j]], local, atol=1e-12)
            np.testing.assert_allclose(pos[f, col[j]], gpos[j], atol=1e-10)
            np.testing.assert_allclose(R[f, col[j]], grot[j], atol=1e-12)


def test_slerp_of_random_rotations():
    rng = np.random.default_rng(1)
    R0, R1 = (np.linalg.qr(rng.normal(size=(2, 50, 3, 3)))[0] for _ in range(2))
    R0, R1 = R0 * np.linalg.det(R0)[..., None, None], R1 * np.linalg.det(R1)[..., None, None]
    np.testing.assert_allclose(_slerp(R0, R1, np.zeros(2)), R0, atol=1e-12)
    np.testing.assert_allclose(_slerp(R0, R1, np.ones(2)), R1, atol=1e-12)
    half = np.swapaxes(R0, -1, -2) @ _slerp(R0, R1, np.full(2, 0.5))
    np.testing.assert_allclose(half @ half, np.swapaxes(R0, -1, -2) @ R1, atol=1e-12)
    angle = np.arccos(np.clip((np.trace(half, axis1=-2, axis2=-1) - 1) / 2, -1, 1))
    assert np.all(angle <= np.pi / 2 + 1e-9)  # the shorter way round


def spinning(n=25, frame_time=1 / 120):
    """Root slides 10 units a frame in X while joint a turns 3 degrees a frame about Z."""
    rows = "\n".join(f"{10 * f} 0 0 0 {3 * f} 0" for f in range(n))
    return (f"HIERARCHY ROOT r {{ OFFSET 0 0 0 CHANNELS 4 Xposition Yposition Zposition Zrotation\n"
            f"JOINT a {{ OFFSET 0 10 0 CHANNELS 2 Zrotation Xrotation\n"
            f"End Site {{ OFFSET 0 10 0 }} }} }}\n"
            f"MOTION\nFrames: {n}\nFrame Time: {frame_time!r}\n{rows}\n")


SPIN_MAP = {**{g: "r" for g in JOINTS}, "NCK": "a_End", "PEL": "r", "RSH": "a"}


def test_resampling_by_interpolation_slerps_between_neighbours(tmp_path):
    path = tmp_path / "spin.bvh"
    path.write_text(spinning())
    out = load_bvh_joints(path, SPIN_MAP, units="m", fps=50)
    s = 1 + 2.4 * np.arange(len(out.source_frames))  # 120 -> 50 fps: every 2.4 frames
    np.testing.assert_allclose(out.source_frames, s)
    assert out.fps == 50 and len(s) == 10  # frames 1 .. 22.6 of 0 .. 24
    a = np.deg2rad(3 * s)
    np.testing.assert_allclose(out.joints[:, JOINTS.index("PEL")], np.c_[10 * s, 0 * s, 0 * s])
    np.testing.assert_allclose(out.joints[:, JOINTS.index("RSH")], np.c_[10 * s, 10 + 0 * s, 0 * s])
    neck = np.c_[10 * s - 10 * np.sin(a), 10 + 10 * np.cos(a), 0 * s]
    np.testing.assert_allclose(out.joints[:, JOINTS.index("NCK")], neck, atol=1e-12)
    np.testing.assert_allclose(out.neck_rotation, [rot("Z", 3 * x) for x in s], atol=1e-12)
    np.testing.assert_array_equal(out.up_axis, [0, 1, 0])
    with pytest.raises(InputError, match=r"11 frames requested .* 10 frames from frame 1 at 50"):
        load_bvh_joints(path, SPIN_MAP, fps=50, frames=11)


def test_units_and_options(tmp_path):
    path = tmp_path / "spin.bvh"
    path.write_text(spinning())
    m = load_bvh_joints(path, SPIN_MAP, units="m").joints
    for units, scale in [("cm", 0.01), ("mm", 0.001), ("in", 0.0254), (0.5, 0.5)]:
        np.testing.assert_allclose(load_bvh_joints(path, SPIN_MAP, units=units).joints, m * scale)
    out = load_bvh_joints(path, SPIN_MAP, start_frame=0, frames=3)
    np.testing.assert_array_equal(out.source_frames, [0, 1, 2])
    assert out.fps == pytest.approx(120)
    for bad in ["furlong", -1.0, 0, True]:
        with pytest.raises(InputError, match="units"):
            load_bvh_joints(path, SPIN_MAP, units=bad)
    with pytest.raises(InputError, match="fps"):
        load_bvh_joints(path, SPIN_MAP, fps=0)
    with pytest.raises(InputError, match="start_frame 25 out of range 0..24"):
        load_bvh_joints(path, SPIN_MAP, start_frame=25)


def test_joint_maps(tmp_path):
    assert PRESETS["cmu-daz"] is CMU_DAZ and set(CMU_DAZ) == set(JOINTS)
    p = tmp_path / "map.json"
    p.write_text(json.dumps(CMU_DAZ))
    assert load_joint_map(p) == CMU_DAZ
    no_lak = {k: v for k, v in CMU_DAZ.items() if k != "LAK"}
    for content, words in [("[1, 2]", "must be an object"),
                           (json.dumps(no_lak), "lacks LAK"),
                           (json.dumps({**CMU_DAZ, "HEAD": "h"}), "unknown gaitjax joint 'HEAD'"),
                           (json.dumps({**CMU_DAZ, "LAK": 3}), "LAK must be a string"),
                           ('{\n"NCK": "neck",\n}', ":3: invalid JSON")]:
        p.write_text(content)
        with pytest.raises(InputError, match=re.escape(str(p)) + ".*" + re.escape(words)):
            load_joint_map(p)
    p.write_text(json.dumps(CMU_DAZ))
    np.testing.assert_array_equal(load_bvh_joints(CMU, str(p), frames=2).joints,
                                  load_bvh_joints(CMU, frames=2).joints)
    with pytest.raises(InputError, match="sends RAK to 'rToe', which the file lacks"):
        load_bvh_joints(CMU, {**CMU_DAZ, "RAK": "rToe"})
    with pytest.raises(InputError, match="neither a preset"):
        load_bvh_joints(CMU, "mixamo")


def test_cmu_walk_every_fourth_frame_segment_lengths_and_speed():
    bvh = parse_bvh(CMU)
    assert bvh.motion.shape == (241, 132) and len(bvh.names) == 57
    out = load_bvh_joints(CMU, fps=30)
    assert out.joints.shape == (60, 14, 3) and out.fps == 30
    np.testing.assert_array_equal(out.source_frames, 1 + 4 * np.arange(60))
    pos, R = forward_kinematics(bvh)
    cols = [bvh.names.index(CMU_DAZ[g]) for g in JOINTS]
    np.testing.assert_array_equal(out.joints, pos[1::4][:60, cols] * 0.01)
    np.testing.assert_array_equal(out.neck_rotation, R[1::4][:60, bvh.names.index("neck")])
    np.testing.assert_allclose(out.neck_rotation @ np.swapaxes(out.neck_rotation, 1, 2),
                               np.broadcast_to(np.eye(3), (60, 3, 3)), atol=1e-12)
    np.testing.assert_array_equal(out.up_axis, [0, 1, 0])
    readme = {"NCK-RSH": 0.125, "NCK-LSH": 0.125, "RSH-REB": 0.282, "LSH-LEB": 0.282,
              "REB-RWR": 0.237, "LEB-LWR": 0.237, "PEL-RHP": 0.092, "PEL-LHP": 0.092,
              "RHP-RKN": 0.368, "LHP-LKN": 0.368, "RKN-RAK": 0.454, "LKN-LAK": 0.454}
    for a, b in TREE_EDGES + ((JOINTS.index("RHP"), JOINTS.index("LHP")),):
        L = np.linalg.norm(out.joints[:, a] - out.joints[:, b], axis=-1)
        name = f"{JOINTS[a]}-{JOINTS[b]}"
        if name == "NCK-PEL":  # through the bending spine: near-constant only
            assert abs(L - 0.545).max() < 0.005
            continue
        assert np.ptp(L) < 1e-9, name
        if name in readme:
            assert L[0] == pytest.approx(readme[name], abs=1e-3), name
    pel = out.joints[:, JOINTS.index("PEL")]
    speed = np.linalg.norm((pel[-1] - pel[0])[[0, 2]]) / (59 / 30)
    assert 0.8 < speed < 1.2
    # 120 -> 50 fps: between neighbouring frames, segment lengths still exact.
    out50 = load_bvh_joints(CMU, fps=50)
    i0 = np.floor(out50.source_frames).astype(int)
    w = (out50.source_frames - i0)[:, None, None]
    lerp = (pos[i0] + w * (pos[i0 + 1] - pos[i0]))[:, cols] * 0.01
    # (frames 1-5 of this file swing the arms at up to 25 m/s, where chord and arc differ)
    assert np.abs(out50.joints - lerp)[out50.source_frames > 8].max() < 5e-4
    rhp, rkn = JOINTS.index("RHP"), JOINTS.index("RKN")
    thigh = np.linalg.norm(out50.joints[:, rhp] - out50.joints[:, rkn], axis=-1)
    assert np.ptp(thigh) < 1e-9
    with pytest.raises(InputError, match="61 frames requested but the file has 60 frames"):
        load_bvh_joints(CMU, fps=30, frames=61)


def test_against_bvhio(tmp_path):
    """Reference: bvhio (float32 transforms), on the CMU file and on 6-channel non-root joints."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bvhio = extra("bvhio")
    six = CLEAN.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                        "CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation")
    six = "\n".join(six.split("\n")[:18] + ["0 90 0 10 20 30 1 -12 2 40 50 60",
                                            "1 90 0 0 0 0 0 -10 0 10 0 0", ""])
    (tmp_path / "six.bvh").write_text(six)
    for path in [CMU, tmp_path / "six.bvh"]:
        bvh = parse_bvh(path)
        pos, _ = forward_kinematics(bvh)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            root = bvhio.readAsHierarchy(str(path))
            for f in range(0, len(pos), 40):
                root.loadPose(f)
                for joint, _, _ in root.layout():
                    ref = np.array(joint.PositionWorld, dtype=np.float64)
                    np.testing.assert_allclose(pos[f, bvh.names.index(joint.Name)], ref,
                                               atol=2e-3, err_msg=f"{path.name} {joint.Name}")


def _bandai_bvh(frames: int = 5) -> str:
    """A tiny BVH with the Bandai Namco Research Motion Dataset's skeleton and conventions (no
    file of theirs is copied): 22 joints, 6 channels each (Z X Y rotations), ``joint_Root`` all
    zeros, the Hips' position channels world positions (cm) that replace an OFFSET far from them,
    every other joint's position channels equal to its OFFSET.  Y up, walking towards -Z (the
    walker's left at -X) at 4.5 cm a frame with the thighs and upper arms swinging about X."""
    tree = [  # name, parent, offset (cm)
        ("joint_Root", None, (0, 0, 0)), ("Hips", "joint_Root", (4.6, 91.5, -427.2)),
        ("Spine", "Hips", (0, 15.7, 0)), ("Chest", "Spine", (0, 9.0, 0)), ("Neck", "Chest", (0, 16.4, 0)),
        ("Head", "Neck", (0, 6.5, 0)),
        ("Shoulder_L", "Chest", (-5.0, 13.0, 0)), ("UpperArm_L", "Shoulder_L", (-5.3, 0, 0)),
        ("LowerArm_L", "UpperArm_L", (0, -24.3, 0)), ("Hand_L", "LowerArm_L", (0, -22.3, 0)),
        ("Shoulder_R", "Chest", (5.0, 13.0, 0)), ("UpperArm_R", "Shoulder_R", (5.3, 0, 0)),
        ("LowerArm_R", "UpperArm_R", (0, -24.3, 0)), ("Hand_R", "LowerArm_R", (0, -22.3, 0)),
        ("UpperLeg_L", "Hips", (-6.5, -2.2, 0)), ("LowerLeg_L", "UpperLeg_L", (0, -39.1, 0)),
        ("Foot_L", "LowerLeg_L", (0, -41.0, 0)), ("Toes_L", "Foot_L", (0, 0, -11.8)),
        ("UpperLeg_R", "Hips", (6.5, -2.2, 0)), ("LowerLeg_R", "UpperLeg_R", (0, -39.1, 0)),
        ("Foot_R", "LowerLeg_R", (0, -41.0, 0)), ("Toes_R", "Foot_R", (0, 0, -11.8)),
    ]
    chans = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation "
    kids = {n: [c for c, p, _ in tree if p == n] for n, _, _ in tree}
    off = {n: o for n, _, o in tree}

    def block(name, depth):
        pad = "\t" * depth
        head = "ROOT" if depth == 0 else "JOINT"
        lines = [f"{pad}{head} {name}", f"{pad}{{", f"{pad}\tOFFSET {' '.join(map(str, off[name]))}", f"{pad}\t{chans}"]
        for c in kids[name]:
            lines += block(c, depth + 1)
        if not kids[name]:
            lines += [f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET 0.0 0.0 0.0", f"{pad}\t}}"]
        return lines + [f"{pad}}}"]

    swing = {"UpperLeg_L": 20, "UpperLeg_R": -20, "UpperArm_L": -15, "UpperArm_R": 15, "LowerLeg_L": 10}
    rows = []
    for f in range(frames):
        phase = np.sin(2 * np.pi * f / 30)
        row = []
        for name, _, o in tree:
            pos = (0, 0, 0) if name == "joint_Root" else (2.0, 90.0 + phase, 300.0 - 4.5 * f) if name == "Hips" else o
            rx = swing.get(name, 0) * phase
            row += [*pos, 0.0, rx, 0.0] if name != "joint_Root" else [0.0] * 6
        rows.append(" ".join(repr(float(v)) for v in row))
    return "\n".join(["HIERARCHY"] + block("joint_Root", 0) + ["MOTION", f"Frames:\t{frames}",
                                                                "Frame Time:\t0.0333333"] + rows) + "\n"


def test_a_bandai_skeleton_is_found_by_its_joint_names_and_read_in_world_positions(tmp_path):
    path = tmp_path / "bandai.bvh"
    path.write_text(_bandai_bvh())
    bvh = load_bvh_joints(path, start_frame=0)                  # "auto"
    assert bvh.preset == "bandai" and load_bvh_joints(CMU, frames=2).preset == "cmu-daz"
    np.testing.assert_array_equal(bvh.up_axis, [0.0, 1.0, 0.0])
    pel = bvh.joints[:, JOINTS.index("PEL")]
    f = np.arange(5)
    np.testing.assert_allclose(pel, np.c_[np.full(5, 0.02), 0.90 + 0.01 * np.sin(2 * np.pi * f / 30),
                                          3.0 - 0.045 * f], atol=1e-12)         # the channels, not the OFFSET
    L = np.linalg.norm(np.diff(bvh.joints[:, [JOINTS.index(a) for a in ("LHP", "LKN", "LAK")]], axis=1), axis=-1)
    np.testing.assert_allclose(L, np.broadcast_to([0.391, 0.410], L.shape), atol=1e-12)   # thigh, shank
    assert bvh.joints[:, JOINTS.index("NCK"), 1].min() > bvh.joints[:, JOINTS.index("LSH"), 1].max()
    np.testing.assert_array_equal(load_bvh_joints(path, "bandai", start_frame=0).joints, bvh.joints)
    with pytest.raises(InputError, match="sends NCK to 'neck', which the file lacks"):
        load_bvh_joints(path, "cmu-daz", start_frame=0)
    other = tmp_path / "other.bvh"
    other.write_text(_bandai_bvh().replace("Neck", "Neck1"))
    with pytest.raises(InputError, match=re.escape(f"{other}: no built-in joint map fits this skeleton (cmu-daz "
                                                   "(needs 'neck'); bandai (needs 'Neck')); give a joint map file")):
        load_bvh_joints(other)


def test_evaluate_reads_a_bandai_file_with_the_default_skeleton_auto(tmp_path):
    """``evaluate``'s ``--skeleton`` is ``auto``: a Bandai file needs no joint map, and the head,
    rigid in the Neck joint's frame, comes out above the neck and facing the way the walker goes."""
    from gaitjax.cli import build_parser
    from gaitjax.cli.evaluate import load_capture
    path = tmp_path / "bandai.bvh"
    path.write_text(_bandai_bvh(8))
    args = build_parser().parse_args(["evaluate", str(path), "--frames", "8", "--start-frame", "0", "--view", "side"])
    assert args.skeleton == "auto"
    seq, bvh, view = load_capture(args)
    assert bvh.preset == "bandai"
    up = seq.joints3d[:, 0] - seq.joints3d[:, 7]                         # pelvis -> neck
    rel = seq.head3d - seq.joints3d[:, :1]
    assert (np.einsum("fpi,fi->fp", rel[:, 1:], up) > 0).all()          # nose, eyes, ears above the neck
    walk = seq.joints3d[-1, 7] - seq.joints3d[0, 7]
    assert (rel[:, 1] @ walk > 0).all()                                  # the nose ahead of the neck
