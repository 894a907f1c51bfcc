"""The stick-figure body model of the paper's Fig. 1: 14 joints, 17 segments, a rigid head.

Convention
----------
Joints, in this order: NCK, RSH, LSH, REB, LEB, RWR, LWR, PEL, RHP, LHP, RKN, LKN, RAK, LAK.
The root is NCK.  The kinematic tree (parent -> child) has 13 edges; the 17 segments are those
edges plus four rigid-body distances (RSH-LSH, RSH-PEL, LSH-PEL, RHP-LHP).  Lengths in metres.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from .._errors import InputError

JOINTS: tuple[str, ...] = (
    "NCK", "RSH", "LSH", "REB", "LEB", "RWR", "LWR",
    "PEL", "RHP", "LHP", "RKN", "LKN", "RAK", "LAK",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}
#: The foot points, per side heel and big toe (``_feet``): not joints of the model, reconstructed
#: after it from their pixels and the ankle.
FOOT_POINTS: tuple[str, ...] = ("RHE", "RTO", "LHE", "LTO")
ROOT = 0

#: Tree edges (parent, child) in breadth-first order: every parent precedes its children.
TREE_EDGES: tuple[tuple[int, int], ...] = tuple(
    (JOINT_INDEX[a], JOINT_INDEX[b])
    for a, b in (
        ("NCK", "RSH"), ("NCK", "LSH"), ("NCK", "PEL"),
        ("RSH", "REB"), ("LSH", "LEB"), ("PEL", "RHP"), ("PEL", "LHP"),
        ("REB", "RWR"), ("LEB", "LWR"), ("RHP", "RKN"), ("LHP", "LKN"),
        ("RKN", "RAK"), ("LKN", "LAK"),
    )
)
RIGID_PAIRS: tuple[tuple[int, int], ...] = tuple(
    (JOINT_INDEX[a], JOINT_INDEX[b])
    for a, b in (("RSH", "LSH"), ("RSH", "PEL"), ("LSH", "PEL"), ("RHP", "LHP"))
)
#: All 17 segments: the 13 tree edges, then the 4 rigid distances.
SEGMENTS: tuple[tuple[int, int], ...] = TREE_EDGES + RIGID_PAIRS
SEGMENT_NAMES: tuple[str, ...] = tuple(f"{JOINTS[a]}-{JOINTS[b]}" for a, b in SEGMENTS)
#: Joint indices of the segments' ends A and B (``segment_vectors`` is ``x[B] - x[A]``).
SEG_A: np.ndarray = np.array([a for a, _ in SEGMENTS])
SEG_B: np.ndarray = np.array([b for _, b in SEGMENTS])

#: Non-root joints in tree order; a candidate's label vector is indexed like this (13 entries).
LABELLED_JOINTS: tuple[int, ...] = tuple(child for _, child in TREE_EDGES)
PARENT: dict[int, int] = {child: parent for parent, child in TREE_EDGES}

#: Label codes per non-root joint.
F, R, D = 0, 1, 2
LABEL_CHARS = "FRD"

#: Limbs as (root, upper joint, lower joint, end joint) index tuples.
LIMBS: dict[str, tuple[int, int, int, int]] = {
    "right_arm": (JOINT_INDEX["NCK"], JOINT_INDEX["RSH"], JOINT_INDEX["REB"], JOINT_INDEX["RWR"]),
    "left_arm": (JOINT_INDEX["NCK"], JOINT_INDEX["LSH"], JOINT_INDEX["LEB"], JOINT_INDEX["LWR"]),
    "right_leg": (JOINT_INDEX["PEL"], JOINT_INDEX["RHP"], JOINT_INDEX["RKN"], JOINT_INDEX["RAK"]),
    "left_leg": (JOINT_INDEX["PEL"], JOINT_INDEX["LHP"], JOINT_INDEX["LKN"], JOINT_INDEX["LAK"]),
}

# Segment lengths of a default adult as fractions of body height (after Drillis & Contini's
# proportions, as tabulated by Winter, "Biomechanics and Motor Control of Human Movement").
_TREE_FRACTIONS: dict[str, float] = {
    "NCK-RSH": 0.110, "NCK-LSH": 0.110, "NCK-PEL": 0.290,
    "RSH-REB": 0.186, "LSH-LEB": 0.186, "PEL-RHP": 0.055, "PEL-LHP": 0.055,
    "REB-RWR": 0.146, "LEB-LWR": 0.146, "RHP-RKN": 0.245, "LHP-LKN": 0.245,
    "RKN-RAK": 0.246, "LKN-LAK": 0.246,
}
DEFAULT_HEIGHT_M = 1.75


@dataclasses.dataclass(frozen=True)
class BodyModel:
    """Segment lengths of one person.

    Attributes
    ----------
    lengths : float64[17]
        Lengths of ``SEGMENTS`` in metres (13 tree edges, then 4 rigid distances).
    """

    lengths: np.ndarray

    def __post_init__(self):
        lengths = np.asarray(self.lengths, dtype=np.float64)
        if lengths.shape != (len(SEGMENTS),):
            raise InputError(f"segment lengths: expected {len(SEGMENTS)} values, got shape {lengths.shape}")
        for name, value in zip(SEGMENT_NAMES, lengths):
            if not np.isfinite(value) or value <= 0:
                raise InputError(f"segment {name}: length must be a positive number of metres, got {value}")
        object.__setattr__(self, "lengths", lengths)

    @property
    def tree_lengths(self) -> np.ndarray:
        """float64[13]: lengths of the tree edges, in ``TREE_EDGES`` order."""
        return self.lengths[: len(TREE_EDGES)]

    def length(self, name: str) -> float:
        """Length of the segment ``"A-B"`` (either order) in metres."""
        a, b = name.split("-")
        for key in (f"{a}-{b}", f"{b}-{a}"):
            if key in SEGMENT_NAMES:
                return float(self.lengths[SEGMENT_NAMES.index(key)])
        raise InputError(f"unknown segment {name!r}; segments are {', '.join(SEGMENT_NAMES)}")

    def as_dict(self) -> dict[str, float]:
        return {name: float(v) for name, v in zip(SEGMENT_NAMES, self.lengths)}

    @classmethod
    def default(cls, height: float = DEFAULT_HEIGHT_M) -> "BodyModel":
        """A default adult scaled to ``height`` metres.

        The rigid distances follow from a torso whose shoulder line is perpendicular to the
        neck-pelvis line and whose hips are symmetric about the pelvis point.
        """
        if not np.isfinite(height) or height <= 0:
            raise InputError(f"body height must be a positive number of metres, got {height}")
        tree = {k: v * height for k, v in _TREE_FRACTIONS.items()}
        return cls.from_tree_lengths(tree)

    @classmethod
    def from_tree_lengths(cls, tree: Mapping[str, float], shoulder_drop: float = 0.0,
                          hip_drop: float = 0.0) -> "BodyModel":
        """Build the 17 lengths from the 13 tree-edge lengths (symmetric torso and hip).

        The torso is planar: the pelvis on the neck's axis, the shoulders ``shoulder_drop`` m
        along that axis from the neck (below it: positive), the hip joints ``hip_drop`` m along
        it from the pelvis (below it: positive; a mocap rig's root can sit below the hips).  So
        NCK-RSH is the hypotenuse of the shoulder's half-width and its drop, and RSH-LSH is twice
        the half-width; with both drops 0 the shoulder and hip lines pass through the neck and the
        pelvis (``default``'s T-shaped torso).
        """
        missing = [name for name in SEGMENT_NAMES[:13] if name not in tree]
        if missing:
            raise InputError(f"segment lengths: missing {', '.join(missing)}")
        np_ = tree["NCK-PEL"]

        def half(hyp: float, drop: float, name: str) -> float:
            if abs(drop) >= hyp:
                raise InputError(f"segment lengths: {name} ({hyp:g} m) is shorter than its drop along the torso "
                                 f"({abs(drop):g} m)")
            return float(np.sqrt(hyp * hyp - drop * drop))

        ws_r, ws_l = half(tree["NCK-RSH"], shoulder_drop, "NCK-RSH"), half(tree["NCK-LSH"], shoulder_drop, "NCK-LSH")
        wh = 0.5 * (half(tree["PEL-RHP"], hip_drop, "PEL-RHP") + half(tree["PEL-LHP"], hip_drop, "PEL-LHP"))
        rigid = {
            "RSH-LSH": ws_r + ws_l,
            "RSH-PEL": float(np.hypot(np_ - shoulder_drop, ws_r)),
            "LSH-PEL": float(np.hypot(np_ - shoulder_drop, ws_l)),
            "RHP-LHP": 2.0 * wh,
        }
        return cls.from_dict({**{k: tree[k] for k in SEGMENT_NAMES[:13]}, **rigid})

    @classmethod
    def from_dict(cls, lengths: Mapping[str, float]) -> "BodyModel":
        """From a mapping ``"A-B" -> metres`` naming all 17 segments (either joint order)."""
        values = []
        for name in SEGMENT_NAMES:
            a, b = name.split("-")
            key = name if name in lengths else f"{b}-{a}"
            if key not in lengths:
                raise InputError(f"segment lengths: segment {name} is missing")
            try:
                values.append(float(lengths[key]))
            except (TypeError, ValueError):
                raise InputError(f"segment {name}: length {lengths[key]!r} is not a number") from None
        known = set(SEGMENT_NAMES) | {f"{n.split('-')[1]}-{n.split('-')[0]}" for n in SEGMENT_NAMES}
        unknown = sorted(set(lengths) - known)
        if unknown:
            raise InputError(f"segment lengths: unknown segment(s) {', '.join(unknown)}")
        return cls(np.array(values))

    @classmethod
    def from_positions(cls, joints: np.ndarray) -> "BodyModel":
        """Mean segment lengths of a sequence of postures ``[frames, 14, 3]`` (metres)."""
        joints = np.asarray(joints, dtype=np.float64)
        norms = np.linalg.norm(segment_vectors(joints), axis=-1)
        return cls(norms.reshape(-1, len(SEGMENTS)).mean(0))


_SEG_A_LIST, _SEG_B_LIST = SEG_A.tolist(), SEG_B.tolist()


def segment_vectors(joints):
    """Vectors AB = B - A of the 17 segments: ``[..., 14, 3] -> [..., 17, 3]`` (numpy or JAX).

    The indices are Python lists, turned into an index array at each call: JAX keeps the index
    arrays a jitted function captured, and one captured with x64 on breaks eager indexing after
    x64 is switched off (which the tests do)."""
    return joints[..., _SEG_B_LIST, :] - joints[..., _SEG_A_LIST, :]


# ----------------------------------------------------------------------------------------------
# Head model
# ----------------------------------------------------------------------------------------------

HEAD_POINTS: tuple[str, ...] = ("NCK", "nose", "reye", "leye", "rear", "lear")

# Head frame: origin at the neck joint, x forward, y up, z to the person's right (metres),
# for a head of a 1.75 m adult.
_DEFAULT_HEAD = np.array(
    [
        [0.000, 0.000, 0.000],    # NCK
        [0.105, 0.165, 0.000],    # nose
        [0.080, 0.200, 0.032],    # right eye
        [0.080, 0.200, -0.032],   # left eye
        [-0.005, 0.175, 0.075],   # right ear
        [-0.005, 0.175, -0.075],  # left ear
    ]
)


@dataclasses.dataclass(frozen=True)
class HeadModel:
    """Rigid head: feature points in a head-fixed frame, metres.

    Attributes
    ----------
    names : tuple of str
        Point names; the first is always ``"NCK"`` (the neck joint, the body's root).
    points : float64[P, 3]
        Coordinates in the head frame, ``P >= 6``, not all coplanar.
    """

    names: tuple[str, ...]
    points: np.ndarray

    def __post_init__(self):
        pts = np.asarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] != len(self.names):
            raise InputError(f"head model: expected [{len(self.names)}, 3] points, got shape {pts.shape}")
        if len(self.names) < 6:
            raise InputError(f"head model: needs at least 6 feature points, got {len(self.names)}")
        if self.names[0] != "NCK":
            raise InputError("head model: the first feature point must be the neck 'NCK'")
        if not np.all(np.isfinite(pts)):
            raise InputError("head model: coordinates must be finite")
        centred = pts - pts.mean(0)
        if np.linalg.svd(centred, compute_uv=False)[-1] < 1e-3:
            raise InputError("head model: feature points are (nearly) coplanar; pose needs 3-D structure")
        object.__setattr__(self, "points", pts)

    @classmethod
    def default(cls, height: float = DEFAULT_HEIGHT_M) -> "HeadModel":
        return cls(HEAD_POINTS, _DEFAULT_HEAD * (height / DEFAULT_HEIGHT_M))

    @classmethod
    def from_dict(cls, points: Mapping[str, object]) -> "HeadModel":
        """From ``{"NCK": [x, y, z], "nose": [...], ...}``; needs every name of ``HEAD_POINTS``."""
        missing = [n for n in HEAD_POINTS if n not in points]
        if missing:
            raise InputError(f"head model: missing point(s) {', '.join(missing)}")
        try:
            pts = np.array([[float(c) for c in points[n]] for n in HEAD_POINTS])
        except (TypeError, ValueError):
            raise InputError("head model: every point must be three numbers [x, y, z] in metres") from None
        return cls(HEAD_POINTS, pts)
