"""The noise stage: the tracks' noise, gaps and outliers, the walker's frame, the corruption
model, confidences, and the field's metrics (PA-MPJPE, root-relative, the error budget)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitjax import InputError, synthetic_walk
from gaitjax._data.corruption import corrupt
from gaitjax._metrics import (DECISIVE_M, decisive_limb_label_accuracy, depth_separation, error_budget,
                              field_metrics, procrustes_align, torso_lean_error)
from gaitjax._model.body import JOINT_INDEX, LABELLED_JOINTS
from gaitjax._model.walker_priors import ARM_RESIDUALS, FOREARM_RESIDUALS, N_RESIDUALS, WalkerPriors, walker_residuals
from gaitjax._perception.tracks import clean_tracks, fill_gaps, pixel_noise
from gaitjax._perception.walker_frame import estimate_up, frame_from_posture, track_velocity, walker_frame
from gaitjax._pipeline import Observations


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk("front-right", frames=60, noise_px=0.0)


@pytest.mark.parametrize("sigma", [1.0, 2.0, 5.0])
def test_pixel_noise_recovers_gaussian_noise(walk, sigma):
    rng = np.random.default_rng(int(sigma))
    uv = walk.joints2d + rng.normal(0, sigma, walk.joints2d.shape)
    assert pixel_noise(uv) == pytest.approx(sigma, rel=0.12)
    # noise-free tracks read as (nearly) noise-free: walking's own curvature only
    assert pixel_noise(walk.joints2d) < 0.5
    # heavy tails do not inflate it (a median, not a mean)
    uv[::7, 3] += 80.0
    assert pixel_noise(uv) == pytest.approx(sigma, rel=0.2)


def test_fill_gaps_interpolates_and_holds_the_ends():
    uv = np.arange(10, dtype=float)[:, None, None] * np.ones((10, 1, 2))
    bad = np.zeros((10, 1), bool)
    bad[[0, 1, 4, 5, 9], 0] = True
    out = fill_gaps(uv, bad)
    np.testing.assert_allclose(out[:, 0, 0], [2, 2, 2, 3, 4, 5, 6, 7, 8, 8])


def test_clean_tracks_replaces_outliers_and_gaps_only(walk):
    rng = np.random.default_rng(0)
    uv = walk.joints2d + rng.normal(0, 1.0, walk.joints2d.shape)
    conf = np.ones(uv.shape[:2])
    uv[10, 5] += [45.0, -30.0]
    uv[30:33, 12] = np.nan
    conf[30:33, 12] = 0.0
    out, replaced = clean_tracks(uv, conf, 1.0)
    assert replaced[10, 5] and replaced[30:33, 12].all()
    assert replaced.sum() <= 8                                     # a few neighbours at most
    assert np.linalg.norm(out[10, 5] - walk.joints2d[10, 5]) < 5.0
    assert np.isfinite(out).all()
    np.testing.assert_array_equal(out[~replaced], uv[~replaced])


def test_track_velocity_is_exact_on_a_line():
    t = np.arange(20, dtype=float)[:, None]
    track = np.array([1.0, 0.0, -2.0]) * t + 3.0
    np.testing.assert_allclose(track_velocity(track, 4), np.tile([1.0, 0.0, -2.0], (20, 1)), atol=1e-12)


def test_estimate_up_is_perpendicular_to_the_travel(walk):
    """On a straight walk the velocities fix up up to a turn about the travel line; the hint
    fixes the rest, and a hint 10 degrees off moves up by under a degree in the velocity's plane."""
    x = walk.joints3d
    up, fwd = frame_from_posture(x)
    assert np.abs(fwd @ up).max() < 1e-9
    pel = x[:, JOINT_INDEX["PEL"]]
    travel = (pel[-1] - pel[0]) / np.linalg.norm(pel[-1] - pel[0])
    assert abs(up @ travel) < 0.02
    torso = (x[:, 0] - x[:, JOINT_INDEX["PEL"]]).mean(0)
    assert up @ torso > 0
    # a curved path: forward follows the turn, frame by frame
    ang = np.linspace(0, np.pi / 2, 90)
    track = np.stack([np.sin(ang) * 3, np.zeros(90), np.cos(ang) * 3], -1)
    up2, fwd2 = walker_frame(track, np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    assert abs(abs(up2[1]) - 1) < 1e-6
    heading = np.degrees(np.arctan2(fwd2[:, 0], fwd2[:, 2]))
    assert np.ptp(heading) > 60.0                                  # it turns with the walk
    assert estimate_up(np.tile([1.0, 0.0, 0.0], (5, 1)), np.array([0.0, 1.0, 0.0])) @ [0.0, 1.0, 0.0] > 0.999


def test_walker_residuals_numpy_and_jax_agree_and_see_a_flipped_girdle(walk):
    import jax.numpy as jnp
    x = walk.joints3d
    up, fwd = frame_from_posture(x)
    p = WalkerPriors()
    r_np = walker_residuals(x, up, fwd, p, xp=np)
    r_jx = np.asarray(walker_residuals(jnp.asarray(x), jnp.asarray(up), jnp.asarray(fwd), p, xp=jnp))
    assert r_np.shape == (60, N_RESIDUALS)
    np.testing.assert_allclose(r_jx, r_np, rtol=1e-9, atol=1e-12)
    flipped = x.copy()
    flipped[:, [JOINT_INDEX["RSH"], JOINT_INDEX["LSH"]]] = flipped[:, [JOINT_INDEX["LSH"], JOINT_INDEX["RSH"]]]
    assert (walker_residuals(flipped, up, fwd, p, xp=np) ** 2).sum() > 10 * (r_np ** 2).sum()


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_swing_knowledge_holds_on_real_walks_and_sees_a_limb_mirrored_in_depth(walk_name):
    """Rules 1-2 in the walker's frame: the mean fore-aft swing of the two upper arms and of the
    two thighs stays near its mean on every real walk (|r| <= 2.5 tolerances); a left arm or a
    left leg swinging more than 12 degrees ahead, mirrored in depth (swinging back for forwards),
    moves it by nearly 12 degrees (over 0.9 x 12 degrees in units of its tolerance)."""
    import pathlib
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._model.frames import world_to_walker
    path = pathlib.Path(__file__).parent / "data" / "cmu" / f"{walk_name}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10)
    x = np.asarray(bvh.joints) @ world_to_walker(np.asarray(bvh.joints), bvh.up_axis).T  # X forward, Y up
    up, fwd = np.array([0.0, 1.0, 0.0]), np.tile([1.0, 0.0, 0.0], (len(x), 1))
    r = walker_residuals(x, up, fwd)[:, -2:]
    assert np.abs(r).max() <= 2.5
    J = JOINT_INDEX
    p = WalkerPriors()
    for k, (root, limb, tol) in enumerate(((J["LSH"], (J["LEB"], J["LWR"]), p.arm_swing_deg),
                                           (J["LHP"], (J["LKN"], J["LAK"]), p.thigh_swing_deg))):
        d = x[:, limb[0]] - x[:, root]
        ahead = d[:, 0] / np.linalg.norm(d, axis=-1) > np.sin(np.radians(12.0))
        if not ahead.any():
            continue                                   # 16_15's arms never swing that far
        mirrored = x.copy()
        mirrored[:, limb, 0] = 2.0 * x[:, [root], 0] - x[:, limb, 0]
        r2 = walker_residuals(mirrored, up, fwd)[:, -2 + k]
        assert np.all(r[ahead, k] - r2[ahead] > 0.9 * 12.0 / tol)


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_the_discrete_forearm_tolerance_takes_every_real_forearm_for_near_the_plane(walk_name):
    """The discrete stage's candidates lie on the rays and cannot lean towards the prior, so its
    forearm plane tolerance (``DISCRETE_PRIORS``, 24 degrees) keeps every real forearm within 1.5
    tolerances; the refinement's 12 degrees would put 08_08's at 1.9 and 07_03's at 2.6."""
    import pathlib
    from gaitjax._candidates.knowledge import DISCRETE_PRIORS
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._model.frames import world_to_walker
    path = pathlib.Path(__file__).parent / "data" / "cmu" / f"{walk_name}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10)
    x = np.asarray(bvh.joints) @ world_to_walker(np.asarray(bvh.joints), bvh.up_axis).T  # X forward, Y up
    up, fwd = np.array([0.0, 1.0, 0.0]), np.tile([1.0, 0.0, 0.0], (len(x), 1))
    plane = walker_residuals(x, up, fwd, DISCRETE_PRIORS)[:, FOREARM_RESIDUALS][:, ::2]
    assert np.abs(plane).max() <= 1.5


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_forearm_knowledge_holds_on_real_walks_and_sees_a_wrist_mirrored_in_depth(walk_name):
    """The forearms in the walker's frame: on every real walk the forearm stays near the sagittal
    plane and ahead of the upper arm's line (|r| <= 2.5 tolerances).  A wrist mirrored in depth
    (the other point of its ray at the forearm's length from the elbow, what a flipped label
    gives) from the front, the back-right and behind leaves it: over the frames where the two
    points lie 5 cm apart, its residuals' squares grow by over 4 on average (two tolerances)."""
    import pathlib
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._data.mocap import mocap_sequence
    from gaitjax._model.geometry import unit
    path = pathlib.Path(__file__).parent / "data" / "cmu" / f"{walk_name}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10, frames=60)
    J = JOINT_INDEX
    for yaw in (0.0, 120.0, 180.0):
        x = mocap_sequence(bvh, yaw, distance=5.0, height=1.0)[0].joints3d
        up, fwd = frame_from_posture(x)
        r = walker_residuals(x, up, fwd)[:, FOREARM_RESIDUALS]
        assert np.abs(r).max() <= 2.5, yaw
        for k, (elbow, wrist) in enumerate(((J["REB"], J["RWR"]), (J["LEB"], J["LWR"]))):
            ray, t = unit(x[:, wrist]), np.linalg.norm(x[:, wrist], axis=-1)
            mirrored = x.copy()
            mirrored[:, wrist] = (2.0 * np.sum(ray * x[:, elbow], -1) - t)[:, None] * ray
            apart = np.linalg.norm(mirrored[:, wrist] - x[:, wrist], axis=-1) > 0.05
            r2 = walker_residuals(mirrored, up, fwd)[:, FOREARM_RESIDUALS]
            own = slice(2 * k, 2 * k + 2)
            gain = (r2[:, own] ** 2).sum(1) - (r[:, own] ** 2).sum(1)
            assert gain[apart].mean() > 4.0, (yaw, k)


@pytest.mark.parametrize("walk_name", ["07_03", "08_08", "16_15"])
def test_upper_arm_knowledge_is_the_torsos_so_a_walker_leaning_sideways_keeps_both_arms_in_band(walk_name):
    """The upper arms' outwards is the torso's (forward x the pelvis-neck axis), not gravity's.
    On every real walk, in the camera frame with gravity's up (what the pipeline estimates), each
    arm's mean residual lies within one tolerance (against gravity's right, CMU 16_15, leaning 2.7
    degrees, reads its arms 2.2 and 9.0 degrees out).  Rolling the whole walker about its forward
    leaves the residuals as they were; against gravity's right they move by 1.3 tolerances."""
    import pathlib
    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._data.mocap import mocap_sequence
    path = pathlib.Path(__file__).parent / "data" / "cmu" / f"{walk_name}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10, frames=60)
    x = mocap_sequence(bvh, 40.0, distance=5.0, height=1.0)[0].joints3d
    gravity = np.array([0.0, -1.0, 0.0])                  # the camera looks horizontally: image y is down
    fwd = frame_from_posture(x, up=gravity)[1]
    r = walker_residuals(x, gravity, fwd)[:, ARM_RESIDUALS]
    assert np.abs(r.mean(0)).max() <= 1.0, r.mean(0)
    pel = x[:, JOINT_INDEX["PEL"]][:, None]
    for k in range(0, len(x), 15):                      # a sideways roll of 6 degrees about forward
        roll = Rotation.from_rotvec(np.radians(6.0) * fwd[k]).as_matrix()
        rolled = (x[k] - pel[k]) @ roll.T + pel[k]
        np.testing.assert_allclose(walker_residuals(rolled, gravity, fwd[k])[ARM_RESIDUALS], r[k], atol=1e-9)


def test_corruption_model_shares_and_confidences():
    pts = np.zeros((400, 19, 2))
    out, conf = corrupt(pts, 0.1, 0.03, seed=1)
    gone = np.isnan(out).any(-1)
    assert gone.mean() == pytest.approx(0.10, abs=0.01) and (conf[gone] == 0).all()
    far = np.linalg.norm(np.nan_to_num(out), axis=-1) > 0
    assert far.mean() == pytest.approx(0.03, abs=0.006)
    d = np.linalg.norm(out[far], axis=-1)
    assert d.min() >= 20 and d.max() <= 60 and conf[far].max() <= 0.5
    good = ~gone & ~far
    assert conf[good].min() >= 0.6
    np.testing.assert_array_equal(corrupt(pts, 0.1, 0.03, seed=1)[0], out)
    with pytest.raises(InputError, match="missing"):
        corrupt(pts, 1.5, 0.0, seed=0)


def test_observations_check_confidence_and_missing_points(walk):
    conf = np.ones(walk.joints2d.shape[:2])
    conf[4, 2] = 1.2
    with pytest.raises(InputError, match=r"frame 4, joint LSH: confidence 1.2 is not in \[0, 1\]"):
        Observations(walk.joints2d, walk.head2d, walk.fps, conf)
    uv = walk.joints2d.copy()
    uv[5, 3] = np.nan
    with pytest.raises(InputError, match="frame 5, joint REB: image coordinates are not finite"):
        Observations(uv, walk.head2d, walk.fps, np.ones(uv.shape[:2]))
    obs = Observations(uv, walk.head2d, walk.fps)             # NaN without a confidence: missing
    assert obs.confidence[5, 3] == 0 and not obs.complete
    uv[:, 6] = np.nan
    with pytest.raises(InputError, match="joint LWR is missing in every frame"):
        Observations(uv, walk.head2d, walk.fps)


def test_procrustes_alignment_undoes_a_similarity():
    rng = np.random.default_rng(0)
    t = rng.normal(size=(6, 14, 3))
    q = Rotation.random(6, random_state=1).as_matrix()
    x = 1.7 * np.einsum("nij,nkj->nki", q, t) + rng.normal(size=(6, 1, 3))
    np.testing.assert_allclose(procrustes_align(x, t), t, atol=1e-12)
    m = field_metrics(x, t)
    assert m["pa_mpjpe_mm"] < 1e-9 and m["mpjpe_mm"] > 100
    # a reflection is not a similarity: a mirrored posture keeps an error
    assert field_metrics(x * np.array([1, 1, -1]), t)["pa_mpjpe_mm"] > 1.0


def test_depth_separation_is_the_distance_between_the_two_depths(walk):
    """Round trip: for every labelled joint, the point ``separation`` along its ray from the true
    joint (one way or the other) is at the segment's true length from the true parent too."""
    from gaitjax._model.body import PARENT
    t = walk.joints3d
    sep = depth_separation(t)
    child = t[:, list(LABELLED_JOINTS)]
    parent = t[:, [PARENT[j] for j in LABELLED_JOINTS]]
    ray = child / np.linalg.norm(child, axis=-1, keepdims=True)
    length = np.linalg.norm(child - parent, axis=-1)
    gap = [np.abs(np.linalg.norm(child + k * sep[..., None] * ray - parent, axis=-1) - length) for k in (-1.0, 1.0)]
    np.testing.assert_allclose(np.minimum(*gap), 0.0, atol=1e-9)
    assert sep.min() >= 0.0 and 0.0 < (sep > DECISIVE_M).mean() < 1.0     # both kinds occur


def test_decisive_label_accuracy_counts_only_labels_whose_depths_differ(walk):
    """A flipped label counts against its limb where its two depths lie more than DECISIVE_M
    apart, and not where they nearly coincide."""
    t = walk.joints3d
    sep = depth_separation(t)
    best = np.zeros((60, 13), np.int8)
    slot = LABELLED_JOINTS.index(JOINT_INDEX["LWR"])
    near, far = sep[:, slot] <= DECISIVE_M, sep[:, slot] > DECISIVE_M
    assert near.any() and far.any()
    labels = best.copy()
    labels[near, slot] = 1
    assert decisive_limb_label_accuracy(labels, best, t)["left_arm"] == 1.0
    labels[far, slot] = 1
    acc = decisive_limb_label_accuracy(labels, best, t)
    counted = (sep[:, [LABELLED_JOINTS.index(JOINT_INDEX[j]) for j in ("LSH", "LEB", "LWR")]] > DECISIVE_M).any(1)
    assert acc["left_arm"] == pytest.approx(1.0 - far.sum() / counted.sum()) and acc["left_leg"] == 1.0


def test_field_metrics_and_the_error_budget(walk):
    t = walk.joints3d
    z = field_metrics(t, t)
    assert all(z[k] < 1e-9 for k in ("mpjpe_mm", "rootrel_mpjpe_mm", "pa_mpjpe_mm", "root_error_mm"))
    shifted = t + np.array([0.0, 0.0, 0.05])
    m = field_metrics(shifted, t)
    assert m["mpjpe_mm"] == pytest.approx(50.0) and m["rootrel_mpjpe_mm"] < 1e-9 and m["root_error_mm"] == pytest.approx(50.0)
    # a flipped right arm in half the frames, plus the shift: the budget adds up to the MPJPE
    x = shifted.copy()
    wr = JOINT_INDEX["RWR"]
    x[::2, wr] += np.array([0.0, 0.0, 0.2])
    labels = np.zeros((60, 13), np.int8)
    best = labels.copy()
    labels[::2, LABELLED_JOINTS.index(wr)] = 1
    b = error_budget(x, labels, best, t)
    assert b["root_mm"] + b["flip_mm"] + b["in_basin_mm"] == pytest.approx(field_metrics(x, t)["mpjpe_mm"])
    assert b["flipped_share"]["right_arm"] == 0.5 and b["flipped_share"]["left_leg"] == 0.0
    assert b["flip_mm"] == pytest.approx(1000 * 0.2 * 30 / (60 * 14)) and b["in_basin_mm"] < 1e-9


def test_the_torso_lean_error_is_the_angle_between_the_axes_signed_towards_the_camera(walk):
    t = walk.joints3d
    z = field_metrics(t, t)
    assert z["lean_error_deg"] < 1e-6 and abs(z["lean_to_camera_deg"]) < 1e-6
    # the neck turned about the pelvis by 12 degrees towards the camera (-z) and 12 away, in the
    # plane of the axis and the optical axis: the angle is 12 either way, the sign says which
    pel, nck = JOINT_INDEX["PEL"], JOINT_INDEX["NCK"]
    truth = np.zeros((2, 14, 3))
    truth[:, :, 2] = 5.0
    truth[:, nck] = [0.0, -0.5, 5.0]
    for sign in (1.0, -1.0):
        x = truth.copy()
        th = np.radians(12.0)
        x[:, nck] = truth[:, pel] + 0.5 * np.array([0.0, -np.cos(th), -sign * np.sin(th)])
        m = torso_lean_error(x, truth)
        assert m["lean_error_deg"] == pytest.approx(12.0) and m["lean_to_camera_deg"] == pytest.approx(sign * 12.0)
    # a sideways turn is an error but not a lean towards the camera
    x = truth.copy()
    x[:, nck] = truth[:, pel] + 0.5 * np.array([np.sin(th), -np.cos(th), 0.0])
    m = torso_lean_error(x, truth)
    assert m["lean_error_deg"] == pytest.approx(12.0) and abs(m["lean_to_camera_deg"]) < 1e-9


def test_the_elbow_flexes_towards_the_upper_arms_own_front():
    """The elbow's one-sided residual is taken in the upper arm's own front (forward less its
    component along the upper arm), not along forward: an arm pumped forwards, the upper arm 60
    degrees ahead and the forearm flexed 100 degrees (pointing forwards and up), bends the right
    way (0), where forward's component alone read it as bent 0.5 backwards (Bandai's "active"
    take paid up to 300 a frame for its true arm); the same arm hyperextended by 20 degrees is
    caught, in both numpy and JAX."""
    import jax.numpy as jnp
    from gaitjax._model.walker_priors import FOREARM_RESIDUALS
    J = JOINT_INDEX
    up, fwd = np.array([0.0, 1.0, 0.0]), np.array([[1.0, 0.0, 0.0]])
    x = np.zeros((1, 14, 3))
    x[0, J["NCK"]] = [0.0, 1.5, 0.0]
    x[0, J["RSH"]], x[0, J["LSH"]] = [0.0, 1.45, 0.2], [0.0, 1.45, -0.2]
    x[0, J["RHP"]], x[0, J["LHP"]] = [0.0, 0.95, 0.1], [0.0, 0.95, -0.1]
    x[0, J["PEL"]] = [0.0, 0.95, 0.0]

    def arm(upper_deg, elbow_deg):                  # swung forwards from straight down, in the plane
        a, b = np.radians(upper_deg), np.radians(upper_deg + elbow_deg)
        for sh, el, wr in (("RSH", "REB", "RWR"), ("LSH", "LEB", "LWR")):
            x[0, J[el]] = x[0, J[sh]] + 0.3 * np.array([np.sin(a), -np.cos(a), 0.0])
            x[0, J[wr]] = x[0, J[el]] + 0.25 * np.array([np.sin(b), -np.cos(b), 0.0])
        return x.copy()

    bend = lambda pos, xp=np: xp.asarray(walker_residuals(pos, up, fwd, xp=xp))[0, FOREARM_RESIDUALS][1::2]  # noqa: E731
    pumped = arm(60.0, 100.0)
    np.testing.assert_array_equal(bend(pumped), 0.0)
    fore = (pumped[0, J["RWR"]] - pumped[0, J["REB"]]) / 0.25
    upper = (pumped[0, J["REB"]] - pumped[0, J["RSH"]]) / 0.3
    assert -np.dot(fore - upper, fwd[0]) > 0.5       # the old reading: bent backwards
    back = arm(60.0, -20.0)
    expected = np.sin(np.radians(20.0)) / np.radians(WalkerPriors().elbow_back_deg)
    np.testing.assert_allclose(bend(back), expected, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(bend(jnp.asarray(back), jnp)), expected, rtol=1e-6)


def test_the_discrete_walker_terms_are_squares_but_the_upper_arms_cauchy():
    """``walker_terms``: 0.5 r^2 for every residual but the upper arms', whose loss equals it near
    0, stays below it, and grows only logarithmically far out."""
    from gaitjax._candidates.knowledge import ARM_CAUCHY, walker_terms
    r = np.linspace(-6.0, 6.0, 13)[:, None] * np.ones(N_RESIDUALS)
    q = walker_terms(r)
    others = np.ones(N_RESIDUALS, bool)
    others[ARM_RESIDUALS] = False
    np.testing.assert_allclose(q[:, others], 0.5 * r[:, others] ** 2)
    arms = q[:, ARM_RESIDUALS]
    assert np.all(arms <= 0.5 * r[:, ARM_RESIDUALS] ** 2 + 1e-12)
    np.testing.assert_allclose(walker_terms(np.full((1, N_RESIDUALS), 1e-3))[0, ARM_RESIDUALS], 0.5e-6, rtol=1e-5)
    np.testing.assert_allclose(arms[-1], 0.5 * ARM_CAUCHY ** 2 * np.log1p(36.0 / ARM_CAUCHY ** 2))
