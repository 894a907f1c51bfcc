"""``gaitjax demo``: the whole chain on the built-in synthetic walker."""

from __future__ import annotations

import argparse
import io
import time

import numpy as np

from .._data.walker import VIEWS, parse_view, synthetic_walk
from .._metrics import evaluate
from .._pipeline import Observations
from .._report.figures import stick_figure_png
from .._report.tables import per_joint_markdown
from .._selection import paths_report
from ._common import Run, add_output_flags, astar_exact_difference, int_at_least, nonneg_float, positive_float, summary_lines
from ._continuous import add_continuous_flags, continuous_outputs
from ._options import INTERPRET, PATHS, REFINE, WALKER, add_flags, settings_from, walker_from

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
    add_flags(p, "demo", WALKER)
    add_flags(p, "demo", PATHS)
    add_continuous_flags(p, "demo")
    p.set_defaults(func=run)


def run(args) -> int:
    run_ = Run(args, "gaitjax-out")
    name, _ = parse_view(args.view)
    settings = settings_from(args, "demo", FLAGS)
    seq = synthetic_walk(name if name in VIEWS else float(name), frames=args.frames, fps=args.fps,
                         noise_px=args.noise_px, seed=args.seed, params=walker_from(args))
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    interp = run_.interpret(obs, seq.body, seq.camera, seq.head, settings, truth=seq.joints3d)
    result = {"view": seq.view, "noise_px": seq.noise_px, "seed": args.seed, "fps": seq.fps,
              "k": args.k, "solver": args.solver, "rules": args.rules}
    result.update(evaluate(interp, seq.joints3d))
    astar_exact_difference(result)
    result["transitions"] = settings.search.transitions
    if settings.search.transitions == "fr":
        result["fr_threshold_mm"] = 1000.0 * settings.search.fr_threshold
    if interp.revised is not None:
        result.update(paths_report(interp, seq.joints3d, settings.selection))
    t_soft = time.perf_counter()
    extra, arrays = continuous_outputs(args, interp)
    result.update(extra)
    if args.soft is not None:
        interp.timings["soft_s"] = time.perf_counter() - t_soft
    run_.stamp(result, interp.timings)

    title = f"synthetic walker, view {seq.view}, {args.frames} frames, noise {seq.noise_px:g} px"
    buf = io.BytesIO()
    np.savez(buf, truth=seq.joints3d, recovered=interp.best, path=interp.path, labels=interp.labels, **arrays)
    files = {
        "joints3d.npz": buf.getvalue(),
        "per_joint_errors.md": per_joint_markdown(result["per_joint_error_mm"], f"Per-joint position error, {title}"),
        "stick_figures.png": stick_figure_png(seq.joints3d, interp.best, title),
    }
    text = summary_lines(result) + [f"wrote {run_.out}/result.json, per_joint_errors.md, stick_figures.png, joints3d.npz"]
    return run_.finish(result, files, text)
