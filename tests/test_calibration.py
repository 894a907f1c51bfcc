"""Calibration TOML (Pose2Sim / Anipose): the values, the floor from the extrinsics, choosing a
camera by name, and the errors (one line; exit 2 from the CLI)."""

import argparse
import pathlib

import numpy as np
import pytest

from gaitjax._data.calibration import read_calibrated_camera, read_calibration, rodrigues, select_camera
from gaitjax._data.camera_file import read_camera_file
from gaitjax._errors import InputError
from gaitjax.cli._floor import floor_from
from _extras import extra

CALIB = pathlib.Path(__file__).parent / "data" / "pose2sim" / "Calib_qualisys.toml"


def test_the_values_of_a_pose2sim_calibration():
    cams = read_calibration(CALIB)
    assert list(cams) == ["cam_01", "cam_02", "cam_03", "cam_04"]        # [metadata] is not a camera
    c = cams["cam_02"]
    assert (c.camera.fx, c.camera.fy, c.camera.cx, c.camera.cy) == (1673.729614265625, 1673.79724121875,
                                                                   534.494567875, 963.225891109375)
    assert c.distortion.coefficients.tolist() == [-0.000747609375, 0.00213728125, 1.51875e-05, 4.546875e-06, 0.0]
    assert c.translation.tolist() == [-0.11152829000000014, 0.7766184800000001, 3.0675519599999994]
    assert c.size == (1088.0, 1920.0)
    cv2 = extra("cv2")
    rv = np.array([1.34975875, 1.5963809099999993, -1.1983285799999999])     # cam_02's, from the file
    np.testing.assert_allclose(cams["cam_02"].rotation, cv2.Rodrigues(rv)[0], atol=1e-12)
    for r in np.random.default_rng(0).normal(0, 1.5, (5, 3)).tolist() + [[0.0, 0.0, 0.0], [1e-14, 0, 0]]:
        np.testing.assert_allclose(rodrigues(r), cv2.Rodrigues(np.array(r))[0], atol=1e-12)
    assert read_camera_file(CALIB, "cam02") == (cams["cam_02"].camera, cams["cam_02"].distortion)


def test_the_floor_is_the_world_plane_z_0():
    for c in read_calibration(CALIB).values():
        floor = c.floor()
        np.testing.assert_allclose(floor.up, c.rotation[:, 2], atol=1e-15)
        assert floor.height == pytest.approx(float(c.centre[2]))
        assert 1.6 < floor.height < 2.2 and 15 < floor.pitch_deg < 30         # the README's cameras
        world = np.array([[0.3, -0.2, 0.0], [0.3, -0.2, 1.0], [-1.0, 0.5, 1.75]])
        np.testing.assert_allclose(floor.heights(c.to_camera(world)), world[:, 2], atol=1e-12)
        assert c.floor(height=False).height is None


def test_projection_matches_opencv():
    cv2 = extra("cv2")
    c = read_calibrated_camera(CALIB, "cam_01")
    pts = np.array([[0.0, 0.0, 1.0], [0.2, -0.4, 0.1], [-0.3, 0.1, 1.6]])
    ref, _ = cv2.projectPoints(pts, cv2.Rodrigues(c.rotation)[0], c.translation, c.camera.K, c.distortion.coefficients)
    np.testing.assert_allclose(c.project(pts), ref.reshape(-1, 2), atol=1e-6)


ANIPOSE = """
[cam_0]
name = "A"
size = [1920, 1080]
matrix = [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]
distortions = [-0.1, 0.01, 0.0, 0.0, 0.0]
rotation = [1.5707963267948966, 0.0, 0.0]
translation = [0.0, 1.2, 3.0]

[cam_1]
name = "B12"
matrix = [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]
rotation = [1.5707963267948966, 0.0, 0.0]
translation = [0.5, 1.2, 3.0]

[metadata]
adjusted = false
"""


def test_names_are_matched_leniently(tmp_path):
    cams = read_calibration(CALIB)
    for name in ("cam_02", "cam02", "CAM-2", "cam 002", "2", "02"):
        assert select_camera(cams, name).name == "cam_02", name
    p = tmp_path / "anipose.toml"
    p.write_text(ANIPOSE)
    cams = read_calibration(p)
    assert select_camera(cams, "A").key == "cam_0" and select_camera(cams, "cam_0").name == "A"
    assert select_camera(cams, "b12").name == "B12" and select_camera(cams, "12").name == "B12"
    assert select_camera({"A": cams["A"]}, None).name == "A"                 # the only one
    # rotation (pi/2 about x): the world's z is the camera's -y, up the image, level
    np.testing.assert_allclose(cams["A"].floor().up, [0.0, -1.0, 0.0], atol=1e-12)
    assert cams["A"].floor().height == pytest.approx(1.2)            # the world origin 1.2 m down the image


def _one_line(fn, *args, words=()):
    with pytest.raises(InputError) as exc:
        fn(*args)
    msg = str(exc.value)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, (w, msg)
    return msg


BAD = [
    ("[cam_1\nmatrix = 1", ["bad.toml", "not a TOML calibration"]),
    ("[metadata]\nerror = 0.0\n", ["no camera"]),
    (ANIPOSE.replace("rotation = [1.5707963267948966, 0.0, 0.0]\ntranslation = [0.0, 1.2, 3.0]",
                     "rotation = [1.0, 2.0]\ntranslation = [0.0, 1.2, 3.0]", 1), ["[cam_0]", "'rotation' has shape [2]"]),
    (ANIPOSE.replace("[0.0, 1000.0, 540.0]", "[3.0, 1000.0, 540.0]", 1), ["[cam_0]", "no skew"]),
    (ANIPOSE.replace('name = "A"', 'name = "A"\nfisheye = true'), ["[cam_0]", "fisheye"]),
    (ANIPOSE.replace('translation = [0.0, 1.2, 3.0]', 'translation = [0.0, "x", 3.0]'), ["[cam_0]", "numbers"]),
    (ANIPOSE.replace('distortions = [-0.1, 0.01, 0.0, 0.0, 0.0]', 'distortions = [-0.1, 0.01, 0.0]'),
     ["[cam_0]", "3 distortion coefficients"]),
    (ANIPOSE.replace('name = "B12"', 'name = "A"'), ["two cameras named 'A'"]),
]


@pytest.mark.parametrize("text, words", BAD)
def test_bad_calibrations_are_one_line_errors(tmp_path, text, words):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    _one_line(read_calibration, p, words=words)


def test_choosing_a_camera_errors(tmp_path):
    cams = read_calibration(CALIB)
    _one_line(select_camera, cams, None, words=["4 cameras", "cam_01, cam_02, cam_03, cam_04", "--camera-name"])
    _one_line(select_camera, cams, "cam05", words=["no camera named 'cam05'", "cam_01, cam_02, cam_03, cam_04"])
    p = tmp_path / "two.toml"
    p.write_text(ANIPOSE.replace('name = "B12"', 'name = "cam_1"').replace('name = "A"', 'name = "x1"'))
    _one_line(select_camera, read_calibration(p), "1", words=["matches 2 cameras", "x1", "cam_1"])
    _one_line(read_camera_file, tmp_path / "missing.toml", words=["missing.toml", "cannot read"])
    (tmp_path / "cam.json").write_text('{"fx": 1000, "fy": 1000, "cx": 640, "cy": 360}')
    _one_line(read_camera_file, tmp_path / "cam.json", "cam02", words=["--camera-name cam02", "not a calibration"])
    upside = tmp_path / "upside.toml"
    upside.write_text(ANIPOSE.replace("rotation = [1.5707963267948966, 0.0, 0.0]", "rotation = [-1.5707963267948966, 0.0, 0.0]", 1))
    _one_line(read_calibration(upside)["A"].floor, words=["camera A", "floor", "points down the image"])


def _args(**kw):
    base = dict(camera=str(CALIB), camera_name="cam02", pitch=None, floor_normal=None, camera_height=None,
                quiet=True, json=False)
    return argparse.Namespace(**(base | kw))


def test_reconstruct_takes_the_floor_from_the_calibration_unless_told():
    cam = read_calibrated_camera(CALIB, "cam02")
    f = floor_from(_args())
    np.testing.assert_allclose(f.up, cam.rotation[:, 2], atol=1e-15)
    assert f.height == pytest.approx(cam.centre[2])
    f = floor_from(_args(pitch=10.0))                                   # the given up, the calibration's height
    assert f.pitch_deg == pytest.approx(10.0) and f.height == pytest.approx(cam.centre[2])
    f = floor_from(_args(camera_height=2.5))                            # the calibration's up, the given height
    np.testing.assert_allclose(f.up, cam.rotation[:, 2], atol=1e-15)
    assert f.height == 2.5
    assert floor_from(_args(camera="cam.json", camera_name=None)) is None
