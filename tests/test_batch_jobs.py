"""``gaitjax batch`` (issue 39): a batch's job gives what ``reconstruct`` gives alone; an
interrupted batch goes on without redoing its finished jobs; a broken trial is recorded with
its one-line error while the others finish; a bad manifest is one InputError naming its row;
a second batch on the same folder is refused; Dask's LocalCluster gives the local pool's summary.

Three 4-frame synthetic trials (two good, one with a truncated keypoint file), ``--no-refine
--traits fixed``, one worker, and a compilation cache shared by the batch's runs: the first
worker compiles, the later ones load.  The workers run in x64, as this process does
(``JAX_ENABLE_X64`` in their environment), so their numbers can be compared exactly.
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from gaitjax import InputError, Observations, synthetic_walk
from gaitjax._batch.engines import LocalEngine
from gaitjax._batch.manifest import read_manifest
from gaitjax._batch.runner import run_batch
from gaitjax._batch.state import Lock, Records, finished
from gaitjax.cli import main
from gaitjax.cli.evaluate import export_files
from _extras import extra

FRAMES = 4
FLAGS = "--no-refine --traits fixed"
HEADER = "id,input,camera,segments,head-model,fps,flags\n"


def _trial(folder, seed):
    """evaluate's OpenPose export (keypoints/, camera.json, segments.json, head_model.json) of a
    synthetic walk with 1 px of noise (the same view: the same programs for every trial)."""
    seq = synthetic_walk("front-right", frames=FRAMES, noise_px=1.0, seed=seed)
    head = seq.head2d.copy()
    head[:, 0] = seq.joints2d[:, 0]                                  # OpenPose has one neck point
    for name, text in export_files(seq, Observations(seq.joints2d, head, seq.fps)).items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)


def _row(jid, trial):
    return f"{jid},{trial}/keypoints,{trial}/camera.json,{trial}/segments.json,{trial}/head_model.json,30,{FLAGS}\n"


class _Interrupting:
    """The local pool, with Ctrl-C arriving once the jobs before ``stop_at`` have finished."""

    name = "local"

    def __init__(self, inner, stop_at):
        self.inner, self.stop_at = inner, stop_at

    def run(self, jobs, out, on_done):
        self.inner.run([j for j in jobs[:[j.id for j in jobs].index(self.stop_at)]], out, on_done)
        raise KeyboardInterrupt

    def stop(self):
        self.inner.stop()


def _snapshot(out):
    """Each record's bytes, each job folder's files' mtimes, and summary.json."""
    records = {p.stem: p.read_bytes() for p in (out / ".batch" / "records").glob("*.json")}
    mtimes = {p.relative_to(out).as_posix(): p.stat().st_mtime_ns for p in (out / "jobs").rglob("*") if p.is_file()}
    return records, mtimes, json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    """trial0, trial1 and broken (trial0 with its third keypoint file truncated) and their manifest."""
    tmp = tmp_path_factory.mktemp("batch")
    _trial(tmp / "trial0", 0)
    _trial(tmp / "trial1", 1)
    shutil.copytree(tmp / "trial0", tmp / "broken")
    bad_file = sorted((tmp / "broken" / "keypoints").iterdir())[2]
    bad_file.write_text(bad_file.read_text()[:40])                   # truncated mid-write
    manifest = tmp / "manifest.csv"
    manifest.write_text(HEADER + _row("t0", "trial0") + _row("t1", "trial1") + _row("bad", "broken"))
    return {"tmp": tmp, "manifest": manifest, "jobs": read_manifest(manifest), "bad_file": bad_file}


@pytest.fixture(scope="module")
def batch(trials):
    """A batch of the trials interrupted after two jobs (t0, t1), then the same batch run again from
    the command line (bad fails); what each left."""
    tmp, manifest, bad_file = trials["tmp"], trials["manifest"], trials["bad_file"]
    out, cache = tmp / "out", tmp / "cache"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JAX_ENABLE_X64", "1")
        mp.setenv("JAX_NUMPY_RANK_PROMOTION", "raise")
        jobs = read_manifest(manifest)
        with pytest.raises(KeyboardInterrupt):
            run_batch(jobs, out, _Interrupting(LocalEngine(1, cache_dir=os.fspath(cache)), "bad"), quiet=True)
        first = _snapshot(out)
        code = main(["batch", str(manifest), "--out", str(out), "--workers", "1", "--cache-dir", str(cache),
                     "--quiet"])
    return {"tmp": tmp, "manifest": manifest, "out": out, "cache": cache, "jobs": jobs, "bad_file": bad_file,
            "first": first, "second": _snapshot(out), "code": code}


def test_interrupted_batch_goes_on_without_redoing_finished_jobs(batch):
    records, mtimes, summary = batch["first"]
    assert set(records) == {"t0", "t1"}
    assert summary["counts"] == {"ok": 2, "failed": 0, "timeout": 0, "memory": 0, "killed": 0, "pending": 1}
    assert [r["id"] for r in summary["jobs"]] == ["bad", "t0", "t1"]          # by id, whatever the order run
    assert json.loads(records["t1"])["run"]["job_in_worker"] == 2             # one worker, both jobs
    records2, mtimes2, summary2 = batch["second"]
    assert records2["t0"] == records["t0"] and records2["t1"] == records["t1"]  # neither run again
    assert mtimes and all(mtimes2[k] == v for k, v in mtimes.items())        # their files untouched
    assert summary2["counts"]["ok"] == 2 and summary2["counts"]["failed"] == 1 and summary2["counts"]["pending"] == 0
    assert json.loads(records2["bad"])["run"]["job_in_worker"] == 1           # bad ran in the new batch
    assert not (batch["out"] / "batch.lock").exists()


def test_batch_job_equals_reconstruct_alone(batch):
    job = next(j for j in batch["jobs"] if j.id == "t1")
    ref = batch["tmp"] / "alone"
    env = dict(os.environ, JAX_ENABLE_X64="1", JAX_NUMPY_RANK_PROMOTION="raise",
               GAITJAX_CACHE_DIR=str(batch["cache"]))                # the batch's compiled programs: no compiling
    proc = subprocess.run([sys.executable, "-m", "gaitjax.cli", job.command, *job.argv, "--out", str(ref),
                           "--quiet"], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    got = batch["out"] / "jobs" / "t1"
    with np.load(ref / "joints3d.npz") as a, np.load(got / "joints3d.npz") as b:     # closed: no ResourceWarning
        assert set(a.files) == set(b.files) and "joints3d" in a.files
        for k in a.files:
            assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
    ra, rb = (json.loads((d / "result.json").read_text()) for d in (ref, got))
    assert ra["cost"] == rb["cost"] and ra["path"] == rb["path"] and ra["labels"] == rb["labels"]
    row = next(r for r in batch["second"][2]["jobs"] if r["id"] == "t1")
    assert row["status"] == "ok" and row["frames"] == FRAMES and row["cost"] == ra["cost"]


def test_broken_trial_is_recorded_with_its_error_and_the_others_finish(batch):
    assert batch["code"] == 1                                        # not every job ok
    summary = batch["second"][2]
    status = {r["id"]: r["status"] for r in summary["jobs"]}
    assert status == {"t0": "ok", "t1": "ok", "bad": "failed"}
    error = next(r["error"] for r in summary["jobs"] if r["id"] == "bad")
    assert "\n" not in error and batch["bad_file"].name in error
    assert not (batch["out"] / "jobs" / "bad" / "result.json").exists()
    csv = (batch["out"] / "summary.csv").read_text()
    assert error in csv
    assert summary["aggregates"]["frames"]["n"] == 2                 # aggregates over the ok jobs only


def test_a_changed_output_folder_is_run_again(batch, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(batch["out"], out)
    records = Records(out).load()
    t0 = next(j for j in batch["jobs"] if j.id == "t0")
    assert finished(records["t0"], t0, out / "jobs", retry_failed=False)
    (out / "jobs" / "t0" / "joints3d.csv").write_text("edited\n")
    assert not finished(records["t0"], t0, out / "jobs", retry_failed=False)
    bad = next(j for j in batch["jobs"] if j.id == "bad")
    assert finished(records["bad"], bad, out / "jobs", retry_failed=False)
    assert not finished(records["bad"], bad, out / "jobs", retry_failed=True)


@pytest.mark.parametrize("rows, message", [
    ("id,input,camera,fps\nx,trial0/keypoints,trial0/camera.json,30\n", ": no column 'segments' or 'height'"),
    (HEADER + "a,trial0/keypoints,trial0/camera.json,trial0/segments.json,,30,\n"
     "b,trial9/keypoints,trial0/camera.json,trial0/segments.json,,30,\n",
     " line 3: input trial9/keypoints: no such file or folder"),
    (HEADER + "a,trial0/keypoints,trial0/camera.json,trial0/segments.json,,30,--k zero\n",
     " line 2: argument --k: expected an integer, got 'zero'"),
    (HEADER + "a,trial0/keypoints,trial0/camera.json,trial0/segments.json,,30,--out elsewhere\n",
     " line 2: flags: --out is the batch's"),
])
def test_bad_manifest_is_one_input_error_naming_the_row(trials, tmp_path, capsys, rows, message):
    bad = trials["tmp"] / f"bad-{tmp_path.name}.csv"                 # beside the trials: its paths resolve
    bad.write_text(rows)
    with pytest.raises(InputError) as exc:
        read_manifest(bad)
    assert str(exc.value) == f"{bad}{message}" or str(exc.value).startswith(f"{bad}{message}")
    out = tmp_path / "out"
    assert main(["batch", str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{bad}{message}" in err[0]
    assert not out.exists()                                          # checked before any job starts


def test_a_second_batch_on_the_same_folder_is_refused(trials, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with Lock(out):
        with pytest.raises(InputError, match=rf"{out}: another batch is running on this folder \(pid {os.getpid()}"):
            run_batch(trials["jobs"], out, LocalEngine(1), quiet=True)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (out / "batch.lock").write_text(json.dumps({"pid": int(dead.stdout), "host": os.uname().nodename}))
    with Lock(out) as lock:                                          # a dead batch's lock is taken over
        assert lock.held and json.loads((out / "batch.lock").read_text())["pid"] == os.getpid()
    assert not (out / "batch.lock").exists()


def test_dask_local_cluster_gives_the_local_pools_summary(batch, tmp_path):
    extra("distributed")
    manifest = batch["tmp"] / "dask.csv"                             # t0 and bad: one compiled job, one failure
    manifest.write_text(HEADER + _row("t0", "trial0") + _row("bad", "broken"))
    out = tmp_path / "dask"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JAX_ENABLE_X64", "1")
        mp.setenv("JAX_NUMPY_RANK_PROMOTION", "raise")
        code = main(["batch", str(manifest), "--out", str(out), "--scheduler", "local", "--workers", "1",
                     "--cache-dir", str(batch["cache"]), "--quiet"])
    assert code == 1
    dask = json.loads((out / "summary.json").read_text())
    local = [r for r in batch["second"][2]["jobs"] if r["id"] in ("t0", "bad")]
    assert dask["jobs"] == local and dask["counts"]["ok"] == dask["counts"]["failed"] == 1
    for jid in ("t0",):
        with np.load(out / "jobs" / jid / "joints3d.npz") as a, np.load(batch["out"] / "jobs" / jid / "joints3d.npz") as b:
            assert np.array_equal(a["joints3d"], b["joints3d"])


def test_recursive_writes_a_manifest_that_reads_back_with_each_trials_side_files(trials, tmp_path, capsys):
    target = tmp_path / "found.csv"
    assert main(["batch", str(trials["tmp"]), "--recursive", "--write-manifest", str(target), "--fps", "30"]) == 0
    capsys.readouterr()
    jobs = read_manifest(target)
    assert [j.id for j in jobs] == ["0001-broken-keypoints", "0002-trial0-keypoints", "0003-trial1-keypoints"]
    for job, trial in zip(jobs, ("broken", "trial0", "trial1")):
        d = trials["tmp"] / trial
        for flag, value in (("--camera", d / "camera.json"), ("--segments", d / "segments.json"),
                            ("--head-model", d / "head_model.json"), ("--fps", "30")):
            assert job.argv[job.argv.index(flag) + 1] == str(value)
    assert main(["batch", str(trials["tmp"]), "--recursive", "--write-manifest", str(target)]) == 2  # not over it


def test_evaluate_many_grid_and_its_reserved_flags(tmp_path):
    from gaitjax.cli import build_parser
    from gaitjax.cli.evaluate_many import grid

    bvh = tmp_path / "walk.bvh"
    bvh.write_text("HIERARCHY\n")                                    # the grid only checks that it exists
    parse = build_parser().parse_args
    jobs = grid(parse(["evaluate-many", str(bvh), "--views", "front", "side", "--seeds", "0:2", "--out", "x"]))
    assert [j.id for j in jobs] == ["walk-front-n0-s0", "walk-front-n0-s1", "walk-side-n0-s0", "walk-side-n0-s1"]
    assert jobs[3].argv[:7] == (str(bvh), "--view", "side", "--noise-px", "0", "--seed", "1")
    with pytest.raises(InputError, match="--flags: --seed is the grid's"):
        grid(parse(["evaluate-many", str(bvh), "--flags=--seed 3", "--out", "x"]))
