"""The floor as the camera sees it: its normal (the up direction) and the camera's height above it.

A camera frame (x right, y down, z along the optical axis, ``camera.py``) says nothing of which
way is up or where the floor is.  ``Floor`` carries what a user may know of it:

- ``up``: the floor's unit normal in the camera frame, pointing away from the floor.  From the
  camera's pitch (``from_pitch``: no roll, looking ``pitch_deg`` below the horizontal, so
  ``up = (0, -cos p, -sin p)``) or from a floor normal measured otherwise (``from_normal``, e.g. a
  plane fitted to a calibration board on the floor);
- ``height``: the camera centre's height above the floor (m), optional.

With the height, ``to_floor`` maps camera-frame points into the *floor frame*: origin on the floor
straight below the camera, y up (height above the floor), x the camera's x laid level, z = x cross
y (level, pointing back towards the camera); a right-handed frame, metres.  A joint's floor-frame
y is its height above the floor.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError

#: A floor normal closer than this (degrees) to the camera's x axis leaves no level x direction.
MIN_ROLL_MARGIN_DEG = 10.0


@dataclasses.dataclass(frozen=True)
class Floor:
    """``up``: float64[3], unit floor normal in the camera frame; ``height``: float or None (m)."""

    up: np.ndarray
    height: float | None = None

    def __post_init__(self):
        up = np.asarray(self.up, dtype=np.float64)
        if up.shape != (3,) or not np.isfinite(up).all() or np.linalg.norm(up) < 1e-9:
            raise InputError(f"floor normal: expected three finite numbers, not all zero, got {self.up!r}")
        up = up / np.linalg.norm(up)
        if up[1] > 0:
            raise InputError(f"floor normal {tuple(float(v) for v in up)} points down the image (camera y is down): "
                             "give the normal pointing away from the floor, towards the camera's side")
        if abs(up[0]) > np.cos(np.deg2rad(MIN_ROLL_MARGIN_DEG)):
            raise InputError(f"floor normal {tuple(float(v) for v in up)} is within {MIN_ROLL_MARGIN_DEG:g} degrees "
                             "of the camera's x axis (a camera rolled on its side)")
        if self.height is not None and not (np.isfinite(self.height) and self.height > 0):
            raise InputError(f"camera height {self.height!r}: the camera centre's height above the floor, a "
                             "positive number of metres")
        object.__setattr__(self, "up", up)

    @classmethod
    def from_pitch(cls, pitch_deg: float, height: float | None = None) -> "Floor":
        """A camera without roll looking ``pitch_deg`` degrees below the horizontal (negative:
        above), in (-80, 80)."""
        if not np.isfinite(pitch_deg) or abs(pitch_deg) >= 80:
            raise InputError(f"pitch {pitch_deg!r}: degrees below the horizontal, in (-80, 80)")
        p = np.deg2rad(pitch_deg)
        return cls(np.array([0.0, -np.cos(p), -np.sin(p)]), height)

    @classmethod
    def from_normal(cls, normal, height: float | None = None) -> "Floor":
        """A floor normal ``[3]`` in the camera frame (any length), pointing away from the floor."""
        return cls(np.asarray(normal, dtype=np.float64), height)

    @property
    def pitch_deg(self) -> float:
        """The optical axis' angle below the horizontal (degrees)."""
        return float(np.degrees(np.arcsin(np.clip(-self.up[2], -1.0, 1.0))))

    def rotation(self) -> np.ndarray:
        """``float64[3, 3]``: rows are the floor frame's x, y, z axes in the camera frame."""
        y = self.up
        x = np.array([1.0, 0.0, 0.0]) - y[0] * y
        x /= np.linalg.norm(x)
        return np.stack([x, y, np.cross(x, y)])

    def to_floor(self, points: np.ndarray) -> np.ndarray:
        """Camera-frame points ``[..., 3]`` (m) -> floor frame ``[..., 3]`` (m); needs ``height``."""
        if self.height is None:
            raise InputError("the floor frame needs the camera's height above the floor")
        origin = -self.height * self.up
        return (np.asarray(points, dtype=np.float64) - origin) @ self.rotation().T

    def heights(self, points: np.ndarray) -> np.ndarray:
        """``float[...]``: the height above the floor (m) of camera-frame points ``[..., 3]``."""
        if self.height is None:
            raise InputError("heights above the floor need the camera's height above the floor")
        return np.asarray(points, dtype=np.float64) @ self.up + self.height

    def as_dict(self) -> dict:
        return {"up": [float(v) for v in self.up], "pitch_deg": round(self.pitch_deg, 6),
                "camera_height_m": None if self.height is None else float(self.height)}
