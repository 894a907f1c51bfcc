"""The walker's traits settled before the second pass (``_walker_traits.settle_traits``): the
extrapolation of the refinements' geometric approach, and on a walker whose lean the images say
little of, a lean nearer its own."""

import dataclasses
import warnings

import numpy as np
import pytest

from gaitjax import WalkerPriors, synthetic_walk
from gaitjax import _walker_traits as wt
from gaitjax._perception.traits import TRAITS, trait_values
from gaitjax._perception.walker_frame import frame_from_posture
from gaitjax._settings import CandidateSettings


def _contraction(monkeypatch, target, ratio):
    """A fake refinement whose answer's lean is ``target + ratio (prior's lean - target)``, read
    back by a fake ``estimate_traits``; every other trait stays. ``calls`` counts the refits."""
    calls = []

    def refit(start, pri):
        calls.append(pri.lean_forward_deg)
        return np.full((4, 14, 3), target + ratio * (pri.lean_forward_deg - target))

    monkeypatch.setattr(wt, "estimate_traits",
                        lambda x, fps, up, base: dataclasses.replace(base, lean_forward_deg=float(x[0, 0, 0])))
    return refit, calls


@pytest.mark.parametrize("ratio", [0.3, 0.7])
def test_settle_traits_extrapolates_a_geometric_approach_to_its_fixed_point(monkeypatch, ratio):
    """Two rounds of a linear contraction and Aitken's step land on its fixed point exactly; the
    rounds start from the priors given, and every value is recorded, the extrapolation last."""
    refit, calls = _contraction(monkeypatch, 15.0, ratio)
    start = dataclasses.replace(WalkerPriors(), lean_forward_deg=5.0)
    out, means = wt.settle_traits(np.zeros((4, 14, 3)), start, WalkerPriors(), refit, 30.0, rounds=2)
    assert out.lean_forward_deg == pytest.approx(15.0, abs=1e-9)
    assert calls == pytest.approx([5.0, 15.0 - 10.0 * ratio])
    assert [m["lean_forward_deg"] for m in means] == pytest.approx(
        [5.0, 15.0 - 10.0 * ratio, 15.0 - 10.0 * ratio ** 2, 15.0], abs=1e-3)
    assert set(means[0]) == {t.field for t in TRAITS}


def test_settle_traits_steps_at_most_four_times_the_last_and_never_against_it(monkeypatch):
    """A slow approach (ratio 0.95) is extrapolated with the ratio clipped at ``MAX_RATIO`` (the
    step 4 times the last, short of the fixed point); an oscillating one (ratio -0.5) is not
    extrapolated; one round, or none, is the plain iteration."""
    refit, _ = _contraction(monkeypatch, 15.0, 0.95)
    start = dataclasses.replace(WalkerPriors(), lean_forward_deg=5.0)
    out, _ = wt.settle_traits(None, start, WalkerPriors(), refit, 30.0, rounds=2)
    m1, m2 = 15.0 - 9.5, 15.0 - 10.0 * 0.95 ** 2
    assert out.lean_forward_deg == pytest.approx(m2 + 4.0 * (m2 - m1))
    assert m2 < out.lean_forward_deg < 15.0
    refit, _ = _contraction(monkeypatch, 15.0, -0.5)
    out, _ = wt.settle_traits(None, start, WalkerPriors(), refit, 30.0, rounds=2)
    assert out.lean_forward_deg == pytest.approx(15.0 - 10.0 * 0.25)
    refit, calls = _contraction(monkeypatch, 15.0, 0.5)
    out, means = wt.settle_traits(None, start, WalkerPriors(), refit, 30.0, rounds=1)
    assert out.lean_forward_deg == pytest.approx(10.0) and len(means) == 2
    out, means = wt.settle_traits(None, start, WalkerPriors(), refit, 30.0, rounds=0)
    assert out is start and len(means) == 1 and len(calls) == 1


def test_trait_rounds_must_be_a_whole_number():
    from gaitjax import InputError
    for bad in (-1, 1.5, True):
        with pytest.raises(InputError, match="trait_rounds"):
            CandidateSettings(trait_rounds=bad)


def test_settled_traits_bring_a_leaning_walker_nearer_its_lean():
    """A walker leaning 14 degrees forwards, seen from 30 degrees at 2 px: the first answer, held to
    the ordinary walker's lean, leans less; two rounds bring the second pass's mean nearer the
    walk's own lean than the first answer's traits are, and the answer with them is nearer the
    truth (root-relative)."""
    from gaitjax import Observations, Settings, interpret
    from gaitjax._settings import RefineSettings, SearchSettings
    from gaitjax._data.walker import WalkerParams
    seq = synthetic_walk(30.0, frames=40, noise_px=2.0, seed=1, params=WalkerParams(lean_deg=14.0, arm_swing_offset_deg=14.0),
                         camera_height=1.0)
    up, fwd = frame_from_posture(seq.joints3d, None, 5)
    truth = float(np.median(trait_values(seq.joints3d, up, fwd)["lean_forward_deg"]))
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    out = {}

    def rootrel(x):
        a, b = x - x[:, 7:8], seq.joints3d - seq.joints3d[:, 7:8]
        return float(np.linalg.norm(a - b, axis=-1).mean())
    for rounds in (0, 2):
        s = Settings(candidates=CandidateSettings(walking_rules="walker", root="pnp", traits="walker",
                                                  trait_rounds=rounds),
                     search=SearchSettings(stance_weight=1000.0), refine=RefineSettings(pixel_sigma=2.0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)        # a refinement out of steps
            out[rounds] = interpret(obs, seq.body, seq.camera, seq.head, s)
    assert out[0].first_pass["settled"] is None and len(out[2].first_pass["settled"]) == 4
    from gaitjax.cli._continuous import traits_report
    assert "settled_deg" not in traits_report(out[0])
    assert traits_report(out[2])["settled_deg"] == out[2].first_pass["settled"]
    assert out[2].first_pass["settled"][-1]["lean_forward_deg"] == pytest.approx(out[2].priors.lean_forward_deg,
                                                                                 abs=1e-3)
    lean = {k: r.priors.lean_forward_deg for k, r in out.items()}
    assert abs(lean[2] - truth) < abs(lean[0] - truth) - 1.0, (lean, truth)

    assert rootrel(out[2].refined.joints3d) < rootrel(out[0].refined.joints3d)


def test_trait_rounds_are_off_by_default_and_evaluate_passes_them_on():
    """Off by default (a detector's conventions bias the means it settles on); ``--trait-rounds``
    reaches the settings, and evaluate's reconstruct command carries it where it is not 0."""
    from gaitjax.cli import build_parser
    from gaitjax.cli.evaluate import evaluate_settings, reconstruct_command
    assert CandidateSettings().trait_rounds == 0
    for argv, want in (([], 0), (["--trait-rounds", "2"], 2)):
        args = build_parser().parse_args(["evaluate", "walk.bvh", *argv])
        assert evaluate_settings(args).candidates.trait_rounds == want
        cmd = reconstruct_command("exp", 30.0, args)
        assert ("--trait-rounds 2" in cmd) == (want == 2), cmd
    with pytest.raises(SystemExit):
        build_parser().parse_args(["evaluate", "walk.bvh", "--trait-rounds", "-1"])
