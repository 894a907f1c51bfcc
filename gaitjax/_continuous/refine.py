"""Continuous refinement of a discrete interpretation (DESIGN.md section 4, "Refinement").

The discrete search picks, per frame, one posture among candidates that sit exactly on the
noisy rays with exactly the stated segment lengths.  Refinement relaxes that: starting from
the chosen path, it moves every joint along its viewing ray (and, optionally, moves the image
points a little) to minimise

    sum_{n,s} ((|AB_s(x_n)| - L_s) / sigma_s)^2                         segment lengths
  + smooth_weight * sum_{n,s} |AB_s(x_{n+1}) x AB_s(x_{n+2}) - AB_s(x_n) x AB_s(x_{n+1})|^2 / dt^4
  + sum_{n,j} |delta_uv(n, j) / pixel_noise|^2                          (only with move_2d)
  + sum_n ((z_NCK(n) - z_head(n)) / root_sigma)^2                        root depth prior
  + sum_n |x_NCK(n+2) - 2 x_NCK(n+1) + x_NCK(n)|^2 / (dt^2 root_accel_sigma)^2   root smoothness
  + sum_{n,t} |x_P - ((1 - t) x_A + t x_B)|^2 / sigma_AB^2      apex on a degenerate triangle

a nonlinear least-squares problem: the squared form of the paper's angular acceleration
(m^2/s^2) as the smoothness term, lengths in units of their tolerance ``sigma`` (metres).
The last term exists only for a pelvis RHP-LHP equal to |PEL-RHP| + |PEL-LHP| (the default
body: PEL midway on the hip line), whose length residual alone is flat (second order) in the
fold of the apex PEL: without it the pelvis folded by 26 degrees and RHP-LHP came
out 11 mm short on the front-right walker at 1 px.

Convention
----------
Unknowns: the depth ``z`` (camera z, metres) of each of the 14 joints in every frame, the point
being ``z * ((u - cx) / fx, (v - cy) / fy, 1)``; the root (NCK) is on its ray too, so the
refinement can move the whole skeleton in depth (the head-pose neck is only a start).  With
``move_2d`` also ``delta_uv [frames, 14, 2]`` pixels.

Solver
------
optimistix Levenberg-Marquardt with a matrix-free linear solver (lineax ``Normal(CG)``): the
Jacobian is never materialised, each CG step costs one forward and one reverse pass of the
residuals, and the residuals couple only three consecutive frames, so memory and time per step
are O(frames) -- a thousand frames take a few MB.  The result is kept only if its objective is
not above the start's.
"""

from __future__ import annotations

import dataclasses
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from .._errors import InputError
from .._model.body import JOINTS, SEGMENTS, TREE_EDGES, BodyModel, segment_vectors
from .._model.camera import Camera, Intrinsics

N_TREE = len(TREE_EDGES)


def _triangles():
    """Rigid distances A-B whose ends share a tree neighbour P: (segment, P, A, B, P-A, P-B)."""
    out = []
    for s, (a, b) in enumerate(SEGMENTS[N_TREE:], start=N_TREE):
        for p in range(len(JOINTS)):
            ea = [i for i, e in enumerate(TREE_EDGES) if set(e) == {p, a}]
            eb = [i for i, e in enumerate(TREE_EDGES) if set(e) == {p, b}]
            if ea and eb:
                out.append((s, p, a, b, ea[0], eb[0]))
    return out


#: The rigid distances held to ``rigid_sigma``: the torso diagonals RSH-PEL, LSH-PEL (which real
#: torsos bend by 1.5-1.7 cm over CMU 07_03) and the shoulder line RSH-LSH (a girdle, not a
#: bone; held hard it stalls the side view, where it lies along the rays).  The pelvis RHP-LHP
#: is one bone with PEL-RHP and PEL-LHP and is held to ``length_sigma``.
_SOFT_TORSO = np.array([i for i, (a, b) in enumerate(SEGMENTS)
                        if {JOINTS[a], JOINTS[b]} in ({"RSH", "PEL"}, {"LSH", "PEL"}, {"RSH", "LSH"})])
_TRI = _triangles()
_TRI_S, _TRI_P, _TRI_A, _TRI_B, _TRI_EA, _TRI_EB = (np.array(c) for c in zip(*_TRI))
#: A triangle P-A-B is degenerate (P on the segment AB) when |PA| + |PB| - |AB| is below this
#: fraction of |AB|.
COLLINEAR_RTOL = 1e-6

#: Default smoothness weight (per (m^2/s^2)^2); see ``refine``.
DEFAULT_SMOOTH_WEIGHT = 0.2
#: Default length tolerances (m): tree edges and the four rigid torso / hip distances.
DEFAULT_LENGTH_SIGMA = 0.001
DEFAULT_RIGID_SIGMA = 0.003
#: Default prior (m) tying the root's depth to the head-pose neck.  The head-pose neck's depth
#: is off by several cm at 5 m (synthetic walker, 1 px: 47 mm on average in the front-right
#: and side views, 128 mm in the front view; 2 px: ~100 mm), so a tighter prior pins the whole
#: skeleton at a wrong depth.
DEFAULT_ROOT_SIGMA = 0.1
#: Default tolerance (m/s^2, per axis) of the root's (NCK's) linear acceleration.  The paper's
#: angular acceleration is blind to translation; a walking neck accelerates by ~2 m/s^2
#: (synthetic walker: rms 1.8 vertical, 0.3 horizontal; CMU 07_03 at 30 fps: rms 2.5-4.6 per
#: axis), so 5 m/s^2 leaves real gait alone while averaging the head-pose neck's per-frame
#: depth noise over neighbouring frames.
DEFAULT_ROOT_ACCEL_SIGMA = 5.0


#: Column norm of the scaled Jacobian at the start (Jacobi scaling of the unknowns).
COLUMN_NORM = 100.0


class RefineError(RuntimeError):
    """The refinement did not converge and ``strict`` was asked for."""


@dataclasses.dataclass(frozen=True)
class RefineResult:
    """Outcome of ``refine``.

    Attributes
    ----------
    joints3d : float64[frames, 14, 3]   refined joints (camera frame, m); the input joints if
                                        the refinement was not accepted
    joints2d : float64[frames, 14, 2]   image points used (corrected ones with ``move_2d``)
    objective_before, objective_after : float  the least-squares objective at the start (the
                                        discrete path, each joint projected onto its ray) and at
                                        the returned answer (``after <= before`` always)
    iterations : int                    Levenberg-Marquardt steps taken
    converged : bool                    optimistix reported success
    accepted : bool                     the solver's answer was converged and not worse
    result : str                        optimistix's result message ("" on success)
    residuals_before, residuals_after : dict kind -> {"rms", "max", "sum_sq"}; kinds
                                        ``length_mm`` (|AB| - L in mm), ``smooth`` (angular
                                        acceleration, m^2/s^2), ``pixel`` (2-D correction, px)
    max_length_residual_mm : float      worst |AB| - L of the returned joints, mm
    """

    joints3d: np.ndarray
    joints2d: np.ndarray
    objective_before: float
    objective_after: float
    iterations: int
    converged: bool
    accepted: bool
    result: str
    residuals_before: dict
    residuals_after: dict
    max_length_residual_mm: float

    def summary(self) -> dict:
        """The JSON ``refine`` block."""
        return {
            "objective_before": self.objective_before, "objective_after": self.objective_after,
            "iterations": self.iterations, "max_length_residual_mm": self.max_length_residual_mm,
            "converged": self.converged, "accepted": self.accepted, "result": self.result,
            "residuals_before": self.residuals_before, "residuals_after": self.residuals_after,
        }


def _points(y, args):
    """Joints ``[N, 14, 3]`` from the (scaled) unknowns: ``z = z0 + dz``, ``uv = uv0 + duv``."""
    z0, uv, cam, scale = args["z0"], args["uv"], args["cam"], args["scale"]
    if "duv" in y:
        uv = uv + y["duv"] / scale["duv"]
    return (z0 + y["dz"] / scale["dz"])[..., None] * Intrinsics.from_array(cam).directions(uv, jnp)


def _residual_parts(y, args):
    x = _points(y, args)                                        # [N, 14, 3]
    ab = segment_vectors(x)                                     # [N, 17, 3]
    length = jnp.sqrt(jnp.sum(ab * ab, axis=-1))
    parts = {"length": (length - args["lengths"][None, :]) / args["sigma"][None, :]}
    w = jnp.cross(ab[:-1], ab[1:])                              # [N-1, 17, 3]
    dt = args["dt"]
    parts["smooth"] = args["sqrt_w"] * (w[1:] - w[:-1]) / (dt * dt)
    if "duv" in y:
        parts["pixel"] = y["duv"] / args["scale"]["duv"] / args["pixel_noise"]
    if "collinear_weight" in args:
        t = args["collinear_t"][None, :, None]
        mid = (1.0 - t) * x[:, _TRI_A] + t * x[:, _TRI_B]
        parts["collinear"] = args["collinear_weight"][None, :, None] * (x[:, _TRI_P] - mid)
    parts["root"] = (x[:, 0, 2] - args["root_z"]) / args["root_sigma"]
    if "root_accel_sigma" in args:
        r = x[:, 0]
        parts["root_smooth"] = (r[2:] - 2.0 * r[1:-1] + r[:-2]) / (dt * dt) / args["root_accel_sigma"]
    return parts


def _objective(parts) -> jax.Array:
    return sum(jnp.sum(p * p) for p in jax.tree_util.tree_leaves(parts))


def _column_norms(y0, args):
    """Euclidean norms of the Jacobian's columns, exactly, from 3 x (unknowns per frame) JVPs.

    A residual touches at most three consecutive frames, so perturbing every third frame at
    once (a 3-colouring of the frames) never mixes two perturbed columns in one residual row;
    each row's tangent is then credited to the one perturbed frame it touches.
    """
    n = y0["dz"].shape[0]
    frames = jnp.arange(n)
    k = jnp.arange(n - 2)

    def per_frame(tangent_parts, colour):
        sq_len = jnp.sum(tangent_parts["length"] ** 2, axis=-1) + tangent_parts["root"] ** 2
        if "collinear" in tangent_parts:
            sq_len = sq_len + jnp.sum(tangent_parts["collinear"] ** 2, axis=(-1, -2))
        sq_sm = jnp.sum(tangent_parts["smooth"] ** 2, axis=(-1, -2))          # [N-2]
        if "root_smooth" in tangent_parts:
            sq_sm = sq_sm + jnp.sum(tangent_parts["root_smooth"] ** 2, axis=-1)
        owner = k + jnp.mod(colour - k, 3)                                     # frame of triple k
        return sq_len.at[owner].add(sq_sm)

    def one(leaf_name, index):
        colour, rest = index
        def sq(colour, rest):
            mask = (jnp.mod(frames, 3) == colour)
            t = jax.tree_util.tree_map(jnp.zeros_like, y0)
            leaf = t[leaf_name].reshape(n, -1).at[:, rest].set(mask.astype(t[leaf_name].dtype))
            t[leaf_name] = leaf.reshape(y0[leaf_name].shape)
            _, tan = jax.jvp(lambda yy: _residual_parts(yy, args), (y0,), (t,))
            total = per_frame(tan, colour)
            if "pixel" in tan:
                total = total + jnp.sum(tan["pixel"].reshape(n, -1) ** 2, axis=-1)
            return jnp.where(mask, total, 0.0)
        return jax.vmap(lambda c: jax.vmap(lambda r: sq(c, r))(rest))(colour)  # [3, P, N]

    out = {}
    for name, leaf in y0.items():
        per = leaf.reshape(n, -1).shape[1]
        sq = one(name, (jnp.arange(3), jnp.arange(per))).sum(0)                 # [P, N]
        out[name] = jnp.sqrt(sq.T).reshape(leaf.shape)
    return out


class _InexactNormalCG(lx.AbstractLinearSolver):
    """CG on the normal equations, truncated at ``max_steps`` (an inexact Levenberg-Marquardt
    step, which the trust-region test then accepts or rejects); never reports failure."""

    inner: lx.Normal

    def init(self, operator, options):
        return self.inner.init(operator, options)

    def compute(self, state, vector, options):
        sol, _, stats = self.inner.compute(state, vector, options)
        return sol, lx.RESULTS.successful, stats

    def transpose(self, state, options):
        return self.inner.transpose(state, options)

    def conj(self, state, options):
        return self.inner.conj(state, options)

    def assume_full_rank(self):
        return self.inner.assume_full_rank()


@eqx.filter_jit
def _solve(y0, args, max_steps: int, rtol: float, atol: float, cg_steps: int):
    norms = _column_norms(y0, dict(args, scale=jax.tree_util.tree_map(jnp.ones_like, y0)))
    # Columns of norm COLUMN_NORM: the Jacobian's spectrum then sits well above the initial
    # Levenberg-Marquardt damping (1), so the first steps are near Gauss-Newton steps.
    scale = jax.tree_util.tree_map(lambda c: jnp.where(c > 0, c, 1.0) / COLUMN_NORM, norms)
    args = dict(args, scale=scale)
    inner = lx.Normal(lx.CG(rtol=1e-8, atol=1e-12, max_steps=cg_steps))
    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol, linear_solver=_InexactNormalCG(inner))
    sol = optx.least_squares(_residual_parts, solver, y0, args=args, max_steps=max_steps, throw=False)
    before, after = _residual_parts(y0, args), _residual_parts(sol.value, args)
    unscaled = {name: sol.value[name] / scale[name] for name in sol.value}
    return unscaled, sol.result, sol.stats["num_steps"], before, after


def _kinds(parts, args, has_2d: bool) -> dict:
    """Residuals per kind in physical units: rms, max |.|, and the weighted sum of squares."""
    out = {}
    length_mm = np.asarray(parts["length"]) * np.asarray(args["sigma"])[None, :] * 1000.0
    out["length_mm"] = {"rms": float(np.sqrt(np.mean(length_mm ** 2))), "max": float(np.abs(length_mm).max()),
                        "sum_sq": float(np.sum(np.asarray(parts["length"]) ** 2))}
    sw = float(args["sqrt_w"])
    sm = np.asarray(parts["smooth"])
    acc = np.linalg.norm(sm, axis=-1) / sw if sw > 0 else np.zeros(sm.shape[:-1])
    out["smooth"] = {"rms": float(np.sqrt(np.mean(acc ** 2))) if acc.size else 0.0,
                     "max": float(acc.max()) if acc.size else 0.0, "sum_sq": float(np.sum(sm ** 2))}
    if "collinear" in parts:
        w = np.asarray(args["collinear_weight"])
        on = w > 0
        off = np.linalg.norm(np.asarray(parts["collinear"])[:, on], axis=-1) / w[on] * 1000.0
        out["collinear_mm"] = {"rms": float(np.sqrt(np.mean(off ** 2))), "max": float(off.max()),
                               "sum_sq": float(np.sum(np.asarray(parts["collinear"]) ** 2))}
    if has_2d:
        px = np.asarray(parts["pixel"]) * float(args["pixel_noise"])
        norm = np.linalg.norm(px, axis=-1)
        out["pixel"] = {"rms": float(np.sqrt(np.mean(norm ** 2))), "max": float(norm.max()),
                        "sum_sq": float(np.sum(np.asarray(parts["pixel"]) ** 2))}
    return out


def _check_weight(name, value, positive=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (positive and v == 0):
        raise InputError(f"{name} must be a {'positive' if positive else 'non-negative'} number, got {value}")
    return v


def refine(
    joints3d: np.ndarray,
    joints2d: np.ndarray,
    body: BodyModel,
    camera: Camera,
    fps: float,
    smooth_weight: float = DEFAULT_SMOOTH_WEIGHT,
    length_sigma: float = DEFAULT_LENGTH_SIGMA,
    rigid_sigma: float = DEFAULT_RIGID_SIGMA,
    move_2d: bool = False,
    pixel_noise: float = 1.0,
    max_steps: int = 500,
    strict: bool = False,
    tol: float = 1e-6,
    cg_steps: int = 200,
    root_sigma: float = DEFAULT_ROOT_SIGMA,
    root_accel_sigma: float | None = DEFAULT_ROOT_ACCEL_SIGMA,
) -> RefineResult:
    """Refine a path of postures under segment lengths and the paper's smoothness.

    Parameters
    ----------
    joints3d : float[frames, 14, 3]
        The discrete answer (camera frame, m), e.g. ``Interpretation.joints3d``.
    joints2d : float[frames, 14, 2]
        The observed image points (px) whose rays the joints lie on.
    body : BodyModel
        Segment lengths (the 17 of ``SEGMENTS``).
    camera : Camera
    fps : float
        Frame rate; the smoothness is an acceleration, ``dt = 1 / fps``.
    smooth_weight : float >= 0
        Weight of the squared angular acceleration ((m^2/s^2)^-2).  At the default 0.2 an
        angular-acceleration residual of 2.2 m^2/s^2 weighs as much as 1 ``sigma`` of length.
    length_sigma, rigid_sigma : float > 0
        Tolerances (m): ``length_sigma`` for the 13 tree edges and the pelvis RHP-LHP (one bone
        with PEL-RHP, PEL-LHP); ``rigid_sigma`` for RSH-LSH, RSH-PEL and LSH-PEL (real torsos
        bend: DESIGN.md section 5).  Where the pelvis width equals PEL-RHP + PEL-LHP (``from_
        tree_lengths`` bodies: PEL on the hip line) its length residual has no first-order term
        in the fold of the pelvis, so a ``collinear`` residual ``(PEL - ((1 - t) RHP + t LHP)) /
        length_sigma`` (t = |PA| / (|PA| + |PB|)) holds PEL on the hip line too.
    move_2d : bool
        Also let the image points move, each by ``delta / pixel_noise`` in the objective.
    pixel_noise : float > 0
        The stated pixel noise (std, px) weighting the 2-D corrections.
    max_steps : int
        Levenberg-Marquardt steps at most.
    root_sigma : float > 0
        Prior (m) tying the root's depth to its start (the head-pose neck): lengths and
        perspective alone fix the skeleton's distance only weakly.
    root_accel_sigma : float > 0 or None
        Tolerance (m/s^2, per axis) of the root's acceleration ``(x_{n+2} - 2 x_{n+1} + x_n) /
        dt^2``: smooth translation (the angular acceleration only sees rotation).  ``None``
        turns the term off.
    cg_steps : int
        Conjugate-gradient steps per Levenberg-Marquardt step (the linear solve is truncated).
    strict : bool
        Raise ``RefineError`` instead of warning when the solver does not converge.
    tol : float
        Relative and absolute tolerance of optimistix's Cauchy termination.

    Returns
    -------
    RefineResult
        Never worse than the start: if the solver's answer has a higher objective, or it did
        not converge, the discrete answer is returned with ``accepted=False``.

    Raises
    ------
    InputError
        Shapes that do not match, non-finite values, negative weights or non-positive
        tolerances, joints behind the camera.
    RefineError
        With ``strict``, when optimistix does not report success.

    Examples
    --------
    >>> res = refine(interp.joints3d, obs.joints2d, body, camera, obs.fps)   # doctest: +SKIP
    >>> res.objective_after <= res.objective_before                         # doctest: +SKIP
    True
    """
    x0 = np.asarray(joints3d, dtype=np.float64)
    uv = np.asarray(joints2d, dtype=np.float64)
    if x0.ndim != 3 or x0.shape[1:] != (len(JOINTS), 3):
        raise InputError(f"refine: joints3d must have shape [frames, {len(JOINTS)}, 3], got {x0.shape}")
    if uv.shape != x0.shape[:2] + (2,):
        raise InputError(f"refine: joints2d must have shape {x0.shape[:2] + (2,)}, got {uv.shape}")
    if x0.shape[0] < 3:
        raise InputError(f"refine: need at least 3 frames, got {x0.shape[0]}")
    if not (np.isfinite(x0).all() and np.isfinite(uv).all()):
        raise InputError("refine: joints3d and joints2d must be finite")
    if np.any(x0[..., 2] <= 0):
        f, j = np.argwhere(x0[..., 2] <= 0)[0]
        raise InputError(f"refine: frame {f}, joint {JOINTS[j]} is behind the camera")
    smooth_weight = _check_weight("refine weight (smoothness)", smooth_weight)
    length_sigma = _check_weight("length_sigma", length_sigma, positive=True)
    rigid_sigma = _check_weight("rigid_sigma", rigid_sigma, positive=True)
    pixel_noise = _check_weight("pixel_noise", pixel_noise, positive=True)
    root_sigma = _check_weight("root_sigma", root_sigma, positive=True)
    fps = _check_weight("fps", fps, positive=True)
    if root_accel_sigma is not None:
        root_accel_sigma = _check_weight("root_accel_sigma", root_accel_sigma, positive=True)
    if int(max_steps) != max_steps or max_steps < 1:
        raise InputError(f"refine: max_steps must be a positive integer, got {max_steps}")

    sigma = np.full(len(SEGMENTS), length_sigma)
    sigma[_SOFT_TORSO] = rigid_sigma
    args = {
        "z0": jnp.asarray(x0[..., 2]), "uv": jnp.asarray(uv),
        "cam": camera.as_array(),
        "lengths": jnp.asarray(body.lengths), "sigma": jnp.asarray(sigma),
        "sqrt_w": jnp.asarray(np.sqrt(smooth_weight)), "dt": jnp.asarray(1.0 / fps),
        "pixel_noise": jnp.asarray(pixel_noise),
        "root_z": jnp.asarray(x0[:, 0, 2]), "root_sigma": jnp.asarray(root_sigma),
    }
    if root_accel_sigma is not None:
        args["root_accel_sigma"] = jnp.asarray(root_accel_sigma)
    L = np.asarray(body.lengths, dtype=np.float64)
    la, lb, lab = L[_TRI_EA], L[_TRI_EB], L[_TRI_S]
    degenerate = (la + lb - lab <= COLLINEAR_RTOL * lab) & ~np.isin(_TRI_S, _SOFT_TORSO)
    if degenerate.any():
        args["collinear_weight"] = jnp.asarray(np.where(degenerate, 1.0 / sigma[_TRI_S], 0.0))
        args["collinear_t"] = jnp.asarray(la / (la + lb))
    y0 = {"dz": jnp.zeros(x0.shape[:2])}
    if move_2d:
        y0["duv"] = jnp.zeros(uv.shape)
    y, result, steps, before, after = _solve(y0, args, int(max_steps), float(tol), float(tol),
                                             int(cg_steps))
    obj0, obj1 = float(_objective(before)), float(_objective(after))
    converged = bool(result == optx.RESULTS.successful)
    message = "" if converged else _result_text(result)
    finite = bool(np.isfinite(obj1))
    accepted = converged and finite and obj1 <= obj0
    if not converged:
        msg = (f"refinement did not converge in {int(steps)} Levenberg-Marquardt steps "
               f"(optimistix: {_result_text(result)}); keeping the discrete answer")
        if strict:
            raise RefineError(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    unit = dict(args, scale=jax.tree_util.tree_map(jnp.ones_like, y0))
    if accepted:
        joints = np.asarray(_points(y, unit), dtype=np.float64)
        points2d = uv + np.asarray(y["duv"]) if move_2d else uv
        parts_out, obj_out = after, obj1
    else:
        joints, points2d, parts_out, obj_out = x0, uv, before, obj0
    return RefineResult(
        joints3d=joints, joints2d=points2d, objective_before=obj0, objective_after=obj_out,
        iterations=int(steps), converged=converged, accepted=accepted, result=message,
        residuals_before=_kinds(before, args, move_2d), residuals_after=_kinds(parts_out, args, move_2d),
        max_length_residual_mm=float(np.abs(length_residuals_mm(joints, body)).max()),
    )


def _result_text(result) -> str:
    """A readable name of an optimistix RESULTS value."""
    for name in ("nonlinear_max_steps_reached", "nonlinear_divergence", "singular", "successful"):
        member = getattr(optx.RESULTS, name, None)
        if member is not None and bool(result == member):
            return name
    return "failed"


def length_residuals_mm(joints3d: np.ndarray, body: BodyModel) -> np.ndarray:
    """``|AB_s| - L_s`` in mm for every frame and segment: ``[frames, 17]``."""
    x = np.asarray(joints3d, dtype=np.float64)
    return 1000.0 * (np.linalg.norm(segment_vectors(x), axis=-1) - body.lengths[None, :])


__all__ = ["RefineError", "RefineResult", "refine", "length_residuals_mm"]
