"""Options and JSON of the continuous refinement and the soft relaxation, for any command.

A command that runs ``interpret`` wires these in with two calls::

    add_refine_arguments(parser)                       # --refine, --refine-weight, --strict, --soft ...
    extra = refine_outputs(args, interp, obs, body, camera, truth=None)
    arrays = extra.pop("_arrays")                      # {"joints3d_refined": float[N, 14, 3]} or {}
    result.update(extra)                               # JSON-ready keys

``refine_outputs`` adds (only for the options given): ``refine`` {objective_before,
objective_after, iterations, max_length_residual_mm, converged, accepted, result, residuals_*};
with ``truth`` ``mpjpe_refined_mm`` and the root-aligned ``mpjpe_root_aligned_mm`` /
``mpjpe_refined_root_aligned_mm`` (each posture translated so its NCK sits on the true NCK);
with ``--soft GAMMA`` ``soft_value``, ``soft_gamma`` and ``label_probability`` (frame x
labelled joint, the probability of the chosen label; joint order ``LABELLED_JOINTS``, listed in
``label_probability_joints``).  ``reconstruct`` writes ``arrays["joints3d_refined"]`` as
``joints3d_refined.csv``.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from .._continuous.refine import RefineError, refine
from .._errors import InputError
from .._model.body import JOINTS, LABELLED_JOINTS
from .._settings import RefineSettings
from ._common import log, nonneg_float, positive_float


def _gamma(text: str) -> float:
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"soft-min temperature GAMMA must be a positive number, got {text!r}") from None


def add_refine_arguments(parser) -> None:
    """Add ``--refine``, ``--refine-weight``, ``--refine-depth-only``, ``--refine-noise-px``,
    ``--strict`` and ``--soft GAMMA`` to an argparse parser (bad values exit 2)."""
    g = parser.add_argument_group("continuous refinement and soft relaxation")
    g.add_argument("--refine", action="store_true",
                   help="refine the chosen path: joints move along their rays (and the 2-D points a "
                   "little) under the segment lengths and the angular-acceleration smoothness")
    g.add_argument("--refine-weight", type=nonneg_float, default=RefineSettings().smooth_weight, metavar="W",
                   help="weight of the smoothness term ((m^2/s^2)^-2)")
    g.add_argument("--refine-depth-only", action="store_true",
                   help="keep the 2-D points fixed; only the depths move")
    g.add_argument("--refine-noise-px", type=positive_float, default=None, metavar="PX",
                   help="stated pixel noise weighting the 2-D corrections (default: --noise-px if "
                   "the command has it and it is positive, else 1)")
    g.add_argument("--strict", action="store_true",
                   help="a refinement that does not converge is an error (exit 2) instead of a warning")
    g.add_argument("--soft", type=_gamma, default=None, metavar="GAMMA",
                   help="also run the soft-min DP at temperature GAMMA (cost units): soft value and "
                   "the probability of each joint's chosen F/R/D label per frame")


def _mpjpe_mm(x, truth, align_root=False):
    if align_root:
        x = x - x[:, :1]
        truth = truth - truth[:, :1]
    return float(1000.0 * np.linalg.norm(x - truth, axis=-1).mean())


def refine_outputs(args, interp, obs, body, camera, truth=None) -> dict:
    """JSON additions of ``--refine`` / ``--soft`` (see the module docstring).

    Parameters
    ----------
    args : argparse.Namespace with the options of ``add_refine_arguments``
    interp : Interpretation;  obs : Observations;  body : BodyModel;  camera : Camera
    truth : float[frames, 14, 3], optional  true joints (adds the MPJPE keys)

    Returns
    -------
    dict of JSON-ready values plus ``"_arrays"``: ``{"joints3d_refined": float64[N, 14, 3]}``
    with ``--refine`` (``{}`` otherwise); pop it before serialising.

    Raises
    ------
    InputError
        With ``--strict``, when the refinement does not converge; a non-positive gamma.
    """
    out: dict = {"_arrays": {}}
    if getattr(args, "refine", False):
        noise = getattr(args, "refine_noise_px", None)
        if noise is None:
            stated = getattr(args, "noise_px", None)
            noise = stated if stated else 1.0
        quiet = getattr(args, "quiet", False) or getattr(args, "json", False)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            try:
                res = refine(interp.joints3d, obs.joints2d, body, camera, obs.fps,
                             smooth_weight=args.refine_weight,
                             move_2d=not getattr(args, "refine_depth_only", False),
                             pixel_noise=noise, strict=getattr(args, "strict", False))
            except RefineError as exc:
                raise InputError(f"--strict: {exc}") from None
        for w in caught:
            log(f"warning: {w.message}", quiet)
        out["refine"] = res.summary()
        out["refine"]["smooth_weight"] = float(args.refine_weight)
        out["refine"]["move_2d"] = not getattr(args, "refine_depth_only", False)
        out["refine"]["pixel_noise_px"] = float(noise)
        out["_arrays"]["joints3d_refined"] = res.joints3d
        if truth is not None:
            truth = np.asarray(truth, dtype=np.float64)
            out["mpjpe_refined_mm"] = _mpjpe_mm(res.joints3d, truth)
            out["mpjpe_root_aligned_mm"] = _mpjpe_mm(interp.joints3d, truth, True)
            out["mpjpe_refined_root_aligned_mm"] = _mpjpe_mm(res.joints3d, truth, True)
    if getattr(args, "soft", None) is not None:
        from .._continuous.soft_dp import relax

        soft = relax(interp.candidates, interp.pair, interp.dt, args.soft)
        out["soft_value"] = soft.value
        out["soft_gamma"] = soft.gamma
        out["label_probability"] = np.round(soft.chosen_label_probability(interp.labels), 6).tolist()
        out["label_probability_joints"] = [JOINTS[j] for j in LABELLED_JOINTS]
    return out


__all__ = ["add_refine_arguments", "refine_outputs"]
