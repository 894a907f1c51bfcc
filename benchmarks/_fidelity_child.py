"""One run of the fidelity sweep (``fidelity``): ``python -m benchmarks._fidelity_child SPEC``.

SPEC is JSON ``{walk, view, sigma, seed, missing, outliers[, height, pitch, flags]}`` (``walk`` a name
of ``_walks``; ``view`` a name or a yaw in degrees; ``height`` the camera's (m, default 1.2),
``pitch`` degrees or "aim", default 0; ``detector`` an ``evaluate --detector`` profile; ``flags``
extra ``evaluate`` flags);
prints one JSON line: the spec,
the discrete and the refined field metrics with their error budgets and joint-limit reports
(``gaitjax._metrics``; the truth's limit report beside them),
candidate recall, label accuracy, the estimated pixel noise and the points' true error
(``point_error_px``), the stage timings and the seconds.
The settings are ``evaluate``'s defaults with the exact DP.
"""

from __future__ import annotations

import json
import sys
import time
import warnings


def setup(spec: dict, *flags: str):
    """``(sequence, observations, settings)`` of a run SPEC: the walk seen by its camera, and
    ``evaluate``'s settings with the exact DP (and ``flags``, e.g. ``--no-refine``)."""
    from gaitjax._data.mocap import mocap_sequence
    from gaitjax.cli import build_parser
    from gaitjax.cli.evaluate import evaluate_settings, observations

    from ._walks import load

    bvh = load(spec["walk"], fps=30.0, frames=60)
    seq, _ = mocap_sequence(bvh, spec["view"], distance=5.0, height=spec.get("height", 1.2), focal_px=1000.0,
                            noise_px=spec["sigma"], seed=spec["seed"], pitch_deg=spec.get("pitch", 0.0))
    args = build_parser().parse_args(["evaluate", "walk.bvh", "--solver", "dp", "--missing", str(spec["missing"]),
                                      "--outliers", str(spec["outliers"]), "--seed", str(spec["seed"]),
                                      *(("--detector", spec["detector"]) if spec.get("detector") else ()),
                                      *spec.get("flags", ()), *flags])
    return seq, observations(seq, args), evaluate_settings(args)


def point_error_px(seq, obs) -> float:
    """The 2-D points' true error: RMS per image axis of the joints' pixels against the
    projections of the anatomical joints (px; the points a detector missed left out)."""
    import numpy as np

    d = np.asarray(obs.joints2d, np.float64) - seq.camera.project(seq.joints3d, "joint")
    return float(np.sqrt(np.nanmean(d ** 2)))


def main(spec: dict) -> dict:
    t0 = time.perf_counter()
    from gaitjax.cli._cache import enable_compilation_cache

    enable_compilation_cache()          # as the command line does; off under GAITJAX_NO_CACHE (``fidelity._run_one``)
    from gaitjax._metrics import evaluate
    from gaitjax._pipeline import interpret

    seq, obs, settings = setup(spec)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        interp = interpret(obs, seq.body, seq.camera, seq.head, settings, truth=seq.joints3d)
    m = evaluate(interp, seq.joints3d)
    return dict(spec, point_error_px=point_error_px(seq, obs), discrete=m["discrete"], refined=m["refined"],
                candidate_recall=m["candidate_recall"],
                oracle_mpjpe_mm=m["oracle_mpjpe_mm"], truth_limits=m["truth_limits"],
                label_accuracy=m["label_accuracy"], limb_label_accuracy=m["limb_label_accuracy"],
                decisive_limb_label_accuracy=m["decisive_limb_label_accuracy"],
                pixel_sigma=float(interp.pixel_sigma), refine=interp.refined.summary(),
                warnings=[str(w.message) for w in caught], timings=interp.timings,
                seconds=time.perf_counter() - t0)


if __name__ == "__main__":
    print(json.dumps(main(json.loads(sys.argv[1]))))
