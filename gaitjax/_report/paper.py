"""The paper's Tables I-VII (Markdown) and Figs. 5-9 (PNG) from the two experiments of
``_experiments.paper_experiment`` (POS1 and POS2)."""

from __future__ import annotations

from .._experiments import one_based
from .._metrics import joint_errors, per_joint_table
from .._model.body import JOINTS
from .._selection import RULES, UNITS
from .figures import panels_png


def _err_table(joints, truth) -> dict:
    return per_joint_table(joint_errors(joints, truth))


def _per_joint_md(columns: list[tuple[str, dict]], title: str) -> str:
    head = "| Joint | " + " | ".join(f"{n} mean | {n} var" for n, _ in columns) + " |"
    lines = [f"# {title}", "", "Position error per joint over all frames, mm (variance mm²).", "", head,
             "|---|" + "---:|---:|" * len(columns)]
    for j in JOINTS:
        lines.append(f"| {j} | " + " | ".join(f"{t[j]['mean']:.2f} | {t[j]['var']:.2f}" for _, t in columns) + " |")
    return "\n".join(lines) + "\n"


def _table1(e1: dict, e2: dict) -> str:
    """Table I: the A*'s paths for the k of each experiment."""
    lines = ["# Table I: optimal transition paths found by A*", "",
             "Candidate numbers are 1-based, as in the paper. *true* marks the path of the best "
             "surviving candidate of every frame.", ""]
    for e in (e1, e2):
        lines += [f"## {e['name']} ({e['view']} camera, {e['frames']} frames)", "",
                  "| Parameters | Nodes expanded | Total cost | Optimal transition path | Is the true path |",
                  "|---|---:|---:|---|---|"]
        for a in e["astar"]:
            lines.append(f"| {a['params']} | {a['nodes_expanded']} | {a['cost']:.4f} | {one_based(a['path'])} | "
                         f"{'yes' if a['is_true'] else 'no'} |")
        lines += ["", f"True path {one_based(e['true_path'])}, cost {e['true_path_cost']:.4f}; exact optimum "
                  f"(all transitions) {e['exact_cost']:.4f}.", ""]
    return "\n".join(lines)


def _astar_errors(e: dict, number: str) -> str:
    """Tables II and III: the joint errors of an experiment's first A* path."""
    a = e["astar"][0]
    return _per_joint_md([(a["params"], _err_table(a["joints"], e["truth"]))],
                         f"Table {number}: joint position errors of A* for {e['name']}{a['params']}")


def _revised_paths(e: dict, number: str) -> str:
    """Tables IV and VI: the revised A*'s paths with their rule scores."""
    r = e["revised"]
    sel = r["selection"]
    lines = [f"# Table {number}: transition paths found by the revised A* for {e['name']}{r['params']}", "",
             f"Nodes expanded {r['nodes_expanded']} (distinct biframe nodes {r['distinct_nodes']}). "
             f"Rule scores: rule 3 in {UNITS['rule3']}, rule 4 in {UNITS['rule4']}, rule 5 in {UNITS['rule5']} "
             "(0 = satisfied; ✓ within tolerance).", "",
             "| Path | Total cost | Transition path | Rule 3 | Rule 4 | Rule 5 | Label acc. | MPJPE (mm) | |",
             "|---|---:|---|---:|---:|---:|---:|---:|---|"]
    for i, (cost, p) in enumerate(zip(r["costs"], r["paths"])):
        s, ok = sel.scores[i], sel.passed[i]
        mark = ", ".join(x for x, on in (("selected", i == sel.index), ("true", i == r["true_rank"])) if on)
        lines.append(f"| #{i + 1} | {cost:.4f} | {one_based(p)} | "
                     + " | ".join(f"{s[k]:.2f}{' ✓' if ok[k] else ''}" for k in RULES)
                     + f" | {r['label_accuracy'][i]:.2f} | {r['mpjpe_mm'][i]:.2f} | {mark} |")
    rank = "not among them" if r["true_rank"] is None else f"path #{r['true_rank'] + 1}"
    lines += ["", f"True path: {rank} (cost {e['true_path_cost']:.4f}). Selection: {sel.reason}.", ""]
    return "\n".join(lines)


def _revised_errors(e: dict, number: str, first_three: bool) -> str:
    """Tables V and VII: joint errors of the selected, the first and the true path (and, as the
    paper's Table VII, the first three)."""
    r = e["revised"]
    sel = r["selection"]
    shown = {0, sel.index} | ({r["true_rank"]} if r["true_rank"] is not None else set())
    if first_three:
        shown |= {1, 2} & set(range(len(r["costs"])))
    cols = [(f"Path #{i + 1}" + (" (true)" if i == r["true_rank"] else ""), _err_table(r["joints"][i], e["truth"]))
            for i in sorted(shown)]
    return _per_joint_md(cols, f"Table {number}: joint position errors of the revised A*'s paths for "
                               f"{e['name']}{r['params']} (selected: path #{sel.index + 1})")


def paper_tables(e1: dict, e2: dict) -> dict[str, str]:
    """Tables I-VII of the two experiments (POS1, POS2), as Markdown by file name."""
    return {"table1.md": _table1(e1, e2), "table2.md": _astar_errors(e1, "II"), "table3.md": _astar_errors(e2, "III"),
            "table4.md": _revised_paths(e1, "IV"), "table5.md": _revised_errors(e1, "V", False),
            "table6.md": _revised_paths(e2, "VI"), "table7.md": _revised_errors(e2, "VII", True)}


def paper_figures(e1: dict, e2: dict) -> dict[str, bytes]:
    """Figs. 5-9 of the two experiments (POS1, POS2), as PNG bytes by file name."""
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
