"""``gaitjax demo``: the whole chain on the built-in synthetic walker."""

from __future__ import annotations

import argparse
import dataclasses
import io
import time

import numpy as np

from .._data.walker import VIEWS, WalkerParams, parse_view, synthetic_walk
from .._data.walker_population import WALKER_PRESETS, walker_named
from .._feet.feet import reconstruct_feet
from .._metrics import evaluate
from .._scoring import score_feet
from .._pipeline import Observations
from .._report.figures import stick_figure_png
from .._report.tables import per_joint_markdown
from .._selection import paths_report
from ._common import Run, add_output_flags, astar_exact_difference, int_at_least, nonneg_float, positive_float, summary_lines
from ._continuous import add_continuous_flags, continuous_outputs
from ._options import INTERPRET, PATHS, REFINE, WALKER, add_flags, dest, settings_from, values_from

#: The settings this command's flags set.
FLAGS = INTERPRET + PATHS + REFINE


def add_parser(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run the whole chain on the built-in synthetic walker",
        description="Simulate a walker seen by one camera, recover its 3-D gait from the 2-D "
        "points, and compare with the truth. Writes a stick-figure plot (the paper's Figs. 5-7), "
        "a per-joint error table (Table II) and result.json under --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_flags(p, "demo", INTERPRET)
    add_output_flags(p, "gaitjax-out")
    p.add_argument("--view", default="front", metavar="VIEW",
                   help=f"camera: {' | '.join(VIEWS)} | a yaw angle in degrees (0 = straight ahead)")
    p.add_argument("--frames", type=int_at_least(3), default=30, help="number of frames")
    p.add_argument("--fps", type=positive_float, default=30.0, help="frame rate")
    p.add_argument("--noise-px", type=nonneg_float, default=0.0, help="Gaussian pixel noise (std, px)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pixel noise")
    p.add_argument("--walker", choices=("default", "random", *WALKER_PRESETS), default="default",
                   help="the walker: the paper's (default), one drawn from the population of real walkers' "
                   "proportions, carriage, speed and turning (random, with --walker-seed), or a named preset "
                   "(arms-out: upper arms 25 degrees out, leaning 12 forwards, to provoke a mirrored arm)")
    p.add_argument("--walker-seed", type=int_at_least(0), default=0, metavar="K",
                   help="seed of --walker random (the noise has its own, --seed)")
    # The walker's own flags replace --walker's values where given (so they have no default).
    defaults = {f.name: f for f in dataclasses.fields(WalkerParams)}
    add_flags(p, "demo", WALKER, help={
        n: f"{defaults[n[7:]].metadata['help']} (default: {defaults[n[7:]].default:g}, or --walker's own)"
        for n in WALKER})
    walker_dests = {dest(name) for name in WALKER}
    for action in p._actions:        # no attribute unless given (set_defaults would convert the marker)
        if action.dest in walker_dests:
            action.default = argparse.SUPPRESS
    add_flags(p, "demo", PATHS)
    add_continuous_flags(p, "demo")
    p.set_defaults(func=run)


def walker_of(args) -> WalkerParams:
    """The walker of ``--walker`` (and ``--walker-seed``) with the walker flags that were given."""
    given = values_from(args, [n for n in WALKER if hasattr(args, dest(n))]).get("walker", {})
    return dataclasses.replace(walker_named(args.walker, args.walker_seed), **given)


def feet_errors(feet, seq, best: np.ndarray) -> dict:
    """``error_mm`` (mean distance of the recovered heels and toes from the truth's) and
    ``ankle_rmse_deg`` (both ankles' angle, every frame, the recovered shank and foot against the
    true ones) of the demo's feet on the recovered joints ``best`` (``_scoring.score_feet``)."""
    s = score_feet(best, feet.stacked, seq.joints3d, seq.feet3d)
    rmse = [s["ankle_rmse_deg"][k] for k in "rl"]
    return {"error_mm": s["mm"], "ankle_rmse_deg": float(np.sqrt(np.mean(np.square(rmse))))}


def run(args) -> int:
    run_ = Run(args, "gaitjax-out")
    name, _ = parse_view(args.view)
    settings = settings_from(args, "demo", FLAGS)
    seq = synthetic_walk(name if name in VIEWS else float(name), frames=args.frames, fps=args.fps,
                         noise_px=args.noise_px, seed=args.seed, params=walker_of(args))
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    interp = run_.interpret(obs, seq.body, seq.camera, seq.head, settings, truth=seq.joints3d)
    result = {"view": seq.view, "noise_px": seq.noise_px, "seed": args.seed, "fps": seq.fps,
              "k": args.k, "solver": args.solver, "rules": args.rules, "walker": args.walker}
    if args.walker != "default":
        result["walker_params"] = dataclasses.asdict(dataclasses.replace(walker_of(args), fps=seq.fps))
        if args.walker == "random":
            result["walker_seed"] = args.walker_seed
    result.update(evaluate(interp, seq.joints3d))
    astar_exact_difference(result)
    result["transitions"] = settings.search.transitions
    if settings.search.transitions == "fr":
        result["fr_threshold_mm"] = 1000.0 * settings.search.fr_threshold
    if interp.revised is not None:
        result.update(paths_report(interp, seq.joints3d, settings.selection))
    feet = reconstruct_feet(interp.best, seq.feet2d, seq.camera, seq.body, seq.fps,
                            sigma_px=float(interp.pixel_sigma) or 1.0)        # docs/design.md, "Feet"
    result["feet"] = feet.as_dict() | feet_errors(feet, seq, interp.best)
    t_soft = time.perf_counter()
    extra, arrays = continuous_outputs(args, interp)
    result.update(extra)
    if args.soft is not None:
        interp.timings["soft_s"] = time.perf_counter() - t_soft
    run_.stamp(result, interp.timings)

    title = f"synthetic walker, view {seq.view}, {args.frames} frames, noise {seq.noise_px:g} px"
    buf = io.BytesIO()
    np.savez(buf, truth=seq.joints3d, recovered=interp.best, path=interp.path, labels=interp.labels,
             feet_truth=seq.feet3d, feet3d=feet.stacked, **arrays)
    files = {
        "joints3d.npz": buf.getvalue(),
        "per_joint_errors.md": per_joint_markdown(result["per_joint_error_mm"], f"Per-joint position error, {title}"),
        "stick_figures.png": stick_figure_png(seq.joints3d, interp.best, title),
    }
    f = result["feet"]
    text = summary_lines(result) + [
        f"feet: heels and big toes {f['error_mm']:.1f} mm from the truth, ankle angle RMSE "
        f"{f['ankle_rmse_deg']:.1f} deg",
        f"wrote {run_.out}/result.json, per_joint_errors.md, stick_figures.png, joints3d.npz"]
    return run_.finish(result, files, text)
