"""``gaitjax paper``: the paper's two experiments (IV-B, V-B, V-C) on the synthetic walker.

The experiments are ``gaitjax._experiments``; this command parses, runs them, and writes
Tables I-VII, Figs. 5-9 (``_report.paper``) and ``findings.json``.
"""

from __future__ import annotations

import argparse
import json
import time

from .._experiments import EXPERIMENTS, findings, paper_experiment
from .._report.paper import paper_figures, paper_tables
from ._common import Progress, add_output_flags, log, nonneg_float, output_dir, print_json, write_files
from ._options import add_flags, settings_from

#: The settings this command's flags set.
FLAGS = ("search.paths", "search.fr_threshold")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "paper", help="reproduce the paper's experiments (Tables I-VII, Figs. 5-9) on the synthetic walker",
        description="Run the paper's two experiments on the synthetic walker: A* with the k of "
        "Table I, the revised A* with the FR transition rule, and rules 3-5 choosing the final "
        "path. Writes table1.md ... table7.md, fig5.png ... fig9.png and findings.json under --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_output_flags(p, "gaitjax-paper")
    add_flags(p, "paper", FLAGS, help={"search.paths": "paths of the revised A*"})
    p.add_argument("--noise-px", type=nonneg_float, default=0.0, help="Gaussian pixel noise (std, px)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pixel noise")
    p.set_defaults(func=run)


def _text(result: dict, out) -> list[str]:
    lines = []
    for f in result["experiments"]:
        r = f["revised"]
        lines.append(f"{f['experiment']}: A* " + "; ".join(
            f"{a['params']} cost {a['cost']:.4f}, {a['nodes_expanded']} nodes, true: {a['cheapest_is_true']}"
            for a in f["astar"]))
        lines.append(f"  revised {r['params']}: {len(r['costs'])} paths, cost {r['costs'][0]:.4f}..{r['costs'][-1]:.4f}, "
                     f"{r['nodes_expanded']} nodes; true path rank {r['true_rank']}; rules 3-5 select "
                     f"#{r['selected']} (true: {r['selected_is_true']})")
    lines.append(f"wrote {out}/table1.md ... table7.md, fig5.png ... fig9.png, findings.json")
    return lines


def run(args) -> int:
    t0 = time.perf_counter()
    out = output_dir(args.out, "gaitjax-paper")
    search = settings_from(args, "paper", FLAGS).search
    quiet = args.quiet or args.json
    exps = []
    for name, view, frames, ks in EXPERIMENTS:
        log(f"{name}: {view} camera, {frames} frames", quiet)
        bar = Progress(None, "", quiet, prefix=f"{name} ")
        try:
            exps.append(paper_experiment(name, view, frames, ks, search.paths, search.fr_threshold,
                                         args.noise_px, args.seed, progress=bar))
        finally:
            bar.close()
    result = {"noise_px": args.noise_px, "seed": args.seed, "paths": args.paths,
              "fr_threshold_mm": args.fr_threshold_mm, "experiments": [findings(e) for e in exps]}
    result["run_time_s"] = round(time.perf_counter() - t0, 3)
    result["out"] = str(out)
    files = dict(paper_tables(*exps))
    files.update(paper_figures(*exps))
    files["findings.json"] = json.dumps(result, indent=2) + "\n"
    write_files(out, files)
    if args.json:
        print_json(result)
    else:
        print("\n".join(_text(result, out)))
    log(f"done in {result['run_time_s']:.1f} s", quiet)
    return 0
