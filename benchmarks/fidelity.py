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
WALKS = ("07_03", "08_08", "16_15")
SIGMAS = (0.0, 0.5, 1.0, 2.0, 3.0, 5.0)
SEEDS = (0, 1, 2)
#: The front view's noise levels (one seed each: the view sweep, ``--yaws``, covers the views).
FRONT_SIGMAS = (0.0, 1.0, 2.0, 5.0)
#: The goals of the noise issue (front-right): rootrel, PA, absolute (mm), gross (share).
GOALS = {1.0: (25, 20, 35, 0.02), 2.0: (35, 27, 50, 0.04), 5.0: (46, 36, 80, 0.10)}
#: A learned lifter's numbers to beat (VideoPose3D on CPN detections, Human3.6M): rootrel, PA.
VIDEOPOSE3D = (46.8, 36.5)
KEYS = ("rootrel_mpjpe_mm", "pa_mpjpe_mm", "mpjpe_mm", "gross_error_rate", "root_error_mm")
YAWS = tuple(range(0, 181, 15))
#: Camera placements of the view sweep: (height m, pitch degrees or "aim").
CAMERAS = ((1.0, 0.0), (2.5, "aim"))
LIMBS = ("right_arm", "left_arm", "right_leg", "left_leg")


def yaw_runs(quick: bool, full: bool = False) -> list[dict]:
    """The view sweep's runs (see the module docstring); ``quick``: one walk, every 45 degrees,
    noise-free; ``full``: every walk for every camera and noise level (81 runs, 34 minutes on two
    quiet cores, what ``YAWS.md`` holds; the default runs the 2.5 m camera and the 2 px rows on
    the first walk only, 53 runs)."""
    if quick:
        return [dict(walk="07_03", view=str(y), yaw=y, height=1.0, pitch=0.0, sigma=0.0, seed=0,
                     missing=0.0, outliers=0.0) for y in YAWS[::3]]
    out = []
    for walk in WALKS:
        for h, pitch in CAMERAS:
            for yaw in YAWS:
                level = h == CAMERAS[0][0]
                if not level and (yaw % 30 or not (full or walk == WALKS[0])):
                    continue                     # from above every 30 degrees
                out.append(dict(walk=walk, view=str(yaw), yaw=yaw, height=h, pitch=pitch, sigma=0.0, seed=0))
                if yaw % 30 == 0 and level and (full or walk == WALKS[0]):
                    out.append(dict(walk=walk, view=str(yaw), yaw=yaw, height=h, pitch=pitch, sigma=2.0, seed=0))
    for r in out:
        r.update(missing=0.0, outliers=0.0)
    return out


def yaw_tables(results: list[dict]) -> str:
    """The Markdown report of the view sweep, against the views issue's goals."""
    full = len({r["walk"] for r in results if r["height"] != CAMERAS[0][0]}) > 1
    md = ["# View sweep", "",
          "MPJPE of the answer (refined), mm, per yaw (0: walking towards the camera, 90: the right side, 180: "
          "walking away), mean (worst) over the three CMU walks; oracle: the best candidate's (the discrete "
          "stage's floor); limbs: the worst limb label accuracy of the discrete path, over all labels and over "
          "the decisive ones (whose two depths lie more than 30 mm apart, `gaitjax._metrics.depth_separation`; "
          "nearer, the label is a coin between two postures a few mm apart). Goals, noise-free: "
          "MPJPE <= 10 mm and <= 2x the oracle, limb label accuracy >= 0.95; at 2 px the worst yaw <= 1.5x "
          f"the best. `python -m benchmarks fidelity --yaws{' --full' if full else ''}` reruns it.", ""]
    for h, pitch in CAMERAS:
        cam = f"camera {h:g} m, " + ("looking horizontally" if pitch == 0.0 else "looking down at the walk")
        md += [f"## {cam}", "", "| yaw | MPJPE σ = 0 | oracle | worst limb accuracy | decisive labels | goals met | "
               "MPJPE σ = 2 px | root-relative σ = 2 px |", "|---|---|---|---|---|---|---|---|"]
        for yaw in sorted({r["yaw"] for r in results}):
            rs = _group(results, yaw=yaw, height=h, sigma=0.0)
            if not rs:
                continue
            e = [r["refined"]["mpjpe_mm"] for r in rs]
            o = [r["oracle_mpjpe_mm"] for r in rs]
            acc = [min(r["limb_label_accuracy"][k] for k in LIMBS) for r in rs]
            dec = [min(r["decisive_limb_label_accuracy"][k] for k in LIMBS) for r in rs
                   if "decisive_limb_label_accuracy" in r]
            ok = all(x <= 10 and x <= 2 * max(y, 1e-9) for x, y in zip(e, o)) and min(acc) >= 0.95
            n2 = _group(results, yaw=yaw, height=h, sigma=2.0)
            e2 = f"{np.mean([r['refined']['mpjpe_mm'] for r in n2]):.1f}" if n2 else ""
            r2 = f"{np.mean([r['refined']['rootrel_mpjpe_mm'] for r in n2]):.1f}" if n2 else ""
            md.append(f"| {yaw}° | {np.mean(e):.1f} ({np.max(e):.1f}) | {np.mean(o):.1f} | {min(acc):.2f} | "
                      f"{f'{min(dec):.2f}' if dec else ''} | {'yes' if ok else 'no'} | {e2} | {r2} |")
        n2 = {yaw: np.mean([r["refined"]["mpjpe_mm"] for r in _group(results, yaw=yaw, height=h, sigma=2.0)])
              for yaw in sorted({r["yaw"] for r in _group(results, height=h, sigma=2.0)})}
        if n2:
            worst, best = max(n2, key=n2.get), min(n2, key=n2.get)
            md += ["", f"At 2 px the worst yaw ({worst}°, {n2[worst]:.1f} mm) is {n2[worst] / n2[best]:.2f}x the best "
                   f"({best}°, {n2[best]:.1f} mm); goal <= 1.5x."]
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
        ax.set_title(f"MPJPE (mm) by yaw, camera {h:g} m" + ("" if pitch == 0.0 else ", looking down"), fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def runs(quick: bool) -> list[dict]:
    """The sweep's runs: ``{walk, view, sigma, seed, missing, outliers}``."""
    if quick:
        out = [dict(walk="07_03", view="front-right", sigma=s, seed=0) for s in (0.0, 2.0, 5.0)]
        out.append(dict(walk="07_03", view="front-right", sigma=2.0, seed=0, missing=0.1, outliers=0.03))
    else:
        out = [dict(walk=walk, view="front-right", sigma=s, seed=seed)
               for walk in WALKS for s in SIGMAS for seed in (SEEDS if s > 0 else (0,))]
        out += [dict(walk=w, view="front-right", sigma=2.0, seed=seed, missing=0.1, outliers=0.03)
                for w in WALKS for seed in SEEDS]
        out += [dict(walk=walk, view="front", sigma=s, seed=0) for walk in WALKS for s in FRONT_SIGMAS]
    for r in out:
        r.setdefault("missing", 0.0)
        r.setdefault("outliers", 0.0)
    return out


def _run_one(spec: dict, core: int | None) -> dict:
    cmd = [sys.executable, "-m", "benchmarks._fidelity_child", json.dumps(spec)]
    if core is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", str(core)] + cmd
    env = dict(os.environ, GAITJAX_NO_CACHE="1")
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    if p.returncode != 0:
        return dict(spec, error=(p.stderr.strip().splitlines() or ["?"])[-1])
    return json.loads(p.stdout.strip().splitlines()[-1])


def _key(spec: dict) -> str:
    return json.dumps({k: spec[k] for k in sorted(spec) if k in ("walk", "view", "sigma", "seed", "missing",
                                                                  "outliers", "height", "pitch")})


def sweep(specs: list[dict], workers: int, progress=None, partial: str | None = None) -> list[dict]:
    """Run ``specs`` on ``workers`` processes, each pinned to its own core; runs already in the
    JSON-lines file ``partial`` are taken from it, new ones appended to it."""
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
                pending[ex.submit(_run_one, spec, core)] = (i, core)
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
    return [r for r in results if "error" not in r and all(r[k] == v for k, v in match.items())]


def _row(rs, stage="refined"):
    vals = {k: [r[stage][k] for r in rs] for k in KEYS}
    return {k: (float(np.mean(v)), float(np.max(v))) for k, v in vals.items()}


def _fmt(mean_max, pct=False):
    m, x = mean_max
    return f"{100 * m:.1f} % ({100 * x:.1f})" if pct else f"{m:.1f} ({x:.1f})"


def tables(results: list[dict]) -> str:
    """The Markdown report of a sweep."""
    md = ["# Fidelity sweep", "",
          "Mean (worst) over the walks and seeds, in mm; gross: joint-frames off by more than 100 mm. "
          "`python -m benchmarks fidelity` reruns it; docs/design.md, \"Accuracy\", explains it.", ""]
    views = sorted({r["view"] for r in results}, key=["front-right", "front", "side"].index)
    for view in views:
        md += [f"## {view}: the answer (refined)", "",
               "| 2-D input | runs | root-relative | PA | absolute | gross | root | discrete absolute | goals met |",
               "|---|---|---|---|---|---|---|---|---|"]
        rows = sorted({(r["sigma"], r["missing"], r["outliers"]) for r in results if r["view"] == view})
        for s, miss, outl in rows:
            rs = _group(results, view=view, sigma=s, missing=miss, outliers=outl)
            if not rs:
                continue
            a, d = _row(rs), _row(rs, "discrete")
            name = f"σ = {s:g} px" + (f" + {100 * miss:g} % missing + {100 * outl:g} % outliers" if miss or outl else "")
            goal = ""
            if view == "front-right" and s in GOALS and not (miss or outl):
                g = GOALS[s]
                ok = [a["rootrel_mpjpe_mm"][0] <= g[0], a["pa_mpjpe_mm"][0] <= g[1], a["mpjpe_mm"][0] <= g[2],
                      a["gross_error_rate"][0] <= g[3]]
                goal = f"{sum(ok)}/4 (≤ {g[0]}/{g[1]}/{g[2]} mm, {100 * g[3]:g} %)"
            elif miss or outl:
                clean = _group(results, view=view, sigma=s, missing=0.0, outliers=0.0)
                if clean:
                    c = _row(clean)
                    ratio = a["rootrel_mpjpe_mm"][0] / c["rootrel_mpjpe_mm"][0]
                    goal = f"{'yes' if ratio <= 1.2 else 'no'}: {ratio:.2f} × the clean row (≤ 1.2)"
            md.append(f"| {name} | {len(rs)} | {_fmt(a['rootrel_mpjpe_mm'])} | {_fmt(a['pa_mpjpe_mm'])} | "
                      f"{_fmt(a['mpjpe_mm'])} | {_fmt(a['gross_error_rate'], True)} | {_fmt(a['root_error_mm'])} | "
                      f"{_fmt(d['mpjpe_mm'])} | {goal} |")
        md.append("")
    md += ["## Per walk (front-right, refined root-relative / absolute mm, mean over seeds)", "",
           "| walk | " + " | ".join(f"σ = {s:g}" for s in SIGMAS) + " |", "|---|" + "---|" * len(SIGMAS)]
    for w in WALKS:
        cells = []
        for s in SIGMAS:
            rs = _group(results, view="front-right", walk=w, sigma=s, missing=0.0, outliers=0.0)
            cells.append(f"{np.mean([r['refined']['rootrel_mpjpe_mm'] for r in rs]):.1f} / "
                         f"{np.mean([r['refined']['mpjpe_mm'] for r in rs]):.1f}" if rs else "-")
        md.append(f"| {w} | " + " | ".join(cells) + " |")
    md += ["", "## Error budget (front-right, mean mm of the absolute MPJPE: root / limb flips / in basin)", "",
           "| 2-D input | discrete | refined | limbs flipped, refined (RA/LA/RL/LL) |", "|---|---|---|---|"]
    for s in SIGMAS:
        rs = _group(results, view="front-right", sigma=s, missing=0.0, outliers=0.0)
        if not rs:
            continue
        cell = []
        for stage in ("discrete", "refined"):
            b = [r[stage]["budget"] for r in rs]
            cell.append(" / ".join(f"{np.mean([x[k] for x in b]):.1f}" for k in ("root_mm", "flip_mm", "in_basin_mm")))
        fl = [r["refined"]["budget"]["flipped_share"] for r in rs]
        limbs = "/".join(f"{np.mean([f[k] for f in fl]):.2f}" for k in ("right_arm", "left_arm", "right_leg", "left_leg"))
        md.append(f"| σ = {s:g} px | {cell[0]} | {cell[1]} | {limbs} |")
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
        ax.set_title(f"{view} view, 3 CMU walks")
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
        results, meta = saved["runs"], {"commit": saved.get("commit")}
    else:
        from ._util import code_version, machine
        commit = code_version()        # before the runs: the code they measure
        specs = yaw_runs(args.quick, args.full) if args.yaws else runs(args.quick)
        t0 = time.perf_counter()
        n = [0]

        def progress(r):
            n[0] += 1
            what = r.get("error") or f"refined {r['refined']['mpjpe_mm']:.1f} mm, {r['seconds']:.0f} s"
            print(f"[fidelity] {n[0]}/{len(specs)} {r['walk']} {r['view']} σ={r['sigma']:g} seed {r['seed']}"
                  f"{' camera %g m' % r['height'] if 'height' in r else ''}"
                  f"{' corrupted' if r['missing'] else ''}: {what}", file=sys.stderr, flush=True)

        results = sweep(specs, args.workers, progress, os.path.join(out, f"{name}.partial.jsonl"))
        meta = {"machine": machine(), "commit": commit, "total_s": time.perf_counter() - t0,
                "workers": args.workers}
        _write(os.path.join(out, f"{name}.json"), json.dumps(dict(meta, runs=results), indent=1) + "\n")
        if os.path.exists(os.path.join(out, f"{name}.partial.jsonl")):
            os.remove(os.path.join(out, f"{name}.partial.jsonl"))   # a finished sweep is never resumed
    md = tab(results)
    if meta.get("commit"):
        title, rest = md.split("\n", 1)
        md = f"{title}\n\nMeasured at commit {meta['commit']}.\n{rest}"
    _write(os.path.join(out, md_name), md + "\n")
    fig(results, os.path.join(out, f"{name}.png"))
    print(md)
    print(f"[fidelity] wrote {out}/{md_name}, {name}.json, {name}.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
