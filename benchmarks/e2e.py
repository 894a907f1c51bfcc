"""``python -m benchmarks e2e [--quick] [--baseline REV] [--out DIR]``: ``gaitjax reconstruct`` end to end.

What a user waits for: OpenPose JSON of real walking (the CMU walks of ``tests/data/cmu`` seen
by a virtual camera, ``_e2e_child``) through ``gaitjax reconstruct`` with its defaults: reading,
head pose, candidates, transitions, the exact DP, the MAP refinement and the files written.
Each instance runs in a fresh process, twice: ``cold`` (start-up and compilation included) and
``warm`` (the same process again: what each further frame of a long recording costs).  The
frame rate that counts is the marginal one, (long - short frames) / (long - short warm seconds),
so that the fixed costs cancel.

Instances: the three walks front-right, noise-free, 30 and 60 frames at 30 fps (the marginal
rate); CMU 07_03 front-right, 60 against 240 frames (the walk chained 4 times: ``marginal 240``,
where the fixed costs cancel better); CMU 07_03 front and side, and front-right at 2 px, 60 frames; CMU 07_03 at its
native 120 fps, 60 and 240 frames; and 1,000 frames at 120 fps, the walk chained forwards and
backwards.  Group ``bandai``: two Bandai Namco walks (``_walks``; evaluation data, not in the
repository), front-right, 60 and 240 frames, where frames keep 200-770 candidates.  Group ``height``: ``--height`` against
the true ``--segments``, 07_03 at 30 fps (60 frames) and 120 fps (240).  Group ``cold
start``: a newcomer's first run, once in a fresh process without a compilation cache and once in
a second process after a first filled a new one.  The 60-frame 30-fps instances also time the paper's A* (``--solver both``, the opt-in
cross-check) against the exact DP in the same run, and assert that it reaches the DP's cost.
``--quick``: one walk, front-right, 30 and 60 frames.  ``--groups A,B``: only those
groups (the store keeps the others' earlier results).  ``--long``: also a 10-minute recording, 18,000 frames
at 30 fps (07_03 front-right, 60 frames chained 300 times), run once, cold, for its frame rate and
peak memory (about an hour on one core).

``--baseline REV`` (default: the commit before the issue-13 work, ``BASELINE``) checks that
revision out into a temporary worktree and runs every instance with it too, side by side (the
two runs of an instance at once, one core each; ``--serial``: one after the other on one core),
so that the ratio is measured under the same load.  The long instance runs with the new code
only.  The benchmark asserts, on the 30-fps front-right instances, that the optimum (path and
cost) is the full (unbounded) DP's, and it reports whether it is the baseline's; with
``--same-problem`` (a baseline with the same knowledge) a different one fails.

``benchmarks/e2e.json`` keeps the latest result of every group, each with the run that measured it
(commit, date, baseline, machine, command).  A run replaces its own groups' results there and leaves
the others, and ``benchmarks/E2E.md`` is rebuilt from all of it: one current table, whose runs table
says which commit each group was measured at (``--quick``: under ``benchmarks/results/``).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
WALKS = ("07_03", "08_08", "16_15")
#: The Bandai Namco walks of the "bandai" group (``_walks``; evaluation only, not in the repository).
BANDAI_WALKS = ("bandai:sad", "bandai:elderly")
#: The last commit before the speed work of issue 13 (the candidate stage by prefixes).
BASELINE = "ca4f783"
#: The store of every group's latest results, and the page made from it.
STORE, PAGE = "e2e.json", "E2E.md"
#: The store's layout: ``{"format", "runs": [run], "results": [result with "run": its run's id]}``.
FORMAT = 2


def instances(quick: bool, long: bool = False) -> list[dict]:
    base = dict(sigma=0.0, fps=30.0, chain=1, full_check=False)
    ten = [dict(base, walk="07_03", view="front-right", frames=60, chain=300, runs=1, group="10 min")] if long else []
    if quick:
        return [dict(base, walk="07_03", view="front-right", frames=f, group="marginal 30 fps") for f in (30, 60)] + ten
    out = []
    for w in WALKS:
        out.append(dict(base, walk=w, view="front-right", frames=30, group="marginal 30 fps", full_check=True))
        out.append(dict(base, walk=w, view="front-right", frames=60, group="marginal 30 fps", full_check=True,
                        astar=True))
    # 60 against 240 frames, so that the fixed costs cancel well (the walk has 63 frames at 30 fps:
    # the longer one is it chained 4 times, forwards and backwards)
    out += [dict(base, walk="07_03", view="front-right", frames=60, chain=c, group="marginal 240", full_check=True)
            for c in (1, 4)]
    for v in ("front", "side"):
        out.append(dict(base, walk="07_03", view=v, frames=60, group="views", astar=True))
    out.append(dict(base, walk="07_03", view="front-right", frames=60, sigma=2.0, group="2 px", astar=True))
    out += [dict(base, walk="07_03", view="front-right", fps=120.0, frames=f, group="120 fps") for f in (60, 240)]
    out.append(dict(base, walk="07_03", view="front-right", fps=120.0, frames=250, chain=4, group="long"))
    # walks it was not tuned on, with many candidates (issue 37): the two longest Bandai takes
    out += [dict(base, walk=w, view="front-right", frames=f, group="bandai")
            for w in BANDAI_WALKS for f in (60, 240)]
    # a newcomer's first run: a fresh process with no compilation cache, and one whose cache an
    # earlier process filled
    out += [dict(base, walk=w, view="front-right", frames=60, runs=1, cache=c, group="cold start")
            for w in ("07_03", "bandai:sad") for c in (False, True)]
    # --height against the true --segments on the same input (07_03's subject: 1.633 m)
    out += [dict(base, walk="07_03", view="front-right", fps=fps, frames=f, height=h, group="height")
            for fps, f in ((30.0, 60), (120.0, 240)) for h in (None, 1.633)]
    return out + ten


def _key(s: dict) -> str:
    return (f"{s['walk']} {s['view']} {s['sigma']:g}px {s['fps']:g}fps {s['frames']}x{s['chain']}"
            + (f" --height {s['height']:g}" if s.get("height") else "") + (" cached" if s.get("cache") else ""))


def _run(spec: dict, tree: str, core: int | None) -> dict:
    """One instance in a fresh process of ``tree``'s gaitjax; with ``cache``, a first process fills
    a new compilation cache and the result is a second one's (``fill_s``: the first's cold run)."""
    full = dict(spec, root=ROOT)
    if spec["walk"].startswith("bandai:"):
        from ._walks import source

        full["bvh"], full["joint_map"], full["start"] = source(spec["walk"])
    cmd = [sys.executable, os.path.join(HERE, "_e2e_child.py"), json.dumps(full)]
    if core is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", str(core)] + cmd
    env = dict(os.environ, PYTHONPATH=tree, GAITJAX_NO_CACHE="1", MPLBACKEND="Agg")
    with tempfile.TemporaryDirectory(prefix="gaitjax-cache-") as cache:
        if spec.get("cache"):
            env.pop("GAITJAX_NO_CACHE")
            env["GAITJAX_CACHE_DIR"] = cache
        fill = None
        for _ in range(2 if spec.get("cache") else 1):
            p = subprocess.run(cmd, capture_output=True, text=True, cwd=tree, env=env)
            if p.returncode != 0:
                return {"spec": spec, "error": (p.stderr.strip().splitlines() or ["failed"])[-1]}
            out = json.loads(p.stdout.strip().splitlines()[-1])
            fill = out["cold_s"] if fill is None else fill
    if spec.get("cache"):
        out["fill_s"] = fill
    return out


def _same(a: dict, b: dict | None) -> bool | None:
    """Whether two runs found the same optimum (path and cost); None when either is missing."""
    if b is None or b.get("path") is None or "error" in a or "error" in b:
        return None
    return a["path"] == b["path"] and abs(a["cost"] - b["cost"]) <= 1e-9 * max(1.0, abs(a["cost"]))


def _check(new: dict, old: dict | None, same_problem: bool) -> list[str]:
    """The optimum must not move: the same path and cost as the full DP, the A*'s cost the DP's,
    and, where the baseline solves the same problem (``same_problem``), the baseline's optimum."""
    bad = []
    checks = [("full DP", {"path": new.get("full_path"), "cost": new.get("full_cost")})]
    if same_problem:
        checks.append(("baseline", old))
    for label, other in checks:
        if _same(new, other) is False:
            bad.append(f"{_key(new['spec'])}: optimum differs from the {label}'s")
    a = new.get("astar")
    if a is not None and abs(a["cost"] - a["dp_cost"]) > 1e-9 * max(1.0, abs(a["dp_cost"])):
        bad.append(f"{_key(new['spec'])}: the A*'s cost {a['cost']!r} is not the DP's {a['dp_cost']!r}")
    return bad


def _rate(rs: list[dict], group: str, walk: str | None = None, which: str = "new"):
    """Marginal frames/s of a group's two lengths (warm runs)."""
    pts = sorted((r[which]["frames"], r[which]["warm_s"]) for r in rs
                 if r["spec"]["group"] == group and (walk is None or r["spec"]["walk"] == walk)
                 and which in r and "warm_s" in r[which])
    if len(pts) < 2 or pts[-1][1] <= pts[0][1]:
        return None
    return (pts[-1][0] - pts[0][0]) / (pts[-1][1] - pts[0][1])


def tables(rs: list[dict], baseline: str | None = None) -> str:
    """The markdown tables of results ``rs``; ``baseline`` names the baseline in the headers (None:
    "baseline", for results whose runs had different ones: the runs table names each)."""
    from ._util import table

    stages = ("head_pose_s", "candidates_s", "dp_s", "refine_s")
    rows = []
    for r in rs:
        n = r["new"]
        if "error" in n:
            rows.append([_key(r["spec"]), "error: " + n["error"][:80]] + [None] * 11)
            continue
        t = n["timings"]
        other = sum(t.get(k, 0.0) for k in stages)
        old = r.get("old", {})
        rows.append([_key(r["spec"]), n["m_median"], n["m_max"], n["cold_s"], n["warm_s"], n["frames"] / n["warm_s"]]
                    + [t.get(k) for k in stages] + [n["warm_s"] - other, n["peak_rss_mb"],
                                                    old.get("warm_s", None) and old["warm_s"] / n["warm_s"],
                                                    {True: "yes", False: "no", None: "-"}[r.get("same_optimum_as_baseline")]])
    md = [table("reconstruct end to end, defaults (exact DP + refinement); seconds; warm = the second run in the process",
                ["instance", "M median", "M max", "cold s", "warm s", "frames/s (warm)", "head pose", "candidates",
                 "DP", "refine", "read+write+other", "peak RSS MiB", "baseline / new (warm)",
                 "same optimum as baseline"], rows)]
    rate_rows = []
    for group, walk in ([("marginal 30 fps", w) for w in WALKS] + [("marginal 240", None), ("120 fps", None)]
                        + [("bandai", w) for w in BANDAI_WALKS]):
        new, old = _rate(rs, group, walk), _rate(rs, group, walk, "old")
        if new is not None:
            rate_rows.append([f"{group} {walk or '07_03'}", new, old, old and new / old])
    cold_rows = []
    for r in rs:
        if r["spec"]["group"] != "cold start" or "error" in r["new"]:
            continue
        row = [_key(r["spec"]), "filled by an earlier process" if r["spec"].get("cache") else "none"]
        for which in ("new", "old"):
            x = r.get(which)
            row += [None, None] if x is None or "error" in x else [x.get("import_s"), x.get("import_s", 0.0) + x["cold_s"]]
        cold_rows.append(row)
    a_rows = []
    for r in rs:
        a = r["new"].get("astar")
        if a is None:
            continue
        t = a["timings"]
        a_rows.append([_key(r["spec"]), r["new"]["m_median"], r["new"]["m_max"], t.get("dp_s"), t.get("astar_s"),
                       t.get("astar_s", 0.0) / t["dp_s"] if t.get("dp_s") else None, a["nodes_expanded"],
                       abs(a["cost"] - a["dp_cost"]) / max(1e-300, abs(a["dp_cost"]))])
    if a_rows:
        md.append(table("The paper's A* against the exact DP: reconstruct --solver both --no-refine, the second run "
                        "(s; A* = its row minima + the search)",
                        ["instance", "M median", "M max", "DP s", "A* s", "A* / DP", "nodes expanded",
                         "rel cost diff"], a_rows))
    h_rows = []
    for r in rs:
        s = r["spec"]
        if s["group"] != "height" or not s.get("height"):
            continue
        seg = next((x for x in rs if x["spec"]["group"] == "height" and not x["spec"].get("height")
                    and x["spec"]["fps"] == s["fps"] and x["spec"]["frames"] == s["frames"]), None)
        row = [_key(s)]
        for which in ("new", "old"):
            a, b = r.get(which), seg and seg.get(which)
            ok = a is not None and b is not None and "error" not in a and "error" not in b
            row += [a["warm_s"], b["warm_s"], a["warm_s"] / b["warm_s"]] if ok else [None] * 3
        h_rows.append(row)
    if h_rows:
        md.append(table("--height (the lengths from a first pass) against the true --segments, warm s",
                        ["instance", "--height", "--segments", "ratio", "baseline --height", "baseline --segments",
                         "baseline ratio"], h_rows))
    if cold_rows:
        md.append(table("A first run in a fresh process (s): importing gaitjax, then import + the first "
                        "reconstruct (reading, compiling, computing, writing)",
                        ["instance", "compilation cache", "import", "import + first run",
                         f"baseline {baseline} import" if baseline else "baseline import",
                         "baseline import + first run"], cold_rows))
    if rate_rows:
        md.append(table("Marginal frame rate (frames/s, warm): (long - short frames) / (long - short seconds)",
                        ["instance", "new", f"baseline {baseline}" if baseline else "baseline", "new / baseline"],
                        rate_rows))
    return "\n".join(md)


def load_store(folder: str) -> dict:
    """The store in ``folder`` (empty where there is none, or one in an older layout)."""
    path = os.path.join(folder, STORE)
    try:
        with open(path) as f:
            store = json.load(f)
    except FileNotFoundError:
        store = None
    if not isinstance(store, dict) or store.get("format") != FORMAT:
        if store is not None:
            print(f"[e2e] {path} has an older layout; starting a new store", file=sys.stderr)
        store = {"format": FORMAT, "runs": [], "results": []}
    return store


def merge(store: dict, run: dict, results: list[dict]) -> dict:
    """``store`` with ``run``'s groups replaced by its ``results``; runs left without results are dropped."""
    groups = set(run["groups"])
    kept = [r for r in store["results"] if r["spec"]["group"] not in groups]
    new = [dict(r, run=run["id"]) for r in results]
    live = {r["run"] for r in kept}
    runs = [dict(x, groups=sorted({r["spec"]["group"] for r in kept if r["run"] == x["id"]}))
            for x in store["runs"] if x["id"] in live]
    return {"format": FORMAT, "runs": runs + [run], "results": kept + new}


def page(store: dict) -> str:
    """E2E.md: which run measured each group, then the tables of every group's latest results."""
    from ._util import table

    order = {g: i for i, g in enumerate(dict.fromkeys(s["group"] for s in instances(False, True)))}
    rs = sorted(store["results"], key=lambda r: order.get(r["spec"]["group"], len(order)))
    rows = []
    for x in store["runs"]:
        m = x.get("machine") or {}
        cpu = (m.get("lscpu") or {}).get("Model name", "?")
        bad = sum(len(r.get("failures", [])) for r in rs if r["run"] == x["id"])
        checks = f"{bad} failed" if bad else "passed"
        rows.append([", ".join(x["groups"]), x["commit"], x["date"], x.get("baseline") or "none",
                     f"{cpu}, {m.get('cpus', '?')} CPUs, jax {m.get('jax', '?')}", "`" + x["command"] + "`",
                     checks + (f": {x['note']}" if x.get("note") else "")])
    head = table("The runs that measured each group (the latest run of a group replaces its rows)",
                 ["groups", "commit", "date (UTC)", "baseline", "machine", "command", "optimum checks"], rows)
    return ("<!-- made by python -m benchmarks e2e from e2e.json; do not edit -->\n\n" + head + "\n"
            + tables(rs))                                   # each run's baseline: the runs table


def _write(path: str, text: str) -> None:
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks e2e", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="one walk, 30 and 60 frames")
    p.add_argument("--baseline", default=BASELINE, help="revision to compare with ('none': no comparison)")
    p.add_argument("--out", default=None, help="folder of the store (e2e.json) and its page (E2E.md)")
    p.add_argument("--serial", action="store_true",
                   help="run the baseline after the new code on the same core instead of at once on the other")
    p.add_argument("--cores", default="0,1", help="the cores of the new code's and the baseline's runs (default 0,1)")
    p.add_argument("--groups", default=None,
                   help="only these instance groups, comma-separated (e.g. 'marginal 30 fps,views'); the store "
                   "keeps the other groups' earlier results")
    p.add_argument("--same-problem", action="store_true",
                   help="fail when the baseline's optimum differs (for a baseline with the same knowledge and "
                   "costs; the default BASELINE predates the view knowledge of issue 12, so its optima differ)")
    p.add_argument("--long", action="store_true", help="also the 18,000-frame recording (group '10 min'; new code only)")
    args = p.parse_args(argv)
    out = args.out or (os.path.join(HERE, "results") if args.quick else HERE)
    os.makedirs(out, exist_ok=True)
    from ._util import machine

    specs = instances(args.quick, args.long)
    if args.groups:
        wanted = args.groups.split(",")
        known = list(dict.fromkeys(s["group"] for s in instances(args.quick, True)))
        unknown = [g for g in wanted if g not in known]
        if unknown:
            p.error(f"no such group {', '.join(map(repr, unknown))}; the groups are {', '.join(map(repr, known))}")
        specs = [s for s in specs if s["group"] in wanted]
        if not specs:
            p.error(f"the groups {args.groups!r} have no instances here (the '10 min' group needs --long)")
    core_new, core_old = (int(c) for c in args.cores.split(","))
    baseline = None if args.baseline == "none" else args.baseline
    with tempfile.TemporaryDirectory(prefix="gaitjax-baseline-") as tmp:
        old_tree = None
        if baseline:
            old_tree = os.path.join(tmp, "tree")
            subprocess.run(["git", "worktree", "add", "--detach", "-q", old_tree, baseline], cwd=ROOT, check=True)
        try:
            results, failures, t0 = [], [], time.perf_counter()
            for i, s in enumerate(specs):
                with cf.ThreadPoolExecutor(2) as ex:
                    fut_new = ex.submit(_run, s, ROOT, core_new)
                    if args.serial:
                        fut_new.result()
                    s_old = {k: v for k, v in s.items() if k != "astar"}   # the A* is timed against the DP
                    fut_old = ex.submit(_run, s_old, old_tree, core_new if args.serial else core_old) \
                        if old_tree and s["group"] not in ("long", "10 min") else None
                    r = {"spec": s, "new": fut_new.result()}
                    if fut_old is not None:
                        r["old"] = fut_old.result()
                results.append(r)
                r["same_optimum_as_baseline"] = _same(r["new"], r.get("old"))
                r["failures"] = _check(r["new"], r.get("old"), args.same_problem)
                failures += r["failures"]
                n = r["new"]
                print(f"[e2e] {i + 1}/{len(specs)} {_key(s)}: warm {n.get('warm_s', float('nan')):.1f} s"
                      + (f", baseline {r['old'].get('warm_s', float('nan')):.1f} s" if "old" in r else "")
                      + f" ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
        finally:
            if old_tree:
                subprocess.run(["git", "worktree", "remove", "--force", old_tree], cwd=ROOT, check=False)
    flags = " ".join(a if " " not in a else repr(a) for a in (argv if argv is not None else sys.argv[1:]))
    from ._util import code_version

    run = {"id": datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S"), "commit": code_version(),
           "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"), "baseline": baseline,
           "command": f"python -m benchmarks e2e {flags}".strip(), "machine": machine(),
           "groups": sorted({s["group"] for s in specs})}
    store = merge(load_store(out), run, results)
    print(tables(results, baseline))
    _write(os.path.join(out, STORE), json.dumps(store, indent=1))
    _write(os.path.join(out, PAGE), page(store))
    for f in failures:
        print(f"[e2e] FAIL {f}", file=sys.stderr)
    return 1 if failures else 0
