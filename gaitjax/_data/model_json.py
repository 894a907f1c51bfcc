"""The small JSON files that go with keypoints: camera intrinsics, segment lengths and the head
model, read with one clear error per problem and written so that reading gives them back.

Camera ``{"fx", "fy", "cx", "cy"}`` (pixels); segments ``{"A-B": metres}`` for all 17
segments; head model ``{"NCK": [x, y, z], "nose": ..., ...}`` (metres, any head-fixed frame).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from .._errors import InputError
from .._model.body import HEAD_POINTS, SEGMENT_NAMES, BodyModel, HeadModel
from .._model.camera import Camera


def read_json(path: Path, what: str):
    """The JSON content of a file, or InputError naming the file (and line) and ``what`` it is."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except OSError as err:
        raise InputError(f"{path}: cannot read {what}: {err.strerror}") from None
    except json.JSONDecodeError as err:
        raise InputError(f"{path}:{err.lineno}: invalid JSON ({what}): {err.msg}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file ({what})") from None


def _read_object(path, what: str, expected: str) -> dict:
    """The JSON object in ``path``, or InputError saying it must hold ``expected``."""
    data = read_json(Path(path), what)
    if not isinstance(data, dict):
        raise InputError(f"{path}: {expected}")
    return data


def _named(path, build, data):
    """``build(data)`` with ``path`` in front of its InputError."""
    try:
        return build(data)
    except InputError as err:
        raise InputError(f"{path}: {err}") from None


def read_camera(path: str | os.PathLike) -> Camera:
    """Camera intrinsics from JSON ``{"fx", "fy", "cx", "cy"}`` (pixels)."""
    data = _read_object(path, "camera", "camera file must hold a JSON object with fx, fy, cx, cy")
    missing = [k for k in ("fx", "fy", "cx", "cy") if k not in data]
    if missing:
        raise InputError(f"{path}: camera file lacks {', '.join(missing)} (pixels)")
    vals = {}
    for k in ("fx", "fy", "cx", "cy"):
        v = data[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{path}: camera {k} must be a finite number of pixels, got {v!r}")
        vals[k] = float(v)
    return _named(path, lambda v: Camera(**v), vals)


def camera_json(camera: Camera) -> str:
    return json.dumps({k: float(v) for k, v in camera.as_dict().items()}, indent=2) + "\n"


def read_segments(path: str | os.PathLike) -> BodyModel:
    """Segment lengths from JSON ``{"A-B": metres}`` naming all 17 segments."""
    data = _read_object(path, "segment lengths", 'segment file must hold a JSON object {"A-B": metres}')
    for k, v in data.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{path}: segment {k}: length {v!r} is not a number")
    return _named(path, BodyModel.from_dict, data)


def segments_json(body: BodyModel) -> str:
    return json.dumps(dict(zip(SEGMENT_NAMES, (float(v) for v in body.lengths))), indent=2) + "\n"


def read_head_model(path: str | os.PathLike) -> HeadModel:
    """Head feature points from JSON ``{"NCK": [x, y, z], "nose": ..., ...}`` (metres)."""
    data = _read_object(path, "head model", "head-model file must hold a JSON object {name: [x, y, z]}")
    for k in HEAD_POINTS:
        v = data.get(k)
        if v is not None and (not isinstance(v, list) or len(v) != 3):
            raise InputError(f"{path}: head point {k} must be [x, y, z] in metres, got {v!r}")
    return _named(path, HeadModel.from_dict, data)


def head_model_json(head: HeadModel) -> str:
    return json.dumps({n: [float(c) for c in p] for n, p in zip(head.names, head.points)}, indent=2) + "\n"
