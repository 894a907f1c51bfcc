"""``python -m benchmarks jobs``: many ``evaluate`` jobs on the batch's local pool against a
sequential loop of command-line calls, and a worker's memory over hundreds of jobs (issue 39).

The grid is the three vendored CMU walks (``tests/data/cmu``) x four views x noise seeds at
5 px, 60 frames a job, ordered seed by seed so that every walk and view comes early.  In one run,
on one persistent compilation cache (filled first by ``--warm`` jobs, untimed, as a user's cache is
after the first call):

1. ``sequential``: a sample of the first ``--jobs`` jobs (every ``--jobs / --sample``-th), each
   ``python -m gaitjax.cli evaluate ...`` in a new process, one after the other;
2. ``pool-1``: the same sample as a batch on one worker (what compiling and importing once per
   worker buys, without the second core);
3. ``pool``: ``--rss-jobs`` jobs as a batch on ``--workers`` workers.  The time to the
   ``--jobs``-th finished job is the batch figure; each worker's peak resident memory after its
   50th job and after its last is the memory figure.

The sample's per-job time scaled to ``--jobs`` stands for the whole sequential loop (its
``--jobs`` calls would take more than an hour here); the sample's metrics are compared job by
job with the pool's, which ran the same jobs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ._util import ROOT, code_version, fmt, machine, table

WALKS = ("07_03", "08_08", "16_15")
VIEWS = ("front-right", "front", "side", "135")
METRICS = ("rootrel_mpjpe_mm", "pa_mpjpe_mm", "mpjpe_mm")


def grid(n: int, frames: int, noise: float):
    """The first ``n`` jobs of walks x views x seeds, seed by seed."""
    from gaitjax._batch.job import Job

    jobs = []
    seed = 0
    while len(jobs) < n:
        for walk in WALKS:
            for view in VIEWS:
                bvh = os.path.join(ROOT, "tests", "data", "cmu", f"{walk}.bvh")
                argv = (bvh, "--view", view, "--noise-px", f"{noise:g}", "--seed", str(seed), "--frames", str(frames))
                jobs.append(Job(f"{walk}-{view}-s{seed:03d}", "evaluate", argv,
                                (("walk", walk), ("view", view), ("seed", seed))))
        seed += 1
    return jobs[:n]


def _pool(jobs, out: Path, workers: int, cache: str, max_tasks=None) -> dict:
    """A batch of ``jobs`` on ``workers`` local workers: its wall time, each finished job's finish
    time (s from the start), run record and summary row.  Ctrl-C stops it, keeping what finished
    (``stopped``)."""
    from gaitjax._batch.engines import LocalEngine
    from gaitjax._batch.runner import run_batch
    from gaitjax._batch.state import Records

    finish = {}
    t0 = time.perf_counter()

    class Timed(LocalEngine):
        def run(self, todo, out_root, on_done):
            def mark(job, record):
                finish[job.id] = time.perf_counter() - t0
                on_done(job, record)
            super().run(todo, out_root, mark)

    stopped = False
    try:
        run_batch(jobs, out, Timed(workers, max_tasks=max_tasks, cache_dir=cache), quiet=False)
    except KeyboardInterrupt:
        stopped = True
    wall = time.perf_counter() - t0
    s = json.loads((Path(out) / "summary.json").read_text())
    done = Records(out).load()
    return {"wall_s": wall, "finish_s": finish, "stopped": stopped, "counts": s["counts"],
            "run": {i: r["run"] for i, r in done.items()}, "rows": {r["id"]: r for r in s["jobs"] if r["id"] in done}}


def _sequential(jobs, out: Path, cache: str) -> dict:
    env = dict(os.environ, GAITJAX_CACHE_DIR=cache, TQDM_DISABLE="1", MPLBACKEND="Agg")
    env.pop("GAITJAX_NO_CACHE", None)
    walls, rows = {}, {}
    t0 = time.perf_counter()
    for i, job in enumerate(jobs):
        d = out / job.id
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "gaitjax.cli", job.command, *job.argv, "--out", str(d), "--quiet"],
                              env=env, capture_output=True, text=True, cwd=ROOT)
        walls[job.id] = time.perf_counter() - t
        if proc.returncode != 0:
            raise SystemExit(f"{job.id}: {proc.stderr.strip().splitlines()[-1:]}")
        res = json.loads((d / "result.json").read_text())
        rows[job.id] = {m: (res.get("refined") or res.get("discrete"))[m] for m in METRICS}
        print(f"sequential {i + 1}/{len(jobs)} {job.id}: {walls[job.id]:.1f} s", file=sys.stderr)
    return {"wall_s": time.perf_counter() - t0, "job_wall_s": walls, "rows": rows}


def _memory(run: dict) -> list[dict]:
    """Per worker: its jobs, peak RSS after its 50th job and after its last, and RSS now at both."""
    by = {}
    for r in run.values():
        if "worker" in r:
            by.setdefault(r["worker"], []).append(r)
    out = []
    for worker, rs in sorted(by.items()):
        rs.sort(key=lambda r: r["job_in_worker"])
        first = [r for r in rs if r["job_in_worker"] <= 50]
        out.append({"worker": worker, "jobs": len(rs), "peak_rss_50_mb": max(r["peak_rss_mb"] for r in first),
                    "peak_rss_end_mb": max(r["peak_rss_mb"] for r in rs),
                    "rss_50_mb": first[-1]["rss_mb"], "rss_end_mb": rs[-1]["rss_mb"],
                    "rss_curve_mb": [r["rss_mb"] for r in rs], "peak_curve_mb": [r["peak_rss_mb"] for r in rs]})
        out[-1]["ratio"] = out[-1]["peak_rss_end_mb"] / out[-1]["peak_rss_50_mb"]
    return out


def _figure(memory: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, m in enumerate(memory):
        x = range(1, len(m["rss_curve_mb"]) + 1)
        ax.plot(x, m["peak_curve_mb"], color=f"C{i}", label=f"worker {i + 1}: peak")
        ax.plot(x, m["rss_curve_mb"], color=f"C{i}", ls=":", label=f"worker {i + 1}: after the job")
    ax.axvline(50, color="0.6", lw=0.8)
    ax.set_xlabel("job in the worker")
    ax.set_ylabel("resident memory (MiB)")
    ax.legend(fontsize=8)
    ax.set_title("a batch worker's memory, job by job")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(raw: dict, args) -> tuple[dict, str]:
    """The figures and the markdown of a run's raw measurements."""
    seq, one, pool, sample = raw["sequential"], raw["pool_1"], raw["pool"], raw["sample"]
    done = sorted(pool["finish_s"].values())
    n = min(args.jobs, len(done))
    seq_job = statistics.fmean(seq["job_wall_s"].values())
    one_job = one["wall_s"] / len(sample)
    pool_job = done[n - 1] / n
    both = [j for j in sample if j in pool["rows"]]
    same = max((abs(seq["rows"][j][m] - pool["rows"][j][m]) for j in both for m in METRICS), default=None)
    memory = _memory(pool["run"])
    res = {"code": raw["code"], "machine": raw["machine"], "args": vars(args), "warm_s": raw["warm_s"],
           "sequential": {"wall_s": seq["wall_s"], "per_job_s": seq_job},
           "pool_1": {"wall_s": one["wall_s"], "per_job_s": one_job},
           "pool": {"workers": args.workers, "jobs_finished": len(done), "stopped": pool["stopped"],
                    "wall_s": pool["wall_s"], f"first_{n}_s": done[n - 1], "per_job_s": pool_job},
           "speedup": seq_job / pool_job, "speedup_once_per_worker": seq_job / one_job,
           "speedup_workers": one_job / pool_job, "max_metric_difference_mm": same,
           "sample_in_pool": len(both), "memory": memory, "raw": raw}
    cpu = (raw["machine"].get("lscpu") or {}).get("Model name", "?")
    stop = (f" The pool's batch was stopped (Ctrl-C) after {len(done)} of {raw['pool_jobs']} jobs."
            if pool["stopped"] else "")
    if raw.get("rebuilt_from_log"):
        stop = (f" The pool's batch was stopped after {len(done)} of {raw['pool_jobs']} jobs, for time, by the "
                "benchmark's first version, which kept nothing when stopped: the raw data were rebuilt from its "
                "log (each sequential call's wall time, the progress bars' elapsed times) and the job records "
                "copied before the stop (`raw.rebuilt_from_log` in `jobs.json`).")
    diff = (f"The sample's metrics, sequential against the pool, differ by at most {same:.3g} mm "
            f"({len(both)} of the {len(sample)} jobs compared)." if same is not None else "")
    lines = [f"# Many jobs on the local pool (`python -m benchmarks jobs`; code {raw['code']})", "",
             f"`evaluate` jobs: {', '.join(WALKS)} x views {', '.join(VIEWS)} x seeds, "
             f"{args.noise:g} px, {args.frames} frames each; machine: {raw['machine'].get('cpus')} cores, {cpu}. "
             f"One compilation cache, filled first by {args.warm} untimed jobs ({raw['warm_s']:.0f} s).{stop}", "",
             table("Time per job (the sequential loop and pool-1 on the same sample of "
                   f"{len(sample)} jobs; the pool's over its first {n} finished)",
                   ["run", "jobs", "wall (s)", "per job (s)", "speed-up"],
                   [["sequential CLI calls", len(sample), fmt(seq["wall_s"]), fmt(seq_job), "1"],
                    ["pool, 1 worker", len(sample), fmt(one["wall_s"]), fmt(one_job), fmt(seq_job / one_job)],
                    [f"pool, {args.workers} workers", n, fmt(done[n - 1]), fmt(pool_job), fmt(seq_job / pool_job)]]),
             "",
             f"{diff} Of the {seq_job / pool_job:.2f}x, compiling and importing once per worker gives "
             f"{seq_job / one_job:.2f}x and the second worker {one_job / pool_job:.2f}x.", "",
             table(f"A worker's resident memory over the pool's {len(done)} jobs (MiB)",
                   ["worker", "jobs", "peak after 50", "peak at the end", "ratio", "after job 50", "after the last"],
                   [[m["worker"].split(":")[-1], m["jobs"], fmt(m["peak_rss_50_mb"]), fmt(m["peak_rss_end_mb"]),
                     fmt(m["ratio"]), fmt(m["rss_50_mb"]), fmt(m["rss_end_mb"])] for m in memory]),
             "", f"![memory](./{os.path.basename(args.figure)})", ""]
    return res, "\n".join(lines)


def _memory_only(args) -> int:
    jobs = grid(args.rss_jobs, args.frames, args.noise)
    with tempfile.TemporaryDirectory(prefix="gaitjax-jobs-") as tmp:
        pool = _pool(jobs, Path(tmp) / "pool", args.workers, str(Path(tmp) / "cache"))
    memory = _memory(pool["run"])
    from gaitjax._batch.worker import _cache_budget

    budget = _cache_budget()
    budget = "none" if budget is None else f"{budget:g}"
    cleared = {m["worker"]: max(r.get("caches_cleared", 0) for r in pool["run"].values() if r["worker"] == m["worker"])
               for m in memory}
    res = {"code": code_version(), "machine": machine(), "args": vars(args), "cache_budget_mb": budget,
           "pool": {k: v for k, v in pool.items() if k not in ("rows",)}, "memory": memory}
    with open(args.json, "w") as f:
        json.dump(res, f, indent=1)
    _figure(memory, args.figure)
    per_job = statistics.fmean(r["wall_s"] for r in pool["run"].values())
    text = "\n".join([f"# A batch worker's memory (`python -m benchmarks jobs --memory-only`; code {res['code']})", "",
                      f"{len(pool['run'])} `evaluate` jobs ({args.frames} frames, {args.noise:g} px) on {args.workers} "
                      f"workers, cache budget {budget} MiB, a compilation cache empty at the start; mean job wall "
                      f"{per_job:.1f} s (the machine was shared with other work meanwhile: not a speed figure).", "",
                      table("Resident memory (MiB)", ["worker", "jobs", "caches emptied", "peak after 50",
                                                      "peak at the end", "ratio", "after job 50", "after the last"],
                            [[m["worker"].split(":")[-1], m["jobs"], cleared[m["worker"]], fmt(m["peak_rss_50_mb"]),
                              fmt(m["peak_rss_end_mb"]), fmt(m["ratio"]), fmt(m["rss_50_mb"]), fmt(m["rss_end_mb"])]
                             for m in memory]),
                      "", f"![memory](./{os.path.basename(args.figure)})", ""])
    Path(args.markdown).write_text(text)
    print(text)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks jobs", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=200, help="the batch figure's jobs")
    p.add_argument("--rss-jobs", type=int, default=500, help="jobs of the pool's batch (>= --jobs; Ctrl-C "
                   "stops it, keeping what finished)")
    p.add_argument("--sample", type=int, default=20, help="jobs of the sequential loop and pool-1")
    p.add_argument("--warm", type=int, default=12, help="untimed jobs that fill the compilation cache first")
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--noise", type=float, default=5.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--memory-only", action="store_true",
                   help="only the pool's batch of --rss-jobs jobs and its workers' memory (no timing runs)")
    p.add_argument("--report", default=None, metavar="JOBS.json",
                   help="only write the tables and the figure again from this run's JSON (its 'raw')")
    p.add_argument("--json", default=os.path.join(ROOT, "benchmarks", "jobs.json"))
    p.add_argument("--markdown", default=os.path.join(ROOT, "benchmarks", "JOBS.md"))
    p.add_argument("--figure", default=os.path.join(ROOT, "benchmarks", "jobs_rss.png"))
    args = p.parse_args(argv)
    os.environ.pop("GAITJAX_NO_CACHE", None)
    if args.memory_only:
        return _memory_only(args)
    if args.report:
        raw = json.loads(Path(args.report).read_text())["raw"]
    else:
        jobs = grid(max(args.rss_jobs, args.jobs), args.frames, args.noise)
        step = max(1, args.jobs // args.sample)
        sample = jobs[:args.jobs][::step][:args.sample]
        raw = {"code": code_version(), "machine": machine(), "sample": [j.id for j in sample],
               "pool_jobs": len(jobs)}
        with tempfile.TemporaryDirectory(prefix="gaitjax-jobs-") as tmp:
            tmp = Path(tmp)
            cache = str(tmp / "cache")
            t = time.perf_counter()
            _pool(grid(args.warm, args.frames, args.noise), tmp / "warm", 1, cache)
            raw["warm_s"] = time.perf_counter() - t
            raw["sequential"] = _sequential(sample, tmp / "seq", cache)
            raw["pool_1"] = {k: v for k, v in _pool(sample, tmp / "one", 1, cache).items() if k != "rows"}
            raw["pool"] = _pool(jobs, tmp / "pool", args.workers, cache)
    res, text = report(raw, args)
    with open(args.json, "w") as f:
        json.dump(res, f, indent=1)
    _figure(res["memory"], args.figure)
    Path(args.markdown).write_text(text)
    print(text)
    return 0
