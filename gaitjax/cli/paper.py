"""``gaitjax paper``: the paper's two experiments (IV-B, V-B, V-C) on the synthetic walker.

POS1: front camera, 9 frames; POS2: front-right camera, 18 frames.  A* with the transition
limits of Table I ((1,9,5), (1,9,3), (1,18,5), (1,18,8)); the revised A* with the FR rule
((1,9,new), (1,18,new)) and rules 3-5 choosing among its paths.  Writes the analogues of
Tables I-VII (Markdown) and Figs. 5-9 (PNG), plus ``findings.json``: is the cheapest path the
true one, where the true one ranks among the revised A*'s paths, and whether rules 3-5 pick it.
The *true path* is the best surviving candidate of every frame (DESIGN.md 5).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from .._candidates.transitions import fr_rule, k_nearest
from .._data.walker import synthetic_walk
from .._errors import NoPathError
from .._metrics import joint_errors, per_joint_table
from .._model.body import JOINTS
from .._perception.headpose import walking_direction
from .._pipeline import Observations, interpret
from .._report.figures import panels_png
from .._report.output import write_outputs
from .._search.astar import astar, heuristic_slack
from .._search.costs import path_cost_np, to_kernel_layout
from .._search.dp import stage_row_minima
from .._search.revised_astar import revised_astar
from .._selection import RULES, UNITS, select_path
from .._settings import Settings
from ._common import Progress, int_at_least, log, make_dir, nonneg_float, output_dir, positive_float, print_json

#: (name, view, frames, k values of Table I)
EXPERIMENTS = (("POS1", "front", 9, (5, 3)), ("POS2", "front-right", 18, (5, 8)))


def add_parser(sub) -> None:
    p = sub.add_parser(
        "paper", help="reproduce the paper's experiments (Tables I-VII, Figs. 5-9) on the synthetic walker",
        description="Run the paper's two experiments on the synthetic walker: A* with the k of "
        "Table I, the revised A* with the FR transition rule, and rules 3-5 choosing the final "
        "path. Writes table1.md ... table7.md, fig5.png ... fig9.png and findings.json under --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", default=None, help="output folder (default: a fresh gaitjax-paper-<time>)")
    p.add_argument("--paths", type=int_at_least(1), default=8, metavar="N", help="paths of the revised A*")
    p.add_argument("--fr-threshold-mm", type=positive_float, default=100.0, help="FR rule threshold")
    p.add_argument("--noise-px", type=nonneg_float, default=0.0, help="Gaussian pixel noise (std, px)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pixel noise")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--quiet", action="store_true", help="no progress or log on stderr")
    p.set_defaults(func=run)


def _one_based(path) -> str:
    return "(" + ",".join(str(int(x) + 1) for x in path) + ")"


def _err_table(joints, truth) -> dict:
    return per_joint_table(joint_errors(joints, truth))


def experiment(name, view, frames, ks, n_paths, fr_threshold, noise_px=0.0, seed=0, quiet=True) -> dict:
    """Run one experiment; returns the numbers of its tables (and the arrays of its figures)."""
    seq = synthetic_walk(view, frames=frames, noise_px=noise_px, seed=seed)
    bar = Progress(frames, f"{name} candidates", quiet)
    try:
        interp = interpret(Observations(seq.joints2d, seq.head2d, seq.fps), seq.body, seq.camera, seq.head,
                           Settings(solver="dp"), truth=seq.joints3d, progress=bar)
    finally:
        bar.close()
    c, dt = interp.candidates, interp.dt
    idx = np.arange(c.frames)
    true_path = c.truth["best"]
    ab = np.asarray(to_kernel_layout(c.positions))
    slack = heuristic_slack(1e-9)
    out = {"name": name, "view": view, "frames": frames, "truth": seq.joints3d,
           "candidates_per_frame": [int(x) for x in c.counts], "true_path": true_path,
           "true_path_cost": path_cost_np(c.positions, true_path, dt, c.unary),
           "exact_cost": float(interp.exact[0]), "astar": [], "revised": None}
    for k in ks:
        pair = k_nearest(c, k)
        res = astar(c.positions, pair, c.unary, dt, stage_row_minima(ab, pair, c.unary, dt), slack=slack)
        if res.path is None:
            raise NoPathError(f"{name} (1,{frames},{k}): no path with k = {k}")
        out["astar"].append({"params": f"(1,{frames},{k})", "k": k, "cost": res.cost, "path": res.path,
                             "nodes_expanded": res.nodes_expanded, "is_true": bool(np.all(res.path == true_path)),
                             "true_allowed": bool(np.all(np.isfinite(pair[idx[:-1], true_path[:-1], true_path[1:]]))),
                             "joints": c.positions[idx, res.path]})
    pair = fr_rule(c, fr_threshold)
    res = revised_astar(c.positions, pair, c.unary, dt, stage_row_minima(ab, pair, c.unary, dt), n=n_paths, slack=slack)
    joints = [c.positions[idx, p] for p in res.paths]
    sel = select_path(joints, res.costs, walking_direction(interp.head_pose))
    true_rank = [i for i, p in enumerate(res.paths) if np.all(p == true_path)]
    out["revised"] = {
        "params": f"(1,{frames},new)", "costs": res.costs, "paths": res.paths, "joints": joints,
        "nodes_expanded": res.nodes_expanded, "distinct_nodes": res.distinct_nodes,
        "true_allowed": bool(np.all(np.isfinite(pair[idx[:-1], true_path[:-1], true_path[1:]]))),
        "true_rank": true_rank[0] if true_rank else None, "selection": sel,
        "mpjpe_mm": [float(1000 * joint_errors(j, seq.joints3d).mean()) for j in joints],
        "label_accuracy": [float(np.mean(p == true_path)) for p in res.paths],
    }
    return out


def findings(e: dict) -> dict:
    r = e["revised"]
    sel = r["selection"].index
    return {
        "experiment": e["name"], "view": e["view"], "frames": e["frames"],
        "exact_cost": e["exact_cost"], "true_path_cost": e["true_path_cost"],
        "astar": [{"params": a["params"], "cost": a["cost"], "nodes_expanded": a["nodes_expanded"],
                   "path": _one_based(a["path"]), "cheapest_is_true": a["is_true"],
                   "true_path_allowed": a["true_allowed"]} for a in e["astar"]],
        "revised": {"params": r["params"], "costs": [float(x) for x in r["costs"]],
                    "nodes_expanded": r["nodes_expanded"], "true_path_allowed": r["true_allowed"],
                    "cheapest_is_true": r["true_rank"] == 0,
                    "true_rank": None if r["true_rank"] is None else r["true_rank"] + 1,
                    "selected": sel + 1, "selected_is_true": r["true_rank"] == sel,
                    "selection_reason": r["selection"].reason,
                    "mpjpe_mm": r["mpjpe_mm"], "label_accuracy": r["label_accuracy"],
                    "rule_scores": [{k: s[k] for k in RULES} for s in r["selection"].scores],
                    "selected_mpjpe_no_worse_than_path1": r["mpjpe_mm"][sel] <= r["mpjpe_mm"][0] + 1e-9},
    }


def _per_joint_md(columns: list[tuple[str, dict]], title: str) -> str:
    head = "| Joint | " + " | ".join(f"{n} mean | {n} var" for n, _ in columns) + " |"
    lines = [f"# {title}", "", "Position error per joint over all frames, mm (variance mm²).", "", head,
             "|---|" + "---:|---:|" * len(columns)]
    for j in JOINTS:
        lines.append(f"| {j} | " + " | ".join(f"{t[j]['mean']:.2f} | {t[j]['var']:.2f}" for _, t in columns) + " |")
    return "\n".join(lines) + "\n"


def tables(e1: dict, e2: dict) -> dict[str, str]:
    t = {}
    lines = ["# Table I: optimal transition paths found by A*", "",
             "Candidate numbers are 1-based, as in the paper. *true* marks the path of the best "
             "surviving candidate of every frame.", ""]
    for e in (e1, e2):
        lines += [f"## {e['name']} ({e['view']} camera, {e['frames']} frames)", "",
                  "| Parameters | Nodes expanded | Total cost | Optimal transition path | Is the true path |",
                  "|---|---:|---:|---|---|"]
        for a in e["astar"]:
            lines.append(f"| {a['params']} | {a['nodes_expanded']} | {a['cost']:.4f} | {_one_based(a['path'])} | "
                         f"{'yes' if a['is_true'] else 'no'} |")
        lines += ["", f"True path {_one_based(e['true_path'])}, cost {e['true_path_cost']:.4f}; exact optimum "
                  f"(all transitions) {e['exact_cost']:.4f}.", ""]
    t["table1.md"] = "\n".join(lines)
    t["table2.md"] = _per_joint_md([(e1["astar"][0]["params"], _err_table(e1["astar"][0]["joints"], e1["truth"]))],
                                   f"Table II: joint position errors of A* for {e1['name']}{e1['astar'][0]['params']}")
    t["table3.md"] = _per_joint_md([(e2["astar"][0]["params"], _err_table(e2["astar"][0]["joints"], e2["truth"]))],
                                   f"Table III: joint position errors of A* for {e2['name']}{e2['astar'][0]['params']}")
    for e, tp, tj in ((e1, "table4.md", "table5.md"), (e2, "table6.md", "table7.md")):
        r = e["revised"]
        sel = r["selection"]
        num = "IV" if tp == "table4.md" else "VI"
        lines = [f"# Table {num}: transition paths found by the revised A* for {e['name']}{r['params']}", "",
                 f"Nodes expanded {r['nodes_expanded']} (distinct biframe nodes {r['distinct_nodes']}). "
                 f"Rule scores: rule 3 in {UNITS['rule3']}, rule 4 in {UNITS['rule4']}, rule 5 in {UNITS['rule5']} "
                 "(0 = satisfied; ✓ within tolerance).", "",
                 "| Path | Total cost | Transition path | Rule 3 | Rule 4 | Rule 5 | Label acc. | MPJPE (mm) | |",
                 "|---|---:|---|---:|---:|---:|---:|---:|---|"]
        for i, (cost, p) in enumerate(zip(r["costs"], r["paths"])):
            s, ok = sel.scores[i], sel.passed[i]
            mark = ", ".join(x for x, on in (("selected", i == sel.index), ("true", i == r["true_rank"])) if on)
            lines.append(f"| #{i + 1} | {cost:.4f} | {_one_based(p)} | "
                         + " | ".join(f"{s[k]:.2f}{' ✓' if ok[k] else ''}" for k in RULES)
                         + f" | {r['label_accuracy'][i]:.2f} | {r['mpjpe_mm'][i]:.2f} | {mark} |")
        rank = "not among them" if r["true_rank"] is None else f"path #{r['true_rank'] + 1}"
        lines += ["", f"True path: {rank} (cost {e['true_path_cost']:.4f}). Selection: {sel.reason}.", ""]
        t[tp] = "\n".join(lines)
        shown = {0, sel.index} | ({r["true_rank"]} if r["true_rank"] is not None else set())
        if tj == "table7.md":      # the paper's Table VII: the first three paths
            shown |= {1, 2} & set(range(len(r["costs"])))
        cols = [(f"Path #{i + 1}" + (" (true)" if i == r["true_rank"] else ""), _err_table(r["joints"][i], e["truth"]))
                for i in sorted(shown)]
        num = "V" if tj == "table5.md" else "VII"
        t[tj] = _per_joint_md(cols, f"Table {num}: joint position errors of the revised A*'s paths for "
                                    f"{e['name']}{r['params']} (selected: path #{sel.index + 1})")
    return t


def figures(e1: dict, e2: dict) -> dict[str, bytes]:
    r1, r2 = e1["revised"], e2["revised"]
    s1, s2 = r1["selection"].index, r2["selection"].index
    a1, a2 = e1["astar"][0], e2["astar"][0]
    return {
        "fig5.png": panels_png([("(a) input IMG1 (true)", e1["truth"], "tab:blue"),
                                (f"(b) A* {a1['params']}", a1["joints"], "tab:red")],
                               f"Fig. 5: {e1['name']}, true and A* optimal path"),
        "fig6.png": panels_png([("input IMG2 (true)", e2["truth"], "tab:blue")], f"Fig. 6: {e2['name']} input"),
        "fig7.png": panels_png([(f"A* {a2['params']}", a2["joints"], "tab:red")],
                               f"Fig. 7: {e2['name']}, A* optimal path"),
        "fig8.png": panels_png([("(a) path #1", r1["joints"][0], "tab:red"),
                                (f"(b) path #{s1 + 1} (selected)", r1["joints"][s1], "tab:green")],
                               f"Fig. 8: revised A* for {e1['name']}{r1['params']}"),
        "fig9.png": panels_png([(f"path #{s2 + 1} (selected)", r2["joints"][s2], "tab:green")],
                               f"Fig. 9: revised A* for {e2['name']}{r2['params']}"),
    }


def run(args) -> int:
    t0 = time.perf_counter()
    out = output_dir(args.out, "gaitjax-paper")
    exps = []
    for name, view, frames, ks in EXPERIMENTS:
        log(f"{name}: {view} camera, {frames} frames", args.quiet or args.json)
        exps.append(experiment(name, view, frames, ks, args.paths, args.fr_threshold_mm / 1000.0,
                               args.noise_px, args.seed, quiet=args.quiet or args.json))
    result = {"noise_px": args.noise_px, "seed": args.seed, "paths": args.paths,
              "fr_threshold_mm": args.fr_threshold_mm, "experiments": [findings(e) for e in exps]}
    result["run_time_s"] = round(time.perf_counter() - t0, 3)
    result["out"] = str(out)
    files = dict(tables(*exps))
    files.update(figures(*exps))
    files["findings.json"] = json.dumps(result, indent=2) + "\n"
    write_outputs(make_dir(out), files)
    if args.json:
        print_json(result)
    else:
        for f in result["experiments"]:
            r = f["revised"]
            print(f"{f['experiment']}: A* " + "; ".join(
                f"{a['params']} cost {a['cost']:.4f}, {a['nodes_expanded']} nodes, true: {a['cheapest_is_true']}"
                for a in f["astar"]))
            print(f"  revised {r['params']}: {len(r['costs'])} paths, cost {r['costs'][0]:.4f}..{r['costs'][-1]:.4f}, "
                  f"{r['nodes_expanded']} nodes; true path rank {r['true_rank']}; rules 3-5 select "
                  f"#{r['selected']} (true: {r['selected_is_true']})")
        print(f"wrote {out}/table1.md ... table7.md, fig5.png ... fig9.png, findings.json")
    log(f"done in {result['run_time_s']:.1f} s", args.quiet or args.json)
    return 0
