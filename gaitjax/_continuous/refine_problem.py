"""The refinement's least-squares problem as pytrees, and its solver (see ``refine``).

``Unknowns`` (the depth corrections and, optionally, the 2-D corrections), ``Problem`` (the
data, with explicit optional fields) and ``Residuals`` (one field per kind of residual) are
equinox Modules, so what is optional is a field that is None, not a key that is missing.  Their
field order is their leaf order, and it is the order of the sorted keys of the dicts they
replaced: the solver's sums over leaves run in the same order, so results stay bit-identical.

``problem_for`` builds the start and the data; ``solve`` scales the unknowns (Jacobi: every
column of the Jacobian at the start gets norm ``COLUMN_NORM``) and runs optimistix's
Levenberg-Marquardt with a truncated matrix-free CG on the normal equations.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from .._model.body import JOINTS, SEGMENTS, TREE_EDGES, BodyModel, segment_vectors
from .._model.camera import Camera, Intrinsics
from .._settings import RefineSettings

N_TREE = len(TREE_EDGES)

#: Column norm of the scaled Jacobian at the start (Jacobi scaling of the unknowns).
COLUMN_NORM = 100.0
#: A triangle P-A-B is degenerate (P on the segment AB) when |PA| + |PB| - |AB| is below this
#: fraction of |AB|.
COLLINEAR_RTOL = 1e-6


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
SOFT_TORSO = np.array([i for i, (a, b) in enumerate(SEGMENTS)
                       if {JOINTS[a], JOINTS[b]} in ({"RSH", "PEL"}, {"LSH", "PEL"}, {"RSH", "LSH"})])
_TRI_S, _TRI_P, _TRI_A, _TRI_B, _TRI_EA, _TRI_EB = (np.array(c) for c in zip(*_triangles()))


class Unknowns(eqx.Module):
    """Depth corrections ``dz [N, 14]`` (m) and, with ``move_2d``, pixel corrections
    ``duv [N, 14, 2]`` (else None); scaled by ``Problem.scale`` inside the solver."""

    duv: Float[Array, "N 14 2"] | None
    dz: Float[Array, "N 14"]


class Collinear(eqx.Module):
    """The apex residual of degenerate triangles P-A-B: ``weight`` (1 / sigma, 0 for a triangle
    that is not degenerate) and ``t = |PA| / (|PA| + |PB|)``, per triangle."""

    weight: Float[Array, " T"]
    t: Float[Array, " T"]


class Problem(eqx.Module):
    """The data of the least-squares problem (see ``refine``).

    z0 [N, 14] start depths (m); uv [N, 14, 2] image points (px); cam float[4] the intrinsics
    (``Camera.as_array``); lengths, sigma [17] segment lengths and tolerances (m); sqrt_w the
    square root of the smoothness weight; dt (s); pixel_noise (px); root_z [N], root_sigma (m)
    the root's depth prior; root_accel_sigma (m/s^2) or None; collinear or None; scale the
    unknowns' scale (ones before ``solve`` scales them).
    """

    z0: Float[Array, "N 14"]
    uv: Float[Array, "N 14 2"]
    cam: Float[Array, "4"]
    lengths: Float[Array, "17"]
    sigma: Float[Array, "17"]
    sqrt_w: Float[Array, ""]
    dt: Float[Array, ""]
    pixel_noise: Float[Array, ""]
    root_z: Float[Array, " N"]
    root_sigma: Float[Array, ""]
    root_accel_sigma: Float[Array, ""] | None
    collinear: Collinear | None
    scale: Unknowns


class Residuals(eqx.Module):
    """The residuals, per kind; a kind the problem does not have is None."""

    collinear: Float[Array, "N T 3"] | None
    length: Float[Array, "N 17"]
    pixel: Float[Array, "N 14 2"] | None
    root: Float[Array, " N"]
    root_smooth: Float[Array, "N-2 3"] | None
    smooth: Float[Array, "N-2 17 3"]


def problem_for(x0: np.ndarray, uv: np.ndarray, body: BodyModel, camera: Camera, fps: float,
                settings: RefineSettings) -> tuple[Unknowns, Problem]:
    """The start (zero corrections) and the data, from checked float64 inputs."""
    sigma = np.full(len(SEGMENTS), settings.length_sigma)
    sigma[SOFT_TORSO] = settings.rigid_sigma
    L = np.asarray(body.lengths, dtype=np.float64)
    la, lb, lab = L[_TRI_EA], L[_TRI_EB], L[_TRI_S]
    degenerate = (la + lb - lab <= COLLINEAR_RTOL * lab) & ~np.isin(_TRI_S, SOFT_TORSO)
    collinear = None
    if degenerate.any():
        collinear = Collinear(jnp.asarray(np.where(degenerate, 1.0 / sigma[_TRI_S], 0.0)), jnp.asarray(la / (la + lb)))
    y0 = Unknowns(duv=jnp.zeros(uv.shape) if settings.move_2d else None, dz=jnp.zeros(x0.shape[:2]))
    accel = settings.root_accel_sigma
    problem = Problem(
        z0=jnp.asarray(x0[..., 2]), uv=jnp.asarray(uv), cam=camera.as_array(),
        lengths=jnp.asarray(body.lengths), sigma=jnp.asarray(sigma),
        sqrt_w=jnp.asarray(np.sqrt(settings.smooth_weight)), dt=jnp.asarray(1.0 / fps),
        pixel_noise=jnp.asarray(settings.pixel_noise), root_z=jnp.asarray(x0[:, 0, 2]),
        root_sigma=jnp.asarray(settings.root_sigma),
        root_accel_sigma=None if accel is None else jnp.asarray(accel), collinear=collinear,
        scale=jax.tree_util.tree_map(jnp.ones_like, y0))
    return y0, problem


def points(y: Unknowns, p: Problem) -> Float[Array, "N 14 3"]:
    """Joints ``[N, 14, 3]`` from the (scaled) unknowns: ``z = z0 + dz``, ``uv = uv0 + duv``."""
    uv = p.uv if y.duv is None else p.uv + y.duv / p.scale.duv
    return (p.z0 + y.dz / p.scale.dz)[..., None] * Intrinsics.from_array(p.cam).directions(uv, jnp)


def residuals(y: Unknowns, p: Problem) -> Residuals:
    """Every residual of the objective at ``y`` (see ``refine``).  (The terms are computed in
    the order they always were: XLA's fusion, and so the last bits, follow the program's order.)"""
    x = points(y, p)                                            # [N, 14, 3]
    ab = segment_vectors(x)                                     # [N, 17, 3]
    length = jnp.sqrt(jnp.sum(ab * ab, axis=-1))
    length = (length - p.lengths[None, :]) / p.sigma[None, :]
    w = jnp.cross(ab[:-1], ab[1:])                              # [N-1, 17, 3]
    dt = p.dt
    smooth = p.sqrt_w * (w[1:] - w[:-1]) / (dt * dt)
    pixel = None if y.duv is None else y.duv / p.scale.duv / p.pixel_noise
    collinear = root_smooth = None
    if p.collinear is not None:
        t = p.collinear.t[None, :, None]
        mid = (1.0 - t) * x[:, _TRI_A] + t * x[:, _TRI_B]
        collinear = p.collinear.weight[None, :, None] * (x[:, _TRI_P] - mid)
    root = (x[:, 0, 2] - p.root_z) / p.root_sigma
    if p.root_accel_sigma is not None:
        r = x[:, 0]
        root_smooth = (r[2:] - 2.0 * r[1:-1] + r[:-2]) / (dt * dt) / p.root_accel_sigma
    return Residuals(collinear=collinear, length=length, pixel=pixel, root=root, root_smooth=root_smooth,
                     smooth=smooth)


def objective(r: Residuals) -> jax.Array:
    """The weighted sum of squares."""
    return sum(jnp.sum(leaf * leaf) for leaf in jax.tree_util.tree_leaves(r))


def _per_frame(tan: Residuals, colour, k):
    """Squared tangents credited to frames: a residual of frames (k, k+1, k+2) to the one of
    them whose colour is perturbed."""
    sq_len = jnp.sum(tan.length ** 2, axis=-1) + tan.root ** 2
    if tan.collinear is not None:
        sq_len = sq_len + jnp.sum(tan.collinear ** 2, axis=(-1, -2))
    sq_sm = jnp.sum(tan.smooth ** 2, axis=(-1, -2))                      # [N-2]
    if tan.root_smooth is not None:
        sq_sm = sq_sm + jnp.sum(tan.root_smooth ** 2, axis=-1)
    owner = k + jnp.mod(colour - k, 3)                                    # frame of triple k
    total = sq_len.at[owner].add(sq_sm)
    if tan.pixel is not None:
        total = total + jnp.sum(tan.pixel.reshape(tan.pixel.shape[0], -1) ** 2, axis=-1)
    return total


def column_norms(y0: Unknowns, p: Problem) -> Unknowns:
    """Euclidean norms of the Jacobian's columns, exactly, from 3 x (unknowns per frame) JVPs.

    A residual touches at most three consecutive frames, so perturbing every third frame at
    once (a 3-colouring of the frames) never mixes two perturbed columns in one residual row;
    each row's tangent is then credited to the one perturbed frame it touches.
    """
    n = y0.dz.shape[0]
    frames = jnp.arange(n)
    k = jnp.arange(n - 2)

    def leaf_norms(name):
        leaf0 = getattr(y0, name)
        per = leaf0.reshape(n, -1).shape[1]

        def sq(colour, rest):
            mask = (jnp.mod(frames, 3) == colour)
            t = jax.tree_util.tree_map(jnp.zeros_like, y0)
            leaf = getattr(t, name).reshape(n, -1).at[:, rest].set(mask.astype(leaf0.dtype))
            t = dataclasses.replace(t, **{name: leaf.reshape(leaf0.shape)})
            _, tan = jax.jvp(lambda yy: residuals(yy, p), (y0,), (t,))
            return jnp.where(mask, _per_frame(tan, colour, k), 0.0)

        total = jax.vmap(lambda c: jax.vmap(lambda r: sq(c, r))(jnp.arange(per)))(jnp.arange(3))   # [3, P, N]
        return jnp.sqrt(total.sum(0).T).reshape(leaf0.shape)

    dz = leaf_norms("dz")                      # dz first: the order the solver was first run with
    return Unknowns(duv=None if y0.duv is None else leaf_norms("duv"), dz=dz)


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
def solve(y0: Unknowns, p: Problem, max_steps: int, rtol: float, atol: float, cg_steps: int):
    """Scale, solve, unscale: ``(y, result, steps, residuals at the start, at the answer)``."""
    norms = column_norms(y0, p)
    # Columns of norm COLUMN_NORM: the Jacobian's spectrum then sits well above the initial
    # Levenberg-Marquardt damping (1), so the first steps are near Gauss-Newton steps.
    scale = jax.tree_util.tree_map(lambda c: jnp.where(c > 0, c, 1.0) / COLUMN_NORM, norms)
    p = dataclasses.replace(p, scale=scale)
    inner = lx.Normal(lx.CG(rtol=1e-8, atol=1e-12, max_steps=cg_steps))
    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol, linear_solver=_InexactNormalCG(inner))
    sol = optx.least_squares(residuals, solver, y0, args=p, max_steps=max_steps, throw=False)
    before, after = residuals(y0, p), residuals(sol.value, p)
    unscaled = jax.tree_util.tree_map(lambda v, s: v / s, sol.value, scale)
    return unscaled, sol.result, sol.stats["num_steps"], before, after
