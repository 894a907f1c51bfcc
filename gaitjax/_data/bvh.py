"""BVH (Biovision Hierarchy) motion capture: the parser and forward kinematics (``bvh_joints``
maps a file to the 14 joints).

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
import os
import re

import numpy as np

from .._errors import InputError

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
    text, source = _text(text_or_path, source)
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
    motion = _motion(text[tk.end:], tk.line, n_frames, out["ncol"], source)
    return BvhSkeletonMotion(names, parents, np.array(offsets, dtype=np.float64), channels,
                             index, float(frame_time), motion)


def _text(text_or_path, source: str | None) -> tuple[str, str]:
    """The BVH text and its name for messages (a str without newline is taken as a path)."""
    is_path = isinstance(text_or_path, os.PathLike) or (
        "\n" not in text_or_path and not text_or_path.lstrip().startswith("HIERARCHY"))
    if not is_path:
        return text_or_path, source or "<bvh text>"
    source = source or os.fspath(text_or_path)
    try:
        with open(text_or_path, encoding="utf-8-sig") as fh:
            return fh.read(), source
    except OSError as err:
        raise InputError(f"{source}: cannot read BVH file: {err.strerror}") from None


def _motion(text: str, line_no: int, n_frames: int, ncol: int, source: str) -> np.ndarray:
    """The MOTION section's rows ``float64[n_frames, ncol]``, one frame a line from ``line_no``."""
    rows = []
    for line in text.split("\n"):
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
    return np.array(rows, dtype=np.float64).reshape(n_frames, ncol)


def _axis_rotation(axis: int, deg: np.ndarray) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, k = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i], R[..., k, k], R[..., i, k], R[..., k, i] = c, c, -s, s
    return R


def local_transforms(bvh: BvhSkeletonMotion) -> tuple[np.ndarray, np.ndarray]:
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


def chain(parents, t: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
    return chain(bvh.parents, *local_transforms(bvh))
