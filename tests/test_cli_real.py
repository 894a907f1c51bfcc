"""``gaitjax evaluate`` on a BVH file and ``gaitjax reconstruct`` on its OpenPose export."""

import contextlib
import io
import json
import pathlib
import shutil

import numpy as np
import pytest

from _npz import npz_arrays
from gaitjax._model.body import JOINTS
from gaitjax.cli import main


DATA = pathlib.Path(__file__).parent / "data"
CMU = DATA / "07_03_short.bvh"
FAST = ["--frames", "4", "--solver", "dp", "--quiet"]


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """One evaluate run with an OpenPose export: ``(folder, its JSON result)``.  Run here, not in
    the first test, so that every test of the module has the export on whichever xdist worker
    runs it (the gap test skipped where the first test ran on the other)."""
    tmp = tmp_path_factory.mktemp("real")
    argv = ["evaluate", str(CMU), "--view", "front-right", *FAST, "--json", "--out", str(tmp / "eval"),
            "--export-openpose", str(tmp / "export")]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(argv) == 0
    out = buf.getvalue()
    assert out.count("\n") == 1                        # exactly one JSON object on stdout
    return tmp, json.loads(out)


def run_json(argv, capsys):
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1                        # exactly one JSON object on stdout
    return json.loads(out)


def test_evaluate_then_reconstruct_gives_the_same_joints(evaluated, capsys):
    tmp, r = evaluated
    for key in ("candidates_per_frame", "candidate_recall", "oracle_mpjpe_mm", "label_accuracy",
                "mpjpe_mm", "gross_error_rate", "per_joint_error_mm", "exact", "filter_report"):
        assert key in r
    assert set(r["limb_label_accuracy"]) == {"right_arm", "left_arm", "right_leg", "left_leg"}
    assert r["frames"] == 4 and r["view"] == "front-right" and r["root"] == "pnp" and r["rules"] == "walker"
    assert r["candidate_recall"] == 1.0
    assert r["oracle_mpjpe_mm"] < 10.0
    assert sorted(p.name for p in (tmp / "eval").iterdir()) == [
        "joints3d.npz", "per_joint_errors.md", "result.json", "stick_figures.png"]
    exp = tmp / "export"
    assert len(list((exp / "keypoints").glob("*_keypoints.json"))) == 4
    for name in ("camera.json", "segments.json", "head_model.json"):
        assert (exp / name).is_file()

    cmd = r["reconstruct_command"].split()[1:]
    assert cmd[0] == "reconstruct"
    rec = run_json(cmd + ["--out", str(tmp / "recon"), "--json", "--quiet"], capsys)
    ev = np.load(tmp / "eval" / "joints3d.npz")["recovered"]
    z = npz_arrays(tmp / "recon" / "joints3d.npz")
    np.testing.assert_allclose(z["joints3d"], ev, atol=1e-6, rtol=0)
    assert rec["cost"] == pytest.approx(r["exact"]["cost"], rel=1e-9)
    assert rec["path"] == r["exact"]["path"]
    assert rec["candidates_per_frame"] == r["candidates_per_frame"]
    assert len(rec["labels"]) == 4 and all(len(s) == 13 and set(s) <= set("FRD") for s in rec["labels"])
    assert rec["bridged"] == []
    # a real walk seen exactly: no frame outside the joints' ranges (the reconstruction's check)
    assert rec["joint_limits"] == {"frames": 0, "worst_deg": 0.0, "by_angle": {}}
    assert r["refined"]["limits"]["frames"] == 0 and r["truth_limits"]["frames"] == 0

    lines = (tmp / "recon" / "joints3d.csv").read_text().splitlines()
    assert lines[0] == "frame,joint,x,y,z,inferred" and len(lines) == 1 + 4 * 14
    rows = [ln.split(",") for ln in lines[1:]]
    assert [row[1] for row in rows[:14]] == list(JOINTS)
    assert [int(row[0]) for row in rows] == [f for f in range(4) for _ in JOINTS]
    np.testing.assert_array_equal(np.array([[float(v) for v in row[2:5]] for row in rows]).reshape(4, 14, 3),
                                  z["joints3d"])
    assert all(row[5] == "0" for row in rows) and not z["inferred"].any() and rec["inferred"] == {}
    for png in ("reconstruction.png", "angles.png"):
        assert (tmp / "recon" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # 4 frames are no gait cycle: the reconstruction stands, report.html says why; --no-gait skips it all
    assert "walk too short" in rec["gait"]["error"]
    assert "No gait analysis: walk too short" in (tmp / "recon" / "report.html").read_text()
    bare = run_json(cmd + ["--out", str(tmp / "bare"), "--json", "--quiet", "--no-gait"], capsys)
    assert "gait" not in bare and bare["path"] == rec["path"]
    assert {p.name for p in (tmp / "recon").iterdir()} - {p.name for p in (tmp / "bare").iterdir()} == {"report.html"}


def test_oracle_root_and_noise(tmp_path, capsys):
    r = run_json(["evaluate", str(CMU), "--view", "front", *FAST, "--json", "--root", "oracle",
                  "--noise-px", "1", "--seed", "2", "--out", str(tmp_path / "o"),
                  "--no-refine", "--traits", "fixed"], capsys)       # what is checked is the run's record
    assert r["root"] == "oracle" and r["noise_px"] == 1.0 and r["view"] == "front"
    assert 0.0 <= r["label_accuracy"] <= 1.0 and np.isfinite(r["mpjpe_mm"])


def test_reconstruct_bridges_a_gap_and_writes_nothing_on_failure(evaluated, capsys, tmp_path):
    src, _ = evaluated
    kp = tmp_path / "kp"
    shutil.copytree(src / "export" / "keypoints", kp)
    f = sorted(kp.iterdir())[1]
    doc = json.loads(f.read_text())
    doc["people"][0]["pose_keypoints_2d"][3 * 4: 3 * 4 + 3] = [0.0, 0.0, 0.0]     # RWrist
    f.write_text(json.dumps(doc))
    exp = src / "export"
    # --traits fixed: one pass; what is checked (the gap bridged, whatever --max-gap) comes from
    # the tracks, before any pass
    base = ["reconstruct", str(kp), "--camera", str(exp / "camera.json"), "--fps", "30",
            "--head-model", str(exp / "head_model.json"), "--solver", "dp", "--traits", "fixed", "--quiet", "--json"]
    rec = run_json(base + ["--segments", str(exp / "segments.json"), "--out", str(tmp_path / "r")], capsys)
    assert rec["bridged"] == [{"joint": "RWR", "first_frame": 1, "last_frame": 1, "frames": 1}]
    assert rec["inferred"] == {"RWR": [1]}
    # --max-gap bounds the whole walker's absence, not one joint's gap
    again = run_json(base + ["--segments", str(exp / "segments.json"), "--max-gap", "0", "--out", str(tmp_path / "r0")],
                     capsys)
    assert again["bridged"] == rec["bridged"] and again["cost"] == rec["cost"]
    # the walker away longer than --max-gap, leaving stretches too short: exit 2, one line naming
    # the frame, no output files
    doc["people"] = []
    f.write_text(json.dumps(doc))
    out = tmp_path / "fail"
    assert main(base + ["--segments", str(exp / "segments.json"), "--max-gap", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "frame 1" in err and "no person detected" in err
    assert not out.exists() or not any(out.iterdir())


def _expect_error(argv, capsys, *words):
    assert main(argv) == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert err.startswith("gaitjax ") and "\n" not in err and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_bad_bvh_and_joint_map(tmp_path, capsys):
    text = CMU.read_text().splitlines()
    bad = tmp_path / "bad.bvh"
    bad.write_text("\n".join(text[:40]) + "\n")        # truncated inside the hierarchy
    _expect_error(["evaluate", str(bad), *FAST], capsys, "bad.bvh", "line")
    motion = next(i for i, ln in enumerate(text) if ln.startswith("Frame Time"))
    rows = text[:motion + 1] + [text[motion + 1], "1 2 3"]
    bad.write_text("\n".join(rows) + "\n")              # a short row in the motion
    _expect_error(["evaluate", str(bad), *FAST], capsys, "bad.bvh", "line")
    jm = tmp_path / "map.json"
    from gaitjax._data.bvh_joints import CMU_DAZ
    jm.write_text(json.dumps({**CMU_DAZ, "LWR": "lPinky"}))
    _expect_error(["evaluate", str(CMU), *FAST, "--joint-map", str(jm)], capsys, "LWR", "lPinky")


def test_bad_reconstruct_inputs(tmp_path, capsys):
    from gaitjax._model.body import BodyModel, HeadModel
    from gaitjax._model.camera import Camera
    from gaitjax._data.model_json import camera_json, segments_json
    from gaitjax._data.openpose import openpose_frames

    kp = tmp_path / "kp"
    kp.mkdir()
    rng = np.random.default_rng(0)
    j = rng.uniform(300, 700, (3, 14, 2))
    h = rng.uniform(300, 700, (3, 6, 2))
    h[:, 0] = j[:, 0]
    for name, t in openpose_frames(j, h).items():
        (kp / name).write_text(t)
    cam = tmp_path / "cam.json"
    cam.write_text(camera_json(Camera()))
    seg = tmp_path / "seg.json"
    seg.write_text(segments_json(BodyModel.default()))
    base = ["reconstruct", str(kp), "--fps", "30", "--quiet"]

    bad_cam = tmp_path / "badcam.json"
    bad_cam.write_text('{"fx": 1000, "cx": 640, "cy": 360}')
    _expect_error(base + ["--camera", str(bad_cam), "--segments", str(seg)], capsys, "badcam.json", "fy")
    d = BodyModel.default().as_dict()
    del d["RSH-PEL"]
    bad_seg = tmp_path / "badseg.json"
    bad_seg.write_text(json.dumps(d))
    _expect_error(base + ["--camera", str(cam), "--segments", str(bad_seg)], capsys, "badseg.json", "RSH-PEL")
    d = BodyModel.default().as_dict()
    d["REB-RWR"] = 0.0
    bad_seg.write_text(json.dumps(d))
    _expect_error(base + ["--camera", str(cam), "--segments", str(bad_seg)], capsys, "REB-RWR", "positive")

    f0 = sorted(kp.iterdir())[0]
    good = f0.read_text()
    f0.write_text(json.dumps({"version": 1.3, "people": []}))      # a frame without anyone: a gap (issue 14)
    _expect_error(base + ["--camera", str(cam), "--segments", str(seg), "--max-gap", "0"], capsys, f0.name,
                  "no person")
    doc = json.loads(good)
    doc["people"][0]["pose_keypoints_2d"] = doc["people"][0]["pose_keypoints_2d"][:54]
    f0.write_text(json.dumps(doc))
    _expect_error(base + ["--camera", str(cam), "--segments", str(seg)], capsys, f0.name, "54", "75")
    f0.write_text(good)
    assert HeadModel.default().names[0] == "NCK"


def test_sagittal_angles_of_the_synthetic_walker():
    """Knee flexion is the walker's knee curve; hip flexion its hip curve up to the torso's lean."""
    from gaitjax._model.frames import sagittal_angles, travel_axes as side_axes
    from gaitjax._data.walker import _HIP_MEAN, WalkerParams, _hip_curve, _knee_curve, synthetic_walk

    seq = synthetic_walk("front-right", frames=40)
    prm = WalkerParams()
    p = (prm.phase0 + np.arange(40) / prm.fps / (120.0 / prm.cadence)) % 1.0
    ang = sagittal_angles(seq.joints3d)
    for side, ph in (("right", p), ("left", (p + 0.5) % 1)):
        np.testing.assert_allclose(ang[f"{side}_knee"], _knee_curve(ph), atol=1.5)
        off = ang[f"{side}_hip"] - (_hip_curve(ph) - _HIP_MEAN)
        assert off.std() < 1.0 and abs(off.mean()) < prm.lean_deg + 1.0
    fwd, up = side_axes(seq.joints3d)
    travel = seq.joints3d[-1, 7] - seq.joints3d[0, 7]
    assert fwd @ travel > 0.95 * np.linalg.norm(travel) and up @ np.array([0, -1.0, 0]) > 0.99


def test_noisy_detections_evaluate_then_reconstruct(tmp_path, capsys):
    """2 px noise, 10 % missing keypoints and 3 % outliers, 30 frames of a real walk: the refined
    answer is within the noise issue's 2 px goal (root-relative <= 35 mm, here with margin), far
    better than the discrete path, and reconstruct on the OpenPose export (confidences, gaps at
    any frame) gives the same joints; joints3d.csv is the refined answer, joints3d_discrete.csv
    the path."""
    r = run_json(["evaluate", str(CMU), "--view", "front-right", "--frames", "30", "--solver", "dp", "--quiet", "--traits", "fixed",
                  "--noise-px", "2", "--missing", "0.1", "--outliers", "0.03", "--seed", "1", "--json",
                  "--out", str(tmp_path / "e"), "--export-openpose", str(tmp_path / "x")], capsys)
    assert set(r["refine"]) >= {"sigma_px", "objective_before", "objective_after", "iterations", "unreliable_frames"}
    assert 1.5 < r["refine"]["sigma_px"] < 3.5
    assert r["refined"]["rootrel_mpjpe_mm"] < 40.0 and r["refined"]["mpjpe_mm"] < 50.0
    assert r["refined"]["mpjpe_mm"] < 0.5 * r["discrete"]["mpjpe_mm"]
    assert r["missing"] == 0.1 and r["outliers"] == 0.03
    cmd = r["reconstruct_command"].split()[1:]
    rec = run_json(cmd + ["--out", str(tmp_path / "r"), "--json", "--quiet"], capsys)
    assert rec["refined"] and "refine" in rec and rec["bridged"]
    assert any(b["first_frame"] == 0 for b in rec["bridged"]) or any(b["last_frame"] == 29 for b in rec["bridged"])
    ev = npz_arrays(tmp_path / "e" / "joints3d.npz")
    z = npz_arrays(tmp_path / "r" / "joints3d.npz")
    np.testing.assert_allclose(z["joints3d"], ev["recovered"], atol=1e-6, rtol=0)
    np.testing.assert_allclose(z["joints3d_discrete"], ev["joints3d_discrete"], atol=1e-9, rtol=0)
    for name in ("joints3d.csv", "joints3d_discrete.csv"):
        lines = (tmp_path / "r" / name).read_text().splitlines()
        assert lines[0] == "frame,joint,x,y,z,inferred" and len(lines) == 1 + 30 * 14
        flags = np.array([int(ln.rsplit(",", 1)[1]) for ln in lines[1:]], bool).reshape(30, 14)
        np.testing.assert_array_equal(flags, z["inferred"])
    assert z["inferred"].any() and set(rec["inferred"]) <= set(JOINTS)
