"""``gaitjax demo``: the whole chain on the built-in synthetic walker."""

from __future__ import annotations

import argparse
import io
import json
import time

import numpy as np

from .._candidates.knowledge import default_knowledge
from .._data.walker import VIEWS, WalkerParams, parse_view, synthetic_walk
from .._metrics import evaluate
from .._pipeline import Observations, Settings, interpret
from .._report.figures import stick_figure_png
from .._report.output import write_outputs
from .._report.tables import per_joint_markdown
from ._common import (Progress, int_at_least, log, make_dir, nonneg_float, output_dir,
                      positive_float, print_json)
from ._continuous import add_refine_arguments, refine_outputs


def add_parser(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run the whole chain on the built-in synthetic walker",
        description="Simulate a walker seen by one camera, recover its 3-D gait from the 2-D "
        "points, and compare with the truth. Writes a stick-figure plot (the paper's Figs. 5-7), "
        "a per-joint error table (Table II) and result.json under --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_settings_arguments(p)
    p.add_argument("--view", default="front", metavar="VIEW",
                   help=f"camera: {' | '.join(VIEWS)} | a yaw angle in degrees (0 = straight ahead)")
    p.add_argument("--frames", type=int_at_least(3), default=30, help="number of frames")
    p.add_argument("--fps", type=positive_float, default=30.0, help="frame rate")
    p.add_argument("--noise-px", type=nonneg_float, default=0.0, help="Gaussian pixel noise (std, px)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pixel noise")
    p.add_argument("--height", type=positive_float, default=1.75, help="walker's height (m)")
    p.add_argument("--speed", type=positive_float, default=1.3, help="walking speed (m/s)")
    p.add_argument("--cadence", type=positive_float, default=110.0, help="steps per minute")
    add_paths_arguments(p)
    add_refine_arguments(p)
    p.set_defaults(func=run)


def add_paths_arguments(p) -> None:
    """Options of the revised A* and the transition rule (paper V-A)."""
    p.add_argument("--paths", type=int_at_least(1), default=None, metavar="N",
                   help="also run the revised A*: the N cheapest paths, scored by walking rules 3-5")
    p.add_argument("--delta", type=nonneg_float, default=None, metavar="D",
                   help="revised A*: every path within D of the optimum (with --paths: at most N)")
    p.add_argument("--transitions", choices=("k", "fr"), default="k",
                   help="transition rule: k nearest (see --k) or the paper's FR-distance rule (V-A; --k is "
                   "then ignored)")
    p.add_argument("--fr-threshold-mm", type=positive_float, default=100.0,
                   help="FR rule: a joint whose FR distance exceeds this keeps its F/R label")


def add_settings_arguments(p) -> None:
    """Options of the interpretation shared by the commands that run it."""
    p.add_argument("--k", type=int_at_least(1), default=None,
                   help="transitions per candidate: the k with the smallest angular displacement "
                   "(paper IV-A); default: all")
    p.add_argument("--solver", choices=("dp", "astar", "both"), default="both",
                   help="exact DP, the paper's A*, or both (cross-checked)")
    p.add_argument("--dp", choices=("auto", "full", "bounded"), default="auto",
                   help="how the exact DP runs: every triple (full), branch and bound on the "
                   "limb-wise lower bound (bounded: same optimum, much faster with hundreds of "
                   "candidates a frame), or bounded from 256 candidates a frame on (auto)")
    p.add_argument("--merge-mm", type=nonneg_float, default=10.0,
                   help="merge the two depths of a joint closer than this into one D candidate")
    p.add_argument("--rules", choices=("both", "filter", "penalty", "off", "real"), default="both",
                   help="walking rules as hard filters, unary penalties, both, or off; 'real': "
                   "penalties measured to hold on real captured walking")
    p.add_argument("--strict-filters", action="store_true",
                   help="a frame that a hard filter would empty is an error (default: keep its "
                   "least-violating postures and report the frame under relaxed_frames)")
    p.add_argument("--out", default=None, help="output folder (default: a fresh gaitjax-out-<time>)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--quiet", action="store_true", help="no progress bar or log on stderr")


def settings_from(args) -> Settings:
    return Settings(merge_below=args.merge_mm / 1000.0, k=args.k, solver=args.solver, dp=args.dp,
                    knowledge=default_knowledge(rules=args.rules),
                    transitions=getattr(args, "transitions", "k"),
                    fr_threshold=getattr(args, "fr_threshold_mm", 100.0) / 1000.0,
                    paths=getattr(args, "paths", None), delta=getattr(args, "delta", None),
                    strict=args.strict_filters)


def summary_lines(result: dict) -> list[str]:
    out = [
        f"frames {result['frames']}, view {result.get('view', '-')}, noise {result.get('noise_px', 0):g} px",
        f"candidates per frame: median {int(np.median(result['candidates_per_frame']))}, "
        f"max {max(result['candidates_per_frame'])}; candidate recall {result['candidate_recall']:.3f}",
        f"label accuracy {result['label_accuracy']:.3f}; MPJPE {result['mpjpe_mm']:.1f} mm "
        f"(oracle {result['oracle_mpjpe_mm']:.1f} mm); gross errors {100 * result['gross_error_rate']:.1f} %",
    ]
    if "exact" in result:
        out.append(f"exact DP cost {result['exact']['cost']:.4f}")
    if "astar" in result:
        out.append(f"A* cost {result['astar']['cost']:.4f}, nodes expanded {result['astar']['nodes_expanded']}")
    if "paths" in result:
        sel = result["selected"]
        out.append(f"revised A*: {len(result['paths'])} paths, costs {result['paths'][0]['cost']:.4f} .. "
                   f"{result['paths'][-1]['cost']:.4f}; rules 3-5 select path {sel + 1}: {result['selection_reason']}")
    if result.get("true_path_cost") is not None:
        out.append(f"true path cost {result['true_path_cost']:.4f}")
    if "refine" in result:
        r = result["refine"]
        out.append(f"refined: MPJPE {result.get('mpjpe_refined_mm', float('nan')):.1f} mm, objective "
                   f"{r['objective_before']:.4g} -> {r['objective_after']:.4g} in {r['iterations']} steps, "
                   f"max length residual {r['max_length_residual_mm']:.2f} mm")
    if "soft_value" in result:
        p = np.asarray(result["label_probability"])
        out.append(f"soft value {result['soft_value']:.4f} (gamma {result['soft_gamma']:g}); chosen-label "
                   f"probability: median {np.median(p):.3f}, min {p.min():.3f}")
    return out


def run(args) -> int:
    t_start = time.perf_counter()
    name, _ = parse_view(args.view)
    out = output_dir(args.out, "gaitjax-out")
    settings = settings_from(args)
    seq = synthetic_walk(name if name in VIEWS else float(name), frames=args.frames, fps=args.fps,
                         noise_px=args.noise_px, seed=args.seed,
                         params=WalkerParams(height=args.height, speed=args.speed, cadence=args.cadence))
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    bar = Progress(args.frames, "candidates", args.quiet)
    try:
        interp = interpret(obs, seq.body, seq.camera, seq.head, settings, truth=seq.joints3d, progress=bar)
    finally:
        bar.close()
    result = {"view": seq.view, "noise_px": seq.noise_px, "seed": args.seed, "fps": seq.fps,
              "k": args.k, "solver": args.solver, "rules": args.rules}
    result.update(evaluate(interp, seq.joints3d))
    if "exact" in result and "astar" in result:
        e, a = result["exact"]["cost"], result["astar"]["cost"]
        result["astar_exact_relative_difference"] = abs(a - e) / max(abs(e), 1e-300)
    result["transitions"] = settings.search.transitions
    if settings.search.transitions == "fr":
        result["fr_threshold_mm"] = 1000.0 * settings.search.fr_threshold
    if interp.revised is not None:
        from .._selection import paths_report
        result.update(paths_report(interp, seq.joints3d))
    t_refine = time.perf_counter()
    extra = refine_outputs(args, interp, obs, seq.body, seq.camera, truth=seq.joints3d)
    arrays = extra.pop("_arrays")
    result.update(extra)
    if extra:
        interp.timings["refine_soft_s"] = time.perf_counter() - t_refine
    result["timings_s"] = {k: round(v, 3) for k, v in interp.timings.items()}
    result["run_time_s"] = round(time.perf_counter() - t_start, 3)
    result["out"] = str(out)

    title = f"synthetic walker, view {seq.view}, {args.frames} frames, noise {seq.noise_px:g} px"
    buf = io.BytesIO()
    np.savez(buf, truth=seq.joints3d, recovered=interp.joints3d, path=interp.path, labels=interp.labels, **arrays)
    files = {
        "joints3d.npz": buf.getvalue(),
        "per_joint_errors.md": per_joint_markdown(result["per_joint_error_mm"], f"Per-joint position error, {title}"),
        "stick_figures.png": stick_figure_png(seq.joints3d, interp.joints3d, title),
        "result.json": json.dumps(result, indent=2) + "\n",
    }
    write_outputs(make_dir(out), files)
    if args.json:
        print_json(result)
    else:
        print("\n".join(summary_lines(result)))
        print(f"wrote {out}/result.json, per_joint_errors.md, stick_figures.png, joints3d.npz")
    log(f"done in {result['run_time_s']:.1f} s", args.quiet or args.json)
    return 0
