"""The floor frame: against the world frame a camera pose was made from."""

import numpy as np
import pytest

from gaitjax._data.walker import camera_pose
from gaitjax._errors import InputError
from gaitjax._model.floor import Floor


def _roll(R: np.ndarray, deg: float) -> np.ndarray:
    """World -> camera rotation ``R`` turned by ``deg`` about the optical axis."""
    a = np.deg2rad(deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return Rz @ R


@pytest.mark.parametrize("azimuth,pitch", [(0.0, 0.0), (40.0, 12.0), (135.0, 30.0), (270.0, -8.0)])
def test_pitch_gives_the_world_up_and_heights_above_the_ground(azimuth, pitch):
    target, height = np.array([0.3, 0.9, -0.4]), 2.1
    R, centre = camera_pose(azimuth, target, 5.0, height, pitch)
    floor = Floor.from_pitch(pitch, height)
    np.testing.assert_allclose(floor.up, R @ [0.0, 1.0, 0.0], atol=1e-12)
    assert floor.pitch_deg == pytest.approx(pitch, abs=1e-9)
    world = np.random.default_rng(0).uniform([-2, 0, -2], [2, 2, 2], (50, 3))
    cam = (world - centre) @ R.T
    f = floor.to_floor(cam)
    np.testing.assert_allclose(f[:, 1], world[:, 1], atol=1e-12)              # heights above the ground
    np.testing.assert_allclose(floor.heights(cam), world[:, 1], atol=1e-12)
    # the same points up to a turn about the vertical and a level shift: horizontal distances kept
    d = lambda p: np.linalg.norm(p[:, None, [0, 2]] - p[None, :, [0, 2]], axis=-1)  # noqa: E731
    np.testing.assert_allclose(d(f), d(world), atol=1e-12)
    # the origin is on the ground below the camera, which is at (0, height, 0)
    np.testing.assert_allclose(floor.to_floor(np.zeros(3)), [0.0, height, 0.0], atol=1e-12)


def test_a_rolled_camera_needs_the_normal_and_gets_the_same_heights():
    R, centre = camera_pose(60.0, np.array([0.0, 0.9, 0.0]), 4.0, 1.4, 20.0)
    R = _roll(R, 15.0)
    floor = Floor.from_normal(3.0 * (R @ [0.0, 1.0, 0.0]), 1.4)            # any length
    world = np.random.default_rng(1).uniform([-2, 0, -2], [2, 2, 2], (30, 3))
    f = floor.to_floor((world - centre) @ R.T)
    np.testing.assert_allclose(f[:, 1], world[:, 1], atol=1e-12)
    rot = floor.rotation()
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    # the pitch alone, ignoring the roll, would put the heights wrong
    wrong = Floor.from_pitch(floor.pitch_deg, 1.4).to_floor((world - centre) @ R.T)
    assert np.abs(wrong[:, 1] - world[:, 1]).max() > 0.05


@pytest.mark.parametrize("make,match", [
    (lambda: Floor.from_normal([0.0, 1.0, 0.0]), "points down the image"),
    (lambda: Floor.from_normal([0.0, 0.0, 0.0]), "not all zero"),
    (lambda: Floor.from_normal([1.0, -0.05, 0.0]), "camera's x axis"),
    (lambda: Floor.from_normal([0.0, -1.0, np.nan]), "finite"),
    (lambda: Floor.from_pitch(85.0), r"\(-80, 80\)"),
    (lambda: Floor.from_pitch(10.0, 0.0), "camera height"),
    (lambda: Floor.from_pitch(10.0).to_floor(np.zeros(3)), "height above the floor"),
])
def test_bad_floors_are_input_errors(make, match):
    with pytest.raises(InputError, match=match):
        make()
