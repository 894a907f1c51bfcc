"""``walker_priors.knowledge_held``: which items of the walking knowledge a posture breaks, frame
by frame (``RefineResult.knowledge``, ``result.json``'s ``refine.knowledge``)."""

import numpy as np

from gaitjax import synthetic_walk
from gaitjax._model.body import JOINT_INDEX as J
from gaitjax._model.walker_priors import ITEMS, N_RESIDUALS, WalkerPriors, knowledge_held, walker_residuals
from gaitjax._perception.walker_frame import frame_from_posture, window_half


def _walk():
    seq = synthetic_walk("front-right", frames=16, noise_px=0.0, seed=1)
    x = np.asarray(seq.joints3d, dtype=np.float64)
    up, forward = frame_from_posture(x, None, window_half(seq.fps))
    return x, up, forward


def test_the_items_name_every_residual_row_once_in_order():
    rows = [k for _, sl in ITEMS for k in range(sl.start, sl.stop)]
    assert rows == list(range(N_RESIDUALS))
    x, up, forward = _walk()
    assert walker_residuals(x, up, forward).shape == (len(x), N_RESIDUALS)


def test_a_torso_leant_forwards_and_a_flipped_girdle_are_named_in_their_frames_only():
    x, up, forward = _walk()
    assert knowledge_held(x, up, forward) == {"within": 3.0, "frames": 0, "by_item": {}, "per_frame": [[]] * 16}
    y = x.copy()
    pel = y[:, J["PEL"]]
    for f in (5, 6, 7):                              # the neck turned 30 degrees forwards about the pelvis
        t = y[f, J["NCK"]] - pel[f]
        a, b = t @ up, t @ forward[f]
        c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
        y[f, J["NCK"]] = pel[f] + t + (a * c - b * s - a) * up + (a * s + b * c - b) * forward[f]
    y[11, [J["RSH"], J["LSH"]]] = y[11, [J["LSH"], J["RSH"]]]          # the shoulders swapped
    got = knowledge_held(y, up, forward)
    for f in (5, 6, 7):
        assert got["per_frame"][f] == ["torso_lean_forwards"], f
    assert "shoulder_girdle" in got["per_frame"][11]
    assert all(got["per_frame"][f] == [] for f in set(range(16)) - {5, 6, 7, 11})
    assert got["frames"] == 4 and got["by_item"]["torso_lean_forwards"] == 3
    # 30 degrees is (sin 30 - sin 1.15) / 3.4 degrees = 8.1 tolerances: within 9 it holds
    assert knowledge_held(y[5:8], up, forward[5:8], within=9.0)["frames"] == 0
    wide = WalkerPriors(lean_forward_tol_deg=12.0)                     # 2.3 tolerances
    assert knowledge_held(y[5:8], up, forward[5:8], wide)["frames"] == 0


def test_a_posture_with_no_numbers_breaks_every_item():
    x, up, forward = _walk()
    x[3] = np.nan
    got = knowledge_held(x, up, forward)
    assert got["per_frame"][3] == [name for name, _ in ITEMS] and got["frames"] == 1


def test_the_summary_line_counts_the_frames_reconstructed_and_names_the_items_most_broken_first():
    from gaitjax.cli._common import knowledge_lines

    k = {"within": 3.0, "frames": 2, "by_item": {"arm_swing": 1, "torso_lean_forwards": 2},
         "per_frame": [["torso_lean_forwards"], None, ["torso_lean_forwards", "arm_swing"], []]}
    (line,) = knowledge_lines({"knowledge": k})
    assert line.startswith("walking knowledge broken by more than 3 tolerances in 2 of 3 frame(s): "
                           "torso_lean_forwards 2, arm_swing 1 ")
    assert knowledge_lines({"knowledge": dict(k, frames=0, by_item={})}) == [] and knowledge_lines({}) == []
