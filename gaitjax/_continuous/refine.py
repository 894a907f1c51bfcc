"""Continuous refinement of a discrete interpretation (docs/design.md, "Refinement").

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
not above the start's.  The problem's pytrees and the solver are in ``refine_problem``; the
settings (weights, tolerances, steps) are a ``RefineSettings``.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import optimistix as optx

from .._errors import InputError
from .._model.body import JOINTS, BodyModel, segment_vectors
from .._model.camera import Camera
from .._settings import RefineSettings, check_number
from .refine_problem import Problem, Residuals, objective, points, problem_for, solve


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


def _stats(values: np.ndarray, sum_sq) -> dict:
    """rms and max of residual magnitudes in physical units, and their weighted sum of squares."""
    return {"rms": float(np.sqrt(np.mean(values ** 2))), "max": float(values.max()), "sum_sq": float(sum_sq)}


def _kinds(parts: Residuals, p: Problem) -> dict:
    """Residuals per kind in physical units: rms, max |.|, and the weighted sum of squares."""
    length = np.asarray(parts.length)
    length_mm = length * np.asarray(p.sigma)[None, :] * 1000.0
    out = {"length_mm": _stats(np.abs(length_mm), np.sum(length ** 2))}
    sw = float(p.sqrt_w)
    sm = np.asarray(parts.smooth)
    acc = np.linalg.norm(sm, axis=-1) / sw if sw > 0 else np.zeros(sm.shape[:-1])
    out["smooth"] = {"rms": float(np.sqrt(np.mean(acc ** 2))) if acc.size else 0.0,
                     "max": float(acc.max()) if acc.size else 0.0, "sum_sq": float(np.sum(sm ** 2))}
    if parts.collinear is not None:
        w = np.asarray(p.collinear.weight)
        on = w > 0
        col = np.asarray(parts.collinear)
        out["collinear_mm"] = _stats(np.linalg.norm(col[:, on], axis=-1) / w[on] * 1000.0, np.sum(col ** 2))
    if parts.pixel is not None:
        px = np.asarray(parts.pixel)
        out["pixel"] = _stats(np.linalg.norm(px * float(p.pixel_noise), axis=-1), np.sum(px ** 2))
    return out


def _checked(joints3d, joints2d) -> tuple[np.ndarray, np.ndarray]:
    """The discrete answer and its image points as float64, or InputError."""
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
    return x0, uv


def refine(joints3d: np.ndarray, joints2d: np.ndarray, body: BodyModel, camera: Camera, fps: float,
           settings: RefineSettings | None = None, **overrides) -> RefineResult:
    """Refine a path of postures under segment lengths and the paper's smoothness.

    Parameters
    ----------
    joints3d : float[frames, 14, 3]
        The discrete answer (camera frame, m), e.g. ``Interpretation.joints3d``.
    joints2d : float[frames, 14, 2]
        The observed image points (px) whose rays the joints lie on.
    body : BodyModel
        Segment lengths (the 17 of ``SEGMENTS``).  Where the pelvis width equals PEL-RHP +
        PEL-LHP (``from_tree_lengths`` bodies: PEL on the hip line) its length residual has no
        first-order term in the fold of the pelvis, so a ``collinear`` residual ``(PEL - ((1 -
        t) RHP + t LHP)) / length_sigma`` (t = |PA| / (|PA| + |PB|)) holds PEL on the hip line.
    camera : Camera
    fps : float
        Frame rate; the smoothness is an acceleration, ``dt = 1 / fps``.
    settings : RefineSettings, optional
        Weights, tolerances, steps (default ``RefineSettings()``).
    **overrides
        Fields of ``RefineSettings`` by name (``smooth_weight``, ``length_sigma``,
        ``rigid_sigma``, ``move_2d``, ``pixel_noise``, ``max_steps``, ``strict``, ``tol``,
        ``cg_steps``, ``root_sigma``, ``root_accel_sigma``), replacing those of ``settings``.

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
    settings = dataclasses.replace(settings or RefineSettings(), **overrides)
    x0, uv = _checked(joints3d, joints2d)
    fps = check_number("fps", fps, positive=True)
    y0, problem = problem_for(x0, uv, body, camera, fps, settings)
    tol = float(settings.tol)
    y, result, steps, before, after = solve(y0, problem, int(settings.max_steps), tol, tol, int(settings.cg_steps))
    obj0, obj1 = float(objective(before)), float(objective(after))
    converged = bool(result == optx.RESULTS.successful)
    accepted = converged and bool(np.isfinite(obj1)) and obj1 <= obj0
    if not converged:
        msg = (f"refinement did not converge in {int(steps)} Levenberg-Marquardt steps "
               f"(optimistix: {_result_text(result)}); keeping the discrete answer")
        if settings.strict:
            raise RefineError(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    if accepted:
        joints = np.asarray(points(y, problem), dtype=np.float64)
        points2d = uv + np.asarray(y.duv) if settings.move_2d else uv
        parts_out, obj_out = after, obj1
    else:
        joints, points2d, parts_out, obj_out = x0, uv, before, obj0
    return RefineResult(
        joints3d=joints, joints2d=points2d, objective_before=obj0, objective_after=obj_out,
        iterations=int(steps), converged=converged, accepted=accepted,
        result="" if converged else _result_text(result),
        residuals_before=_kinds(before, problem), residuals_after=_kinds(parts_out, problem),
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
