"""The batch's limits (issue 39): a job past ``--job-timeout`` is killed and recorded ``timeout``,
one whose worker passes ``--memory-limit`` is killed and recorded ``memory``; the jobs that shared
the killed pool run again and finish; ``--max-tasks-per-worker`` recycles the workers.

The jobs are the small functions of ``tests/_batch_jobs_helpers.py`` (sleep, hold memory, end at
once), run in the batch's real worker processes (the local pool, and a Dask LocalCluster)."""

import json
import os
from pathlib import Path

import pytest

from gaitjax._batch.engines import DaskEngine, LocalEngine
from gaitjax._batch.job import Job
from gaitjax._batch.runner import run_batch
from _extras import extra

HELPERS = "_batch_jobs_helpers"


def _job(jid, name, *argv):
    return Job(jid, f"{HELPERS}:{name}", tuple(str(a) for a in argv))


@pytest.fixture
def workers_see_tests(monkeypatch):
    """The helpers importable in spawned workers (they inherit the environment)."""
    here = str(Path(__file__).parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p))
    monkeypatch.syspath_prepend(here)


def _status(summary):
    return {r["id"]: (r["status"], r["error"]) for r in summary["jobs"]}


def test_a_job_past_the_timeout_is_killed_and_the_others_finish(workers_see_tests, tmp_path):
    jobs = [_job("a-slow", "sleepy", 120), _job("b-quick", "quick"), _job("c-quick", "quick")]
    s = run_batch(jobs, tmp_path / "out", LocalEngine(1, timeout=4.0), quiet=True)
    status = _status(s)
    assert status["a-slow"] == ("timeout", "ran past --job-timeout 4 s")
    assert status["b-quick"][0] == status["c-quick"][0] == "ok"
    assert not (tmp_path / "out" / "jobs" / "a-slow" / "result.json").exists()
    assert s["counts"]["timeout"] == 1 and s["counts"]["ok"] == 2
    assert not list((tmp_path / "out" / ".batch" / "running").iterdir())   # no marker left behind
    # a rerun runs the recorded timeout again only when asked (it is a failure)
    again = run_batch(jobs, tmp_path / "out", LocalEngine(1, timeout=4.0), quiet=True)
    assert _status(again) == status


def test_a_worker_past_the_memory_limit_is_killed_and_recorded(workers_see_tests, tmp_path):
    jobs = [_job("hog", "hog", 1200, 60), _job("quick", "quick")]
    s = run_batch(jobs, tmp_path / "out", LocalEngine(2, memory_mb=900.0), quiet=True)
    status = _status(s)
    assert status["hog"][0] == "memory"
    assert "passed --memory-limit 900 MiB" in status["hog"][1]
    assert status["quick"][0] == "ok"


def test_workers_are_recycled_after_max_tasks(workers_see_tests, tmp_path):
    jobs = [_job(f"q{i}", "quick") for i in range(4)]
    s = run_batch(jobs, tmp_path / "out", LocalEngine(1, max_tasks=2), quiet=True)
    assert s["counts"]["ok"] == 4
    pids = [json.loads((tmp_path / "out" / "jobs" / j.id / "result.json").read_text())["pid"] for j in jobs]
    runs = {r["id"]: r["job_in_worker"] for r in s["run"]["jobs"]}
    assert sorted(runs.values()) == [1, 1, 2, 2]                      # each worker ran two, then left
    assert len(set(pids)) == 2


def test_dask_restarts_the_worker_of_a_job_past_the_timeout(workers_see_tests, tmp_path):
    extra("distributed")
    jobs = [_job("a-slow", "sleepy", 120), _job("b-quick", "quick")]
    s = run_batch(jobs, tmp_path / "out", DaskEngine("local", workers=1, timeout=4.0), quiet=True)
    status = _status(s)
    assert status["a-slow"] == ("timeout", "ran past --job-timeout 4 s")
    assert status["b-quick"][0] == "ok"


def test_the_summary_has_the_gait_parameters_and_the_limb_label_accuracy():
    """A reconstruction's gait section gives one summary column a parameter (its mean over the
    included steps) and the symmetry indices; evaluate's per-limb label accuracy its mean."""
    import numpy as np

    from gaitjax import synthetic_walk
    from gaitjax._batch.state import summary
    from gaitjax._batch.worker import extract
    from gaitjax._export.outputs import gait_outputs
    from gaitjax._gait.parameters import DEFINITIONS

    seq = synthetic_walk("side", frames=120, fps=30.0)
    section, _, _ = gait_outputs(seq.joints3d, seq.fps)
    params = section["parameters"]
    assert params["cadence_steps_min"]["n"] >= 2                      # steps found: the test means something
    cols = extract("reconstruct", {"frames": 120, "gait": section})
    for key in DEFINITIONS:
        if params[key]["mean"] is not None:
            assert cols[f"gait.{key}"] == params[key]["mean"]
    assert cols["gait.steps"] == params["cadence_steps_min"]["n"]
    assert any(k.startswith("gait.symmetry.") for k in cols)
    assert not any(isinstance(v, (dict, list)) for v in cols.values())
    ev = extract("evaluate", {"frames": 60, "label_accuracy": 0.0,
                              "limb_label_accuracy": {"RA": 1.0, "LA": 0.5, "RL": 1.0, "LL": 0.5}})
    assert ev["limb_label_accuracy"] == 0.75 and ev["label_accuracy"] == 0.0
    jobs = [Job(f"j{i}", "reconstruct", ()) for i in range(2)]
    recs = {"j0": {"status": "ok", "result": cols}, "j1": {"status": "ok", "result": dict(cols, **{
        "gait.cadence_steps_min": cols["gait.cadence_steps_min"] + 10})}}
    agg = summary(jobs, recs)["aggregates"]["gait.cadence_steps_min"]
    assert np.isclose(agg["mean"], cols["gait.cadence_steps_min"] + 5) and agg["worst"] is None


def test_a_worker_past_its_cache_budget_empties_the_program_caches(monkeypatch):
    """``bound_caches``: the first job sets the base; past the budget above it JAX's caches are
    emptied (``jax.clear_caches``, stubbed here so the other tests keep their programs)."""
    import jax

    from gaitjax._batch import worker

    calls = []
    monkeypatch.setattr(jax, "clear_caches", lambda: calls.append(1))
    monkeypatch.setitem(worker._STATE, "base_mb", None)
    monkeypatch.setitem(worker._STATE, "cleared", 0)
    assert not worker.bound_caches(0.0) and worker._STATE["base_mb"] > 0    # the first job: the base
    now = worker.rss_mb()[0]
    monkeypatch.setitem(worker._STATE, "base_mb", now - 100.0)              # grown 100 MiB since
    assert not worker.bound_caches(200.0) and not calls                      # within the budget
    assert not worker.bound_caches(None) and not calls                       # 0 on the command line: never
    assert worker.bound_caches(50.0) and calls == [1] and worker._STATE["cleared"] == 1
    monkeypatch.setenv("GAITJAX_WORKER_CACHE_MB", "0")
    assert worker._cache_budget() is None
    monkeypatch.setenv("GAITJAX_WORKER_CACHE_MB", "256")
    assert worker._cache_budget() == 256.0
