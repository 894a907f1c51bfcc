"""``gaitjax batch MANIFEST``: many ``reconstruct`` jobs on the local cores or a Dask cluster,
resumable; ``gaitjax batch DIR --recursive`` writes a manifest of the keypoints under DIR."""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

from .._batch.engines import DaskEngine, LocalEngine
from .._batch.manifest import COLUMNS, manifest_csv, read_manifest, scan
from .._batch.runner import default_workers, run_batch
from .._errors import InputError
from .._report.output import write_atomic
from ._common import int_at_least, nonneg_float, positive_float, print_json

_UNITS = {"": 2**-20, "b": 2**-20, "k": 1e3 / 2**20, "kb": 1e3 / 2**20, "kib": 1 / 1024, "m": 1e6 / 2**20,
          "mb": 1e6 / 2**20, "mib": 1.0, "g": 1e9 / 2**20, "gb": 1e9 / 2**20, "gib": 1024.0}


def memory_size(text: str) -> float:
    """``--memory-limit``: ``4GB``, ``3.5GiB``, ``800MB`` (or bytes) -> MiB."""
    m = re.fullmatch(r"\s*([0-9.]+)\s*([A-Za-z]*)\s*", text)
    if not m or m.group(2).lower() not in _UNITS:
        raise argparse.ArgumentTypeError(f"expected a size such as 4GB or 3.5GiB, got {text!r}")
    try:
        v = float(m.group(1)) * _UNITS[m.group(2).lower()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size such as 4GB or 3.5GiB, got {text!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive size, got {text!r}")
    return v


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown where there is one to show (not None, not False, not already in the help)."""

    def _get_help_string(self, action):
        if action.default in (None, False, "") or "default:" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


#: What ``batch --help`` and ``evaluate-many --help`` end with.
EPILOG = ("Exit status: 0 if every job finished ok, 1 if any failed (see summary.csv's status and error "
          "columns, and .batch/logs/<id>.log), 2 for a bad manifest or flag (nothing run), 130 on Ctrl-C "
          "(rerun the same command to go on).")


def add_engine_flags(p) -> None:
    """The flags of where and how the jobs run, shared by ``batch`` and ``evaluate-many``."""
    p.add_argument("--out", default=None, metavar="DIR",
                   help="the batch's folder: jobs/<id>/ (each job's output), summary.csv, summary.json; "
                   "the same command with the same --out goes on where an interrupted batch stopped")
    p.add_argument("--workers", type=int_at_least(1), default=None,
                   help="worker processes (default: the cores this process may use; --scheduler local: 2)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed scheduler (tcp://host:8786), or 'local' for a LocalCluster "
                   "of --workers single-threaded workers (pip install 'gaitjax[dask]')")
    p.add_argument("--job-timeout", type=positive_float, default=None, metavar="S",
                   help="a job running longer is stopped (its worker killed) and recorded as 'timeout'")
    p.add_argument("--memory-limit", type=memory_size, default=None, metavar="SIZE",
                   help="a worker whose resident memory passes this (4GB, 3.5GiB) is killed and its job recorded "
                   "as 'memory' (--scheduler local: each Dask worker's memory_limit; another scheduler: its "
                   "workers' own limits apply)")
    p.add_argument("--max-tasks-per-worker", type=int_at_least(1), default=None, metavar="N",
                   help="replace a worker process after N jobs (default: never; local pool only, a Dask "
                   "worker's is its --lifetime)")
    p.add_argument("--cache-budget", type=nonneg_float, default=512.0, metavar="MIB",
                   help="a worker empties its in-memory compiled programs when, after a job, its memory has grown "
                   "this much since its first job (they load again from the persistent cache); 0: never. Sets "
                   "GAITJAX_WORKER_CACHE_MB, which a remote Dask cluster's workers need in their own environment")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the jobs an earlier batch on --out recorded as failed, timed out or killed")
    p.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="the workers' persistent compilation cache (default: $GAITJAX_CACHE_DIR or the per-user "
                   "cache; on a cluster, a node-local disk)")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar or log on stderr")


def engine_from(args):
    """The engine the flags name."""
    os.environ["GAITJAX_WORKER_CACHE_MB"] = f"{args.cache_budget:g}"      # inherited by the workers started
    if args.scheduler is None:
        return LocalEngine(args.workers or default_workers(), args.max_tasks_per_worker, args.job_timeout,
                           args.memory_limit, args.cache_dir)
    if args.max_tasks_per_worker is not None:
        raise InputError("--max-tasks-per-worker: the local pool's; a Dask worker recycles with its own --lifetime")
    return DaskEngine(args.scheduler, args.workers or 2, args.job_timeout, args.memory_limit, args.cache_dir)


#: Up to this many jobs the table lists every job; past it, the jobs that did not finish ``ok``.
TABLE_ROWS = 40


def table(s: dict) -> list[str]:
    """The summary as a Markdown table: id, status, frames, wall time and the one-line error."""
    wall = {r["id"]: r.get("wall_s") for r in s["run"]["jobs"]}
    rows = s["jobs"] if len(s["jobs"]) <= TABLE_ROWS else [r for r in s["jobs"] if r["status"] != "ok"]
    out = ["| job | status | frames | wall s | error |", "|---|---|---|---|---|"]
    for r in rows:
        w = wall.get(r["id"])
        out.append(f"| {r['id']} | {r['status']} | {r.get('frames', '')} | "
                   f"{'' if w is None else f'{w:.1f}'} | {r.get('error', '')} |")
    if len(rows) < len(s["jobs"]):
        out.append(f"({len(s['jobs']) - len(rows)} ok jobs not listed; see summary.csv)")
    return out


def report(s: dict, args, lines=None) -> int:
    """Print the summary (``--json``) or its counts and ``lines`` (default: the jobs' table); the
    exit status: 0 if every job is ``ok``, else 1."""
    c = s["counts"]
    if args.json:
        print_json(s)
    else:
        for line in table(s) if lines is None else lines:
            print(line)
        print(f"{len(s['jobs'])} jobs: " + ", ".join(f"{k} {v}" for k, v in c.items() if v) +
              f"; wrote {args.out}/summary.csv, summary.json")
    return 0 if c["ok"] == len(s["jobs"]) else 1


def add_parser(sub) -> None:
    p = sub.add_parser(
        "batch",
        help="run many reconstruct jobs from a manifest (local cores or a Dask cluster), resumable",
        description="Run one 'gaitjax reconstruct' a row of MANIFEST (CSV or YAML; columns "
        f"{', '.join(COLUMNS)}; input, camera and fps required, and segments or height) on a local process "
        "pool or a Dask cluster, each into --out/jobs/<id>/, with summary.csv and summary.json (status, "
        "frames, errors, results, and their mean, median and worst). Every row is checked before any job "
        "starts. Run it again with the same --out and the finished jobs are not rerun. "
        "A failing job is recorded with its one-line error and the others go on; at the end a table of the "
        "jobs is printed. 'gaitjax batch DIR --recursive' writes a manifest of the keypoints under DIR "
        "instead, to edit. Example: gaitjax batch DIR --recursive --fps 30; gaitjax batch manifest.csv "
        "--out runs/ --workers 2.",
        epilog=EPILOG, formatter_class=HelpFormatter,
    )
    p.add_argument("manifest", metavar="MANIFEST", help="the manifest (.csv, .yaml), or a folder with --recursive")
    p.add_argument("--recursive", action="store_true",
                   help="MANIFEST is a folder: find the keypoint inputs under it and write a manifest (--write-"
                   "manifest) for you to edit, instead of running")
    p.add_argument("--write-manifest", default="manifest.csv", metavar="FILE",
                   help="with --recursive: the manifest written (never over an existing file)")
    p.add_argument("--fps", default=None, type=positive_float, help="fps of the rows that give none")
    p.add_argument("--height", default=None, type=positive_float,
                   help="height (m) of the rows that give neither segments nor height")
    add_engine_flags(p)
    p.set_defaults(func=run)


def _defaults(args) -> dict:
    return {k: f"{v:g}" for k, v in (("fps", args.fps), ("height", args.height)) if v is not None}


def _write_manifest(args) -> int:
    target = Path(args.write_manifest)
    if target.exists():
        raise InputError(f"--write-manifest {target}: exists; remove it or name another file")
    rows = scan(args.manifest, target.resolve().parent)
    if not rows:
        raise InputError(f"{args.manifest}: no keypoint folder or file found under it")
    for row in rows:
        row.update({k: v for k, v in _defaults(args).items() if not row.get(k)})
    write_atomic(target, manifest_csv(rows))
    missing = sorted({c for r in rows for c in ("camera", "fps") if not r[c]} |
                     ({"segments or height"} if any(not (r["segments"] or r["height"]) for r in rows) else set()))
    print(f"wrote {target}: {len(rows)} job(s)" + (f"; fill in {', '.join(missing)} where empty" if missing else "")
          + f", then: gaitjax batch {target} --out runs/")
    return 0


def run(args) -> int:
    if args.recursive:
        if not os.path.isdir(args.manifest):
            raise InputError(f"{args.manifest}: --recursive takes a folder")
        return _write_manifest(args)
    if os.path.isdir(args.manifest):
        raise InputError(f"{args.manifest}: a folder; give a manifest file, or --recursive to write one from it")
    if args.out is None:
        raise InputError("--out: the batch's folder is required (the same --out resumes a batch)")
    jobs = read_manifest(args.manifest, _defaults(args))
    engine = engine_from(args)
    if not args.quiet:
        print(f"{len(jobs)} job(s) from {args.manifest} on {engine.name} "
              f"({getattr(engine, 'workers', '?')} workers); --out {args.out}", file=sys.stderr)
    return report(run_batch(jobs, args.out, engine, args.retry_failed, args.quiet), args)
