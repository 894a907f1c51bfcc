"""Walking rules 3-5 (paper V-C) as scores over a whole path, and the final choice of path.

Each rule gives a non-negative *score* (0 = perfectly satisfied, larger = worse, in the rule's
own unit) rather than pass/fail; a path *passes* a rule when its score is at most the rule's
tolerance.  All angles are measured in one walking frame per path: ``up`` is the mean torso
axis (PEL -> NCK) over the path, ``forward`` the walking direction (given, e.g. the head's
facing direction, or else the mean torso forward) made orthogonal to up, ``left = up x
forward``.  The *sagittal angle* of a segment is its angle from hanging straight down, in the
plane spanned by up and forward, positive forwards.

- Rule 3 (shoulder/elbow and hip/knee swing together): over each step between frames the
  upper segment (upper arm, thigh) and the lower one (forearm, shank) of a limb should not
  swing in opposite directions.  Score: mean over steps and the four limbs of
  ``min(|v_upper|, |v_lower|)`` where the two sagittal angular velocities have opposite signs
  (0 otherwise), degrees per frame.
- Rule 4 (each limb moves in a plane parallel to the walking direction): the trajectories of a
  limb's two distal joints relative to its root (elbow and wrist relative to the shoulder,
  knee and ankle relative to the hip) should lie on a plane that contains the forward
  direction.  Score: RMS distance (mm) of those points from their best such plane (the
  smallest principal axis of their (up, left) coordinates), averaged over the four limbs.
- Rule 5 (at most one knee flexed; the other leg near vertical while one is clearly flexed):
  per frame, ``max(0, min(flexion_R, flexion_L) - knee_tol)`` plus, when one knee is flexed by
  more than ``clear_deg``, ``max(0, tilt_other - vertical_tol)`` where ``tilt_other`` is the
  angle (deg) of the other leg's hip -> ankle line from vertical.  Score: mean over frames,
  degrees.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ._errors import InputError
from ._model.body import JOINT_INDEX as J
from ._model.frames import flexion_deg, path_walking_frame
from ._model.geometry import unit
from ._perception.headpose import walking_direction
from ._settings import RuleSettings

#: limb -> (root, middle, distal) joints
LIMB_CHAINS = {
    "right arm": ("RSH", "REB", "RWR"), "left arm": ("LSH", "LEB", "LWR"),
    "right leg": ("RHP", "RKN", "RAK"), "left leg": ("LHP", "LKN", "LAK"),
}
RULES = ("rule3", "rule4", "rule5")
UNITS = {"rule3": "deg/frame", "rule4": "mm", "rule5": "deg"}


def _sagittal_deg(seg, forward, up):
    return np.degrees(np.arctan2(seg @ forward, -(seg @ up)))


def rule_scores(joints3d: np.ndarray, forward: np.ndarray | None = None,
                settings: RuleSettings = RuleSettings()) -> dict:
    """Scores of rules 3-5 for one path.

    Parameters
    ----------
    joints3d : float[N, 14, 3]   the path's postures (m), N >= 3
    forward : float[3], optional  walking direction (camera frame)

    Returns
    -------
    dict: ``rule3``, ``rule4``, ``rule5`` (floats, see the module docstring) and ``per_limb``
    {limb: {"rule3": ..., "rule4": ...}}.
    """
    x = np.asarray(joints3d, dtype=np.float64)
    fwd, up, left = path_walking_frame(x, forward)
    per_limb, r3, r4 = {}, [], []
    for limb, (a, b, c) in LIMB_CHAINS.items():
        upper = _sagittal_deg(x[:, J[b]] - x[:, J[a]], fwd, up)
        lower = _sagittal_deg(x[:, J[c]] - x[:, J[b]], fwd, up)
        vu, vl = np.diff(upper), np.diff(lower)
        moving = (np.abs(vu) > settings.still_deg) & (np.abs(vl) > settings.still_deg)
        v3 = float(np.mean(np.where(moving & (vu * vl < 0), np.minimum(np.abs(vu), np.abs(vl)), 0.0)))
        rel = np.concatenate([x[:, J[b]] - x[:, J[a]], x[:, J[c]] - x[:, J[a]]])   # [2N, 3]
        uv = np.stack([rel @ up, rel @ left], -1)
        cov = np.cov(uv.T, bias=True)
        v4 = float(1000 * np.sqrt(max(np.linalg.eigvalsh(cov)[0], 0.0)))
        per_limb[limb] = {"rule3": v3, "rule4": v4}
        r3.append(v3)
        r4.append(v4)
    flex = np.stack([flexion_deg(x, f"{s}HP", f"{s}KN", f"{s}AK") for s in "RL"], -1)   # [N, 2]
    both = np.maximum(flex.min(-1) - settings.knee_tol, 0.0)
    tilt = np.stack([np.degrees(np.arccos(np.clip(unit(x[:, J[f"{s}AK"]] - x[:, J[f"{s}HP"]]) @ -up, -1, 1)))
                     for s in "RL"], -1)                                                 # [N, 2]
    other_tilt = tilt[:, ::-1]
    vertical = np.where(flex > settings.clear_deg, np.maximum(other_tilt - settings.vertical_tol, 0.0), 0.0).max(-1)
    return {"rule3": float(np.mean(r3)), "rule4": float(np.mean(r4)),
            "rule5": float(np.mean(both + vertical)), "per_limb": per_limb}


@dataclasses.dataclass(frozen=True)
class Selection:
    """The chosen path and why.

    index : int        position of the chosen path in the list given
    scores : list      rule scores of every path (dicts as ``rule_scores``)
    passed : list      per path, {rule: bool}
    reason : str       one sentence saying why the winner won
    """

    index: int
    scores: list
    passed: list
    reason: str


def select_path(paths, costs=None, forward: np.ndarray | None = None,
                settings: RuleSettings = RuleSettings()) -> Selection:
    """Pick the final interpretation among candidate paths with rules 3-5.

    ``paths``: a sequence of ``joints3d [N, 14, 3]`` in cost order (cheapest first), e.g. the
    revised A*'s paths.  The winner is the cheapest path that passes all three rules (as the
    paper keeps the path "checked against Rules 3 to 5 without failure"); if none passes all,
    the path failing the fewest rules, then the one with the smallest summed excess over the
    tolerances (each excess divided by its tolerance), then the cheapest.
    """
    paths = list(paths)
    if not paths:
        raise InputError("select_path needs at least one path")
    tol = {"rule3": settings.rule3_tol, "rule4": settings.rule4_tol, "rule5": settings.rule5_tol}
    scores = [rule_scores(p, forward, settings) for p in paths]
    passed = [{r: s[r] <= tol[r] for r in RULES} for s in scores]
    excess = [sum(max(s[r] - tol[r], 0.0) / tol[r] for r in RULES) for s in scores]
    fails = [sum(not v for v in p.values()) for p in passed]
    index = min(range(len(paths)), key=lambda i: (fails[i], excess[i], i))
    cost_txt = "" if costs is None else f" (cost {float(costs[index]):.4f})"
    if fails[index] == 0:
        earlier = [i + 1 for i in range(index) if fails[i]]
        why = (f"path {index + 1}{cost_txt} is the cheapest that passes rules 3-5"
               + (f"; cheaper paths {earlier} fail " + ", ".join(
                   f"#{i}: " + "/".join(r for r in RULES if not passed[i - 1][r]) for i in earlier)
                  if earlier else ""))
    else:
        why = (f"no path passes all of rules 3-5; path {index + 1}{cost_txt} fails the fewest "
               f"({fails[index]}: {', '.join(r for r in RULES if not passed[index][r])}) with the "
               "smallest excess over the tolerances")
    return Selection(index, scores, passed, why)


def paths_report(interp, truth: np.ndarray | None = None, settings: RuleSettings = RuleSettings()) -> dict:
    """The revised A*'s paths of an interpretation, scored by rules 3-5, as JSON-ready data.

    ``interp.revised`` must be set (``Settings.paths`` / ``delta``).  Returns ``{"paths": [...],
    "selected": i, "selection_reason": str}``; each path has ``cost``, ``path``, ``rule_scores``,
    ``passed`` and, with ``truth [N, 14, 3]``, ``label_accuracy`` (fraction of frames on the
    best candidate) and ``mpjpe_mm``.
    """
    res, c = interp.revised, interp.candidates
    frames = np.arange(c.frames)
    joints = [c.positions[frames, p] for p in res.paths]
    forward = walking_direction(interp.head_pose) if interp.head_pose is not None else None
    sel = select_path(joints, res.costs, forward, settings)
    out = []
    for i, (cost, p) in enumerate(zip(res.costs, res.paths)):
        item = {"cost": float(cost), "path": [int(x) for x in p],
                "rule_scores": {r: sel.scores[i][r] for r in RULES}, "passed": sel.passed[i]}
        if truth is not None:
            item["mpjpe_mm"] = float(1000 * np.linalg.norm(joints[i] - truth, axis=-1).mean())
            if c.truth is not None:
                item["label_accuracy"] = float(np.mean(p == c.truth["best"]))
        out.append(item)
    return {"paths": out, "selected": sel.index, "selection_reason": sel.reason,
            "revised_astar": {"nodes_expanded": res.nodes_expanded, "nodes_generated": res.nodes_generated,
                              "distinct_nodes": res.distinct_nodes}}
