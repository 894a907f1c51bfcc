"""A BVH file as the 14 gaitjax joints: joint maps, units, resampling (slerp between frames).

Conventions of the file itself (channels, rotation order, end sites) are in ``bvh``.  Built-in
joint maps (``PRESETS``): ``cmu-daz`` (the CMU captures in the Daz-friendly BVH release) and
``bandai`` (Bandai Namco Research Motion Dataset 1 and 2: every joint with 6 channels, whose
position channels replace the OFFSETs, so that the Hips' are world positions and the others'
equal their OFFSETs); ``"auto"`` picks the one whose names the file has.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping

import numpy as np

from .._errors import InputError
from .._model.body import JOINTS
from .bvh import BvhSkeletonMotion, chain, local_transforms, parse_bvh


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of rotations (..., 3, 3): Bar-Itzhack's eigenvector method."""
    xx, xy, xz, yx, yy, yz, zx, zy, zz = np.moveaxis(R.reshape(R.shape[:-2] + (9,)), -1, 0)
    K = np.stack([xx + yy + zz, zy - yz, xz - zx, yx - xy,
                  zy - yz, xx - yy - zz, xy + yx, xz + zx,
                  xz - zx, xy + yx, yy - xx - zz, yz + zy,
                  yx - xy, xz + zx, yz + zy, zz - xx - yy], -1).reshape(R.shape[:-2] + (4, 4))
    return np.linalg.eigh(K)[1][..., -1]


def _matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _slerp(R0: np.ndarray, R1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Slerp between rotations (F, J, 3, 3) at weights w (F,), shortest path."""
    q0, q1 = _quat(R0), _quat(R1)
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1, d = np.where(d < 0, -q1, q1), np.abs(d)
    theta = np.arccos(np.clip(d, 0.0, 1.0))
    w = w[:, None, None]
    small = theta < 1e-8
    s = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1 - w, np.sin((1 - w) * theta) / s)
    b = np.where(small, w, np.sin(w * theta) / s)
    return _matrix(a * q0 + b * q1)


CMU_DAZ: dict[str, str] = {
    "NCK": "neck", "RSH": "rShldr", "LSH": "lShldr", "REB": "rForeArm", "LEB": "lForeArm",
    "RWR": "rHand", "LWR": "lHand", "PEL": "hip", "RHP": "rThigh", "LHP": "lThigh",
    "RKN": "rShin", "LKN": "lShin", "RAK": "rFoot", "LAK": "lFoot",
}
#: The Bandai Namco Research Motion Dataset's skeleton (22 joints, 6 channels each, the Hips'
#: position channels world positions): its UpperArm joints are the shoulders, Foot the ankles.
BANDAI: dict[str, str] = {
    "NCK": "Neck", "RSH": "UpperArm_R", "LSH": "UpperArm_L", "REB": "LowerArm_R", "LEB": "LowerArm_L",
    "RWR": "Hand_R", "LWR": "Hand_L", "PEL": "Hips", "RHP": "UpperLeg_R", "LHP": "UpperLeg_L",
    "RKN": "LowerLeg_R", "LKN": "LowerLeg_L", "RAK": "Foot_R", "LAK": "Foot_L",
}
PRESETS: dict[str, dict[str, str]] = {"cmu-daz": CMU_DAZ, "bandai": BANDAI}
#: Per preset, the BVH point at each big toe (``RTO``, ``LTO``): the end of the foot's chain.
TOES: dict[str, dict[str, str]] = {"cmu-daz": {"RTO": "rFoot_End", "LTO": "lFoot_End"},
                                   "bandai": {"RTO": "Toes_R_End", "LTO": "Toes_L_End"}}
#: The toe heights (over the walk) under this quantile are the stance frames that set the sole.
STANCE_QUANTILE = 0.3
#: ``joint_map="auto"``: the preset whose joint names the file has.
AUTO = "auto"
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}


def _check_joint_map(jmap, where: str) -> dict[str, str]:
    if not isinstance(jmap, Mapping):
        raise InputError(f"{where}: joint map must be an object {{gaitjax joint: BVH joint}}, "
                         f"got {type(jmap).__name__}")
    unknown = [k for k in jmap if k not in JOINTS]
    if unknown:
        raise InputError(f"{where}: unknown gaitjax joint {unknown[0]!r} "
                         f"(expected {', '.join(JOINTS)})")
    missing = [k for k in JOINTS if k not in jmap]
    if missing:
        raise InputError(f"{where}: joint map lacks {', '.join(missing)}")
    bad = [k for k in JOINTS if not isinstance(jmap[k], str)]
    if bad:
        raise InputError(f"{where}: BVH joint name for {bad[0]} must be a string")
    return {k: jmap[k] for k in JOINTS}


def load_joint_map(path: str | os.PathLike) -> dict[str, str]:
    """Read a JSON object ``{gaitjax joint name: BVH joint name}`` naming all 14 joints."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as err:
        raise InputError(f"{os.fspath(path)}: cannot read joint map: {err.strerror}") from None
    except json.JSONDecodeError as err:
        raise InputError(f"{os.fspath(path)}:{err.lineno}: invalid JSON: {err.msg}") from None
    return _check_joint_map(data, os.fspath(path))


@dataclasses.dataclass(frozen=True)
class BvhJoints:
    """The 14 gaitjax joints from a BVH file.

    Attributes
    ----------
    joints : float64[F, 14, 3]
        Positions in metres, order ``JOINTS``, the file's world frame.
    neck_rotation : float64[F, 3, 3]
        Global rotation of the BVH joint mapped to NCK (to attach a rigid head).
    fps : float
        Frames per second of ``joints``.
    source_frames : float64[F]
        File frame index of each output frame (fractional where interpolated).
    up_axis : float64[3]
        Best guess of "up": the signed world axis nearest the mean pelvis-to-neck direction
        (+Y for BVH files that follow the usual Y-up convention).
    preset : str or None
        The built-in joint map used (``PRESETS``), None for one given as a file or a mapping.
    feet : float64[F, 4, 3] or None
        Heel and big toe per side (``FOOT_POINTS``), metres, world frame, where the joint map is
        a preset's (by name or the same mapping; ``foot_points``); None for another joint map.
    """

    joints: np.ndarray
    neck_rotation: np.ndarray
    fps: float
    source_frames: np.ndarray
    up_axis: np.ndarray
    preset: str | None = None
    feet: np.ndarray | None = None


def foot_points(pos: np.ndarray, rot: np.ndarray, names, jmap: Mapping[str, str], toes: Mapping[str, str],
                up: np.ndarray) -> np.ndarray:
    """``[F, 4, 3]``: heel and big toe per side (``FOOT_POINTS``) of a skeleton's world positions
    ``pos [F, J, 3]`` and global rotations ``rot [F, J, 3, 3]``.

    The toe is the BVH point ``toes`` names.  A BVH has no heel, so the heel is a virtual marker:
    the point rigid in the ankle joint's frame at ``_feet.postures.PRIOR_SHARE``'s distance from
    the ankle (scaled by the toe's) and angle from the toe (their triangle's), on the sole's side;
    the sole's side is the world's down in the ankle's frame, averaged over the stance frames
    (the toe's height under its ``STANCE_QUANTILE``), where the foot is about level."""
    from .._feet.fit import template
    from .._feet.postures import PRIOR_SHARE
    tmpl = template(PRIOR_SHARE)
    cos = tmpl[0] @ tmpl[1] / (np.linalg.norm(tmpl[0]) * np.linalg.norm(tmpl[1]))
    out = []
    for side in "RL":
        ak, to = names.index(jmap[f"{side}AK"]), names.index(toes[f"{side}TO"])
        Rt = np.swapaxes(rot[:, ak], -1, -2)
        toe_local = np.median(np.einsum("fij,fj->fi", Rt, pos[:, to] - pos[:, ak]), 0)
        height = pos[:, to] @ up
        stance = height <= np.quantile(height, STANCE_QUANTILE)
        down = np.einsum("fij,j->fi", Rt[stance], -up).mean(0)
        e1 = toe_local / np.linalg.norm(toe_local)
        e2 = down - (down @ e1) * e1
        e2 /= np.linalg.norm(e2)
        reach = np.linalg.norm(toe_local) * np.linalg.norm(tmpl[0]) / np.linalg.norm(tmpl[1])
        heel_local = reach * (cos * e1 + np.sqrt(1.0 - cos * cos) * e2)
        out += [pos[:, ak] + np.einsum("fij,j->fi", rot[:, ak], heel_local), pos[:, to]]
    return np.stack(out, 1)


def preset_for(names, src: str) -> str:
    """The name of the first of ``PRESETS`` whose 14 joint names are all among ``names`` (a BVH
    file's joints); none is an error listing each preset and the first joint the file lacks."""
    for name, jmap in PRESETS.items():
        if all(b in names for b in jmap.values()):
            return name
    lacks = "; ".join(f"{name} (needs {next(b for b in jmap.values() if b not in names)!r})"
                      for name, jmap in PRESETS.items())
    raise InputError(f"{src}: no built-in joint map fits this skeleton ({lacks}); give a joint map file")


def _joint_map(joint_map, bvh: BvhSkeletonMotion, src: str) -> dict[str, str]:
    """The joint map a preset name (or ``"auto"``), a JSON file or a mapping names, checked
    against the file."""
    if isinstance(joint_map, str) and joint_map == AUTO:
        joint_map = preset_for(bvh.names, src)
    if isinstance(joint_map, str):
        if joint_map in PRESETS:
            jmap = PRESETS[joint_map]
        elif os.path.exists(joint_map):
            jmap = load_joint_map(joint_map)
        else:
            raise InputError(f"joint_map {joint_map!r} is neither a preset "
                             f"({', '.join((AUTO,) + tuple(PRESETS))}) nor a JSON file")
    else:
        jmap = _check_joint_map(joint_map, "joint_map")
    for g, b in jmap.items():
        if b not in bvh.names:
            raise InputError(f"{src}: joint map sends {g} to {b!r}, which the file lacks")
    return jmap


def _metres_per_unit(units) -> float:
    if isinstance(units, str):
        if units not in UNITS:
            raise InputError(f"units {units!r}: expected one of {', '.join(UNITS)} or a number")
        return UNITS[units]
    if isinstance(units, (int, float)) and not isinstance(units, bool) and units > 0:
        return float(units)
    raise InputError(f"units must be a unit name or a positive number, got {units!r}")


def _sample_frames(bvh: BvhSkeletonMotion, fps, start_frame, frames, src: str):
    """``(fps, where, exact)``: the output rate, the file frame of each output frame, and
    whether those are whole frames (the rate divides the file's)."""
    file_fps = 1.0 / bvh.frame_time
    fps = file_fps if fps is None else fps
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps < np.inf:
        raise InputError(f"fps must be a positive number, got {fps!r}")
    n_file = bvh.motion.shape[0]
    if not isinstance(start_frame, (int, np.integer)) or not 0 <= start_frame < n_file:
        raise InputError(f"{src}: start_frame {start_frame!r} out of range 0..{n_file - 1}")
    step = file_fps / fps
    exact = abs(step - round(step)) < 1e-4 * step and round(step) >= 1
    step = float(round(step)) if exact else step
    available = int(np.floor((n_file - 1 - start_frame) / step + 1e-9)) + 1
    if frames is None:
        frames = available
    if not isinstance(frames, (int, np.integer)) or frames < 1:
        raise InputError(f"frames must be a positive integer, got {frames!r}")
    if frames > available:
        raise InputError(f"{src}: {frames} frames requested but the file has {available} frames "
                         f"from frame {start_frame} at {fps:g} fps ({n_file} at {file_fps:g} fps)")
    return fps, start_frame + step * np.arange(frames), exact


def load_bvh_joints(path, joint_map: str | Mapping[str, str] = AUTO,
                    units: str | float = "cm", fps: float | None = None,
                    start_frame: int = 1, frames: int | None = None) -> BvhJoints:
    """Load a BVH file as the 14 gaitjax joints, in metres, optionally resampled.

    Parameters
    ----------
    path : str or path-like
        BVH file.
    joint_map : str or mapping
        ``"auto"`` (the preset whose joint names the file has, ``preset_for``), a preset name
        (``PRESETS``: ``"cmu-daz"``, ``"bandai"``), a JSON joint-map path, or
        ``{gaitjax joint: BVH joint}``.
    units : {"cm", "m", "mm", "in"} or float
        File length unit, or metres per file unit.
    fps : float, optional
        Output rate (default: the file's, ``1 / frame_time``).  Where it divides the file's rate
        every n-th frame is taken; otherwise each joint's local rotation is slerped and its
        translation interpolated linearly between neighbouring frames, then FK is run
        (segment lengths stay exact).
    start_frame : int
        First file frame used (default 1 skips the rest pose at frame 0).
    frames : int, optional
        Number of output frames (default: all available).
    """
    bvh = parse_bvh(path)
    src = os.fspath(path)
    if bvh.motion.shape[0] == 0:  # a skeleton without motion parses, but there is nothing to load
        raise InputError(f"{src}: 'Frames: 0', the file has a skeleton but no motion")
    jmap = _joint_map(joint_map, bvh, src)
    preset = next((k for k, v in PRESETS.items() if v == jmap), None) if isinstance(joint_map, str) else None
    scale = _metres_per_unit(units)
    fps, where, exact = _sample_frames(bvh, fps, start_frame, frames, src)
    n_file = bvh.motion.shape[0]
    t, R = local_transforms(bvh)
    if exact:
        idx = np.round(where).astype(int)
        t, R = t[idx], R[idx]
    else:
        i0 = np.clip(np.floor(where).astype(int), 0, max(n_file - 2, 0))
        i1, w = np.minimum(i0 + 1, n_file - 1), where - i0
        t = t[i0] + w[:, None, None] * (t[i1] - t[i0])
        R = _slerp(R[i0], R[i1], w)
    pos, rot = chain(bvh.parents, t, R)
    cols = [bvh.names.index(jmap[g]) for g in JOINTS]
    joints = pos[:, cols] * scale
    up_vec = (joints[:, JOINTS.index("NCK")] - joints[:, JOINTS.index("PEL")]).mean(axis=0)
    up = np.zeros(3)
    k = int(np.argmax(np.abs(up_vec)))
    up[k] = 1.0 if up_vec[k] >= 0 else -1.0
    feet = None
    skeleton = next((k for k, v in PRESETS.items() if v == jmap), None)     # a preset's map, however given
    if skeleton in TOES and all(b in bvh.names for b in TOES[skeleton].values()):
        feet = foot_points(pos * scale, rot, bvh.names, jmap, TOES[skeleton], up)
    return BvhJoints(joints, rot[:, cols[JOINTS.index("NCK")]], float(fps), where, up, preset, feet)
