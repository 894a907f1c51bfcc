"""The body model's neck where the 2-D points give only the shoulders' midpoint.

COCO-17 and MediaPipe have no neck keypoint: their readers make NCK the midpoint of the
shoulders (``Observations.neck_midpoint``; BODY_25B's reader does too, but is not flagged), and
a detector's "neck" is that midpoint by training.  The body model's NCK need not lie there:
given lengths measured by another system (a motion-capture skeleton, a lab's anthropometry) put
it at the base of the neck, 37-48 mm above the shoulders' midpoint on the CMU and Bandai
skeletons.  Taken as the model's neck, the midpoint shortens the torso in the image by that
much, and the candidates tilt the torso in depth to make up the length: 33 degrees noise-free on
CMU 07_03, the root 0.48 m off.

The torso (NCK, RSH, LSH, PEL) is rigid, so the lengths fix where the neck sits against the
other three: in the plane of RSH, LSH and PEL,

    NCK - MS = alpha (MS - PEL) + gamma (RSH - LSH) + beta n,

MS the shoulders' midpoint, n the plane's normal (``neck_coefficients``).  An affine camera keeps
the first two terms' ratios, so the neck's pixels are the same combination of the points'
(``model_neck``); the normal's share (beta, 2-17 mm on those skeletons, its sign not given by the
lengths) and the perspective's (under 6 mm at 5 m) are left out.  A T-shaped torso
(``BodyModel.default``, lengths from ``--height``) has alpha = gamma = 0: the midpoint is its
neck, and nothing moves.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._model.body import JOINT_INDEX as J
from .._model.body import BodyModel


def neck_coefficients(body: BodyModel) -> tuple[float, float, float]:
    """``(alpha, gamma, beta)`` of the neck in ``body``'s rigid torso (module docstring): alpha and
    gamma unitless, beta (m) the neck's distance from the plane of RSH, LSH and PEL."""
    ar, al, p = body.length("NCK-RSH"), body.length("NCK-LSH"), body.length("NCK-PEL")
    w, dr, dl = body.length("RSH-LSH"), body.length("RSH-PEL"), body.length("LSH-PEL")
    # The plane's coordinates: RSH (w/2, 0), LSH (-w/2, 0), MS at the origin, PEL below (y < 0).
    xp = (dl * dl - dr * dr) / (2.0 * w)
    yp2 = dr * dr - (xp - w / 2) ** 2
    xn = (al * al - ar * ar) / (2.0 * w)
    # the neck's squared distance from the shoulder line: 0 where NCK-RSH + NCK-LSH = RSH-LSH (a
    # T-shaped torso, as lengths measured to the shoulders' midpoint give it), and below 0 where
    # the shoulders are wider than the neck reaches: then the neck is taken on the shoulder line
    rn2 = max(ar * ar - (xn - w / 2) ** 2, 0.0)
    if yp2 <= 0:
        raise InputError("segment lengths: RSH-PEL and LSH-PEL do not reach below the shoulder line RSH-LSH; "
                         "check the segment lengths")
    yp = -np.sqrt(yp2)
    # on the circle of radius sqrt(rn2) about the shoulder line, at NCK-PEL from the pelvis (the
    # nearest point of the circle where the lengths do not quite agree)
    yn = float(np.clip((rn2 + yp * yp - p * p + (xn - xp) ** 2) / (2.0 * yp), -np.sqrt(rn2), np.sqrt(rn2)))
    beta = float(np.sqrt(max(rn2 - yn * yn, 0.0)))
    # NCK - MS = (xn, yn) = alpha (MS - PEL) + gamma (RSH - LSH) = alpha (-xp, -yp) + gamma (w, 0)
    alpha = yn / -yp
    gamma = (xn + alpha * xp) / w
    return float(alpha), float(gamma), beta


def model_neck(joints2d: np.ndarray, body: BodyModel) -> np.ndarray:
    """``joints2d [N, 14, 2]`` (px) with NCK, the shoulders' midpoint, moved to where ``body``'s
    neck projects: ``MS + alpha (MS - PEL) + gamma (RSH - LSH)`` of the shoulders' and the
    pelvis' pixels.  Frames missing a shoulder or the pelvis (NaN) keep their NCK."""
    alpha, gamma, _ = neck_coefficients(body)
    x = np.array(joints2d, dtype=np.float64)
    r, l, pel = x[:, J["RSH"]], x[:, J["LSH"]], x[:, J["PEL"]]
    ms = 0.5 * (r + l)
    neck = ms + alpha * (ms - pel) + gamma * (r - l)
    ok = np.isfinite(neck).all(-1) & np.isfinite(x[:, J["NCK"]]).all(-1)
    x[ok, J["NCK"]] = neck[ok]
    return x


def with_model_neck(obs, body: BodyModel):
    """``Observations`` whose NCK is the shoulders' midpoint (``obs.neck_midpoint``) with that
    joint at ``body``'s neck (``model_neck``); others as they are.  The head's neck point is left
    alone: the head model's neck need not be the body model's (a head model measured on the
    person with lengths from ``--height``), so the pipeline still poses the head without it and
    takes only its depth (``_pipeline._root``).  ``model_neck`` reads the shoulders and the pelvis
    only, so applying this twice changes nothing more."""
    if not obs.neck_midpoint:
        return obs
    return dataclasses.replace(obs, joints2d=model_neck(obs.joints2d, body))
