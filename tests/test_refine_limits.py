"""The refinement's joint limits: the angles as the discrete stage measures them, one-sided
residuals against a numpy reference and their gradients, a knee pulled backwards by the 2-D
points kept within its limit, and a possible walk not moved at all."""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import InputError, synthetic_walk
from gaitjax._continuous.refine import refine
from gaitjax._data.bvh_joints import load_bvh_joints
from gaitjax._data.mocap import mocap_sequence
from gaitjax._model.body import JOINT_INDEX as J
from gaitjax._model.frames import flexion_deg, sagittal_angles, torso_frame
from gaitjax._model.geometry import so3_exp
from gaitjax._model.joint_limits import LIMIT_NAMES, JointLimits, limit_angles, limit_report, limit_residuals
from gaitjax._settings import RefineSettings


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk("front-right", frames=24, noise_px=0.0)


def _angles_np(pos):
    """Reference angles (degrees) from ``frames``' own functions, ``LIMIT_NAMES`` order."""
    sag = sagittal_angles(pos)
    forward, up, left = torso_frame(pos)
    out = [flexion_deg(pos, "RHP", "RKN", "RAK"), flexion_deg(pos, "LHP", "LKN", "LAK"),
           -flexion_deg(pos, "RSH", "REB", "RWR"), -flexion_deg(pos, "LSH", "LEB", "LWR"),
           sag["right_hip"], sag["left_hip"]]
    for s, outwards in (("R", -left), ("L", left)):
        t = pos[..., J[f"{s}KN"], :] - pos[..., J[f"{s}HP"], :]
        t = t / np.linalg.norm(t, axis=-1, keepdims=True)
        out.append(np.degrees(np.arcsin(np.sum(t * outwards, -1))))
    return np.stack(out, -1)


def _residuals_np(pos, limits: JointLimits, sigma_deg: float):
    lo, hi = np.degrees(limits.as_array())
    a = _angles_np(pos)
    return (np.maximum(a - hi, 0.0) + np.maximum(lo - a, 0.0)) / sigma_deg


def _turned(pos, pivot, moved, turn_deg):
    """``pos`` with joints ``moved`` turned about the torso's left axis at joint ``pivot`` by
    ``turn_deg`` (degrees, per frame or one): a knee's flexion grows by it, a hip's by minus it."""
    out = pos.copy()
    left = torso_frame(pos)[2]
    turn = np.radians(np.broadcast_to(turn_deg, pos.shape[:1]))
    R = np.asarray(so3_exp(jnp.asarray(left * turn[:, None])))
    c = pos[:, J[pivot]]
    for j in moved:
        out[:, J[j]] = c + np.einsum("nij,nj->ni", R, pos[:, J[j]] - c)
    return out


def _bent(pos, knee_deg):
    """``pos`` with its right knee's flexion made ``knee_deg`` (degrees, per frame or one)."""
    return _turned(pos, "RKN", ["RAK"], knee_deg - _angles_np(pos)[:, 0])


def test_angles_and_residuals_match_numpy(walk):
    """Inside and beyond the ranges: angles as ``frames`` measures them, residuals against a
    numpy reference, zero inside; the gradient of the squared hinge by autodiff against central
    differences of the numpy reference at a hyperextended knee, and exactly zero inside."""
    lim = JointLimits()
    x = walk.joints3d[:6].copy()
    x[1] = _bent(x, -40.0)[1]                                    # knee hyperextended
    x[2] = _bent(x, 170.0)[2]                                    # knee beyond its flexion
    x[3] = _turned(x, "RHP", ["RKN", "RAK"], 60.0)[3]           # the right thigh 40-80 degrees behind
    np.testing.assert_allclose(np.degrees(limit_angles(x)), _angles_np(x), atol=1e-9)
    np.testing.assert_allclose(np.asarray(limit_angles(jnp.asarray(x), jnp)), limit_angles(x), atol=1e-12)
    want = _residuals_np(x, lim, 2.0)
    got = np.asarray(limit_residuals(jnp.asarray(x), jnp.asarray(lim.as_array()), np.radians(2.0), jnp))
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert (want[0] == 0).all() and want[1, 0] == pytest.approx(15.0, abs=0.05) and want[2, 0] == pytest.approx(7.5, abs=0.05)
    assert want[3, LIMIT_NAMES.index("right_hip_flexion")] > 2.0

    def cost(p):
        return 0.5 * jnp.sum(limit_residuals(p, jnp.asarray(lim.as_array()), np.radians(2.0), jnp) ** 2)

    def cost_np(p):
        return 0.5 * np.sum(_residuals_np(p[None], lim, 2.0) ** 2)

    for frame, inside in ((1, False), (0, True)):
        g = np.asarray(jax.grad(cost)(jnp.asarray(x[frame])))
        num = np.zeros_like(g)
        for j in range(14):
            for k in range(3):
                e = np.zeros_like(g)
                e[j, k] = 1e-6
                num[j, k] = (cost_np(x[frame] + e) - cost_np(x[frame] - e)) / 2e-6
        if inside:
            assert (g == 0).all() and (num == 0).all()
        else:
            assert np.abs(g).max() > 1.0
            np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("kw", [{"knee_deg": (10.0, -10.0)}, {"elbow_deg": (0.0, float("nan"))},
                                {"hip_flexion_deg": (-30.0,)}, {"hip_abduction_deg": "wide"}])
def test_bad_limits_are_input_errors(kw):
    with pytest.raises(InputError, match="joint limits"):
        JointLimits(**kw)


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_real_walks_lie_inside_the_limits(walk_name):
    """The three captured walks, every frame, at least 5 degrees inside every range: the limits
    act on impossible postures only."""
    bvh = load_bvh_joints(f"tests/data/cmu/{walk_name}.bvh", "cmu-daz", units="cm", fps=30.0)
    seq, _ = mocap_sequence(bvh, "front-right", distance=5.0, height=1.2, focal_px=1000.0)
    lo, hi = np.degrees(JointLimits().as_array())
    a = _angles_np(seq.joints3d)
    assert (a >= lo + 5.0).all() and (a <= hi - 5.0).all(), dict(zip(LIMIT_NAMES, zip(a.min(0), a.max(0))))


def test_a_knee_the_points_bend_backwards_stays_within_its_limit():
    """2-D points of a right knee bent 37-88 degrees backwards (a side view, where no other depth
    fits them): without the limits the fit keeps the knee there; with them every frame's knee
    is within 1.5 sigmas (1 degree) of -10 degrees, and every other angle too."""
    w = synthetic_walk("side", frames=24, noise_px=0.0)
    bad = _bent(w.joints3d, -(_angles_np(w.joints3d)[:, 0] + 30.0))
    assert (_angles_np(bad)[:, 0] < -35).all()
    uv = w.camera.intrinsics().project(bad)
    kw = dict(pixel_sigma=2.0, head=False, rounds=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        off = refine(bad, uv, w.body, w.camera, w.fps, limits=False, **kw)
        on = refine(bad, uv, w.body, w.camera, w.fps, **kw)
    assert _angles_np(off.joints3d)[:, 0].max() < -30.0
    a = _angles_np(on.joints3d)
    lo, hi = np.degrees(JointLimits().as_array())
    assert (a > lo - 1.5).all() and (a < hi + 1.5).all(), a[:, 0]
    assert on.stop["shares"]["limits"] > 0


def test_limits_do_not_move_a_possible_walk(walk):
    """Noise-free, the default refinement with the limits on and off: the same answer (to the last
    bit: inside the ranges the residuals and their Jacobian are zero).  A knee limit tighter than
    the walk's knee (at most 30 degrees of flexion, the walk reaches 58) does move it."""
    kw = dict(pixel_sigma=1.0, head=False, rounds=1)
    on = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, **kw)
    off = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, limits=False, **kw)
    assert np.abs(on.joints3d - off.joints3d).max() < 1e-12
    assert on.stop["shares"]["limits"] == 0.0
    tight = RefineSettings(joint_limits=JointLimits(knee_deg=(-10.0, 30.0)), **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        moved = refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps, tight)
    assert np.abs(moved.joints3d - on.joints3d).max() > 0.01
    assert _angles_np(moved.joints3d)[:, :2].max() < _angles_np(on.joints3d)[:, :2].max() - 10.0


def test_limit_report_counts_a_knee_bent_backwards(walk):
    """``limit_report`` (the sweeps' "outside joint limits"): a possible walk has no frame
    outside; a right knee turned to 30 degrees of hyperextension in three frames is 20 degrees past
    its -10 limit there, and nothing else moves."""
    pos = walk.joints3d
    assert limit_report(pos) == {"frames": 0, "worst_deg": 0.0, "by_angle": {}}
    flex = flexion_deg(pos, "RHP", "RKN", "RAK")
    turn = np.zeros(len(pos))
    turn[[3, 4, 9]] = -30.0 - flex[[3, 4, 9]]
    bent = _turned(pos, "RKN", ["RAK"], turn)
    rep = limit_report(bent)
    assert rep["frames"] == 3 and rep["by_angle"] == {"right_knee": 3}
    assert rep["worst_deg"] == pytest.approx(20.0, abs=0.05)     # the leg is not exactly in the torso's plane
    # Grazing a range by less than the tolerance is not counted, though its excess is reported.
    turn[[3, 4, 9]] = -10.5 - flex[[3, 4, 9]]
    rep = limit_report(_turned(pos, "RKN", ["RAK"], turn))
    assert rep["frames"] == 0 and rep["worst_deg"] == pytest.approx(0.5, abs=0.05)
