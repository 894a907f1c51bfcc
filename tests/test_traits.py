"""A walker's own traits: measured back from a walk, the mirrored sides found by whole-walk
hypotheses, and the population's priors (``_perception/traits.py``, ``_walker_traits.py``)."""

import dataclasses
import os
import warnings

import numpy as np
import pytest

from gaitjax import WalkerPriors, synthetic_walk
from gaitjax._candidates.knowledge import default_knowledge
from gaitjax._data.bvh_joints import load_bvh_joints
from gaitjax._data.mocap import mocap_sequence
from gaitjax._model.body import JOINT_INDEX as J
from gaitjax._perception.traits import (TRAITS, estimate_traits, flip_chain, population_priors, side_hypotheses,
                                        trait_values)
from gaitjax._perception.walker_frame import frame_from_posture
from gaitjax._walker_traits import choose_sides

CMU = os.path.join(os.path.dirname(__file__), "data", "cmu")


def _walk(name="16_15", yaw=30.0):
    bvh = load_bvh_joints(os.path.join(CMU, f"{name}.bvh"), "cmu-daz", fps=30.0, start_frame=10, frames=60)
    return mocap_sequence(bvh, yaw, distance=5.0, height=1.0)[0]


def test_flip_chain_keeps_rays_and_lengths_and_undoes_itself():
    x = _walk().joints3d
    a, b, c = J["RSH"], J["REB"], J["RWR"]
    y = flip_chain(x, a, b, c)
    unit = lambda v: v / np.linalg.norm(v, axis=-1, keepdims=True)   # noqa: E731
    for j in (b, c):                                                  # the same pixels
        np.testing.assert_allclose(unit(y[:, j]), unit(x[:, j]), atol=1e-12)
    for p, q in ((a, b), (b, c)):                                      # the same lengths, where the ray meets
        d0, d1 = np.linalg.norm(x[:, q] - x[:, p], axis=-1), np.linalg.norm(y[:, q] - y[:, p], axis=-1)
        assert np.median(np.abs(d1 - d0)) < 1e-9
    moved = np.linalg.norm(y[:, b] - x[:, b], axis=-1)
    assert np.median(moved) > 0.02                                    # a real mirror, not the same arm
    back = flip_chain(y, a, b, c)
    np.testing.assert_allclose(back[:, b], x[:, b], atol=1e-9)
    assert np.median(np.linalg.norm(back[:, c] - x[:, c], axis=-1)) < 1e-6
    others = [j for j in range(14) if j not in (b, c)]
    np.testing.assert_array_equal(y[:, others], x[:, others])


def test_traits_measured_back_from_the_synthetic_walker():
    """The synthetic walker's arms hang 6 degrees out, its forearms 3, and it leans 2 degrees;
    the estimate reads them back within a degree or two (the shrinkage towards the base priors'
    means pulls by a few per cent)."""
    seq = synthetic_walk("front-right", frames=60)
    up, fwd = frame_from_posture(seq.joints3d)
    v = trait_values(seq.joints3d, up, fwd)
    assert abs(np.median(v["arm_out_deg"]) - 6.0) < 2.0
    assert abs(np.median(v["thigh_out_deg"])) < 1.0
    p = estimate_traits(seq.joints3d, 30.0)
    n = 60 / 30.0 / 0.5                                  # seconds seen over INDEPENDENT_S
    for tr in TRAITS:                                    # the median, shrunk by the strides seen
        m = float(np.median(v[tr.field]))
        w = (n / tr.within ** 2) / (n / tr.within ** 2 + 1 / tr.between ** 2)
        assert getattr(p, tr.field) == pytest.approx(w * m + (1 - w) * getattr(WalkerPriors(), tr.field)), tr.field
        # the tolerance: the base priors' or the within-walker spread, whichever is wider
        assert getattr(p, tr.tol_field) == pytest.approx(max(getattr(WalkerPriors(), tr.tol_field), tr.within))


def test_population_priors_cover_the_walkers():
    """The population's spreads around the ordinary walker's means (not the table's, which acted
    styles pull)."""
    p = population_priors()
    assert p.arm_out_deg == WalkerPriors().arm_out_deg and p.lean_forward_deg == WalkerPriors().lean_forward_deg
    assert p.arm_deg == pytest.approx(np.hypot(7.8, 4.6))
    assert p.shoulder_girdle_deg == WalkerPriors().shoulder_girdle_deg  # not a trait: unchanged


def test_side_hypotheses_are_every_combination():
    x = _walk().joints3d
    names = [f for f, _ in side_hypotheses(x)]
    assert len(names) == 16 and len(set(names)) == 16
    assert names[0] == () and ("REB", "LEB", "RKN", "LKN") in names


@pytest.mark.parametrize("flip", [("RSH", "REB", "RWR"), ("LHP", "LKN", "LAK")])
@pytest.mark.parametrize("walk, yaw", [("16_15", 30.0), ("07_03", 90.0), ("08_08", 0.0)])
def test_a_side_mirrored_in_every_frame_is_found(walk, yaw, flip):
    """One arm or leg of a real walk at its mirror depth throughout: each moves as smoothly as
    the truth, and per frame the knowledge may like it better, but the whole walk's traits give
    it away, and ``choose_sides`` puts it back."""
    seq = _walk(walk, yaw)
    x = seq.joints3d
    wf = frame_from_posture(x)
    fwd = wf[1].mean(0) / np.linalg.norm(wf[1].mean(0))
    kn = default_knowledge(rules="walker")
    y = flip_chain(x, *(J[j] for j in flip))
    z, priors, flipped, costs = choose_sides(y, seq.body, kn, WalkerPriors(), wf, fwd, 1 / 30, 1000.0, 30.0)
    assert flipped == (flip[1],)
    assert np.median(np.linalg.norm(z - x, axis=-1)) < 1e-3
    assert costs[flip[1]] < costs["none"]
    # and the truth itself is left as it is
    z, _, flipped, _ = choose_sides(x, seq.body, kn, WalkerPriors(), wf, fwd, 1 / 30, 1000.0, 30.0)
    assert flipped == ()


def test_traits_walker_is_two_passes_and_records_the_first():
    from gaitjax import Observations, Settings, interpret
    from gaitjax._settings import CandidateSettings, RefineSettings
    seq = synthetic_walk("front-right", frames=16)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    s = Settings(candidates=CandidateSettings(walking_rules="walker", traits="walker"),
                 refine=RefineSettings(enabled=False))
    res = interpret(obs, seq.body, seq.camera, seq.head, s)
    assert res.traits == "walker" and res.first_pass is not None
    assert res.first_pass["priors"] == population_priors()
    assert res.priors != res.first_pass["priors"]
    assert "first_pass_candidates_s" in res.timings
    np.testing.assert_array_equal(res.first_pass["frames"], np.arange(16))     # shorter than 4 s: whole
    fixed = interpret(obs, seq.body, seq.camera, seq.head, dataclasses.replace(
        s, candidates=dataclasses.replace(s.candidates, traits="fixed")))
    assert fixed.first_pass is None and fixed.priors == WalkerPriors()


def _discrete_metrics(params, frames: int, traits: str) -> dict:
    """``evaluate``'s metrics of the discrete stage (no refinement) on a noise-free synthetic walk
    of ``params`` from 30 degrees, 1 m up, under the walker-frame rules and ``traits``."""
    from gaitjax import Observations, Settings, evaluate, interpret
    from gaitjax._settings import CandidateSettings, RefineSettings, SearchSettings
    seq = synthetic_walk(30.0, frames=frames, params=params, camera_height=1.0)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    s = Settings(candidates=CandidateSettings(walking_rules="walker", root="pnp", traits=traits),
                 search=SearchSettings(stance_weight=1000.0), refine=RefineSettings(enabled=False))
    return evaluate(interpret(obs, seq.body, seq.camera, seq.head, s, truth=seq.joints3d), seq.joints3d)


def test_a_walker_built_to_provoke_the_mirror_is_not_mirrored():
    """The ``arms-out`` walker (upper arms 25 degrees out, forearms 15, a 12-degree lean): under the
    CMU-tuned means both arms come out at their mirror depths in every frame, under the walker's
    traits neither (docs/design.md, "Knowledge that generalises")."""
    from gaitjax import WALKER_PRESETS
    out = {traits: _discrete_metrics(WALKER_PRESETS["arms-out"], 15, traits) for traits in ("fixed", "walker")}
    arms = ("right_arm", "left_arm")
    assert max(out["fixed"]["limb_label_accuracy"][a] for a in arms) < 0.2
    assert out["fixed"]["discrete"]["mpjpe_mm"] > 30.0
    assert min(out["walker"]["limb_label_accuracy"][a] for a in arms) > 0.9
    assert out["walker"]["discrete"]["mpjpe_mm"] < 2.0


def test_first_pass_frames_are_the_middle_seconds_at_about_30_fps():
    from gaitjax._passes import first_pass_frames
    idx, stride = first_pass_frames(60, 30.0)                    # shorter than 4 s: every frame
    np.testing.assert_array_equal(idx, np.arange(60))
    assert stride == 1
    idx, stride = first_pass_frames(240, 30.0)                   # the middle 4 s
    assert stride == 1 and len(idx) == 120 and idx[0] == 60 and idx[-1] == 179
    idx, stride = first_pass_frames(1000, 120.0)                 # every 4th frame of the middle 4 s
    assert stride == 4 and len(idx) == 120 and np.all(np.diff(idx) == 4)
    assert abs((idx[0] + idx[-1]) / 2 - 499.5) <= 2
    idx, stride = first_pass_frames(60, 120.0)                   # a stride would leave too few frames
    assert stride == 1 and len(idx) == 60
    idx, stride = first_pass_frames(1000, 120.0, seconds=0.0)    # 0: the whole recording
    assert stride == 1 and len(idx) == 1000


def test_the_first_pass_sees_its_sample_and_the_answer_every_frame():
    """With ``first_pass_s`` below the recording's length the first pass runs on the middle frames
    only (at 60 fps: every other one), the second on all of them; noise-free, it recovers the walk."""
    from gaitjax import Observations, Settings, interpret
    from gaitjax._settings import CandidateSettings, RefineSettings
    seq = synthetic_walk("front-right", frames=64, fps=60.0)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    s = Settings(candidates=CandidateSettings(walking_rules="walker", traits="walker", first_pass_s=0.6),
                 refine=RefineSettings(enabled=False))
    r = interpret(obs, seq.body, seq.camera, seq.head, s)
    f = r.first_pass["frames"]
    assert r.first_pass["stride"] == 2 and len(f) == 30 and np.all(np.diff(f) == 2) and f[0] == 2
    assert r.first_pass["joints3d"].shape == (30, 14, 3)
    assert r.joints3d.shape == (64, 14, 3)
    assert np.linalg.norm(r.joints3d - seq.joints3d, axis=-1).mean() < 2e-3


def test_arms_that_go_out_as_they_swing_are_not_mirrored(monkeypatch):
    """A swaggering walker (``arms-out`` with the upper arms 20 degrees out plus 2.5 per degree of
    swing, so -10..50 degrees over a stride), noise-free front-right: where both depths of an arm
    lie tolerances from the walker's mean, squares charge the truth more than smoothness pays
    back and take both arms' mirrors; the upper arms' Cauchy loss (``knowledge.ARM_CAUCHY``)
    leaves smoothness to decide there, and the walk is recovered."""
    from gaitjax import WALKER_PRESETS
    from gaitjax._candidates import knowledge
    params = dataclasses.replace(WALKER_PRESETS["arms-out"], arm_out_deg=20.0, arm_out_swing=2.5)
    arms = ("right_arm", "left_arm")
    m = _discrete_metrics(params, 30, "walker")
    assert min(m["limb_label_accuracy"][a] for a in arms) > 0.9
    assert m["discrete"]["mpjpe_mm"] < 2.0
    monkeypatch.setattr(knowledge, "ARM_CAUCHY", 1e6)          # squares: both arms mirrored
    m = _discrete_metrics(params, 30, "walker")
    assert max(m["limb_label_accuracy"][a] for a in arms) < 0.3
    assert m["discrete"]["mpjpe_mm"] > 20.0


def test_fitted_girdles_reach_the_second_pass_and_the_answer_is_at_the_given_widths():
    """``girdles="fit"`` on points whose hips sit 4 cm and shoulders 3 cm outside the joints
    (noise-free): the first pass's fitted widths, wider than given, reach the second pass's
    candidates (``first_pass["girdles"]``, the limbs as given), and the answer is the fitted joints moved back
    to the given widths; held, neither happens."""
    from gaitjax import BodyModel, Observations, Settings, interpret
    from gaitjax._continuous.segment_fit import anatomical
    from gaitjax._data.corruption import detector_points
    from gaitjax._settings import CandidateSettings, RefineSettings
    seq = synthetic_walk("front-right", frames=16)
    uv = seq.camera.project(detector_points(seq.joints3d, 0.04, 0.03, neck="joint"), "joint")
    obs = Observations(uv, seq.head2d, seq.fps)
    s = Settings(candidates=CandidateSettings(walking_rules="walker", traits="walker"),
                 refine=RefineSettings(girdles="fit", head=False, rounds=1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)          # a stiff window may run out of steps
        res = interpret(obs, seq.body, seq.camera, seq.head, s)
        held = interpret(obs, seq.body, seq.camera, seq.head, dataclasses.replace(
            s, refine=dataclasses.replace(s.refine, girdles="hold")))
    g = res.first_pass["girdles"]
    assert isinstance(g, BodyModel)
    for name in ("RHP-LHP", "RSH-LSH"):              # wider, as the points are (16 frames see it roughly)
        assert 0.01 < g.length(name) - seq.body.length(name) < 0.09
    for name in ("RSH-REB", "REB-RWR", "RHP-RKN", "RKN-RAK", "NCK-PEL"):
        assert g.length(name) == seq.body.length(name)
    r = res.refined
    np.testing.assert_allclose(r.joints3d, anatomical(r.detector_joints3d, r.length_changes), atol=1e-12)
    assert held.first_pass["girdles"] is None and held.refined.detector_joints3d is None
