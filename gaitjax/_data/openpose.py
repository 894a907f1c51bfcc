"""OpenPose BODY_25 keypoints in and out (the camera, segment and head-model files that go with
them are ``model_json``).

Convention
----------
One OpenPose JSON file per frame, ``people[0].pose_keypoints_2d`` = 25 x (u, v, confidence)
in BODY_25 order (pixels, u right, v down).  The 14 joints map as docs/design.md, "Conventions", says:
1 Neck = NCK, 2/5 shoulders, 3/6 elbows, 4/7 wrists, 8 MidHip = PEL, 9/12 hips, 10/13 knees,
11/14 ankles; the head features are 1 Neck, 0 Nose, 15/16 eyes, 17/18 ears, in the order of
``HEAD_POINTS``.  A keypoint is *missing* where OpenPose wrote (0, 0, 0) or its confidence is
below ``min_confidence``; its pixels are NaN and its confidence 0, and the pipeline fills it
(``gaitjax._perception.tracks``: interpolated for the discrete stage, left to the refinement's
smoothness in the fit).  Other keypoints keep OpenPose's confidence as their weight.

Frames are the folder's ``*.json`` files in natural order of their names (``*_keypoints.json``
only, when there are such).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from .._errors import InputError
from .._model.body import HEAD_POINTS, JOINTS
from .model_json import read_json

BODY25_NAMES: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip",
    "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
    "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
)
#: BODY_25 index of each of the 14 joints, in ``JOINTS`` order.
BODY25_JOINTS: tuple[int, ...] = (1, 2, 5, 3, 6, 4, 7, 8, 9, 12, 10, 13, 11, 14)
#: BODY_25 index of each head feature, in ``HEAD_POINTS`` order.
BODY25_HEAD: tuple[int, ...] = (1, 0, 15, 16, 17, 18)
N_KEYPOINTS = len(BODY25_NAMES)


@dataclasses.dataclass(frozen=True)
class Keypoints:
    """2-D observations read from OpenPose files.

    joints2d : float64[frames, 14, 2]   pixels, ``JOINTS`` order (NaN where missing)
    head2d : float64[frames, 6, 2]      pixels, ``HEAD_POINTS`` order (NaN where missing)
    files : tuple of str                one file per frame
    bridged : list of dict              the gaps, ``{"joint", "first_frame", "last_frame", "frames"}``
                                        (head points as ``"head:<name>"``)
    confidence : float64[frames, 14]    OpenPose's confidence in [0, 1], 0 where missing
    head_confidence : float64[frames, 6]
    """

    joints2d: np.ndarray
    head2d: np.ndarray
    files: tuple[str, ...]
    bridged: list
    confidence: np.ndarray | None = None
    head_confidence: np.ndarray | None = None


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def keypoint_files(folder: str | os.PathLike) -> list[Path]:
    """The frame files of an OpenPose output folder, in natural order of their names."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder of OpenPose JSON files")
    files = [p for p in folder.iterdir() if p.is_file() and p.name.endswith("_keypoints.json")]
    if not files:
        files = [p for p in folder.iterdir() if p.is_file() and p.suffix == ".json"]
    if not files:
        raise InputError(f"{folder}: no OpenPose JSON files (*.json) in this folder")
    return sorted(files, key=lambda p: _natural_key(p.name))


def read_keypoint_file(path: Path) -> np.ndarray:
    """``float64[25, 3]`` (u, v, confidence) of the first person of one OpenPose file."""
    data = read_json(path, "OpenPose keypoints")
    people = data.get("people") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise InputError(f"{path}: not an OpenPose file (no 'people' list)")
    if not people:
        raise InputError(f"{path}: no person detected (empty 'people')")
    kp = people[0].get("pose_keypoints_2d") if isinstance(people[0], dict) else None
    if not isinstance(kp, list):
        raise InputError(f"{path}: people[0] has no 'pose_keypoints_2d' list")
    if len(kp) != 3 * N_KEYPOINTS:
        raise InputError(f"{path}: pose_keypoints_2d has {len(kp)} numbers, expected "
                         f"{3 * N_KEYPOINTS} (BODY_25: 25 keypoints x (u, v, confidence))")
    try:
        arr = np.array([float(v) for v in kp]).reshape(N_KEYPOINTS, 3)
    except (TypeError, ValueError):
        raise InputError(f"{path}: pose_keypoints_2d holds a value that is not a number") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{path}: pose_keypoints_2d holds a non-finite value")
    return arr


def _runs(flags: np.ndarray):
    """(start, stop) of the runs of True in a 1-D boolean array."""
    d = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def read_openpose(folder: str | os.PathLike, min_confidence: float = 0.1, max_gap: int = 10) -> Keypoints:
    """Read a folder of OpenPose BODY_25 files.

    A keypoint missing for at most ``max_gap`` consecutive frames (at the start and the end of
    the sequence too) becomes a gap: NaN pixels, confidence 0, listed in ``bridged``; the
    pipeline fills it.  A longer gap is an error rather than a fabrication.

    Raises
    ------
    InputError
        A file that cannot be read, with no person or the wrong keypoint count, a confidence
        outside [0, 1]; a gap longer than ``max_gap``; a joint missing in every frame.  The
        message names the frame, the file and the joint.
    """
    if not math.isfinite(min_confidence) or min_confidence < 0:
        raise InputError(f"min_confidence must be a non-negative number, got {min_confidence}")
    if int(max_gap) != max_gap or max_gap < 0:
        raise InputError(f"max_gap must be a non-negative integer, got {max_gap}")
    files = keypoint_files(folder)
    kp = np.stack([read_keypoint_file(p) for p in files])          # [F, 25, 3]
    bad = np.argwhere((kp[..., 2] < 0) | (kp[..., 2] > 1))
    if bad.size:
        f, k = (int(i) for i in bad[0])
        raise InputError(f"frame {f} ({files[f].name}): keypoint {k} {BODY25_NAMES[k]} has confidence "
                         f"{kp[f, k, 2]:g}, not in [0, 1]")
    missing = (kp[..., 2] < min_confidence) | np.all(kp == 0.0, axis=-1)
    n = len(files)
    bridged = []
    named = [(name, idx) for name, idx in zip(JOINTS, BODY25_JOINTS)]
    named += [(f"head:{h}", idx) for h, idx in zip(HEAD_POINTS[1:], BODY25_HEAD[1:])]
    for name, idx in named:
        what = f"{'head point ' + name[5:] if name.startswith('head:') else 'joint ' + name} (BODY_25 {idx} {BODY25_NAMES[idx]})"
        if missing[:, idx].all():
            raise InputError(f"{folder}: {what} is missing in every frame")
        for a, b in _runs(missing[:, idx]):
            if b - a > max_gap:
                raise InputError(f"frame {a} ({files[a].name}): {what} is missing for {b - a} frames, longer "
                                 f"than the --max-gap of {max_gap}")
            bridged.append({"joint": name, "first_frame": int(a), "last_frame": int(b - 1), "frames": int(b - a)})
    uv = np.where(missing[..., None], np.nan, kp[..., :2])
    conf = np.where(missing, 0.0, kp[..., 2])
    return Keypoints(uv[:, list(BODY25_JOINTS)], uv[:, list(BODY25_HEAD)], tuple(str(p) for p in files), bridged,
                     conf[:, list(BODY25_JOINTS)], conf[:, list(BODY25_HEAD)])


def openpose_frames(joints2d: np.ndarray, head2d: np.ndarray, prefix: str = "frame", confidence=None,
                    head_confidence=None) -> dict[str, str]:
    """OpenPose BODY_25 JSON text per frame, ``{"<prefix>_<12 digits>_keypoints.json": text}``.

    Confidence ``confidence [N, 14]`` / ``head_confidence [N, 6]`` (default 1) for the 19 mapped
    keypoints, (0, 0, 0) for the feet (not observed) and for a missing point (NaN pixels or
    confidence 0).  The head's first point is the neck, one keypoint with the joint NCK:
    ``head2d[:, 0]`` must equal ``joints2d[:, 0]``.  Numbers are written with full double
    precision, so reading them back gives the same pixels.
    """
    joints2d, head2d = np.asarray(joints2d, dtype=np.float64), np.asarray(head2d, dtype=np.float64)
    if head2d.shape[1] != len(BODY25_HEAD):
        raise InputError(f"OpenPose export needs the {len(BODY25_HEAD)} head points {', '.join(HEAD_POINTS)}")
    if not np.array_equal(head2d[:, 0], joints2d[:, 0], equal_nan=True):
        raise InputError("OpenPose has one neck keypoint: the head's NCK pixels must equal the joint's")
    cj = np.ones(joints2d.shape[:2]) if confidence is None else np.asarray(confidence, np.float64)
    ch = np.ones(head2d.shape[:2]) if head_confidence is None else np.asarray(head_confidence, np.float64)
    out = {}
    for f in range(joints2d.shape[0]):
        kp = np.zeros((N_KEYPOINTS, 3))
        kp[list(BODY25_JOINTS), :2] = joints2d[f]
        kp[list(BODY25_HEAD), :2] = head2d[f]
        kp[list(BODY25_HEAD), 2] = ch[f]
        kp[list(BODY25_JOINTS), 2] = cj[f]
        gone = ~np.isfinite(kp[:, :2]).all(-1) | (kp[:, 2] <= 0)
        kp[gone] = 0.0
        doc = {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": [float(v) for v in kp.ravel()],
                                           "face_keypoints_2d": [], "hand_left_keypoints_2d": [],
                                           "hand_right_keypoints_2d": []}]}
        out[f"{prefix}_{f:012d}_keypoints.json"] = json.dumps(doc) + "\n"
    return out
