"""``score`` and ``gaitjax score``: metrics known by construction (the reference shifted, one joint
moved), the frames skipped and counted, the offset, the folder's two files, and the CLI's errors."""

import io
import json
import pathlib

import numpy as np
import pytest

from gaitjax._data.calibration import read_calibrated_camera
from gaitjax._data.trc import read_trc, to_world, trc_joints
from gaitjax._errors import InputError
from gaitjax._model.body import JOINTS
from gaitjax._scoring import score, score_feet
from gaitjax.cli import main
from gaitjax.cli.reconstruct import joints_csv

DATA = pathlib.Path(__file__).parent / "data" / "pose2sim"
CALIB = DATA / "Calib_qualisys.toml"
TRC = DATA / "pose-3d" / "S00_P00_T01_BalancingTrial_0-20.trc"
SHIFT = np.array([0.03, -0.04, 0.12])                         # |SHIFT| = 0.13 m


def reference(name="cam02"):
    """The TRC excerpt's joints in camera ``name``'s frame."""
    return read_calibrated_camera(CALIB, name).to_camera(to_world(trc_joints(read_trc(TRC))))


def test_a_shifted_reference():
    ref = reference()
    s = score(ref + SHIFT, ref)
    assert s["mpjpe_mm"] == pytest.approx(130.0) and s["root_error_mm"] == pytest.approx(130.0)
    assert s["rootrel_mpjpe_mm"] == pytest.approx(0.0, abs=1e-9) and s["pa_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(s["root_offset_mm"], 1000 * SHIFT)
    assert all(v["mpjpe"] == pytest.approx(130.0) for v in s["per_joint_mm"].values())
    assert s["frames"] == {"reconstruction": 20, "reference": 20, "scored": 20, "unmatched": 0,
                           "skipped_reconstruction": 0, "skipped_reference": 0}


def test_one_joint_moved_and_frames_skipped():
    ref = reference()
    x = ref.copy()
    x[:, JOINTS.index("RWR"), 0] += 0.14
    x[3] = np.nan                                             # a frame outside the reconstructed segments
    r = ref.copy()
    r[5, 2] = np.nan                                          # a joint the reference lacks
    s = score(x, r)
    assert s["rootrel_mpjpe_mm"] == pytest.approx(10.0)       # 140 mm at one joint of 14
    assert s["per_joint_mm"]["RWR"]["rootrel"] == pytest.approx(140.0)
    assert s["per_joint_mm"]["LWR"]["rootrel"] == pytest.approx(0.0, abs=1e-9)
    assert s["pa_mpjpe_mm"] > 1.0
    assert s["frames"]["scored"] == 18 and s["frames"]["skipped_reconstruction"] == 1
    assert s["frames"]["skipped_reference"] == 1 and 3 not in s["scored_frames"] and 5 not in s["scored_frames"]
    # a similarity (rotated, 10 % larger, moved): PA removes it, root-relative does not
    c, d = np.cos(0.2), np.sin(0.2)
    sim = 1.1 * ref @ np.array([[c, -d, 0.0], [d, c, 0.0], [0.0, 0.0, 1.0]]).T + SHIFT
    s = score(sim, ref)
    assert s["pa_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6) and s["rootrel_mpjpe_mm"] > 50.0
    # the reconstruction's frame f is the reference's f + 2
    s = score(ref[2:12], ref, offset=2)
    assert s["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9) and s["frames"]["scored"] == 10
    s = score(ref[:15], ref[:12], offset=-2)
    assert s["frames"]["unmatched"] == 3 and s["frames"]["scored"] == 12     # frames 0, 1 and 14
    with pytest.raises(InputError, match="no frame to score"):
        score(np.full((3, 14, 3), np.nan), ref)
    with pytest.raises(InputError, match=r"expected \[frames, 14, 3\]"):
        score(ref[:, :13], ref)


def _result_dir(tmp, joints, csv=False, feet=None):
    tmp.mkdir(parents=True)
    if csv:
        (tmp / "joints3d.csv").write_text(joints_csv(joints))
    else:
        buf = io.BytesIO()
        np.savez(buf, joints3d=joints, joints=np.array(JOINTS), **({} if feet is None else {"feet3d": feet}))
        (tmp / "joints3d.npz").write_bytes(buf.getvalue())
    return tmp


def reference_feet(name="cam02"):
    """The TRC excerpt's heels and big toes (``FOOT_POINTS``) in camera ``name``'s frame."""
    trc = read_trc(TRC)
    pts = np.stack([trc.marker(m) for m in ("RHeel", "RBigToe", "LHeel", "LBigToe")], 1)
    return read_calibrated_camera(CALIB, name).to_camera(to_world(pts))


def test_the_feet_are_scored_against_the_reference_s():
    """Feet shifted with their joints: the shift as the error, nothing from the ankle, the same ankle
    angles; one toe moved 5 cm in one frame, one heel missing in another; the offset."""
    ref, feet = reference(), reference_feet()
    x, f = ref + SHIFT, feet + SHIFT
    f[3, 1] += np.array([0.05, 0.0, 0.0])
    f[5, 2] = np.nan
    s = score_feet(x, f, ref, feet)
    assert s["points"]["RHE"] == {"frames": 20, "mm": pytest.approx(130.0),
                                  "from_ankle_mm": pytest.approx(0.0, abs=1e-9)}
    assert s["points"]["RTO"]["from_ankle_mm"] == pytest.approx(50.0 / 20)
    assert s["points"]["LHE"]["frames"] == 19 and s["ankle_frames"] == {"r": 20, "l": 19}
    assert s["ankle_rmse_deg"]["l"] == pytest.approx(0.0, abs=1e-6) and s["ankle_rmse_deg"]["r"] > 0.1
    shifted = score_feet(ref[1:], feet[1:], ref, feet, offset=1)
    assert shifted["mm"] == pytest.approx(0.0, abs=1e-9) and shifted["points"]["LTO"]["frames"] == 19


def run(argv, capsys, status=0):
    capsys.readouterr()
    assert main(argv) == status
    return capsys.readouterr()


def test_the_command_end_to_end(tmp_path, capsys):
    ref = reference()
    x = ref + SHIFT
    x[7] = np.nan
    res = _result_dir(tmp_path / "res", x, feet=reference_feet() + SHIFT)
    out = json.loads(run(["score", str(res), "--reference", str(TRC), "--camera", str(CALIB), "--camera-name",
                          "cam02", "--json"], capsys).out)
    assert out["camera"] == "cam_02" and out["reference"]["kind"] == "trc"
    assert out["feet"]["mm"] == pytest.approx(130.0) and out["feet"]["ankle_frames"] == {"r": 19, "l": 19}
    assert out["mpjpe_mm"] == pytest.approx(130.0) and out["rootrel_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    assert out["frames"]["scored"] == 19 and out["frames"]["skipped_reconstruction"] == 1
    assert json.loads((res / "score.json").read_text()) == out
    # the CSV, the reference one frame ahead, score.json elsewhere; the table on stdout
    res2 = _result_dir(tmp_path / "csv", ref[1:], csv=True)
    text = run(["score", str(res2), "--reference", str(TRC), "--camera", str(CALIB), "--camera-name", "2",
                "--frames-offset", "1", "--out", str(tmp_path / "elsewhere")], capsys).out
    assert "19 of 19 frames scored" in text and "MPJPE 0.0 mm" in text and "RWR" in text
    assert json.loads((tmp_path / "elsewhere" / "score.json").read_text())["mpjpe_mm"] == pytest.approx(0, abs=1e-9)
    assert not (res2 / "score.json").exists()
    # against the other cameras, triangulated: a real reference a few cm from Pose2Sim's
    folders = [str(DATA / "pose-associated" / f"{c}_json") for c in ("cam03", "cam04")]
    out = json.loads(run(["score", str(_result_dir(tmp_path / "tri", ref)), "--reference-cameras", *folders,
                          "--camera", str(CALIB), "--camera-name", "cam02", "--json"], capsys).out)
    assert out["reference"]["cameras"] == ["cam_03", "cam_04"] and not out["reference"]["includes_scored_camera"]
    assert 5 < out["mpjpe_mm"] < 60 and out["frames"]["scored"] == 20
    named = json.loads(run(["score", str(tmp_path / "tri"), "--reference-cameras", f"cam_03={folders[0]}",
                            f"cam_04={folders[1]}", "--camera", str(CALIB), "--camera-name", "cam02", "--json"],
                           capsys).out)
    assert named["mpjpe_mm"] == out["mpjpe_mm"]


def test_the_command_errors(tmp_path, capsys):
    res = _result_dir(tmp_path / "res", reference())
    (tmp_path / "cam.json").write_text('{"fx": 1000, "fy": 1000, "cx": 640, "cy": 360}')
    (tmp_path / "cam09_json").mkdir()
    base = ["score", str(res), "--reference", str(TRC), "--camera", str(CALIB)]
    for argv, words in (
            (base, ["4 cameras", "--camera-name"]),
            (base + ["--camera-name", "cam9"], ["no camera named 'cam9'"]),
            (["score", str(res), "--reference", str(TRC), "--camera", str(tmp_path / "cam.json")], ["calibration .toml"]),
            (["score", str(tmp_path / "nothing"), "--reference", str(TRC), "--camera", str(CALIB), "--camera-name",
              "cam02"], ["nothing", "not a folder"]),
            (base + ["--camera-name", "cam02", "--frames-offset", "50"], ["no frame to score", "20 unmatched"]),
            (base + ["--camera-name", "cam02", "--reference-axes", "XZY"], ["reflection"]),
            (["score", str(res), "--reference-cameras", str(tmp_path / "cam09_json"), str(DATA / "pose-associated" /
              "cam03_json"), "--camera", str(CALIB), "--camera-name", "cam02"], ["cam09_json", "NAME=DIR"])):
        err = run(argv, capsys, status=2).err.strip()
        assert err.startswith("gaitjax score: error: ") and "\n" not in err, err
        for w in words:
            assert w in err, (w, err)
        assert not (res / "score.json").exists()


def test_one_reader_of_the_feet_checks_their_shape(tmp_path):
    """``cli._common.read_feet3d``, which ``gaitjax score`` and ``gaitjax report`` share: None
    without the file or the array, the feet where they fit the frames, one line naming the file
    where they do not."""
    from gaitjax.cli._common import read_feet3d

    npz = tmp_path / "joints3d.npz"
    assert read_feet3d(npz, 5) is None
    np.savez(npz, joints3d=np.zeros((5, 14, 3)))
    assert read_feet3d(npz, 5) is None
    np.savez(npz, joints3d=np.zeros((5, 14, 3)), feet3d=np.ones((5, 4, 3)))
    assert read_feet3d(npz, 5).shape == (5, 4, 3)
    with pytest.raises(InputError, match=r"joints3d.npz: feet3d has shape \(5, 4, 3\), expected \[6, 4, 3\]"):
        read_feet3d(npz, 6)
