"""``python -m benchmarks detector_check [--walks W ...] [--workers N] [--out DIR]``: the
synthetic check of the detector issue (docs/design.md, "Evaluation protocol").

Every walk of the sweeps (``_walks``), front-right, 60 frames at 30 fps, seen twice with the same
noise draw:

- **detector**: ``evaluate --detector synthetic-openpose``, the points a detector calls the joints
  (hips 4 cm and shoulders 3 cm outside the joint centres, the neck between the shoulders), with
  noise of 1 % of the person's image height smoothed over a Gaussian of 3 frames;
- **matched**: the anatomical joints with the same smoothed noise (``--detector anatomical
  --detector-noise 0.01 --detector-noise-frames 3 --noise-floor 1``: the detector run's floor).

Both are given the anatomical lengths.  The goal: the detector run's refined root-relative MPJPE
within 1.3x of the matched run's, with the torso's lean error reported (``_metrics.torso_lean_error``)
and the noise estimate within a factor of 2 of the points' true error (RMS per image axis against
the anatomical joints' projections).  Writes ``DETECTOR_CHECK.md`` and ``detector_check.json``;
runs go through ``fidelity.sweep`` (one process per run, pinned, with the compilation cache) and
resume from ``detector_check.partial.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from .fidelity import HERE, WALKS, _write, sweep

#: The goal: the detector run's root-relative error at most this times the matched run's.
RATIO_GOAL = 1.3
#: The flags of the matched run: the detector's noise on the anatomical joints, the same floor.
MATCHED_FLAGS = ["--detector-noise", "0.01", "--detector-noise-frames", "3", "--noise-floor", "1"]
KINDS = ("detector", "matched")


def runs(walks=WALKS) -> list[dict]:
    """The check's runs: per walk, the detector's and the matched run (the same seed)."""
    out = []
    for walk in walks:
        base = dict(walk=walk, view="front-right", sigma=0.0, seed=0, missing=0.0, outliers=0.0)
        out.append(dict(base, kind="detector", detector="synthetic-openpose"))
        out.append(dict(base, kind="matched", detector="anatomical", flags=MATCHED_FLAGS))
    return out


def pairs(results: list[dict]) -> dict[str, dict]:
    """Walk -> {"detector": run, "matched": run}, the walks with both runs finished."""
    per: dict[str, dict] = {}
    for r in results:
        if "error" not in r:
            per.setdefault(r["walk"], {})[r["kind"]] = r
    return {w: p for w, p in per.items() if all(k in p for k in KINDS)}


def tables(results: list[dict]) -> str:
    """The markdown tables: per walk, worst ratio first, then the mean."""
    per = pairs(results)
    ratio = {w: p["detector"]["refined"]["rootrel_mpjpe_mm"] / p["matched"]["refined"]["rootrel_mpjpe_mm"]
             for w, p in per.items()}
    order = sorted(per, key=ratio.get, reverse=True)
    lines = ["# The detector's own points against the joints at matched noise",
             "",
             "Front-right, 60 frames at 30 fps, one seed, `evaluate`'s defaults with the exact DP and the anatomical "
             "lengths. **detector**: `--detector synthetic-openpose` (hips 4 cm and shoulders 3 cm outside the joint "
             "centres, the neck between the shoulders, noise of 1 % of the image height smoothed over 3 frames); "
             "**matched**: the anatomical joints with the same noise draw and floor. Refined answers, mm and degrees; "
             f"the goal is a ratio of root-relative MPJPE of at most {RATIO_GOAL:g}. Lean: the mean angle between the "
             "torso axes (pelvis to neck), and its signed part towards the camera. Noise: the estimate the "
             "refinement weighs with, against the points' true error (RMS per image axis, the detector's offsets "
             "included).",
             "",
             "| walk | root-relative: detector / matched (ratio) | PA: detector / matched | absolute: detector / "
             "matched | lean error, deg: detector / matched | lean to camera, deg: detector / matched | noise "
             "estimate / true error, px: detector \\| matched | discrete root-relative: detector / matched |",
             "|---|---|---|---|---|---|---|---|"]

    def cell(p, key, fmt="{:.1f}", stage="refined"):
        return " / ".join(fmt.format(p[k][stage][key]) for k in KINDS)

    def noise(r):
        return f"{r['pixel_sigma']:.2f} / {r['point_error_px']:.2f} ({r['pixel_sigma'] / r['point_error_px']:.2f})"

    for w in order:
        p = per[w]
        lines.append(f"| {w} | {cell(p, 'rootrel_mpjpe_mm')} ({ratio[w]:.2f}) | {cell(p, 'pa_mpjpe_mm')} | "
                     f"{cell(p, 'mpjpe_mm')} | {cell(p, 'lean_error_deg')} | {cell(p, 'lean_to_camera_deg', '{:+.1f}')} | "
                     f"{noise(p['detector'])} \\| {noise(p['matched'])} | "
                     f"{cell(p, 'rootrel_mpjpe_mm', stage='discrete')} |")
    if order:
        def mean(kind, key, stage="refined"):
            return float(np.mean([per[w][kind][stage][key] for w in order]))
        est = {k: [per[w][k]["pixel_sigma"] / per[w][k]["point_error_px"] for w in order] for k in KINDS}
        lines += ["",
                  f"Worst ratio {ratio[order[0]]:.2f} ({order[0]}), mean {np.mean(list(ratio.values())):.2f}, over "
                  f"{len(order)} walks; {sum(ratio[w] <= RATIO_GOAL for w in order)} within {RATIO_GOAL:g}.",
                  f"Mean root-relative: detector {mean('detector', 'rootrel_mpjpe_mm'):.1f}, matched "
                  f"{mean('matched', 'rootrel_mpjpe_mm'):.1f} mm. Mean lean error: detector "
                  f"{mean('detector', 'lean_error_deg'):.1f}°, matched {mean('matched', 'lean_error_deg'):.1f}°; "
                  f"towards the camera {mean('detector', 'lean_to_camera_deg'):+.1f}° and "
                  f"{mean('matched', 'lean_to_camera_deg'):+.1f}°.",
                  f"Noise estimate / true error: detector {min(est['detector']):.2f}-{max(est['detector']):.2f}, "
                  f"matched {min(est['matched']):.2f}-{max(est['matched']):.2f} (the goal: within a factor of 2)."]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks detector_check", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--walks", nargs="+", default=list(WALKS), choices=list(WALKS), metavar="WALK",
                   help="the walks (default: every walk of the sweeps on this machine)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="parallel runs, one core each")
    p.add_argument("--out", default=HERE, help="folder of the outputs (default: benchmarks/)")
    p.add_argument("--from-json", default=None, help="only rebuild the tables from the check's JSON")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.from_json:
        with open(args.from_json) as f:
            saved = json.load(f)
        results, commit = saved["runs"], saved.get("commit")
    else:
        from ._util import code_version, machine
        commit = code_version()
        specs = runs(args.walks)
        t0, n = time.perf_counter(), [0]

        def progress(r):
            n[0] += 1
            what = r.get("error") or (f"refined root-relative {r['refined']['rootrel_mpjpe_mm']:.1f} mm, "
                                      f"{r['seconds']:.0f} s")
            print(f"[detector_check] {n[0]}/{len(specs)} {r['walk']} {r['kind']}: {what}", file=sys.stderr, flush=True)

        partial = os.path.join(args.out, "detector_check.partial.jsonl")
        results = sweep(specs, args.workers, progress, partial, cache=True)
        meta = {"machine": machine(), "commit": commit, "total_s": time.perf_counter() - t0, "workers": args.workers}
        _write(os.path.join(args.out, "detector_check.json"), json.dumps(dict(meta, runs=results), indent=1) + "\n")
        if os.path.exists(partial):
            os.remove(partial)
    md = tables(results)
    if commit:
        title, rest = md.split("\n", 1)
        md = f"{title}\n\nMeasured at commit {commit}.\n{rest}"
    _write(os.path.join(args.out, "DETECTOR_CHECK.md"), md + "\n")
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
