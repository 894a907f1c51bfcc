"""``reconstruct`` over segments: the walker away for longer than ``--max-gap`` splits a
sequence (``people.assemble``); each segment is interpreted alone and these join their results
into one over all frames, padded between the segments.

``combine_continuous`` does the same for ``_continuous.continuous_outputs``: ``joints3d_discrete``
and ``label_probability`` over all frames, NaN / null rows outside the segments; ``refine`` with
the objectives, iterations and unreliable frames (whole-sequence numbers) of all segments,
``converged`` if every one did, the largest length residual, and the noise, up direction and
reprojection rms weighted by frames, and where the walking knowledge did not hold (``knowledge``,
per frame; null outside the segments); ``soft_value`` summed (the segments' paths are independent).
"""

from __future__ import annotations

import numpy as np

from .._model.body import LABELLED_JOINTS


def combine(parts, n: int) -> dict:
    """The result over all ``n`` frames from ``[(start, stop, result)]`` of the segments
    reconstructed: per-frame lists padded ("-" labels, path -1, no candidates, null angles and
    root sources), costs summed, the noise weighted by frames and the head-pose rms by the frames
    the head was seen in, the inferred frames of each joint over all frames."""
    first = parts[0][2]
    out = dict(first)
    def pad(key, fill, get=lambda r, k: r[k]):
        return [x for piece in _pieces(parts, n, fill, lambda r: get(r, key)) for x in piece]

    one = len(parts) == 1
    w = [b - a for a, b, _ in parts]
    mean = lambda key: _wmean([r[key] for _, _, r in parts], w)  # noqa: E731
    out.update({
        "frames": n, "cost": first["cost"] if one else sum(r["cost"] for _, _, r in parts),
        "labels": pad("labels", "-" * len(LABELLED_JOINTS)), "path": pad("path", -1),
        "candidates_per_frame": pad("candidates_per_frame", 0),
        "tree_postures_per_frame": pad("tree_postures_per_frame", 0),
        "filter_report": {k: pad(k, 0, lambda r, k: r["filter_report"][k]) for k in first["filter_report"]},
        "pixel_sigma_px": mean("pixel_sigma_px"),
        "head_pose_rms_px": _wmean_known([r["head_pose_rms_px"] for _, _, r in parts],
                                         [r["head_seen_frames"] for _, _, r in parts]),
        "head_seen_frames": sum(r["head_seen_frames"] for _, _, r in parts),
        "root_source": pad("root_source", None),
        "root_sources": {k: sum(r["root_sources"].get(k, 0) for _, _, r in parts)
                         for k in dict.fromkeys(k for _, _, r in parts for k in r["root_sources"])},
        "inferred": {j: [f + a for a, _, r in parts for f in r["inferred"].get(j, [])]
                     for j in dict.fromkeys(j for _, _, r in parts for j in r["inferred"])},
        "sagittal_angles_deg": {k: pad(k, None, lambda r, k: r["sagittal_angles_deg"][k])
                                for k in first["sagittal_angles_deg"]},
    })
    if "exact_cost" in first and not one:
        out["exact_cost"] = sum(r["exact_cost"] for _, _, r in parts)
    if "astar" in first and not one:
        out["astar"] = {k: sum(r["astar"][k] for _, _, r in parts) for k in first["astar"]}
    return out


def _pieces(parts, n: int, fill, get) -> list[list]:
    """``get(result)`` of each segment with ``[fill] * frames`` for the frames between."""
    out, at = [], 0
    for a, b, r in parts:
        out += [[fill] * (a - at), list(get(r))]
        at = b
    return out + [[fill] * (n - at)]


def padded(parts, n: int, get, fill=np.nan) -> np.ndarray:
    """``get(interp)`` of each segment in an array over all frames, ``fill`` between."""
    x0 = np.asarray(get(parts[0][2]))
    x = np.full((n,) + x0.shape[1:], fill, dtype=x0.dtype)
    for a, b, interp in parts:
        x[a:b] = get(interp)
    return x


def _wmean_known(values, weights):
    """``_wmean`` over the values that are not None (None if all are)."""
    known = [(v, w) for v, w in zip(values, weights) if v is not None]
    return _wmean(*map(list, zip(*known))) if known else None


def _wmean(values, weights):
    """The weighted mean; exactly the value when there is one."""
    if len(values) == 1:
        return values[0]
    return float(np.dot(values, weights) / np.sum(weights))


def combine_continuous(parts, n: int) -> tuple[dict, dict]:
    """``continuous_outputs`` over ``n`` frames from ``[(start, stop, extra, arrays)]`` of the
    segments reconstructed (see the module docstring)."""
    if not parts:
        return {}, {}
    w = [b - a for a, b, _, _ in parts]
    out: dict = {}
    arrays: dict = {}
    ex = [e for _, _, e, _ in parts]
    if "refine" in ex[0]:
        r = [e["refine"] for e in ex]
        up = np.sum([np.asarray(x["up"]) * k for x, k in zip(r, w)], axis=0)
        out["refine"] = dict(r[0]) if len(r) == 1 else {
            "sigma_px": _wmean([x["sigma_px"] for x in r], w),
            "up": [float(v) for v in up / np.linalg.norm(up)],
            "objective_before": sum(x["objective_before"] for x in r),
            "objective_after": sum(x["objective_after"] for x in r),
            "iterations": sum(x["iterations"] for x in r),
            "converged": all(x["converged"] for x in r),
            "max_length_residual_mm": max(x["max_length_residual_mm"] for x in r),
            "reprojection_rms_px": float(np.sqrt(_wmean([x["reprojection_rms_px"] ** 2 for x in r], w))),
        }
        out["refine"]["unreliable_frames"] = [int(f) + a for (a, _, _, _), x in zip(parts, r)
                                              for f in x["unreliable_frames"]]
        if len(r) > 1 and "lengths" in r[0]:    # each segment fits its own (the girdles, or all)
            out["refine"]["lengths"] = [dict(x["lengths"], first_frame=a) for (a, _, _, _), x in zip(parts, r)]
        if "knowledge" in r[0]:                 # over all n frames, also from one segment of several
            rows = [None] * n                       # frames of no segment reconstructed: None
            by_item: dict = {}
            for (a, b, _, _), x in zip(parts, r):
                rows[a:b] = x["knowledge"]["per_frame"]
                for item, k in x["knowledge"]["by_item"].items():
                    by_item[item] = by_item.get(item, 0) + k
            out["refine"]["knowledge"] = {"within": r[0]["knowledge"]["within"],
                                          "frames": sum(x["knowledge"]["frames"] for x in r),
                                          "by_item": by_item, "per_frame": rows}
    if "pixel_sigma_from" in ex[0]:
        sources = {e["pixel_sigma_from"] for e in ex}
        out["pixel_sigma_from"] = sources.pop() if len(sources) == 1 else [e["pixel_sigma_from"] for e in ex]
    if "walker_traits" in ex[0]:
        out["walker_traits"] = ex[0]["walker_traits"] if len(ex) == 1 else [
            dict(e["walker_traits"], first_frame=a) for (a, _, e, _) in parts]
    if "soft_value" in ex[0]:
        out["soft_value"] = ex[0]["soft_value"] if len(ex) == 1 else sum(e["soft_value"] for e in ex)
        out["soft_gamma"] = ex[0]["soft_gamma"]
        rows = [[None] * len(LABELLED_JOINTS)] * n
        for (a, b, e, _) in parts:
            rows[a:b] = e["label_probability"]
        out["label_probability"] = rows
        out["label_probability_joints"] = ex[0]["label_probability_joints"]
    for key in parts[0][3]:
        x = np.full((n,) + parts[0][3][key].shape[1:], np.nan)
        for a, b, _, arr in parts:
            x[a:b] = arr[key]
        arrays[key] = x
    return out, arrays
