"""MediaPipe Pose's 33 landmarks (``--format mediapipe``).

MediaPipe writes no file of its own; this reads the JSON a script dumping its results writes:

- one file, a list of frames, or ``{"frames": [...], "image_width", "image_height"}``;
- a frame is a list of 33 landmarks (one person), a list of such lists (several people), or an
  object with ``"landmarks"`` / ``"pose_landmarks"`` (either form) and an optional ``"ids"``;
- a landmark is ``{"x", "y", "z", "visibility", "presence"}`` or ``[x, y, z, visibility]``.

Coordinates are pixels, or normalised to [0, 1] (MediaPipe's own ``pose_landmarks``) when the
image size is given (``image_size=(width, height)``, ``--image-size``, or the file's
``image_width`` / ``image_height``).  All coordinates within [0, 1] without an image size is an
error rather than a guess.  The confidence is ``visibility`` (times ``presence`` when given),
1 when neither is.

Mapping (docs/design.md, "Input formats"): 11/12 shoulders, 13/14 elbows, 15/16 wrists, 23/24
hips, 25/26 knees, 27/28 ankles (left before right, the person's own left); NCK and PEL are the
midpoints of the shoulders and of the hips; the head points are 0 nose, 5/2 right/left eye
(the pupils), 8/7 right/left ear.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._errors import InputError
from .coco import to_points
from .model_json import read_json
from .people import Detections, Keypoints, assemble

N_LANDMARKS = 33
#: MediaPipe landmark (or the pair whose midpoint it is) behind each of ``people.POINTS``.
MEDIAPIPE_POINTS: tuple = ((11, 12), 12, 11, 14, 13, 16, 15, (23, 24), 24, 23, 26, 25, 28, 27, 0, 5, 2, 8, 7)
_NAMES = {0: "nose", 2: "left_eye", 5: "right_eye", 7: "left_ear", 8: "right_ear", 11: "left_shoulder",
          12: "right_shoulder", 13: "left_elbow", 14: "right_elbow", 15: "left_wrist", 16: "right_wrist",
          23: "left_hip", 24: "right_hip", 25: "left_knee", 26: "right_knee", 27: "left_ankle", 28: "right_ankle"}
#: MediaPipe landmark of each of ``FOOT_POINTS``: right_heel, right_foot_index, left_heel,
#: left_foot_index (the foot index is the tip of the big toe's side of the foot).
FOOT_LANDMARKS: tuple[int, ...] = (30, 32, 29, 31)
SOURCE = tuple(f"MediaPipe {i} {_NAMES[i]}" if isinstance(i, int)
               else f"midpoint of MediaPipe {i[0]} {_NAMES[i[0]]} and {i[1]} {_NAMES[i[1]]}" for i in MEDIAPIPE_POINTS)


def _landmark(lm, what: str) -> list[float]:
    if isinstance(lm, dict):
        if "x" not in lm or "y" not in lm:
            raise InputError(f"{what}: a landmark needs 'x' and 'y'")
        vals = [lm["x"], lm["y"], lm.get("visibility", 1.0) * lm.get("presence", 1.0)]
    elif isinstance(lm, list) and len(lm) >= 2:
        vals = [lm[0], lm[1], lm[3] if len(lm) >= 4 else 1.0]
    else:
        raise InputError(f"{what}: a landmark must be {{'x', 'y', ...}} or [x, y, z, visibility]")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in vals):
        raise InputError(f"{what}: a landmark holds a value that is not a finite number")
    return [float(v) for v in vals]


def _is_landmarks(x) -> bool:
    return isinstance(x, list) and len(x) == N_LANDMARKS and all(isinstance(v, (dict, list)) for v in x) and \
        not (x and isinstance(x[0], list) and x[0] and isinstance(x[0][0], (list, dict)))


def _people(frame, what: str) -> tuple[list, tuple]:
    ids = None
    if isinstance(frame, dict):
        ids = frame.get("ids")
        frame = frame.get("landmarks", frame.get("pose_landmarks"))
    if isinstance(frame, list) and not frame:
        return [], ()
    if _is_landmarks(frame):
        people = [frame]
    elif isinstance(frame, list) and all(_is_landmarks(p) for p in frame):
        people = frame
    else:
        raise InputError(f"{what}: not MediaPipe landmarks (expected lists of {N_LANDMARKS} landmarks)")
    arr = [[_landmark(lm, f"{what} person {p}") for lm in person] for p, person in enumerate(people)]
    if not (isinstance(ids, list) and len(ids) == len(people) and all(isinstance(i, int) for i in ids)):
        ids = [None] * len(people)
    return arr, tuple(ids)


def read_mediapipe(path: str | os.PathLike, image_size: tuple[float, float] | None = None, min_confidence: float = 0.1,
                   max_gap: int = 10, person="largest", centre=None) -> Keypoints:
    """The walker's keypoints from a MediaPipe Pose JSON file, as the module says.

    Raises InputError naming the file and the frame for a file that is not MediaPipe landmarks,
    a confidence outside [0, 1], normalised coordinates without an image size.
    """
    path = Path(path)
    data = read_json(path, "MediaPipe landmarks")
    if isinstance(data, dict):
        if image_size is None and "image_width" in data and "image_height" in data:
            image_size = (data["image_width"], data["image_height"])
        data = data.get("frames")
    if not isinstance(data, list) or not data:
        raise InputError(f"{path}: not MediaPipe landmarks (expected a list of frames, or {{'frames': [...]}})")
    frames_raw = [_people(fr, f"{path} frame {f}") for f, fr in enumerate(data)]
    pts = [np.asarray(p, dtype=np.float64).reshape(-1, N_LANDMARKS, 3) for p, _ in frames_raw]
    if image_size is not None:
        w, h = (float(v) for v in image_size)
        if not (w > 0 and h > 0):
            raise InputError(f"image size must be two positive numbers of pixels, got {image_size}")
        pts = [p * np.array([w, h, 1.0]) for p in pts]
    else:
        allc = np.concatenate([p[..., :2].ravel() for p in pts])
        if allc.size and allc.min() >= 0.0 and allc.max() <= 1.0:
            raise InputError(f"{path}: landmarks are normalised (all within [0, 1]): give --image-size WIDTH HEIGHT")
    frames = []
    for f, (p, (_, ids)) in enumerate(zip(pts, frames_raw)):
        label = f"frame {f} ({path.name})"
        bad = np.argwhere((p[..., 2] < 0) | (p[..., 2] > 1))
        if bad.size:
            i, k = (int(x) for x in bad[0])
            raise InputError(f"{label}: person {i} landmark {k} has visibility {p[i, k, 2]:g}, not in [0, 1]")
        frames.append(Detections(to_points(p, MEDIAPIPE_POINTS), ids, label, p[:, list(FOOT_LANDMARKS)]))
    return assemble(frames, [str(path)] * len(frames), SOURCE, min_confidence, max_gap, person, centre, str(path),
                    "mediapipe")
