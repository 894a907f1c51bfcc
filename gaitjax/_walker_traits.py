"""Between the two passes of ``traits="walker"``: which sides of the first answer to mirror, and
the walker's traits read off the result (docs/design.md, "Knowledge that generalises").

The first pass holds every posture to the ordinary walker's means, within the population's
spreads.  For a walker unlike them it may take a limb at its mirror depth in every frame: the mirror fits those means
better, and noise-free it moves as smoothly.  What gives it away is the whole walk: the mirrored
side's traits (how far out the arm hangs, about which angle it swings) no longer match the other
side's.  So the first answer's limb pairs are tried as they are and with either or both sides
mirrored (``traits.side_hypotheses``), each scored as one walk by the objective the second pass
will hold it to: the paper's smoothness, the stance foot's cost and the knowledge's penalties,
under the traits that hypothesis itself implies (``estimate_traits``), plus what the walk says
of those traits (``traits.walk_terms``: their distance from the population's, and the two sides'
agreement).  The best hypothesis gives the traits of the second pass.

Read off an answer that was held to the population's means, a trait is pulled towards them
wherever the images say little of it (Bandai "not confident" leans 15 degrees forwards; at 2 px
the first pass's answer leans 9, the second pass's, held to 7, leans 9.5).  With
``CandidateSettings.trait_rounds`` the traits are settled first (``settle_traits``): the first
pass's frames are refined under the traits read off the last answer, and the traits read again,
an expectation-maximisation of the walker's means whose fixed point is an answer whose own means
are the ones it was held to; its slow, geometric approach is extrapolated (Aitken's
delta-squared, per trait).  Off by default: on a detector's points the means it settles on are
the detector's bias (docs/design.md, "Knowledge that generalises").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ._candidates.candidate_set import knowledge_context
from ._candidates.knowledge import WALKER_WEIGHT, discrete_priors
from ._candidates.transitions import path_stance_cost
from ._model.body import TREE_EDGES, BodyModel
from ._model.walker_priors import WalkerPriors
from ._perception.traits import TRAITS, estimate_traits, side_hypotheses, walk_terms
from ._perception.walker_frame import frame_from_posture, window_half
from ._search.costs import path_cost_np

#: Cost per unit of a filter's violation when a whole-walk hypothesis is scored (a hypothesis is
#: a continuous answer, so it may graze a filter's tolerance; one beyond it, e.g. a knee bent
#: backwards by a mirrored leg, pays per degree or per centimetre as a strong penalty would).
FILTER_WEIGHT = {"deg": 10.0, "m": 1000.0}


def walk_cost(x: np.ndarray, body: BodyModel, knowledge, priors: WalkerPriors, walker_frame, forward,
              dt: float, stance_weight: float, fps: float, up=None) -> float:
    """The whole-walk objective of an answer ``x [N, 14, 3]`` (camera frame) under ``priors``:
    smoothness + stance + the knowledge (penalties at their weights, filters at
    ``FILTER_WEIGHT``) + ``WALKER_WEIGHT / 2`` x ``walk_terms``."""
    n = len(x)
    pos = x[:, None]
    lengths = np.stack([np.linalg.norm(x[:, c] - x[:, p], axis=-1) for p, c in TREE_EDGES], -1)
    residual = (lengths - body.tree_lengths)[:, None]
    ctx = knowledge_context(n, forward, walker_frame, priors=discrete_priors(priors))
    cost = path_cost_np(pos, np.zeros(n, np.int64), dt)
    if stance_weight > 0:
        cost += float(np.sum(path_stance_cost(x, stance_weight)))
    for k in knowledge:
        v = np.asarray(k.violation(pos, residual, body, ctx), dtype=np.float64)
        w = k.weight if k.mode != "filter" else FILTER_WEIGHT.get(k.unit, 10.0)
        cost += float(w * np.sum(v))
    up_, fwd = frame_from_posture(x, up, window_half(fps))
    return cost + 0.5 * WALKER_WEIGHT * walk_terms(x, up_, fwd)


def choose_sides(x: np.ndarray, body: BodyModel, knowledge, base: WalkerPriors, walker_frame, forward,
                 dt: float, stance_weight: float, fps: float, up=None):
    """``(joints3d, priors, flipped, costs)``: the side hypothesis of the first answer ``x`` with
    the least ``walk_cost`` under its own traits (``estimate_traits`` on ``base``), those traits,
    the chains it mirrors (their middle joints) and every hypothesis' cost by name."""
    best, costs = None, {}
    for flipped, y in side_hypotheses(x):
        priors = estimate_traits(y, fps, up, base=base)
        c = walk_cost(y, body, knowledge, priors, walker_frame, forward, dt, stance_weight, fps, up)
        costs[",".join(flipped) or "none"] = c
        if best is None or c < best[0]:
            best = (c, y, priors, flipped)
    return best[1], best[2], best[3], costs


#: The largest ratio of two successive steps of a trait's mean that ``settle_traits``
#: extrapolates with (the step ``d r / (1 - r)`` at most 4 times the last one).
MAX_RATIO = 0.8


def settle_traits(x: np.ndarray, priors: WalkerPriors, base: WalkerPriors, refit, fps: float, up=None,
                  rounds: int = 2) -> tuple[WalkerPriors, list[dict]]:
    """``(priors, means)``: the walker's traits settled from ``priors`` (``choose_sides``' traits of
    the first answer ``x [N, 14, 3]``) by ``rounds`` refinements: ``refit(start, priors) ->
    joints [N, 14, 3]`` (the fitted joints of a refinement of the first pass's frames from
    ``start`` under ``priors``), each followed by ``estimate_traits`` on ``base`` of its answer.
    With two rounds or more, each trait's mean is then extrapolated from its last three values
    ``m0, m1, m2`` (steps ``d1, d2``, ratio ``r = d2 / d1`` clipped to [0, ``MAX_RATIO``]):
    ``m2 + d2 r / (1 - r)``, where the iteration would go.  ``means``: each value's traits by
    name (degrees), the extrapolation last.  ``rounds=0`` returns ``priors`` itself."""
    fields = [t.field for t in TRAITS]
    seen = [priors]
    for _ in range(rounds):
        x = refit(x, seen[-1])
        seen.append(estimate_traits(x, fps, up, base=base))
    out = seen[-1]
    if rounds >= 2:
        m = np.array([[getattr(p, f) for f in fields] for p in seen[-3:]], dtype=np.float64)
        d1, d2 = m[1] - m[0], m[2] - m[1]
        r = np.clip(np.divide(d2, d1, out=np.zeros_like(d2), where=np.abs(d1) > 1e-9), 0.0, MAX_RATIO)
        out = dataclasses.replace(out, **{f: float(v) for f, v in zip(fields, m[2] + d2 * r / (1.0 - r))})
        seen.append(out)
    return out, [{f: round(float(getattr(p, f)), 3) for f in fields} for p in seen]
