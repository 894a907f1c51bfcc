"""OpenPose BODY_25 and BODY_25B keypoints in, BODY_25 out (the camera, segment and head-model
files that go with them are ``model_json``).

Convention
----------
One OpenPose JSON file per frame, ``people[i].pose_keypoints_2d`` = 25 x (u, v, confidence)
in BODY_25 order (pixels, u right, v down).  The 14 joints map as docs/design.md, "Conventions", says:
1 Neck = NCK, 2/5 shoulders, 3/6 elbows, 4/7 wrists, 8 MidHip = PEL, 9/12 hips, 10/13 knees,
11/14 ankles; the head features are 1 Neck, 0 Nose, 15/16 eyes, 17/18 ears, in the order of
``HEAD_POINTS``.  BODY_25B (``layout="body25b"``, ``--format body25b``, the layout of
OpenPose's experimental model and of Pose2Sim's demo) has no MidHip and its 17 Neck is the upper
neck: its first 17 keypoints are COCO-17's and are read as ``coco`` reads them (NCK the
shoulders' midpoint, PEL the hips', each with the smaller confidence; nose, eyes, ears).  A
keypoint is *missing* where OpenPose wrote (0, 0, 0) or its confidence is
below ``min_confidence``; its pixels are NaN and its confidence 0, and the pipeline fills it
(``gaitjax._perception.tracks``: interpolated for the discrete stage, left to the refinement's
smoothness in the fit).  Other keypoints keep OpenPose's confidence as their weight.

Frames are the folder's ``*.json`` files in natural order of their names (``*_keypoints.json``
only, when there are such).  Every person of ``people[]`` is read (an empty object ``{}``, what
Pose2Sim writes for a frame without the person, is nobody); ``people.assemble`` chooses and tracks
the walker, whatever their order.

Both layouts have 25 keypoints, so the files alone do not say which: ``guess_layout`` reads it
from the geometry (pairs of keypoints that lie close together in one layout and far apart in
the other, ``NEAR``), for ``--format auto``.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from .._errors import InputError
from .._model.body import HEAD_POINTS
from .model_json import read_json
from .people import Detections, Keypoints, assemble, layout_points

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
#: BODY_25 (and BODY_25B: the same indices) keypoint of each of ``FOOT_POINTS``: RHeel, RBigToe,
#: LHeel, LBigToe.
FOOT_INDEX: tuple[int, ...] = (24, 22, 21, 19)

BODY25B_NAMES: tuple[str, ...] = (
    "Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist",
    "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle", "Neck", "Head", "LBigToe", "LSmallToe", "LHeel",
    "RBigToe", "RSmallToe", "RHeel",
)
#: BODY_25B index (or the pair whose midpoint it is) of each of ``people.POINTS``: COCO-17's.
BODY25B_POINTS: tuple = ((5, 6), 6, 5, 8, 7, 10, 9, (11, 12), 12, 11, 14, 13, 16, 15, 0, 2, 1, 4, 3)
#: The keypoint pairs that lie close together in each layout (a few % of the person's size) and
#: far apart in the other: BODY_25's nose-eyes and ankles-heels; BODY_25B's ankles-heels and
#: nose-eyes, which are BODY_25's eyes-heels and nose-neck/shoulder.
NEAR = {"body25": ((0, 15), (0, 16), (11, 24), (14, 21)), "body25b": ((15, 21), (16, 24), (0, 1), (0, 2))}
#: One layout's pairs must lie, in the median, closer than this share of the other's.
LAYOUT_MARGIN = 0.5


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


def _person_array(path: Path, i: int, person) -> np.ndarray:
    """``float64[25, 3]`` of ``people[i]``, or InputError naming the file and the person."""
    kp = person.get("pose_keypoints_2d") if isinstance(person, dict) else None
    if not isinstance(kp, list):
        raise InputError(f"{path}: people[{i}] has no 'pose_keypoints_2d' list")
    if len(kp) != 3 * N_KEYPOINTS:
        raise InputError(f"{path}: people[{i}] pose_keypoints_2d has {len(kp)} numbers, expected "
                         f"{3 * N_KEYPOINTS} (BODY_25, BODY_25B: 25 keypoints x (u, v, confidence))")
    try:
        arr = np.array([float(v) for v in kp]).reshape(N_KEYPOINTS, 3)
    except (TypeError, ValueError):
        raise InputError(f"{path}: people[{i}] pose_keypoints_2d holds a value that is not a number") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{path}: people[{i}] pose_keypoints_2d holds a non-finite value")
    return arr


def _person_id(person) -> int | None:
    """OpenPose's ``person_id`` (a number or ``[number]``; -1 means none), or None."""
    pid = person.get("person_id") if isinstance(person, dict) else None
    if isinstance(pid, list) and len(pid) == 1:
        pid = pid[0]
    if isinstance(pid, (int, float)) and not isinstance(pid, bool) and pid == int(pid) and pid >= 0:
        return int(pid)
    return None


def read_people_file(path: Path) -> tuple[np.ndarray, tuple]:
    """``float64[people, 25, 3]`` (u, v, confidence) of every person of one OpenPose file, and
    their ``person_id`` (None where absent or -1); an empty object ``{}`` is nobody."""
    data = read_json(path, "OpenPose keypoints")
    people = data.get("people") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise InputError(f"{path}: not an OpenPose file (no 'people' list)")
    people = [p for p in people if p != {}]
    arrs = [_person_array(path, i, p) for i, p in enumerate(people)]
    kp = np.stack(arrs) if arrs else np.zeros((0, N_KEYPOINTS, 3))
    return kp, tuple(_person_id(p) for p in people)


def read_keypoint_file(path: Path) -> np.ndarray:
    """``float64[25, 3]`` (u, v, confidence) of the first person of one OpenPose file."""
    kp, _ = read_people_file(path)
    if not len(kp):
        raise InputError(f"{path}: no person detected (empty 'people')")
    return kp[0]


def to_points(kp: np.ndarray, layout: str = "body25") -> np.ndarray:
    """BODY_25 (or, ``layout="body25b"``, BODY_25B) ``[..., 25, 3]`` -> the 19 ``people.POINTS``
    ``[..., 19, 3]``."""
    if layout == "body25b":
        return layout_points(kp, BODY25B_POINTS)
    return kp[..., list(BODY25_JOINTS) + list(BODY25_HEAD[1:]), :]


def _source(name: str, names, layout) -> tuple[str, ...]:
    return tuple(f"{name} {i} {names[i]}" if isinstance(i, int)
                 else f"midpoint of {name} {i[0]} {names[i[0]]} and {i[1]} {names[i[1]]}" for i in layout)


#: The keypoint behind each of ``people.POINTS``, for messages.
SOURCE = _source("BODY_25", BODY25_NAMES, BODY25_JOINTS + BODY25_HEAD[1:])
SOURCE_B = _source("BODY_25B", BODY25B_NAMES, BODY25B_POINTS)
#: Per layout: its name in messages, keypoint names, ``SOURCE`` and the ``Keypoints.format``.
LAYOUTS = {"body25": ("BODY_25", BODY25_NAMES, SOURCE, "openpose"),
           "body25b": ("BODY_25B", BODY25B_NAMES, SOURCE_B, "body25b")}


def layout_distances(kp: np.ndarray, min_confidence: float = 0.1) -> dict[str, np.ndarray]:
    """Per layout of ``NEAR``, the distances of its pairs over the person's size (the diagonal of
    the box around their confident points), for every person of ``kp [P, 25, 3]`` and every pair
    whose two keypoints are confident: ``{layout: float[n]}``."""
    kp = np.asarray(kp, dtype=np.float64).reshape(-1, N_KEYPOINTS, 3)
    ok = kp[..., 2] >= max(min_confidence, 1e-9)
    out = {}
    for name, pairs in NEAR.items():
        d = []
        for p, m in zip(kp, ok):
            if m.sum() < 2:
                continue
            size = np.linalg.norm(p[m, :2].max(0) - p[m, :2].min(0))
            d += [np.linalg.norm(p[a, :2] - p[b, :2]) / size for a, b in pairs if m[a] and m[b] and size > 0]
        out[name] = np.asarray(d)
    return out


def guess_layout(distances: dict[str, np.ndarray]) -> tuple[str | None, str]:
    """The layout (``"body25"``, ``"body25b"`` or None: undecided) whose ``NEAR`` pairs lie, in the
    median of ``distances`` (``layout_distances`` over many frames), under ``LAYOUT_MARGIN`` of the
    other's; and why, in words."""
    med = {k: float(np.median(v)) if len(v) else None for k, v in distances.items()}
    a, b = med["body25"], med["body25b"]
    why = (f"BODY_25's near pairs (nose-eyes, ankles-heels) at {'-' if a is None else f'{a:.3f}'}, BODY_25B's at "
           f"{'-' if b is None else f'{b:.3f}'} of the person's size (median)")
    if a is None or b is None:
        return None, why
    if b < LAYOUT_MARGIN * a:
        return "body25b", why
    if a < LAYOUT_MARGIN * b:
        return "body25", why
    return None, why


def read_openpose(folder: str | os.PathLike, min_confidence: float = 0.1, max_gap: int = 10,
                  person="largest", centre=None, layout: str = "body25") -> Keypoints:
    """Read a folder of OpenPose BODY_25 files (``layout="body25b"``: BODY_25B): every person of
    every frame, then the walker chosen and tracked by ``people.assemble`` (``person``: a
    ``person_id``, ``"largest"`` or ``"centre"`` of the image at ``centre`` (u, v)).

    A missing keypoint becomes a gap however long: NaN pixels, confidence 0, listed in
    ``bridged``; the pipeline infers the joint through it.  A frame without the walker is a gap
    of all their points; the walker away for more than ``max_gap`` frames splits the sequence
    into ``Keypoints.segments``.

    Raises
    ------
    InputError
        A file that cannot be read or with the wrong keypoint count, a confidence outside
        [0, 1]; fewer than ``MIN_FRAMES`` frames with the walker; a joint missing in every frame;
        ``person`` naming nobody.  The message names the frame, the file and the joint.
    """
    if layout not in LAYOUTS:
        raise InputError(f"unknown OpenPose layout {layout!r}: one of {', '.join(LAYOUTS)}")
    if not math.isfinite(min_confidence) or min_confidence < 0:
        raise InputError(f"min_confidence must be a non-negative number, got {min_confidence}")
    label, names, source, fmt = LAYOUTS[layout]
    files = keypoint_files(folder)
    frames, raw = [], []
    for f, p in enumerate(files):
        kp, ids = read_people_file(p)
        raw.append(kp)
        bad = np.argwhere((kp[..., 2] < 0) | (kp[..., 2] > 1))
        if bad.size:
            i, k = (int(x) for x in bad[0])
            raise InputError(f"frame {f} ({p.name}): people[{i}] keypoint {k} {names[k]} has confidence "
                             f"{kp[i, k, 2]:g}, not in [0, 1]")
        frames.append(Detections(to_points(kp, layout), ids, f"frame {f} ({p.name})", kp[:, list(FOOT_INDEX)]))
    guess, why = guess_layout(layout_distances(np.concatenate(raw), min_confidence))
    if guess is not None and guess != layout:
        other = LAYOUTS[guess]
        raise InputError(f"{folder}: these look like {other[0]} keypoints, not {label}: {why}; give --format {other[3]}")
    return assemble(frames, files, source, min_confidence, max_gap, person, centre, os.fspath(folder), fmt)


def openpose_frames(joints2d: np.ndarray, head2d: np.ndarray, prefix: str = "frame", confidence=None,
                    head_confidence=None, feet2d=None) -> dict[str, str]:
    """OpenPose BODY_25 JSON text per frame, ``{"<prefix>_<12 digits>_keypoints.json": text}``.

    Confidence ``confidence [N, 14]`` / ``head_confidence [N, 6]`` (default 1) for the 19 mapped
    keypoints, (0, 0, 0) for the feet unless ``feet2d [N, 4, 2]`` (``FOOT_POINTS``, confidence 1)
    gives them, and for a missing point (NaN pixels or confidence 0).  The head's first point is the neck, one keypoint with the joint NCK:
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
        if feet2d is not None:
            kp[list(FOOT_INDEX), :2] = feet2d[f]
            kp[list(FOOT_INDEX), 2] = 1.0
        gone = ~np.isfinite(kp[:, :2]).all(-1) | (kp[:, 2] <= 0)
        kp[gone] = 0.0
        doc = {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": [float(v) for v in kp.ravel()],
                                           "face_keypoints_2d": [], "hand_left_keypoints_2d": [],
                                           "hand_right_keypoints_2d": []}]}
        out[f"{prefix}_{f:012d}_keypoints.json"] = json.dumps(doc) + "\n"
    return out
