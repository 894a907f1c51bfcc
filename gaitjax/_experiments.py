"""The paper's two experiments (IV-B, V-B, V-C) on the synthetic walker, as library functions.

POS1: front camera, 9 frames; POS2: front-right camera, 18 frames.  A* with the transition
limits of Table I ((1,9,5), (1,9,3), (1,18,5), (1,18,8)); the revised A* with the FR rule
((1,9,new), (1,18,new)) and rules 3-5 choosing among its paths.  ``paper_experiment`` runs
one and returns the numbers of its tables and the postures of its figures; ``findings`` says,
as JSON, whether the cheapest path is the true one, where the true one ranks among the
revised A*'s paths, and whether rules 3-5 pick it.  The *true path* is the best surviving
candidate of every frame (docs/design.md, "Evaluation protocol").  ``gaitjax paper`` writes
them as Tables I-VII and Figs. 5-9 (``_report.paper``).
"""

from __future__ import annotations

import numpy as np

from ._candidates.transitions import fr_rule, k_nearest
from ._data.walker import synthetic_walk
from ._errors import NoPathError
from ._metrics import joint_errors
from ._perception.headpose import walking_direction
from ._pipeline import Observations, interpret
from ._search.astar import astar, heuristic_slack
from ._search.costs import path_cost_np, to_kernel_layout
from ._search.dp import stage_row_minima
from ._search.revised_astar import revised_astar
from ._selection import RULES, select_path
from ._settings import RefineSettings, RuleSettings, Settings

#: (name, view, frames, k values of Table I)
EXPERIMENTS = (("POS1", "front", 9, (5, 3)), ("POS2", "front-right", 18, (5, 8)))


def one_based(path) -> str:
    """A path as the paper writes it: ``(1,4,2,...)``, candidates numbered from 1."""
    return "(" + ",".join(str(int(x) + 1) for x in path) + ")"


def _allows(pair, path) -> bool:
    """Whether the transition set allows every step of ``path``."""
    idx = np.arange(len(path))
    return bool(np.all(np.isfinite(pair[idx[:-1], path[:-1], path[1:]])))


def paper_experiment(name: str, view: str, frames: int, ks, n_paths: int, fr_threshold: float,
                     noise_px: float = 0.0, seed: int = 0, progress=None,
                     rules: RuleSettings = RuleSettings()) -> dict:
    """Run one experiment; returns the numbers of its tables (and the arrays of its figures).

    ks : the k of the A* runs (Table I);  n_paths : paths of the revised A*;  fr_threshold : the
    FR rule's threshold (m);  progress : as ``interpret``'s (``_progress``).
    The searches' heuristic slack is ``heuristic_slack(1e-9)``.
    """
    seq = synthetic_walk(view, frames=frames, noise_px=noise_px, seed=seed)
    interp = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head,
                       Settings(solver="dp", refine=RefineSettings(enabled=False)), truth=seq.joints3d,
                       progress=progress)
    c, dt = interp.candidates, interp.dt
    idx = np.arange(c.frames)
    true_path = c.truth["best"]
    ab = np.asarray(to_kernel_layout(c.positions))
    slack = heuristic_slack(1e-9)
    out = {"name": name, "view": view, "frames": frames, "truth": seq.joints3d,
           "candidates_per_frame": [int(x) for x in c.counts], "true_path": true_path,
           "true_path_cost": path_cost_np(c.positions, true_path, dt, c.unary),
           "exact_cost": float(interp.exact[0]), "astar": [], "revised": None}
    for k in ks:
        pair = k_nearest(c, k)
        try:
            res = astar(c.positions, pair, c.unary, dt, stage_row_minima(ab, pair, c.unary, dt), slack=slack)
        except NoPathError as err:
            raise NoPathError(f"{name} (1,{frames},{k}): {err}") from None
        out["astar"].append({"params": f"(1,{frames},{k})", "k": k, "cost": res.cost, "path": res.path,
                             "nodes_expanded": res.nodes_expanded, "is_true": bool(np.all(res.path == true_path)),
                             "true_allowed": _allows(pair, true_path), "joints": c.positions[idx, res.path]})
    pair = fr_rule(c, fr_threshold)
    res = revised_astar(c.positions, pair, c.unary, dt, stage_row_minima(ab, pair, c.unary, dt), n=n_paths, slack=slack)
    joints = [c.positions[idx, p] for p in res.paths]
    sel = select_path(joints, res.costs, walking_direction(interp.head_pose), rules)
    true_rank = [i for i, p in enumerate(res.paths) if np.all(p == true_path)]
    out["revised"] = {
        "params": f"(1,{frames},new)", "costs": res.costs, "paths": res.paths, "joints": joints,
        "nodes_expanded": res.nodes_expanded, "distinct_nodes": res.distinct_nodes,
        "true_allowed": _allows(pair, true_path), "true_rank": true_rank[0] if true_rank else None,
        "selection": sel, "mpjpe_mm": [float(1000 * joint_errors(j, seq.joints3d).mean()) for j in joints],
        "label_accuracy": [float(np.mean(p == true_path)) for p in res.paths],
    }
    return out


def findings(e: dict) -> dict:
    """The JSON of one experiment (``paper_experiment``'s result): the A* runs and the revised A*."""
    r = e["revised"]
    sel = r["selection"].index
    return {
        "experiment": e["name"], "view": e["view"], "frames": e["frames"],
        "exact_cost": e["exact_cost"], "true_path_cost": e["true_path_cost"],
        "astar": [{"params": a["params"], "cost": a["cost"], "nodes_expanded": a["nodes_expanded"],
                   "path": one_based(a["path"]), "cheapest_is_true": a["is_true"],
                   "true_path_allowed": a["true_allowed"]} for a in e["astar"]],
        "revised": {"params": r["params"], "costs": [float(x) for x in r["costs"]],
                    "nodes_expanded": r["nodes_expanded"], "true_path_allowed": r["true_allowed"],
                    "cheapest_is_true": r["true_rank"] == 0,
                    "true_rank": None if r["true_rank"] is None else r["true_rank"] + 1,
                    "selected": sel + 1, "selected_is_true": r["true_rank"] == sel,
                    "selection_reason": r["selection"].reason,
                    "mpjpe_mm": r["mpjpe_mm"], "label_accuracy": r["label_accuracy"],
                    "rule_scores": [{k: s[k] for k in RULES} for s in r["selection"].scores],
                    "selected_mpjpe_no_worse_than_path1": r["mpjpe_mm"][sel] <= r["mpjpe_mm"][0] + 1e-9},
    }
