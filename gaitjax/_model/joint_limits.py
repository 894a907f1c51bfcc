"""The joints' ranges of motion, and one-sided residuals that hold a posture inside them.

Angles (radians here, degrees in ``JointLimits``) are measured as the discrete stage's knee and
elbow limits measure them (``knowledge._knee``, ``knowledge._elbow``), in each posture's torso
frame (``frames.torso_frame``: up = NCK - PEL, left = LSH - RSH made orthogonal to up,
forward = left x up):

============  ======================================================  ==================
angle         measure                                                  range (degrees)
============  ======================================================  ==================
knee (2)      ``flexion_deg(HP, KN, AK)``: positive = natural flexion   -10 .. 155
elbow (2)     ``-flexion_deg(SH, EB, WR)``: positive = natural flexion  -10 .. 150
hip flexion   the thigh's angle in the sagittal plane from the torso's  -30 .. 120
(2)           downward axis, positive forwards (``sagittal_angles``):
              negative is extension
hip abduction the thigh's angle out of the sagittal plane, positive     -30 .. 45
(2)           outwards (away from the body's midline): negative is
              adduction
============  ======================================================  ==================

Sources: the American Academy of Orthopaedic Surgeons' normal ranges (Greene & Heckman, "The
Clinical Measurement of Joint Motion", AAOS 1994; the AAOS table also in Norkin & White,
"Measurement of Joint Motion", 5th ed., 2016): hip flexion 0-120, extension 0-30, abduction 0-45,
adduction 0-30; knee flexion 0-135; elbow flexion 0-150.  The knee's passive flexion reaches
about 160 (Kapandji, "The Physiology of the Joints", vol. 2), and healthy knees and elbows
hyperextend by up to 5-10 degrees (Soucie et al., "Range of motion measurements: reference
values and a database for comparison studies", Haemophilia 17, 2011), hence the maxima 155 and
150 and 10 degrees of hyperextension.  Walking uses a small part of these ranges (knee 0-70,
hip -20..+30), so the limits only ever act on postures no body can take: a knee bent backwards,
a thigh swung 50 degrees behind the torso.

``limit_residuals`` is zero inside the range and grows linearly beyond it (in units of
``sigma``), so its square is a squared hinge: once differentiable, and exactly zero (value and
gradient) inside the range, so it cannot move a posture that is inside.  ``limit_report`` counts
the frames of an answer outside the ranges (``result.json``'s ``joint_limits``, the sweeps'
"outside joint limits").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .body import JOINT_INDEX as J
from .geometry import unit

#: A joint counts as outside its range when beyond it by more than this (degrees): the
#: refinement's limits are a soft hinge, so an answer may graze a range by a fraction of a degree;
#: a knee bent backwards is tens of degrees past it.
LIMIT_TOLERANCE_DEG = 1.0

#: The angles ``limit_angles`` returns, in order.
LIMIT_NAMES = ("right_knee", "left_knee", "right_elbow", "left_elbow",
               "right_hip_flexion", "left_hip_flexion", "right_hip_abduction", "left_hip_abduction")


@dataclasses.dataclass(frozen=True)
class JointLimits:
    """Ranges of motion (degrees, ``(lowest, highest)``); see the module docstring."""

    knee_deg: tuple = (-10.0, 155.0)
    elbow_deg: tuple = (-10.0, 150.0)
    hip_flexion_deg: tuple = (-30.0, 120.0)
    hip_abduction_deg: tuple = (-30.0, 45.0)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            try:
                lo, hi = (float(a) for a in v)
            except (TypeError, ValueError):
                raise InputError(f"joint limits: {f.name} must be two numbers (lowest, highest), got {v!r}") from None
            if not (np.isfinite(lo) and np.isfinite(hi) and -180.0 <= lo < hi <= 180.0):
                raise InputError(f"joint limits: {f.name} must be -180 <= lowest < highest <= 180 degrees, got {v!r}")
            object.__setattr__(self, f.name, (lo, hi))

    def as_array(self) -> np.ndarray:
        """``[2, 8]`` radians: the lowest and the highest of each angle of ``LIMIT_NAMES``."""
        pairs = [self.knee_deg] * 2 + [self.elbow_deg] * 2 + [self.hip_flexion_deg] * 2 + [self.hip_abduction_deg] * 2
        return np.radians(np.array(pairs, dtype=np.float64).T)


def _cross(a, b, xp):
    return xp.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], -1)


def _dot(a, b, xp):
    return xp.sum(a * b, -1)


def limit_angles(pos, xp=np):
    """The angles of ``LIMIT_NAMES`` (radians) of postures ``pos [..., 14, 3]``: ``[..., 8]``;
    ``xp`` numpy or jax.numpy."""
    p = lambda name: pos[..., J[name], :]                   # noqa: E731
    up = unit(p("NCK") - p("PEL"), xp, additive=True)
    left = p("LSH") - p("RSH")
    left = unit(left - _dot(left, up, xp)[..., None] * up, xp, additive=True)
    forward = _cross(left, up, xp)

    def flexion(a, b, c):                                    # frames.flexion_deg, in radians
        u = unit(p(b) - p(a), xp, additive=True)
        w = unit(p(c) - p(b), xp, additive=True)
        return xp.arctan2(_dot(_cross(u, w, xp), left, xp), _dot(u, w, xp))

    out = [flexion("RHP", "RKN", "RAK"), flexion("LHP", "LKN", "LAK"),
           -flexion("RSH", "REB", "RWR"), -flexion("LSH", "LEB", "LWR")]
    thighs = [p("RKN") - p("RHP"), p("LKN") - p("LHP")]
    out += [xp.arctan2(_dot(t, forward, xp), -_dot(t, up, xp)) for t in thighs]
    for t, outwards in zip(thighs, (-1.0, 1.0)):             # the right thigh's outwards is -left
        f, u = _dot(t, forward, xp), _dot(t, up, xp)
        out.append(xp.arctan2(outwards * _dot(t, left, xp), xp.sqrt(f * f + u * u)))
    return xp.stack(out, -1)


def limit_residuals(pos, limits, sigma, xp=np):
    """``[..., 8]``: each angle's excess beyond its range (``limits [2, 8]`` radians, as
    ``JointLimits.as_array``) in units of ``sigma`` (radians); 0 inside the range."""
    a = limit_angles(pos, xp)
    lo, hi = (xp.reshape(limits[k], (1,) * (a.ndim - 1) + (-1,)) for k in (0, 1))
    return (xp.maximum(a - hi, 0.0) + xp.maximum(lo - a, 0.0)) / sigma


def limit_report(joints3d: np.ndarray, limits: JointLimits = JointLimits(),
                 tolerance_deg: float = LIMIT_TOLERANCE_DEG) -> dict:
    """The frames of ``joints3d [N, 14, 3]`` with a joint outside its range of motion
    (this module's ranges) by more than ``tolerance_deg``: ``frames`` (how many), ``worst_deg`` (the
    largest excess, 0 inside every range) and ``by_angle`` (``LIMIT_NAMES`` -> frames, those with any)."""
    excess = limit_residuals(np.asarray(joints3d, np.float64), limits.as_array(), np.radians(1.0))   # [N, 8] deg
    excess = np.where(np.isfinite(excess), excess, 0.0)
    out_ = excess > tolerance_deg
    counts = out_.sum(0)
    return {"frames": int(out_.any(1).sum()), "worst_deg": float(excess.max(initial=0.0)),
            "by_angle": {name: int(c) for name, c in zip(LIMIT_NAMES, counts) if c}}
