"""The rigid foot fitted to its pixels over time, from the chosen postures (docs/design.md, "Feet").

A foot is a rigid triangle, ankle, heel and toe, of the three lengths, turning about the
reconstructed ankle: frame t's heel and toe are ``AK_t + R_t h0`` and ``AK_t + R_t t0`` for the
template ``h0, t0`` (``template``).  ``R_t = Exp(d_t) R0_t`` starts at the chosen posture's
rotation ``R0_t`` (``start_rotations``); Levenberg-Marquardt (optimistix) finds the corrections
``d [W, 3]`` (rad) that minimise
- the reprojection error of the heel and toe, per pixel noise ``sigma`` (px), times the square
  root of the detector's confidence;
- the second difference of ``R_t h0`` and ``R_t t0`` over consecutive frames, per
  ``accel_tol`` of the length (the smoothness the postures were chosen by, on the fitted foot);
- the ankle angle outside its range (``postures.ANKLE_RANGE_DEG``), per its tolerance;
- the heel's and the toe's offsets from the ankle along the hip line, per ``LATERAL_TOL`` of
  their lengths (``postures``): what fixes the foot's depth where it is seen from the side;
- the toe less far ahead of the heel than ``AHEAD_MIN`` of the foot (``postures``): seen from the
  front, a foot turned through the ray's depth to point backwards projects much as it does
  forwards, and without this the fit can slide over to it;
- ``RIDGE d``, which keeps frames padded into a window determined.

Windows of ``WINDOW`` frames (a short run padded to it) are solved ``BATCH`` at a time (vmap; the
last batch padded with copies), so that one compilation serves every run of every length, and
cross-faded over ``OVERLAP`` frames (``_continuous/windows``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .. import _compiled
from .._continuous.windows import blend, windows
from .._model.camera import Camera, Intrinsics
from .._model.geometry import so3_exp
from .postures import AHEAD_MIN, AHEAD_TOL, ANKLE_RANGE_DEG, ANKLE_TOL_DEG, LATERAL_TOL

WINDOW, OVERLAP, BATCH = 32, 8, 4
RIDGE = 1e-3
MAX_STEPS = 50


def template(lengths: dict) -> np.ndarray:
    """``[2, 3]``: heel and toe of the rigid foot, relative to the ankle, in its own frame: the
    triangle of the three lengths (the heel-toe length clipped to what a triangle allows)."""
    a, b = lengths["ankle_heel"], lengths["ankle_toe"]
    c = float(np.clip(lengths["heel_toe"], abs(a - b), a + b))
    cos = np.clip((a * a + b * b - c * c) / (2 * a * b), -1.0, 1.0)
    return np.array([[a, 0.0, 0.0], [b * cos, b * np.sqrt(1.0 - cos * cos), 0.0]])


def _triad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``[..., 3, 3]``: columns an orthonormal frame with the first along ``a``, ``b`` in the first two."""
    e1 = a / np.linalg.norm(a, axis=-1, keepdims=True)
    e2 = b - np.sum(b * e1, -1, keepdims=True) * e1
    e2 = e2 / np.maximum(np.linalg.norm(e2, axis=-1, keepdims=True), 1e-12)
    return np.stack([e1, e2, np.cross(e1, e2)], -1)


def start_rotations(heel: np.ndarray, toe: np.ndarray, ankle: np.ndarray, tmpl: np.ndarray) -> np.ndarray:
    """``[T, 3, 3]``: per frame the rotation taking the template's heel direction onto the chosen
    heel's (from the ankle) and its toe into the plane of the chosen toe."""
    obs = _triad(heel - ankle, toe - ankle)
    ref = _triad(tmpl[0], tmpl[1])
    return obs @ np.swapaxes(ref, -1, -2)


def _residuals(d, args):
    R0, ak, kn, frame, px, w, smooth, tmpl, cam, acc, sigma = args
    cam = Intrinsics.from_array(cam)
    R = so3_exp(d) @ R0                                               # [W, 3, 3]
    rel = jnp.einsum("wij,pj->wpi", R, tmpl)                          # [W, 2, 3]: heel, toe from the ankle
    pts = ak[:, None] + rel
    reproj = (cam.project(pts, jnp) - px) * w[..., None] / sigma
    second = (rel[2:] - 2.0 * rel[1:-1] + rel[:-2]) / (acc * jnp.linalg.norm(tmpl, axis=-1)[None, :, None])
    second = second * smooth[:, None, None]
    shank = kn - ak
    foot = rel[:, 1] - rel[:, 0]
    cos = jnp.sum(shank * foot, -1) / (jnp.linalg.norm(shank, axis=-1) * jnp.linalg.norm(foot, axis=-1))
    ankle = 90.0 - jnp.degrees(jnp.arccos(jnp.clip(cos, -1.0 + 1e-6, 1.0 - 1e-6)))
    lo, hi = ANKLE_RANGE_DEG
    out = (jnp.maximum(lo - ankle, 0.0) + jnp.maximum(ankle - hi, 0.0)) / ANKLE_TOL_DEG * (w[:, 0] > 0)
    tol = jnp.array([LATERAL_TOL["heel"], LATERAL_TOL["toe"]]) * jnp.linalg.norm(tmpl, axis=-1)
    seen = w[:, 0] > 0
    lateral = jnp.sum(rel * frame[:, None, :, 2], -1) / tol[None, :] * seen[:, None]
    length = jnp.linalg.norm(tmpl[1] - tmpl[0])
    ahead = jnp.maximum(AHEAD_MIN - jnp.sum(foot * frame[:, :, 0], -1) / length, 0.0) / AHEAD_TOL * seen
    return reproj.ravel(), second.ravel(), out, lateral.ravel(), ahead, RIDGE * d.ravel()


@jax.jit
def _solve(R0, ak, kn, frame, px, w, smooth, tmpl, cam, acc, sigma):
    """Batched over windows (leading axis): ``d [B, W, 3]``.  Levenberg-Marquardt: Gauss-Newton's
    program compiled in half the time, but its full steps stalled short of the optimum on CMU
    16_15 from the side (``RESULTS.md``, 2026-12-25)."""
    tol = 1e-8 if R0.dtype == jnp.float64 else 1e-5
    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol)

    def one(R0, ak, kn, frame, px, w, smooth):
        args = (R0, ak, kn, frame, px, w, smooth, tmpl, cam, acc, sigma)
        return optx.least_squares(_residuals, solver, jnp.zeros_like(ak), args=args, max_steps=MAX_STEPS,
                                  throw=False).value

    return jax.vmap(one)(R0, ak, kn, frame, px, w, smooth)


#: ``_solve`` compiled (one program in practice: every batch is ``[BATCH, WINDOW, ...]``) and
#: stored while the persistent cache is on, so that a later process loads it instead of tracing
#: the vmapped solve again.
_PROGRAMS = _compiled.Programs("feet-fit", _solve)


def fit_foot(heel: np.ndarray, toe: np.ndarray, ankle: np.ndarray, knee: np.ndarray, frame: np.ndarray,
             pixels: np.ndarray, weight: np.ndarray, camera: Camera, lengths: dict, sigma: float,
             accel_tol: float) -> tuple:
    """One run of ``T`` frames of one foot: the chosen ``heel, toe``, the ``ankle, knee`` ``[T, 3]``
    (camera frame, m), the pelvis frame ``[T, 3, 3]`` (columns forward, up, right), the
    undistorted heel and toe ``pixels [T, 2, 2]`` and their ``weight
    [T, 2]`` (the square root of the confidence); ``sigma`` px, ``accel_tol`` (share of a length
    per frame squared).  Returns the fitted ``(heel, toe)``, ``[T, 3]`` each."""
    T = len(ankle)
    tmpl = template(lengths)
    R0 = start_rotations(heel, toe, ankle, tmpl)
    spans = windows(T, WINDOW, OVERLAP)
    W = WINDOW

    def pad(x, fill):
        out = np.empty((len(spans), W) + x.shape[1:])
        for i, (a, b) in enumerate(spans):
            out[i, : b - a] = x[a:b]
            out[i, b - a:] = fill if fill is not None else x[b - 1]
        return out

    real = pad(np.ones(T), 0.0)
    smooth = real[:, 2:] * real[:, 1:-1] * real[:, :-2]
    w = pad(weight, 0.0) * real[..., None]
    inputs = [pad(R0, None), pad(ankle, None), pad(knee, None), pad(frame, None), pad(pixels, None), w, smooth]
    extra = -len(spans) % BATCH
    inputs = [np.concatenate([x, np.repeat(x[-1:], extra, 0)]) for x in inputs]
    fixed = tuple(_compiled.on_device(x) for x in (tmpl, camera.as_array(), accel_tol, sigma))
    batches = [tuple(_compiled.on_device(x[b: b + BATCH]) for x in inputs) + fixed
               for b in range(0, len(inputs[0]), BATCH)]
    solve = _PROGRAMS(batches[0])
    d = np.concatenate([np.asarray(solve(*args), dtype=np.float64) for args in batches])[:len(spans)]
    R = so3_exp(d, np) @ pad(R0, None)
    rel = np.einsum("bwij,pj->bwpi", R, tmpl)
    parts = [(a, b, rel[i, : b - a]) for i, (a, b) in enumerate(spans)]
    rel = blend(parts, T, OVERLAP)
    return ankle + rel[:, 0], ankle + rel[:, 1]
