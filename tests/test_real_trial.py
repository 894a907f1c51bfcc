"""The whole path on a real detector's output: ``gaitjax reconstruct`` on a few frames of one camera
of Pose2Sim's BalancingTrial (BODY_25B, the calibration TOML), then ``gaitjax score`` against the
other cameras triangulated and against the TRC."""

import json
import pathlib
import shutil

import numpy as np

from gaitjax._data.calibration import read_calibrated_camera
from gaitjax._data.trc import read_trc, to_world, trc_joints
from gaitjax._model.body import SEGMENT_NAMES, SEGMENTS
from gaitjax.cli import main

DATA = pathlib.Path(__file__).parent / "data" / "pose2sim"
CALIB = DATA / "Calib_qualisys.toml"
TRC = DATA / "pose-3d" / "S00_P00_T01_BalancingTrial_0-20.trc"
FRAMES = 6


def run_json(argv, capsys):
    capsys.readouterr()
    assert main(argv + ["--json", "--quiet"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def test_reconstruct_and_score_a_real_camera(tmp_path, capsys):
    keypoints = tmp_path / "cam02_json"
    keypoints.mkdir()
    for p in sorted((DATA / "pose-associated" / "cam02_json").iterdir())[:FRAMES]:
        shutil.copy(p, keypoints / p.name)
    world = to_world(trc_joints(read_trc(TRC)))
    lengths = {n: float(np.median(np.linalg.norm(world[:, b] - world[:, a], axis=-1)))
               for n, (a, b) in zip(SEGMENT_NAMES, SEGMENTS)}
    (tmp_path / "segments.json").write_text(json.dumps(lengths))
    out = tmp_path / "rec"
    r = run_json(["reconstruct", str(keypoints), "--camera", str(CALIB), "--camera-name", "cam02", "--fps", "60",
                  "--segments", str(tmp_path / "segments.json"), "--no-refine", "--out", str(out)], capsys)
    cam = read_calibrated_camera(CALIB, "cam02")
    assert r["format"] == "body25b" and r["frames"] == FRAMES                 # --format auto saw BODY_25B
    np.testing.assert_allclose(r["floor"]["up"], cam.rotation[:, 2], atol=1e-12)   # the floor from the extrinsics
    assert abs(r["floor"]["camera_height_m"] - cam.centre[2]) < 1e-12
    assert r["camera"]["fx"] == cam.camera.fx and r["distortion"]["k1"] == cam.distortion.k1
    assert (out / "joints3d_floor.csv").is_file()
    tri = run_json(["score", str(out), "--camera", str(CALIB), "--camera-name", "cam02", "--reference-cameras",
                    str(DATA / "pose-associated" / "cam03_json"), str(DATA / "pose-associated" / "cam04_json")],
                   capsys)
    trc = run_json(["score", str(out), "--camera", str(CALIB), "--camera-name", "cam02", "--reference", str(TRC),
                    "--out", str(tmp_path / "trc")], capsys)
    for s in (tri, trc):
        assert s["frames"]["scored"] == FRAMES
        # one camera, a person balancing, the discrete answer: not accurate, but in the right place
        # (a wrong axis or extrinsic puts it metres off)
        assert s["mpjpe_mm"] < 600 and s["rootrel_mpjpe_mm"] < 300 and s["pa_mpjpe_mm"] < 200, s
        # BODY_25B has heels and big toes: reconstructed, and scored against the reference's own
        f = s["feet"]
        assert f["ankle_frames"] == {"r": FRAMES, "l": FRAMES} and f["mm"] < 600, f
        assert all(v["from_ankle_mm"] < 150 for v in f["points"].values()), f
    assert abs(tri["mpjpe_mm"] - trc["mpjpe_mm"]) < 60                # the two references agree to a few cm
