"""The whole chain: 2-D observations -> head pose and root -> candidates -> transitions -> search.

``interpret`` runs the stages in that order with one ``Settings`` (``_settings``) and returns
an ``Interpretation``: the chosen path's postures, the candidate set and the graph it was
chosen on, and what each search found.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ._candidates.candidate_set import CandidateSet, build_candidates
from ._candidates.knowledge import default_knowledge
from ._candidates.transitions import fr_rule, k_nearest
from ._errors import InputError, NoPathError
from ._model.body import JOINTS, BodyModel, HeadModel
from ._model.camera import Camera
from ._perception.headpose import HeadPose, estimate_head_pose, walking_direction
from ._perception.root import torso_consistent_root
from ._search.astar import AStarResult, astar, heuristic_slack
from ._search.bounded_dp import bounded_dp
from ._search.costs import path_cost_np, to_kernel_layout
from ._search.dp import exact_dp, stage_row_minima
from ._search.revised_astar import RevisedAStarResult, revised_astar
from ._settings import BOUNDED_FROM, CandidateSettings, SearchSettings, Settings


@dataclasses.dataclass(frozen=True)
class Observations:
    """What the camera gives: pixels of the 14 joints and of the head features, per frame.

    joints2d : float[frames, 14, 2]   pixels, joints in ``JOINTS`` order
    head2d : float[frames, P, 2]      pixels, points in ``HeadModel.names`` order
    fps : float                       frames per second
    """

    joints2d: np.ndarray
    head2d: np.ndarray
    fps: float

    def __post_init__(self):
        j = np.asarray(self.joints2d, dtype=np.float64)
        h = np.asarray(self.head2d, dtype=np.float64)
        if j.ndim != 3 or j.shape[1:] != (len(JOINTS), 2):
            raise InputError(f"joints2d: expected shape [frames, {len(JOINTS)}, 2], got {j.shape}")
        if h.ndim != 3 or h.shape[0] != j.shape[0] or h.shape[2] != 2:
            raise InputError(f"head2d: expected shape [{j.shape[0]}, points, 2], got {h.shape}")
        if j.shape[0] < 3:
            raise InputError(f"need at least 3 frames (the cost is an acceleration), got {j.shape[0]}")
        bad = np.argwhere(~np.isfinite(j).all(-1))
        if bad.size:
            f, k = bad[0]
            raise InputError(f"frame {f}, joint {JOINTS[k]}: image coordinates are not finite")
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise InputError(f"fps must be a positive number, got {self.fps}")
        object.__setattr__(self, "joints2d", j)
        object.__setattr__(self, "head2d", h)

    @property
    def frames(self) -> int:
        return self.joints2d.shape[0]


@dataclasses.dataclass(frozen=True)
class Interpretation:
    """The result.

    joints3d : float64[frames, 14, 3]  the chosen path's postures (camera frame, m)
    path : int[frames]                 chosen candidate per frame
    labels : int8[frames, 13]          F=0, R=1, D=2 of the chosen candidates
    cost : float                       the chosen path's cost (float64)
    """

    joints3d: np.ndarray
    path: np.ndarray
    labels: np.ndarray
    cost: float
    candidates: CandidateSet
    pair: np.ndarray
    exact: tuple[float, np.ndarray] | None
    astar: AStarResult | None
    head_pose: HeadPose | None
    neck: np.ndarray
    timings: dict
    dt: float
    revised: RevisedAStarResult | None = None   # when SearchSettings.paths / delta is set
    dp_method: str | None = None       # "full" or "bounded" when the exact DP ran


def interpret(
    obs: Observations,
    body: BodyModel,
    camera: Camera,
    head: HeadModel,
    settings: Settings = Settings(),
    neck: np.ndarray | None = None,
    truth: np.ndarray | None = None,
    progress=None,
) -> Interpretation:
    """Recover the 3-D gait from one camera's observations.

    ``neck`` (float[frames, 3], m) replaces the head-pose estimate of the root when given (an
    oracle, to separate head-pose error from the rest); ``truth`` (float[frames, 14, 3])
    adds the evaluation fields to the candidate set.
    """
    timings = {}
    t0 = time.perf_counter()
    pose, rays, neck = _root(obs, body, camera, head, settings.candidates, neck)
    timings["head_pose_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    cands = _candidates(rays, neck, body, settings.candidates, walking_direction(pose), truth, progress)
    pair = _transitions(cands, settings.search)
    timings["candidates_s"] = time.perf_counter() - t0

    dt = 1.0 / obs.fps
    exact, a_res, revised, dp_method = _search(cands, pair, dt, settings.search, timings)
    cost, path = exact if exact is not None else (a_res.cost, a_res.path)
    frames = np.arange(obs.frames)
    return Interpretation(
        joints3d=cands.positions[frames, path], path=np.asarray(path), labels=cands.labels[frames, path],
        cost=float(cost), candidates=cands, pair=pair, exact=exact, astar=a_res, head_pose=pose,
        neck=neck, timings=timings, dt=dt, revised=revised, dp_method=dp_method,
    )


def _root(obs: Observations, body: BodyModel, camera: Camera, head: HeadModel, settings: CandidateSettings,
          neck: np.ndarray | None):
    """The head pose, the joints' rays and the root: ``neck`` if given, else the head pose's
    neck (slid to fit the rigid torso with ``root="torso"``)."""
    if obs.head2d.shape[1] != len(head.names):
        raise InputError(f"head2d has {obs.head2d.shape[1]} points per frame, the head model {len(head.names)}")
    pose = estimate_head_pose(obs.head2d, head, camera)
    rays = camera.rays(obs.joints2d)
    if neck is None:
        neck = pose.neck
        if settings.root == "torso":
            neck = torso_consistent_root(neck, rays, body)
    return pose, rays, neck


def _candidates(rays, neck, body: BodyModel, settings: CandidateSettings, forward, truth, progress) -> CandidateSet:
    """The candidate set: the tree pruned by ``settings.knowledge`` (or the default knowledge
    for ``settings.walking_rules``)."""
    knowledge = settings.knowledge
    if knowledge is None:
        knowledge = default_knowledge(rules=settings.walking_rules)
    return build_candidates(rays, neck, body, knowledge, settings.merge_below, truth=truth, chunk=settings.chunk,
                            progress=progress, forward=forward, relax=not settings.strict)


def _transitions(cands: CandidateSet, settings: SearchSettings) -> np.ndarray:
    """The allowed transitions: the FR rule or the k nearest."""
    if settings.transitions == "fr":
        return fr_rule(cands, settings.fr_threshold)
    return k_nearest(cands, settings.k)


def _no_path() -> NoPathError:
    return NoPathError("no path through the biframe graph: every path uses a forbidden transition")


def _search(cands: CandidateSet, pair: np.ndarray, dt: float, settings: SearchSettings, timings: dict):
    """The searches ``settings`` asks for, on one biframe graph: ``(exact, astar, revised,
    dp_method)``.  The exact DP's cost is re-evaluated in float64 on its path; the A* and the
    revised A* share one computation of the row minima."""
    ab = np.asarray(to_kernel_layout(cands.positions), dtype=np.float64)
    exact = a_res = revised = dp_method = rowmin = None
    if settings.solver in ("dp", "both"):
        t0 = time.perf_counter()
        bounded = settings.dp == "bounded" or (settings.dp == "auto" and cands.size >= BOUNDED_FROM)
        dp_method = "bounded" if bounded else "full"
        if bounded:
            _, path, _ = bounded_dp(ab, pair, cands.unary, dt)
        else:
            _, path = exact_dp(ab, pair, cands.unary, dt)
        if path is None:
            raise _no_path()
        exact = (path_cost_np(cands.positions, path, dt, cands.unary), path)
        timings["dp_s"] = time.perf_counter() - t0
    if settings.solver in ("astar", "both"):
        t0 = time.perf_counter()
        rowmin = stage_row_minima(ab, pair, cands.unary, dt)
        a_res = astar(cands.positions, pair, cands.unary, dt, rowmin, slack=heuristic_slack(0.0))
        if a_res.path is None:
            raise _no_path()
        timings["astar_s"] = time.perf_counter() - t0
    if settings.revised:
        t0 = time.perf_counter()
        rowmin = stage_row_minima(ab, pair, cands.unary, dt) if rowmin is None else rowmin
        revised = revised_astar(cands.positions, pair, cands.unary, dt, rowmin, settings.paths, settings.delta,
                                heuristic_slack(1e-9))
        timings["revised_astar_s"] = time.perf_counter() - t0
    return exact, a_res, revised, dp_method
