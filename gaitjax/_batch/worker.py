"""A job in a worker process: the command's ``run(args)`` on its parsed flags, in-process, as
``gaitjax <command> ... --out OUT/jobs/<id>`` would run it; and the record the batch keeps.

The worker (a process of the local pool, or of a Dask cluster) is set up once
(``setup_worker``): the persistent compilation cache, one BLAS/OpenMP thread (as Dask's nanny
sets), no progress bars, figures without a display.  Programs compiled for one job stay in the
worker for the next ones of the same shapes; after each job the garbage is collected and the
heap's free pages go back to the system (``_memory.release``); past ``CACHE_BUDGET_MB`` of growth JAX's
in-memory program caches are emptied (``bound_caches``).
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import io
import json
import os
import resource
import shutil
import signal
import socket
import threading
import time
import traceback
from pathlib import Path

from .._errors import GaitjaxError
from .._report.output import write_atomic
from .job import Job, parse
from .state import checksum

#: Environment every worker runs with (Dask's nanny sets the first four in its workers too).
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MALLOC_TRIM_THRESHOLD_": "65536", "TQDM_DISABLE": "1", "MPLBACKEND": "Agg"}

#: What the summary shows of a job's ``result.json``: column -> paths tried in turn (the
#: refined answer's metrics, else the discrete path's under ``--no-refine``).
#: ``label_accuracy`` is strict (a frame counts only if its whole candidate is the best one);
#: ``limb_label_accuracy`` is the mean over the four limbs of each limb's share (``_metrics``).
COLUMNS = {
    "evaluate": {
        "frames": ("frames",), "rootrel_mpjpe_mm": ("refined.rootrel_mpjpe_mm", "discrete.rootrel_mpjpe_mm"),
        "pa_mpjpe_mm": ("refined.pa_mpjpe_mm", "discrete.pa_mpjpe_mm"),
        "mpjpe_mm": ("refined.mpjpe_mm", "discrete.mpjpe_mm"),
        "root_error_mm": ("refined.root_error_mm", "discrete.root_error_mm"),
        "gross_error_rate": ("refined.gross_error_rate", "discrete.gross_error_rate"),
        "discrete_mpjpe_mm": ("discrete.mpjpe_mm",), "limb_label_accuracy": ("limb_label_accuracy",),
        "label_accuracy": ("label_accuracy",), "candidate_recall": ("candidate_recall",), "cost": ("exact.cost",),
    },
    "reconstruct": {
        "frames": ("frames",), "cost": ("cost",), "pixel_sigma_px": ("pixel_sigma_px",),
        "head_pose_rms_px": ("head_pose_rms_px",), "reprojection_rms_px": ("refine.reprojection_rms_px",),
        "unreliable_frames": ("refine.unreliable_frames",), "segments": ("segments",),
    },
}
_STATE = {"ready": False, "jobs": 0, "base_mb": None, "cleared": 0}

#: A worker empties JAX's in-memory caches of compiled programs when, after a job, its resident
#: memory is more than this (MiB) above what it was after its first job (``bound_caches``).
CACHE_BUDGET_MB = 512.0


def setup_worker(cache_dir: str | None, ignore_sigint: bool = False) -> None:
    """Once per worker process: the environment, the persistent compilation cache (``cache_dir``,
    else the command line's per-user one), and SIGINT ignored (the local pool's workers: the
    batch stops them itself on Ctrl-C)."""
    if ignore_sigint and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if _STATE["ready"]:
        return
    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)
    from ..cli._cache import enable_compilation_cache

    enable_compilation_cache(cache_dir)
    _STATE["ready"] = True


def bound_caches(budget_mb: float | None = CACHE_BUDGET_MB) -> bool:
    """Keep a long-lived worker's memory from creeping: every job of a new shape (frames, candidates,
    group states) leaves its traced and compiled programs in JAX's caches, about 20 MiB a 60-frame
    job, without bound (``benchmarks/JOBS.md``).  After a job, once the resident memory is more
    than ``budget_mb`` above its level after the worker's first job, ``jax.clear_caches()`` drops
    them all; the next jobs trace again and load their programs from the persistent compilation
    cache.  Returns whether it cleared.  ``budget_mb`` None: never."""
    now, _ = rss_mb()
    if _STATE["base_mb"] is None:
        _STATE["base_mb"] = now
        return False
    if budget_mb is None or now - _STATE["base_mb"] <= budget_mb:
        return False
    import jax

    from .._memory import release

    jax.clear_caches()
    gc.collect()
    release(force=True)
    _STATE["cleared"] += 1
    return True


def _get(result: dict, path: str):
    v = result
    for key in path.split("."):
        if not isinstance(v, dict) or key not in v:
            return None
        v = v[key]
    return v


def _gait(gait: dict) -> dict:
    """The gait report's numbers for the summary: ``gait.steps`` (steps included), each parameter's
    mean over them (``gait.<parameter>``, ``_gait.parameters.DEFINITIONS``, units in its name) and the
    symmetry indices (``gait.symmetry.<parameter>``, %)."""
    params = gait.get("parameters")
    if not isinstance(params, dict):
        return {}
    out = {"gait.steps": max((v.get("n", 0) for v in params.values() if isinstance(v, dict) and "n" in v), default=0)}
    for key, v in params.items():
        if key == "symmetry_index_pct" and isinstance(v, dict):
            out.update({f"gait.symmetry.{k}": x for k, x in v.items() if isinstance(x, (int, float))})
        elif isinstance(v, dict) and isinstance(v.get("mean"), (int, float)):
            out[f"gait.{key}"] = v["mean"]
    return out


def extract(command: str, result: dict) -> dict:
    """The summary's columns of one job's ``result.json``: the command's metrics (lists as their
    length, per-limb dicts as their mean) and the gait report's parameters (``_gait``)."""
    out = {}
    for col, paths in COLUMNS.get(command, {"frames": ("frames",)}).items():
        for p in paths:
            v = _get(result, p)
            if isinstance(v, dict):
                nums = [x for x in v.values() if isinstance(x, (int, float)) and not isinstance(x, bool)]
                v = sum(nums) / len(nums) if nums else None
            if v is not None:
                out[col] = len(v) if isinstance(v, list) else v
                break
    if isinstance(result.get("gait"), dict):
        out.update(_gait(result["gait"]))
    return out


def rss_mb() -> tuple[float, float]:
    """This process's resident size now and its peak (MiB; Linux's /proc, else getrusage)."""
    now = peak = 0.0
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    now = int(line.split()[1]) / 1024
                elif line.startswith("VmHWM:"):
                    peak = int(line.split()[1]) / 1024
    except OSError:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return round(now, 1), round(peak, 1)


def _cache_budget() -> float | None:
    """``$GAITJAX_WORKER_CACHE_MB`` (the batch's ``--cache-budget``; ``0``: never clear), else
    ``CACHE_BUDGET_MB``."""
    v = os.environ.get("GAITJAX_WORKER_CACHE_MB")
    if v is None:
        return CACHE_BUDGET_MB
    return float(v) or None


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    if isinstance(exc, GaitjaxError):
        return text[0] if text else type(exc).__name__
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _call(job: Job, out: Path) -> None:
    """Run the job's command into ``out`` (its exceptions pass)."""
    argv = [*job.argv, "--out", os.fspath(out)]
    if ":" in job.command:                       # "module:function" (tests)
        mod, name = job.command.split(":")
        getattr(importlib.import_module(mod), name)(argv, out)
        return
    args = parse(job.command, argv)
    code = int(args.func(args) or 0)
    if code:
        raise GaitjaxError(f"gaitjax {job.command} exited with status {code}")


def _marker(running: Path, job: Job) -> Path:
    """``running/<id>.json``: this job's worker (pid, host, Dask address) and start, for the
    batch's watch of ``--job-timeout`` and ``--memory-limit``."""
    address = None
    try:
        from distributed import get_worker

        address = get_worker().address
    except (ImportError, ValueError):
        pass
    path = running / f"{job.id}.json"
    tmp = running / f".{job.id}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "address": address,
                               "started": time.time()}))
    os.replace(tmp, path)
    return path


def run_job(job: Job, out_root: str, cache_dir: str | None = None, ignore_sigint: bool = False) -> dict:
    """Run ``job`` into ``out_root/jobs/<id>`` (an earlier, unrecorded attempt's folder removed
    first) and return its record: ``status`` ``ok`` or ``failed`` with the error's one line,
    ``result`` (the summary's columns), ``warnings`` and ``run`` (wall time, worker, memory,
    checksum; what differs from run to run).  The job's stderr goes to ``.batch/logs/<id>.log``."""
    setup_worker(cache_dir, ignore_sigint)
    root = Path(out_root)
    out, running, logs = root / "jobs" / job.id, root / ".batch" / "running", root / ".batch" / "logs"
    for d in (running, logs):
        d.mkdir(parents=True, exist_ok=True)
    marker = _marker(running, job)
    started, t0 = time.time(), time.perf_counter()
    err = io.StringIO()
    status, error = "ok", ""
    try:
        if out.exists():
            shutil.rmtree(out)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            _call(job, out)
    except (Exception, SystemExit) as exc:       # the job fails, the batch goes on
        status, error = "failed", _one_line(exc)
        if not isinstance(exc, (GaitjaxError, SystemExit)):
            err.write(traceback.format_exc())
    finally:
        wall = time.perf_counter() - t0
        marker.unlink(missing_ok=True)
    _STATE["jobs"] += 1
    result = {}
    if status == "ok":
        try:
            result = extract(job.command, json.loads((out / "result.json").read_text()))
        except (OSError, ValueError):
            status, error = "failed", f"{out}/result.json: missing or not JSON after the job"
    log = err.getvalue()
    if log:
        write_atomic(logs / f"{job.id}.log", log)
    gc.collect()
    from .._memory import release

    release(force=True)
    bound_caches(_cache_budget())
    now, peak = rss_mb()
    return {"id": job.id, "command": job.line, "status": status, "error": error, "result": result,
            "warnings": sum(line.startswith("warning:") for line in log.splitlines()),
            "run": {"wall_s": round(wall, 3), "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started)),
                    "worker": f"{socket.gethostname()}:{os.getpid()}", "job_in_worker": _STATE["jobs"],
                    "rss_mb": now, "peak_rss_mb": peak, "caches_cleared": _STATE["cleared"], "checksum": checksum(out) if status == "ok" else None}}
