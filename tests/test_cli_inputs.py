"""``reconstruct`` on the inputs people have (issue 14): the same 2-D points in every format give
the same 3-D result; the walker among two people in shuffled order; a distorting lens; and the
errors of bad inputs (exit 2, one line, nothing written)."""

import json
import pathlib

import numpy as np
import pytest

from _keypoint_files import with_midpoints, write_coco_results, write_mediapipe, write_mmpose, write_openpose
from gaitjax import Observations, WalkerParams, synthetic_walk
from gaitjax._data.camera_file import opencv_json, opencv_yaml
from gaitjax._data.model_json import read_camera
from gaitjax._data.openpose import read_openpose
from gaitjax._model.body import BodyModel, HeadModel
from gaitjax._model.distortion import Distortion, distort_pixels
from gaitjax._perception import lengths as lengths_module
from gaitjax._perception.lengths import estimate_lengths, head_for_lengths
from gaitjax.cli import main
from gaitjax.cli.evaluate import export_files

CMU = pathlib.Path(__file__).parent / "data" / "07_03_short.bvh"
FRAMES = 4
#: One pass of the pipeline where a test compares reconstructions of the same walk, or checks
#: what reading the inputs gives: the walker's two passes (``--traits walker``, evaluate's
#: default, which its reconstruct command repeats) ran it all twice.
ONE_PASS = ("--traits", "fixed")


def _exported(tmp, frames: int):
    """evaluate's OpenPose export of ``frames`` CMU frames under ``tmp`` and the reconstruct
    command for it: ``(tmp, export folder, argv)``."""
    argv = ["evaluate", str(CMU), "--view", "front-right", "--frames", str(frames), "--solver", "dp", "--quiet",
            "--json", "--out", str(tmp / "eval"), "--export-openpose", str(tmp / "export")]
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(argv) == 0
    cmd = json.loads(buf.getvalue())["reconstruct_command"].split()[1:]
    return tmp, tmp / "export", cmd


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    """evaluate's OpenPose export of 4 CMU frames and the reconstruct command for it."""
    return _exported(tmp_path_factory.mktemp("inputs"), FRAMES)


def reconstruct(export, capsys, keypoints, out, *extra, camera=None):
    tmp, exp, cmd = export
    argv = [cmd[0], str(keypoints)] + cmd[2:] + ["--out", str(tmp / out), "--json", "--quiet", *extra]
    if camera is not None:
        argv[argv.index("--camera") + 1] = str(camera)
    capsys.readouterr()
    assert main(argv) == 0, capsys.readouterr().err
    result = json.loads(capsys.readouterr().out)
    return result, np.load(tmp / out / "joints3d.npz")["joints3d"]


@pytest.fixture(scope="module")
def baseline(export):
    """The reconstruction of the export as evaluate wrote it."""
    tmp, exp, cmd = export
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(cmd + ["--out", str(tmp / "base"), "--json", "--quiet", *ONE_PASS]) == 0
    return np.load(tmp / "base" / "joints3d.npz")["joints3d"]


def test_the_same_points_in_every_format_give_the_same_3d_result(export, capsys):
    tmp, exp, _ = export
    kp = read_openpose(exp / "keypoints")
    j, h = with_midpoints(kp.joints2d, kp.head2d)          # COCO-17 has no neck or mid-hip of its own
    size = ("1280", "720")
    inputs = {
        "openpose": (write_openpose(tmp / "op", j, h), []),
        "coco": (write_coco_results(tmp / "results.json", j, h), []),
        "mmpose": (write_mmpose(tmp / "mmpose.json", j, h), []),
        "mediapipe": (write_mediapipe(tmp / "mp.json", j, h, image_size=(1280, 720)), ["--image-size", *size]),
    }
    out = {}
    for fmt, (path, extra) in inputs.items():
        result, joints = reconstruct(export, capsys, path, f"rec_{fmt}", *extra, *ONE_PASS)
        assert result["format"] == fmt and result["frames"] == FRAMES
        # COCO-17 and MediaPipe have no neck keypoint: their NCK, the shoulders' midpoint, is not
        # the head model's neck, so the head gives the root's depth only (docs/design.md, "Input formats")
        assert set(result["root_sources"]) == ({"head"} if fmt == "openpose" else {"head+torso"}), fmt
        assert result["head_in_refinement"] == (fmt == "openpose")
        out[fmt] = joints
    for fmt in ("mmpose", "mediapipe"):
        np.testing.assert_allclose(out[fmt], out["coco"], atol=1e-6, rtol=0, err_msg=fmt)


def _bystander(person: dict, scale: float, shift) -> dict:
    kp = np.array(person["pose_keypoints_2d"]).reshape(25, 3)
    seen = kp[:, 2] > 0
    c = kp[seen, :2].mean(0)
    kp[seen, :2] = (kp[seen, :2] - c) * scale + c + np.asarray(shift)
    return {"person_id": [-1], "pose_keypoints_2d": [float(v) for v in kp.ravel()]}


def test_two_people_in_shuffled_order_reconstruct_the_walker(export, baseline, capsys):
    tmp, exp, _ = export
    folder = tmp / "two"
    folder.mkdir()
    rng = np.random.default_rng(5)
    for f, src in enumerate(sorted((exp / "keypoints").iterdir())):
        doc = json.loads(src.read_text())
        walker = doc["people"][0]
        people = [walker, _bystander(walker, 0.6, (-260.0 + 3 * f, 30.0))]
        if f % 2 == 0 or rng.random() < 0.5:                 # the bystander first in frame 0 and others
            people = people[::-1]
        doc["people"] = people
        (folder / src.name).write_text(json.dumps(doc))
    result, joints = reconstruct(export, capsys, folder, "rec_two", *ONE_PASS)
    assert result["people_per_frame_max"] == 2
    np.testing.assert_allclose(joints, baseline, atol=1e-6, rtol=0)


def test_a_distorting_lens_is_undone(export, baseline, capsys):
    tmp, exp, _ = export
    cam = read_camera(exp / "camera.json")
    lens = Distortion(k1=-0.2)
    kp = read_openpose(exp / "keypoints")
    j, h = distort_pixels(kp.joints2d, cam, lens), distort_pixels(kp.head2d, cam, lens)
    assert np.abs(j - kp.joints2d).max() > 1.0                 # the lens moves points by pixels (2 px near the centre)
    folder = write_openpose(tmp / "distorted", j, h)
    (tmp / "calib.yml").write_text(opencv_yaml(cam, lens))
    result, joints = reconstruct(export, capsys, folder, "rec_dist", *ONE_PASS, camera=tmp / "calib.yml")
    assert result["distortion"]["k1"] == -0.2
    err_mm = 1000 * np.linalg.norm(joints - baseline, axis=-1).max()
    assert err_mm < 1.0, err_mm
    # and without undistortion the same points are wrong by far more
    _, wrong = reconstruct(export, capsys, folder, "rec_nodist", *ONE_PASS)
    assert 1000 * np.linalg.norm(wrong - baseline, axis=-1).max() > 10 * max(err_mm, 1e-3)


def _expect_error(argv, capsys, out, *words):
    capsys.readouterr()
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gaitjax ") and "\n" not in err and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert not out.exists() or not any(out.iterdir())


def test_bad_inputs_are_one_line_errors_with_nothing_written(export, capsys):
    tmp, exp, cmd = export
    base = [cmd[0], str(exp / "keypoints")] + cmd[2:] + ["--quiet"]
    out = tmp / "fail"
    cam_at = base.index("--camera") + 1
    seg_at = base.index("--segments")

    unknown = tmp / "unknown.json"
    unknown.write_text(json.dumps({"frames": 3}))
    _expect_error([base[0], str(unknown)] + base[2:], capsys, out, "unknown.json", "unknown keypoint format")
    mixed = tmp / "mixed"
    mixed.mkdir()
    for p in sorted((exp / "keypoints").iterdir()):
        (mixed / p.name).write_text(p.read_text())
    (mixed / "zz_keypoints.json").write_text(json.dumps([{"keypoints": [[0, 0]] * 17, "keypoint_scores": [1] * 17}]))
    _expect_error([base[0], str(mixed)] + base[2:], capsys, out, "mixed keypoint formats", "zz_keypoints.json")

    kp = read_openpose(exp / "keypoints")
    j, h = with_midpoints(kp.joints2d, kp.head2d)
    coco = write_coco_results(tmp / "gap.json", j, h, first_image_id=10)
    rows = json.loads(coco.read_text())
    coco.write_text(json.dumps([r for r in rows if r["image_id"] != 12]))
    _expect_error([base[0], str(coco)] + base[2:] + ["--max-gap", "0"], capsys, out, "gap.json", "image_id 12",
                  "no person")

    cam = read_camera(exp / "camera.json")
    nomat = tmp / "nomat.yaml"
    nomat.write_text("image_width: 1280\ndist_coeffs: [-0.2, 0, 0, 0, 0]\n")
    _expect_error(base[:cam_at] + [str(nomat)] + base[cam_at + 1:], capsys, out, "nomat.yaml", "no camera matrix")
    count = tmp / "count.json"
    doc = json.loads(opencv_json(cam, Distortion(-0.2)))
    doc["dist_coeffs"] = doc["dist_coeffs"][:3]
    count.write_text(json.dumps(doc))
    _expect_error(base[:cam_at] + [str(count)] + base[cam_at + 1:], capsys, out, "count.json",
                  "3 distortion coefficients")

    no_seg = base[:seg_at] + base[seg_at + 2:]
    _expect_error(no_seg + ["--height", "3.1"], capsys, out, "--height 3.1", "0.5", "2.5")
    _expect_error(base + ["--person", "4"], capsys, out, "--person 4", "no person ids")
    _expect_error(base + ["--person", "tallest"], capsys, out, "--person 'tallest' names nobody")


@pytest.fixture(scope="module")
def long_export(tmp_path_factory):
    """evaluate's OpenPose export of 31 CMU frames and the reconstruct command for it."""
    return _exported(tmp_path_factory.mktemp("split"), 31)


def _frames_of(exp, folder, keep, away=()):
    """A copy of the export's files ``keep`` (frame numbers), nobody detected in those ``away``."""
    folder.mkdir()
    for f, src in enumerate(sorted((exp / "keypoints").iterdir())):
        if f in keep:
            doc = json.loads(src.read_text())
            if f in away:
                doc["people"] = []
            (folder / src.name).write_text(json.dumps(doc))
    return folder


def test_a_long_absence_splits_the_walk_into_segments_reconstructed_alone(long_export, capsys):
    tmp, exp, cmd = long_export
    # the walker in 0-9, away 10-12, back for 13-17 (too short), away 18-20, back for 21-30
    folder = _frames_of(exp, tmp / "split", range(31), away=(10, 11, 12, 18, 19, 20))
    result, joints = reconstruct(long_export, capsys, folder, "rec_split", "--max-gap", "2")
    assert result["frames"] == 31 and joints.shape == (31, 14, 3)
    segs = [{k: s[k] for k in ("first_frame", "last_frame", "frames", "reconstructed")} for s in result["segments"]]
    assert segs == [{"first_frame": 0, "last_frame": 9, "frames": 10, "reconstructed": True},
                    {"first_frame": 13, "last_frame": 17, "frames": 5, "reconstructed": False},
                    {"first_frame": 21, "last_frame": 30, "frames": 10, "reconstructed": True}]
    assert "shorter than 10 frames" in result["segments"][1]["why"] and result["segments"][1]["cost"] is None
    gone = np.r_[10:21]
    assert np.isnan(joints[gone]).all() and np.isfinite(np.delete(joints, gone, 0)).all()
    assert result["labels"][12] == "-" * 13 and result["path"][15] == -1 and result["candidates_per_frame"][19] == 0
    assert result["sagittal_angles_deg"]["right_knee"][14] is None
    held = result["refine"]["knowledge"]["per_frame"]          # the segments' reports joined
    assert len(held) == 31 and all(held[f] is None for f in range(10, 21))
    assert all(isinstance(held[f], list) for f in [*range(10), *range(21, 31)])
    csv = (tmp / "rec_split" / "joints3d.csv").read_text().splitlines()
    assert csv[1 + 14 * 11].startswith("11,NCK,nan,nan,nan")
    cost = 0.0
    for k, (a, b) in enumerate(((0, 10), (21, 31))):
        alone, part = reconstruct(long_export, capsys, _frames_of(exp, tmp / f"seg{a}", range(a, b)), f"rec_seg{a}")
        np.testing.assert_allclose(joints[a:b], part, atol=1e-9, rtol=0)
        assert result["segments"][2 * k]["cost"] == alone["cost"]
        assert result["labels"][a:b] == alone["labels"] and result["path"][a:b] == alone["path"]
        cost += alone["cost"]
    assert result["cost"] == pytest.approx(cost, rel=1e-12)
    # the soft DP's and the A*'s outputs joined over the segments too
    both, _ = reconstruct(long_export, capsys, folder, "rec_split_soft", "--max-gap", "2", "--no-refine",
                          "--soft", "0.05", "--solver", "both")
    probs = both["label_probability"]
    assert len(probs) == 31 and probs[15] == [None] * 13 and all(p is not None for p in probs[0] + probs[30])
    assert np.isfinite(both["soft_value"]) and both["soft_value"] <= both["cost"] + 1e-9     # soft-min <= min
    assert both["astar"]["cost"] == pytest.approx(both["exact_cost"], rel=1e-6)
    assert "refine" not in both and both["refined"] is False
    # nothing but short stretches: one line, exit 2, nothing written
    short = _frames_of(exp, tmp / "short", range(13), away=(5, 6, 7))
    _expect_error([cmd[0], str(short)] + cmd[2:] + ["--quiet", "--max-gap", "2"], capsys, tmp / "fail_short",
                  "frame_000000000005_keypoints.json", "no person", "3 frame(s)", "shorter than 10 frames",
                  "frames 0-4, 8-12")


def test_the_graph_built_window_by_window_gives_the_same_reconstruction(long_export, capsys):
    """reconstruct builds the candidates a window at a time unless the A* cross-check (--solver
    both) or --soft needs the whole graph: the same path, labels, cost, candidate report and
    joints either way, whatever the window.  (The whole graph from --solver both: --soft's
    compilation would add a minute.)"""
    tmp, exp, cmd = long_export
    whole, j_whole = reconstruct(long_export, capsys, cmd[1], "rec_whole", "--no-refine", "--solver", "both")
    assert whole["astar"]["cost"] == pytest.approx(whole["cost"], rel=1e-9)
    for window in ("5", "32"):
        built, j = reconstruct(long_export, capsys, cmd[1], f"rec_window{window}", "--no-refine", "--dp-window", window)
        assert built["path"] == whole["path"] and built["labels"] == whole["labels"]
        assert built["cost"] == pytest.approx(whole["cost"], rel=1e-9)
        assert built["candidates_per_frame"] == whole["candidates_per_frame"]
        assert built["filter_report"] == whole["filter_report"]
        np.testing.assert_array_equal(j, j_whole)


def test_height_alone_estimates_the_lengths_again_over_a_refined_first_pass(export, capsys, monkeypatch):
    """--height: the lengths from the 2-D points, then again with the depths of the whole
    pipeline's result under those (refined even under --no-refine), reported in result.json.
    The oracle: the same two steps by hand.  (4 frames: the reach bounds allowed from 3.)"""
    monkeypatch.setattr(lengths_module, "MIN_FRAMES", 3)
    tmp, exp, cmd = export
    seg_at = cmd.index("--segments")
    no_seg = cmd[:seg_at] + cmd[seg_at + 2:]
    result, _ = reconstruct((tmp, exp, no_seg), capsys, exp / "keypoints", "rec_h", "--height", "1.633", "--no-refine")
    assert result["segment_lengths_from"] == "estimated from the sequence for --height 1.633"
    assert result["timings_s"]["lengths_first_pass"] > 0 and result["refined"] is False
    camera = read_camera(exp / "camera.json")
    points = read_openpose(exp / "keypoints").joints2d
    first = estimate_lengths(points, camera, 1.633)
    (tmp / "first.json").write_text(json.dumps(first.as_dict()))
    seg_cmd = cmd[:seg_at + 1] + [str(tmp / "first.json")] + cmd[seg_at + 2:] + ["--traits", "population"]
    _, depth = reconstruct((tmp, exp, seg_cmd), capsys, exp / "keypoints", "rec_first")
    want = estimate_lengths(points, camera, 1.633, depth=depth[..., 2]).lengths
    got = BodyModel.from_dict(result["segment_lengths_m"]).lengths
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.abs(got - first.lengths).max() > 1e-4
    assert result["head_in_refinement"] is True and result["head_model"].endswith("head_model.json")
    # without a head model the standard one, scaled by the height, is a prior: left out of the fit
    at = no_seg.index("--head-model")
    no_head = no_seg[:at] + no_seg[at + 2:]
    bare, _ = reconstruct((tmp, exp, no_head), capsys, exp / "keypoints", "rec_h_bare", "--height", "1.633",
                          "--no-refine")
    assert bare["head_in_refinement"] is False
    # and scaled to agree with the lengths estimated (the second estimate's)
    lengths = BodyModel.from_dict(bare["segment_lengths_m"])
    head2d = read_openpose(exp / "keypoints").head2d
    _, scale = head_for_lengths(HeadModel.default(1.633), lengths, points, head2d, camera)
    assert bare["head_scale"] == pytest.approx(scale, rel=1e-12) and abs(scale - 1) > 1e-3
    assert bare["head_model"] == f"standard, scaled to --height 1.633 and by {scale:.4f} to agree with the estimated lengths"
    assert result["head_scale"] == 1.0


@pytest.mark.parametrize("gaps", [False, True])
def test_without_a_head_model_the_standard_head_is_scaled_to_the_segment_lengths(tmp_path, capsys, gaps):
    """A walker of 1.55 m given its lengths but no head model: the standard head (a 1.75 m
    adult's) is scaled to agree with the lengths and left out of the refinement.  Unscaled and
    in the fit it put the result 70 mm off, noise-free; scaled and out of it, 1.2 mm (60 frames).
    ``gaps``: one head point missing in every frame, a different one each frame (no frame has
    them all), filled as the head pose's tracks are."""
    seq = synthetic_walk("front-right", frames=30, params=WalkerParams(height=1.55))
    head_conf = np.ones(seq.head2d.shape[:2])
    if gaps:
        head_conf[np.arange(30), 1 + np.arange(30) % 5] = 0.0
    obs = Observations(seq.joints2d, seq.head2d, 30.0, np.ones(seq.joints2d.shape[:2]), head_conf)
    for name, text in export_files(seq, obs).items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    capsys.readouterr()
    assert main(["reconstruct", str(tmp_path / "keypoints"), "--camera", str(tmp_path / "camera.json"),
                 "--segments", str(tmp_path / "segments.json"), "--fps", "30", "--out", str(tmp_path / "rec"),
                 "--json", "--quiet", "--noise-floor", "0", *ONE_PASS]) == 0   # exact points: no detector's floor
    result = json.loads(capsys.readouterr().out)
    assert result["head_scale"] == pytest.approx(1.55 / 1.75, rel=0.005)
    assert result["head_in_refinement"] is False
    assert result["head_model"] == f"standard, scaled by {result['head_scale']:.4f} to agree with the segment lengths"
    joints = np.load(tmp_path / "rec" / "joints3d.npz")["joints3d"]
    assert 1000 * np.linalg.norm(joints - seq.joints3d, axis=-1).mean() < 5.0
