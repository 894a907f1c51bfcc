"""What a batch keeps in its output folder: the lock, one record a finished job, the summary.

``OUT/batch.lock``: the running batch's pid, host and start (``Lock``).  ``OUT/.batch/records/
<id>.json``: a finished job's record, written atomically by the batch when the job ends: a rerun
skips the jobs whose record has the same command line and whose folder ``OUT/jobs/<id>`` still
has the recorded checksum.  ``OUT/summary.csv`` and ``OUT/summary.json``: every job sorted by its
id, and the aggregates, written together and atomically (``write_summary``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import socket
import statistics
import time
from pathlib import Path

from .._errors import InputError
from .._report.output import write_atomic, write_outputs

#: Job states: finished with its files (``ok``), its command failed (``failed``, the error's
#: line), killed past ``--job-timeout`` (``timeout``) or past the memory limit (``memory``),
#: its worker died some other way (``killed``); ``pending``: not run (yet).
STATUSES = ("ok", "failed", "timeout", "memory", "killed", "pending")
#: Columns where more is better (their worst is the minimum); every other number's worst is its maximum.
HIGHER_IS_BETTER = ("label_accuracy", "limb_label_accuracy", "candidate_recall")


def checksum(folder: Path) -> str | None:
    """sha256 over the names and bytes of every file under ``folder`` (None if it is missing)."""
    folder = Path(folder)
    if not folder.is_dir():
        return None
    h = hashlib.sha256()
    for p in sorted(q for q in folder.rglob("*") if q.is_file()):
        h.update(p.relative_to(folder).as_posix().encode() + b"\0")
        with open(p, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        h.update(b"\0")
    return h.hexdigest()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Lock:
    """``OUT/batch.lock``, created exclusively; a lock left by a batch that died on this host (its
    pid gone) is taken over.  InputError naming the other batch's pid and host otherwise."""

    def __init__(self, out: Path):
        self.path = Path(out) / "batch.lock"
        self.held = False

    def __enter__(self):
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    other = json.loads(self.path.read_text())
                except (OSError, ValueError):
                    other = {}
                if other.get("host") == me["host"] and isinstance(other.get("pid"), int) and not _alive(other["pid"]):
                    self.path.unlink(missing_ok=True)        # its batch died: stale
                    continue
                raise InputError(f"{self.path.parent}: another batch is running on this folder (pid "
                                 f"{other.get('pid', '?')} on {other.get('host', '?')}, since "
                                 f"{other.get('started', '?')}); wait for it, or remove {self.path} if it has "
                                 "stopped") from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self.held = True
            return self
        raise InputError(f"{self.path}: cannot take the lock")

    def __exit__(self, *exc):
        if self.held:
            try:
                if json.loads(self.path.read_text()).get("pid") == os.getpid():
                    self.path.unlink()
            except (OSError, ValueError):
                pass
            self.held = False


class Records:
    """The finished jobs' records under ``OUT/.batch/records``."""

    def __init__(self, out: Path):
        self.dir = Path(out) / ".batch" / "records"
        self.dir.mkdir(parents=True, exist_ok=True)

    def load(self) -> dict[str, dict]:
        out = {}
        for p in self.dir.glob("*.json"):
            try:
                r = json.loads(p.read_text())
            except (OSError, ValueError):
                continue                      # never half-written (atomic), but a user may have edited one
            if isinstance(r, dict) and "id" in r:
                out[r["id"]] = r
        return out

    def put(self, record: dict) -> None:
        write_atomic(self.dir / f"{record['id']}.json", json.dumps(record, indent=1, sort_keys=True) + "\n")


def finished(record: dict | None, job, jobs_dir: Path, retry_failed: bool) -> bool:
    """Whether ``job`` needs no run: recorded with the same command line, and either ``ok`` with
    its folder's checksum unchanged, or failed (in any way) and ``retry_failed`` not asked."""
    if record is None or record.get("command") != job.line:
        return False
    if record.get("status") == "ok":
        return checksum(jobs_dir / job.id) == record.get("run", {}).get("checksum")
    return not retry_failed


def _numbers(rows: list[dict], columns) -> dict:
    """mean, median and worst of each numeric column over ``rows`` (no worst for the gait
    parameters, which are measured, not errors)."""
    agg = {}
    for c in columns:
        v = [r[c] for r in rows if isinstance(r.get(c), (int, float)) and not isinstance(r.get(c), bool)]
        if v:
            worst = None if c.startswith("gait.") else min(v) if c in HIGHER_IS_BETTER else max(v)
            agg[c] = {"mean": statistics.fmean(v), "median": statistics.median(v), "worst": worst, "n": len(v)}
    return agg


def summary(jobs, records: dict[str, dict]) -> dict:
    """The summary of ``jobs`` (sorted by id; a job without a record is ``pending``), its
    aggregates over the ``ok`` jobs, and the run's columns (timings, workers, checksums) apart."""
    rows, runs = [], []
    for job in sorted(jobs, key=lambda j: j.id):
        r = records.get(job.id) or {"status": "pending"}
        row = {"id": job.id, **dict(job.fields), "status": r["status"], "error": r.get("error", ""),
               **r.get("result", {}), "warnings": r.get("warnings"), "command": job.line}
        rows.append(row)
        runs.append({"id": job.id, **r.get("run", {})})
    ok = [r for r in rows if r["status"] == "ok"]
    fixed = {"id", "status", "error", "command"} | {k for j in jobs for k, _ in j.fields}
    numeric = sorted({k for r in ok for k, v in r.items() if k not in fixed and isinstance(v, (int, float))
                      and not isinstance(v, bool)})
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    return {"jobs": rows, "counts": counts, "aggregates": _numbers(ok, numeric),
            "run": {"jobs": runs, "aggregates": _numbers([x for x, r in zip(runs, rows) if r["status"] == "ok"],
                                                          ("wall_s", "peak_rss_mb", "rss_mb"))}}


def _csv(s: dict) -> str:
    """One row a job (the run's columns last, ``run_`` before their names), then the aggregates'
    rows (``id`` mean, median, worst)."""
    rows, run = s["jobs"], {r["id"]: r for r in s["run"]["jobs"]}
    cols = list(dict.fromkeys(["id", "status", "error"] + [k for r in rows for k in r if k != "command"] + ["command"]))
    run_cols = sorted({k for r in run.values() for k in r if k != "id"})
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols + [f"run_{k}" for k in run_cols])
    fmt = lambda v: "" if v is None else (repr(v) if isinstance(v, float) else str(v))  # noqa: E731
    for r in rows:
        w.writerow([fmt(r.get(c)) for c in cols] + [fmt(run[r["id"]].get(k)) for k in run_cols])
    for stat in ("mean", "median", "worst"):
        w.writerow([stat] + [fmt(s["aggregates"].get(c, {}).get(stat)) for c in cols[1:]]
                   + [fmt(s["run"]["aggregates"].get(k, {}).get(stat)) for k in run_cols])
    return buf.getvalue()


def write_summary(out: Path, s: dict, extra: dict | None = None) -> None:
    """``summary.csv`` and ``summary.json`` (and ``extra`` files) under ``out``, all or none."""
    files = {"summary.json": json.dumps(s, indent=1) + "\n", "summary.csv": _csv(s)}
    files.update(extra or {})
    write_outputs(Path(out), files)
