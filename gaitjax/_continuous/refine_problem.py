"""The MAP refinement's problem as pytrees, its residuals, and the optimistix solve.

Unknowns ``y [N, P]`` per frame: the 14 joints (42 numbers, metres, camera frame), the floor's
level (1: the stance ankle's height along ``up``, m; free, but held level from frame to frame),
then, with the head in the fit, a rotation vector (3) that turns the head pose the fit starts
from.  With the segment lengths in the fit (``fit_lengths``), the unknowns are ``(y, delta [G])``:
``delta`` is the change of each group of segments (``segment_fit.LENGTH_GROUPS``, m), one for the
whole window.  Residuals (``refine`` says what each one means) come as ``(per_frame [N, Ru],
per_triple [N-2, 44])``, and ``per_global [2 G + 1]`` (the lengths' prior, then each change beyond
its bound) with ``delta``: every per-frame
row touches one frame (and ``delta``), every acceleration row three and every level row two,
which is what ``TimeBandedNormal`` needs to solve the damped Gauss-Newton steps exactly in
``O(N P^3)`` (with ``delta``: plus ``O(N P^2 G)``, its Schur complement).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from .._model.body import JOINTS, SEG_A, SEG_B, SEGMENTS
from .._model.geometry import so3_exp
from .._model.joint_limits import limit_residuals
from .._model.walker_priors import WalkerPriors, walker_residuals
from .banded import TimeBandedNormal, linear_triples

N_JOINTS = len(JOINTS)
#: Weight (per metre, per radian) holding a padding frame's unknowns at their start.
PAD_HOLD = 1e-3
#: A length's change beyond its bound costs its excess in units of this (m): a stiff hinge, so that
#: the bound holds to a millimetre or so and the optimum stays finite (the solve converges).
BOUND_SIGMA = 2e-4
#: Segments held to their lengths: the 13 bones, RSH-LSH and RHP-LHP; not the torso's diagonals
#: RSH-PEL, LSH-PEL, which real torsos bend by 1.5 cm (docs/design.md, "Real bodies").
HELD = np.array([i for i, (a, b) in enumerate(SEGMENTS) if {JOINTS[a], JOINTS[b]} not in ({"RSH", "PEL"}, {"LSH", "PEL"})])
_HA, _HB = SEG_A[HELD].tolist(), SEG_B[HELD].tolist()
_ANKLES = (JOINTS.index("RAK"), JOINTS.index("LAK"))
#: Column of ``y`` holding the floor's level.
LEVEL = 3 * N_JOINTS


class Problem(eqx.Module):
    """The data of one refinement window (arrays; their shapes are static under jit)."""

    uv: Float[Array, "N 14 2"]            # joint pixels (0 where missing)
    weight: Float[Array, "N 14"]          # per-point weight: confidence, 0 = missing
    head_uv: Float[Array, "N H 2"]        # head feature pixels, the neck left out
    head_weight: Float[Array, "N H"]
    head_points: Float[Array, "H 3"]      # the head model relative to its neck point (m)
    head_R: Float[Array, "N 3 3"]         # head pose (head -> camera) the rotation starts from
    intrinsics: Float[Array, "4"]         # fx, fy, cx, cy (px)
    lengths: Float[Array, "S"]            # lengths of the HELD segments (m)
    length_sigma: Float[Array, "S"]
    sigma: Float[Array, ""]               # pixel noise (px)
    huber: Float[Array, ""]               # robust threshold (sigmas)
    dt: Float[Array, ""]
    accel_sigma: Float[Array, "14"]       # m/s^2 per axis
    up: Float[Array, "3"]
    forward: Float[Array, "N 3"]
    knowledge_on: Float[Array, ""]        # 1: walker-frame knowledge in the fit, 0: not
    live: Float[Array, "N"]               # 1 for a real frame, 0 for padding (its residuals vanish)
    anchor: Float[Array, "N P"]           # where a padding frame is held (weakly)
    priors: Float[Array, "P"]             # WalkerPriors.as_array() (tolerances already widened)
    floor_weight: Float[Array, ""]        # 1 / the stance ankle's tolerance about the level (1/m); 0: off
    level_weight: Float[Array, ""]        # 1 / the level's tolerance from frame to frame (1/m)
    limits: Float[Array, "2 8"]           # JointLimits.as_array() (rad)
    limit_sigma: Float[Array, ""]         # the limits' residual unit (rad)
    limits_on: Float[Array, ""]           # 1: the joint limits in the fit, 0: not
    length_groups: Float[Array, "S G"]    # 1 where a HELD segment belongs to a group of LENGTH_GROUPS
    length_rows: Float[Array, "R G"]      # the lengths' prior: residuals (length_rows @ delta - length_prior)
    length_prior: Float[Array, "R"]       #   / length_tol (segment_fit.LengthPrior.rows: each group, the
    length_tol: Float[Array, "R"]         #   stature), m
    length_centre: Float[Array, "G"]      # the changes' range, centre +- bound (m): beyond it each
    length_bound: Float[Array, "G"]       #   costs its excess in units of BOUND_SIGMA


def _huber(r, k):
    """Residuals whose square is twice the Huber loss: ``r`` within ``k``, ``sqrt(2 k |r| - k^2)``
    (with r's sign) beyond, so a far point pulls with a constant force."""
    a = jnp.abs(r)
    return jnp.where(a <= k, r, jnp.sign(r) * jnp.sqrt(jnp.maximum(2.0 * k * a - k * k, 0.0)))


def _reprojection(points, uv, weight, p: Problem):
    k = p.intrinsics
    z = points[..., 2]
    proj = jnp.stack([k[0] * points[..., 0] / z + k[2], k[1] * points[..., 1] / z + k[3]], -1)
    r = _huber((proj - uv) / p.sigma, p.huber) * jnp.sqrt(weight)[..., None]
    return r.reshape(points.shape[0], -1)


def joints_of(y: Float[Array, "N P"]) -> Float[Array, "N 14 3"]:
    return y[:, :3 * N_JOINTS].reshape(y.shape[0], N_JOINTS, 3)


def stance_height(X, up, xp=np):
    """Height along ``up`` of the lower ankle of postures ``X [N, 14, 3]``: ``[N]`` (m).  On level
    ground it is the floor's plus the ankle's own height, the same in every frame (the floor under
    the stance foot; ``refine``, "floor")."""
    return xp.minimum(X[:, _ANKLES[0]] @ up, X[:, _ANKLES[1]] @ up)


#: The per-frame residual groups of ``frame_parts``, in their order (``refine``'s diagnosis).
FRAME_GROUPS = ("reprojection", "head", "lengths", "knowledge", "floor", "level", "limits")


def bound_excess(delta, centre, bound, xp=np):
    """How far (m) each change ``delta [G]`` lies beyond ``centre ± bound``; 0 inside."""
    return xp.maximum(xp.abs(delta - centre) - bound, 0.0)


def frame_parts(u, p: Problem) -> list:
    """The per-frame residuals of unknowns ``u`` (``y``, or ``(y, delta)``) by ``FRAME_GROUPS``,
    each ``[N, k]`` (``head`` is ``[N, 0]`` without the head), before the padding's mask."""
    y, delta = u if isinstance(u, tuple) else (u, None)
    X = joints_of(y)
    parts = [_reprojection(X, p.uv, p.weight, p)]
    level = y[:, LEVEL]
    if y.shape[1] > LEVEL + 1:
        R = so3_exp(y[:, LEVEL + 1:]) @ p.head_R
        head = X[:, :1] + jnp.einsum("nij,hj->nhi", R, p.head_points)
        parts.append(_reprojection(head, p.head_uv, p.head_weight, p))
    else:
        parts.append(jnp.zeros((y.shape[0], 0), y.dtype))
    lengths = p.lengths if delta is None else p.lengths + p.length_groups @ delta
    ab = X[:, _HB] - X[:, _HA]
    parts.append((jnp.sqrt(jnp.sum(ab * ab, -1)) - lengths[None]) / p.length_sigma[None])
    parts.append(p.knowledge_on * walker_residuals(X, p.up, p.forward, WalkerPriors(*p.priors), xp=jnp))
    # the floor under the stance foot, and a weak hold that keeps the level defined without it
    parts.append(p.floor_weight * (stance_height(X, p.up, jnp) - level)[:, None])
    parts.append(PAD_HOLD * (level - p.anchor[:, LEVEL])[:, None])
    parts.append(p.limits_on * limit_residuals(X, p.limits, p.limit_sigma, jnp))
    return parts


def residuals(u, p: Problem):
    """``(per_frame [N, Ru], per_triple [N-2, 44])`` residuals of unknowns ``u = y [N, P]``, and
    ``per_global [G]`` after them for ``u = (y, delta)`` (module docstring)."""
    y = u[0] if isinstance(u, tuple) else u
    X = joints_of(y)
    level = y[:, LEVEL]
    parts = frame_parts(u, p)
    # padding frames (windows are padded to a few sizes, so that they share compilations) carry no
    # residual but a weak hold on their start, which keeps the normal equations positive definite
    parts = [r * p.live[:, None] for r in parts] + [(1.0 - p.live)[:, None] * PAD_HOLD * (y - p.anchor)]
    acc = (X[2:] - 2.0 * X[1:-1] + X[:-2]) / (p.dt * p.dt) / p.accel_sigma[None, :, None]
    both = (p.live[2:] * p.live[1:-1] * p.live[:-2])[:, None]
    # the level from frame to frame: pair (n, n+1) in triple n, and the last live pair in the last
    # live triple too
    last = p.live[2:] * (1.0 - jnp.concatenate([p.live[3:], jnp.zeros(1, p.live.dtype)]))
    flat = p.level_weight * jnp.stack([level[1:-1] - level[:-2], last * (level[2:] - level[1:-1])], -1)
    out = (jnp.concatenate(parts, -1), both * jnp.concatenate([acc.reshape(acc.shape[0], -1), flat], -1))
    if isinstance(u, tuple):
        out += (jnp.concatenate([(p.length_rows @ u[1] - p.length_prior) / p.length_tol,
                                 bound_excess(u[1], p.length_centre, p.length_bound, jnp) / BOUND_SIGMA]),)
    return out


def objective_parts(u, p: Problem) -> dict:
    """Half the squared residuals of ``u``: ``frame_objective [N, len(FRAME_GROUPS)]`` (padding
    frames 0), ``triple_objective [N-2, 2]`` (accelerations, the level's steps) and
    ``global_objective`` (the lengths' prior; 0 without it)."""
    fo = jnp.stack([0.5 * jnp.sum(r * r, -1) for r in frame_parts(u, p)], -1) * p.live[:, None]
    r = residuals(u, p)
    acc = r[1][:, :-2]
    to = 0.5 * jnp.stack([jnp.sum(acc * acc, -1), jnp.sum(r[1][:, -2:] ** 2, -1)], -1)
    go = 0.5 * jnp.sum(r[2] ** 2) if len(r) > 2 else jnp.zeros((), fo.dtype)
    return {"frame_objective": fo, "triple_objective": to, "global_objective": go}


def objective(r) -> Array:
    """Half the sum of squared residuals (what Levenberg-Marquardt minimises)."""
    return 0.5 * sum(jnp.sum(x ** 2) for x in r)


def _joint_step(a, b):
    """The largest move of a joint (m) from unknowns ``b`` to ``a`` (``y`` or ``(y, delta)``)."""
    ya, yb = (a[0], b[0]) if isinstance(a, tuple) else (a, b)
    return jnp.max(jnp.linalg.norm(joints_of(ya) - joints_of(yb), axis=-1))


@eqx.filter_jit
def solve(y0, p: Problem, max_steps: int, tol: float):
    """optimistix Levenberg-Marquardt from ``y0`` (``y``, or ``(y, delta)``): ``(y, result, steps,
    objective at y0, at y, stats)``; ``stats``: ``accepted`` steps, ``since_accepted`` (steps
    rejected since the last accepted one), ``next_objective``, the objective at the step the
    solver would have tried next (how far it was still falling), ``next_joint_step`` (m), the
    largest joint move of that step, and ``objective_parts`` of the answer."""
    # the accelerations and the level's steps are linear in y: their Jacobian is read once
    if isinstance(y0, tuple):
        triples = linear_triples(lambda y: residuals((y, y0[1]), p)[1], y0[0])
    else:
        triples = linear_triples(lambda y: residuals(y, p)[1], y0)
    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol, linear_solver=TimeBandedNormal(triples))
    sol = optx.least_squares(residuals, solver, y0, args=p, max_steps=max_steps, throw=False)
    st = sol.state
    stats = {"accepted": st.num_accepted_steps, "since_accepted": st.num_steps_since_acceptance,
             "next_objective": objective(residuals(st.y_eval, p)),
             "next_joint_step": _joint_step(st.y_eval, sol.value), **objective_parts(sol.value, p)}
    return (sol.value, sol.result, sol.stats["num_steps"], objective(residuals(y0, p)),
            objective(residuals(sol.value, p)), stats)
