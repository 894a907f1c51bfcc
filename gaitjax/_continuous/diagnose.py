"""Why a refinement stopped, which residuals its objective is made of, which frames it trusts
less (``RefineResult.stop``).

Each window's solve reports how it ended (optimistix's result, its steps, the accepted ones, the
steps rejected since the last accepted one, and the objective at the step it would have tried
next) and its objective split by residual group and frame (``refine_problem.solve``'s
``stats``).  ``window_stop`` turns that into a reason:

- ``converged``: the solve met its tolerance;
- ``settled``: it ran out of steps, but the step it would have tried next changes the objective
  by less than the tolerance (a share of it) and moves no joint by more than ``SETTLED_M``: the
  answer is where the solve would have stopped, and counts as converged (an optimistix stop needs
  the unknowns' step within the tolerance too, and a slow drift along a flat direction, e.g. a
  padding frame's or the floor level's, can hold that off to the last step);
- ``max_steps``: it ran out of steps while still descending; ``detail`` says by how much the
  objective fell per accepted step and how much the next step would have lowered it (shares of
  it);
- ``stalled``: it ran out of steps with its last ``STALLED_AFTER`` or more steps rejected (the
  damping grew without finding a lower objective: a kink, e.g. a Huber or hinge corner, or a
  problem too stiff for float32);
- ``failed``: the solve broke down (non-finite, or an objective above the start): the window
  kept its start.

``combine`` reports the worst window of the last round, the objective's shares by group (the
dominant one named), and the frames whose share of the objective is over ``FRAME_SHARE`` times
a fair one (1 / frames) or whose observed points lie beyond ``REPROJECTION_SIGMAS`` sigmas (RMS),
worst first, at most ``MAX_FRAMES``: the frames the answer trusts less.
"""

from __future__ import annotations

import numpy as np

from .refine_problem import FRAME_GROUPS

#: Groups of the objective, in ``shares`` order: the per-frame ones, the accelerations and the
#: level's steps (per triple), and the lengths' prior (per global).
GROUPS = FRAME_GROUPS + ("accelerations", "level_steps", "length_prior")
#: Steps rejected at the end from which a solve out of steps counts as stalled.
STALLED_AFTER = 5
#: A frame is less trusted when its share of the objective is over this many fair shares...
FRAME_SHARE = 4.0
#: ...or its observed points' reprojection RMS over this many sigmas.
REPROJECTION_SIGMAS = 3.0
MAX_FRAMES = 10
#: The largest joint move (m) of the next step for a solve out of steps to count as settled.
SETTLED_M = 1e-4
_ORDER = {"converged": 0, "settled": 1, "max_steps": 2, "stalled": 3, "failed": 4}
#: The reasons that count as converged.
CONVERGED = ("converged", "settled")


def window_stop(converged: bool, failed: bool, steps: int, max_steps: int, stats: dict, o0: float, o1: float,
                start: int, stop: int, tol: float = 0.0) -> dict:
    """The stop of one window ``[start, stop)`` whose objective went from ``o0`` to ``o1``:
    ``reason``, a one-line ``detail``, ``mean_step_decrease`` (the objective's fall per accepted
    step, a share of ``o1``), ``next_step_decrease`` (the fall the next step would have given, a
    share of ``o1``; 0 if it would not have lowered it) and ``next_joint_step_mm``; ``tol``: the
    solve's relative tolerance (``settled`` needs the next step's change of the objective within
    it)."""
    since, accepted = int(stats["since_accepted"]), int(stats["accepted"])
    nxt = float(stats["next_objective"])
    move = float(stats.get("next_joint_step", np.inf))
    fall = (o1 - nxt) / o1 if o1 > 0 and np.isfinite(nxt) else 0.0
    change = abs(fall) if np.isfinite(nxt) else np.inf
    mean = (o0 - o1) / max(accepted, 1) / o1 if o1 > 0 else 0.0
    ran = f"{steps} of {max_steps} steps ({accepted} accepted)"
    if failed:
        reason, detail = "failed", "the solve broke down (non-finite or above its start); the window kept its start"
    elif converged:
        reason, detail = "converged", f"converged in {steps} steps"
    elif steps >= max_steps and change <= tol and move <= SETTLED_M:
        reason = "settled"
        detail = (f"{ran}; settled: the next step would change the objective by {100 * change:.2g} % and move "
                  f"no joint by more than {1e3 * move:.2g} mm")
    elif since >= STALLED_AFTER:
        reason, detail = "stalled", f"{ran}, the last {since} rejected"
    elif steps >= max_steps:
        reason = "max_steps"
        detail = (f"{ran}, the objective falling by {100 * mean:.2g} % a step, "
                  + (f"the next by {100 * fall:.2g} %" if fall > 0 else "the next step tried would not lower it"))
    else:
        reason, detail = "failed", f"the solve stopped after {steps} steps without converging"
    return {"reason": reason, "detail": detail, "steps": int(steps), "accepted": accepted, "rejected_at_end": since,
            "mean_step_decrease": float(max(mean, 0.0)), "next_step_decrease": float(max(fall, 0.0)),
            "next_joint_step_mm": float(1e3 * move) if np.isfinite(move) else None,
            "window": [int(start), int(stop)]}


def frame_objective(stats: dict, live: int) -> tuple[np.ndarray, np.ndarray]:
    """``(by_group [len(GROUPS)], per_frame [live])`` halves of squared residuals of a window's
    answer; each triple's rows counted at its middle frame."""
    fo = np.asarray(stats["frame_objective"], dtype=np.float64)[:live]          # [live, len(FRAME_GROUPS)]
    to = np.asarray(stats["triple_objective"], dtype=np.float64)[:max(live - 2, 0)]    # [live-2, 2]
    go = float(stats["global_objective"])
    by_group = np.concatenate([fo.sum(0), to.sum(0), [go]])
    per_frame = fo.sum(1)
    per_frame[1:live - 1] += to.sum(1)
    return by_group, per_frame


def combine(stops: list, by_group: np.ndarray, per_frame: np.ndarray, repro_sigma: np.ndarray) -> dict:
    """The ``stop`` block of ``RefineResult``: the worst window's reason (``stops``: the last
    round's ``window_stop``), the objective's ``shares`` by group (``by_group``, summed over its
    windows) and ``least_trusted_frames`` (``per_frame [N]`` objective, ``repro_sigma [N]`` the
    observed points' reprojection RMS in sigmas, NaN where none is observed)."""
    worst = max(stops, key=lambda s: _ORDER[s["reason"]])
    total = float(by_group.sum())
    shares = {g: (float(v / total) if total > 0 else 0.0) for g, v in zip(GROUPS, by_group)}
    n = len(per_frame)
    fair = per_frame.sum() / max(n, 1)
    share = per_frame / max(per_frame.sum(), 1e-300)
    flagged = np.flatnonzero((per_frame > FRAME_SHARE * fair) | (np.nan_to_num(repro_sigma) > REPROJECTION_SIGMAS))
    flagged = flagged[np.argsort(-per_frame[flagged], kind="stable")][:MAX_FRAMES]
    out = {"converged": worst["reason"] in CONVERGED, "reason": worst["reason"],
           "detail": worst["detail"] + (f" (frames {worst['window'][0]}-{worst['window'][1] - 1})" if len(stops) > 1
                                        else ""),
           "steps": sum(s["steps"] for s in stops), "rejected_at_end": worst["rejected_at_end"],
           "mean_step_decrease": worst["mean_step_decrease"], "next_step_decrease": worst["next_step_decrease"],
           "dominant": max(shares, key=shares.get), "shares": shares,
           "least_trusted_frames": [{"frame": int(f), "objective_share": float(share[f]),
                                     "reprojection_sigma": (None if not np.isfinite(repro_sigma[f])
                                                            else float(repro_sigma[f]))} for f in flagged]}
    return out
