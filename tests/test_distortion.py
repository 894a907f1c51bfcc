"""Lens distortion: the inverse against cv2.undistortPoints and a round trip, and camera files
(JSON, YAML, OpenCV FileStorage YAML) with their errors."""

import json

import numpy as np
import pytest

from gaitjax._data.camera_file import opencv_json, opencv_yaml, read_camera_file
from gaitjax._errors import InputError
from gaitjax._model.camera import Camera
from gaitjax._model.distortion import Distortion, distort_pixels, undistort_pixels
from _extras import extra

CAM = Camera(1150.0, 1140.0, 655.0, 352.0)
LENSES = [Distortion(-0.2), Distortion(-0.28, 0.07, 0.001, -0.0008, 0.02), Distortion(0.1, -0.05, -0.002, 0.001)]


def pixels(n=500, seed=0):
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(0, 1280, n), rng.uniform(0, 720, n)], axis=-1)


@pytest.mark.parametrize("lens", LENSES)
def test_undistort_inverts_distort(lens):
    ideal = pixels()
    back = undistort_pixels(distort_pixels(ideal, CAM, lens), CAM, lens)
    np.testing.assert_allclose(back, ideal, atol=1e-9, rtol=0)


@pytest.mark.parametrize("lens", LENSES)
def test_undistort_matches_opencv(lens):
    cv2 = extra("cv2")
    dist = distort_pixels(pixels(), CAM, lens)
    want = cv2.undistortPoints(dist.reshape(-1, 1, 2), CAM.K, lens.coefficients, None, None, CAM.K,
                                   (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)).reshape(-1, 2)
    np.testing.assert_allclose(undistort_pixels(dist, CAM, lens), want, atol=1e-6, rtol=0)
    # and the forward model is OpenCV's: projectPoints of the rays gives the distorted pixels
    ideal = pixels()
    rays = np.concatenate([(ideal - [CAM.cx, CAM.cy]) / [CAM.fx, CAM.fy], np.ones((len(ideal), 1))], axis=1)
    proj, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), CAM.K, lens.coefficients)
    np.testing.assert_allclose(distort_pixels(ideal, CAM, lens), proj.reshape(-1, 2), atol=1e-8, rtol=0)


def test_nan_passes_and_no_distortion_is_the_identity():
    p = pixels(10)
    p[3] = np.nan
    out = undistort_pixels(p, CAM, Distortion(-0.2))
    assert np.isnan(out[3]).all() and np.isfinite(np.delete(out, 3, 0)).all()
    np.testing.assert_array_equal(undistort_pixels(p, CAM, Distortion()), p)


def test_camera_files_round_trip(tmp_path):
    lens = LENSES[1]
    for name, text in (("cam.yaml", opencv_yaml(CAM, lens)), ("cam.json", opencv_json(CAM, lens))):
        (tmp_path / name).write_text(text)
        cam, d = read_camera_file(tmp_path / name)
        assert cam == CAM and d == lens, name
    (tmp_path / "plain.json").write_text(json.dumps(CAM.as_dict()))
    assert read_camera_file(tmp_path / "plain.json") == (CAM, Distortion())


def test_opencv_filestorage_yaml_as_calibration_tools_write_it(tmp_path):
    # the layout of cv2.FileStorage (OpenCV's calibration sample): a header, !!opencv-matrix nodes,
    # "1." style numbers, data lists over several lines, other keys beside
    text = """%YAML:1.0
---
calibration_time: "Wed 16 Dec 2026 14:00:00 UTC"
image_width: 1280
image_height: 720
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.1500000000000000e+03, 0., 6.5500000000000000e+02, 0.,
       1.1400000000000000e+03, 3.5200000000000000e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -2.0000000000000001e-01, 0., 0., 0., 0. ]
avg_reprojection_error: 2.9e-01  # px
"""
    (tmp_path / "calib.yml").write_text(text)
    assert read_camera_file(tmp_path / "calib.yml") == (CAM, Distortion(-0.2))
    plain = """# a hand-written YAML camera
camera_matrix:
  - [1150, 0, 655]
  - [0, 1140, 352]
  - [0, 0, 1]
dist_coeffs: [-0.2, 0, 0, 0]
"""
    (tmp_path / "cam.yaml").write_text(plain)
    assert read_camera_file(tmp_path / "cam.yaml") == (CAM, Distortion(-0.2))
    yaml = extra("yaml")
    assert yaml.safe_load(plain)["camera_matrix"][1] == [0, 1140, 352]          # the same reading as PyYAML


def test_camera_file_errors(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("image_width: 1280\ndist_coeffs: [-0.2, 0, 0, 0, 0]\n")
    with pytest.raises(InputError, match=r"c.yaml: camera file has no camera matrix"):
        read_camera_file(f)
    f.write_text("camera_matrix: [1150, 0, 655, 0, 1140, 352, 0, 0, 1]\ndist_coeffs: [-0.2, 0, 0]\n")
    with pytest.raises(InputError, match=r"c.yaml: dist_coeffs: 3 distortion coefficients, expected 4 or 5"):
        read_camera_file(f)
    f.write_text("camera_matrix: [1150, 0, 655, 0, 1140, 352, 0, 0, 1]\ndist_coeffs: [-0.2, 0, 0, 0, 0, 0.1, 0, 0]\n")
    with pytest.raises(InputError, match=r"non-zero rational"):
        read_camera_file(f)
    f.write_text("camera_matrix: [1150, 0, 655, 0, 1140, 352, 0, 0]\n")
    with pytest.raises(InputError, match=r"camera_matrix has 8 numbers"):
        read_camera_file(f)
    j = tmp_path / "c.json"
    j.write_text(json.dumps({"camera_matrix": [[1150, 0, 655], [0, -5, 352], [0, 0, 1]]}))
    with pytest.raises(InputError, match=r"c.json: camera: focal lengths must be positive"):
        read_camera_file(j)
