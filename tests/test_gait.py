"""Gait analysis (``gaitjax._gait``): the lab frame and the floor, events, parameters, angles, swaps,
each against what the synthetic walker or the capture was made with."""

import pathlib

import numpy as np
import pytest

import gaitjax as gj
from gaitjax._data.walker import WalkerParams, step_width, walk_world
from gaitjax._errors import InputError
from gaitjax._gait.analysis import analyse_gait
from gaitjax._gait.angles import joint_angles, leg_swaps
from gaitjax._gait.events import Event, order_violations
from gaitjax._gait.frame import lab_frame
from gaitjax._model.body import JOINT_INDEX as J

CMU = pathlib.Path(__file__).parent / "data" / "cmu" / "07_03.bvh"


@pytest.fixture(scope="module")
def walker():
    return gj.synthetic_walk("front-right", frames=90)


def test_a_synthetic_walk_gives_the_walker_s_cadence_speed_step_length_and_width(walker):
    g = analyse_gait(walker.joints3d, walker.fps)
    p = WalkerParams()
    s = g.summary
    assert abs(s["cadence_steps_min"]["mean"] - p.cadence) < 0.5
    assert abs(s["speed_m_s"]["mean"] / p.speed - 1) < 0.01
    assert abs(s["step_length_m"]["mean"] - 60 * p.speed / p.cadence) < 0.01
    # the hips' spread, less what the pelvis' sideways sway (opposite at the two heel strikes) takes off
    assert abs(s["step_width_m"]["mean"] - step_width(p)) < 2 * p.sway + 0.01
    assert abs(s["stride_time_s"]["mean"] - 120 / p.cadence) < 0.01
    assert 55 < s["stance_pct"]["mean"] < 70 and 15 < s["double_support_pct"]["mean"] < 35
    assert not g.violations and g.frame.trimmed == [] and len(g.events) >= 8
    assert [e.kind + e.foot for e in g.events[:4]] in (["HSL", "TOR", "HSR", "TOL"], ["HSR", "TOL", "HSL", "TOR"])
    assert g.absent == ["ankle_angle_r", "ankle_angle_l"]                 # no feet: never invented
    assert abs(s["symmetry_index_pct"]["step_length_m"]) < 2
    ang = g.angles                                                          # the walker's carriage
    np.testing.assert_allclose(ang["pelvis_tilt"], -p.lean_deg, atol=0.3)   # leaning forwards: negative
    assert abs(np.ptp(ang["pelvis_rotation"]) / 2 - p.pelvis_rotation_deg) < 0.6
    assert 50 < ang["knee_angle_r"].max() < 70 and ang["knee_angle_r"].min() > 0


def test_the_capture_s_floor_and_view_do_not_change_the_gait():
    bvh = gj.load_bvh_joints(CMU, fps=30.0, start_frame=10, frames=60)
    fr, _ = gj.mocap_sequence(bvh, "front-right")
    side, _ = gj.mocap_sequence(bvh, "side")
    a, b = analyse_gait(fr.joints3d, 30.0), analyse_gait(side.joints3d, 30.0)
    for k in ("cadence_steps_min", "step_length_m", "speed_m_s", "step_width_m"):
        assert a.summary[k]["mean"] == pytest.approx(b.summary[k]["mean"], abs=1e-9)
    # the known floor: the camera 1.2 m up, level: lab heights are the capture's own (Y up, floor 0)
    known = lab_frame(fr.joints3d, 30.0, gj.Floor.from_pitch(0.0, 1.2))
    heights = known.to_lab(fr.joints3d)[..., 1]
    walker_world = bvh.joints @ gj._model.frames.world_to_walker(bvh.joints, bvh.up_axis).T
    np.testing.assert_allclose(heights, walker_world[..., 1], atol=1e-9)
    # estimated: up within 2 degrees; the floor within 5 cm (the CMU ankle sits 0.10 m up, the rule says 0.065)
    est = a.frame
    assert np.degrees(np.arccos(est.up @ known.up)) < 2.0
    err = est.to_lab(fr.joints3d)[..., 1] - heights
    assert abs(np.median(err)) < 0.05


def _bent(joints: np.ndarray, fps: float, start: int, rate_deg_s: float, speed: float) -> np.ndarray:
    """A straight walk along +X (world) turning about the vertical at ``rate`` from frame ``start``."""
    n = len(joints)
    theta = np.radians(rate_deg_s) * np.clip(np.arange(n) - start, 0, None) / fps
    straight = np.stack([speed * np.arange(n) / fps, 0 * theta, 0 * theta], -1)
    step = speed / fps * np.stack([np.cos(theta), 0 * theta, np.sin(theta)], -1)
    track = np.concatenate([[np.zeros(3)], np.cumsum(step, 0)[:-1]])
    c, s, z, o = np.cos(theta), np.sin(theta), 0 * theta, 1 + 0 * theta
    R = np.stack([np.stack([c, z, -s], -1), np.stack([z, o, z], -1), np.stack([s, z, c], -1)], -2)
    return np.einsum("fij,fpj->fpi", R, joints - straight[:, None]) + track[:, None]


def test_turns_and_an_entry_are_trimmed_and_reported():
    p = WalkerParams()
    world, _ = walk_world(p, 120)
    world = _bent(world, p.fps, 75, 90.0, p.speed)
    world = np.concatenate([np.repeat(world[:1], 20, 0), world])          # standing, then walking: an entry
    cam = world * np.array([1.0, -1.0, -1.0]) + np.array([-2.0, 1.2, 8.0])   # a camera frame (y down)
    g = analyse_gait(cam, p.fps)
    why = {t["why"] for t in g.frame.trimmed}
    assert "entry" in why and "turn" in why, g.frame.trimmed
    turn = next(t for t in g.frame.trimmed if t["why"] == "turn")
    assert 85 <= turn["first_frame"] <= 100 and turn["last_frame"] >= 130
    kept = [r for r in g.steps if r["included"]]
    assert kept and all(r["end_s"] < (turn["first_frame"] + 1) / p.fps for r in kept)
    assert any("turn" in r["why"] for r in g.steps)
    assert abs(np.mean([r["cadence_steps_min"] for r in kept]) - p.cadence) < 1.0


def test_too_short_and_no_floor_are_one_line_errors(walker):
    with pytest.raises(InputError, match="walk too short for one gait cycle") as e:
        analyse_gait(walker.joints3d[:25], walker.fps)
    assert "\n" not in str(e.value)
    still = np.repeat(walker.joints3d[:1], 60, 0)
    with pytest.raises(InputError, match="cannot estimate the walking direction and the floor"):
        analyse_gait(still, walker.fps)
    drift = still + np.linspace(0, 1, 60)[:, None, None] * np.array([1.0, 0.0, 0.0])   # glides: nothing rests
    with pytest.raises(InputError, match="cannot estimate the floor"):
        analyse_gait(drift, walker.fps)


def _posture(hip=0.0, knee=0.0, lean=0.0, drop=0.0, ahead=0.0, arm=0.0, elbow=0.0, foot=0.0):
    """One lab-frame posture (X forward, Y up, Z right) with the named angles (degrees)."""
    r = np.radians
    x = np.zeros((1, 14, 3))
    x[0, J["PEL"]] = [0, 1.0, 0]
    x[0, J["RHP"]] = [0.1 * np.sin(r(ahead)), 1.0 - drop, 0.1 * np.cos(r(ahead))]
    x[0, J["LHP"]] = [-0.1 * np.sin(r(ahead)), 1.0 + drop, -0.1 * np.cos(r(ahead))]
    x[0, J["NCK"]] = x[0, J["PEL"]] + 0.5 * np.array([np.sin(r(lean)), np.cos(r(lean)), 0])
    for s, z in (("R", 0.2), ("L", -0.2)):
        x[0, J[f"{s}SH"]] = [0, 1.5, z]
        x[0, J[f"{s}EB"]] = x[0, J[f"{s}SH"]] + 0.3 * np.array([np.sin(r(arm)), -np.cos(r(arm)), 0])
        x[0, J[f"{s}WR"]] = x[0, J[f"{s}EB"]] + 0.25 * np.array([np.sin(r(arm + elbow)), -np.cos(r(arm + elbow)), 0])
        x[0, J[f"{s}KN"]] = x[0, J[f"{s}HP"]] + 0.45 * np.array([np.sin(r(hip)), -np.cos(r(hip)), 0])
        x[0, J[f"{s}AK"]] = x[0, J[f"{s}KN"]] + 0.45 * np.array([np.sin(r(hip - knee)), -np.cos(r(hip - knee)), 0])
    heel = x[0, [J["RAK"], J["LAK"]]] - [0.0, 0.06, 0.0]
    toe = heel + 0.2 * np.array([np.cos(r(hip - knee + foot)), np.sin(r(hip - knee + foot)), 0])
    feet = {"RHE": heel[:1], "LHE": heel[1:], "RTO": toe[:1], "LTO": toe[1:]}
    return x, feet


def test_angles_have_opensim_s_signs():
    heading = np.array([[1.0, 0.0, 0.0]])
    for kw, name, want in ((dict(hip=30), "hip_flexion_r", 30), (dict(hip=-10), "hip_flexion_l", -10),
                           (dict(hip=20, knee=40), "knee_angle_r", 40), (dict(lean=8), "pelvis_tilt", -8),
                           (dict(arm=25), "arm_flex_l", 25), (dict(arm=10, elbow=60), "elbow_flex_r", 60),
                           (dict(foot=12), "ankle_angle_r", 12), (dict(knee=30, foot=-5), "ankle_angle_l", -5)):
        x, feet = _posture(**kw)
        assert joint_angles(x, heading, feet)[name][0] == pytest.approx(want, abs=1e-6), (kw, name)
    x, _ = _posture(drop=0.02, ahead=10)
    a = joint_angles(x, heading)
    assert a["pelvis_list"][0] > 5 and a["pelvis_rotation"][0] == pytest.approx(10, abs=0.5)
    assert "ankle_angle_r" not in a                                        # no feet, no ankle


def test_feet_are_used_when_present(walker):
    x = walker.joints3d
    g0 = analyse_gait(x, walker.fps)
    down = -g0.frame.up
    feet = {}
    for s in "RL":
        ak = x[:, J[f"{s}AK"]]
        feet[f"{s}HE"] = ak + 0.06 * down
        feet[f"{s}TO"] = feet[f"{s}HE"] + 0.2 * g0.frame.heading
    g = analyse_gait(x, walker.fps, feet=feet, feet_in_events=True)
    assert not g.absent and "angles are absent" not in " ".join(g.notes) and g.events_from == "heels"
    assert all(e.method.startswith("zeni") and "ankle" not in e.method for e in g.events)
    assert "lowest foot point" in g.frame.floor_from and g.frame.ankle_height_m is None
    assert abs(g.summary["cadence_steps_min"]["mean"] - 110) < 1.0
    # by default the feet give the ankle angles only: the events and the floor are the ankles'
    a = analyse_gait(x, walker.fps, feet=feet)
    assert not a.absent and a.events_from == "ankles" and "come from the ankles" in " ".join(a.notes)
    assert [(e.kind, e.foot, e.frame) for e in a.events] == [(e.kind, e.foot, e.frame) for e in g0.events]
    assert a.frame.floor_from == g0.frame.floor_from
    with pytest.raises(InputError, match="feet: no LTO"):
        analyse_gait(x, walker.fps, feet={k: v for k, v in feet.items() if k != "LTO"})


def test_order_violations_are_reported():
    ev = [Event("HS", "R", 0, 0.0, 1, "z"), Event("TO", "L", 3, 0.1, 1, "z"), Event("HS", "R", 15, 0.5, 1, "z"),
          Event("TO", "R", 20, 0.7, 1, "z")]
    bad = order_violations(ev)
    assert [(b["event"], b["foot"], b["expected"]) for b in bad] == [("HS", "R", "HS L"), ("TO", "R", "TO L")]
    assert order_violations(ev[:2]) == []


def test_a_leg_swap_in_the_2d_input_is_flagged_per_frame(walker):
    pts = walker.joints2d.copy()
    legs = [J[n] for n in ("RHP", "RKN", "RAK")], [J[n] for n in ("LHP", "LKN", "LAK")]
    pts[30:38, legs[0] + legs[1]] = walker.joints2d[30:38, legs[1] + legs[0]]
    flagged = np.flatnonzero(leg_swaps(pts))
    assert flagged.tolist() == list(range(30, 38))
    assert not leg_swaps(walker.joints2d).any() and not leg_swaps(walker.joints3d).any()
