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
in walking the forearm stays flexed forward while the upper arm swings back (docs/design.md,
"Tractability on real walking").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from .._errors import InputError
from .._model.body import BodyModel
from .._model.body import JOINT_INDEX as J
from .._model.frames import flexion_deg, swing_deg, torso_frame, torso_unit
from .._model.walker_priors import ARM_RESIDUALS, WalkerPriors, walker_residuals
from .._settings import check_number


@dataclasses.dataclass(frozen=True)
class Knowledge:
    """One named piece of knowledge.

    ``fn(positions [..., 14, 3], residual [..., 13], body, tol, ctx) -> violation [...]``;
    ``ctx`` may hold ``"forward"``: a reference walking direction ``[..., 3]`` (unit, camera
    frame) that broadcasts against the postures, e.g. the head's facing direction.
    """

    name: str
    fn: Callable
    tolerance: float
    unit: str
    mode: str = "filter"       # "filter" or "penalty"
    weight: float = 1.0        # cost per unit of violation, for penalties

    def violation(self, positions, residual, body: BodyModel, ctx: dict | None = None) -> np.ndarray:
        return self.fn(positions, residual, body, self.tolerance, ctx or {})


def _rigid(pairs):
    def fn(pos, residual, body, tol, ctx):
        worst = 0.0
        for a, b in pairs:
            d = np.linalg.norm(pos[..., J[b], :] - pos[..., J[a], :], axis=-1)
            worst = np.maximum(worst, np.abs(d - body.length(f"{a}-{b}")))
        return np.maximum(worst - tol, 0.0)
    return fn


def _segment_length(pos, residual, body, tol, ctx):
    return np.maximum(np.max(np.abs(residual), axis=-1) - tol, 0.0)


def _knee(pos, residual, body, tol, ctx):
    """Knees flex backwards only (hyperextension up to tol degrees), and at most 160 deg."""
    out, left = 0.0, torso_frame(pos)[2]
    for s in "RL":
        f = flexion_deg(pos, f"{s}HP", f"{s}KN", f"{s}AK", left)
        out = out + np.maximum(-f - tol, 0.0) + np.maximum(f - 160.0, 0.0)
    return out


def _elbow(pos, residual, body, tol, ctx):
    """Elbows flex forwards only (hyperextension up to tol degrees), and at most 160 deg."""
    out, left = 0.0, torso_frame(pos)[2]
    for s in "RL":
        f = -flexion_deg(pos, f"{s}SH", f"{s}EB", f"{s}WR", left)
        out = out + np.maximum(-f - tol, 0.0) + np.maximum(f - 160.0, 0.0)
    return out


def _same_way(s1, s2, band):
    """Degrees by which two swings are both in front of, or both behind, the dead band."""
    front = np.minimum(s1, s2) - band
    back = -np.maximum(s1, s2) - band
    return np.maximum(np.maximum(front, back), 0.0)


def _rule1(pos, residual, body, band, ctx):
    """Rule 1: the two arms are not both in front of / behind the torso; nor are the legs."""
    fw = torso_frame(pos)[0]
    arms = _same_way(swing_deg(pos, "RSH", "REB", fw), swing_deg(pos, "LSH", "LEB", fw), band)
    legs = _same_way(swing_deg(pos, "RHP", "RKN", fw), swing_deg(pos, "LHP", "LKN", fw), band)
    return arms + legs


def _rule2(pos, residual, body, band, ctx):
    """Rule 2: the arm and the leg of one side do not swing the same way at once."""
    out, fw = 0.0, torso_frame(pos)[0]
    for s in "RL":
        out = out + _same_way(swing_deg(pos, f"{s}SH", f"{s}EB", fw), swing_deg(pos, f"{s}HP", f"{s}KN", fw), band)
    return out


def _girdle(pos, residual, body, band, ctx):
    """Single-frame form of rule 3: the shoulder girdle turns with the arms, the pelvis with
    the legs.  The shoulder (hip) of the side whose upper arm (thigh) swings further forward
    is the one ahead along the reference direction.  Violation in degrees: the smaller of the
    girdle's yaw beyond 1 degree and the swing difference beyond ``band``, where they disagree.
    """
    forward = ctx.get("forward")
    if forward is None:
        return np.zeros(pos.shape[:-2])
    _, up, _ = torso_frame(pos)
    f = torso_unit(forward - np.sum(forward * up, -1, keepdims=True) * up)
    out = 0.0
    for r, l, r2, l2 in (("RSH", "LSH", "REB", "LEB"), ("RHP", "LHP", "RKN", "LKN")):
        line = pos[..., J[r], :] - pos[..., J[l], :]
        yaw = np.degrees(np.arcsin(np.clip(np.sum(torso_unit(line) * f, -1), -1, 1)))
        sw = lambda a, b: np.degrees(np.arcsin(np.clip(np.sum(torso_unit(pos[..., J[b], :] - pos[..., J[a], :]) * f, -1), -1, 1)))  # noqa: E731
        diff = sw(r, r2) - sw(l, l2)
        disagree = np.sign(yaw) * np.sign(diff) < 0
        amount = np.minimum(np.abs(yaw) - 1.0, np.abs(diff) - band)
        out = out + np.where(disagree, np.maximum(amount, 0.0), 0.0)
    return out


def _limb_plane(pos, residual, body, band, ctx):
    """Single-frame form of rule 4: each limb moves in a plane parallel to the walking
    direction.  Degrees by which a thigh or shank leaves the sagittal plane (spanned by the
    reference direction and the torso's up) beyond ``band``.  An upper arm hangs outwards by
    up to 20 degrees more but not inwards, into the body, beyond ``band``; a forearm, which
    crosses in front of the body in arm swing, may point 20 degrees inwards or 25 outwards
    beyond ``band``.  This sees the lateral flips of a side view, where the camera's depth
    axis is the body's lateral axis.
    """
    forward = ctx.get("forward")
    if forward is None:
        return np.zeros(pos.shape[:-2])
    _, up, _ = torso_frame(pos)
    right = torso_unit(np.cross(np.broadcast_to(forward, up.shape), up))   # the body's right

    def outward(a, b, sign):
        seg = torso_unit(pos[..., J[b], :] - pos[..., J[a], :])
        return np.degrees(np.arcsin(np.clip(sign * np.sum(seg * right, -1), -1.0, 1.0)))

    out = 0.0
    for s, sign in (("R", 1.0), ("L", -1.0)):
        for a, b in ((f"{s}HP", f"{s}KN"), (f"{s}KN", f"{s}AK")):
            out = out + np.maximum(np.abs(outward(a, b, sign)) - band, 0.0)
        for a, b, inward, outwards in ((f"{s}SH", f"{s}EB", 0.0, 20.0), (f"{s}EB", f"{s}WR", 20.0, 25.0)):
            ang = outward(a, b, sign)
            out = out + np.maximum(-ang - inward - band, 0.0) + np.maximum(ang - outwards - band, 0.0)
    return out


def _counter_swing(pos, residual, body, band, ctx):
    """Rules 1 and 2 in differential form: the arm ahead is the one opposite the leg ahead.

    ``dl`` = right thigh's swing - left thigh's, ``da`` = right upper arm's - left's (degrees).
    Real walkers lean their torso, so both thighs may swing "forward" of the torso's frontal
    plane at once (docs/design.md, "What smoothness can and cannot decide"); the *difference* of the two sides cancels that bias.
    Violation where ``dl`` and ``da`` have the same sign: the smaller magnitude beyond ``band``.
    """
    fw = torso_frame(pos)[0]
    dl = swing_deg(pos, "RHP", "RKN", fw) - swing_deg(pos, "LHP", "LKN", fw)
    da = swing_deg(pos, "RSH", "REB", fw) - swing_deg(pos, "LSH", "LEB", fw)
    return np.where(dl * da > 0, np.maximum(np.minimum(np.abs(dl), np.abs(da)) - band, 0.0), 0.0)


def _thigh_plane(pos, residual, body, band, ctx):
    """Single-frame form of rule 4 for the thighs: each thigh's angle out of the torso's
    sagittal plane (ab/adduction, degrees; the plane normal is the shoulder line) stays within
    ``band``.  Violation: the summed excess of both thighs.  Needs no reference direction: a
    thigh mirrored in depth swings sideways, which this sees where smoothness cannot.
    """
    _, _, left = torso_frame(pos)
    out = 0.0
    for s in "RL":
        seg = torso_unit(pos[..., J[f"{s}KN"], :] - pos[..., J[f"{s}HP"], :])
        out = out + np.maximum(np.abs(np.degrees(np.arcsin(np.clip(np.sum(seg * left, -1), -1, 1)))) - band, 0.0)
    return out


#: Knowledge measured to hold on real walking (CMU 07_03, 08_08, 16_15; docs/design.md, "What
#: smoothness can and cannot decide"), for
#: ``default_knowledge(rules="real")``: (name, function, tolerance in degrees, weight per degree),
#: all penalties.
REAL_WALKING_PENALTIES = (
    ("counter_swing", _counter_swing, 3.0, 1.0),
    ("thigh_plane", _thigh_plane, 10.0, 3.0),
)


#: The walker-frame tolerances of the discrete stage: the refinement's, with the swings' and the
#: forearms' out-of-plane tolerance twice as wide.  A candidate lies exactly on the noisy rays, so
#: its swing scatters more than a refined posture's; with the refinement's tolerances (then
#: 18 +- 7 degrees for the thighs) the noise-free front view of CMU 07_03 went from 13.8 to 22.0
#: mm, with twice them 13.6 mm.  A real forearm leaves the sagittal plane by up to 30 degrees (CMU
#: 08_08's right one): at 12 degrees the head-on view of 08_08 took a flat, mirrored wrist for it
#: (noise-free 3.1 -> 5.4 mm, 1 px 17.2 -> 23.9 mm); at 24 it is 3.1 and 17.4 mm, while the
#: wrist flips seen from the back-right stay caught (07_03 from 120 degrees 10.4 mm either way).
#: The shoulder girdle's tolerance is twice as wide too (15.4 degrees): its turn swings with the
#: arms, by up to 26 degrees on Bandai's "giant" (``walker_priors``), and at the refinement's 7.7
#: the discrete stage took a shoulder's other depth head-on and from behind wherever the girdle
#: turned far (noise-free from 1 m: "giant" head-on 15.9 -> 8.7 mm, "sad" 11.7 -> 4.3); a flipped
#: girdle, 2 radians off, still costs about 280 a frame.
def discrete_priors(priors: WalkerPriors) -> WalkerPriors:
    """The discrete stage's tolerances of the refinement's ``priors`` (see ``DISCRETE_PRIORS``)."""
    return dataclasses.replace(priors, arm_swing_deg=2.0 * priors.arm_swing_deg,
                               thigh_swing_deg=2.0 * priors.thigh_swing_deg, forearm_deg=2.0 * priors.forearm_deg,
                               shoulder_girdle_deg=2.0 * priors.shoulder_girdle_deg)


DISCRETE_PRIORS = discrete_priors(WalkerPriors())


#: Scale (tolerances) of the upper arms' Cauchy loss in the discrete stage (``walker_terms``).
#: A walker's arms leave the torso's plane by more over a stride than the traits' spread allows:
#: Bandai's "masculine" take, 18-39 degrees out, took the mirror of its arms in half the frames
#: under squares, since there both depths lie tolerances away from the walker's mean and the
#: square charged the truth more than smoothness could pay back (noise-free front-right: 14.6
#: mm; with Cauchy's loss 3.0).  At 1.0 "giant" did better (6.3 mm against 9.2) but "active"
#: lost an arm (10.6 mm, measured before the elbow's own front, with which 1.5 keeps it at 7.0);
#: at 2.0 "giant" kept less (10.2); at 3.0 "masculine" is mirrored again (13.8 mm).
ARM_CAUCHY = 1.5


def walker_terms(r: np.ndarray) -> np.ndarray:
    """The discrete stage's cost per walker-frame residual ``r [..., N_RESIDUALS]`` (units of the
    tolerances): ``0.5 r^2``, except the upper arms' ``0.5 c^2 log(1 + r^2 / c^2)``
    (``c = ARM_CAUCHY``), equal near 0 and flat where both depths of an arm are far out, so that
    smoothness decides there."""
    q = 0.5 * r * r
    c2 = ARM_CAUCHY * ARM_CAUCHY
    q[..., ARM_RESIDUALS] = 0.5 * c2 * np.log1p(r[..., ARM_RESIDUALS] ** 2 / c2)
    return q


def _walker_frame(pos, residual, body, tol, ctx):
    """The knowledge in the walker's own frame (``walker_priors``): ``walker_terms`` of its
    residuals (in units of their tolerances, ``ctx["priors"]``, else ``DISCRETE_PRIORS``), summed,
    in the frame ``ctx["up"]``, ``ctx["walker_forward"]``; 0 without one.  The continuous
    refinement fits the same residuals in least squares."""
    up, forward = ctx.get("up"), ctx.get("walker_forward")
    if up is None or forward is None:
        return np.zeros(pos.shape[:-2])
    priors = ctx.get("priors", DISCRETE_PRIORS)
    r = walker_residuals(pos, up, np.broadcast_to(forward, pos.shape[:-2] + (3,)), priors)
    return np.sum(walker_terms(r), axis=-1)


def _neck_ahead(pos, residual, body, tol, ctx):
    """The shoulders' midpoint does not lie ahead of the neck: metres by which it lies more than
    ``tol`` in front of NCK along the walker's forward ``ctx["walker_forward"]``; 0 without one.

    Both shoulders taken at their other depth keep every held length, the girdle along the
    walker's left and the torso's lean, so nothing else sees the pair; seen head-on from above
    it is what the smoothest path took for CMU 16_15 (docs/design.md, "Accuracy").  It moves the
    shoulders' midpoint from 1.6 cm behind CMU's neck joint to 3.8 cm ahead of it.  The rule
    holds for a neck at or ahead of the shoulder line (CMU, OpenPose, COCO and MediaPipe's
    synthesised neck), not for one placed at C7, behind the shoulders."""
    forward = ctx.get("walker_forward")
    if forward is None:
        return np.zeros(pos.shape[:-2])
    mid = 0.5 * (pos[..., J["RSH"], :] + pos[..., J["LSH"], :]) - pos[..., J["NCK"], :]
    return np.maximum(np.sum(mid * forward, axis=-1) - tol, 0.0)


#: The one-sided shoulder rule (``_neck_ahead``) of ``rules="walker"``: tolerance (m) and unary
#: cost per metre beyond it.  At 1000 per metre, the pair of flipped shoulders of CMU 16_15 seen
#: head-on from 2.5 m pays about 28 a frame (3.8 cm ahead, less the 1 cm tolerance).
NECK_AHEAD_TOL, NECK_AHEAD_WEIGHT = 0.01, 1000.0


#: Unary cost per unit of the walker-frame knowledge (``_walker_frame``) with ``rules="walker"``.
#: At 10 a girdle taken the wrong way round (the far shoulder for the near one) costs ~400, a
#: thigh 10 degrees out of the sagittal plane ~15: noise-free CMU 07_03 from the side went from
#: 55 mm to 9 mm, from the front from 64 to 18 mm, front-right unchanged (4.4 mm).
WALKER_WEIGHT = 10.0


def default_knowledge(
    rigid_tol: float = 0.025,
    length_tol: float = 0.05,
    hyperextension_deg: float = 5.0,
    dead_band_deg: float = 10.0,
    rules: str = "both",
    penalty_band_deg: float = 0.0,
    rule_weight: float = 1.0,
) -> tuple[Knowledge, ...]:
    """The default knowledge, in the order it is applied.

    Physiology (segment lengths, rigid torso and hip, knee and elbow limits) is always a hard
    filter.  ``rules`` says how the walking rules (1, 2 and the girdle form of 3) act:
    ``"filter"`` removes postures beyond ``dead_band_deg`` (rules 1-2 only); ``"penalty"`` adds ``rule_weight``
    per degree beyond ``penalty_band_deg`` to the unary cost; ``"both"`` (the default) does
    both, so grossly wrong postures go and borderline ones pay; ``"off"`` ignores them;
    ``"real"`` replaces them by ``REAL_WALKING_PENALTIES`` (rules 1-2 in differential form and
    the thighs' plane of motion, rule 4), penalties that hold on real captured walking, where
    the torso leans and rules 1-2 relative to the torso's frontal plane fail; ``"walker"`` adds
    to those the knowledge in the walker's own frame (``_walker_frame``, weight
    ``WALKER_WEIGHT``, and the shoulders behind the neck, ``_neck_ahead``), which needs the frame
    (``build_candidates(walker_frame=...)``).
    Penalties are the default because real walkers bend the rules (docs/design.md, "What
    smoothness can and cannot decide"): a hard
    filter tight enough to see a small swing removes the true posture of a slow walk.
    """
    if rules not in ("filter", "penalty", "both", "off", "real", "walker"):
        raise InputError(f"rules must be 'filter', 'penalty', 'both', 'off', 'real' or 'walker', got {rules!r}")
    rigid_tol, length_tol, hyperextension_deg, dead_band_deg, penalty_band_deg, rule_weight = (
        check_number(name, v) for name, v in (
            ("rigid_tol", rigid_tol), ("length_tol", length_tol), ("hyperextension_deg", hyperextension_deg),
            ("dead_band_deg", dead_band_deg), ("penalty_band_deg", penalty_band_deg),
            ("rule_weight", rule_weight)))
    out = [
        Knowledge("segment_length", _segment_length, length_tol, "m"),
        Knowledge("rigid_torso", _rigid([("RSH", "LSH"), ("RSH", "PEL"), ("LSH", "PEL")]), rigid_tol, "m"),
        Knowledge("rigid_hip", _rigid([("RHP", "LHP")]), rigid_tol, "m"),
        Knowledge("knee_limit", _knee, hyperextension_deg, "deg"),
        Knowledge("elbow_limit", _elbow, hyperextension_deg, "deg"),
    ]
    walking = (("walking_rule_1", _rule1), ("walking_rule_2", _rule2), ("girdle_swing", _girdle),
               ("limb_plane", _limb_plane))
    if rules in ("filter", "both"):
        # The girdle's yaw rests on the depths of joints whose segments lie nearly in the image
        # plane, the most noise-sensitive depths there are: it is never a hard filter.
        out += [Knowledge(name, fn, dead_band_deg, "deg") for name, fn in walking if name != "girdle_swing"]
    if rules in ("penalty", "both"):
        out += [Knowledge(f"{name}_penalty", fn, penalty_band_deg, "deg", "penalty", rule_weight)
                for name, fn in walking]
    if rules in ("real", "walker"):
        out += [Knowledge(name, fn, tol, "deg", "penalty", weight * rule_weight)
                for name, fn, tol, weight in REAL_WALKING_PENALTIES]
    if rules == "walker":
        out.append(Knowledge("walker_frame", _walker_frame, 0.0, "sigma^2", "penalty", WALKER_WEIGHT * rule_weight))
        out.append(Knowledge("neck_ahead", _neck_ahead, NECK_AHEAD_TOL, "m", "penalty", NECK_AHEAD_WEIGHT * rule_weight))
    return tuple(out)
