"""``python -m benchmarks lengths [--seeds N] [--noise PX] [--walks W ...] [--out DIR]``: segment lengths from the height alone.

Issue 14's goal: on the three CMU walks (``tests/data/cmu``), front-right, at 2 px, given only the
person's height, the segment lengths within 1.5 cm RMS of the truth and the MPJPE within 15 % of the
same run given the true lengths.

Per walk and seed, ``gaitjax evaluate --export-openpose`` writes the 2-D points (60 frames at
30 fps, 5 m, Gaussian noise) with the true segments and head model; then ``gaitjax reconstruct``
runs on those files five times, with its defaults otherwise (exact DP, refinement):
- ``segments``: the true lengths (``--segments``) and the true head model (the one that made
  the head points: ``evaluate`` attaches the standard head of a 1.75 m adult to every capture);
- ``height``: ``--height`` only, the subject's standing height (``standing_height``: the rest
  pose's eye height / 0.936, 1.633 m for the one skeleton of the three walks), the true head;
- ``height, default head``: ``--height`` and no head model, what a user without one runs (the
  standard head scaled by the height, here 6.7 % smaller than the one that made the points, then
  to agree with the estimated lengths, ``head_for_lengths``: 2.7-4 % smaller);
- ``leg-matched height``: a diagnostic, ``--height`` set to the true thigh + shank over the
  prior's 0.491 of the height (1.674 m), the height for which the anthropometric ratio holds, so
  that what is left is the estimator's error and not the prior's (the true head);
- ``leg-matched height, default head``: the same height and no head model, which shows whether
  what the default head loses is the prior's or the head's.

Reports the lengths' RMS against the truth and the absolute, root-relative and PA-MPJPE of the
refined result (mm) of each, and each ``--height`` run's ratio to the ``segments`` run.  Writes
``benchmarks/LENGTHS.md`` and ``benchmarks/lengths.json`` (``--out``: elsewhere).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
WALKS = ("07_03", "08_08", "16_15")
RUNS = ("segments", "height", "height, default head", "leg-matched height", "leg-matched height, default head")


def _cli(argv: list[str]) -> dict:
    """``gaitjax ARGV --json --quiet`` in this process: its JSON."""
    from gaitjax.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = main(argv + ["--json", "--quiet"])
    if status != 0:
        raise RuntimeError(f"gaitjax {' '.join(argv)}: exit {status}")
    return json.loads(buf.getvalue())


def one(walk: str, seed: int, noise: float, tmp: str) -> dict:
    """The runs of one walk and seed (``RUNS``): lengths and errors."""
    from gaitjax._data.mocap import standing_height
    from gaitjax._metrics import field_metrics
    from gaitjax._model.body import _TREE_FRACTIONS, BodyModel

    bvh = os.path.join(ROOT, "tests", "data", "cmu", f"{walk}.bvh")
    d = os.path.join(tmp, f"{walk}_{seed}")
    _cli(["evaluate", bvh, "--view", "front-right", "--noise-px", str(noise), "--seed", str(seed),
          "--export-openpose", os.path.join(d, "op"), "--out", os.path.join(d, "ev")])
    truth = np.load(os.path.join(d, "ev", "joints3d.npz"))["truth"]
    op = os.path.join(d, "op")
    with open(os.path.join(op, "segments.json")) as f:
        true_body = BodyModel.from_dict(json.load(f))
    height = standing_height(bvh)
    leg = true_body.as_dict()
    leg_height = (leg["RHP-RKN"] + leg["RKN-RAK"] + leg["LHP-LKN"] + leg["LKN-LAK"]) / 2 / (_TREE_FRACTIONS["RHP-RKN"] + _TREE_FRACTIONS["RKN-RAK"])
    base = ["reconstruct", os.path.join(op, "keypoints"), "--camera", os.path.join(op, "camera.json"), "--fps", "30"]
    head = ["--head-model", os.path.join(op, "head_model.json")]
    argv = {"segments": ["--segments", os.path.join(op, "segments.json")] + head,
            "height": ["--height", f"{height:.4f}"] + head,
            "height, default head": ["--height", f"{height:.4f}"],
            "leg-matched height": ["--height", f"{leg_height:.4f}"] + head,
            "leg-matched height, default head": ["--height", f"{leg_height:.4f}"]}
    row = {"walk": walk, "seed": seed, "noise_px": noise, "height_m": height, "leg_matched_height_m": leg_height}
    for name in RUNS:
        out = os.path.join(d, name.replace(", ", "_").replace(" ", "_"))
        t0 = time.perf_counter()
        result = _cli(base + argv[name] + ["--out", out])
        joints = np.load(os.path.join(out, "joints3d.npz"))["joints3d"]
        body = BodyModel.from_dict(result["segment_lengths_m"])
        m = field_metrics(joints, truth)
        row[name] = {"length_rms_mm": 1000 * float(np.sqrt(np.mean((body.lengths - true_body.lengths) ** 2))),
                     "lengths_m": body.as_dict(), "wall_s": time.perf_counter() - t0,
                     **{k: m[k] for k in ("mpjpe_mm", "rootrel_mpjpe_mm", "pa_mpjpe_mm")}}
    return row


def table(rows: list[dict], commit: str) -> str:
    def cell(r, run, key):
        v = r[run][key]
        if run == "segments" or key == "length_rms_mm":
            return f"{v:.1f}"
        return f"{v:.1f} ({v / r['segments'][key]:.2f}x)"

    lines = [f"## Segment lengths from the height alone (at {commit})", "",
             f"CMU walks front-right, 60 frames at 30 fps, {rows[0]['noise_px']:g} px, refined; "
             f"height {rows[0]['height_m']:.3f} m (the rest pose's). MPJPE in mm, and the ratio to the run "
             "given the true lengths. Goal: lengths within 15 mm RMS, MPJPE within 1.15x.", "",
             "| walk | seed | run | length RMS mm | MPJPE | root-relative | PA-MPJPE |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        for run in RUNS:
            lines.append(f"| {r['walk']} | {r['seed']} | {run} | {cell(r, run, 'length_rms_mm')} | "
                         f"{cell(r, run, 'mpjpe_mm')} | {cell(r, run, 'rootrel_mpjpe_mm')} | {cell(r, run, 'pa_mpjpe_mm')} |")
    mean = lambda run, key: np.mean([r[run][key] for r in rows])           # noqa: E731
    lines += ["", "Mean over the walks and seeds:", "", "| run | length RMS mm | MPJPE | root-relative | PA-MPJPE |",
              "|---|---|---|---|---|"]
    for run in RUNS:
        ratio = lambda key: "" if run == "segments" else f" ({mean(run, key) / mean('segments', key):.2f}x)"  # noqa: E731
        lines.append(f"| {run} | {mean(run, 'length_rms_mm'):.1f} | "
                     + " | ".join(f"{mean(run, k):.1f}{ratio(k)}" for k in ("mpjpe_mm", "rootrel_mpjpe_mm", "pa_mpjpe_mm"))
                     + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks lengths", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=2, help="noise seeds per walk")
    p.add_argument("--noise", type=float, default=2.0, help="pixel noise (px)")
    p.add_argument("--walks", nargs="+", default=list(WALKS), choices=WALKS, help="the CMU walks")
    p.add_argument("--out", default=HERE, help="folder of LENGTHS.md and lengths.json")
    args = p.parse_args(argv)
    os.environ.setdefault("GAITJAX_NO_CACHE", "1")
    from ._util import code_version, machine
    commit = code_version()

    rows = []
    with tempfile.TemporaryDirectory(prefix="gaitjax-lengths-") as tmp:
        for walk in args.walks:
            for seed in range(args.seeds):
                print(f"[lengths] {walk} seed {seed} ...", file=sys.stderr, flush=True)
                rows.append(one(walk, seed, args.noise, tmp))
    md = table(rows, commit)
    print(md)
    os.makedirs(args.out, exist_ok=True)
    for name, text in (("LENGTHS.md", md), ("lengths.json", json.dumps(
            {"commit": commit, "machine": machine(), "rows": rows}, indent=1, default=str) + "\n")):
        path = os.path.join(args.out, name)
        with open(path + ".tmp", "w") as f:
            f.write(text)
        os.replace(path + ".tmp", path)
    print(f"[lengths] wrote {args.out}/LENGTHS.md, lengths.json", file=sys.stderr)
    return 0
