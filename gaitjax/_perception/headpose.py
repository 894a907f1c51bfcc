"""Head pose from one image: perspective-n-point for the rigid head, giving the neck in 3-D.

Model: ``X_cam = R @ X_head + t`` with ``R`` a proper rotation and ``X_head = head.points``.
Start per frame (numpy, float64): the DLT of the 3x4 projection on ``K^-1``-normalised pixels,
projected onto SO(3) (exact on noise-free data), or POSIT where it fits better (with only 6
points the 11-parameter DLT breaks down under 1 px of noise).  Refinement: Levenberg-Marquardt
(optimistix, vmapped and jitted) on the pixel residuals of a small correction
``R = Exp(dw) @ R0, t = t0 + dt``, applied to the float64 start in numpy; the better of start and
refinement is kept, so noise-free data comes back to float64 round-off even when JAX is float32.

A real detector misses head points (the face of a walker seen from behind, the far ear from the
side): ``partial=True`` poses each frame from the points it shows (NaN marks a missing one), down
to ``MIN_HEAD_POINTS`` not coplanar (POSIT alone below six: the DLT needs six), and leaves the
frames it cannot pose unseen (``HeadPose.seen``) instead of raising.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .. import _compiled
from .._errors import InputError
from .._model.body import HeadModel
from .._model.camera import Camera, Intrinsics
from .._model.geometry import so3_exp as _so3_exp


@dataclasses.dataclass(frozen=True)
class HeadPose:
    """Per-frame head pose in the camera frame.

    Attributes
    ----------
    R : float64[N, 3, 3]
        Rotations head frame -> camera frame (det +1).
    t : float64[N, 3]
        Translations, metres (the camera-frame position of the head-frame origin).
    neck : float64[N, 3]
        Camera-frame position of head point 0 (``"NCK"``), metres.
    rms_px : float64[N]
        Root-mean-square reprojection error over the P points, pixels.
    converged : bool[N]
        Whether the Levenberg-Marquardt refinement reported success.
    seen : bool[N], optional
        Whether the head's points gave the frame's pose (None: every frame).  Elsewhere
        ``estimate_head_pose(partial=True)`` leaves R, t, neck and rms NaN, and the pipeline's
        pose (``Interpretation.head_pose``) holds R and t from the walker's frame and the neck
        at the root (``root.root_track``).
    points : int[N], optional
        How many head points the frame's pose was fitted to (0 where not seen).
    """

    R: np.ndarray
    t: np.ndarray
    neck: np.ndarray
    rms_px: np.ndarray
    converged: np.ndarray
    seen: np.ndarray | None = None
    points: np.ndarray | None = None


def _dlt(x, points):
    """DLT on normalised image points ``x [N,P,2]``: the 3x4 projection by SVD (object points
    centred and scaled first), its 3x3 block projected onto SO(3) -> ``R [N,3,3]``, ``t [N,3]``.
    Exact on noise-free data; the sign makes det R = +1, so a negative depth is the data's.
    ``t`` is nan where the 3x3 block is far from a scaled rotation."""
    n, p = x.shape[:2]
    c = points.mean(0)
    s = np.sqrt(((points - c) ** 2).sum(1).mean() / 3.0)
    T = np.block([[np.eye(3) / s, -c[:, None] / s], [np.zeros((1, 3)), np.ones((1, 1))]])
    Xh = np.broadcast_to(np.c_[(points - c) / s, np.ones(p)], (n, p, 4))
    zero = np.zeros_like(Xh)
    A = np.concatenate([np.concatenate([Xh, zero, -x[..., :1] * Xh], -1),
                        np.concatenate([zero, Xh, -x[..., 1:] * Xh], -1)], axis=1)
    P = np.linalg.svd(A)[2][:, -1, :].reshape(n, 3, 4) @ T
    P = P * np.where(np.linalg.det(P[:, :, :3]) < 0, -1.0, 1.0)[:, None, None]
    U, S, Vt = np.linalg.svd(P[:, :, :3])
    ok = S[:, -1] > 1e-3 * S[:, 0]  # else no rotation fits: degenerate points
    return U @ Vt, np.where(ok[:, None], P[:, :, 3] / S.mean(-1)[:, None], np.nan)


def _posit(x, points, iters=20):
    """POSIT (DeMenthon & Davis 1995) on normalised image points ``x [N,P,2]``: scaled-orthographic
    pose iterated towards perspective, in a virtual camera turned by ``Q`` to look along point 0's
    ray (so off-axis heads stay near-orthographic).  Head in front; robust to noise."""
    r = np.concatenate([x, np.ones_like(x[..., :1])], -1)
    axis = np.cross(r[:, 0], [0.0, 0.0, 1.0])
    sin = np.linalg.norm(axis, axis=-1, keepdims=True)
    Q = _so3_exp(axis / np.maximum(sin, 1e-300) * np.arctan2(sin, r[:, 0, 2:]), np)  # Q r0 ~ e_z
    r = r @ np.swapaxes(Q, -1, -2)
    x = r[..., :2] / r[..., 2:]
    A = points[1:] - points[0]
    B = np.linalg.pinv(A)
    eps = np.zeros(x.shape[:1] + (len(A),))
    for _ in range(iters):
        I = (x[:, 1:, 0] * (1 + eps) - x[:, :1, 0]) @ B.T
        J = (x[:, 1:, 1] * (1 + eps) - x[:, :1, 1]) @ B.T
        nI, nJ = np.linalg.norm(I, axis=-1), np.linalg.norm(J, axis=-1)
        i, j = I / nI[:, None], J / nJ[:, None]
        k = np.cross(i, j)
        k = k / np.linalg.norm(k, axis=-1, keepdims=True)
        z0 = 1.0 / np.sqrt(nI * nJ)
        eps = (k @ A.T) / z0[:, None]
    U, _, Vt = np.linalg.svd(np.nan_to_num(np.stack([i, j, k], axis=1)))
    R = np.swapaxes(Q, -1, -2) @ (U @ Vt)
    neck = np.einsum("nji,nj->ni", Q, np.c_[x[:, 0] * z0[:, None], z0])
    return R, neck - points[0] @ np.swapaxes(R, -1, -2)


#: The fewest head points a frame's pose is fitted to: six unknowns, and four points not in one
#: plane give eight equations (three give up to four poses).
MIN_HEAD_POINTS = 4


def _rms(R, t, points, uv, cam: Intrinsics, w=None):
    """Per-frame RMS reprojection error (pixels) and whether all points are in front; ``w [N, P]``
    (0 or 1) picks the points that count (default: all)."""
    X = points @ np.swapaxes(R, -1, -2) + t[:, None, :]
    d2 = ((cam.project(X) - uv) ** 2).sum(-1)
    if w is None:
        return np.sqrt(d2.mean(-1)), (X[..., 2] > 0).all(-1)
    err = np.sqrt(np.where(w > 0, d2, 0.0).sum(-1) / np.maximum(w.sum(-1), 1))
    return err, ((X[..., 2] > 0) | (w == 0)).all(-1)


def _start(uv, points, cam, dlt: bool = True):
    """Linear start per frame: the better-fitting of DLT and POSIT that lies in front.
    Returns ``R0, t0, rms0 [N]`` and the DLT's RMS where it puts the head behind (else inf).
    ``cam``: ``Intrinsics``, or the four numbers ``(fx, fy, cx, cy)``.  ``dlt=False``: POSIT
    alone (fewer than six points)."""
    cam = cam if isinstance(cam, Intrinsics) else Intrinsics(*cam)
    with np.errstate(all="ignore"):  # degenerate frames give nan here and are reported later
        x = cam.directions(uv)[..., :2]
        (Rp, tp) = _posit(x, points)
        rp, fp = _rms(Rp, tp, points, uv, cam)
        rp = np.where(fp & ~np.isnan(rp), rp, np.inf)
        if not dlt:
            return Rp, tp, rp, np.full(rp.shape, np.inf)
        Rd, td = _dlt(x, points)
        rd, fd = _rms(Rd, td, points, uv, cam)
    rd = np.where(np.isnan(rd), np.inf, rd)
    use_d = fd & (rd <= rp)
    R0, t0 = np.where(use_d[:, None, None], Rd, Rp), np.where(use_d[:, None], td, tp)
    return R0, t0, np.where(use_d, rd, rp), np.where(fd, np.inf, rd)


def _residuals(y, args):
    """Pixel residuals of the corrected pose, as (change from the start) + (start residual),
    times each point's weight (0: missing)."""
    R0, t0, pts, offset, w, cam = args
    cam = Intrinsics.from_array(cam)
    R = _so3_exp(y[:3]) @ R0
    moved = cam.project(pts @ R.T + (t0 + y[3:])[None, :], jnp)
    start = cam.project(pts @ R0.T + t0[None, :], jnp)
    return (((moved - start) + offset) * w[:, None]).ravel()


@jax.jit
def _refine(R0, t0, pts, offset, w, cam):
    """Batched LM: ``R0 [N,3,3]``, ``t0 [N,3]``, ``offset [N,P,2]``, ``w [N,P]`` (1 for a point
    seen, 0 for one missing), ``cam = Camera.as_array()`` -> ``y [N,6]``, ``ok [N]``.

    optimistix tests termination only on accepted steps, so a solve that reaches the optimum
    and then rejects round-off-sized steps ends at ``max_steps``; that counts as converged when
    the gradient ``J^T r`` is zero to ``sqrt(eps)`` relative to ``|J| |r|``.
    """
    eps = jnp.finfo(R0.dtype).eps
    tol = 1e-8 if R0.dtype == jnp.float64 else 1e-5
    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol)

    def one(R0, t0, offset, w):
        args = (R0, t0, pts, offset, w, cam)
        sol = optx.least_squares(_residuals, solver, jnp.zeros(6, R0.dtype), args=args,
                                 max_steps=100, throw=False)
        r, J = _residuals(sol.value, args), jax.jacfwd(_residuals)(sol.value, args)
        scale = jnp.max(jnp.abs(J)) * jnp.sqrt(jnp.sum(r * r)) + jnp.finfo(R0.dtype).tiny
        stationary = jnp.max(jnp.abs(J.T @ r)) <= jnp.sqrt(eps) * scale
        ok = (sol.result == optx.RESULTS.successful) | (
            (sol.result == optx.RESULTS.nonlinear_max_steps_reached) & stationary)
        return sol.value, ok

    return jax.vmap(one)(R0, t0, offset, w)


#: ``_refine`` compiled per frame count and stored while the persistent cache is on, so that a
#: later run of as many frames loads it instead of tracing optimistix's vmapped solve again.
_PROGRAMS = _compiled.Programs("head-pose", _refine)


def estimate_head_pose(image_points, head: HeadModel, camera: Camera, *, partial: bool = False) -> HeadPose:
    """Head pose (and so the neck's 3-D position) in every frame.

    Parameters
    ----------
    image_points : float[N, P, 2]
        Pixels (u right, v down) of the head's P feature points, in ``head.names`` order; with
        ``partial``, NaN marks a point not seen.
    head : HeadModel
        Rigid head, ``P >= 6`` non-coplanar points in metres; point 0 is the neck.
    camera : Camera
        Pinhole intrinsics.
    partial : bool
        Pose each frame from the points it shows (at least ``MIN_HEAD_POINTS``, not in one
        plane); a frame with fewer, or whose head no pose in front fits, is not seen
        (``HeadPose.seen`` False, NaN pose) instead of an error.

    Returns
    -------
    HeadPose
        ``R [N,3,3]``, ``t [N,3]`` (m), ``neck [N,3]`` (m), ``rms_px [N]``, ``converged [N]``,
        ``seen [N]``, ``points [N]``.

    Raises
    ------
    InputError
        Wrong shape; without ``partial``, a non-finite coordinate (names frame and point), a
        degenerate frame, or a frame whose recovered head lies behind the camera.
    """
    P = len(head.names)
    try:
        uv = np.asarray(image_points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("head image points: must be numbers, shape [frames, points, 2]") from None
    if uv.ndim != 3 or uv.shape[1:] != (P, 2) or uv.shape[0] == 0:
        raise InputError(f"head image points: expected shape [frames >= 1, {P}, 2] "
                         f"({', '.join(head.names)}), got {uv.shape}")
    visible = np.isfinite(uv).all(-1)
    bad = np.argwhere(~visible)
    if len(bad) and not partial:
        f, j = (int(i) for i in bad[0])
        raise InputError(f"head image points: frame {f}, point {head.names[j]}: "
                         f"coordinates {tuple(uv[f, j])} are not finite")
    cam = camera.intrinsics()
    uv = np.where(visible[..., None], uv, 0.0)

    R0, t0, rms0, rms_behind = _starts(uv, visible, head.points, cam)
    if not partial:
        _check_front(~np.isfinite(rms0), rms_behind)
    started = np.isfinite(rms0)
    w = (visible & started[:, None]).astype(np.float64)
    offset = (cam.project(head.points @ np.swapaxes(R0, -1, -2) + t0[:, None, :]) - uv) * w[..., None]
    args = tuple(_compiled.on_device(a) for a in (R0, t0, head.points, offset, w, camera.as_array()))
    y, ok = _PROGRAMS(args)(*args)
    y = np.asarray(y, dtype=np.float64)
    R1, t1 = _so3_exp(y[:, :3], np) @ R0, t0 + y[:, 3:]
    rms1, front1 = _rms(R1, t1, head.points, uv, cam, None if not partial else w)
    better = front1 & (rms1 <= rms0)
    R, t = np.where(better[:, None, None], R1, R0), np.where(better[:, None], t1, t0)
    rms = np.where(better, rms1, rms0)
    behind = rms_behind < 0.1 * rms
    if not partial:
        _check_front(behind, rms_behind)
    seen = started & ~behind
    neck = head.points[0] @ np.swapaxes(R, -1, -2) + t
    nan = lambda x: np.where(seen.reshape((-1,) + (1,) * (x.ndim - 1)), x, np.nan)   # noqa: E731
    return HeadPose(R=nan(R), t=nan(t), neck=nan(neck), rms_px=nan(rms), converged=np.asarray(ok, dtype=bool) & seen,
                    seen=seen, points=np.where(seen, visible.sum(-1), 0))


def _starts(uv, visible, points, cam: Intrinsics):
    """``_start`` per pattern of visible points (``visible [N, P]``): the DLT where all P >= 6
    are seen, POSIT alone on fewer; frames with fewer than ``MIN_HEAD_POINTS``, or with points in
    one plane, get the identity a metre ahead and rms0 inf (not started)."""
    n = uv.shape[0]
    R0, t0 = np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.tile([0.0, 0.0, 1.0], (n, 1))
    rms0, behind = np.full(n, np.inf), np.full(n, np.inf)
    for mask in np.unique(visible, axis=0):
        idx = np.flatnonzero(mask)
        if len(idx) < MIN_HEAD_POINTS or _flat(points[idx]):
            continue
        rows = np.flatnonzero((visible == mask).all(-1))
        r, t, rms, rb = _start(uv[rows][:, idx], points[idx], cam, dlt=len(idx) >= 6)
        ok = np.isfinite(rms)
        R0[rows[ok]], t0[rows[ok]], rms0[rows[ok]] = r[ok], t[ok], rms[ok]
        behind[rows] = rb
    return R0, t0, rms0, behind


def _flat(points) -> bool:
    """Whether ``points [K, 3]`` lie (nearly) in one plane or line: the pose is then ambiguous."""
    s = np.linalg.svd(points - points.mean(0), compute_uv=False)
    return bool(s[-1] < 0.05 * s[0])


def walking_direction(pose: HeadPose) -> np.ndarray:
    """The mean facing direction of the head over the sequence (unit, camera frame): the
    reference direction of the knowledge and of rules 3-5."""
    f = pose.R[:, :, 0].mean(0)
    return f / np.linalg.norm(f)


def _check_front(bad, rms_behind):
    """Raise for the first frame in ``bad``: no pose in front fits, or one behind fits far better."""
    if bad.any():
        f = int(np.argmax(bad))
        what = ("the head they show lies behind the camera (left/right points swapped?)"
                if np.isfinite(rms_behind[f])
                else "the points are degenerate (no head pose fits)")
        raise InputError(f"head image points: frame {f}: {what}")
