"""Continuous refinement as MAP estimation over the whole sequence (docs/design.md, "Refinement").

The discrete search picks, per frame, one posture among candidates that lie exactly on the
noisy rays with exactly the stated segment lengths.  Refinement starts from that path and moves
every joint in 3-D (and turns each frame's head pose a little) to minimise a sum of squared
residuals, each in units of its tolerance (``refine_problem``):

- **reprojection** of the 14 joints and of the head's feature points, in units of the pixel noise
  ``sigma`` (given, or estimated from the tracks: ``pixel_noise``), each weighted by its
  confidence (0 = missing: the fit fills the gap) and robustified: beyond ``huber`` sigmas a
  residual counts linearly, so an outlier cannot pull;
- the **segment lengths**: the 13 bones and the pelvis width (``bone_sigma``), NCK-PEL and
  RSH-LSH; not the torso's diagonals, which real torsos bend;
- each joint's **acceleration** ``(x[n+2] - 2 x[n+1] + x[n]) / dt^2`` against ``ACCEL_SIGMA``, the
  tolerances measured on real walking, scaled with the walking speed.  At 30 fps, 25 mm of
  position noise is ~55 m/s^2 of acceleration noise, more than a limb's true acceleration; this
  is what averages it out;
- the **knowledge in the walker's own frame** (``walker_priors``: limbs in the sagittal plane,
  upright torso, square girdles), in a frame estimated from the sequence (``walker_frame``) and
  re-estimated from the refined pelvis track after each of ``rounds`` rounds.  Its tolerances are
  widened by ``max(1, temper_px / sigma)``: on precise 2-D points the points win;
- the **floor** under the stance foot (``floor``): the lower ankle's height along ``up`` against
  the floor's level within ``floor_sigma`` (widened like the knowledge).  The level is an unknown
  of every frame, held from one frame to the next within ``LEVEL_SIGMA`` (so a slope may drift
  it, a flip cannot jump it), and starts at the window's median.  On the CMU walks the lower
  ankle stays within 5-8 mm (sd) of one level; head-on, where the data hardly see a limb's depth,
  a stance ankle's depth moves its height by about a fifth of that depth.

- the **joint limits** (``_model.joint_limits``): knees and elbows between 10 degrees of
  hyperextension and 155 / 150 degrees of flexion, hips within -30..120 degrees of flexion and
  -30..45 of abduction, measured as the discrete stage measures them; zero inside, the excess
  beyond in units of ``limit_sigma_deg``, so they never move a possible posture;
- with ``fit_lengths``, the **segment lengths** are unknowns too, one set for the sequence held
  to the given ones (or a detector's, ``detector_format``) within a few cm (``segment_fit``);
  with ``girdles="fit"`` (off by default) the girdles' alone, the answer then moved back to
  the given widths (``segment_fit.anatomical``).

Noise-free this is a fixed point of the truth to a few mm; at sigma = 5 px on the CMU walks it
takes the discrete path's 400-500 mm to 35-50 mm (docs/design.md, "Accuracy").

Solver
------
optimistix Levenberg-Marquardt whose damped steps are solved exactly by ``TimeBandedNormal``:
the residuals couple at most three consecutive frames, so the normal equations are
block-pentadiagonal (``O(N P^3)`` per step).  Long sequences are refined in overlapping windows
of ``window`` frames, blended over their ``overlap``; windows are padded to a multiple of 64
frames so that they share compilations.  The answer is kept if its objective is not above the
start's (it never is, except on a failed solve, which ``strict`` makes an error).  Why a
solve stopped, the residual groups' shares of the objective and the frames it trusts less are
``RefineResult.stop`` (``diagnose``).  The solves are
compiled ahead of time, one program per padded size (``_program``); without a persistent
compilation cache ``compile_ahead`` compiles them before a run's search, where XLA's compilation
(about 570 MiB) meets a small heap.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings

import jax
import numpy as np
import optimistix as optx

from .. import _compiled, _memory, _progress
from .._errors import InputError, RefineError, Result
from .._model.body import JOINT_INDEX, JOINTS, SEG_A, SEG_B, SEGMENT_NAMES, BodyModel, HeadModel
from .._model.camera import Camera
from .._model.detector_offsets import prior_lengths
from .._model.walker_priors import knowledge_held
from .._perception.tracks import track_sigma
from .._perception.walker_frame import frame_from_posture, window_half
from .._settings import RefineSettings, check_number
from . import diagnose, segment_fit
from .refine_problem import HELD, LEVEL, N_JOINTS, Problem, joints_of, solve, stance_height
from .windows import blend, windows  # noqa: F401  (blend: also refine's, as before)

#: Acceleration tolerance per joint (m/s^2, per axis), ``JOINTS`` order.  On the three CMU walks
#: at 30 fps the joints' RMS acceleration is 3-15 m/s^2 (norm) at 1.0-1.1 m/s and about twice that
#: at 1.8 m/s; these are about the per-axis RMS at 1.1 m/s, rounded up.
ACCEL_SIGMA = np.array([4, 4, 4, 4, 4, 6, 6, 3, 3, 3, 8, 8, 12, 12], dtype=np.float64)
#: The walking speed (m/s) ``ACCEL_SIGMA`` holds at; with ``speed_scaled`` they scale with
#: speed / this, clipped to [0.8, 2].
ACCEL_REFERENCE_SPEED = 1.1
#: Windows are padded to a multiple of this many frames (one compilation per multiple).
PAD_TO = 64
#: Tolerance (m) of the floor's level from one frame to the next (``floor``): it may drift by a
#: slope, never jump.
LEVEL_SIGMA = 0.002
#: A frame is unreliable when more than this share of its observed points lie beyond 3 sigma.
UNRELIABLE_SHARE = 0.5


@dataclasses.dataclass(frozen=True)
class RefineResult:
    """Outcome of ``refine``.

    joints3d : float64[N, 14, 3]      refined joints (camera frame, m), at the given girdles
    sigma_px : float                  the pixel noise the fit used (given or estimated)
    up : float64[3]; forward : float64[N, 3]   the walker frame after the last round
    objective_before, objective_after : float  half the sum of squared residuals at the start
                                      and at the answer, in the last round's problem
    iterations : int                  Levenberg-Marquardt steps, all rounds and windows
    converged : bool                  every solve of the last round reported success
    unreliable_frames : list[int]     frames where most observed points lie beyond 3 sigma
    max_length_residual_mm : float    worst |AB| - L of the held segments
    reprojection_rms_px : float       RMS reprojection error of the observed joints
    stop : dict                       why the last round stopped, by what its objective is made
                                      of, the frames it trusts less (``diagnose.combine``)
    lengths : dict | None             with ``fit_lengths`` or ``girdles="fit"``: the fitted
                                      lengths and their changes (``segment_fit.report``; the
                                      latter with ``girdles_only``); the held segments'
                                      residuals and the reprojection are then of the fitted
                                      joints
    knowledge : dict                  where the walking knowledge did not hold in the answer:
                                      ``walker_priors.knowledge_held`` of the settings' priors
                                      (their own tolerances, not widened), in the walker frame
                                      of the answer
    detector_joints3d : float64[N, 14, 3] | None   with ``girdles="fit"`` alone: the fitted
                                      joints, whose shoulders and hips are the points' (joints3d
                                      moves them to the given widths, ``segment_fit.anatomical``)
    result : Result                   ``successful``, or ``not_converged`` (what ``strict`` raises
                                      ``RefineError`` for)
    """

    joints3d: np.ndarray
    sigma_px: float
    up: np.ndarray
    forward: np.ndarray
    objective_before: float
    objective_after: float
    iterations: int
    converged: bool
    unreliable_frames: list
    max_length_residual_mm: float
    reprojection_rms_px: float
    stop: dict = dataclasses.field(default_factory=dict)
    lengths: dict | None = None
    knowledge: dict = dataclasses.field(default_factory=dict)
    detector_joints3d: np.ndarray | None = None

    @property
    def length_changes(self) -> np.ndarray | None:
        """float64[G]: the fitted change of each ``segment_fit.GROUP_NAMES`` group (m), None
        where no length was fitted."""
        if self.lengths is None:
            return None
        return np.array([self.lengths["length_change_mm"][n] for n in segment_fit.GROUP_NAMES]) / 1000.0

    @property
    def result(self) -> Result:
        return Result.successful if self.converged else Result.not_converged

    def summary(self) -> dict:
        """The JSON ``refine`` block."""
        return {"sigma_px": self.sigma_px, "up": [float(v) for v in self.up],
                "objective_before": self.objective_before, "objective_after": self.objective_after,
                "iterations": self.iterations, "converged": self.converged,
                "unreliable_frames": list(self.unreliable_frames),
                "max_length_residual_mm": self.max_length_residual_mm,
                "reprojection_rms_px": self.reprojection_rms_px, "stop": self.stop, "knowledge": self.knowledge,
                **({"lengths": self.lengths} if self.lengths is not None else {})}


def _walking_speed(x: np.ndarray, fps: float) -> float:
    pel = x[:, JOINT_INDEX["PEL"]]
    return float(np.linalg.norm(pel[-1] - pel[0]) / max((len(pel) - 1) / fps, 1e-9))


def _check(x0, uv, conf, fps):
    if x0.ndim != 3 or x0.shape[1:] != (N_JOINTS, 3):
        raise InputError(f"refine: joints3d must have shape [frames, {N_JOINTS}, 3], got {x0.shape}")
    if uv.shape != x0.shape[:2] + (2,):
        raise InputError(f"refine: joints2d must have shape {x0.shape[:2] + (2,)}, got {uv.shape}")
    if x0.shape[0] < 3:
        raise InputError(f"refine: need at least 3 frames, got {x0.shape[0]}")
    if not np.isfinite(x0).all():
        raise InputError("refine: joints3d must be finite")
    if np.any(x0[..., 2] <= 0):
        f, j = np.argwhere(x0[..., 2] <= 0)[0]
        raise InputError(f"refine: frame {f}, joint {JOINTS[j]} is behind the camera")
    if conf.shape != uv.shape[:2] or not np.isfinite(conf).all() or (conf < 0).any() or (conf > 1).any():
        raise InputError(f"refine: confidence must be numbers in [0, 1] of shape {uv.shape[:2]}")
    check_number("fps", fps, positive=True)


@dataclasses.dataclass(frozen=True)
class _Data:
    """The observations of a refinement, ready for ``_problem`` (NaN-free, weights 0 where missing)."""

    uv: np.ndarray
    weight: np.ndarray
    head_uv: np.ndarray
    head_weight: np.ndarray
    head_points: np.ndarray
    head_R: np.ndarray


def _data(uv, conf, head, head2d, head_conf, head_R, use_head: bool) -> _Data:
    n = uv.shape[0]
    weight = np.where(np.isfinite(uv).all(-1), conf, 0.0)
    if use_head:
        huv = np.asarray(head2d, dtype=np.float64)[:, 1:]
        hc = np.ones(huv.shape[:2]) if head_conf is None else np.asarray(head_conf, np.float64)[:, 1:]
        hw = np.where(np.isfinite(huv).all(-1), hc, 0.0)
        hp, hR = head.points[1:] - head.points[0], np.asarray(head_R, dtype=np.float64)
    else:
        huv, hw, hp, hR = np.zeros((n, 1, 2)), np.zeros((n, 1)), np.zeros((1, 3)), np.broadcast_to(np.eye(3), (n, 3, 3))
    return _Data(np.nan_to_num(uv), weight, np.nan_to_num(huv), hw, hp, hR)


def _problem(a: int, b: int, size: int, d: _Data, body: BodyModel, camera: Camera, fps: float, sigma: float,
             up, forward, speed: float, y0, s: RefineSettings, prior: segment_fit.LengthPrior | None = None) -> Problem:
    """The problem of window ``[a, b)``, padded to ``size`` frames (``y0``: the joints' part of
    its start); ``prior``: the lengths' (default: ``_length_prior``)."""
    prior = prior or _length_prior(body, s)
    names = [SEGMENT_NAMES[i] for i in HELD]
    sig = np.full(len(HELD), s.bone_sigma)
    sig[names.index("NCK-PEL")] = s.neck_pelvis_sigma
    sig[names.index("RSH-LSH")] = s.shoulder_sigma
    temper = max(1.0, s.temper_px / sigma)
    scale = s.accel_scale * (float(np.clip(speed / ACCEL_REFERENCE_SPEED, 0.8, 2.0)) if s.speed_scaled else 1.0)
    pad = size - (b - a)

    def win(x, fill=0.0):
        x = np.asarray(x[a:b], dtype=np.float64)
        return np.concatenate([x, np.full((pad,) + x.shape[1:], fill)], 0) if pad else x

    f = _compiled.on_device
    hR = win(d.head_R) if not pad else np.concatenate([d.head_R[a:b], np.broadcast_to(np.eye(3), (pad, 3, 3))], 0)
    return Problem(
        uv=f(win(d.uv)), weight=f(win(d.weight)), head_uv=f(win(d.head_uv)), head_weight=f(win(d.head_weight)),
        head_points=f(d.head_points), head_R=f(hR), intrinsics=f(camera.as_array()),
        lengths=f(np.asarray(body.lengths)[HELD]), length_sigma=f(sig), sigma=f(sigma), huber=f(s.huber),
        dt=f(1.0 / fps), accel_sigma=f(ACCEL_SIGMA * scale * temper), up=f(up),
        forward=f(win(forward, 0.0) if not pad else np.concatenate([forward[a:b], np.repeat(forward[b - 1:b], pad, 0)], 0)),
        knowledge_on=f(1.0 if s.knowledge else 0.0), live=f(np.r_[np.ones(b - a), np.zeros(pad)]),
        anchor=f(y0), priors=f(s.priors.widened(temper).as_array()),
        floor_weight=f(1.0 / (s.floor_sigma * temper) if s.floor and s.knowledge else 0.0),
        level_weight=f(1.0 / LEVEL_SIGMA), limits=f(s.joint_limits.as_array()),
        limit_sigma=f(np.radians(s.limit_sigma_deg)), limits_on=f(1.0 if s.limits else 0.0),
        length_groups=f(segment_fit.group_matrix()), **dict(zip(("length_rows", "length_prior", "length_tol"),
                                                               map(f, prior.rows()))),
        length_centre=f(prior.centre), length_bound=f(prior.bound))


def _fits(s: RefineSettings) -> bool:
    """Whether some lengths are unknowns of the fit: ``fit_lengths``, or the girdles."""
    return bool(s.fit_lengths or s.girdles == "fit")


def _girdles_only(s: RefineSettings) -> bool:
    """Whether the fit's lengths are the girdles alone (the answer then moved back to the given
    widths, ``segment_fit.anatomical``)."""
    return bool(s.girdles == "fit" and not s.fit_lengths)


def _length_prior(body: BodyModel, s: RefineSettings) -> segment_fit.LengthPrior:
    """The lengths' prior: the given lengths plus ``s.detector_format``'s offsets, within the
    groups' tolerances (the girdles' alone with ``girdles="fit"``)."""
    return segment_fit.length_prior(body, s, prior_lengths(body, s.detector_format), _girdles_only(s))


def _start(x, level, use_head: bool, size: int, delta=None):
    """The unknowns a window starts from: its joints ``x [n, 14, 3]`` and floor level ``[n, 1]``
    (and a zero head rotation) padded to ``size`` frames with the last; ``(y0, delta)`` when the
    lengths are fitted."""
    n = x.shape[0]
    y0 = np.concatenate([x.reshape(n, -1), level, np.zeros((n, 3 if use_head else 0))], -1)
    y0 = np.concatenate([y0, np.repeat(y0[-1:], size - n, 0)], 0)
    return y0 if delta is None else (y0, np.asarray(delta, dtype=np.float64))


def _args(y0, p: Problem, s: RefineSettings) -> tuple:
    """The compiled solve's arguments."""
    dt = p.uv.dtype
    y = tuple(_compiled.on_device(v, dt) for v in y0) if isinstance(y0, tuple) else _compiled.on_device(y0, dt)
    return y, p, int(s.max_steps), float(s.tol)


#: The refinement's compiled programs, by ``_key``: ``solve`` compiled ahead of time, so that
#: ``compile_ahead`` can compile what a run will need before the search.
_PROGRAMS: dict = {}


def _key(y0, p: Problem, max_steps: int, tol: float) -> tuple:
    """What a compiled ``solve`` is specific to: every array's shape and dtype, and the statics."""
    leaves = jax.tree_util.tree_leaves((y0, p))
    return tuple((x.shape, str(x.dtype)) for x in leaves) + (max_steps, tol)


def _flat_solve(y0, leaves, *, tree, max_steps: int, tol: float):
    """``solve`` of the problem whose leaves are ``leaves`` (``tree``: its structure), with the
    solver's result as a flag (True: converged): arrays in and out, which ``_compiled`` stores."""
    y, result, steps, o0, o1, stats = solve.__wrapped__(y0, jax.tree_util.tree_unflatten(tree, leaves), max_steps, tol)
    return y, result == optx.RESULTS.successful, steps, o0, o1, stats


def _program(args):
    """``solve`` compiled for ``args = (y0, problem, max_steps, tol)`` on first use (from the
    store of ``_compiled`` while the persistent cache is on): a callable of the same arguments
    returning ``(y, converged, steps, objective at y0, at y, stats)``."""
    key = _key(*args)
    if key not in _PROGRAMS:
        y0, p, max_steps, tol = args
        leaves, tree = jax.tree_util.tree_flatten(p)
        compiled = _compiled.program("refine-solve", functools.partial(_flat_solve, tree=tree, max_steps=max_steps,
                                                                      tol=tol),
                                     (y0, leaves), statics=(str(tree), max_steps, tol))
        _PROGRAMS[key] = lambda y0, p, *_: compiled(y0, jax.tree_util.tree_leaves(p))
        _memory.release()
    return _PROGRAMS[key]


def compile_ahead(frames: int, body: BodyModel, camera: Camera, fps: float, settings: RefineSettings | None = None,
                  *, head: HeadModel | None = None, use_head: bool = False, progress=None) -> int:
    """Compile now what ``refine`` of ``frames`` frames will run, one program per padded window
    size, unless JAX keeps a persistent compilation cache.  Returns how many programs it compiled
    (0 for those compiled before).

    XLA's compilation of the refinement takes about 570 MiB (``benchmarks/RESULTS.md``, "Memory
    of long runs"), whatever the length.  ``interpret`` calls this before the search, while the
    heap is small, rather than after it, on a heap that holds the DP's leftovers.  With the
    persistent cache (the CLI's default) the refinement loads its programs from it, and loading
    them here instead would hold 60-80 MiB more through the search, so this does nothing.  Only
    the arrays' shapes matter, so the data are zeros.  ``use_head`` as ``refine`` decides it
    (``settings.head``, and a head model, its points and its pose).  ``progress``: the
    ``_progress`` protocol; stage "refinement's compilation" counts the programs (no stage when
    there are none to compile).
    """
    if _persistent_cache():
        return 0
    s = settings or RefineSettings()
    n_head = len(head.points) if use_head else 0
    uv = np.zeros((frames, N_JOINTS, 2))
    d = _data(uv, np.zeros(uv.shape[:2]), head, np.zeros((frames, n_head, 2)), None,
              np.broadcast_to(np.eye(3), (frames, 3, 3)), use_head)
    up, forward = np.array([0.0, -1.0, 0.0]), np.tile([0.0, 0.0, -1.0], (frames, 1))
    first = {}                                       # a window of each padded size
    for a, b in windows(frames, s.window, s.overlap):
        first.setdefault(-(-(b - a) // PAD_TO) * PAD_TO, (a, b))
    missing = []
    prior = _length_prior(body, s)
    for size, (a, b) in first.items():
        y0 = _start(np.zeros((b - a, N_JOINTS, 3)), np.zeros((b - a, 1)), use_head, size,
                    prior.mean if _fits(s) else None)
        p = _problem(a, b, size, d, body, camera, fps, 1.0, up, forward, ACCEL_REFERENCE_SPEED,
                     y0[0] if _fits(s) else y0, s, prior)
        args = _args(y0, p, s)
        if _key(*args) not in _PROGRAMS:
            missing.append(args)
    tick = _progress.stage(progress, "refinement's compilation", len(missing)) if missing else None
    for args in missing:
        _program(args)
        if tick is not None:
            tick(1)
    return len(missing)


def uses_head(settings: RefineSettings, head, head2d, head_R) -> bool:
    """Whether ``refine`` fits the head: ``settings.head``, and a head model, its points and its
    pose (``compile_ahead`` must be told the same)."""
    return bool(settings.head and head is not None and head2d is not None and head_R is not None)


def _persistent_cache() -> bool:
    """Whether JAX writes compiled programs to a persistent cache (the CLI turns it on)."""
    return bool(jax.config.jax_enable_compilation_cache and jax.config.jax_compilation_cache_dir)


def _solve_windows(x, d: _Data, body, camera, fps, sigma, up, forward, s: RefineSettings, use_head: bool,
                   prior: segment_fit.LengthPrior, delta=None, progress=None):
    """One round: every window solved from ``x`` (and the lengths' changes ``delta [G]`` with
    ``fit_lengths``); ``(x, delta, steps, converged, objectives, diagnosis)``.  ``progress(n)``:
    called after each window with the frames it took the round to."""
    n = x.shape[0]
    speed = _walking_speed(x, fps)
    parts, deltas, steps, ok, obj = [], [], 0, True, (0.0, 0.0)
    stops, by_group, per_frame = [], np.zeros(len(diagnose.GROUPS)), np.zeros(n)
    for a, b in windows(n, s.window, s.overlap):
        size = -(-(b - a) // PAD_TO) * PAD_TO
        level = np.full((b - a, 1), np.median(stance_height(x[a:b], up)))
        y0 = _start(x[a:b], level, use_head, size, delta if _fits(s) else None)
        p = _problem(a, b, size, d, body, camera, fps, sigma, up, forward, speed,
                     y0[0] if _fits(s) else y0, s, prior)
        args = _args(y0, p, s)
        u, result, k, o0, o1, stats = _program(args)(*args)
        o0, o1 = float(o0), float(o1)
        y, dw = (u[0], np.asarray(u[1], dtype=np.float64)) if _fits(s) else (u, None)
        xw = np.asarray(joints_of(y), dtype=np.float64)[: b - a]
        stats = jax.tree_util.tree_map(np.asarray, stats)
        _memory.release()
        failed = not (np.isfinite(o1) and o1 <= o0 and np.isfinite(xw).all()
                      and (dw is None or np.isfinite(dw).all()))
        if failed:
            xw, o1, dw = x[a:b], o0, (None if dw is None else np.asarray(delta, dtype=np.float64))
        parts.append((a, b, xw))
        if dw is not None:
            deltas.append((b - a, dw))
        if progress is not None:
            progress(b - max(a, parts[-2][1] if len(parts) > 1 else 0))
        steps += int(k)
        stops.append(diagnose.window_stop(bool(result), failed, int(k), int(s.max_steps), stats, o0, o1, a, b,
                                          tol=float(s.tol)))
        ok &= stops[-1]["reason"] in diagnose.CONVERGED
        obj = (o0, o1)
        g, f = diagnose.frame_objective(stats, b - a)
        by_group += g
        per_frame[a:b] = np.maximum(per_frame[a:b], f)
    delta = segment_fit.combine(deltas) if deltas else None
    return blend(parts, n, s.overlap), delta, steps, ok, obj, (stops, by_group, per_frame)


def refine(joints3d, joints2d, body: BodyModel, camera: Camera, fps: float, settings: RefineSettings | None = None,
           *, confidence=None, head: HeadModel | None = None, head2d=None, head_confidence=None, head_R=None,
           up=None, progress=None, **overrides) -> RefineResult:
    """MAP refinement of a discrete path (see the module docstring).

    Parameters
    ----------
    joints3d : float[N, 14, 3]       the discrete answer (camera frame, m), e.g. ``Interpretation.joints3d``
    joints2d : float[N, 14, 2]       the observed joint pixels (NaN where missing)
    body : BodyModel;  camera : Camera;  fps : float
    settings : RefineSettings, or its fields as keywords (``refine(..., pixel_sigma=2.0)``)
    confidence : float[N, 14] in [0, 1], optional   per-point weight (default 1; 0 = missing)
    head, head2d [N, P, 2], head_confidence [N, P], head_R [N, 3, 3] : the head model, its observed
        points (``head.names`` order, point 0 the neck) and the head pose to start from (e.g.
        ``Interpretation.head_pose.R``); without them the head is left out of the fit
    up : float[3], optional          a known up direction (camera frame), e.g. from the camera's
        pitch; else estimated each round (``walker_frame``)
    progress : callable(n), optional  called as the windows are solved, with the frames done
        since its last call (``rounds * N`` in all)

    Returns
    -------
    RefineResult

    Raises
    ------
    InputError     shapes that do not match, non-finite joints, joints behind the camera, a
                   confidence outside [0, 1], bad settings
    RefineError    with ``strict``, when a solve does not converge

    Examples
    --------
    >>> res = refine(interp.joints3d, obs.joints2d, body, camera, obs.fps)   # doctest: +SKIP
    >>> res.objective_after <= res.objective_before                         # doctest: +SKIP
    True
    """
    s = dataclasses.replace(settings or RefineSettings(), **overrides) if overrides else (settings or RefineSettings())
    x = np.asarray(joints3d, dtype=np.float64)
    uv = np.asarray(joints2d, dtype=np.float64)
    conf = np.ones(uv.shape[:2]) if confidence is None else np.asarray(confidence, dtype=np.float64)
    _check(x, uv, conf, fps)
    use_head = uses_head(s, head, head2d, head_R)
    d = _data(uv, conf, head, head2d, head_confidence, head_R, use_head)
    sigma = s.pixel_sigma if s.pixel_sigma is not None else track_sigma(uv, d.weight > 0)
    steps, ok, obj = 0, True, (0.0, 0.0)
    prior = _length_prior(body, s)
    delta = np.zeros(len(segment_fit.GROUP_NAMES)) if _fits(s) else None
    several = len(windows(x.shape[0], s.window, s.overlap)) > 1
    _memory.release()                                # the first window compiles: from a trimmed heap
    for r in range(s.rounds):
        frame_up, forward = frame_from_posture(x, up, window_half(fps))
        # the last round of several windows holds each to the sequence's lengths (one set)
        held = prior.held(delta) if _fits(s) and several and r == s.rounds - 1 and r > 0 else prior
        x, delta, k, ok, obj, diag = _solve_windows(x, d, body, camera, fps, sigma, frame_up, forward, s, use_head,
                                                    held, delta, progress)
        steps += k                                   # an earlier round's frame is provisional: the last
        #                                              round's convergence is the one that counts
    frame_up, forward = frame_from_posture(x, up, window_half(fps))
    res = _result(x, d, body, camera, sigma, frame_up, forward, obj, steps, ok, diag, delta, prior, s.priors,
                  _girdles_only(s))
    if not ok:
        msg = f"refinement stopped without converging in {steps} Levenberg-Marquardt steps ({res.stop['detail']})"
        if s.strict:
            raise RefineError(msg)
        warnings.warn(msg + "; keeping its best answer", RuntimeWarning, stacklevel=2)
    return res


def _result(x, d: _Data, body, camera, sigma, up, forward, obj, steps, ok, diag, delta, prior,
            priors, girdles_only: bool = False) -> RefineResult:
    """The result of the fitted joints ``x``: reprojection and lengths measured on them, the
    answer and its knowledge at the given girdles where only those were fitted."""
    proj = camera.intrinsics().project(x)
    seen = d.weight > 0
    err = np.linalg.norm(proj - d.uv, axis=-1)
    far = (err > 3.0 * sigma) & seen
    unreliable = np.flatnonzero(far.sum(1) > UNRELIABLE_SHARE * np.maximum(seen.sum(1), 1))
    ab = x[:, SEG_B[HELD]] - x[:, SEG_A[HELD]]
    held = np.asarray(body.lengths)[HELD] if delta is None else segment_fit.held_lengths(body, delta)
    worst = float(1000.0 * np.abs(np.linalg.norm(ab, axis=-1) - held).max())
    rms = float(np.sqrt(np.mean(err[seen] ** 2))) if seen.any() else 0.0
    with np.errstate(invalid="ignore"):              # frames with no observed point: NaN
        repro = np.sqrt((np.where(seen, err, 0.0) ** 2).sum(1) / seen.sum(1)) / sigma
    stop = diagnose.combine(diag[0], diag[1], diag[2], repro)
    lengths = None if delta is None else segment_fit.report(body, delta, prior)
    fitted = None
    if girdles_only and delta is not None:
        fitted, x = x, segment_fit.anatomical(x, delta)
        lengths = dict(lengths, girdles_only=True)
    return RefineResult(x, float(sigma), up, forward, obj[0], obj[1], int(steps), bool(ok),
                        [int(f) for f in unreliable], worst, rms, stop, lengths,
                        knowledge_held(x, up, forward, priors), fitted)
