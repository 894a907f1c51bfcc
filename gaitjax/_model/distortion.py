"""Lens distortion: OpenCV's radial-tangential model (k1 k2 p1 p2 k3) and its inverse.

Convention
----------
On normalised image coordinates ``(x, y) = ((u - cx) / fx, (v - cy) / fy)`` of an ideal pinhole,
with ``r^2 = x^2 + y^2``, the lens moves a point to

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y

exactly as ``cv2.projectPoints`` / ``cv2.undistortPoints`` define it.  ``undistort`` inverts it by
Newton's method on the 2 x 2 Jacobian, from the distorted point, vectorised over all points; it
converges to machine precision in a few steps inside the lens's monotone region (on the test's
k1 = -0.2 to 1e-12 px of ``cv2.undistortPoints`` run to convergence).  The pipeline undistorts
the keypoints before anything else and then works with the pinhole ``Camera`` alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .camera import Camera

#: Newton steps of ``undistort`` (each one costs a few array operations).
NEWTON_STEPS = 20
NAMES = ("k1", "k2", "p1", "p2", "k3")


@dataclasses.dataclass(frozen=True)
class Distortion:
    """OpenCV distortion coefficients ``k1 k2 p1 p2 k3`` (dimensionless)."""

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    @classmethod
    def from_coefficients(cls, coeffs, what: str = "dist_coeffs") -> "Distortion":
        """From OpenCV's vector: 4 (k1 k2 p1 p2) or 5 numbers; 8, 12 or 14 when the rational,
        thin-prism and tilt terms after the fifth are all zero."""
        try:
            c = np.asarray(coeffs, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"{what}: distortion coefficients must be numbers") from None
        if c.size not in (4, 5, 8, 12, 14):
            raise InputError(f"{what}: {c.size} distortion coefficients, expected 4 or 5 (k1 k2 p1 p2 [k3]) "
                             "as OpenCV writes them")
        if not np.all(np.isfinite(c)):
            raise InputError(f"{what}: distortion coefficients must be finite")
        if c.size > 5 and np.any(c[5:] != 0):
            raise InputError(f"{what}: {c.size} distortion coefficients with non-zero rational/prism/tilt terms "
                             "(k4 and beyond); only k1 k2 p1 p2 k3 are supported")
        return cls(*(float(v) for v in c[:5]), *(() if c.size >= 5 else (0.0,)))

    @property
    def coefficients(self) -> np.ndarray:
        """float64[5] (k1, k2, p1, p2, k3)."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3])

    @property
    def is_zero(self) -> bool:
        return not np.any(self.coefficients)

    def as_dict(self) -> dict[str, float]:
        return dict(zip(NAMES, (float(v) for v in self.coefficients)))

    def distort_normalised(self, xy: np.ndarray) -> np.ndarray:
        """Ideal normalised coordinates ``[..., 2]`` -> distorted ones ``[..., 2]``."""
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
        xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x)
        yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def undistort_normalised(self, xyd: np.ndarray, steps: int = NEWTON_STEPS) -> np.ndarray:
        """Distorted normalised coordinates ``[..., 2]`` -> ideal ones (Newton, as the module says).
        NaN stays NaN."""
        xyd = np.asarray(xyd, dtype=np.float64)
        xy = xyd.copy()
        k1, k2, k3, p1, p2 = self.k1, self.k2, self.k3, self.p1, self.p2
        for _ in range(steps):
            x, y = xy[..., 0], xy[..., 1]
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)           # d radial / d r2
            res = self.distort_normalised(xy) - xyd
            # Jacobian of distort_normalised
            a = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
            b = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
            c = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
            d = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
            det = a * d - b * c
            dx = (d * res[..., 0] - b * res[..., 1]) / det
            dy = (a * res[..., 1] - c * res[..., 0]) / det
            xy = xy - np.stack([dx, dy], axis=-1)
        return xy


def distort_pixels(pixels: np.ndarray, camera: Camera, distortion: Distortion) -> np.ndarray:
    """Ideal pinhole pixels ``[..., 2]`` -> the pixels the distorting lens gives."""
    pixels = np.asarray(pixels, dtype=np.float64)
    f, c = np.array([camera.fx, camera.fy]), np.array([camera.cx, camera.cy])
    return distortion.distort_normalised((pixels - c) / f) * f + c


def undistort_pixels(pixels: np.ndarray, camera: Camera, distortion: Distortion | None) -> np.ndarray:
    """Distorted pixels ``[..., 2]`` -> the ideal pinhole pixels of ``camera`` (NaN stays NaN).

    Raises InputError when a point lies outside the region where the model can be inverted (the
    Newton iteration does not land on the distorted point: far beyond the calibrated field).
    """
    pixels = np.asarray(pixels, dtype=np.float64)
    if distortion is None or distortion.is_zero:
        return pixels
    f, c = np.array([camera.fx, camera.fy]), np.array([camera.cx, camera.cy])
    xyd = (pixels - c) / f
    xy = distortion.undistort_normalised(xyd)
    err = np.abs(distortion.distort_normalised(xy) - xyd) * f
    bad = np.isfinite(pixels).all(-1) & ~(np.where(np.isnan(err), np.inf, err).max(axis=-1) < 1e-6)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"point at index {idx} ({pixels[idx][0]:.1f}, {pixels[idx][1]:.1f}) px lies where the "
                         "distortion model cannot be inverted (outside the calibrated field)")
    return xy * f + c
