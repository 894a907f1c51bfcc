"""Pinhole camera: ``Camera`` (validated, numpy) and ``Intrinsics`` (the same four numbers as a
JAX pytree, with the one set of pinhole formulas both use).

Convention
----------
Camera frame: x right, y down, z along the optical axis (metres).  Pixels (u, v) with u to the
right and v down.  ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.  A point with z <= 0 is
behind the camera and is an error.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import numpy as np
from jaxtyping import ArrayLike, Float

from .._errors import InputError


class Intrinsics(eqx.Module):
    """``fx, fy, cx, cy`` (pixels) as a pytree, and the pinhole formulas on them.

    Every formula takes ``xp`` (``numpy`` or ``jax.numpy``), so numpy and JAX code compute the
    same thing the same way.  Leaves are whatever was given: Python floats (weakly typed: JAX
    computes in the pixels' dtype), numpy scalars, JAX arrays or tracers (differentiable, e.g.
    the focal length in ``soft_value_from_points``).  ``Camera.intrinsics`` builds one.

    Into a jitted solver the four numbers travel as one array, ``Camera.as_array()`` (a
    ``float[4]`` leaf), and ``Intrinsics.from_array`` unpacks it inside: XLA compiles the
    divisions by four separate scalar arguments differently (it may turn them into
    multiplications by reciprocals), which moves results in their last bits.
    """

    fx: Float[ArrayLike, ""]
    fy: Float[ArrayLike, ""]
    cx: Float[ArrayLike, ""]
    cy: Float[ArrayLike, ""]

    @classmethod
    def from_array(cls, k) -> "Intrinsics":
        """From ``k = (fx, fy, cx, cy)``: ``float[4]``, e.g. ``Camera.as_array()`` inside a jit."""
        return cls(k[0], k[1], k[2], k[3])

    def project(self, points, xp=np):
        """Camera-frame points ``[..., 3]`` (m) -> pixels ``[..., 2]`` (no checks)."""
        z = points[..., 2]
        u = self.fx * points[..., 0] / z + self.cx
        v = self.fy * points[..., 1] / z + self.cy
        return xp.stack([u, v], axis=-1)

    def directions(self, pixels, xp=np):
        """Pixels ``[..., 2]`` -> viewing directions with unit z, ``((u - cx) / fx, (v - cy) / fy, 1)``."""
        x = (pixels[..., 0] - self.cx) / self.fx
        y = (pixels[..., 1] - self.cy) / self.fy
        return xp.stack([x, y, xp.ones_like(x)], axis=-1)

    def rays(self, pixels, xp=np):
        """Pixels ``[..., 2]`` -> unit viewing rays ``[..., 3]`` (camera frame, z > 0)."""
        d = self.directions(pixels, xp)
        return d / xp.sqrt(xp.sum(d * d, axis=-1, keepdims=True))


@dataclasses.dataclass(frozen=True)
class Camera:
    """Intrinsics of a pinhole camera (pixels)."""

    fx: float = 1000.0
    fy: float = 1000.0
    cx: float = 640.0
    cy: float = 360.0

    def __post_init__(self):
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise InputError(f"camera: {name} must be a number, got {value!r}") from None
            if not np.isfinite(value):
                raise InputError(f"camera: {name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        if self.fx <= 0 or self.fy <= 0:
            raise InputError(f"camera: focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    def intrinsics(self) -> Intrinsics:
        """The four numbers as an ``Intrinsics`` (Python floats)."""
        return Intrinsics(self.fx, self.fy, self.cx, self.cy)

    def as_array(self, dtype=float):
        """``jax.numpy`` array ``(fx, fy, cx, cy)`` of ``dtype`` (default: JAX's default float), the
        form the camera takes into jitted code (see ``Intrinsics``)."""
        import jax.numpy as jnp

        return jnp.asarray([self.fx, self.fy, self.cx, self.cy], dtype=dtype)

    @property
    def K(self) -> np.ndarray:
        """float64[3, 3] intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        missing = [k for k in ("fx", "fy", "cx", "cy") if k not in d]
        if missing:
            raise InputError(f"camera: missing field(s) {', '.join(missing)}")
        return cls(d["fx"], d["fy"], d["cx"], d["cy"])

    def as_dict(self) -> dict[str, float]:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}

    def project(self, points: np.ndarray, what: str = "point") -> np.ndarray:
        """Camera-frame points ``[..., 3]`` (m) -> pixels ``[..., 2]``.

        Raises InputError if any point is not finite or lies behind the camera.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.shape[-1] != 3:
            raise InputError(f"{what}: expected [..., 3] coordinates, got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise InputError(f"{what}: coordinates must be finite")
        z = points[..., 2]
        if np.any(z <= 0):
            idx = np.argwhere(z <= 0)[0]
            raise InputError(f"{what} at index {tuple(int(i) for i in idx)} is behind the camera (z = {z[tuple(idx)]:.3f} m)")
        return self.intrinsics().project(points)

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels ``[..., 2]`` -> unit viewing rays ``[..., 3]`` (camera frame, z > 0)."""
        pixels = np.asarray(pixels, dtype=np.float64)
        if pixels.shape[-1] != 2:
            raise InputError(f"image points: expected [..., 2] pixel coordinates, got shape {pixels.shape}")
        if not np.all(np.isfinite(pixels)):
            raise InputError("image points: pixel coordinates must be finite")
        return self.intrinsics().rays(pixels)

    def back_project(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels ``[..., 2]`` and depths z ``[...]`` (m) -> camera-frame points ``[..., 3]``."""
        pixels = np.asarray(pixels, dtype=np.float64)
        depth = np.asarray(depth, dtype=np.float64)
        return self.intrinsics().directions(pixels) * depth[..., None]
