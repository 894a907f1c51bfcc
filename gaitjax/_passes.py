"""One pass of the discrete stage and the refinement: candidates -> transitions -> search ->
refinement, under one set of walker-frame priors (``interpret`` runs one, or two with
``traits="walker"``).

``_pass`` runs it on the whole graph (``_candidates``, ``_transitions``, ``_search``) or a window
at a time (``_streamed``, ``interpret(keep_graph=False)``).
"""

from __future__ import annotations

import dataclasses
import time

import jax.numpy as jnp
import numpy as np

from ._candidates.candidate_set import CandidateSet, CandidateSummary, build_candidates
from ._candidates.knowledge import default_knowledge, discrete_priors
from ._candidates.transitions import add_stance_cost, fr_rule, k_nearest, path_stance_cost
from ._continuous.refine import refine
from ._memory import Spill
from ._model.body import JOINTS, BodyModel
from ._progress import stage
from ._search.astar import astar, heuristic_slack
from ._search.cost_to_go import cost_to_go, windowed_cost_to_go
from ._search.costs import path_cost_np, to_kernel_layout
from ._search.revised_astar import revised_astar
from ._search.row_minima import row_minima
from ._search.windowed import Cached, spans, windowed_dp
from ._settings import BOUNDED_FROM, PRUNE_FROM, PRUNE_REBUILT_FROM, CandidateSettings, SearchSettings, Settings

#: The timings one pass of the discrete stage and the refinement records (``_pass``).
PASS_TIMINGS = ("candidates_s", "dp_s", "cost_to_go_s", "astar_s", "revised_astar_s", "refine_s")

#: The walker's first pass (``traits="walker"``: the traits, and ``--height``'s lengths) sees the
#: middle ``CandidateSettings.first_pass_s`` seconds of a recording (4 s: three to four strides,
#: which the traits' medians need), at about ``FIRST_PASS_FPS`` frames a second, the rate the
#: knowledge and the smoothness cost were tuned at (``first_pass_frames``): its cost is then
#: bounded, and a long recording pays one pass a frame, not two.  Shorter recordings are seen whole.
FIRST_PASS_FPS = 30.0
#: A recording keeps its own frame rate in the first pass where a stride would leave it fewer
#: frames than this.
FIRST_PASS_MIN_FRAMES = 30


def first_pass_frames(frames: int, fps: float, seconds: float = 4.0) -> tuple[np.ndarray, int]:
    """``(indices int64[K], stride)``: the frames the first pass sees, every ``stride``-th frame
    of the middle ``seconds`` (all of them where the recording is shorter; ``seconds=0``: every
    frame)."""
    if seconds <= 0:
        return np.arange(frames, dtype=np.int64), 1
    stride = max(1, int(round(float(fps) / FIRST_PASS_FPS)))
    if -(-frames // stride) < FIRST_PASS_MIN_FRAMES:
        stride = 1
    k = min(-(-frames // stride), max(FIRST_PASS_MIN_FRAMES, int(round(seconds * fps / stride))))
    span = (k - 1) * stride + 1
    first = (frames - span) // 2
    return np.arange(first, first + span, stride, dtype=np.int64), stride


def _pass(obs, rays, neck, body, camera, head, settings: Settings, forward, walker, dt, truth, progress, stream,
          sigma, pose, up, priors, timings, girdles=None):
    """One pass of the candidates, the search and the refinement under the walker-frame knowledge
    ``priors`` (the refinement's; the discrete stage's are ``discrete_priors`` of them).
    ``girdles``: the lengths the candidates take (a fitted pass's girdles, ``segment_fit.girdled``;
    default ``body``); the refinement is always held to ``body``'s."""
    cand_priors = discrete_priors(priors)
    cbody = body if girdles is None else girdles
    if stream:
        cands = pair = a_res = revised = None
        exact, joints3d, labels, summary, dp_method = _streamed(rays, neck, cbody, settings, forward, walker, dt,
                                                                timings, progress, cand_priors)
        cost, path = exact
    else:
        t0 = time.perf_counter()
        cands = _candidates(rays, neck, cbody, settings.candidates, forward, truth,
                            stage(progress, "candidates", obs.frames), walker, priors=cand_priors)
        pair = _transitions(cands, settings.search)
        timings["candidates_s"] = time.perf_counter() - t0
        exact, a_res, revised, dp_method = _search(cands, pair, dt, settings.search, timings, progress)
        cost, path = exact if exact is not None else (a_res.cost, a_res.path)
        frames = np.arange(obs.frames)
        joints3d, labels, summary = cands.positions[frames, path], cands.labels[frames, path], cands.summary
    refined = None
    if settings.refine.enabled:
        t0 = time.perf_counter()
        refined = refine_pass(joints3d, obs, body, camera, head, settings, sigma, pose, up, priors, progress)
        timings["refine_s"] = time.perf_counter() - t0
    return dict(joints3d=joints3d, path=path, labels=labels, cost=cost, summary=summary, cands=cands, pair=pair,
                exact=exact, astar=a_res, revised=revised, dp_method=dp_method, refined=refined,
                best=refined.joints3d if refined is not None else joints3d, fitted=fitted_joints(refined, joints3d))


def refine_pass(joints3d, obs, body, camera, head, settings: Settings, sigma, pose, up, priors, progress=None):
    """The refinement of a pass from ``joints3d [N, 14, 3]``: ``obs``' points, the head ``pose``,
    the pixel noise ``sigma`` and the walker-frame knowledge ``priors`` (``RefineResult``)."""
    return refine(joints3d, obs.joints2d, body, camera, obs.fps,
                  dataclasses.replace(settings.refine, pixel_sigma=sigma, priors=priors),
                  confidence=obs.confidence, head=head, head2d=obs.head2d,
                  head_confidence=obs.head_confidence, head_R=pose.R, up=up,
                  progress=stage(progress, "refinement", settings.refine.rounds * obs.frames))


def fitted_joints(refined, joints3d) -> np.ndarray:
    """The joints the refinement fitted to the points (``RefineResult.detector_joints3d``: their
    girdles the points', where it fitted them), else its answer, else ``joints3d``: what the walker's
    traits are read from, since the refinement's knowledge sees the fitted joints."""
    if refined is None:
        return joints3d
    return refined.joints3d if refined.detector_joints3d is None else refined.detector_joints3d


def _candidates(rays, neck, body: BodyModel, settings: CandidateSettings, forward, truth, progress,
                walker_frame=None, first_frame: int = 0, priors=None) -> CandidateSet:
    """The candidate set: the tree pruned by ``settings.knowledge`` (or the default knowledge
    for ``settings.walking_rules``, in the walker's frame ``walker_frame`` where it needs one)."""
    knowledge = settings.knowledge
    if knowledge is None:
        knowledge = default_knowledge(rules=settings.walking_rules)
    return build_candidates(rays, neck, body, knowledge, settings.merge_below, truth=truth, chunk=settings.chunk,
                            progress=progress, forward=forward, relax=not settings.strict, walker_frame=walker_frame,
                            first_frame=first_frame, priors=priors)


def _transitions(cands: CandidateSet, settings: SearchSettings) -> np.ndarray:
    """The allowed transitions (the FR rule or the k nearest), with the stance cost where asked for."""
    pair = fr_rule(cands, settings.fr_threshold) if settings.transitions == "fr" else k_nearest(cands, settings.k)
    if settings.stance_weight > 0:
        pair = add_stance_cost(pair, cands, settings.stance_weight)
    return pair


def _search(cands: CandidateSet, pair: np.ndarray, dt: float, settings: SearchSettings, timings: dict,
            progress=None):
    """The searches ``settings`` asks for, on one biframe graph: ``(exact, astar, revised,
    dp_method)``.  The exact DP runs a window at a time (``windowed``) on slices of the graph;
    its cost is re-evaluated in float64 on its path.  Where the DP was pruned, the A* takes the
    DP's cost to go as its heuristic (``astar.togo_tables``).  Otherwise the A* and the revised
    A* share one computation of the row minima, by branch and bound where the DP is bounded
    (``settings.dp``, ``BOUNDED_FROM``), and the chained heuristic (``astar.heuristic_tables``);
    the paper's own h is what ``gaitjax paper`` runs."""
    ab = np.asarray(to_kernel_layout(cands.positions), dtype=np.float64)
    exact = a_res = revised = dp_method = rowmin = togo = None
    if settings.solver in ("dp", "both"):
        t0 = time.perf_counter()

        def build(s, e):
            m = int(cands.counts[s:e].max())
            return ab[s:e, ..., :m], pair[s:e - 1, :m, :m], cands.unary[s:e, :m], None

        if settings.prune and settings.dp != "full" and np.median(cands.counts) >= PRUNE_FROM:
            t1 = time.perf_counter()
            togo = cost_to_go(ab, pair, cands.unary, dt)
            timings["cost_to_go_s"] = time.perf_counter() - t1
        res = windowed_dp(cands.frames, build, dt, length=settings.window, method=settings.dp,
                          bounded_from=BOUNDED_FROM, progress=progress, togo=togo)
        dp_method = res.stats.method
        exact = (path_cost_np(cands.positions, res.path, dt, cands.unary, pair), res.path)
        timings["dp_s"] = time.perf_counter() - t0
    rows = "full" if settings.dp == "full" or (settings.dp == "auto" and cands.counts.max() < BOUNDED_FROM) else "bounded"
    if settings.solver in ("astar", "both"):
        t0 = time.perf_counter()
        if togo is not None:            # the DP's bound: no row minima to compute (``astar.togo_tables``)
            a_res = astar(cands.positions, pair, cands.unary, dt, None, slack=heuristic_slack(1e-9),
                          heuristic="togo", togo=togo)
        else:
            rowmin = row_minima(ab, pair, cands.unary, dt, method=rows)
            a_res = astar(cands.positions, pair, cands.unary, dt, rowmin, slack=heuristic_slack(0.0),
                          heuristic="chain")
        timings["astar_s"] = time.perf_counter() - t0
    if settings.revised:
        t0 = time.perf_counter()
        rowmin = row_minima(ab, pair, cands.unary, dt, method=rows) if rowmin is None else rowmin
        revised = revised_astar(cands.positions, pair, cands.unary, dt, rowmin, settings.paths, settings.delta,
                                heuristic_slack(1e-9), heuristic="chain")
        timings["revised_astar_s"] = time.perf_counter() - t0
    return exact, a_res, revised, dp_method


def _streamed(rays, neck, body: BodyModel, settings: Settings, forward, walker, dt: float, timings: dict,
              progress=None, priors=None):
    """The exact DP with the graph built a window at a time (``interpret(keep_graph=False)``):
    ``(exact (cost, path), joints3d [N, 14, 3], labels [N, 13], CandidateSummary, dp_method)``.
    Pruned by the cost to go, built over the same windows (``windowed_cost_to_go``), where
    ``SearchSettings.prune`` and the candidate counts call for it.  The cost is re-evaluated in
    float64 on the path, as ``_search`` does."""
    n = rays.shape[0]
    joints3d, labels, unary_on_path = np.zeros((n, len(JOINTS), 3)), np.zeros((n, 13), np.int8), np.zeros(n)
    parts, counts, built = {}, {}, [0.0]

    def build(s, e):
        t0 = time.perf_counter()
        wf = None if walker is None else (walker[0], walker[1][s:e])
        c = _candidates(rays[s:e], neck[s:e], body, settings.candidates, forward, None, None, wf, first_frame=s,
                        priors=priors)
        pair = _transitions(c, settings.search)
        if s not in parts:                            # the first build of a window: its new frames
            parts[s] = c.summary.frames(0 if s == 0 else 2, e - s)
            counts[s] = c.counts
        built[0] += time.perf_counter() - t0
        return np.asarray(to_kernel_layout(c.positions), np.float64), pair, c.unary, (c.positions, c.labels, c.unary)

    def take(s, e, extra, p):
        positions, lab, unary = extra
        f = np.arange(e - s)
        joints3d[s:e], labels[s:e], unary_on_path[s:e] = positions[f, p], lab[f, p], unary[f, p]

    t0 = time.perf_counter()
    cached = Cached(build, dtype=np.dtype(jnp.result_type(float)))
    with Spill() as store:
        togo = None
        if settings.search.prune and settings.search.dp != "full":
            # Prune where the last window (built first, and kept) has many candidates a frame.  The
            # bound's two passes build a window again unless all fit ``Cached``'s budget; that pays
            # only from more candidates a frame (``PRUNE_REBUILT_FROM``).
            windows = spans(n, settings.search.window)
            cached(*windows[-1])
            many = np.median(counts[windows[-1][0]])
            if many >= PRUNE_FROM and (cached.fits(n) or many >= PRUNE_REBUILT_FROM):
                togo = windowed_cost_to_go(windows, cached, dt, store, progress=progress)
                timings["cost_to_go_s"] = time.perf_counter() - t0 - built[0]
        if togo is None:
            cached.on = False                         # the DP's pass alone: keep no more windows
        t1, b1 = time.perf_counter(), built[0]
        res = windowed_dp(n, cached, dt, length=settings.search.window, method=settings.search.dp,
                          bounded_from=BOUNDED_FROM, take=take, progress=progress, label="candidates and exact DP",
                          togo=togo)
        cached.clear()
    timings["candidates_s"] = built[0]
    timings["dp_s"] = time.perf_counter() - t1 - (built[0] - b1)
    # The path's transitions are allowed (0), plus the stance cost where it is on.
    moves = path_stance_cost(joints3d, settings.search.stance_weight) if settings.search.stance_weight > 0 else 0.0
    cost = path_cost_np(joints3d[:, None], np.zeros(n, np.int64), dt) + float(unary_on_path.sum() + np.sum(moves))
    summary = CandidateSummary.join([parts[s] for s in sorted(parts)])
    return (cost, res.path), joints3d, labels, summary, res.stats.method
