"""Options and JSON of the continuous refinement and the soft relaxation, for any command.

A command that runs ``interpret`` wires these in with two calls::

    add_continuous_flags(parser, command)              # --refine, --refine-weight, --strict, --soft ...
    extra, arrays = continuous_outputs(args, interp, obs, body, camera, settings.refine, truth=None)
    result.update(extra)                               # JSON-ready keys

``continuous_outputs`` adds (only for the options given): ``refine`` {objective_before,
objective_after, iterations, max_length_residual_mm, converged, accepted, result, residuals_*};
with ``truth`` ``mpjpe_refined_mm`` and the root-aligned ``mpjpe_root_aligned_mm`` /
``mpjpe_refined_root_aligned_mm`` (each posture translated so its NCK sits on the true NCK);
with ``--soft GAMMA`` ``soft_value``, ``soft_gamma`` and ``label_probability`` (frame x
labelled joint, the probability of the chosen label; joint order ``LABELLED_JOINTS``, listed in
``label_probability_joints``).  ``arrays`` is ``{"joints3d_refined": float[N, 14, 3]}`` with
``--refine`` (``reconstruct`` writes it as ``joints3d_refined.csv``), else ``{}``.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from .._continuous.refine import RefineError, refine
from .._continuous.soft_dp import relax
from .._errors import InputError
from .._model.body import JOINTS, LABELLED_JOINTS
from .._settings import RefineSettings
from ._common import log, positive_float
from ._options import REFINE, add_flags


def _gamma(text: str) -> float:
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"soft-min temperature GAMMA must be a positive number, got {text!r}") from None


def add_continuous_flags(parser, command: str) -> None:
    """Add ``--refine``, the refinement's settings (``--refine-weight``, ``--refine-depth-only``,
    ``--refine-noise-px``, ``--strict``) and ``--soft GAMMA`` to a parser (bad values exit 2)."""
    g = parser.add_argument_group("continuous refinement and soft relaxation")
    g.add_argument("--refine", action="store_true",
                   help="refine the chosen path: joints move along their rays (and the 2-D points a "
                   "little) under the segment lengths and the angular-acceleration smoothness")
    add_flags(g, command, REFINE)
    g.add_argument("--soft", type=_gamma, default=None, metavar="GAMMA",
                   help="also run the soft-min DP at temperature GAMMA (cost units): soft value and "
                   "the probability of each joint's chosen F/R/D label per frame")


def _mpjpe_mm(x, truth, align_root=False):
    if align_root:
        x = x - x[:, :1]
        truth = truth - truth[:, :1]
    return float(1000.0 * np.linalg.norm(x - truth, axis=-1).mean())


def _refined(args, interp, obs, body, camera, settings: RefineSettings, truth) -> tuple[dict, np.ndarray]:
    """The ``refine`` JSON block (and the MPJPE keys with ``truth``) and the refined joints."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        try:
            res = refine(interp.joints3d, obs.joints2d, body, camera, obs.fps, settings)
        except RefineError as exc:
            raise InputError(f"--strict: {exc}") from None
    for w in caught:
        log(f"warning: {w.message}", args.quiet or args.json)
    out = {"refine": res.summary()}
    out["refine"]["smooth_weight"] = float(settings.smooth_weight)
    out["refine"]["move_2d"] = settings.move_2d
    out["refine"]["pixel_noise_px"] = float(settings.pixel_noise)
    if truth is not None:
        truth = np.asarray(truth, dtype=np.float64)
        out["mpjpe_refined_mm"] = _mpjpe_mm(res.joints3d, truth)
        out["mpjpe_root_aligned_mm"] = _mpjpe_mm(interp.joints3d, truth, True)
        out["mpjpe_refined_root_aligned_mm"] = _mpjpe_mm(res.joints3d, truth, True)
    return out, res.joints3d


def continuous_outputs(args, interp, obs, body, camera, settings: RefineSettings, truth=None) -> tuple[dict, dict]:
    """JSON additions of ``--refine`` / ``--soft`` and the arrays (see the module docstring).

    Raises
    ------
    InputError
        With ``--strict``, when the refinement does not converge.
    """
    out: dict = {}
    arrays: dict = {}
    if args.refine:
        extra, arrays["joints3d_refined"] = _refined(args, interp, obs, body, camera, settings, truth)
        out.update(extra)
    if args.soft is not None:
        soft = relax(interp.candidates, interp.pair, interp.dt, args.soft)
        out["soft_value"] = soft.value
        out["soft_gamma"] = soft.gamma
        out["label_probability"] = np.round(soft.chosen_label_probability(interp.labels), 6).tolist()
        out["label_probability_joints"] = [JOINTS[j] for j in LABELLED_JOINTS]
    return out, arrays
