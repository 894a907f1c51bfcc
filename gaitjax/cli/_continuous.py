"""Options and JSON of the continuous refinement and the soft relaxation, for any command.

The refinement (MAP estimation, ``gaitjax._continuous.refine``) runs inside ``interpret`` by
default; its flags are ``--no-refine``, ``--pixel-sigma`` and ``--strict``.  A command wires
these in with two calls::

    add_continuous_flags(parser, command)              # --no-refine, --pixel-sigma, --strict, --soft
    extra, arrays = continuous_outputs(args, interp)   # JSON-ready keys, arrays to write

``continuous_outputs`` adds ``refine`` (``RefineResult.summary()``: sigma_px, up,
objective_before/after, iterations, converged, unreliable_frames, max_length_residual_mm,
reprojection_rms_px) where the refinement ran, and with ``--soft GAMMA`` ``soft_value``,
``soft_gamma`` and ``label_probability`` (frame x labelled joint, the probability of the chosen
label; joint order ``LABELLED_JOINTS``, listed in ``label_probability_joints``).  ``arrays`` is
``{"joints3d_discrete": float[N, 14, 3]}`` where the refinement ran (the discrete path, which
``reconstruct`` writes beside the answer), else ``{}``.

``_segments.combine_continuous`` joins those of the segments of one sequence.
"""

from __future__ import annotations

import dataclasses

import argparse

import numpy as np

from .._continuous.soft_dp import relax
from .._model.body import JOINTS, LABELLED_JOINTS
from ._common import log, positive_float
from ._options import REFINE, add_flags


def _gamma(text: str) -> float:
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"soft-min temperature GAMMA must be a positive number, got {text!r}") from None


class _Deprecated(argparse.Action):
    """``--refine``: the refinement is the default now; accepted, with a note on stderr."""

    def __call__(self, parser, namespace, values, option_string=None):
        log("note: --refine is the default now (--no-refine turns it off)", False)


def add_continuous_flags(parser, command: str) -> None:
    """Add the refinement's flags (``--no-refine``, ``--pixel-sigma``, ``--strict``) and
    ``--soft GAMMA`` to a parser (bad values exit 2)."""
    g = parser.add_argument_group(
        "continuous refinement (MAP: robust reprojection, segment lengths, smooth accelerations and the "
        "walker's knowledge, over the whole sequence) and soft relaxation")
    floor_help = None
    if command == "evaluate":
        floor_help = {"refine.noise_floor": "the least pixel noise the refinement assumes, in per cent of the "
                      "person's image height; 0: none; --pixel-sigma overrides it (default: 1 with a --detector "
                      "profile, whose points are a detector's; 0 on the anatomical points)"
                      "%(default).0s"}          # (that says the default; the formatter's would say None)
    add_flags(g, command, REFINE, help=floor_help)
    g.add_argument("--refine", nargs=0, action=_Deprecated, help=argparse.SUPPRESS)
    g.add_argument("--soft", type=_gamma, default=None, metavar="GAMMA",
                   help="also run the soft-min DP at temperature GAMMA (cost units): soft value and "
                   "the probability of each joint's chosen F/R/D label per frame")


def continuous_outputs(args, interp) -> tuple[dict, dict]:
    """JSON additions of the refinement and ``--soft`` and the arrays (see the module docstring)."""
    out: dict = {"walker_traits": traits_report(interp)} if interp.priors is not None else {}
    out["pixel_sigma_from"] = interp.pixel_sigma_source
    arrays: dict = {}
    if interp.refined is not None:
        out["refine"] = interp.refined.summary()
        arrays["joints3d_discrete"] = interp.joints3d
    if args.soft is not None:
        soft = relax(interp.candidates, interp.pair, interp.dt, args.soft)
        out["soft_value"] = soft.value
        out["soft_gamma"] = soft.gamma
        out["label_probability"] = np.round(soft.chosen_label_probability(interp.labels), 6).tolist()
        out["label_probability_joints"] = [JOINTS[j] for j in LABELLED_JOINTS]
    return out, arrays


def traits_report(interp) -> dict:
    """Where the walker-frame knowledge was centred (``CandidateSettings.traits``): the means and
    tolerances used (degrees), and for ``walker`` the sides the first pass had mirrored and the
    traits of each round that settled them (``settled_deg``, the extrapolation last)."""
    out = {"from": interp.traits,
           "priors_deg": {k: round(float(v), 3) for k, v in dataclasses.asdict(interp.priors).items()}}
    if interp.first_pass is not None:
        out["first_pass_mirrored"] = list(interp.first_pass["mirrored"])
        out["first_pass_cost"] = float(interp.first_pass["cost"])
        f = np.asarray(interp.first_pass["frames"])
        out["first_pass_frames"] = {"first": int(f[0]), "last": int(f[-1]), "stride": int(interp.first_pass["stride"]),
                                    "frames": int(len(f))}
        if interp.first_pass.get("settled") is not None:
            out["settled_deg"] = interp.first_pass["settled"]
    return out
