"""The segment lengths as unknowns of the refinement (``RefineSettings.fit_lengths``).

A detector defines its joints its own way (COCO's and MediaPipe's hips sit towards the outside
of the thigh, the shoulders outside the joint; ``_model.detector_offsets``), so lengths given
from a tape or a height do not fit its points, and a rigid torso held to them tilts to make the
girdles look as wide as the points say.  With ``fit_lengths`` the refinement estimates one change
``delta`` per group of ``LENGTH_GROUPS`` (left and right together) for the whole sequence, each
frame's segments held to ``given + delta`` (within ``bone_sigma`` etc. as before), and ``delta``
held to the prior's mean (0, or the detector's offsets) within the group's tolerance: a few cm
for the girdles, less for the long bones.

Each change is also bounded, at ``RefineSettings.length_bound`` tolerances about the prior's mean
(``centre ± bound``): beyond it a change costs its excess in units of 0.2 mm (``BOUND_SIGMA``), a stiff
hinge like the joints' limits.  Inside the bounds it costs nothing, so an optimum there is the
unbounded fit's.  Without a bound, 100 frames of a real detector's correlated error moved a hip
width by 209 mm (seven tolerances) against one prior row a window.

One camera sees no metres: the 2-D points are the same for a walker 4 % smaller and 4 % nearer,
and the accelerations' prior prefers the smaller one (its accelerations are 4 % smaller).  So the
stature that the lengths add up to (``STATURE``: neck-pelvis, thigh and shank) is held to the
given one within ``stature_tol`` (5 mm): the given lengths set the walker's size, the fit reshapes
them (a detector's hips sit higher, which moves length from the torso to the thigh, not the
stature).  Without it, a synthetic walker whose girdles are 6 cm wider than given came out 4 %
small and 200 mm too near.

The lengths couple every frame, a bordered ("arrow-head") system that ``TimeBandedNormal``
solves by the Schur complement over the ``G = 9`` changes on top of the banded factorisation.
Windows of a long sequence each fit their own ``delta``; after each round the sequence's is the
frame-weighted mean of the windows', which the next round starts from, and the last round holds
every window to it (so the answer has one set of lengths).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._model.body import JOINT_INDEX, SEGMENT_NAMES, BodyModel
from .refine_problem import HELD

#: ``(name, segments, kind)``: the groups whose lengths change together; ``kind`` picks the
#: tolerance (``RefineSettings.girdle_tol``, ``torso_tol``, ``limb_tol``).
LENGTH_GROUPS = (
    ("neck-shoulder", ("NCK-RSH", "NCK-LSH"), "girdle"),
    ("shoulder width", ("RSH-LSH",), "girdle"),
    ("neck-pelvis", ("NCK-PEL",), "torso"),
    ("upper arm", ("RSH-REB", "LSH-LEB"), "limb"),
    ("forearm", ("REB-RWR", "LEB-LWR"), "limb"),
    ("pelvis-hip", ("PEL-RHP", "PEL-LHP"), "girdle"),
    ("hip width", ("RHP-LHP",), "girdle"),
    ("thigh", ("RHP-RKN", "LHP-LKN"), "limb"),
    ("shank", ("RKN-RAK", "LKN-LAK"), "limb"),
)
GROUP_NAMES = tuple(name for name, _, _ in LENGTH_GROUPS)
#: The groups ``RefineSettings.girdles="fit"`` fits (the rest held at the given lengths).
GIRDLES = tuple(name for name, _, kind in LENGTH_GROUPS if kind == "girdle")
#: The groups whose sum is the stature the prior holds (the walker's size).
STATURE = ("neck-pelvis", "thigh", "shank")
#: Tolerance (m) to which the last round of a multi-window sequence holds each window's change
#: to the sequence's.
HOLD_TOL = 1e-4
#: Tolerance (m) of the girdles' ties (``girdle_ties``): the neck stays on the shoulders' girdle and
#: the pelvis on the hips', as in the rigid torso the given lengths make.
TIE_TOL = 1e-3
#: ``(side, width)``: the groups each tie holds together.
TIES = (("neck-shoulder", "shoulder width"), ("pelvis-hip", "hip width"))


def group_matrix() -> np.ndarray:
    """``[len(HELD), G]``: 1 where held segment ``HELD[i]`` belongs to group ``g``."""
    names = [SEGMENT_NAMES[i] for i in HELD]
    m = np.zeros((len(HELD), len(LENGTH_GROUPS)))
    for g, (_, segs, _) in enumerate(LENGTH_GROUPS):
        for s in segs:
            m[names.index(s), g] = 1.0
    assert (m.sum(1) == 1).all(), "every held segment in one group"
    return m


@dataclasses.dataclass(frozen=True)
class LengthPrior:
    """The prior of the changes (m, relative to the given lengths): each group's ``mean [G]`` and
    ``tol [G]``, the stature's (``STATURE``'s sum) tolerance ``stature_tol``, and the range
    ``centre ± bound [G]`` beyond which a change costs its excess."""

    mean: np.ndarray
    tol: np.ndarray
    stature_tol: float
    centre: np.ndarray
    bound: np.ndarray
    ties: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, len(LENGTH_GROUPS))))

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The prior's residuals ``(A delta - b) / t`` as ``(A [R, G], b [R], t [R])``: one row per
        group, then the stature, then each of ``ties [T, G]`` (``ties @ delta = 0`` within
        ``TIE_TOL``)."""
        s = np.array([1.0 if n in STATURE else 0.0 for n in GROUP_NAMES])
        A = np.vstack([np.eye(len(GROUP_NAMES)), s])
        return (np.vstack([A, self.ties]), np.r_[A @ self.mean, np.zeros(len(self.ties))],
                np.r_[self.tol, self.stature_tol, np.full(len(self.ties), TIE_TOL)])

    def held(self, delta) -> "LengthPrior":
        """The prior that holds every group at ``delta`` (``HOLD_TOL``), with the same ties."""
        d = np.asarray(delta, dtype=np.float64)
        return LengthPrior(d, np.full_like(self.tol, HOLD_TOL), HOLD_TOL, self.centre, self.bound, self.ties)


def length_prior(body: BodyModel, settings, prior_lengths: BodyModel | None = None,
                 girdles_only: bool = False) -> LengthPrior:
    """The changes' prior: the mean change of each group from ``body`` to ``prior_lengths`` (the
    given lengths themselves when None, e.g. ``detector_offsets.prior_lengths``), and each
    group's tolerance and the stature's from ``settings`` (``RefineSettings``), and each change's
    bound, ``settings.length_bound`` tolerances about the mean.  ``girdles_only``: the groups
    outside ``GIRDLES`` are held at the given lengths (mean 0 within ``HOLD_TOL``), and each side
    of a girdle is tied to its width (``girdle_ties``)."""
    tol = {"girdle": settings.girdle_tol, "torso": settings.torso_tol, "limb": settings.limb_tol}
    mean = np.zeros(len(LENGTH_GROUPS))
    if prior_lengths is not None:
        diff = np.asarray(prior_lengths.lengths) - np.asarray(body.lengths)
        for g, (_, segs, _) in enumerate(LENGTH_GROUPS):
            mean[g] = np.mean([diff[SEGMENT_NAMES.index(s)] for s in segs])
    t = np.array([tol[kind] for _, _, kind in LENGTH_GROUPS], dtype=np.float64)
    ties = np.zeros((0, len(LENGTH_GROUPS)))
    if girdles_only:
        held = np.array([n not in GIRDLES for n in GROUP_NAMES])
        mean[held], t[held] = 0.0, HOLD_TOL
        ties = girdle_ties(body)
    return LengthPrior(mean, t, float(settings.stature_tol), mean.copy(), float(settings.length_bound) * t, ties)


def girdle_ties(body: BodyModel, eps: float = 1e-4) -> np.ndarray:
    """``[2, G]``: the rows ``side - c * width`` of ``TIES``, ``c`` the change of the side's mean
    length (NCK-RSH and NCK-LSH; PEL-RHP and PEL-LHP) per metre of the width's change, where the
    shoulders and the hips move out along their axes in ``body``'s rigid torso (``girdled``,
    linearised at no change: 1/2 where the neck or the pelvis lies on its girdle's line).  Held to
    0, a girdle's sides and width change as one point moved along the girdle, which is how a
    detector's hip and shoulder points lie off the joint centres (``anatomical`` undoes exactly
    that); untied, one camera's correlated error moved pelvis-hip by 69 mm with the hip width
    at -14."""
    rows = np.zeros((len(TIES), len(LENGTH_GROUPS)))
    segs = {name: s for name, s, _ in LENGTH_GROUPS}
    for k, (side, width) in enumerate(TIES):
        d = np.zeros(len(LENGTH_GROUPS))
        d[GROUP_NAMES.index(width)] = eps
        up, down = girdled(body, d), girdled(body, -d)
        c = np.mean([(up.length(s) - down.length(s)) / (2.0 * eps) for s in segs[side]])
        rows[k, GROUP_NAMES.index(side)], rows[k, GROUP_NAMES.index(width)] = 1.0, -c
    return rows


def held_lengths(body: BodyModel, delta) -> np.ndarray:
    """The HELD segments' lengths ``[len(HELD)]`` (m) after the changes ``delta [G]``."""
    return np.asarray(body.lengths)[HELD] + group_matrix() @ np.asarray(delta, dtype=np.float64)


def anatomical(joints3d, delta) -> np.ndarray:
    """The joints at the given girdles: ``joints3d [..., 14, 3]`` (m) fitted with the changes
    ``delta [G]``, each shoulder moved inwards along RSH-LSH by half the shoulder width's change
    and each hip along RHP-LHP by half the hip width's (outwards where a change is negative).
    The neck and the pelvis stay, so NCK-RSH and PEL-RHP come back with the widths (exactly
    where their fitted changes agree with the widths'); a limb's first segment changes by about
    ``offset^2 / (2 length)`` (2 mm for a 4 cm offset on a 0.4 m thigh)."""
    x = np.array(joints3d, dtype=np.float64)
    d = dict(zip(GROUP_NAMES, np.asarray(delta, dtype=np.float64)))
    for (r, l), name in ((("RSH", "LSH"), "shoulder width"), (("RHP", "LHP"), "hip width")):
        i, j = JOINT_INDEX[r], JOINT_INDEX[l]
        axis = x[..., i, :] - x[..., j, :]
        axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
        x[..., i, :] -= 0.5 * d[name] * axis
        x[..., j, :] += 0.5 * d[name] * axis
    return x


def girdled(body: BodyModel, delta) -> BodyModel:
    """``body`` with the girdles of ``delta [G]`` as ``anatomical`` undoes them: each shoulder moved
    outwards along RSH-LSH by half the shoulder width's change and each hip along RHP-LHP by half
    the hip width's, in the rigid torso and hip that ``body``'s lengths make; every length through
    them (NCK-RSH, RSH-PEL, PEL-RHP, ...) follows, the limbs stay.  The lengths a later pass's
    candidates take from a fitted pass (the points' girdles)."""
    d = dict(zip(GROUP_NAMES, np.asarray(delta, dtype=np.float64)))
    L = {n: body.length(n) for n in SEGMENT_NAMES}
    n = L["NCK-PEL"]

    def shoulder(a, b):                              # NCK at 0, PEL at (0, -n, 0): (height, radius)
        y = (b * b - a * a - n * n) / (2.0 * n)
        return y, float(np.sqrt(max(a * a - y * y, 0.0)))

    (yr, rr), (yl, rl) = shoulder(L["NCK-RSH"], L["RSH-PEL"]), shoulder(L["NCK-LSH"], L["LSH-PEL"])
    c = np.clip((rr * rr + rl * rl + (yr - yl) ** 2 - L["RSH-LSH"] ** 2) / max(2.0 * rr * rl, 1e-12), -1.0, 1.0)
    rsh, lsh = np.array([rr, yr, 0.0]), np.array([rl * c, yl, rl * np.sqrt(1.0 - c * c)])
    u = (rsh - lsh) / max(np.linalg.norm(rsh - lsh), 1e-12)
    rsh, lsh = rsh + 0.5 * d["shoulder width"] * u, lsh - 0.5 * d["shoulder width"] * u
    pel = np.array([0.0, -n, 0.0])
    h, cr, cl = L["RHP-LHP"], L["PEL-RHP"], L["PEL-LHP"]   # RHP at (h/2, 0), LHP at (-h/2, 0), PEL at (p, q)
    p = (cl * cl - cr * cr) / (2.0 * h)
    q2 = max(cr * cr - (p - 0.5 * h) ** 2, 0.0)
    h2 = h + d["hip width"]
    L.update({"NCK-RSH": float(np.linalg.norm(rsh)), "NCK-LSH": float(np.linalg.norm(lsh)),
              "RSH-LSH": float(np.linalg.norm(rsh - lsh)), "RSH-PEL": float(np.linalg.norm(rsh - pel)),
              "LSH-PEL": float(np.linalg.norm(lsh - pel)), "RHP-LHP": float(h2),
              "PEL-RHP": float(np.sqrt((p - 0.5 * h2) ** 2 + q2)), "PEL-LHP": float(np.sqrt((p + 0.5 * h2) ** 2 + q2))})
    return BodyModel.from_dict(L)


def combine(parts) -> np.ndarray:
    """The sequence's change ``[G]`` from the windows' ``[(frames, delta)]``: frame-weighted."""
    w = np.array([f for f, _ in parts], dtype=np.float64)
    return (w[:, None] * np.array([d for _, d in parts])).sum(0) / w.sum()


def report(body: BodyModel, delta, prior: LengthPrior) -> dict:
    """JSON-ready: the fitted lengths of the held segments (m), each group's change from the
    given lengths and from the prior's mean (mm) and that in units of its tolerance."""
    delta = np.asarray(delta, dtype=np.float64)
    lengths = held_lengths(body, delta)
    return {"fitted_lengths_m": {SEGMENT_NAMES[i]: float(v) for i, v in zip(HELD, lengths)},
            "length_change_mm": {n: float(1000 * d) for n, d in zip(GROUP_NAMES, delta)},
            "length_prior_mm": {n: float(1000 * m) for n, m in zip(GROUP_NAMES, prior.mean)},
            "stature_change_mm": float(1000 * sum(d for n, d in zip(GROUP_NAMES, delta) if n in STATURE)),
            "length_bound_mm": {n: float(1000 * b) for n, b in zip(GROUP_NAMES, prior.bound)},
            "at_bound": [n for n, d, c, b, t in zip(GROUP_NAMES, delta, prior.centre, prior.bound, prior.tol)
                         if t > HOLD_TOL and abs(d - c) >= 0.99 * b],   # at it, or beyond by the hinge's give
            "length_change_sigmas": {n: float((d - m) / t) for n, d, m, t in zip(GROUP_NAMES, delta, prior.mean,
                                                                                  prior.tol)}}
