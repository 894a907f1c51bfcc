"""BVH (Biovision Hierarchy) motion capture: parser, forward kinematics, mapping to the 14 joints.

Conventions
-----------
* Header tokenised (any white space, several statements per line); MOTION read one frame a line.
* End sites are kept as extra joints named ``"<parent>_End"``, with no channels.
* A joint's local rotation is the product of its rotation channels in the order listed (intrinsic):
  ``R = R_first @ R_second @ R_third``, degrees.  Global ``R_j = R_parent @ R``; position
  ``p_j = p_parent + R_parent @ t_j`` with ``t_j`` the OFFSET, each position channel
  (Xposition, ...) replacing that component of the OFFSET.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Mapping

import numpy as np

from .._errors import InputError
from .._model.body import JOINTS

_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CANON = {c.lower(): c for c in _CHANNELS}
_TOKEN = re.compile(r"[{}]|[^\s{}]+")


@dataclasses.dataclass(frozen=True)
class BvhSkeletonMotion:
    """A parsed BVH file.

    Attributes
    ----------
    names : tuple[str, ...]
        Joint names (J), parents before children; end sites are ``"<parent>_End"``.
    parents : tuple[int, ...]
        Parent index of each joint, -1 for the root.
    offsets : float64[J, 3]
        OFFSET of each joint in its parent's frame, file units.
    channels : tuple[tuple[str, ...], ...]
        Channel names per joint (empty for end sites).
    channel_index : tuple[tuple[int, ...], ...]
        Column of ``motion`` holding each of those channels.
    frame_time : float
        Seconds per frame.
    motion : float64[F, C]
        Channel values per frame (file units, degrees).
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    channel_index: tuple[tuple[int, ...], ...]
    frame_time: float
    motion: np.ndarray


class _Tokens:
    def __init__(self, text: str, source: str):
        self.text, self.source = text, source
        self._it, self._peek = _TOKEN.finditer(text), None
        self._pos, self.line, self.end = 0, 1, 0

    def peek(self) -> str | None:
        if self._peek is None:
            self._peek = next(self._it, None)
        return None if self._peek is None else self._peek.group()

    def next(self, what: str) -> str:
        if self.peek() is None:
            self.fail_next(f"unexpected end of file, expected {what}")
        m, self._peek = self._peek, None
        self.line += self.text.count("\n", self._pos, m.start())
        self._pos = self.end = m.end()
        return m.group()

    def expect(self, word: str) -> None:
        if (tok := self.next(f"{word!r}")) != word:
            self.fail(f"expected {word!r}, found {tok!r}")

    def number(self, what: str, kind=float):
        tok = self.next(what)
        try:
            value = kind(tok)
        except ValueError:
            self.fail(f"{what} must be a number, found {tok!r}")
        if not np.isfinite(value):
            self.fail(f"{what} is not finite: {tok!r}")
        return value

    def fail(self, msg: str):
        raise InputError(f"{self.source}:{self.line}: {msg}")

    def fail_next(self, msg: str):
        """Fail at the next token's line (the last line with text at end of file)."""
        end = len(self.text.rstrip()) if self.peek() is None else self._peek.start()
        self.line += self.text.count("\n", self._pos, end)
        self._pos = end
        self.fail(msg)


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _parse_joint(tk: _Tokens, parent: int, out: dict, name: str | None = None) -> None:
    parts = []
    while name is None and tk.peek() not in ("{", None):
        parts.append(tk.next("joint name"))
    name, open_line = name or " ".join(parts), tk.line
    if not name:
        tk.fail("joint without a name")
    tk.expect("{")
    j, rec = len(out["joints"]), [name, parent, None, (), ()]  # name parent offset chans cols
    out["joints"].append(rec)
    while (tok := tk.peek()) != "}":
        if tok is None or tok in ("MOTION", "ROOT"):
            eof = "unexpected end of file: " if tok is None else ""
            tk.fail_next(f"{eof}missing '}}' closing joint {name!r} opened on line {open_line}")
        tok = tk.next("'}'")
        if tok == "OFFSET":
            rec[2] = [tk.number(f"OFFSET of {name!r}") for _ in range(3)]
        elif tok == "CHANNELS":
            if (n := tk.number(f"channel count of {name!r}", int)) < 0:
                tk.fail(f"negative channel count in joint {name!r}")
            chans = []
            for _ in range(n):
                c = tk.next("a channel name")
                if c.lower() not in _CANON:
                    tk.fail(f"unknown channel {c!r} in joint {name!r} (CHANNELS {n}: expected "
                            f"{n} of {', '.join(_CHANNELS)})")
                if _CANON[c.lower()] in chans:
                    tk.fail(f"channel {c!r} repeated in joint {name!r}")
                chans.append(_CANON[c.lower()])
            rec[3], rec[4] = tuple(chans), tuple(range(out["ncol"], out["ncol"] + n))
            out["ncol"] += n
        elif tok == "JOINT":
            _parse_joint(tk, j, out)
        elif tok == "End":
            tk.expect("Site")
            _parse_joint(tk, j, out, name=f"{name}_End")
        else:
            tk.fail(f"unexpected {tok!r} in joint {name!r}")
    tk.next("'}'")
    if rec[2] is None:
        tk.fail(f"joint {name!r} (line {open_line}) has no OFFSET")


def parse_bvh(text_or_path: str | os.PathLike, source: str | None = None) -> BvhSkeletonMotion:
    """Parse BVH text, or the file at a path (a str without newline is taken as a path).

    Parameters
    ----------
    text_or_path : str or path-like
        BVH content or file path.
    source : str, optional
        Name used in error messages (default: the path, or ``"<bvh text>"``).

    Raises
    ------
    InputError
        Malformed or truncated file; the message reads ``source:line: what is wrong``.
    """
    is_path = isinstance(text_or_path, os.PathLike) or (
        "\n" not in text_or_path and not text_or_path.lstrip().startswith("HIERARCHY"))
    if is_path:
        source = source or os.fspath(text_or_path)
        try:
            with open(text_or_path, encoding="utf-8-sig") as fh:
                text = fh.read()
        except OSError as err:
            raise InputError(f"{source}: cannot read BVH file: {err.strerror}") from None
    else:
        text, source = text_or_path, source or "<bvh text>"
    tk = _Tokens(text, source)
    tk.expect("HIERARCHY")
    tk.expect("ROOT")
    out = dict(joints=[], ncol=0)
    _parse_joint(tk, -1, out)
    if tk.peek() == "ROOT":
        tk.next("ROOT")
        tk.fail("a second ROOT: only files with one skeleton are supported")
    tk.expect("MOTION")
    tk.expect("Frames:")
    n_frames = tk.number("Frames:", int)
    tk.expect("Frame")
    tk.expect("Time:")
    frame_time = tk.number("Frame Time:")
    if n_frames < 0 or frame_time <= 0:
        tk.fail("Frames: must be >= 0 and Frame Time: > 0")
    names, parents, offsets, channels, index = zip(*out["joints"])
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError(f"{source}: joint name {dup!r} is used twice")
    ncol, rows, line_no = out["ncol"], [], tk.line
    for line in text[tk.end:].split("\n"):
        if vals := line.split():
            where = f"{source}:{line_no}: motion line"
            if len(rows) == n_frames:
                raise InputError(f"{where} beyond 'Frames: {n_frames}'")
            if len(vals) != ncol:
                raise InputError(f"{where} has {len(vals)} values, expected {ncol} (channels)")
            try:
                rows.append([float(v) for v in vals])
            except ValueError:
                bad = next(v for v in vals if not _is_number(v))
                raise InputError(f"{where}: non-numeric value {bad!r}") from None
            if not np.isfinite(rows[-1]).all():  # nan, inf
                raise InputError(f"{where}: non-finite value")
        line_no += 1
    if len(rows) < n_frames:
        raise InputError(f"{source}:{line_no - 1}: file ends after {len(rows)} motion lines, "
                         f"'Frames:' says {n_frames}")
    motion = np.array(rows, dtype=np.float64).reshape(n_frames, ncol)
    return BvhSkeletonMotion(names, parents, np.array(offsets, dtype=np.float64), channels,
                             index, float(frame_time), motion)


def _axis_rotation(axis: int, deg: np.ndarray) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, k = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i], R[..., k, k], R[..., i, k], R[..., k, i] = c, c, -s, s
    return R


def _local_transforms(bvh: BvhSkeletonMotion) -> tuple[np.ndarray, np.ndarray]:
    """Local translations (F, J, 3) and rotations (F, J, 3, 3) of every joint."""
    F, J = bvh.motion.shape[0], len(bvh.names)
    t = np.broadcast_to(bvh.offsets, (F, J, 3)).copy()
    R = np.broadcast_to(np.eye(3), (F, J, 3, 3)).copy()
    for j, (chans, cols) in enumerate(zip(bvh.channels, bvh.channel_index)):
        for c, col in zip(chans, cols):
            axis = "XYZ".index(c[0])
            if c.endswith("position"):
                t[:, j, axis] = bvh.motion[:, col]
            else:
                R[:, j] = R[:, j] @ _axis_rotation(axis, bvh.motion[:, col])
    return t, R


def _chain(parents, t: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos, rot = np.empty_like(t), np.empty_like(R)
    for j, p in enumerate(parents):
        if p < 0:
            pos[:, j], rot[:, j] = t[:, j], R[:, j]
        else:
            pos[:, j] = pos[:, p] + np.einsum("fab,fb->fa", rot[:, p], t[:, j])
            rot[:, j] = rot[:, p] @ R[:, j]
    return pos, rot


def forward_kinematics(bvh: BvhSkeletonMotion) -> tuple[np.ndarray, np.ndarray]:
    """World positions and rotations of every joint.

    Returns
    -------
    positions : float64[F, J, 3]
        File units, the file's world frame.
    rotations : float64[F, J, 3, 3]
        Global rotation of each joint's frame (columns: its axes in world coordinates).
    """
    return _chain(bvh.parents, *_local_transforms(bvh))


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
PRESETS: dict[str, dict[str, str]] = {"cmu-daz": CMU_DAZ}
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
    """

    joints: np.ndarray
    neck_rotation: np.ndarray
    fps: float
    source_frames: np.ndarray
    up_axis: np.ndarray


def load_bvh_joints(path, joint_map: str | Mapping[str, str] = "cmu-daz",
                    units: str | float = "cm", fps: float | None = None,
                    start_frame: int = 1, frames: int | None = None) -> BvhJoints:
    """Load a BVH file as the 14 gaitjax joints, in metres, optionally resampled.

    Parameters
    ----------
    path : str or path-like
        BVH file.
    joint_map : str or mapping
        A preset name (``PRESETS``), a JSON joint-map path, or ``{gaitjax joint: BVH joint}``.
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
    if isinstance(joint_map, str):
        if joint_map in PRESETS:
            jmap = PRESETS[joint_map]
        elif os.path.exists(joint_map):
            jmap = load_joint_map(joint_map)
        else:
            raise InputError(f"joint_map {joint_map!r} is neither a preset "
                             f"({', '.join(PRESETS)}) nor a JSON file")
    else:
        jmap = _check_joint_map(joint_map, "joint_map")
    for g, b in jmap.items():
        if b not in bvh.names:
            raise InputError(f"{src}: joint map sends {g} to {b!r}, which the file lacks")
    if isinstance(units, str):
        if units not in UNITS:
            raise InputError(f"units {units!r}: expected one of {', '.join(UNITS)} or a number")
        scale = UNITS[units]
    elif isinstance(units, (int, float)) and not isinstance(units, bool) and units > 0:
        scale = float(units)
    else:
        raise InputError(f"units must be a unit name or a positive number, got {units!r}")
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
    where = start_frame + step * np.arange(frames)
    t, R = _local_transforms(bvh)
    if exact:
        idx = np.round(where).astype(int)
        t, R = t[idx], R[idx]
    else:
        i0 = np.clip(np.floor(where).astype(int), 0, max(n_file - 2, 0))
        i1, w = np.minimum(i0 + 1, n_file - 1), where - i0
        t = t[i0] + w[:, None, None] * (t[i1] - t[i0])
        R = _slerp(R[i0], R[i1], w)
    pos, rot = _chain(bvh.parents, t, R)
    cols = [bvh.names.index(jmap[g]) for g in JOINTS]
    joints = pos[:, cols] * scale
    up_vec = (joints[:, JOINTS.index("NCK")] - joints[:, JOINTS.index("PEL")]).mean(axis=0)
    up = np.zeros(3)
    k = int(np.argmax(np.abs(up_vec)))
    up[k] = 1.0 if up_vec[k] >= 0 else -1.0
    return BvhJoints(joints, rot[:, cols[JOINTS.index("NCK")]], float(fps), where, up)
