"""Oracles for the fast paths of the candidate stage (issue 13): the tree enumerated by prefixes,
the knowledge evaluated on the survivors only, the stance cost on the real candidates only.
Each is checked against a direct, posture-by-posture (or pair-by-pair) computation."""

import numpy as np
import pytest

from gaitjax import synthetic_walk
from gaitjax._candidates import candidate_set
from gaitjax._candidates.candidate_set import build_candidates
from gaitjax._candidates.knowledge import default_knowledge
from gaitjax._candidates.transitions import add_stance_cost, fr_rule, stance_cost, with_cost
from gaitjax._candidates.tree import TREE_SIZE, _BITS, enumerate_tree
from gaitjax._model.body import D, JOINT_INDEX
from gaitjax._model.geometry import positions_for_labels


@pytest.mark.parametrize("view,noise,merge", [("front-right", 2.0, 0.01), ("side", 5.0, 0.05), ("front", 0.0, 0.0)])
def test_every_tree_posture_is_its_label_vector_walked_one_by_one(view, noise, merge):
    seq = synthetic_walk(view, frames=3, noise_px=noise, seed=2)
    rays, neck = seq.camera.rays(seq.joints2d), seq.joints3d[:, 0]
    tree = enumerate_tree(rays, neck, seq.body.tree_lengths, merge)
    assert tree.positions.shape == (3, TREE_SIZE, 14, 3)
    shape = tree.labels.shape[:2]
    rebuilt = positions_for_labels(np.broadcast_to(rays[:, None], shape + rays.shape[1:]),
                                   np.broadcast_to(neck[:, None], shape + (3,)), seq.body.tree_lengths, tree.labels)
    ok = tree.valid
    assert ok.sum() > 0
    np.testing.assert_array_equal(rebuilt[ok], tree.positions[ok])
    # tree index c carries its label vector in its bits (R = 1), except at D joints
    not_d = tree.labels != D
    bits = np.broadcast_to(_BITS, tree.labels.shape)
    np.testing.assert_array_equal(tree.labels[not_d], bits[not_d].astype(np.int8))
    # a posture is invalid exactly when it takes R at a D joint or puts a joint behind the camera
    dup = ((tree.labels == D) & bits).any(-1)
    behind = (tree.positions[:, :, 1:, 2] <= 0).any(-1)
    np.testing.assert_array_equal(tree.valid, ~dup & ~behind)


@pytest.mark.parametrize("rules", ["walker", "both", "off"])
def test_knowledge_on_survivors_only_gives_the_same_candidates(monkeypatch, rules):
    seq = synthetic_walk("front", frames=8, noise_px=3.0, seed=4)
    rays, neck = seq.camera.rays(seq.joints2d), seq.joints3d[:, 0]
    fwd = np.tile([0.0, 0.0, -1.0], (8, 1))
    kw = dict(truth=seq.joints3d, forward=fwd, relax=True, chunk=3,
              walker_frame=(np.array([0.0, -1.0, 0.0]), fwd) if rules == "walker" else None)
    kn = default_knowledge(rules=rules)
    fast = build_candidates(rays, neck, seq.body, kn, 0.01, **kw)
    monkeypatch.setattr(candidate_set, "COMPACT_BELOW", 0.0)      # never compact: the whole tree
    full = build_candidates(rays, neck, seq.body, kn, 0.01, **kw)
    for f in ("positions", "labels", "mask", "unary", "fr_distance", "tree_index", "counts", "tree_counts"):
        np.testing.assert_array_equal(getattr(fast, f), getattr(full, f), err_msg=f)
    for name in full.report:
        np.testing.assert_array_equal(fast.report[name], full.report[name], err_msg=name)
    for name in full.truth:
        np.testing.assert_array_equal(fast.truth[name], full.truth[name], err_msg=name)
    assert (fast.unary[fast.mask] > 0).any() == (rules != "off")


def test_stance_cost_is_the_slower_ankle_pair_by_pair():
    seq = synthetic_walk("front", frames=5, noise_px=2.0, seed=1)
    rays, neck = seq.camera.rays(seq.joints2d), seq.joints3d[:, 0]
    c = build_candidates(rays, neck, seq.body, default_knowledge(rules="off"), 0.01, relax=True)
    assert len(set(c.counts.tolist())) > 1                     # padding exists
    cost = stance_cost(c, 1000.0)
    r, l = JOINT_INDEX["RAK"], JOINT_INDEX["LAK"]
    for j in range(c.frames - 1):
        for a in range(c.size):
            for b in range(0, c.size, 7):
                if not (c.mask[j, a] and c.mask[j + 1, b]):
                    assert cost[j, a, b] == 0.0
                    continue
                p, q = c.positions[j, a], c.positions[j + 1, b]
                want = 1000.0 * min(np.linalg.norm(q[r] - p[r]), np.linalg.norm(q[l] - p[l]))
                assert cost[j, a, b] == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_stance_cost_in_place_is_the_same_transition_set():
    """``add_stance_cost`` (the pipeline's, frame by frame into the transition set) gives
    ``with_cost(pair, stance_cost(...))`` to the bit, forbidden pairs and padding included."""
    seq = synthetic_walk("front", frames=6, noise_px=2.0, seed=3)
    rays, neck = seq.camera.rays(seq.joints2d), seq.joints3d[:, 0]
    c = build_candidates(rays, neck, seq.body, default_knowledge(rules="off"), 0.01, relax=True)
    pair = fr_rule(c, 0.05)
    assert np.isinf(pair[c.mask[:-1, :, None] & c.mask[1:, None, :]]).any()   # some pairs forbidden
    want = with_cost(pair, stance_cost(c, 1000.0))
    got = add_stance_cost(pair.copy(), c, 1000.0)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("rules", ["walker", "both"])
def test_the_chunk_of_frames_enumerated_at_once_does_not_change_the_candidates(rules):
    """``chunk`` bounds the tree's memory (8192 postures a frame); frame by frame, in chunks of 3
    and all 9 frames at once give the same arrays (the relaxed filters included: 3 px)."""
    seq = synthetic_walk("front", frames=9, noise_px=3.0, seed=4)
    rays, neck = seq.camera.rays(seq.joints2d), seq.joints3d[:, 0]
    fwd = np.tile([0.0, 0.0, -1.0], (9, 1))
    kw = dict(truth=seq.joints3d, forward=fwd, relax=True,
              walker_frame=(np.array([0.0, -1.0, 0.0]), fwd) if rules == "walker" else None)
    kn = default_knowledge(rules=rules)
    runs = [build_candidates(rays, neck, seq.body, kn, 0.01, chunk=c, **kw) for c in (1, 3, 9)]
    for other in runs[1:]:
        for f in ("positions", "labels", "mask", "unary", "fr_distance", "tree_index", "counts", "tree_counts"):
            np.testing.assert_array_equal(getattr(other, f), getattr(runs[0], f), err_msg=f)
        for name in runs[0].report:
            np.testing.assert_array_equal(other.report[name], runs[0].report[name], err_msg=name)
    assert sum(runs[0].report[n].sum() for n in runs[0].report) > 0          # the filters did prune
