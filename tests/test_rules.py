"""Walking rules 3-5 and the FR-distance transition rule."""

import dataclasses

import numpy as np
import pytest

from gaitjax import JOINTS, LABELLED_JOINTS, CandidateSet, InputError, NoPathError, positions_for_labels, synthetic_walk
from gaitjax._selection import RULES, RuleSettings, rule_scores, select_path
from gaitjax._candidates.transitions import FR_FRAMES, fr_rule

TOL = RuleSettings()


def _tol(rule):
    return getattr(TOL, f"{rule}_tol")


@pytest.mark.parametrize("frames", [9, 18, 36])
def test_true_gait_passes_every_rule_with_margin(frames):
    s = rule_scores(synthetic_walk("front", frames=frames).joints3d)
    for r in RULES:
        assert 0.0 <= s[r] <= _tol(r) / 1.5, (r, s[r])


def _flipped(view, frames, joints):
    """The true label sequence with the given joints' F/R labels swapped in every frame."""
    seq = synthetic_walk(view, frames=frames)
    rays = seq.camera.rays(seq.joints2d)
    # the true labels: the depth solution nearer the true joint, propagated down the tree
    from gaitjax._candidates.tree import enumerate_tree
    tree = enumerate_tree(rays, seq.joints3d[:, 0], seq.body.tree_lengths, 0.0)
    err = np.where(tree.valid, np.linalg.norm(tree.positions - seq.joints3d[:, None], axis=-1).mean(-1), np.inf)
    labels = tree.labels[np.arange(frames), err.argmin(1)].copy()
    for j in joints:
        k = LABELLED_JOINTS.index(JOINTS.index(j))
        labels[:, k] = np.where(labels[:, k] == 2, 2, 1 - labels[:, k])
    return seq, positions_for_labels(rays, seq.joints3d[:, 0], seq.body.tree_lengths, labels)


def test_rule4_sees_an_arm_swinging_out_of_the_walking_plane():
    seq, flipped = _flipped("front-right", 18, ("REB", "RWR"))
    true, wrong = rule_scores(seq.joints3d), rule_scores(flipped)
    assert wrong["rule4"] > _tol("rule4") >= true["rule4"]
    assert wrong["per_limb"]["right arm"]["rule4"] > 2 * true["per_limb"]["right arm"]["rule4"]


def test_rule5_sees_a_flipped_knee_and_select_path_rejects_it():
    seq, flipped = _flipped("front", 9, ("RKN", "RAK"))
    assert rule_scores(flipped)["rule5"] > _tol("rule5")
    sel = select_path([flipped, seq.joints3d], costs=[1.0, 2.0])   # the wrong one is cheaper
    assert sel.index == 1
    assert not sel.passed[0]["rule5"] and all(sel.passed[1].values())
    assert "path 2" in sel.reason and "rule5" in sel.reason


def _arm_path(upper_deg, lower_deg):
    """A straight-standing posture whose right arm's upper/lower sagittal angles follow the
    given sequences (camera frame: y down, forward = -z)."""
    n = len(upper_deg)
    base = synthetic_walk("front", frames=3).joints3d[0]
    x = np.repeat(base[None], n, axis=0)
    up, fwd = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, -1.0])
    sh, eb, wr = JOINTS.index("RSH"), JOINTS.index("REB"), JOINTS.index("RWR")
    for t in range(n):
        u, lw = np.radians(upper_deg[t]), np.radians(lower_deg[t])
        x[t, eb] = x[t, sh] + 0.3 * (np.sin(u) * fwd - np.cos(u) * up)
        x[t, wr] = x[t, eb] + 0.25 * (np.sin(lw) * fwd - np.cos(lw) * up)
    return x, fwd


def test_rule3_scores_opposite_swing_only():
    t = np.arange(10)
    together, fwd = _arm_path(2.0 * t, 3.0 * t)
    opposite, _ = _arm_path(2.0 * t, -3.0 * t)
    s_t = rule_scores(together, forward=fwd)["per_limb"]["right arm"]["rule3"]
    s_o = rule_scores(opposite, forward=fwd)["per_limb"]["right arm"]["rule3"]
    assert s_t == pytest.approx(0.0, abs=1e-9)
    assert s_o == pytest.approx(2.0, rel=1e-6)      # min(|2|, |-3|) deg/frame at every step


def test_select_path_without_a_passing_path_takes_the_fewest_failures():
    seq, knee = _flipped("front", 9, ("RKN", "RAK"))
    big = RuleSettings(rule3_tol=1e-9)               # nobody passes rule 3 now
    sel = select_path([knee, seq.joints3d], settings=big)
    assert sel.index == 1 and "no path passes" in sel.reason
    with pytest.raises(InputError, match="at least one path"):
        select_path([])


# ---- FR-distance transition rule -------------------------------------------------------

def _cands(labels, fr, mask=None):
    labels = np.asarray(labels, dtype=np.int8)
    n, m, _ = labels.shape
    mask = np.ones((n, m), bool) if mask is None else np.asarray(mask)
    kw = dict(positions=np.zeros((n, m, 14, 3)), labels=labels, mask=mask, unary=np.zeros((n, m)),
              fr_distance=np.asarray(fr, dtype=np.float64), tree_index=np.zeros((n, m), np.int32),
              counts=mask.sum(1), report={}, tree_counts=mask.sum(1))
    # fields the FR rule does not read (the set may grow): None
    kw.update({f.name: None for f in dataclasses.fields(CandidateSet) if f.name not in kw})
    return CandidateSet(**kw)


def _brute_fr(c, thr, frames):
    n, m = c.mask.shape
    out = np.full((n - 1, m, m), np.inf)
    for j in range(n - 1):
        for a in range(m):
            for b in range(m):
                if not (c.mask[j, a] and c.mask[j + 1, b]):
                    continue
                ok = True
                for k in range(13):
                    la, lb = c.labels[j, a, k], c.labels[j + 1, b, k]
                    if la == lb or la == 2 or lb == 2:
                        continue
                    sa, sb = c.fr_distance[j, a, k] < thr, c.fr_distance[j + 1, b, k] < thr
                    ok &= {"both": sa and sb, "either": sa or sb, "earlier": sa, "later": sb}[frames]
                out[j, a, b] = 0.0 if ok else np.inf
    return out


@pytest.mark.parametrize("frames", FR_FRAMES)
@pytest.mark.parametrize("seed", range(4))
def test_fr_rule_matches_its_definition(frames, seed):
    rng = np.random.default_rng(seed)
    n, m = 4, 5
    labels = rng.integers(0, 3, (n, m, 13))
    labels[:, 0] = labels[0, 0]          # candidate 0 keeps its labels: a path always exists
    fr = rng.random((n, m, 13)) * 0.2
    mask = rng.random((n, m)) > 0.2
    mask[:, 0] = True
    c = _cands(labels, fr, mask)
    np.testing.assert_array_equal(fr_rule(c, 0.1, frames), _brute_fr(c, 0.1, frames))


def test_fr_rule_blocked_stage_names_frame_and_joint():
    labels = np.zeros((3, 1, 13), np.int8)
    k = LABELLED_JOINTS.index(JOINTS.index("LKN"))
    labels[2, 0, k] = 1                                   # LKN switches F -> R at frame 1 -> 2
    fr = np.full((3, 1, 13), 0.5)
    c = _cands(labels, fr)
    with pytest.raises(NoPathError, match=r"frame 1 to frame 2: joint LKN"):
        fr_rule(c, 0.1)
    assert np.isfinite(fr_rule(c, 0.6)).all()             # a larger threshold lets it switch
    labels[1, 0, k] = 2                                   # D in between: compatible with both
    assert np.isfinite(fr_rule(_cands(labels, fr), 0.1)).all()


@pytest.mark.parametrize("bad", [0, -0.1, float("nan"), float("inf"), "x", True, None])
def test_fr_rule_bad_threshold(bad):
    c = _cands(np.zeros((3, 1, 13)), np.zeros((3, 1, 13)))
    with pytest.raises(InputError, match="FR threshold"):
        fr_rule(c, bad)
    with pytest.raises(InputError, match="frames"):
        fr_rule(c, 0.1, frames="middle")
