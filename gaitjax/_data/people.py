"""From the people a detector lists per frame to one person's ``Keypoints``: choose the walker,
track them across frames, and turn short gaps into missing points.

Every keypoint reader (``openpose``, ``coco``, ``mediapipe``) maps its own layout onto the 19
points ``POINTS`` (the 14 ``JOINTS`` and the head points after the neck) and hands a list of
``Detections``, one per frame, to ``assemble``.

Choosing and tracking
---------------------
``person`` picks the walker:

- an integer: the person whose ``person_id`` (OpenPose ``person_id``, MMPose ``track_id`` /
  ``instance_id``, COCO ``track_id`` / ``person_id``) equals it, in every frame; no tracking;
- ``"largest"`` (default): the largest person (diagonal of the box around their confident
  points) of the first frame with anyone in it, then tracked;
- ``"centre"``: the person whose box centre is closest to the image centre (the camera's
  principal point) in that first frame, then tracked.

When no frame lists more than one person, that person is the walker wherever listed (no
tracking).  Otherwise tracking goes forward frame by frame.  The track's position is predicted at constant velocity
from its last two detections; each person of the next frame scores the median distance of their
confident points from the prediction, over the track's size (the box diagonal), plus one minus
the overlap (IoU) of the two boxes.  The best scoring person continues the track when their
distance is below ``MAX_JUMP`` track sizes; otherwise the walker is absent from that frame.  The
order of ``people[]`` therefore never matters.

A frame without the walker is a gap of all their points: bridged (NaN, confidence 0, filled by
the pipeline) when at most ``max_gap`` frames long, an error otherwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._model.body import HEAD_POINTS, JOINTS

#: The 19 points every reader maps onto: the 14 joints, then the head points after the neck.
POINTS: tuple[str, ...] = JOINTS + HEAD_POINTS[1:]
#: Index into ``POINTS`` of each of ``HEAD_POINTS`` (the neck is the joint NCK).
HEAD_INDEX: tuple[int, ...] = (0,) + tuple(range(len(JOINTS), len(POINTS)))
#: A person further than this many of the track's sizes from its prediction does not continue it.
MAX_JUMP = 0.5
#: ``person`` choices by rule (an integer is a person_id).
PERSON_RULES = ("largest", "centre")


@dataclasses.dataclass(frozen=True)
class Keypoints:
    """One person's 2-D observations, whatever file format they came from.

    joints2d : float64[frames, 14, 2]   pixels, ``JOINTS`` order (NaN where missing)
    head2d : float64[frames, 6, 2]      pixels, ``HEAD_POINTS`` order (NaN where missing)
    files : tuple of str                one file per frame (the same file for one-file formats)
    bridged : list of dict              the gaps, ``{"joint", "first_frame", "last_frame", "frames"}``
                                        (head points as ``"head:<name>"``)
    confidence : float64[frames, 14]    the detector's confidence in [0, 1], 0 where missing
    head_confidence : float64[frames, 6]
    format : str                        the reader that made it (``"openpose"``, ``"coco"``, ...)
    people : int                        the most people any frame listed
    """

    joints2d: np.ndarray
    head2d: np.ndarray
    files: tuple[str, ...]
    bridged: list
    confidence: np.ndarray | None = None
    head_confidence: np.ndarray | None = None
    format: str = "openpose"
    people: int = 1


@dataclasses.dataclass(frozen=True)
class Detections:
    """The people of one frame.

    points : float64[people, 19, 3]   (u, v, confidence) in ``POINTS`` order, pixels; confidence 0
                                      marks a point not detected
    ids : tuple of int or None        each person's id in the file, None where it has none
    label : str                       how messages name the frame, e.g. ``"frame 3 (f_3.json)"``
    """

    points: np.ndarray
    ids: tuple
    label: str


def _runs(flags: np.ndarray):
    """(start, stop) of the runs of True in a 1-D boolean array."""
    d = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _boxes(points: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``float[P, 4]`` (u0, v0, u1, v1) around each person's confident points (NaN if none)."""
    uv = np.where(ok[..., None], points[..., :2], np.nan)
    with np.errstate(all="ignore"), _quiet():
        return np.concatenate([np.nanmin(uv, axis=1), np.nanmax(uv, axis=1)], axis=-1)


class _quiet:
    """Silence numpy's all-NaN slice warnings inside a ``with``."""

    def __enter__(self):
        import warnings
        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        self._w.__exit__(*exc)


def _diag(box: np.ndarray) -> np.ndarray:
    return np.hypot(box[..., 2] - box[..., 0], box[..., 3] - box[..., 1])


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Overlap of box ``a [4]`` with boxes ``b [P, 4]``."""
    w = np.clip(np.minimum(a[2], b[:, 2]) - np.maximum(a[0], b[:, 0]), 0, None)
    h = np.clip(np.minimum(a[3], b[:, 3]) - np.maximum(a[1], b[:, 1]), 0, None)
    inter = w * h
    area = lambda x: (x[..., 2] - x[..., 0]) * (x[..., 3] - x[..., 1])
    return np.nan_to_num(inter / np.maximum(area(a) + area(b) - inter, 1e-9))


def _by_id(frames: list[Detections], person: int) -> list[int | None]:
    seen = sorted({i for d in frames for i in d.ids if i is not None})
    if not seen:
        raise InputError(f"--person {person}: the keypoint files give no person ids; use --person largest or centre")
    if person not in seen:
        raise InputError(f"--person {person} names nobody: the person ids in the files are "
                         + ", ".join(str(i) for i in seen[:20]) + (" ..." if len(seen) > 20 else ""))
    return [d.ids.index(person) if person in d.ids else None for d in frames]


def track(frames: list[Detections], person="largest", min_confidence: float = 0.1,
          centre: tuple[float, float] | None = None) -> list[int | None]:
    """The walker's index in each frame's people (None where absent), as the module says."""
    if not isinstance(person, str):
        return _by_id(frames, int(person))
    if person not in PERSON_RULES:
        raise InputError(f"--person {person!r} names nobody: give a person id or one of {', '.join(PERSON_RULES)}")
    if max(len(d.ids) for d in frames) <= 1:          # nobody to choose between: no tracking
        return [0 if len(d.ids) else None for d in frames]
    ok = [(d.points[..., 2] >= min_confidence) & (d.points[..., 2] > 0) for d in frames]
    boxes = [_boxes(d.points, m) for d, m in zip(frames, ok)]
    start = next((f for f, b in enumerate(boxes) if np.isfinite(b).all(-1).any()), None)
    if start is None:
        raise InputError("no person detected in any frame")
    b = boxes[start]
    if person == "largest":
        seed = int(np.nanargmax(np.where(np.isfinite(b).all(-1), _diag(b), -1.0)))
    else:
        if centre is None:
            raise InputError("--person centre needs the image centre (the camera's cx, cy)")
        mid = 0.5 * (b[:, :2] + b[:, 2:])
        seed = int(np.nanargmin(np.where(np.isfinite(b).all(-1), np.hypot(*(mid - np.asarray(centre)).T), np.inf)))
    chosen: list[int | None] = [None] * len(frames)
    chosen[start] = seed
    history = [(start, frames[start].points[seed], ok[start][seed], boxes[start][seed])]
    for f in range(start + 1, len(frames)):
        if not len(frames[f].ids):
            continue
        t1, p1, m1, b1 = history[-1]
        pred = np.where(m1[:, None], p1[:, :2], np.nan)
        if len(history) > 1 and history[-2][0] == t1 - 1:
            t0, p0, m0, _ = history[-2]
            vel = np.where((m0 & m1)[:, None], p1[:, :2] - p0[:, :2], 0.0)
            pred = pred + vel * (f - t1)
        size = max(float(_diag(b1)), 1.0)
        cand = np.where(ok[f][..., None], frames[f].points[..., :2], np.nan)        # [P, 19, 2]
        with _quiet():
            dist = np.nanmedian(np.hypot(*(cand - pred[None]).transpose(2, 0, 1)), axis=1) / size
        dist = np.where(np.isfinite(dist), dist, np.inf)
        score = dist + 1.0 - _iou(b1, np.nan_to_num(boxes[f]))
        best = int(np.argmin(score))
        if dist[best] < MAX_JUMP:
            chosen[f] = best
            history.append((f, frames[f].points[best], ok[f][best], boxes[f][best]))
    return chosen


def assemble(frames: list[Detections], files, source: tuple[str, ...], min_confidence: float = 0.1,
             max_gap: int = 10, person="largest", centre=None, where: str = "keypoints",
             fmt: str = "openpose") -> Keypoints:
    """One person's ``Keypoints`` from the people of each frame.

    ``source[i]`` names the file's keypoint behind ``POINTS[i]`` for messages (e.g.
    ``"BODY_25 4 RWrist"``); ``files`` is one path per frame; ``where`` names the input.

    Raises
    ------
    InputError
        A confidence outside [0, 1]; the walker absent for more than ``max_gap`` frames; a point
        missing for more than ``max_gap`` frames or in every frame; ``person`` naming nobody.
    """
    if int(max_gap) != max_gap or max_gap < 0:
        raise InputError(f"max_gap must be a non-negative integer, got {max_gap}")
    for d in frames:
        c = d.points[..., 2]
        if c.size and ((c < 0) | (c > 1)).any():
            p, k = (int(i) for i in np.argwhere((c < 0) | (c > 1))[0])
            raise InputError(f"{d.label}: person {p} point {POINTS[k]} ({source[k]}) has confidence {c[p, k]:g}, "
                             "not in [0, 1]")
    chosen = track(frames, person, min_confidence, centre)
    n = len(frames)
    kp = np.zeros((n, len(POINTS), 3))
    for f, i in enumerate(chosen):
        if i is not None:
            kp[f] = frames[f].points[i]
    absent = np.array([i is None for i in chosen])
    if absent.all():
        raise InputError(f"{where}: no person detected in any of the {n} frame(s) (first: {frames[0].label})")
    for a, b in _runs(absent):
        if b - a > max_gap:
            raise InputError(f"{frames[a].label}: no person detected (or none that continues the walker's track) "
                             f"for {b - a} frame(s) from here, longer than the --max-gap of {max_gap}")
    missing = (kp[..., 2] < min_confidence) | (kp == 0.0).all(-1) | absent[:, None]
    bridged = []
    names = [j if k < len(JOINTS) else f"head:{j}" for k, j in enumerate(POINTS)]
    for k, name in enumerate(names):
        what = f"{'head point ' + name[5:] if name.startswith('head:') else 'joint ' + name} ({source[k]})"
        if missing[:, k].all():
            raise InputError(f"{where}: {what} is missing in every frame")
        for a, b in _runs(missing[:, k]):
            if b - a > max_gap:
                raise InputError(f"{frames[a].label}: {what} is missing for {b - a} frames, longer "
                                 f"than the --max-gap of {max_gap}")
            bridged.append({"joint": name, "first_frame": int(a), "last_frame": int(b - 1), "frames": int(b - a)})
    uv = np.where(missing[..., None], np.nan, kp[..., :2])
    conf = np.where(missing, 0.0, kp[..., 2])
    j, h = list(range(len(JOINTS))), list(HEAD_INDEX)
    return Keypoints(uv[:, j], uv[:, h], tuple(str(p) for p in files), bridged, conf[:, j], conf[:, h], fmt,
                     max((len(d.ids) for d in frames), default=0))


def midpoint(points: np.ndarray, a: int, b: int) -> np.ndarray:
    """``float[..., 3]``: the midpoint of keypoints ``a`` and ``b`` of ``points [..., K, 3]``, with
    the smaller of their confidences (0 if either is missing)."""
    uv = 0.5 * (points[..., a, :2] + points[..., b, :2])
    return np.concatenate([uv, np.minimum(points[..., a, 2:], points[..., b, 2:])], axis=-1)
