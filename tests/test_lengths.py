"""Segment lengths from the height and the sequence: against the capture's true lengths."""

import pathlib

import numpy as np
import pytest

from gaitjax._data.bvh import forward_kinematics, parse_bvh
from gaitjax._data.bvh_joints import load_bvh_joints
from gaitjax._data.mocap import mocap_sequence
from gaitjax._errors import InputError
from gaitjax._model.body import BodyModel
from gaitjax._model.camera import Camera
from gaitjax._perception.lengths import estimate_lengths, smoothing_window

CMU = pathlib.Path(__file__).parent / "data" / "cmu"


def stature(path) -> float:
    """The subject's height (m): the eyes' median height over the floor / 0.936 (Drillis & Contini)."""
    b = parse_bvh(path)
    P = forward_kinematics(b)[0] * 0.01
    eye = [b.names.index(n) for n in b.names if n.endswith("Eye_End")]
    return float(np.median(P[:, eye, 1].max(-1)) - P[..., 1].min()) / 0.936


@pytest.mark.parametrize("walk", ["07_03", "08_08"])
def test_height_alone_gives_lengths_near_the_truth(walk):
    path = CMU / f"{walk}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10)
    seq, _ = mocap_sequence(bvh, "front-right", distance=5.0, height=1.2, focal_px=1000.0, noise_px=2.0, seed=0)
    h = stature(path)
    rms = lambda body: 1000 * np.sqrt(np.mean((body.lengths - seq.body.lengths) ** 2))
    est = estimate_lengths(seq.joints2d, seq.camera, h)
    assert rms(est) < 16.0, rms(est)                         # measured 15.5 / 11.8 mm
    assert rms(est) < 0.4 * rms(BodyModel.default(h))        # default proportions: 48.6 mm
    # the legs, where the reach bound is tight, within 2.5 cm each
    for name in ("RHP-RKN", "RKN-RAK"):
        assert abs(est.as_dict()[name] - seq.body.as_dict()[name]) < 0.025
    # the scale: thigh + shank, which carry the height, within 0.8 % (measured +0.59 / +0.63 %;
    # scaled by torso + thigh + shank, whose neck end the rig puts 5 cm higher: -1.5 / -1.0 %)
    leg = lambda b: b.as_dict()["RHP-RKN"] + b.as_dict()["RKN-RAK"]  # noqa: E731
    assert abs(leg(est) / leg(seq.body) - 1.0) < 0.008, leg(est) / leg(seq.body)


@pytest.mark.parametrize("walk", ["07_03", "08_08"])
def test_at_5px_the_lengths_are_smoothed_before_the_reach_bound(walk):
    path = CMU / f"{walk}.bvh"
    bvh = load_bvh_joints(path, "cmu-daz", units="cm", fps=30.0, start_frame=10)
    seq, _ = mocap_sequence(bvh, "front-right", distance=5.0, height=1.2, focal_px=1000.0, noise_px=5.0, seed=0)
    rms = lambda body: 1000 * np.sqrt(np.mean((body.lengths - seq.body.lengths) ** 2))  # noqa: E731
    est = estimate_lengths(seq.joints2d, seq.camera, stature(path))       # the noise estimated: ~5.1 px
    assert rms(est) < 16.0, rms(est)                          # measured 14.6 / 12.7 mm
    raw = estimate_lengths(seq.joints2d, seq.camera, stature(path), pixel_sigma=0.0)   # no smoothing
    assert rms(raw) > rms(est) + 2.0, (rms(raw), rms(est))    # 17.9 / 18.2 mm


def test_smoothing_window_by_noise():
    assert [smoothing_window(s) for s in (0.0, 2.9, 3.0, 4.4, 4.5, 20.0)] == [1, 1, 3, 3, 5, 5]


def test_a_height_out_of_range_is_an_error():
    with pytest.raises(InputError, match=r"height 2.7 m"):
        estimate_lengths(np.zeros((20, 14, 2)), Camera(), 2.7)
