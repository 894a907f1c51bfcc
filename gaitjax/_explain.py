"""What decides an interpretation: a path's cost split by term, and paths with some labels changed.

``cost_terms`` splits the cost the searches minimise (docs/design.md, "Cost of a triple") into
the paper's smoothness (the angular acceleration), the transitions (the stance foot's cost) and
one entry per penalty of the knowledge, and the walker-frame penalty further into its residual
groups ("Knowledge in the walker's frame").  ``with_labels_of`` builds the path whose labels are
another path's on some joints only, e.g. the best candidate's on one limb: the difference of
the two paths' terms says which knowledge chose the limb's labels (``python -m benchmarks
decide``; docs/design.md, "What smoothness can and cannot decide").  Both need the candidate set,
which ``interpret`` keeps unless it streams (``keep_graph=False`` without a truth).
"""

from __future__ import annotations

import numpy as np

from ._candidates.candidate_set import knowledge_context
from ._candidates.knowledge import DISCRETE_PRIORS, default_knowledge, discrete_priors, walker_terms
from ._errors import InputError
from ._model.body import JOINTS, LABELLED_JOINTS, BodyModel
from ._model.walker_priors import ARM_RESIDUALS, FOREARM_RESIDUALS, GIRDLES, LEGS, N_RESIDUALS, walker_residuals
from ._perception.headpose import walking_direction
from ._pipeline import Interpretation
from ._search.costs import path_cost_np
from ._settings import Settings

_GIRDLE = slice(FOREARM_RESIDUALS.stop + 2, FOREARM_RESIDUALS.stop + 2 + 3 * len(GIRDLES))
#: The walker-frame residuals by group (``walker_residuals``' order), as reported.
WALKER_GROUPS = (
    ("legs' plane", slice(0, len(LEGS))),
    ("upper arms out", ARM_RESIDUALS),
    ("forearms' plane", slice(FOREARM_RESIDUALS.start, FOREARM_RESIDUALS.stop, 2)),
    ("elbows' bend", slice(FOREARM_RESIDUALS.start + 1, FOREARM_RESIDUALS.stop, 2)),
    ("lean", slice(FOREARM_RESIDUALS.stop, FOREARM_RESIDUALS.stop + 2)),
    ("girdles", _GIRDLE),
    ("arm swing", slice(_GIRDLE.stop, _GIRDLE.stop + 1)),
    ("thigh swing", slice(_GIRDLE.stop + 1, _GIRDLE.stop + 2)),
)
assert _GIRDLE.stop + 2 == N_RESIDUALS


def _needs_graph(interp: Interpretation) -> None:
    if interp.candidates is None or interp.pair is None:
        raise InputError("the interpretation kept no candidate set: run interpret with keep_graph=True "
                         "(the default) or with a truth")


def with_labels_of(interp: Interpretation, joints, source=None, path=None) -> np.ndarray:
    """``int[frames]``: the path whose labels are ``path``'s (default the chosen one) except on
    ``joints`` (names, e.g. ``("LEB", "LWR")``), where they are ``source``'s (default the best
    candidate's, ``candidates.truth["best"]``), frame by frame.  A frame with no candidate of
    that combination (the knowledge removed it) keeps ``path``'s."""
    _needs_graph(interp)
    c = interp.candidates
    path = np.asarray(interp.path if path is None else path)
    if source is None:
        if c.truth is None:
            raise InputError("with_labels_of: no source path, and the candidates were built without a truth")
        source = c.truth["best"]
    unknown = [j for j in joints if j not in JOINTS or JOINTS.index(j) not in LABELLED_JOINTS]
    if unknown:
        raise InputError(f"with_labels_of: {unknown[0]!r} is not a labelled joint ({', '.join(JOINTS[j] for j in LABELLED_JOINTS)})")
    slots = [LABELLED_JOINTS.index(JOINTS.index(j)) for j in joints]
    fr = np.arange(c.frames)
    want = c.labels[fr, path].copy()
    want[:, slots] = c.labels[fr, np.asarray(source)][:, slots]
    match = np.all(c.labels == want[:, None, :], axis=-1) & c.mask        # [frames, M]
    return np.where(match.any(1), np.argmax(match, axis=1), path)


def cost_terms(interp: Interpretation, body: BodyModel, settings: Settings = Settings(), path=None) -> dict:
    """The cost of ``path`` (default the chosen one) by term, ``{name: float}``:

    - ``"smoothness"``: the paper's summed angular acceleration;
    - ``"transitions"``: the transitions' costs (the stance foot, ``stance_cost``);
    - one entry per penalty of the knowledge (``settings``' candidates, as ``interpret`` ran
      them), e.g. ``"counter_swing"``, ``"walker_frame"``;
    - ``"walker_frame: <group>"`` for each of ``WALKER_GROUPS``, which sum to ``"walker_frame"``.

    ``"smoothness"``, ``"transitions"`` and the penalties sum to ``path_cost_np`` of the path.
    ``body`` and ``settings`` are those ``interpret`` was given."""
    _needs_graph(interp)
    c = interp.candidates
    path = np.asarray(interp.path if path is None else path)
    fr = np.arange(c.frames)
    pos = c.positions[fr, path]                                         # [N, 14, 3]
    out = {"smoothness": path_cost_np(c.positions, path, interp.dt),
           "transitions": float(np.asarray(interp.pair, np.float64)[fr[:-1], path[:-1], path[1:]].sum())}
    knowledge = settings.candidates.knowledge
    if knowledge is None:
        knowledge = default_knowledge(rules=settings.candidates.walking_rules)
    forward = walking_direction(interp.head_pose) if interp.head_pose is not None else None
    priors = DISCRETE_PRIORS if interp.priors is None else discrete_priors(interp.priors)
    ctx = knowledge_context(c.frames, forward, interp.walker_frame, priors=priors)
    residual = np.zeros((c.frames, 1, len(LABELLED_JOINTS)))
    for k in knowledge:
        if k.mode == "filter":
            continue
        out[k.name] = float(k.weight * np.sum(k.violation(pos[:, None], residual, body, ctx)))
        if k.name == "walker_frame" and "up" in ctx:
            r = walker_residuals(pos, ctx["up"], ctx["walker_forward"][:, 0], priors)
            for name, sl in WALKER_GROUPS:
                out[f"walker_frame: {name}"] = float(k.weight * np.sum(walker_terms(r)[:, sl]))
    return out
