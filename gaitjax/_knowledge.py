"""Knowledge that prunes the interpretation tree (paper II-A): physiology and walking rules 1-2.

Each piece of knowledge is a named pure function ``postures -> violation`` (>= 0, in the
rule's own unit: metres or degrees beyond its tolerance; 0 means satisfied).  Used as a hard
*filter* it removes every posture with a positive violation; used as a *penalty* it adds
``weight * violation`` to the posture's unary cost, which the searches take unchanged.

Torso frame of a posture: ``up = NCK - PEL``, ``left = LSH - RSH`` (made orthogonal to up),
``forward = left x up``; for a person facing the camera, forward is -z.  A limb's *swing* is
the signed angle (degrees) of its upper segment (upper arm, thigh) out of the torso's frontal
plane, positive forwards.  It is "in front" beyond ``+dead_band`` and "behind" below
``-dead_band``; in between it is neither.  Swing is defined by the upper segment on purpose:
in walking the forearm stays flexed forward while the upper arm swings back (DESIGN.md 4a).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ._body import JOINT_INDEX as J
from ._body import BodyModel

EPS = 1e-12


def _unit(v):
    return v / (np.linalg.norm(v, axis=-1, keepdims=True) + EPS)


def torso_frame(pos: np.ndarray):
    """Unit (forward, up, left) vectors ``[..., 3]`` of postures ``[..., 14, 3]``."""
    up = _unit(pos[..., J["NCK"], :] - pos[..., J["PEL"], :])
    left = pos[..., J["LSH"], :] - pos[..., J["RSH"], :]
    left = _unit(left - np.sum(left * up, -1, keepdims=True) * up)
    return np.cross(left, up), up, left


def swing_deg(pos: np.ndarray, upper: str, lower: str) -> np.ndarray:
    """Signed forward swing (degrees) of segment upper->lower out of the frontal plane."""
    forward, _, _ = torso_frame(pos)
    seg = _unit(pos[..., J[lower], :] - pos[..., J[upper], :])
    return np.degrees(np.arcsin(np.clip(np.sum(seg * forward, -1), -1.0, 1.0)))


def flexion_deg(pos: np.ndarray, a: str, b: str, c: str) -> np.ndarray:
    """Signed flexion (degrees) at joint b of the chain a-b-c about the torso's left axis.

    Positive when segment b->c turns backwards relative to a->b (a knee's natural flexion),
    negative when it turns forwards (an elbow's natural flexion).
    """
    _, _, left = torso_frame(pos)
    u = _unit(pos[..., J[b], :] - pos[..., J[a], :])
    w = _unit(pos[..., J[c], :] - pos[..., J[b], :])
    return np.degrees(np.arctan2(np.sum(np.cross(u, w) * left, -1), np.sum(u * w, -1)))


@dataclasses.dataclass(frozen=True)
class Knowledge:
    """One named piece of knowledge.

    ``fn(positions [..., 14, 3], residual [..., 13], body, tol) -> violation [...]``.
    """

    name: str
    fn: Callable
    tolerance: float
    unit: str
    mode: str = "filter"       # "filter" or "penalty"
    weight: float = 1.0        # cost per unit of violation, for penalties

    def violation(self, positions, residual, body: BodyModel) -> np.ndarray:
        return self.fn(positions, residual, body, self.tolerance)


def _rigid(pairs):
    def fn(pos, residual, body, tol):
        worst = 0.0
        for a, b in pairs:
            d = np.linalg.norm(pos[..., J[b], :] - pos[..., J[a], :], axis=-1)
            worst = np.maximum(worst, np.abs(d - body.length(f"{a}-{b}")))
        return np.maximum(worst - tol, 0.0)
    return fn


def _segment_length(pos, residual, body, tol):
    return np.maximum(np.max(np.abs(residual), axis=-1) - tol, 0.0)


def _knee(pos, residual, body, tol):
    """Knees flex backwards only (hyperextension up to tol degrees), and at most 160 deg."""
    out = 0.0
    for s in "RL":
        f = flexion_deg(pos, f"{s}HP", f"{s}KN", f"{s}AK")
        out = out + np.maximum(-f - tol, 0.0) + np.maximum(f - 160.0, 0.0)
    return out


def _elbow(pos, residual, body, tol):
    """Elbows flex forwards only (hyperextension up to tol degrees), and at most 160 deg."""
    out = 0.0
    for s in "RL":
        f = -flexion_deg(pos, f"{s}SH", f"{s}EB", f"{s}WR")
        out = out + np.maximum(-f - tol, 0.0) + np.maximum(f - 160.0, 0.0)
    return out


def _same_way(s1, s2, band):
    """Degrees by which two swings are both in front of, or both behind, the dead band."""
    front = np.minimum(s1, s2) - band
    back = -np.maximum(s1, s2) - band
    return np.maximum(np.maximum(front, back), 0.0)


def _rule1(pos, residual, body, band):
    """Rule 1: the two arms are not both in front of / behind the torso; nor are the legs."""
    arms = _same_way(swing_deg(pos, "RSH", "REB"), swing_deg(pos, "LSH", "LEB"), band)
    legs = _same_way(swing_deg(pos, "RHP", "RKN"), swing_deg(pos, "LHP", "LKN"), band)
    return arms + legs


def _rule2(pos, residual, body, band):
    """Rule 2: the arm and the leg of one side do not swing the same way at once."""
    out = 0.0
    for s in "RL":
        out = out + _same_way(swing_deg(pos, f"{s}SH", f"{s}EB"), swing_deg(pos, f"{s}HP", f"{s}KN"), band)
    return out


def default_knowledge(
    rigid_tol: float = 0.025,
    length_tol: float = 0.05,
    hyperextension_deg: float = 5.0,
    dead_band_deg: float = 5.0,
    rules: str = "filter",
    rule_weight: float = 1.0,
) -> tuple[Knowledge, ...]:
    """The default knowledge, in the order it is applied.

    ``rules`` says how walking rules 1-2 act: ``"filter"`` (the paper), ``"penalty"`` (a unary
    cost of ``rule_weight`` per degree beyond the dead band) or ``"off"``.
    """
    if rules not in ("filter", "penalty", "off"):
        raise ValueError(f"rules must be 'filter', 'penalty' or 'off', got {rules!r}")
    for name, v in (("rigid_tol", rigid_tol), ("length_tol", length_tol),
                    ("hyperextension_deg", hyperextension_deg), ("dead_band_deg", dead_band_deg),
                    ("rule_weight", rule_weight)):
        if not np.isfinite(v) or v < 0:
            raise ValueError(f"{name} must be a non-negative number, got {v}")
    out = [
        Knowledge("segment_length", _segment_length, length_tol, "m"),
        Knowledge("rigid_torso", _rigid([("RSH", "LSH"), ("RSH", "PEL"), ("LSH", "PEL")]), rigid_tol, "m"),
        Knowledge("rigid_hip", _rigid([("RHP", "LHP")]), rigid_tol, "m"),
        Knowledge("knee_limit", _knee, hyperextension_deg, "deg"),
        Knowledge("elbow_limit", _elbow, hyperextension_deg, "deg"),
    ]
    if rules != "off":
        out += [
            Knowledge("walking_rule_1", _rule1, dead_band_deg, "deg", rules, rule_weight),
            Knowledge("walking_rule_2", _rule2, dead_band_deg, "deg", rules, rule_weight),
        ]
    return tuple(out)
