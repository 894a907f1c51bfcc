"""Evaluation against true postures (docs/design.md, "Evaluation protocol").

Besides the paper's absolute MPJPE, the field's metrics (``field_metrics``): root-relative
(pelvis-aligned) MPJPE, per-frame Procrustes-aligned PA-MPJPE, the root's error and the gross
rate; an error budget (``error_budget``) that splits the error into the root's share, the
limbs' flips (the posture in another candidate's basin) and the in-basin depth error; and the
frames outside the joints' ranges of motion (``limit_report``: a knee bent backwards).
"""

from __future__ import annotations

import numpy as np

from ._model.body import JOINT_INDEX, JOINTS, LABELLED_JOINTS, LIMBS, PARENT
from ._model.geometry import two_depths, unit
from ._model.joint_limits import limit_report
from ._pipeline import Interpretation
from ._search.costs import path_cost_np

GROSS_ERROR_M = 0.100
#: The joint the field aligns on ("root-relative"): the pelvis.
PELVIS = JOINT_INDEX["PEL"]


def joint_errors(joints3d: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-frame, per-joint position error (m): ``[frames, 14]``."""
    return np.linalg.norm(joints3d - truth, axis=-1)


def per_joint_table(err: np.ndarray) -> dict:
    """Joint name -> {mean, var} of the error in mm (as the paper's Tables II-VII)."""
    mm = err * 1000.0
    return {name: {"mean": float(mm[:, j].mean()), "var": float(mm[:, j].var())} for j, name in enumerate(JOINTS)}


def procrustes_align(x: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``x [N, J, 3]`` moved, frame by frame, by the similarity (rotation, uniform scale,
    translation) that best fits it to ``truth`` in least squares (Umeyama; no reflection)."""
    mx, mt = x.mean(1, keepdims=True), truth.mean(1, keepdims=True)
    a, b = x - mx, truth - mt
    u, s, vt = np.linalg.svd(np.einsum("nji,njk->nik", a, b))
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", u, vt)))
    s[:, -1] *= d
    u[:, :, -1] *= d[:, None]
    rot = np.einsum("nij,njk->nik", u, vt)                      # a @ rot ~ b
    scale = s.sum(1) / np.maximum((a * a).sum((1, 2)), 1e-300)
    return scale[:, None, None] * np.einsum("nji,nik->njk", a, rot) + mt


def field_metrics(joints3d: np.ndarray, truth: np.ndarray) -> dict:
    """The field's metrics of ``joints3d [N, 14, 3]`` against ``truth`` (m in, mm out):
    ``mpjpe_mm`` (absolute), ``rootrel_mpjpe_mm`` (each posture translated so that its pelvis
    sits on the true pelvis), ``pa_mpjpe_mm`` (after ``procrustes_align``), ``root_error_mm``
    (the pelvis' error), ``gross_error_rate`` (joint-frames off by more than 100 mm) and the
    torso's lean (``torso_lean_error``)."""
    x, t = np.asarray(joints3d, np.float64), np.asarray(truth, np.float64)
    err = joint_errors(x, t)
    rel = joint_errors(x - x[:, PELVIS:PELVIS + 1], t - t[:, PELVIS:PELVIS + 1])
    pa = joint_errors(procrustes_align(x, t), t)
    return {"mpjpe_mm": float(1000 * err.mean()), "rootrel_mpjpe_mm": float(1000 * rel.mean()),
            "pa_mpjpe_mm": float(1000 * pa.mean()), "root_error_mm": float(1000 * err[:, PELVIS].mean()),
            "gross_error_rate": float(np.mean(err > GROSS_ERROR_M)), **torso_lean_error(x, t)}


def torso_lean_error(joints3d: np.ndarray, truth: np.ndarray) -> dict:
    """How far the torso's axis (pelvis to neck) of ``joints3d [N, 14, 3]`` is turned from
    ``truth``'s (camera frame, m in, degrees out): ``lean_error_deg``, the mean angle between the
    two axes; ``lean_to_camera_deg``, the mean signed difference of the axis' elevation towards
    the camera (``asin(-z / |axis|)``: positive where the answer's neck comes nearer the camera
    than the truth's, as a torso taken at a wrong depth leans)."""
    x, t, neck = np.asarray(joints3d, np.float64), np.asarray(truth, np.float64), JOINT_INDEX["NCK"]
    a, b = unit(x[:, neck] - x[:, PELVIS]), unit(t[:, neck] - t[:, PELVIS])
    angle = np.degrees(np.arccos(np.clip(np.sum(a * b, -1), -1.0, 1.0)))
    towards = np.degrees(np.arcsin(np.clip(-a[:, 2], -1, 1)) - np.arcsin(np.clip(-b[:, 2], -1, 1)))
    return {"lean_error_deg": float(angle.mean()), "lean_to_camera_deg": float(towards.mean())}


def nearest_candidates(joints3d: np.ndarray, positions: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per frame, the candidate (of ``positions [N, M, 14, 3]``, the first ``counts[n]`` valid)
    nearest ``joints3d [N, 14, 3]`` by mean joint distance after aligning the pelvis: the basin
    a continuous answer lies in."""
    rel = positions - positions[:, :, PELVIS:PELVIS + 1]
    x = joints3d - joints3d[:, PELVIS:PELVIS + 1]
    d = np.linalg.norm(rel - x[:, None], axis=-1).mean(-1)
    d = np.where(np.arange(positions.shape[1])[None] < np.asarray(counts)[:, None], d, np.inf)
    return np.argmin(d, axis=1)


def error_budget(joints3d: np.ndarray, labels: np.ndarray, best_labels: np.ndarray, truth: np.ndarray) -> dict:
    """Where the error of ``joints3d [N, 14, 3]`` comes from, in mm of the absolute MPJPE.

    labels, best_labels : int[N, 13]   the answer's F/R/D labels (its basin) and the best
        candidate's.  A limb is *flipped* in a frame where its labels differ.

    ``root_mm``: absolute minus root-relative MPJPE (what a perfect root would remove);
    ``flip_mm``: the root-relative error of the flipped limbs' joints, as a share of the MPJPE
    (in mm, summed over joint-frames / all joint-frames); ``in_basin_mm``: the rest;
    ``flipped_share``: per limb, the share of frames flipped.  ``root_mm + flip_mm + in_basin_mm``
    is the MPJPE.
    """
    x, t = np.asarray(joints3d, np.float64), np.asarray(truth, np.float64)
    err = joint_errors(x, t)
    rel = joint_errors(x - x[:, PELVIS:PELVIS + 1], t - t[:, PELVIS:PELVIS + 1])
    flipped = np.zeros(err.shape, bool)
    share = {}
    for limb, joints in LIMBS.items():
        slots = [LABELLED_JOINTS.index(j) for j in joints[1:]]
        f = np.any(labels[:, slots] != best_labels[:, slots], axis=1)
        share[limb] = float(f.mean())
        flipped[:, list(joints[1:])] |= f[:, None]
    n = err.size
    flip = float(1000 * rel[flipped].sum() / n)
    basin = float(1000 * rel[~flipped].sum() / n)
    return {"root_mm": float(1000 * err.mean()) - flip - basin, "flip_mm": flip, "in_basin_mm": basin,
            "flipped_share": share}


def limb_label_accuracy(labels: np.ndarray, best_labels: np.ndarray) -> dict:
    """Fraction of frames where each limb's labels equal those of the best candidate."""
    out = {}
    for limb, joints in LIMBS.items():
        slots = [LABELLED_JOINTS.index(j) for j in joints[1:]]
        out[limb] = float(np.mean(np.all(labels[:, slots] == best_labels[:, slots], axis=1)))
    return out


#: A joint's label is decisive when its two depths (the truth's parent fixed) lie farther apart
#: than this (m): nearer, both are the same posture to within a few mm and the label is a coin.
DECISIVE_M = 0.03


def depth_separation(truth: np.ndarray) -> np.ndarray:
    """Distance (m) between the two points of each labelled joint's ray at its true segment length
    from its true parent: ``[N, len(LABELLED_JOINTS)]``, from ``truth [N, 14, 3]`` (camera frame)."""
    t = np.asarray(truth, np.float64)
    child = t[:, list(LABELLED_JOINTS)]
    parent = t[:, [PARENT[j] for j in LABELLED_JOINTS]]
    near, far, _ = two_depths(unit(child), parent, np.linalg.norm(child - parent, axis=-1))
    return far - near


def decisive_limb_label_accuracy(labels: np.ndarray, best_labels: np.ndarray, truth: np.ndarray,
                                 min_separation: float = DECISIVE_M) -> dict:
    """``limb_label_accuracy`` over the decisive labels only (``depth_separation`` above
    ``min_separation``): per limb, the share of the frames with a decisive joint where every
    decisive joint's label equals the best candidate's (1.0 where no frame has one)."""
    sep = depth_separation(truth) > min_separation
    out = {}
    for limb, joints in LIMBS.items():
        slots = [LABELLED_JOINTS.index(j) for j in joints[1:]]
        decisive = sep[:, slots]
        wrong = np.any(decisive & (labels[:, slots] != best_labels[:, slots]), axis=1)
        counted = decisive.any(1)
        out[limb] = float(1.0 - wrong[counted].mean()) if counted.any() else 1.0
    return out


def evaluate(interp: Interpretation, truth: np.ndarray) -> dict:
    """Metrics of an interpretation whose candidates were built with ``truth``."""
    c = interp.candidates
    frames = np.arange(c.frames)
    best = c.truth["best"]
    err = joint_errors(interp.joints3d, truth)
    best_allowed = bool(np.all(np.isfinite(interp.pair[frames[:-1], best[:-1], best[1:]])))
    true_cost = path_cost_np(c.positions, best, interp.dt, c.unary, np.where(np.isfinite(interp.pair), interp.pair, 0.0))
    out = {
        "frames": int(c.frames),
        "candidates_per_frame": [int(x) for x in c.counts],
        "tree_postures_per_frame": [int(x) for x in c.tree_counts],
        "candidate_recall": float(np.mean(c.truth["tree_best_survives"])),
        "tree_best_error_mm": float(1000 * np.mean(c.truth["tree_best_error"])),
        "oracle_mpjpe_mm": float(1000 * np.mean(c.truth["best_error"])),
        "label_accuracy": float(np.mean(interp.path == best)),
        "limb_label_accuracy": limb_label_accuracy(interp.labels, c.labels[frames, best]),
        "decisive_limb_label_accuracy": decisive_limb_label_accuracy(interp.labels, c.labels[frames, best], truth),
        "mpjpe_mm": float(1000 * err.mean()),
        "gross_error_rate": float(np.mean(err > GROSS_ERROR_M)),
        "per_joint_error_mm": per_joint_table(err),
        "true_path_cost": float(true_cost) if best_allowed else None,
        "true_path_allowed": best_allowed,
        "true_path_cost_unrestricted": float(true_cost),
        "filter_report": {k: [int(x) for x in v] for k, v in c.report.items()},
        "relaxed_frames": {k: [int(f) for f in np.flatnonzero(v)] for k, v in c.relaxed.items() if v.any()},
        "truth_limits": limit_report(truth),
    }
    out["discrete"] = dict(field_metrics(interp.joints3d, truth),
                           budget=error_budget(interp.joints3d, interp.labels, c.labels[frames, best], truth),
                           limits=limit_report(interp.joints3d))
    if interp.refined is not None:
        x = interp.refined.joints3d
        basin = c.labels[frames, nearest_candidates(x, c.positions, c.counts)]
        out["refined"] = dict(field_metrics(x, truth), budget=error_budget(x, basin, c.labels[frames, best], truth),
                              limits=limit_report(x))
        out["mpjpe_refined_mm"] = out["refined"]["mpjpe_mm"]
    if interp.exact is not None:
        out["exact"] = {"cost": float(interp.exact[0]), "path": [int(x) for x in interp.exact[1]],
                        "method": interp.dp_method}
    if interp.astar is not None:
        a = interp.astar
        out["astar"] = {"cost": float(a.cost), "path": [int(x) for x in a.path], "nodes_expanded": int(a.nodes_expanded)}
    return out
