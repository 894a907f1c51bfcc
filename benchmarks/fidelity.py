"""``python -m benchmarks fidelity [--quick] [--yaws] [--workers N] [--out DIR]``: accuracy, not speed.

The fidelity sweep of docs/design.md, "Accuracy": the three CMU walks of ``tests/data/cmu``
(60 frames at 30 fps from file frame 10, camera 5 m away at 1.2 m, f = 1000 px), seen front-right
at 2-D noise sigma = 0, 0.5, 1, 2, 3, 5 px with three seeds each, and at 2 px with 10 % missing
keypoints and 3 % outliers (``gaitjax._data.corruption``); and front at 0, 1, 2, 5 px, one seed;
all with ``evaluate``'s defaults.  Finished runs are kept in ``<out>/<name>.partial.jsonl`` and
skipped when the same sweep is started again (an interrupted sweep resumes; a finished one deletes
the file, so that a rerun after a change of the code measures afresh).  Each run is one ``interpret`` in its own process (``_fidelity_child``), pinned to one
core where ``taskset`` exists (XLA's CPU scans slow down many times on a loaded, unpinned core).

Writes ``benchmarks/FIDELITY.md`` (the tables), ``benchmarks/fidelity.json`` (every run) and
``benchmarks/fidelity.png`` (error against sigma); ``--quick`` (one walk, one seed, three noise
levels, a few minutes) writes under ``benchmarks/results/`` instead, so that it never replaces
the committed sweep.

``--yaws`` runs the view sweep instead: the three walks, noise-free, at yaw 0, 15, ..., 180 degrees
(0: walking towards the camera, 90: the right side, 180: walking away) with the camera at 1.0 m
looking horizontally; CMU 07_03 also every 30 degrees with the camera at 2.5 m looking down at
the mid-walk pelvis, and at sigma = 2 px every 30 degrees from 1.0 m (``--full``: every walk for
those too); it writes ``YAWS.md``, ``yaws.json`` and the polar plot ``yaws.png``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
from ._walks import ALL, CMU, available

#: Every walk the sweeps run where its data are on this machine (``_walks``): the three CMU walks,
#: then the twelve Bandai Namco walks.
WALKS = tuple(available(ALL)[0])
SIGMAS = (0.0, 0.5, 1.0, 2.0, 3.0, 5.0)
#: The noise levels of the walks beyond the vendored three (one seed each).
OTHER_SIGMAS = (0.0, 1.0, 2.0, 5.0)
SEEDS = (0, 1, 2)
#: The detector profile measured on a real detector (``evaluate --detector``): its row is the
#: headline beside sigma = 5 px.
REAL_DETECTOR = "openpose-real"
#: The front view's noise levels (one seed each: the view sweep, ``--yaws``, covers the views).
FRONT_SIGMAS = (0.0, 1.0, 2.0, 5.0)
#: The goals of the noise issue (front-right): rootrel, PA, absolute (mm), gross (share).
GOALS = {1.0: (25, 20, 35, 0.02), 2.0: (35, 27, 50, 0.04), 5.0: (46, 36, 80, 0.10)}
#: The real-detector profile's goal (generalisation issue): root-relative, worst walk (mm).
REAL_GOAL = 50.0
#: A learned lifter's numbers to beat (VideoPose3D on CPN detections, Human3.6M): rootrel, PA.
VIDEOPOSE3D = (46.8, 36.5)
KEYS = ("rootrel_mpjpe_mm", "pa_mpjpe_mm", "mpjpe_mm", "gross_error_rate", "root_error_mm")
YAWS = tuple(range(0, 181, 15))
#: Camera placements of the view sweep: (height m, pitch degrees or "aim").
CAMERAS = ((1.0, 0.0), (2.5, "aim"))
LIMBS = ("right_arm", "left_arm", "right_leg", "left_leg")


#: The views of the generalisation goals (every walk): yaws from 1 m, and from 2.5 m looking down.
GOAL_YAWS = (0, 30, 60, 90, 135, 180)
HIGH_YAWS = (0, 30, 90, 180)


def yaw_runs(quick: bool, full: bool = False, reduced: bool = False) -> list[dict]:
    """The view sweep's runs, noise-free unless said: every walk at ``GOAL_YAWS`` from 1.0 m and at
    ``HIGH_YAWS`` from 2.5 m looking down at the mid-walk pelvis, and CMU 07_03 at 2 px every 30
    degrees from 1.0 m; ``full`` adds the CMU walks at every 15 degrees from 1.0 m, every 30 from
    2.5 m, and at 2 px every 30 degrees; ``quick``: 07_03 every 45 degrees, noise-free;
    ``reduced``: every walk at ``REDUCED_YAWS``, noise-free."""
    if quick:
        return [dict(walk="07_03", view=str(y), yaw=y, height=1.0, pitch=0.0, sigma=0.0, seed=0,
                     missing=0.0, outliers=0.0) for y in YAWS[::3]]
    if reduced:
        return [dict(walk=w, view=str(y), yaw=y, height=h, pitch=pitch, sigma=0.0, seed=0, missing=0.0, outliers=0.0)
                for w in WALKS for y, (h, pitch) in REDUCED_YAWS]
    seen, out = set(), []

    def add(walk, yaw, cam, sigma=0.0):
        h, pitch = cam
        key = (walk, yaw, h, sigma)
        if key not in seen:
            seen.add(key)
            out.append(dict(walk=walk, view=str(yaw), yaw=yaw, height=h, pitch=pitch, sigma=sigma, seed=0))

    for walk in WALKS:
        for yaw in GOAL_YAWS:
            add(walk, yaw, CAMERAS[0])
        for yaw in HIGH_YAWS:
            add(walk, yaw, CAMERAS[1])
    for walk in (CMU if full else CMU[:1]):
        for yaw in YAWS:
            if full:
                add(walk, yaw, CAMERAS[0])
                if yaw % 30 == 0:
                    add(walk, yaw, CAMERAS[1])
            if yaw % 30 == 0:
                add(walk, yaw, CAMERAS[0], 2.0)
    for r in out:
        r.update(missing=0.0, outliers=0.0)
    return out


#: The views goals of the generalisation issue, noise-free: the worst walk and the mean (mm).
VIEW_GOALS = (15.0, 10.0)


def yaw_tables(results: list[dict]) -> str:
    """The Markdown report of the view sweep: per camera and yaw the worst walk first, then the
    mean; then every walk at every view, worst first."""
    walks = sorted({r["walk"] for r in results if "error" not in r})
    md = ["# View sweep", "",
          f"{len(walks)} walks, noise-free unless said, 60 frames at 30 fps, 5 m away. MPJPE of the answer (refined), "
          "mm, per yaw (0: walking towards the camera, 90: the right side, 180: walking away): the **worst walk** "
          "first, then the mean over the walks; oracle: the best candidate's mean (the discrete stage's floor); limbs: "
          "the worst limb label accuracy of the discrete path, over all labels and over the decisive ones (whose two "
          "depths lie more than 30 mm apart, `gaitjax._metrics.depth_separation`). Goals, noise-free: the worst walk "
          f"<= {VIEW_GOALS[0]:g} mm and the mean <= {VIEW_GOALS[1]:g} mm at every view. "
          "`python -m benchmarks fidelity --yaws` reruns it.", ""]
    for h, pitch in CAMERAS:
        cam = f"camera {h:g} m, " + ("looking horizontally" if pitch == 0.0 else "looking down at the walk")
        md += [f"## {cam}", "", "| yaw | worst walk | MPJPE σ = 0, worst (mean) | oracle | worst limb accuracy | "
               "decisive labels | goals met | MPJPE σ = 2 px | root-relative σ = 2 px |",
               "|---|---|---|---|---|---|---|---|---|"]
        for yaw in sorted({r["yaw"] for r in results}):
            rs = _group(results, yaw=yaw, height=h, sigma=0.0)
            if not rs:
                continue
            e = {r["walk"]: r["refined"]["mpjpe_mm"] for r in rs}
            worst = max(e, key=e.get)
            o = [r["oracle_mpjpe_mm"] for r in rs]
            acc = [min(r["limb_label_accuracy"][k] for k in LIMBS) for r in rs]
            dec = [min(r["decisive_limb_label_accuracy"][k] for k in LIMBS) for r in rs
                   if "decisive_limb_label_accuracy" in r]
            ok = e[worst] <= VIEW_GOALS[0] and np.mean(list(e.values())) <= VIEW_GOALS[1]
            n2 = _group(results, yaw=yaw, height=h, sigma=2.0)
            e2 = f"{np.mean([r['refined']['mpjpe_mm'] for r in n2]):.1f}" if n2 else ""
            r2 = f"{np.mean([r['refined']['rootrel_mpjpe_mm'] for r in n2]):.1f}" if n2 else ""
            md.append(f"| {yaw}° | {worst} | {e[worst]:.1f} ({np.mean(list(e.values())):.1f}) | {np.mean(o):.1f} | "
                      f"{min(acc):.2f} | {f'{min(dec):.2f}' if dec else ''} | {'yes' if ok else 'no'} | {e2} | {r2} |")
        n2 = {yaw: np.mean([r["refined"]["mpjpe_mm"] for r in _group(results, yaw=yaw, height=h, sigma=2.0)])
              for yaw in sorted({r["yaw"] for r in _group(results, height=h, sigma=2.0)})}
        if n2:
            worst, best = max(n2, key=n2.get), min(n2, key=n2.get)
            md += ["", f"At 2 px (CMU 07_03) the worst yaw ({worst}°, {n2[worst]:.1f} mm) is {n2[worst] / n2[best]:.2f}x "
                   f"the best ({best}°, {n2[best]:.1f} mm)."]
        md.append("")
    for h, pitch in CAMERAS:
        yaws = sorted({r["yaw"] for r in _group(results, height=h, sigma=0.0)})
        if not yaws:
            continue
        cell = {(r["walk"], r["yaw"]): r["refined"]["mpjpe_mm"] for r in _group(results, height=h, sigma=0.0)}
        order = sorted(walks, key=lambda w: -max([cell.get((w, y), 0.0) for y in yaws]))
        md += [f"### Every walk, worst first: camera {h:g} m, noise-free MPJPE (mm)", "",
               "| walk | " + " | ".join(f"{y}°" for y in yaws) + " |", "|---|" + "---|" * len(yaws)]
        for w in order:
            md.append(f"| {w} | " + " | ".join(f"{cell[w, y]:.1f}" if (w, y) in cell else "-" for y in yaws) + " |")
        md.append("")
    bad = [r for r in results if "error" in r]
    if bad:
        md += [f"{len(bad)} run(s) failed: " + "; ".join(f"{r['walk']} yaw {r['view']}: {r['error']}" for r in bad), ""]
    return "\n".join(md)


def yaw_plot(results: list[dict], path: str) -> None:
    """Polar plot of the noise-free and 2 px MPJPE against yaw, one panel per camera placement."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(CAMERAS), figsize=(5.2 * len(CAMERAS), 4.6), subplot_kw={"projection": "polar"})
    for ax, (h, pitch) in zip(np.atleast_1d(axes), CAMERAS):
        for sigma, style in ((0.0, "o-"), (2.0, "s--")):
            yaws = sorted({r["yaw"] for r in _group(results, height=h, sigma=sigma)})
            if not yaws:
                continue
            y = [np.mean([r["refined"]["mpjpe_mm"] for r in _group(results, yaw=a, height=h, sigma=sigma)]) for a in yaws]
            ax.plot(np.deg2rad(yaws), y, style, label=f"σ = {sigma:g} px")
        ax.set_thetamin(0)
        ax.set_thetamax(180)
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        ax.set_title(f"MPJPE (mm) by yaw, mean of the walks, camera {h:g} m" + ("" if pitch == 0.0 else ", looking down"),
                     fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


#: ``--reduced``: what the generalisation goals need, one seed, where the full sweeps do not fit
#: the time (noise-free, 2 and 5 px and the real detector's profile front-right; head-on and walking away).
REDUCED_SIGMAS = (0.0, 2.0, 5.0)
REDUCED_YAWS = ((0, CAMERAS[0]), (180, CAMERAS[0]))


def runs(quick: bool, reduced: bool = False) -> list[dict]:
    """The sweep's runs: ``{walk, view, sigma, seed, missing, outliers}``."""
    if reduced:
        out = [dict(walk=walk, view="front-right", sigma=s, seed=0) for walk in WALKS for s in REDUCED_SIGMAS]
        out += [dict(walk=walk, view="front-right", sigma=0.0, seed=0, detector=REAL_DETECTOR) for walk in WALKS]
    elif quick:
        out = [dict(walk="07_03", view="front-right", sigma=s, seed=0) for s in (0.0, 2.0, 5.0)]
        out.append(dict(walk="07_03", view="front-right", sigma=2.0, seed=0, missing=0.1, outliers=0.03))
    else:
        out = [dict(walk=walk, view="front-right", sigma=s, seed=seed)
               for walk in CMU for s in SIGMAS for seed in (SEEDS if s > 0 else (0,))]
        out += [dict(walk=walk, view="front-right", sigma=s, seed=0) for walk in WALKS if walk not in CMU
                for s in OTHER_SIGMAS]
        out += [dict(walk=w, view="front-right", sigma=2.0, seed=seed, missing=0.1, outliers=0.03)
                for w in CMU for seed in SEEDS]
        out += [dict(walk=walk, view="front", sigma=s, seed=0) for walk in CMU for s in FRONT_SIGMAS]
        out += [dict(walk=walk, view="front-right", sigma=0.0, seed=seed, detector=REAL_DETECTOR)
                for walk in WALKS for seed in (SEEDS if walk in CMU else (0,))]
    for r in out:
        r.setdefault("missing", 0.0)
        r.setdefault("outliers", 0.0)
        r.setdefault("detector", "")
    return out


def _run_one(spec: dict, core: int | None, cache: bool = False) -> dict:
    cmd = [sys.executable, "-m", "benchmarks._fidelity_child", json.dumps(spec)]
    if core is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", str(core)] + cmd
    env = dict(os.environ) if cache else dict(os.environ, GAITJAX_NO_CACHE="1")
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    if p.returncode != 0:
        return dict(spec, error=(p.stderr.strip().splitlines() or ["?"])[-1])
    return json.loads(p.stdout.strip().splitlines()[-1])


def _key(spec: dict) -> str:
    return json.dumps({k: spec[k] for k in sorted(spec) if k in ("walk", "view", "sigma", "seed", "missing",
                                                                  "outliers", "height", "pitch", "detector", "flags")})


def sweep(specs: list[dict], workers: int, progress=None, partial: str | None = None, cache: bool = False) -> list[dict]:
    """Run ``specs`` on ``workers`` processes, each pinned to its own core; runs already in the
    JSON-lines file ``partial`` are taken from it, new ones appended to it.  ``cache``: with the
    compilation cache (the runs' seconds then leave out most of the compiling)."""
    cores = list(range(os.cpu_count() or 1))
    free = list(cores[:workers]) if len(cores) >= workers else [None] * workers
    done_before = {}
    if partial and os.path.exists(partial):
        with open(partial) as f:
            for line in f:
                if line.strip():
                    r = json.loads(line)
                    if "error" not in r:
                        done_before[_key(r)] = r
    results = [done_before.get(_key(spec)) for spec in specs]
    with cf.ThreadPoolExecutor(workers) as ex:
        pending = {}
        todo = [(i, spec) for i, spec in enumerate(specs) if results[i] is None]
        while todo or pending:
            while todo and free:
                i, spec = todo.pop(0)
                core = free.pop(0)
                pending[ex.submit(_run_one, spec, core, cache)] = (i, core)
            done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                i, core = pending.pop(fut)
                free.append(core)
                results[i] = fut.result()
                if partial:
                    with open(partial, "a") as f:
                        f.write(json.dumps(results[i]) + "\n")
                if progress:
                    progress(results[i])
    return results


def _group(results, **match):
    match.setdefault("detector", "")
    return [r for r in results if "error" not in r and all(r.get(k, "") == v for k, v in match.items())]


def _row(rs, stage="refined"):
    """Per key ``(mean, worst)`` over runs ``rs``, and the worst walk's name per key: a walk's
    value is its mean over seeds, the worst walk the one whose mean is largest."""
    walks = sorted({r["walk"] for r in rs})
    per = {k: {w: float(np.mean([r[stage][k] for r in rs if r["walk"] == w])) for w in walks} for k in KEYS}
    out = {k: (float(np.mean([r[stage][k] for r in rs])), max(per[k].values())) for k in KEYS}
    out["worst_walk"] = {k: max(per[k], key=per[k].get) for k in KEYS}
    return out


def _fmt(mean_max, pct=False):
    """``worst (mean)``: the headline is the worst walk."""
    m, x = mean_max
    return f"{100 * x:.1f} % ({100 * m:.1f})" if pct else f"{x:.1f} ({m:.1f})"


def walk_order(results: list[dict], view: str = "front-right", sigma: float = 2.0) -> list[str]:
    """The walks, worst first: by the refined root-relative MPJPE at ``sigma`` (mean over seeds),
    then noise-free; walks without such runs last."""
    def key(w):
        vals = []
        for s_ in (sigma, 0.0):
            rs = _group(results, view=view, walk=w, sigma=s_, missing=0.0, outliers=0.0)
            vals.append(-np.mean([r["refined"]["rootrel_mpjpe_mm"] for r in rs]) if rs else 0.0)
        return tuple(vals)
    return sorted({r["walk"] for r in results if "error" not in r}, key=key)


def _limits_cell(rs: list[dict]) -> str:
    """The refined answers outside the joints' ranges (``joint_limits.limit_report``): runs with any
    such frame, their frames, and the largest excess; "-" for results measured before the report."""
    reps = [r["refined"].get("limits") for r in rs]
    if any(x is None for x in reps):
        return "-"
    bad = [x for x in reps if x["frames"]]
    if not bad:
        return "none"
    worst = max(x["worst_deg"] for x in bad)
    return f"{len(bad)} runs, {sum(x['frames'] for x in bad)} frames, up to {worst:.0f}°"


def tables(results: list[dict]) -> str:
    """The Markdown report of a sweep, every walk listed and the worst one leading."""
    order_sigma = 2.0 if _group(results, view="front-right", sigma=2.0) else 5.0     # a --reduced sweep has no 2 px
    walks = walk_order(results, sigma=order_sigma)
    md = ["# Fidelity sweep", "",
          f"{len(walks)} walks ({', '.join(walks)}), 60 frames at 30 fps, a camera 5 m away at 1.2 m (f = 1000 px); "
          "`evaluate`'s defaults. Each cell is the **worst walk** (its mean over seeds), then in brackets the mean "
          "over every run, in mm; gross: joint-frames off by more than 100 mm; outside joint limits: the runs whose "
          "refined answer has a knee, elbow or hip beyond its range of motion (`gaitjax/_model/joint_limits.py`) by "
          "more than 1° in some frame, their frames and the largest excess. The vendored CMU walks run 3 seeds "
          "at every noise level, the others one seed at 0, 1, 2 and 5 px. `python -m benchmarks fidelity` reruns "
          "it; docs/design.md, \"Accuracy\", explains it.", ""]
    views = sorted({r["view"] for r in results}, key=["front-right", "front", "side"].index)
    for view in views:
        md += [f"## {view}: the answer (refined), worst walk (mean)", "",
               "| 2-D input | runs | worst walk | root-relative | PA | absolute | gross | root | discrete absolute | "
               "outside joint limits | goals met (worst walk) |",
               "|---|---|---|---|---|---|---|---|---|---|---|"]
        rows = sorted({(r.get("detector", ""), r["sigma"], r["missing"], r["outliers"]) for r in results
                       if r["view"] == view and "error" not in r})
        for det, s_, miss, outl in rows:
            rs = _group(results, view=view, sigma=s_, missing=miss, outliers=outl, detector=det)
            if not rs:
                continue
            a, d = _row(rs), _row(rs, "discrete")
            name = f"σ = {s_:g} px" + (f" + {100 * miss:g} % missing + {100 * outl:g} % outliers" if miss or outl else "")
            if det:
                name = f"**{det} detector profile**"
            goal = ""
            if det == REAL_DETECTOR and view == "front-right":
                goal = f"{'yes' if a['rootrel_mpjpe_mm'][1] <= REAL_GOAL else 'no'} (root-relative ≤ {REAL_GOAL:g} mm)"
            elif view == "front-right" and s_ in GOALS and not (miss or outl):
                g = GOALS[s_]
                ok = [a["rootrel_mpjpe_mm"][1] <= g[0], a["pa_mpjpe_mm"][1] <= g[1], a["mpjpe_mm"][1] <= g[2],
                      a["gross_error_rate"][1] <= g[3]]
                goal = f"{sum(ok)}/4 (≤ {g[0]}/{g[1]}/{g[2]} mm, {100 * g[3]:g} %)"
            elif miss or outl:
                clean = _group(results, view=view, sigma=s_, missing=0.0, outliers=0.0)
                clean = [r for r in clean if r["walk"] in {x["walk"] for x in rs}]
                if clean:
                    c = _row(clean)
                    ratio = a["rootrel_mpjpe_mm"][0] / c["rootrel_mpjpe_mm"][0]
                    goal = f"{'yes' if ratio <= 1.2 else 'no'}: {ratio:.2f} × the clean row, mean (≤ 1.2)"
            md.append(f"| {name} | {len(rs)} | {a['worst_walk']['rootrel_mpjpe_mm']} | {_fmt(a['rootrel_mpjpe_mm'])} | "
                      f"{_fmt(a['pa_mpjpe_mm'])} | {_fmt(a['mpjpe_mm'])} | {_fmt(a['gross_error_rate'], True)} | "
                      f"{_fmt(a['root_error_mm'])} | {_fmt(d['mpjpe_mm'])} | {_limits_cell(rs)} | {goal} |")
        md.append("")
    sig = [s_ for s_ in SIGMAS if _group(results, view="front-right", sigma=s_, missing=0.0, outliers=0.0)]
    md += ["## Per walk, worst first (front-right, refined root-relative / absolute mm, mean over seeds)", "",
           f"Ordered by the root-relative MPJPE at {order_sigma:g} px. A noise-free cell marked ! is worse than the same walk at 1 px.",
           "", "| walk | " + " | ".join(f"σ = {s_:g}" for s_ in sig) + " |", "|---|" + "---|" * len(sig)]
    for w in walks:
        cells, at = [], {}
        for s_ in sig:
            rs = _group(results, view="front-right", walk=w, sigma=s_, missing=0.0, outliers=0.0)
            if rs:
                at[s_] = np.mean([r["refined"]["mpjpe_mm"] for r in rs])
            cells.append(f"{np.mean([r['refined']['rootrel_mpjpe_mm'] for r in rs]):.1f} / {at[s_]:.1f}" if rs else "-")
        if 0.0 in at and 1.0 in at and at[0.0] > at[1.0]:
            cells[sig.index(0.0)] += " !"
        md.append(f"| {w} | " + " | ".join(cells) + " |")
    md += ["", "## Error budget (front-right, mean mm of the absolute MPJPE: root / limb flips / in basin)", "",
           "| 2-D input | discrete | refined | limbs flipped, refined (RA/LA/RL/LL) |", "|---|---|---|---|"]
    for s_ in SIGMAS:
        rs = _group(results, view="front-right", sigma=s_, missing=0.0, outliers=0.0)
        if not rs:
            continue
        cell = []
        for stage in ("discrete", "refined"):
            b = [r[stage]["budget"] for r in rs]
            cell.append(" / ".join(f"{np.mean([x[k] for x in b]):.1f}" for k in ("root_mm", "flip_mm", "in_basin_mm")))
        fl = [r["refined"]["budget"]["flipped_share"] for r in rs]
        limbs = "/".join(f"{np.mean([f[k] for f in fl]):.2f}" for k in ("right_arm", "left_arm", "right_leg", "left_leg"))
        md.append(f"| σ = {s_:g} px | {cell[0]} | {cell[1]} | {limbs} |")
    bad = [r for r in results if "error" in r]
    md += ["", f"Anchor: VideoPose3D (CPN detections, Human3.6M) {VIDEOPOSE3D[0]} mm root-relative, "
           f"{VIDEOPOSE3D[1]} mm PA.", ""]
    if bad:
        md += [f"{len(bad)} run(s) failed: " + "; ".join(f"{r['walk']} {r['view']} σ={r['sigma']}: {r['error']}" for r in bad), ""]
    return "\n".join(md)


def plot(results: list[dict], path: str) -> None:
    """Error against sigma: refined root-relative, PA and absolute, discrete absolute (log y)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    views = sorted({r["view"] for r in results}, key=["front-right", "front", "side"].index)
    fig, axes = plt.subplots(1, len(views), figsize=(5.5 * len(views), 4.2), squeeze=False, sharey=True)
    for ax, view in zip(axes[0], views):
        sig = sorted({r["sigma"] for r in _group(results, view=view, missing=0.0, outliers=0.0)})
        for stage, key, style, label in (("refined", "rootrel_mpjpe_mm", "o-", "root-relative"),
                                         ("refined", "pa_mpjpe_mm", "s-", "PA"),
                                         ("refined", "mpjpe_mm", "^-", "absolute"),
                                         ("discrete", "mpjpe_mm", "^--", "absolute, discrete stage")):
            y = [np.mean([r[stage][key] for r in _group(results, view=view, sigma=s, missing=0.0, outliers=0.0)])
                 for s in sig]
            ax.plot(sig, y, style, label=label)
        ax.axhline(VIDEOPOSE3D[0], color="grey", lw=0.8, ls=":")
        ax.text(sig[0], VIDEOPOSE3D[0] * 1.05, "VideoPose3D 46.8 mm (root-relative)", fontsize=7, color="grey")
        ax.set_yscale("log")
        ax.set_xlabel("2-D noise σ (px)")
        ax.set_title(f"{view} view, {len({r['walk'] for r in _group(results, view=view)})} walks (mean)")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("MPJPE (mm)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _write(path: str, text: str) -> None:
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks fidelity", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="one walk, one seed, 3 noise levels (a few minutes)")
    p.add_argument("--yaws", action="store_true", help="the view sweep (yaw x camera height) instead of the noise sweep")
    p.add_argument("--full", action="store_true", help="with --yaws: every walk for every camera and noise level")
    p.add_argument("--reduced", action="store_true", help="every walk, one seed: noise-free, 2 and 5 px and the "
                   "real detector's profile front-right (with --yaws: noise-free at yaw 0 and 180 from 1 m), with the "
                   "compilation cache (about an hour each on two cores, where the full sweeps take several)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="parallel runs, one core each")
    p.add_argument("--out", default=None, help="folder of the outputs (default: benchmarks/, or benchmarks/results/ "
                   "with --quick)")
    p.add_argument("--from-json", default=None, help="only rebuild the tables and the plot from a sweep's JSON")
    args = p.parse_args(argv)
    out = args.out or (os.path.join(HERE, "results") if args.quick else HERE)
    os.makedirs(out, exist_ok=True)
    name, tab, fig = ("yaws", yaw_tables, yaw_plot) if args.yaws else ("fidelity", tables, plot)
    md_name = "YAWS.md" if args.yaws else "FIDELITY.md"
    if args.from_json:
        with open(args.from_json) as f:
            saved = json.load(f)
        results, meta = saved["runs"], {"commit": saved.get("commit"), "reduced": saved.get("reduced")}
    else:
        from ._util import code_version, machine
        commit = code_version()        # before the runs: the code they measure
        specs = (yaw_runs(args.quick, args.full, args.reduced) if args.yaws
                 else runs(args.quick, args.reduced))
        t0 = time.perf_counter()
        n = [0]

        def progress(r):
            n[0] += 1
            what = r.get("error") or f"refined {r['refined']['mpjpe_mm']:.1f} mm, {r['seconds']:.0f} s"
            print(f"[fidelity] {n[0]}/{len(specs)} {r['walk']} {r['view']} σ={r['sigma']:g} seed {r['seed']}"
                  f"{' camera %g m' % r['height'] if 'height' in r else ''}"
                  f"{' corrupted' if r['missing'] else ''}: {what}", file=sys.stderr, flush=True)

        results = sweep(specs, args.workers, progress, os.path.join(out, f"{name}.partial.jsonl"), cache=args.reduced)
        meta = {"machine": machine(), "commit": commit, "total_s": time.perf_counter() - t0,
                "workers": args.workers, "reduced": args.reduced}
        _write(os.path.join(out, f"{name}.json"), json.dumps(dict(meta, runs=results), indent=1) + "\n")
        if os.path.exists(os.path.join(out, f"{name}.partial.jsonl")):
            os.remove(os.path.join(out, f"{name}.partial.jsonl"))   # a finished sweep is never resumed
    md = tab(results)
    if meta.get("commit"):
        title, rest = md.split("\n", 1)
        md = f"{title}\n\nMeasured at commit {meta['commit']}.\n{rest}"
    if meta.get("reduced"):
        title, rest = md.split("\n", 1)
        md = (f"{title}\n\nA reduced sweep (`--reduced`): every walk once, "
              + ("noise-free at yaw 0 (head-on) and 180 (walking away) from 1 m" if args.yaws else "noise-free, at 2 and 5 px and with the real detector's profile")
              + "; the rows it did not run are absent.\n" + rest)
    _write(os.path.join(out, md_name), md + "\n")
    fig(results, os.path.join(out, f"{name}.png"))
    print(md)
    print(f"[fidelity] wrote {out}/{md_name}, {name}.json, {name}.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
