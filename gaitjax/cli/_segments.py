"""``reconstruct`` over segments: the walker away for longer than ``--max-gap`` splits a
sequence (``people.assemble``); each segment is interpreted alone and these join their results
into one over all frames, padded between the segments."""

from __future__ import annotations

import numpy as np

from .._model.body import LABELLED_JOINTS


def combine(parts, n: int) -> dict:
    """The result over all ``n`` frames from ``[(start, stop, result)]`` of the segments
    reconstructed: per-frame lists padded ("-" labels, path -1, no candidates, null angles),
    costs summed, the noise and head-pose rms weighted by frames."""
    first = parts[0][2]
    out = dict(first)
    def pad(key, fill, get=lambda r, k: r[k]):
        return [x for piece in _pieces(parts, n, fill, lambda r: get(r, key)) for x in piece]

    one = len(parts) == 1
    w = [b - a for a, b, _ in parts]
    mean = lambda key: first[key] if one else float(np.dot([r[key] for _, _, r in parts], w) / sum(w))
    out.update({
        "frames": n, "cost": first["cost"] if one else sum(r["cost"] for _, _, r in parts),
        "labels": pad("labels", "-" * len(LABELLED_JOINTS)), "path": pad("path", -1),
        "candidates_per_frame": pad("candidates_per_frame", 0),
        "tree_postures_per_frame": pad("tree_postures_per_frame", 0),
        "filter_report": {k: pad(k, 0, lambda r, k: r["filter_report"][k]) for k in first["filter_report"]},
        "pixel_sigma_px": mean("pixel_sigma_px"), "head_pose_rms_px": mean("head_pose_rms_px"),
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
