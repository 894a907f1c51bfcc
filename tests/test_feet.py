"""The feet (``gaitjax._feet``): the postures' geometry, the exact search against brute force, the
synthetic walker's feet recovered exactly without noise in every view, the rigid foot's fit, the
readers' foot points, and ``reconstruct`` with and without them."""

import itertools
import json

import numpy as np
import pytest

from _keypoint_files import write_mediapipe
from gaitjax import synthetic_walk
from gaitjax._data.mediapipe import read_mediapipe
from gaitjax._data.openpose import openpose_frames, read_openpose
from gaitjax._feet.feet import reconstruct_feet
from gaitjax._feet.fit import start_rotations, template
from gaitjax._feet.postures import (PRIOR_SHARE, ankle_outside, directions, estimate_lengths, foot_candidates,
                                    knowledge_cost, rays, smoothest)
from gaitjax._gait.angles import body_frame
from gaitjax._model.body import FOOT_POINTS, JOINT_INDEX as J
from gaitjax._model.geometry import two_depths
from gaitjax.cli import main

VIEWS = ("front", "front-right", "side", 150.0)


def _truth(seq):
    return {k: seq.feet3d[:, i] for i, k in enumerate(FOOT_POINTS)}


def _err_mm(points, truth):
    return 1000.0 * max(float(np.nanmax(np.linalg.norm(points[k] - truth[k], axis=-1))) for k in truth)


def test_the_search_is_the_brute_force_optimum():
    """Random costs and directions, 5 frames of 4 postures: the DP's path and cost are those of the
    best of all 4^5 paths."""
    rng = np.random.default_rng(0)
    for trial in range(20):
        T, S = rng.integers(1, 6), 4
        emit = rng.exponential(1.0, (T, S))
        dirs = rng.normal(size=(T, S, 2, 3))
        dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
        tol = 0.3 + rng.random()
        path, cost = smoothest(emit, dirs, tol)

        def total(p):
            c = sum(emit[t, p[t]] for t in range(T))
            for t in range(2, T):
                a = dirs[t, p[t]] - 2 * dirs[t - 1, p[t - 1]] + dirs[t - 2, p[t - 2]]
                c += np.sum(a * a) / tol ** 2
            return c

        best = min(itertools.product(range(S), repeat=T), key=total)
        assert cost == pytest.approx(total(best), rel=1e-12)
        assert total(tuple(path)) == pytest.approx(cost, rel=1e-12)
        assert len(path) == T


def test_every_posture_lies_on_its_rays_at_the_lengths():
    seq = synthetic_walk("front-right", frames=12)
    lengths = {k: v * 0.86 for k, v in PRIOR_SHARE.items()}
    ak = seq.joints3d[:, J["RAK"]]
    he, to = rays(seq.feet2d[:, 0], seq.camera), rays(seq.feet2d[:, 1], seq.camera)
    cand = foot_candidates(ak, he, to, lengths)                          # [T, 4, 2, 3]
    np.testing.assert_allclose(seq.camera.project(cand[:, :, 0]), np.broadcast_to(seq.feet2d[:, None, 0], (12, 4, 2)),
                               atol=1e-9)
    np.testing.assert_allclose(seq.camera.project(cand[:, :, 1]), np.broadcast_to(seq.feet2d[:, None, 1], (12, 4, 2)),
                               atol=1e-9)
    d = np.linalg.norm(cand - ak[:, None, None], axis=-1)
    disc_ok = d[..., 0] > 0                                               # where the ray reaches the length
    np.testing.assert_allclose(d[..., 0][disc_ok], lengths["ankle_heel"], rtol=1e-9)
    np.testing.assert_allclose(d[..., 1], lengths["ankle_toe"], rtol=1e-9)
    u = directions(cand, ak)
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), 1.0, rtol=1e-12)


def test_the_truth_breaks_no_knowledge_and_its_mirror_does():
    """The walker's true foot costs nothing; the posture with both points at their other depth
    (the foot mirrored across the ray's depth) costs more, seen from the side too."""
    for view in VIEWS:
        seq = synthetic_walk(view, frames=30)
        lengths = estimate_lengths(seq.joints3d, seq.feet2d, seq.camera, seq.body)
        frame = body_frame(seq.joints3d, "RHP", "LHP")
        ak, kn = seq.joints3d[:, J["RAK"]], seq.joints3d[:, J["RKN"]]
        cand = foot_candidates(ak, rays(seq.feet2d[:, 0], seq.camera), rays(seq.feet2d[:, 1], seq.camera), lengths)
        truth = np.stack([seq.feet3d[:, 0], seq.feet3d[:, 1]], 1)
        k = np.argmin(np.linalg.norm(cand - truth[:, None], axis=-1).sum(-1), 1)
        emit = knowledge_cost(cand, ak, kn, frame, lengths)
        t = np.arange(30)
        assert np.all(emit[t, k] < 1e-9), view
        mirror = 3 - k                                                    # both roots swapped
        apart = np.linalg.norm(cand[t, mirror] - cand[t, k], axis=-1).max(-1) > 0.01
        assert apart.any() and np.all(emit[t, mirror][apart] > emit[t, k][apart]), view


@pytest.mark.parametrize("view", VIEWS)
def test_noise_free_feet_are_recovered_exactly(view):
    """The walker's feet (lengths equal to the prior, as ``walk_feet`` makes them, so estimated
    exactly): each chosen point exactly, except where its two depths lie within a centimetre (a
    ray grazing the length's sphere: the two postures barely differ, and the smoothness decides);
    the fit within a millimetre when told the pixels are good to 0.1 px (its smoothness prior
    pulls more the more noise it is told of)."""
    seq = synthetic_walk(view, frames=40)
    feet = reconstruct_feet(seq.joints3d, seq.feet2d, seq.camera, seq.body, seq.fps, sigma_px=0.1)
    truth = _truth(seq)
    assert feet.lengths_from == "estimated"
    leg = 0.5 * sum(seq.body.length(f"{s}HP-{s}KN") + seq.body.length(f"{s}KN-{s}AK") for s in "RL")
    for k, v in PRIOR_SHARE.items():
        assert feet.lengths[k] == pytest.approx(v * leg, rel=1e-12)
    wrong = 0
    for i, k in enumerate(FOOT_POINTS):
        ak = seq.joints3d[:, J[k[0] + "AK"]]
        ray = rays(seq.feet2d[:, i], seq.camera)
        near, far, _ = two_depths(ray, ak, feet.lengths["ankle_heel" if k.endswith("HE") else "ankle_toe"])
        apart = (far - near) > 0.01
        err = np.linalg.norm(feet.chosen[k] - truth[k], axis=-1)
        assert np.all(err[apart] < 1e-9), (k, err[apart].max())
        assert np.all(err < 0.01)
        wrong += int((err > 1e-9).sum())
    assert wrong <= 2
    assert _err_mm(feet.points, truth) < 1.0


def test_the_fit_takes_noise_out_of_the_chosen_feet():
    """At 2 px the fitted feet are closer to the truth than the chosen postures' (mean over points)."""
    for view in ("front-right", "side"):
        seq = synthetic_walk(view, frames=60, noise_px=2.0, seed=1)
        feet = reconstruct_feet(seq.joints3d, seq.feet2d, seq.camera, seq.body, seq.fps, sigma_px=2.0)
        truth = _truth(seq)
        def mean(pts):
            return np.mean([np.nanmean(np.linalg.norm(pts[k] - truth[k], axis=-1)) for k in truth])
        assert mean(feet.points) < 0.7 * mean(feet.chosen), view
        assert mean(feet.points) < 0.025, view


def test_the_template_and_its_start_rotations_round_trip():
    lengths = {"ankle_heel": 0.06, "ankle_toe": 0.18, "heel_toe": 0.21}
    tmpl = template(lengths)
    assert np.linalg.norm(tmpl[0]) == pytest.approx(0.06) and np.linalg.norm(tmpl[1]) == pytest.approx(0.18)
    assert np.linalg.norm(tmpl[1] - tmpl[0]) == pytest.approx(0.21)
    rng = np.random.default_rng(2)
    q = np.linalg.qr(rng.normal(size=(7, 3, 3)))[0]
    q *= np.sign(np.linalg.det(q))[:, None, None]                         # proper rotations
    ankle = rng.normal(size=(7, 3))
    heel, toe = ankle + q @ tmpl[0], ankle + q @ tmpl[1]
    R = start_rotations(heel, toe, ankle, tmpl)
    np.testing.assert_allclose(R, q, atol=1e-12)


def test_an_ankle_beyond_its_range_is_reported_per_frame():
    """The walker's feet stay inside the ankle's range; a right toe lifted until the ankle reads
    about 60 degrees of dorsiflexion in frames 4-6 is named there, and only there."""
    seq = synthetic_walk("front-right", frames=12)
    truth = _truth(seq)
    feet = reconstruct_feet(seq.joints3d, seq.feet2d, seq.camera, seq.body, seq.fps)
    assert not feet.outside.any()
    assert feet.as_dict()["ankle_outside_range_frames"] == {"R": [], "L": []}
    bent = dict(truth)
    kn, ak = seq.joints3d[:, J["RKN"]], seq.joints3d[:, J["RAK"]]
    up = (kn - ak) / np.linalg.norm(kn - ak, axis=-1, keepdims=True)
    toe = truth["RTO"].copy()
    toe[4:7] = ak[4:7] + 0.15 * up[4:7]                   # the toe along the shank: 90 - small angle
    bent["RTO"] = toe
    out = ankle_outside(seq.joints3d, bent)
    assert list(np.flatnonzero(out[:, 0])) == [4, 5, 6] and not out[:, 1].any()
    nan = dict(truth, LHE=np.full_like(truth["LHE"], np.nan))
    assert not ankle_outside(seq.joints3d, nan).any()       # a foot not reconstructed is not outside


def test_a_missing_foot_point_leaves_that_foot_out_of_those_frames():
    seq = synthetic_walk("front-right", frames=30)
    px = seq.feet2d.copy()
    px[10:14, 1] = np.nan                                                  # the right toe unseen
    px[:, 2] = np.nan                                                      # the left heel never seen
    joints = seq.joints3d.copy()
    joints[20, J["RKN"]] = np.nan
    feet = reconstruct_feet(joints, px, seq.camera, seq.body, seq.fps)
    gone = np.zeros(30, bool)
    gone[10:14] = gone[20] = True
    for k in ("RHE", "RTO"):
        assert np.isnan(feet.points[k][gone]).all() and np.isfinite(feet.points[k][~gone]).all()
    assert np.isnan(feet.points["LHE"]).all() and np.isnan(feet.points["LTO"]).all()
    assert (feet.postures[gone, 0] == -1).all() and (feet.postures[:, 1] == -1).all()
    truth = _truth(seq)
    assert _err_mm({k: feet.chosen[k] for k in ("RHE", "RTO")}, {k: truth[k] for k in ("RHE", "RTO")}) < 1e-6
    assert feet.as_dict()["frames"] == {"RHE": 25, "RTO": 25, "LHE": 0, "LTO": 0}


def test_the_readers_keep_the_foot_points(tmp_path):
    seq = synthetic_walk("front-right", frames=5)
    head = seq.head2d.copy()
    head[:, 0] = seq.joints2d[:, 0]
    feet2d = seq.feet2d.copy()
    feet2d[2, 3] = np.nan                                                  # one toe missing
    folder = tmp_path / "op"
    folder.mkdir()
    for name, text in openpose_frames(seq.joints2d, head, feet2d=feet2d).items():
        (folder / name).write_text(text)
    kp = read_openpose(folder)
    np.testing.assert_array_equal(kp.feet2d, feet2d)
    assert kp.feet_confidence[2, 3] == 0.0 and kp.feet_confidence[0, 0] == 1.0
    mp = read_mediapipe(write_mediapipe(tmp_path / "mp.json", seq.joints2d, seq.head2d, feet2d=seq.feet2d))
    np.testing.assert_allclose(mp.feet2d, seq.feet2d, rtol=1e-12)
    none = read_mediapipe(write_mediapipe(tmp_path / "mp0.json", seq.joints2d, seq.head2d))
    assert np.isnan(none.feet2d).all()


def _walker_inputs(tmp_path, feet: bool, frames: int = 8):
    seq = synthetic_walk("front-right", frames=frames)
    head = seq.head2d.copy()
    head[:, 0] = seq.joints2d[:, 0]
    folder = tmp_path / "kp"
    folder.mkdir()
    for name, text in openpose_frames(seq.joints2d, head, feet2d=seq.feet2d if feet else None).items():
        (folder / name).write_text(text)
    (tmp_path / "camera.json").write_text(json.dumps(seq.camera.as_dict()))
    (tmp_path / "segments.json").write_text(json.dumps(seq.body.as_dict()))
    return seq, ["reconstruct", str(folder), "--camera", str(tmp_path / "camera.json"), "--segments",
                 str(tmp_path / "segments.json"), "--fps", "30", "--traits", "fixed", "--no-refine", "--solver", "dp",
                 "--no-gait", "--quiet", "--json"]


def test_reconstruct_places_the_feet_and_leaves_them_out_on_request(tmp_path, capsys):
    seq, argv = _walker_inputs(tmp_path, feet=True)
    assert main(argv + ["--out", str(tmp_path / "a"), "--feet"]) == 0, capsys.readouterr().err
    result = json.loads(capsys.readouterr().out)
    z = np.load(tmp_path / "a" / "joints3d.npz")
    assert list(z["feet"]) == list(FOOT_POINTS) and z["feet3d"].shape == (8, 4, 3)
    assert result["feet"]["frames"] == {k: 8 for k in FOOT_POINTS}
    # the discrete answer's ankles are a few mm off the truth: the feet follow them
    err = np.linalg.norm(z["feet3d"] - seq.feet3d, axis=-1)
    assert np.nanmax(err) < 0.03, err
    assert main(argv + ["--out", str(tmp_path / "b"), "--no-feet"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert "feet" not in result and "feet3d" not in np.load(tmp_path / "b" / "joints3d.npz")


def test_feet_asked_for_without_foot_points_is_one_line_and_writes_nothing(tmp_path, capsys):
    _, argv = _walker_inputs(tmp_path, feet=False, frames=4)
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(argv + ["--out", str(out), "--feet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--feet" in err and "no foot points" in err, err
    assert not out.exists()


def test_the_gait_report_has_the_ankle_with_feet_and_rebuilds_it(tmp_path, capsys):
    """reconstruct with feet: angles.mot carries the ankle angles, the TRC the foot markers; and
    ``gaitjax report`` on the folder rebuilds them from joints3d.npz's feet3d."""
    seq, argv = _walker_inputs(tmp_path, feet=True, frames=75)
    argv = [a for a in argv if a != "--no-gait"]
    out = tmp_path / "rec"
    assert main(argv + ["--out", str(out)]) == 0, capsys.readouterr().err
    result = json.loads(capsys.readouterr().out)
    assert "error" not in result["gait"], result["gait"]
    mot = (out / "angles.mot").read_text()
    assert "ankle_angle_r" in mot and "ankle_angle_l" in mot
    assert "RHeel" in (out / "joints.trc").read_text().splitlines()[3]
    again = tmp_path / "again"
    assert main(["report", str(out), "--out", str(again), "--quiet"]) == 0, capsys.readouterr().err
    assert (again / "angles.mot").read_text() == mot
