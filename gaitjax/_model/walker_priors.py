"""Knowledge in the walker's own frame, one formula for the discrete and the continuous stage.

``up`` (unit) and ``forward`` (unit, horizontal) come from the sequence (``walker_frame``);
``lateral = forward x up`` is the walker's right (the upper arms take the torso's,
``forward x`` the pelvis-neck axis).  Each residual is an angle (radians, as the
sine of it) in units of its tolerance; the discrete stage adds ``weight x sum walker_terms(r)``
(``knowledge.py``: ``0.5 r^2``, Cauchy's loss for the upper arms) to a candidate's unary cost,
the continuous refinement takes the residuals themselves.

=====================  ======================================================  ==================
residuals              what holds on real walking (CMU 07_03, 08_08, 16_15)      default tolerance
=====================  ======================================================  ==================
legs (4)               thigh and shank out of the sagittal plane: -7..0 deg      5.7 deg
                       mean, 2-6 deg spread
arms (2)               upper arm outwards of the torso's sagittal plane (its     6.5 +- 6 deg
                       right: forward x the pelvis-neck axis; the arm hangs
                       from the girdle, so a walker leaning sideways does not
                       read as one arm in, one out): 4.1-10.6 deg mean, pooled
                       6.6, spread 1.7-3.9 (the walks' means differ as much:
                       at 4.6 deg, 07_03's arms, 9-10.6 out, were mirrored).
                       Against gravity's right, CMU 16_15 (leaning 2.7 deg)
                       reads 2.2 and 9.0 deg
forearms (2 + 2)       forearm (elbow to wrist) outwards of the sagittal         6 +- 12 deg
                       plane: -4..14 deg mean, 2-15 deg spread; and the          (bend: none
                       elbow flexes forwards: the forearm along the upper        behind, 6 deg)
                       arm's own front (forward less its component along
                       the upper arm) is never negative (along forward
                       alone, an arm pumped forwards, the forearm up, read
                       as bent backwards).  A wrist mirrored in depth bends it
                       backwards head-on and from behind, and turns it
                       20-80 deg out of the plane from the back-right
                       (120-135 deg)
torso (2)              NCK-PEL from up, sideways and forwards: lean 0-1 deg      3.4 deg (1.15 fwd)
girdles (6)            RSH->LSH and RHP->LHP along -lateral: yaw 4 +- 3 deg;     shoulders 7.7,
                       a flipped girdle (the far shoulder taken for the near     hips 5.7 deg
                       one) is off by 2 (radians), not by an angle.  Over the
                       15 walks of the sweeps (CMU and Bandai Namco's 12
                       styles, mocap truth) the shoulders' RMS about the
                       walker's left is 3.7-15.6 deg, pooled 7.7; the hips'
                       3.5-12.5, pooled 7.1 (kept at CMU's 5.7: at 7.1 CMU
                       16_15 walking away lost 1 mm)
swings (2)             the mean fore-aft swing of the two upper arms, and of     -5 +- 6 deg (arms)
                       the two thighs (rules 1-2 in the walker's frame: the      9 +- 12 deg
                       sides swing in anti-phase about a mean): arms -1.6 to     (thighs)
                       -9.5 deg, sd 1.4-4; thighs 16.6 to 19.2, sd 4.7-6 on
                       CMU's hip joints, about 0 on the synthetic walker's (so
                       the thighs' band covers both).  A limb mirrored in
                       depth (swinging back for forwards) moves it by its
                       whole swing, 15-25 deg
=====================  ======================================================  ==================
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .body import JOINT_INDEX as J
from .geometry import unit

LEGS = ((J["RHP"], J["RKN"], 1.0), (J["RKN"], J["RAK"], 1.0), (J["LHP"], J["LKN"], -1.0), (J["LKN"], J["LAK"], -1.0))
ARMS = ((J["RSH"], J["REB"], 1.0), (J["LSH"], J["LEB"], -1.0))
#: (shoulder, elbow, wrist, sign of the walker's outwards along ``lateral``)
FOREARMS = ((J["RSH"], J["REB"], J["RWR"], 1.0), (J["LSH"], J["LEB"], J["LWR"], -1.0))
GIRDLES = ((J["RSH"], J["LSH"]), (J["RHP"], J["LHP"]))
#: The pairs whose mean fore-aft swing is held (upper arms, thighs): ``(right, left)`` segments.
SWINGS = (((J["RSH"], J["REB"]), (J["LSH"], J["LEB"])), ((J["RHP"], J["RKN"]), (J["LHP"], J["LKN"])))
#: Where the upper arms' residuals (right, left) lie in ``walker_residuals``.
ARM_RESIDUALS = slice(len(LEGS), len(LEGS) + len(ARMS))
#: Where the forearms' residuals (plane, bend; right then left) lie in ``walker_residuals``.
FOREARM_RESIDUALS = slice(len(LEGS) + len(ARMS), len(LEGS) + len(ARMS) + 2 * len(FOREARMS))
N_RESIDUALS = len(LEGS) + len(ARMS) + 2 * len(FOREARMS) + 2 + 3 * len(GIRDLES) + len(SWINGS)
#: The knowledge's items by name and their rows in ``walker_residuals`` (a girdle's three rows are
#: one item, its direction's error): what ``knowledge_held`` reports.
_ITEM_ROWS = (("right_thigh_plane", 1), ("right_shank_plane", 1), ("left_thigh_plane", 1), ("left_shank_plane", 1),
              ("right_upper_arm_out", 1), ("left_upper_arm_out", 1),
              ("right_forearm_plane", 1), ("right_elbow_bend", 1), ("left_forearm_plane", 1), ("left_elbow_bend", 1),
              ("torso_lean_sideways", 1), ("torso_lean_forwards", 1), ("shoulder_girdle", 3), ("pelvis_girdle", 3),
              ("arm_swing", 1), ("thigh_swing", 1))
ITEMS = tuple((name, slice(int(end) - k, int(end)))
              for (name, k), end in zip(_ITEM_ROWS, np.cumsum([k for _, k in _ITEM_ROWS])))
#: An item holds in a frame while it is within this many of its tolerances.
HELD_WITHIN = 3.0


@dataclasses.dataclass(frozen=True)
class WalkerPriors:
    """Means and tolerances (degrees) of the walker-frame knowledge; see the module docstring.
    ``*_out_deg``, ``lean_forward_deg`` and ``*_swing_mean_deg`` are a walker's traits (means
    over the walk); the rest are tolerances."""

    plane_deg: float = 5.7
    arm_out_deg: float = 6.5
    arm_deg: float = 6.0
    lean_deg: float = 3.4
    lean_forward_deg: float = 1.15
    pelvis_girdle_deg: float = 5.7
    shoulder_girdle_deg: float = 7.7
    arm_swing_mean_deg: float = -5.0
    arm_swing_deg: float = 6.0
    thigh_swing_mean_deg: float = 9.0
    thigh_swing_deg: float = 12.0
    forearm_out_deg: float = 6.0
    forearm_deg: float = 12.0
    elbow_back_deg: float = 6.0
    thigh_out_deg: float = 0.0
    shank_out_deg: float = 0.0
    lean_forward_tol_deg: float = 3.4

    def as_array(self) -> np.ndarray:
        """The numbers in field order (``WalkerPriors(*array)`` rebuilds it, also from JAX values)."""
        return np.array([getattr(self, f.name) for f in dataclasses.fields(self)], dtype=np.float64)

    def widened(self, factor: float) -> "WalkerPriors":
        """Every tolerance times ``factor`` (the means stay)."""
        return dataclasses.replace(self, plane_deg=self.plane_deg * factor, arm_deg=self.arm_deg * factor,
                                   lean_deg=self.lean_deg * factor, pelvis_girdle_deg=self.pelvis_girdle_deg * factor,
                                   shoulder_girdle_deg=self.shoulder_girdle_deg * factor,
                                   arm_swing_deg=self.arm_swing_deg * factor,
                                   thigh_swing_deg=self.thigh_swing_deg * factor,
                                   forearm_deg=self.forearm_deg * factor, elbow_back_deg=self.elbow_back_deg * factor,
                                   lean_forward_tol_deg=self.lean_forward_tol_deg * factor)


def walker_residuals(pos, up, forward, priors: WalkerPriors = WalkerPriors(), xp=np):
    """Residuals ``[..., 14]`` of postures ``pos [..., 14, 3]``; ``up [3]``, ``forward [..., 3]``
    broadcasting against the postures' leading axes; ``xp`` numpy or jax.numpy."""
    rad = np.pi / 180.0                     # priors' fields may be JAX values: only xp functions below
    up = xp.broadcast_to(xp.asarray(up), forward.shape)
    lat = xp.cross(forward, up)
    units = {}

    def seg(a, b):                          # each segment's unit vector once (the swings reuse them)
        if (a, b) not in units:
            units[a, b] = unit(pos[..., b, :] - pos[..., a, :], xp)
        return units[a, b]

    out = []
    for k, (a, b, sign) in enumerate(LEGS):
        mean = priors.thigh_out_deg if k % 2 == 0 else priors.shank_out_deg
        out.append((sign * xp.sum(seg(a, b) * lat, -1) - xp.sin(mean * rad)) / (priors.plane_deg * rad))
    t = seg(J["PEL"], J["NCK"])
    # an upper arm hangs from the shoulder girdle: its outwards is the torso's, not gravity's
    lat_torso = unit(xp.cross(forward, t), xp)
    for a, b, sign in ARMS:
        s = sign * xp.sum(seg(a, b) * lat_torso, -1)
        out.append((s - xp.sin(priors.arm_out_deg * rad)) / (priors.arm_deg * rad))
    for a, b, c, sign in FOREARMS:
        fore = seg(b, c)
        out.append((sign * xp.sum(fore * lat, -1) - xp.sin(priors.forearm_out_deg * rad)) / (priors.forearm_deg * rad))
        # the elbow flexes forwards: the forearm turns towards the upper arm's own front (forward
        # less its component along the upper arm), never behind it
        upper = seg(a, b)
        front = unit(forward - xp.sum(forward * upper, -1, keepdims=True) * upper, xp)
        out.append(xp.maximum(-xp.sum(fore * front, -1), 0.0) / (priors.elbow_back_deg * rad))
    out.append(xp.sum(t * lat, -1) / (priors.lean_deg * rad))
    out.append((xp.sum(t * forward, -1) - xp.sin(priors.lean_forward_deg * rad)) / (priors.lean_forward_tol_deg * rad))
    for (a, b), tol in zip(GIRDLES, (priors.shoulder_girdle_deg, priors.pelvis_girdle_deg)):
        g = seg(a, b) + lat
        for k in range(3):
            out.append(g[..., k] / (tol * rad))
    swings = ((priors.arm_swing_mean_deg, priors.arm_swing_deg), (priors.thigh_swing_mean_deg, priors.thigh_swing_deg))
    for (right, left), (mean, tol) in zip(SWINGS, swings):
        half = 0.5 * (xp.sum(seg(*right) * forward, -1) + xp.sum(seg(*left) * forward, -1))
        out.append((half - xp.sin(mean * rad)) / (tol * rad))
    return xp.stack(out, axis=-1)


def knowledge_held(pos, up, forward, priors: WalkerPriors = WalkerPriors(), within: float = HELD_WITHIN) -> dict:
    """Where the walking knowledge did not hold in postures ``pos [N, 14, 3]`` (``up [3]``,
    ``forward [N, 3]`` as ``walker_residuals``'): each item's error in units of its tolerance
    (``ITEMS``; a girdle's the norm of its three rows), and the items beyond ``within`` of them.

    Returns ``{"within": within, "frames": how many frames have an item beyond, "by_item":
    {item: frames beyond}, "per_frame": [[items beyond] per frame]}`` (JSON-ready)."""
    r = np.abs(walker_residuals(np.asarray(pos, dtype=np.float64), np.asarray(up, dtype=np.float64),
                                np.asarray(forward, dtype=np.float64), priors))
    err = np.sqrt(np.add.reduceat(r * r, [rows.start for _, rows in ITEMS], axis=-1))    # [N, items]
    beyond = ~(err <= within)                                              # NaN postures count as beyond
    names = [name for name, _ in ITEMS]
    return {"within": float(within), "frames": int(beyond.any(-1).sum()),
            "by_item": {name: int(n) for name, n in zip(names, beyond.sum(0)) if n},
            "per_frame": [[names[k] for k in np.flatnonzero(row)] for row in beyond]}
