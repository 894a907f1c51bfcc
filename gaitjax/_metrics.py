"""Evaluation against true postures (docs/design.md, "Evaluation protocol")."""

from __future__ import annotations

import numpy as np

from ._model.body import JOINTS, LIMBS, LABELLED_JOINTS
from ._pipeline import Interpretation
from ._search.costs import path_cost_np

GROSS_ERROR_M = 0.100


def joint_errors(joints3d: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-frame, per-joint position error (m): ``[frames, 14]``."""
    return np.linalg.norm(joints3d - truth, axis=-1)


def per_joint_table(err: np.ndarray) -> dict:
    """Joint name -> {mean, var} of the error in mm (as the paper's Tables II-VII)."""
    mm = err * 1000.0
    return {name: {"mean": float(mm[:, j].mean()), "var": float(mm[:, j].var())} for j, name in enumerate(JOINTS)}


def limb_label_accuracy(labels: np.ndarray, best_labels: np.ndarray) -> dict:
    """Fraction of frames where each limb's labels equal those of the best candidate."""
    out = {}
    for limb, joints in LIMBS.items():
        slots = [LABELLED_JOINTS.index(j) for j in joints[1:]]
        out[limb] = float(np.mean(np.all(labels[:, slots] == best_labels[:, slots], axis=1)))
    return out


def evaluate(interp: Interpretation, truth: np.ndarray) -> dict:
    """Metrics of an interpretation whose candidates were built with ``truth``."""
    c = interp.candidates
    frames = np.arange(c.frames)
    best = c.truth["best"]
    err = joint_errors(interp.joints3d, truth)
    best_allowed = bool(np.all(np.isfinite(interp.pair[frames[:-1], best[:-1], best[1:]])))
    true_cost = path_cost_np(c.positions, best, interp.dt, c.unary)
    out = {
        "frames": int(c.frames),
        "candidates_per_frame": [int(x) for x in c.counts],
        "tree_postures_per_frame": [int(x) for x in c.tree_counts],
        "candidate_recall": float(np.mean(c.truth["tree_best_survives"])),
        "tree_best_error_mm": float(1000 * np.mean(c.truth["tree_best_error"])),
        "oracle_mpjpe_mm": float(1000 * np.mean(c.truth["best_error"])),
        "label_accuracy": float(np.mean(interp.path == best)),
        "limb_label_accuracy": limb_label_accuracy(interp.labels, c.labels[frames, best]),
        "mpjpe_mm": float(1000 * err.mean()),
        "gross_error_rate": float(np.mean(err > GROSS_ERROR_M)),
        "per_joint_error_mm": per_joint_table(err),
        "true_path_cost": float(true_cost) if best_allowed else None,
        "true_path_allowed": best_allowed,
        "true_path_cost_unrestricted": float(true_cost),
        "filter_report": {k: [int(x) for x in v] for k, v in c.report.items()},
        "relaxed_frames": {k: [int(f) for f in np.flatnonzero(v)] for k, v in c.relaxed.items() if v.any()},
    }
    if interp.exact is not None:
        out["exact"] = {"cost": float(interp.exact[0]), "path": [int(x) for x in interp.exact[1]],
                        "method": interp.dp_method}
    if interp.astar is not None:
        a = interp.astar
        out["astar"] = {"cost": float(a.cost), "path": [int(x) for x in a.path], "nodes_expanded": int(a.nodes_expanded)}
    return out
