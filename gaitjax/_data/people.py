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
- ``"largest"`` (default): the track with the largest sum, over its frames, of the box diagonal
  (the box around the person's confident points), so that both presence and size count;
- ``"centre"``: among the tracks covering at least half as many frames as the longest one, the
  one whose box centre is closest, in the median over its frames, to the image centre (the
  camera's principal point).

When no frame lists more than one person, that person is the walker wherever listed (no
tracking).  Otherwise everybody is tracked over all frames first and the walker's track is then
chosen as a whole.  Each track's position is predicted at constant velocity from its last two
detections (its box moved by the points' median step); a person of the next frame scores the
median distance of their confident points from the prediction, over the track's size (the box
diagonal), plus one minus the overlap (IoU) of their box with the predicted one.  Each frame's
people and live tracks are matched one to one, best score first, a pair only when the distance
is below ``MAX_JUMP`` track sizes; a person left over starts a new track.  A track survives an
absence of up to ``max_gap`` frames.  The order of ``people[]`` therefore never matters; a
walker who is away longer than that comes back as another track (give their id to follow them).

Gaps and segments
-----------------
A frame without the walker is a gap of all their points: bridged (NaN, confidence 0, filled by
the pipeline) when at most ``max_gap`` frames long.  A longer absence splits the sequence into
``Keypoints.segments``, to be reconstructed separately; nothing is made up for the frames
between.  When there are several, a segment shorter than ``MIN_SEGMENT_FRAMES`` is not kept
(``Keypoints.kept``); a lone segment is kept from ``MIN_FRAMES`` (the pipeline's minimum), and
fewer frames than that is an error.  A point (not the whole walker) missing is a gap however
long (``bridged`` lists them all): the pipeline infers a joint through it (reported per frame as
``inferred``) and takes the root from what is visible (docs/design.md, "Failure"); only a joint
missing in every frame of a kept segment is an error, a head point never is.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._model.body import FOOT_POINTS, HEAD_POINTS, JOINTS

#: The 19 points every reader maps onto: the 14 joints, then the head points after the neck.
POINTS: tuple[str, ...] = JOINTS + HEAD_POINTS[1:]
#: Index into ``POINTS`` of each of ``HEAD_POINTS`` (the neck is the joint NCK).
HEAD_INDEX: tuple[int, ...] = (0,) + tuple(range(len(JOINTS), len(POINTS)))
#: A person further than this many of the track's sizes from its prediction does not continue it.
MAX_JUMP = 0.5
#: When the walker's absences split a sequence, segments shorter than this (frames) are not kept.
MIN_SEGMENT_FRAMES = 10
#: The fewest frames the pipeline reconstructs (its cost is an acceleration): a lone segment's minimum.
MIN_FRAMES = 3
#: The formats whose NCK is the shoulders' midpoint (they have no neck keypoint), so not the
#: head model's neck (``Observations.neck_midpoint``).
MIDPOINT_NECK_FORMATS = ("coco", "mmpose", "mediapipe")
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
    feet2d : float64[frames, 4, 2] or None   pixels of ``FOOT_POINTS`` (heel and big toe per side;
                                        NaN where missing, never an error); None: the format has none
    feet_confidence : float64[frames, 4] or None
    format : str                        the reader that made it (``"openpose"``, ``"coco"``, ...)
    people : int                        the most people any frame listed
    segments : tuple of (int, int)      half-open frame ranges where the walker is present (absences
                                        up to ``max_gap`` inside); default: all frames.  Outside the
                                        kept ones the points are as detected, unchecked
    """

    joints2d: np.ndarray
    head2d: np.ndarray
    files: tuple[str, ...]
    bridged: list
    confidence: np.ndarray | None = None
    head_confidence: np.ndarray | None = None
    format: str = "openpose"
    people: int = 1
    segments: tuple = ()
    feet2d: np.ndarray | None = None
    feet_confidence: np.ndarray | None = None

    def __post_init__(self):
        if not self.segments:
            object.__setattr__(self, "segments", ((0, int(self.joints2d.shape[0])),))

    @property
    def neck_midpoint(self) -> bool:
        """NCK is the shoulders' midpoint (``MIDPOINT_NECK_FORMATS``), not a detected neck."""
        return self.format in MIDPOINT_NECK_FORMATS

    @property
    def kept(self) -> tuple[bool, ...]:
        """Per segment: to be reconstructed (``MIN_SEGMENT_FRAMES`` long; ``MIN_FRAMES`` if the only one)."""
        return _kept(self.segments)


@dataclasses.dataclass(frozen=True)
class Detections:
    """The people of one frame.

    points : float64[people, 19, 3]   (u, v, confidence) in ``POINTS`` order, pixels; confidence 0
                                      marks a point not detected
    ids : tuple of int or None        each person's id in the file, None where it has none
    label : str                       how messages name the frame, e.g. ``"frame 3 (f_3.json)"``
    feet : float64[people, 4, 3] or None   (u, v, confidence) of ``FOOT_POINTS``, where the format
                                      has them; they take no part in choosing or tracking the walker
    """

    points: np.ndarray
    ids: tuple
    label: str
    feet: np.ndarray | None = None


def _kept(segments) -> tuple[bool, ...]:
    return tuple(b - a >= (MIN_FRAMES if len(segments) == 1 else MIN_SEGMENT_FRAMES) for a, b in segments)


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
    """``float[T, P]``: overlap of boxes ``a [T, 4]`` with boxes ``b [P, 4]``."""
    a, b = a[:, None], b[None]
    w = np.clip(np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]), 0, None)
    h = np.clip(np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]), 0, None)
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


def _link(frames: list[Detections], ok: list[np.ndarray], boxes: list[np.ndarray], max_gap: int) -> list[np.ndarray]:
    """Tracks over all frames: ``int[people]`` per frame, each person's track number (-1 for a
    person without a confident point), as the module says."""
    n_pts = len(POINTS)
    last_f = np.zeros(0, dtype=np.int64)             # per track: the frame of its last detection
    prev_f = np.zeros(0, dtype=np.int64)             # ... and of the one before (long ago if none)
    last = np.zeros((0, n_pts, 2))                   # its last detection's points (NaN: not confident)
    prev = np.zeros((0, n_pts, 2))
    box = np.zeros((0, 4))
    out = []
    for f, d in enumerate(frames):
        cand = np.where(ok[f][..., None], d.points[..., :2], np.nan)            # [P, 19, 2]
        valid = np.isfinite(boxes[f]).all(-1)
        tid = np.full(len(d.ids), -1, dtype=np.int64)
        live = np.flatnonzero(f - last_f <= max_gap + 1)
        if live.size and valid.any():
            vel = np.where((prev_f[live] == last_f[live] - 1)[:, None, None], np.nan_to_num(last[live] - prev[live]), 0.0)
            step = vel * (f - last_f[live])[:, None, None]
            pred = last[live] + step                                            # [L, 19, 2]
            with _quiet():
                shift = np.nan_to_num(np.nanmedian(np.where(np.isnan(pred), np.nan, step), axis=1))
            moved = box[live] + np.concatenate([shift, shift], axis=-1)         # the box predicted too
            size = np.maximum(_diag(box[live]), 1.0)
            with _quiet():
                dist = np.nanmedian(np.hypot(*(cand[None] - pred[:, None]).transpose(3, 0, 1, 2)), axis=-1)
            dist = np.where(np.isfinite(dist), dist / size[:, None], np.inf)     # [L, P]
            score = np.where((dist < MAX_JUMP) & valid[None], dist + 1.0 - _iou(moved, np.nan_to_num(boxes[f])),
                             np.inf)
            while np.isfinite(score).any():                                     # at most min(L, P) times
                i, j = np.unravel_index(np.argmin(score), score.shape)
                tid[j] = live[i]
                score[i, :] = score[:, j] = np.inf
        new = np.flatnonzero(valid & (tid < 0))
        tid[new] = len(last_f) + np.arange(new.size)
        last_f = np.concatenate([last_f, np.full(new.size, f)])
        prev_f = np.concatenate([prev_f, np.full(new.size, -(max_gap + 3))])
        last = np.concatenate([last, cand[new]])
        prev = np.concatenate([prev, cand[new]])
        box = np.concatenate([box, boxes[f][new]])
        seen = np.flatnonzero(tid >= 0)
        t = tid[seen]
        linked = t[last_f[t] < f]                                               # continued, not new
        prev_f[linked], prev[linked] = last_f[linked], last[linked]
        last_f[t], last[t], box[t] = f, cand[seen], boxes[f][seen]
        out.append(tid)
    return out


def track(frames: list[Detections], person="largest", min_confidence: float = 0.1,
          centre: tuple[float, float] | None = None, max_gap: int = 10) -> list[int | None]:
    """The walker's index in each frame's people (None where absent), as the module says; a
    track survives ``max_gap`` frames without a detection."""
    if not isinstance(person, str):
        return _by_id(frames, int(person))
    if person not in PERSON_RULES:
        raise InputError(f"--person {person!r} names nobody: give a person id or one of {', '.join(PERSON_RULES)}")
    if max(len(d.ids) for d in frames) <= 1:          # nobody to choose between: no tracking
        return [0 if len(d.ids) else None for d in frames]
    if person == "centre" and centre is None:
        raise InputError("--person centre needs the image centre (the camera's cx, cy)")
    ok = [(d.points[..., 2] >= min_confidence) & (d.points[..., 2] > 0) for d in frames]
    boxes = [_boxes(d.points, m) for d, m in zip(frames, ok)]
    tids = _link(frames, ok, boxes, max_gap)
    t = np.concatenate(tids)
    b = np.concatenate(boxes)[t >= 0]
    t = t[t >= 0]
    if not t.size:
        raise InputError("no person detected in any frame")
    n = int(t.max()) + 1
    if person == "largest":
        walker = int(np.argmax(np.bincount(t, weights=_diag(b), minlength=n)))
    else:
        far = np.hypot(*(0.5 * (b[:, :2] + b[:, 2:]) - np.asarray(centre, dtype=np.float64)).T)
        cover = np.bincount(t, minlength=n)
        order = np.lexsort((far, t))                                            # by track, then distance
        at = np.concatenate([[0], np.cumsum(cover)])
        median = 0.5 * (far[order][at[:-1] + (cover - 1) // 2] + far[order][at[:-1] + cover // 2])
        walker = int(np.argmin(np.where(2 * cover >= cover.max(), median, np.inf)))
    return [int(np.flatnonzero(x == walker)[0]) if (x == walker).any() else None for x in tids]


def assemble(frames: list[Detections], files, source: tuple[str, ...], min_confidence: float = 0.1,
             max_gap: int = 10, person="largest", centre=None, where: str = "keypoints",
             fmt: str = "openpose") -> Keypoints:
    """One person's ``Keypoints`` from the people of each frame.

    ``source[i]`` names the file's keypoint behind ``POINTS[i]`` for messages (e.g.
    ``"BODY_25 4 RWrist"``); ``files`` is one path per frame; ``where`` names the input.

    Raises
    ------
    InputError
        A confidence outside [0, 1]; the walker in no frame, or only in segments too short to
        keep (fewer than ``MIN_FRAMES`` frames in all); a joint missing in every frame of a kept
        segment; ``person`` naming nobody.
    """
    if int(max_gap) != max_gap or max_gap < 0:
        raise InputError(f"max_gap must be a non-negative integer, got {max_gap}")
    for d in frames:
        c = d.points[..., 2]
        if c.size and ((c < 0) | (c > 1)).any():
            p, k = (int(i) for i in np.argwhere((c < 0) | (c > 1))[0])
            raise InputError(f"{d.label}: person {p} point {POINTS[k]} ({source[k]}) has confidence {c[p, k]:g}, "
                             "not in [0, 1]")
    chosen = track(frames, person, min_confidence, centre, max_gap)
    n = len(frames)
    kp = np.zeros((n, len(POINTS), 3))
    for f, i in enumerate(chosen):
        if i is not None:
            kp[f] = frames[f].points[i]
    absent = np.array([i is None for i in chosen])
    if absent.all():
        raise InputError(f"{where}: no person detected in any of the {n} frame(s) (first: {frames[0].label})")
    away = [(int(a), int(b)) for a, b in _runs(absent) if b - a > max_gap]
    cuts = [0] + [x for r in away for x in r] + [n]
    segments = tuple((a, b) for a, b in zip(cuts[::2], cuts[1::2]) if b > a)
    kept = _kept(segments)
    if not any(kept) and not away:                   # present throughout, but too few frames
        raise InputError(f"{where}: {n} frame(s) with the walker; reconstructing needs at least {MIN_FRAMES} "
                         "(the smoothness cost is an acceleration over three frames)")
    if not any(kept):
        a, b = away[0]
        span = lambda a, b: f"{a}-{b - 1}" if b - a > 1 else f"{a}"
        raise InputError(f"{frames[a].label}: no person detected (or none that continues the walker's track) for "
                         f"{b - a} frame(s) from here" + (f" and {len(away) - 1} more such absence(s)" if len(away) > 1
                                                         else "")
                         + f", longer than the --max-gap of {max_gap}; every stretch with the walker is shorter than "
                         f"{MIN_FRAMES if len(segments) == 1 else MIN_SEGMENT_FRAMES} frames (frames "
                         + ", ".join(span(a, b) for a, b in segments[:6]) + (" ..." if len(segments) > 6 else "")
                         + "): nothing to reconstruct")
    missing = (kp[..., 2] < min_confidence) | (kp == 0.0).all(-1) | absent[:, None]
    bridged = []
    names = [j if k < len(JOINTS) else f"head:{j}" for k, j in enumerate(POINTS)]
    for (a0, b0), keep in zip(segments, kept):
        if not keep:
            continue
        part = "" if len(segments) == 1 else f" of frames {a0}-{b0 - 1}"
        for k, name in enumerate(names):
            if k < len(JOINTS) and missing[a0:b0, k].all():
                raise InputError(f"{where}: joint {name} ({source[k]}) is missing in every frame{part}: nothing "
                                 "to infer it from")
            for a, b in _runs(missing[a0:b0, k]):
                a, b = a + a0, b + a0
                bridged.append({"joint": name, "first_frame": int(a), "last_frame": int(b - 1), "frames": int(b - a)})
    uv = np.where(missing[..., None], np.nan, kp[..., :2])
    conf = np.where(missing, 0.0, kp[..., 2])
    j, h = list(range(len(JOINTS))), list(HEAD_INDEX)
    feet2d = feet_conf = None
    if any(d.feet is not None for d in frames):
        fk = np.zeros((n, len(FOOT_POINTS), 3))
        for f, i in enumerate(chosen):
            if i is not None and frames[f].feet is not None:
                fk[f] = frames[f].feet[i]
        gone = (fk[..., 2] < min_confidence) | (fk == 0.0).all(-1) | ~np.isfinite(fk).all(-1)
        feet2d = np.where(gone[..., None], np.nan, fk[..., :2])
        feet_conf = np.where(gone, 0.0, fk[..., 2])
    return Keypoints(uv[:, j], uv[:, h], tuple(str(p) for p in files), bridged, conf[:, j], conf[:, h], fmt,
                     max((len(d.ids) for d in frames), default=0), segments, feet2d, feet_conf)


def midpoint(points: np.ndarray, a: int, b: int) -> np.ndarray:
    """``float[..., 3]``: the midpoint of keypoints ``a`` and ``b`` of ``points [..., K, 3]``, with
    the smaller of their confidences (0 if either is missing)."""
    uv = 0.5 * (points[..., a, :2] + points[..., b, :2])
    return np.concatenate([uv, np.minimum(points[..., a, 2:], points[..., b, 2:])], axis=-1)


def layout_points(kp: np.ndarray, layout) -> np.ndarray:
    """``[..., K, 3]`` (u, v, confidence) in a detector's layout -> ``[..., len(layout), 3]``; an
    entry ``(a, b)`` of ``layout`` is the ``midpoint`` of ``a`` and ``b``, an integer that keypoint."""
    kp = np.asarray(kp, dtype=np.float64)
    return np.stack([midpoint(kp, *i) if isinstance(i, tuple) else kp[..., i, :] for i in layout], axis=-2)
