"""The body model's neck from the shoulders' midpoint (``_perception.neck``): where a format's NCK
is that midpoint, the neck is put back where the lengths place it, so the torso is not tilted
in depth to make up the length the midpoint loses."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitjax import BodyModel, Settings, WalkerParams, synthetic_walk
from gaitjax._data.corruption import detector_points
from gaitjax._metrics import field_metrics
from gaitjax._model.body import JOINT_INDEX as J
from gaitjax._perception.neck import model_neck, neck_coefficients, with_model_neck
from gaitjax._pipeline import Observations, interpret
from gaitjax._settings import RefineSettings


def _posture(neck=(0.01, 0.05, 0.0)):
    """One posture [14, 3] whose torso is RSH (0.18, 0, 0), LSH (-0.18, 0, 0), PEL (0, -0.5, 0)
    and NCK ``neck``; the limbs hang anywhere off it."""
    x = np.zeros((14, 3))
    x[J["RSH"]], x[J["LSH"]], x[J["PEL"]], x[J["NCK"]] = (0.18, 0, 0), (-0.18, 0, 0), (0, -0.5, 0), neck
    for name, at in (("REB", (0.2, -0.3, 0.05)), ("LEB", (-0.2, -0.3, 0.0)), ("RWR", (0.22, -0.55, 0.1)),
                     ("LWR", (-0.2, -0.56, -0.05)), ("RHP", (0.09, -0.55, 0)), ("LHP", (-0.09, -0.55, 0)),
                     ("RKN", (0.1, -0.95, 0.05)), ("LKN", (-0.1, -0.96, -0.03)), ("RAK", (0.1, -1.35, 0.0)),
                     ("LAK", (-0.1, -1.36, -0.1))):
        x[J[name]] = at
    return x


def _midpoint(x):
    """``x [..., 14, 3]`` with NCK at the shoulders' midpoint (the detector's neck, no other offset)."""
    return detector_points(x, 0.0, 0.0, "shoulders")


def test_the_coefficients_of_a_torso_of_known_shape():
    """NCK - MS = alpha (MS - PEL) + gamma (RSH - LSH) + beta n: (0.01, 0.05) = alpha (0, 0.5) +
    gamma (0.36, 0), so alpha 0.1 and gamma 0.01 / 0.36; beta is the neck's distance off the
    plane; a T-shaped torso has none of them."""
    a, g, b = neck_coefficients(BodyModel.from_positions(_posture()[None]))
    assert a == pytest.approx(0.1, abs=1e-12) and g == pytest.approx(0.01 / 0.36, abs=1e-12) and b < 1e-6
    _, _, b = neck_coefficients(BodyModel.from_positions(_posture((0.01, 0.05, 0.02))[None]))
    assert b == pytest.approx(0.02, abs=1e-9)
    assert np.allclose(neck_coefficients(BodyModel.default(1.7)), 0.0, atol=1e-12)
    # lengths measured to the shoulders' midpoint add up exactly (NCK-RSH + NCK-LSH = RSH-LSH; the
    # real trial's TRC gives 0.1663 + 0.1663 = 0.3325): no error from the rounding, nothing moves
    flat = BodyModel.default(1.7).as_dict()
    flat["NCK-RSH"] = flat["NCK-LSH"] = 0.1663
    flat["RSH-LSH"] = 0.1663 + 0.1663
    assert np.allclose(neck_coefficients(BodyModel.from_dict(flat)), 0.0, atol=1e-9)
    flat["RSH-LSH"] = 0.36                                    # wider than the neck reaches: on the line
    assert np.allclose(neck_coefficients(BodyModel.from_dict(flat)), 0.0, atol=1e-9)


def test_the_neck_comes_back_exactly_through_an_affine_camera_and_nearly_through_a_pinhole():
    """The posture turned every which way: seen orthographically, the shoulders' midpoint is moved
    to the neck's own pixels (to 1e-9 px).  Upright, through a pinhole 5 m away at f = 1000 px,
    within 1.2 px (the pinhole's share, what the affine combination leaves out), where the
    midpoint itself is 8.5 px off or more."""
    x = _posture()
    body = BodyModel.from_positions(x[None])
    rot = Rotation.random(200, random_state=0).as_matrix()
    world = np.einsum("nij,kj->nki", rot, x)                                     # [200, 14, 3]
    mid = _midpoint(world)
    ortho = 1000.0 * world[..., :2]
    got = model_neck(1000.0 * mid[..., :2], body)
    np.testing.assert_allclose(got[:, J["NCK"]], ortho[:, J["NCK"]], rtol=0, atol=1e-9)
    others = [j for j in range(14) if j != J["NCK"]]
    assert np.array_equal(got[:, others], 1000.0 * mid[:, others, :2])
    # a walker's torso: turned about the vertical any way, tilted up to 20 degrees, 1 m off the axis
    rng = np.random.default_rng(1)
    upright = Rotation.from_euler("yxz", np.c_[rng.uniform(0, 360, 200), rng.uniform(-20, 20, (200, 2))],
                                  degrees=True).as_matrix()
    shift = np.array([1.0, 0.0, 5.0])
    cam, mid_cam = (np.einsum("nij,kj->nki", upright, p) + shift for p in (x, _midpoint(x)))

    def pinhole(p):
        return 1000.0 * p[..., :2] / p[..., 2:]
    true_px = pinhole(cam)[:, J["NCK"]]
    got = model_neck(pinhole(mid_cam), body)[:, J["NCK"]]
    assert np.linalg.norm(got - true_px, axis=-1).max() < 1.2       # the pinhole's share: under 6 mm at 5 m
    assert np.linalg.norm(pinhole(mid_cam)[:, J["NCK"]] - true_px, axis=-1).min() > 8.5


def test_a_frame_missing_a_shoulder_or_the_pelvis_keeps_its_neck():
    x = _posture()
    body = BodyModel.from_positions(x[None])
    px = np.repeat(1000.0 * x[None, :, :2], 3, 0)
    px[:, J["NCK"]] = 0.5 * (px[:, J["RSH"]] + px[:, J["LSH"]])
    px[1, J["PEL"]] = np.nan
    px[2, J["LSH"]] = np.nan
    got = model_neck(px, body)
    np.testing.assert_allclose(got[0, J["NCK"]], 1000.0 * x[J["NCK"], :2], atol=1e-9)
    assert np.array_equal(got[1:, J["NCK"]], px[1:, J["NCK"]])


@pytest.fixture(scope="module")
def midpoint_walk():
    """A walker whose shoulders sit 5 cm below its neck (as on the CMU rig), front-right,
    noise-free, with NCK and the head's neck point at the shoulders' midpoint, as COCO's reader
    makes them."""
    seq = synthetic_walk("front-right", frames=30, params=WalkerParams(shoulder_drop=0.05))
    j2 = seq.camera.project(_midpoint(seq.joints3d), "joint")
    h2 = seq.head2d.copy()
    h2[:, 0] = j2[:, J["NCK"]]
    return seq, Observations(j2, h2, seq.fps, neck_midpoint=True)


def test_with_model_neck_moves_the_joint_once_and_leaves_the_head_alone(midpoint_walk):
    seq, obs = midpoint_walk
    got = with_model_neck(obs, seq.body)
    err = np.linalg.norm(got.joints2d[:, J["NCK"]] - seq.joints2d[:, J["NCK"]], axis=-1)
    before = np.linalg.norm(obs.joints2d[:, J["NCK"]] - seq.joints2d[:, J["NCK"]], axis=-1)
    assert before.min() > 8.0 and err.max() < 1.2                    # px: 5 cm at 5 m; then the pinhole and the turning girdle
    others = [j for j in range(14) if j != J["NCK"]]
    assert np.array_equal(got.joints2d[:, others], obs.joints2d[:, others])
    assert got.neck_midpoint and np.array_equal(got.head2d, obs.head2d, equal_nan=True)
    np.testing.assert_array_equal(with_model_neck(got, seq.body).joints2d, got.joints2d)
    plain = dataclasses.replace(obs, neck_midpoint=False)
    assert with_model_neck(plain, seq.body) is plain


def test_a_midpoint_neck_no_longer_tilts_the_torso(midpoint_walk):
    """The discrete stage, noise-free: with the midpoint taken as the body's neck the torso leant
    28 degrees, the root was 240 mm off and the joints 136 mm root-relative (the code before
    ``neck``); with the model's neck 0.5 degrees, 1.4 and 3.6 mm (0.1 from the true neck)."""
    seq, obs = midpoint_walk
    settings = Settings(refine=RefineSettings(enabled=False))
    interp = interpret(obs, seq.body, seq.camera, seq.head, settings)
    m = field_metrics(interp.joints3d, seq.joints3d)
    truth = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head, settings)
    t = field_metrics(truth.joints3d, seq.joints3d)
    assert m["lean_error_deg"] < 1.0 and m["root_error_mm"] < 15.0 and m["rootrel_mpjpe_mm"] < t["rootrel_mpjpe_mm"] + 6.0
