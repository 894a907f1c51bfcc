"""What decides an interpretation (``gaitjax._explain``): the cost split by term adds up to the
searches' cost, term by term as the candidate stage summed it, and relabelled paths change only
the joints asked for."""

import dataclasses

import numpy as np
import pytest

from gaitjax import InputError, Observations, RefineSettings, Settings, interpret, synthetic_walk
from gaitjax._explain import WALKER_GROUPS, cost_terms, with_labels_of
from gaitjax._model.body import JOINTS, LABELLED_JOINTS
from gaitjax._search.costs import path_cost_np


@pytest.fixture(scope="module")
def run():
    seq = synthetic_walk("front", frames=12, noise_px=1.0, seed=3)
    settings = Settings(solver="dp", walking_rules="walker", stance_weight=1000.0, refine=RefineSettings(enabled=False))
    interp = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head, settings,
                       truth=seq.joints3d)
    return seq, settings, interp


def test_cost_terms_add_up_to_the_path_cost_and_to_the_candidates_unary(run):
    seq, settings, interp = run
    c = interp.candidates
    fr = np.arange(c.frames)
    for path in (interp.path, c.truth["best"]):
        terms = cost_terms(interp, seq.body, settings, path)
        penalties = {k: v for k, v in terms.items() if k not in ("smoothness", "transitions") and ":" not in k}
        assert set(penalties) >= {"counter_swing", "thigh_plane", "walker_frame"}
        # the penalties evaluated again on the path are what the candidate stage summed
        assert sum(penalties.values()) == pytest.approx(c.unary[fr, path].sum(), rel=1e-9)
        total = terms["smoothness"] + terms["transitions"] + sum(penalties.values())
        assert total == pytest.approx(path_cost_np(c.positions, path, interp.dt, c.unary, interp.pair), rel=1e-9)
        assert terms["transitions"] > 0.0                    # the stance foot's cost is in
        groups = [terms[f"walker_frame: {name}"] for name, _ in WALKER_GROUPS]
        assert sum(groups) == pytest.approx(terms["walker_frame"], rel=1e-9)
    assert sum(v for k, v in cost_terms(interp, seq.body, settings).items() if ":" not in k) == pytest.approx(
        interp.cost, rel=1e-6)                               # the chosen path: the optimum (float32 search)


def test_with_labels_of_changes_only_the_joints_asked_for(run):
    seq, settings, interp = run
    c = interp.candidates
    fr = np.arange(c.frames)
    everything = [JOINTS[j] for j in LABELLED_JOINTS]
    np.testing.assert_array_equal(with_labels_of(interp, everything, source=interp.path), interp.path)
    best = c.truth["best"]
    np.testing.assert_array_equal(with_labels_of(interp, everything), best)
    arm = ("LEB", "LWR")
    slots = [LABELLED_JOINTS.index(JOINTS.index(j)) for j in arm]
    other = np.setdiff1d(np.arange(len(LABELLED_JOINTS)), slots)
    mixed = with_labels_of(interp, arm)
    np.testing.assert_array_equal(c.labels[fr, mixed][:, other], c.labels[fr, interp.path][:, other])
    found = mixed != interp.path
    np.testing.assert_array_equal(c.labels[fr, mixed][found][:, slots], c.labels[fr, best][found][:, slots])


def test_explain_needs_the_candidate_set_and_labelled_joints(run):
    seq, settings, interp = run
    with pytest.raises(InputError, match="'NCK' is not a labelled joint"):
        with_labels_of(interp, ("RHP", "NCK"))           # the root has no label
    with pytest.raises(InputError, match="'elbow' is not a labelled joint"):
        with_labels_of(interp, ("elbow",))
    bare = dataclasses.replace(interp, candidates=None)
    with pytest.raises(InputError, match="kept no candidate set"):
        cost_terms(bare, seq.body, settings)
