"""The whole chain: 2-D observations -> head pose and root -> candidates -> transitions -> search.

``interpret`` runs the stages in that order with one ``Settings`` (``_settings``) and returns
an ``Interpretation``: the chosen path's postures, the candidate set and the graph it was
chosen on, and what each search found.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import NamedTuple

import numpy as np

from ._candidates.candidate_set import CandidateSet, CandidateSummary
from ._candidates.knowledge import default_knowledge
from ._continuous.refine import RefineResult, compile_ahead, uses_head
from ._continuous.segment_fit import girdled
from ._data.people import MIN_FRAMES
from ._errors import InputError
from ._model.body import JOINTS, BodyModel, HeadModel
from ._model.camera import Camera
from ._model.walker_priors import WalkerPriors
from ._passes import PASS_TIMINGS, _pass, first_pass_frames, fitted_joints, refine_pass
from ._perception.headpose import HeadPose, estimate_head_pose, walking_direction
from ._perception.neck import with_model_neck
from ._perception.root import TORSO_SMOOTH_S, head_orientation, root_track, torso_root
from ._perception.tracks import HEAD_FILL_S, clean_tracks, noise_floor_px, track_sigma
from ._perception.traits import population_priors
from ._perception.walker_frame import frame_from_head, window_half
from ._search.astar import AStarResult
from ._search.revised_astar import RevisedAStarResult
from ._settings import CandidateSettings, RefineSettings, Settings
from ._walker_traits import choose_sides, settle_traits


class FirstAnswer(NamedTuple):
    """A first pass's answer on some frames of a recording (``interpret``'s ``first_answer``).

    joints3d : float[K, 14, 3]   camera frame, m
    frames : int[K]              the recording's frames it answers, every ``stride``-th
    stride : int                 frames of the recording between two of the answer's
    """

    joints3d: np.ndarray
    frames: np.ndarray
    stride: int


@dataclasses.dataclass(frozen=True)
class Observations:
    """What the camera gives: pixels of the 14 joints and of the head features, per frame.

    joints2d : float[frames, 14, 2]   pixels, joints in ``JOINTS`` order (NaN where missing)
    head2d : float[frames, P, 2]      pixels, points in ``HeadModel.names`` order (NaN where missing)
    fps : float                       frames per second
    confidence : float[frames, 14] in [0, 1], optional   the detector's confidence per joint; 0
        (or NaN pixels) marks a missing point.  Default: 1 where the pixels are finite
    head_confidence : float[frames, P] in [0, 1], optional   the same for the head points
    neck_midpoint : bool   NCK is the shoulders' midpoint (COCO-17, MediaPipe, an ``evaluate``
        detector profile's neck), not a detected neck: ``interpret`` moves it to where the body
        model's neck projects (``neck.with_model_neck``); it is still not the head model's neck
        point, so the head is posed from its other points, gives the root's depth on NCK's ray
        only, and is left out of the refinement

    A joint may be missing in any frame but not in all of them; a head point in all of them
    (the root then comes from what is seen: ``root.root_track``).
    """

    joints2d: np.ndarray
    head2d: np.ndarray
    fps: float
    confidence: np.ndarray | None = None
    head_confidence: np.ndarray | None = None
    neck_midpoint: bool = False

    def __post_init__(self):
        j = np.asarray(self.joints2d, dtype=np.float64)
        h = np.asarray(self.head2d, dtype=np.float64)
        if j.ndim != 3 or j.shape[1:] != (len(JOINTS), 2):
            raise InputError(f"joints2d: expected shape [frames, {len(JOINTS)}, 2], got {j.shape}")
        if h.ndim != 3 or h.shape[0] != j.shape[0] or h.shape[2] != 2:
            raise InputError(f"head2d: expected shape [{j.shape[0]}, points, 2], got {h.shape}")
        if j.shape[0] < MIN_FRAMES:
            raise InputError(f"need at least {MIN_FRAMES} frames (the smoothness cost is an acceleration over three "
                             f"frames), got {j.shape[0]}")
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise InputError(f"fps must be a positive number, got {self.fps}")
        cj = _confidence(self.confidence, j, "joint", JOINTS)
        ch = _confidence(self.head_confidence, h, "head point", None)
        if not (cj > 0).any():
            raise InputError("every joint is missing in every frame")
        if not (cj > 0).any(0).all():
            k = int(np.argmin((cj > 0).any(0)))
            raise InputError(f"joint {JOINTS[k]} is missing in every frame; it cannot be interpolated")
        object.__setattr__(self, "joints2d", j)
        object.__setattr__(self, "head2d", h)
        object.__setattr__(self, "confidence", cj)
        object.__setattr__(self, "head_confidence", ch)

    @property
    def frames(self) -> int:
        return self.joints2d.shape[0]

    def take(self, frames: np.ndarray, stride: int = 1) -> "Observations":
        """The observations of ``frames`` (int[K], every ``stride``-th frame: at ``fps / stride``)."""
        f = np.asarray(frames, dtype=np.int64)
        return Observations(self.joints2d[f], self.head2d[f], self.fps / stride, self.confidence[f],
                            self.head_confidence[f], self.neck_midpoint)

    @property
    def complete(self) -> bool:
        """Every point observed with full confidence (the tracks need no cleaning)."""
        return bool((self.confidence == 1).all() and (self.head_confidence == 1).all())


def _confidence(conf, pixels: np.ndarray, what: str, names) -> np.ndarray:
    """The confidence array of ``pixels [N, K, 2]``: checked in [0, 1], 0 where pixels are NaN.
    A point whose pixels are not finite though its confidence is positive is an error."""
    finite = np.isfinite(pixels).all(-1)
    if conf is None:
        return finite.astype(np.float64)
    c = np.asarray(conf, dtype=np.float64)
    if c.shape != pixels.shape[:2]:
        raise InputError(f"{what} confidence: expected shape {pixels.shape[:2]}, got {c.shape}")
    bad = np.argwhere(~np.isfinite(c) | (c < 0) | (c > 1))
    if bad.size:
        f, k = (int(i) for i in bad[0])
        name = names[k] if names else str(k)
        raise InputError(f"frame {f}, {what} {name}: confidence {float(c[f, k]):g} is not in [0, 1]")
    bad = np.argwhere(~finite & (c > 0))
    if bad.size:
        f, k = (int(i) for i in bad[0])
        name = names[k] if names else str(k)
        raise InputError(f"frame {f}, {what} {name}: image coordinates are not finite (give confidence 0 "
                         "for a missing point)")
    return np.where(finite, c, 0.0)


@dataclasses.dataclass(frozen=True)
class Interpretation:
    """The result.

    joints3d : float64[frames, 14, 3]  the chosen path's postures (camera frame, m); ``best`` is
                                       the refined answer where the refinement ran
    path : int[frames]                 chosen candidate per frame
    labels : int8[frames, 13]          F=0, R=1, D=2 of the chosen candidates
    cost : float                       the chosen path's cost (float64)
    summary : CandidateSummary         candidates per frame and what each filter removed
    candidates, pair : the candidate set and its transitions ``[frames-1, M, M]``; None where
                                       ``interpret(keep_graph=False)`` built them a window at a time
    """

    joints3d: np.ndarray
    path: np.ndarray
    labels: np.ndarray
    cost: float
    summary: CandidateSummary
    candidates: CandidateSet | None
    pair: np.ndarray | None
    exact: tuple[float, np.ndarray] | None
    astar: AStarResult | None
    head_pose: HeadPose | None
    neck: np.ndarray
    timings: dict
    dt: float
    revised: RevisedAStarResult | None = None   # when SearchSettings.paths / delta is set
    dp_method: str | None = None       # "full", "bounded" or "full+bounded" (per window) when the exact DP ran
    refined: RefineResult | None = None   # the continuous refinement (RefineSettings.enabled)
    pixel_sigma: float = 0.0           # the tracks' noise (px): given, or estimated (pixel_noise)
    pixel_sigma_source: str = "given"  # where pixel_sigma came from: given, the tracks, or the floor
    walker_frame: tuple | None = None  # (up [3], forward [N, 3]) the discrete stage used
    replaced: np.ndarray | None = None  # bool[frames, 14]: points filled in for the discrete stage
    priors: WalkerPriors | None = None  # the walker-frame knowledge's means and tolerances (the refinement's)
    traits: str = "fixed"              # where they came from (``CandidateSettings.traits``)
    first_pass: dict | None = None     # traits "walker": the first pass's priors, cost, answer, "settled" (the
    #                                    traits of each of settle_traits' rounds; None: none ran) and "girdles" (the
    #                                    lengths the second pass's candidates took, ``_girdles``; None: the given)
    root_source: tuple | None = None   # per frame, where the root came from (``root.ROOT_SOURCES``)
    inferred: np.ndarray | None = None  # bool[frames, 14]: joints not observed (confidence 0), inferred

    @property
    def best(self) -> np.ndarray:
        """float64[frames, 14, 3]: the answer, the refined joints where the refinement ran, else
        the chosen path's."""
        return self.refined.joints3d if self.refined is not None else self.joints3d

    @property
    def fitted(self) -> np.ndarray:
        """float64[frames, 14, 3]: the joints the refinement fitted to the points, their girdles the
        points' where it fitted them (``RefineResult.detector_joints3d``), else ``best``: what a
        later pass reads the walker's traits from (``FirstAnswer``)."""
        return fitted_joints(self.refined, self.joints3d)


def interpret(
    obs: Observations,
    body: BodyModel,
    camera: Camera,
    head: HeadModel,
    settings: Settings = Settings(),
    neck: np.ndarray | None = None,
    truth: np.ndarray | None = None,
    progress=None,
    up: np.ndarray | None = None,
    keep_graph: bool = True,
    first_answer: np.ndarray | None = None,
) -> Interpretation:
    """Recover the 3-D gait from one camera's observations.

    The stages: the tracks' noise and gaps (``tracks``), the head pose and the root (from the head,
    the torso or the neighbours, per frame: ``Interpretation.root_source``), the walker's frame
    (``walker_frame``), the candidates and their knowledge, the transitions, the search, and
    the continuous refinement (``settings.refine.enabled``; ``Interpretation.best``).

    ``progress``: a callable told the frames the candidate stage has done, or an object whose
    ``stage(name, total)`` also reports the exact DP and the refinement (``_progress``).
    ``neck`` (float[frames, 3], m) replaces the head-pose estimate of the root when given (an
    oracle, to separate head-pose error from the rest); ``truth`` (float[frames, 14, 3])
    adds the evaluation fields to the candidate set; ``up`` (float[3], camera frame) is a known
    up direction (from the camera's pitch or a floor normal), else estimated.
    ``keep_graph=False``: with the exact DP alone (no A*, no revised A*, no ``truth``) the
    candidates and transitions are built a window at a time as the DP reaches them and are not
    kept (``Interpretation.candidates`` and ``pair`` are None), so memory does not grow with the
    sequence's length; the answer is the same.
    ``first_answer`` (float[frames, 14, 3], camera frame, or a ``FirstAnswer`` of some frames): with
    ``traits="walker"``, a first answer already made under the population's priors (e.g. the pass
    that estimated the lengths), which replaces the first pass.  Else the first pass sees the
    frames ``_passes.first_pass_frames`` picks (``CandidateSettings.first_pass_s``).
    """
    timings = {}
    t0 = time.perf_counter()
    obs = with_model_neck(obs, body)
    (sigma, sigma_source), joints2d, head2d, replaced = _tracks(obs, settings.refine)
    pose, rays, neck, source = _root(joints2d, head2d, ~replaced, obs, body, camera, head, settings.candidates, neck,
                                     up)
    frame = frame_from_head(pose.neck, pose.R, up, window_half(obs.fps))
    if obs.neck_midpoint:           # the head hangs from the model's neck, not the shoulders' midpoint
        settings = dataclasses.replace(settings, refine=dataclasses.replace(settings.refine, head=False))
    timings["head_pose_s"] = time.perf_counter() - t0
    if settings.refine.enabled:                       # its compilation, while the heap is small
        t0 = time.perf_counter()
        compile_ahead(obs.frames, body, camera, obs.fps, settings.refine, head=head,
                      use_head=uses_head(settings.refine, head, obs.head2d, pose.R),
                      progress=progress)
        timings["refine_compile_s"] = time.perf_counter() - t0

    walker = frame if settings.candidates.walking_rules == "walker" and settings.candidates.knowledge is None else None
    dt = 1.0 / obs.fps
    forward = walking_direction(pose)
    stream = not keep_graph and truth is None and settings.search.solver == "dp" and not settings.search.revised
    traits = settings.candidates.traits if walker is not None else "fixed"
    priors = settings.refine.priors if traits == "fixed" else population_priors(settings.refine.priors)
    run = functools.partial(_pass, obs, rays, neck, body, camera, head, settings, forward, walker, dt, truth,
                            progress, stream, sigma, pose, up)
    first_pass = None
    if traits != "walker":
        out = run(priors, timings)
    else:
        # The first pass, under the population's priors, on the middle seconds of the recording
        # (``first_pass_frames``); the walker's own means are read off its answer, and the second
        # pass, on every frame, is held to them.
        if first_answer is not None:
            x1, idx, stride = _first_answer(first_answer, obs)
            cost1 = float("nan")
        else:
            idx, stride = first_pass_frames(obs.frames, obs.fps, settings.candidates.first_pass_s)
            if len(idx) == obs.frames:
                first = run(priors, timings)
            else:
                first = _pass(obs.take(idx, stride), rays[idx], neck[idx], body, camera, head, settings, forward,
                              (walker[0], walker[1][idx]), dt * stride, None if truth is None else truth[idx],
                              progress, stream, sigma, _take(pose, idx), up, priors, timings)
            x1, cost1 = first["fitted"], first["cost"]
        t0 = time.perf_counter()
        knowledge = settings.candidates.knowledge or default_knowledge(rules=settings.candidates.walking_rules)
        y1, priors2, flipped, costs = choose_sides(x1, body, knowledge, settings.refine.priors,
                                                   (walker[0], walker[1][idx]), forward, dt * stride,
                                                   settings.search.stance_weight, obs.fps / stride, up)
        settled = None
        if settings.refine.enabled and settings.candidates.trait_rounds:
            whole = len(idx) == obs.frames and stride == 1
            sub, psub = (obs, pose) if whole else (obs.take(idx, stride), _take(pose, idx))

            def refit(start, pri):
                res = refine_pass(start, sub, body, camera, head, settings, sigma, psub, up, pri)
                return fitted_joints(res, start)

            priors2, settled = settle_traits(y1, priors2, settings.refine.priors, refit, obs.fps / stride, up,
                                             settings.candidates.trait_rounds)
        first_pass = {"priors": priors, "cost": cost1, "joints3d": x1, "frames": idx, "stride": stride,
                      "mirrored": list(flipped), "side_costs": costs, "settled": settled}
        priors = priors2
        first_t = {f"first_pass_{k}": v for k, v in timings.items() if k in PASS_TIMINGS}
        timings["traits_s"] = time.perf_counter() - t0
        girdles = None if first_answer is not None else _girdles(body, first["refined"])
        first_pass["girdles"] = girdles
        out = run(priors, timings, girdles=girdles)
        timings.update(first_t)
    return Interpretation(
        joints3d=out["joints3d"], path=np.asarray(out["path"]), labels=out["labels"], cost=float(out["cost"]),
        summary=out["summary"], candidates=out["cands"], pair=out["pair"], exact=out["exact"], astar=out["astar"],
        head_pose=pose, neck=neck, timings=timings, dt=dt, revised=out["revised"], dp_method=out["dp_method"],
        refined=out["refined"], pixel_sigma=sigma, pixel_sigma_source=sigma_source, walker_frame=frame,
        replaced=replaced, priors=priors, traits=traits, first_pass=first_pass, root_source=source,
        inferred=~(obs.confidence > 0),
    )


def _girdles(body: BodyModel, refined) -> BodyModel | None:
    """The lengths of the girdles a first pass fitted (``RefineSettings.girdles="fit"``), for the
    second pass's candidates (``segment_fit.girdled``); None where it fitted none."""
    lengths = None if refined is None else refined.lengths
    if lengths is None or not lengths.get("girdles_only"):
        return None
    return girdled(body, refined.length_changes)


def _take(pose: HeadPose, idx: np.ndarray) -> HeadPose:
    """``pose`` in the frames ``idx``."""
    return HeadPose(**{f.name: None if getattr(pose, f.name) is None else getattr(pose, f.name)[idx]
                       for f in dataclasses.fields(pose)})


def _first_answer(first_answer, obs: Observations) -> tuple[np.ndarray, np.ndarray, int]:
    """``(joints3d, frames, stride)`` of ``interpret``'s ``first_answer``: a ``FirstAnswer``, or
    an array of every frame."""
    if isinstance(first_answer, FirstAnswer):
        x, idx, stride = (np.asarray(first_answer.joints3d, dtype=np.float64),
                          np.asarray(first_answer.frames, dtype=np.int64), int(first_answer.stride))
    else:
        x, idx, stride = np.asarray(first_answer, dtype=np.float64), np.arange(obs.frames), 1
    if x.shape != (len(idx), len(JOINTS), 3) or (len(idx) and not 0 <= idx.min() <= idx.max() < obs.frames):
        raise InputError(f"first_answer: expected shape [{len(idx)}, {len(JOINTS)}, 3] on frames within "
                         f"[0, {obs.frames}), got {x.shape}")
    return x, idx, stride


def _tracks(obs: Observations, settings: RefineSettings):
    """The tracks' noise (px: given, else ``pixel_noise``) and the 2-D points the discrete stage
    and the root see: missing points and outliers filled in by ``clean_tracks`` (unless every
    point is observed with full confidence), with where that happened.  The head points are
    filled over gaps up to ``HEAD_FILL_S`` only; longer ones stay NaN (the head is posed from the
    points it shows)."""
    sigma, source = track_noise(obs, settings)
    if obs.complete:
        return (sigma, source), obs.joints2d, obs.head2d, np.zeros(obs.confidence.shape, bool)
    joints2d, replaced = clean_tracks(obs.joints2d, obs.confidence, sigma)
    head2d, _ = clean_tracks(obs.head2d, obs.head_confidence, sigma, max(1, round(HEAD_FILL_S * obs.fps)))
    return (sigma, source), joints2d, head2d, replaced


def track_noise(obs: Observations, settings: RefineSettings) -> tuple[float, str]:
    """``(sigma px, where it came from)``: ``settings.pixel_sigma``, else the tracks' own estimate
    (``track_sigma``), floored at ``settings.noise_floor`` of the person's image height."""
    sigma, source = settings.pixel_sigma, "given"
    if sigma is None:
        sigma, source = track_sigma(obs.joints2d, obs.confidence > 0), "estimated from the tracks"
        floor = 0.0 if settings.noise_floor <= 0 else noise_floor_px(
            np.where(obs.confidence[..., None] > 0, obs.joints2d, np.nan),
            np.where(obs.head_confidence[..., None] > 0, obs.head2d, np.nan), settings.noise_floor)
        if floor > sigma:
            sigma, source = floor, (f"the floor, {100 * settings.noise_floor:g} % of the person's image height "
                                    f"(the tracks' own estimate: {sigma:.2f} px)")
    return sigma, source


def _root(joints2d, head2d, observed, obs: Observations, body: BodyModel, camera: Camera, head: HeadModel,
          settings: CandidateSettings, neck: np.ndarray | None, up: np.ndarray | None = None):
    """The head pose, the joints' rays, the root and where each frame's came from.

    The head is posed from the points each frame shows (``estimate_head_pose(partial=True)``;
    with ``obs.neck_midpoint`` without its NCK); the root is its neck (slid to fit the rigid
    torso with ``root="torso"``), else the torso's, else interpolated (``root_track``); ``neck``,
    if given, replaces it.  The pose returned holds, where the head is not seen, the walker's
    frame as R (``head_orientation``) and the root as its neck."""
    if head2d.shape[1] != len(head.names):
        raise InputError(f"head2d has {head2d.shape[1]} points per frame, the head model {len(head.names)}")
    rays = camera.rays(joints2d)
    seen_uv = np.array(head2d, dtype=np.float64)
    if obs.neck_midpoint:
        seen_uv[:, 0] = np.nan
    pose = estimate_head_pose(seen_uv, head, camera, partial=True)
    if neck is None:
        neck, source, torso = root_track(pose.neck, pose.points, len(head.names) - obs.neck_midpoint, rays, observed,
                                         body, slide=settings.root == "torso", depth_only=obs.neck_midpoint,
                                         half=max(1, round(TORSO_SMOOTH_S * obs.fps)))
    else:
        neck, source, torso = np.asarray(neck, dtype=np.float64), ("given",) * obs.frames, None
    seen = pose.seen
    if not seen.all():
        torso = torso_root(rays, body)[1] if torso is None else torso
        R = head_orientation(pose.R, seen, neck, torso, up, window_half(obs.fps))
        t = np.where(seen[:, None], pose.t, neck - np.einsum("nij,j->ni", R, head.points[0]))
        pose = dataclasses.replace(pose, R=R, t=t, neck=np.where(seen[:, None], pose.neck, neck))
    return pose, rays, neck, source

