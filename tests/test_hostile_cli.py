"""Hostile input, interrupts, determinism and load, through the command line (issue 15).

Every command runs as a subprocess (``python -m gaitjax.cli``, the tree under test on
PYTHONPATH), as a user runs it. The contract each error row checks:

- exit status 2, nothing on stdout, no ``Traceback`` on stderr;
- stderr, split into lines at ``\\n`` and ``\\r`` (tqdm redraws with ``\\r``), has exactly one
  line that starts with ``gaitjax``: the error, naming the file, frame or field, and it is the
  last non-empty line (with ``--quiet``, the only one; without it, progress lines may precede it);
- the output folder holds exactly what it held before (an earlier good result: the same names,
  bytes, modes and modification times), so no partial file and no temporary file;
- the subprocesses' private TMPDIR is left empty.

An interrupted ``reconstruct`` (SIGINT, SIGTERM, SIGHUP) exits with 128 + the signal's number
(130, 143, 129), with one line ``gaitjax: interrupted by SIG...`` and no traceback, and leaves
``--out`` as it was.

``GAITJAX_HOSTILE_LONG=1`` runs the long profile: 200 load runs (on 8 inputs, 4 at a time)
instead of 5 (on one input, 3 at a time) and 15 interrupts instead of 5;
``GAITJAX_HOSTILE_RUNS=N`` sets the number of load runs.

The runs share a private XLA compilation cache (``GAITJAX_CACHE_DIR`` under the session's tmp
folder) instead of ``GAITJAX_NO_CACHE=1``: the user's cache is not touched either, and a run
takes about 10 s of CPU instead of 25 s of compilation. The default profile is about 140 s of
CPU (6.5 min of wall time on one core of a machine at load average 5).
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import gaitjax
from _npz import npz_arrays
from gaitjax._data.model_json import camera_json, head_model_json, segments_json
from gaitjax._data.openpose import openpose_frames
from gaitjax._data.walker import synthetic_walk
from gaitjax._model.body import SEGMENT_NAMES


LONG = os.environ.get("GAITJAX_HOSTILE_LONG") == "1"
#: The signals the interrupt tests send.  A shell that starts a job in the background (``&``,
#: ``nohup``) sets SIGINT (and SIGHUP) to be ignored, and the CLI rightly keeps an ignored
#: signal ignored; so the tests give these signals their default disposition themselves.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@pytest.fixture(autouse=True)
def _python_default_signals():
    """Python's own defaults for ``SIGNALS`` during each test (KeyboardInterrupt for SIGINT),
    whatever this process inherited; restored afterwards.  A subprocess inherits them: exec
    keeps SIG_DFL and resets a handler to SIG_DFL, where an ignored signal would stay ignored
    (a ``preexec_fn`` instead would make subprocess fork a multithreaded JAX process)."""
    old = {s: signal.getsignal(s) for s in SIGNALS}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for s in SIGNALS[1:]:
        signal.signal(s, signal.SIG_DFL)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, signal.SIG_DFL if h is None else h)
DATA = Path(__file__).parent / "data"
CMU = DATA / "07_03_short.bvh"
#: The folder that holds the gaitjax package under test (a checkout or site-packages).
TREE = Path(gaitjax.__file__).resolve().parents[1]
RESULT_FILES = {"joints3d.csv", "joints3d.npz", "result.json", "reconstruction.png", "angles.png", "report.html",
                "joints3d_discrete.csv"}

#: Runs ``gaitjax.cli.main`` with ``os.fsync`` failing with ENOSPC from the ``$FAIL_FSYNC_AT``-th
#: file written under ``$FAIL_UNDER`` on: a disk that fills while the result is written.
DISK_FULL = '''
import errno, os, sys
at, under, seen, real = int(os.environ["FAIL_FSYNC_AT"]), os.environ["FAIL_UNDER"], [], os.fsync
def fsync(fd):
    if os.readlink(f"/proc/self/fd/{fd}").startswith(under):
        seen.append(fd)
        if len(seen) >= at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return real(fd)
os.fsync = fsync
from gaitjax.cli import main
sys.exit(main())
'''


# ---- running the command line ----

@dataclasses.dataclass
class Work:
    """The session's folders: inputs, the children's TMPDIR and XLA cache, and their env."""

    root: Path
    tmp: Path
    env: dict


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Work:
    root = tmp_path_factory.mktemp("hostile_cli")
    tmp = root / "child-tmp"
    tmp.mkdir()
    env = dict(os.environ, MPLBACKEND="Agg", TMPDIR=str(tmp), GAITJAX_CACHE_DIR=str(root / "xla-cache"),
               PYTHONPATH=os.pathsep.join([str(TREE)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    env.pop("GAITJAX_NO_CACHE", None)
    return Work(root, tmp, env)


def gaitjax_cli(work: Work, *args, script: Path | None = None, env: dict | None = None, timeout: float = 600):
    cmd = [sys.executable, *([str(script)] if script else ["-m", "gaitjax.cli"]), *map(str, args)]
    return subprocess.run(cmd, env={**work.env, **(env or {})}, capture_output=True, text=True, timeout=timeout,
                          cwd=work.root)


def stderr_lines(text: str) -> list[str]:
    return [ln for ln in re.split(r"[\r\n]", text) if ln.strip()]


def one_error_line(stderr: str, start: str) -> str:
    """The rule of the module docstring: one line from gaitjax, the last one, no traceback."""
    assert "Traceback" not in stderr, stderr
    lines = stderr_lines(stderr)
    ours = [ln for ln in lines if ln.startswith("gaitjax")]
    assert len(ours) == 1 and lines[-1] == ours[0] and ours[0].startswith(start), stderr
    return ours[0]


def snapshot(path: Path) -> dict:
    """Everything under ``path`` (a folder or a file): names, bytes, modes, modification times."""
    if not path.exists():
        return {}
    paths = [path] if path.is_file() else sorted(path.rglob("*"))
    return {os.fspath(p.relative_to(path)): (p.read_bytes() if p.is_file() else None, p.stat().st_mode,
                                             p.stat().st_mtime_ns) for p in paths}


def assert_no_leftovers(work: Work) -> None:
    left = sorted(p.name for p in work.tmp.iterdir())
    assert left == [], f"the subprocesses left {left} in their TMPDIR"


# ---- inputs ----

def write_walker(folder: Path, frames: int, seed: int, view="front-right", noise_px=1.0) -> Path:
    """The synthetic walker as ``reconstruct``'s inputs: OpenPose JSON (keypoints/), camera.json,
    segments.json, head_model.json."""
    seq = synthetic_walk(view, frames=frames, noise_px=noise_px, seed=seed)
    head = seq.head2d.copy()
    head[:, 0] = seq.joints2d[:, 0]                   # OpenPose has one neck point
    (folder / "keypoints").mkdir(parents=True)
    for name, text in openpose_frames(seq.joints2d, head).items():
        (folder / "keypoints" / name).write_text(text)
    (folder / "camera.json").write_text(camera_json(seq.camera))
    (folder / "segments.json").write_text(segments_json(seq.body))
    (folder / "head_model.json").write_text(head_model_json(seq.head))
    return folder


def recon_args(inp: Path, out: Path, keypoints: Path | None = None, camera: Path | None = None,
               segments: Path | None = None) -> list:
    return ["reconstruct", keypoints or inp / "keypoints", "--camera", camera or inp / "camera.json",
            "--segments", segments or inp / "segments.json", "--head-model", inp / "head_model.json",
            "--fps", "30", "--out", out]


@pytest.fixture(scope="module")
def walker9(work) -> Path:
    return write_walker(work.root / "walker9", 9, seed=3)


@pytest.fixture(scope="module")
def baseline(work, walker9) -> Path:
    """A good run, once per module: the earlier result every row puts in --out first."""
    out = work.root / "baseline"
    proc = gaitjax_cli(work, *recon_args(walker9, out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert {p.name for p in out.iterdir()} == RESULT_FILES
    return out


@pytest.fixture
def earlier(tmp_path, baseline) -> Path:
    """--out holding a copy of the good result (times preserved)."""
    out = tmp_path / "out"
    shutil.copytree(baseline, out)
    return out


# ---- the matrix: one row a hostile input or output, each exit 2 and one line ----

def frame_file(inp: Path, f: int) -> Path:
    return inp / "keypoints" / f"frame_{f:012d}_keypoints.json"


def keypoints_copy(tmp: Path, walker: Path, change=None) -> Path:
    """The walker's keypoint folder, with ``change(path, doc)`` applied to frame 4's file."""
    kp = tmp / "keypoints"
    shutil.copytree(walker / "keypoints", kp)
    if change is not None:
        path = frame_file(tmp, 4)
        change(path, json.loads(path.read_text()))
    return kp


def truncated(path, doc):
    path.write_text(path.read_text()[:57])


def negative_confidence(path, doc):
    doc["people"][0]["pose_keypoints_2d"][3 * 4 + 2] = -0.5
    path.write_text(json.dumps(doc))


def length_74(path, doc):
    doc["people"][0]["pose_keypoints_2d"] = doc["people"][0]["pose_keypoints_2d"][:74]
    path.write_text(json.dumps(doc))


def every_frame_empty(tmp, walker):
    kp = keypoints_copy(tmp, walker)
    for p in kp.iterdir():
        p.write_text('{"version": 1.3, "people": []}')
    return kp


@pytest.fixture(scope="module")
def ten_thousand_empty_files(work) -> Path:
    many = work.root / "many"
    many.mkdir()
    for f in range(10_000):
        (many / f"frame_{f:012d}_keypoints.json").touch()
    return many


def bvh_text(change) -> str:
    """The CMU test walk with ``change(text)`` applied."""
    return change(CMU.read_text())


def bvh_zero_frames(text):
    head = text[: text.index("Frames:")]
    return head + "Frames: 0\nFrame Time: 0.00833333\n"


def bvh_short_line(text):
    lines = text.split("\n")
    i = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time")) + 3
    lines[i] = " ".join(lines[i].split()[:-2])
    return "\n".join(lines)


def bvh_frame_time_0(text):
    return re.sub(r"Frame Time:\s*\S+", "Frame Time: 0", text)


def bvh_cycle(text):
    """A joint named after its own ancestor (BVH nests braces, so a cycle can only be a name)."""
    return text.replace("JOINT chest", "JOINT hip", 1)


def camera_with(walker, tmp, **fields):
    cam = json.loads((walker / "camera.json").read_text())
    cam.update(fields)
    path = tmp / "camera.json"
    path.write_text(json.dumps(cam))
    return path


def segments_with(walker, tmp, value):
    seg = json.loads((walker / "segments.json").read_text())
    seg[SEGMENT_NAMES[9]] = value
    path = tmp / "segments.json"
    path.write_text(json.dumps(seg))
    return path


def _kp_row(change):
    return lambda tmp, w, out: recon_args(w, out, keypoints=keypoints_copy(tmp, w, change))


def _bvh_row(change):
    def row(tmp, w, out):
        path = tmp / "walk.bvh"
        path.write_text(bvh_text(change))
        return ["evaluate", path, "--frames", "4", "--solver", "dp", "--out", out]
    return row


#: id -> (argv(tmp, walker, out), words the error line must hold; "{tmp}" / "{out}" are filled in).
ROWS = {
    "truncated-json": (_kp_row(truncated), ["frame_000000000004_keypoints.json", "JSON"]),
    "empty-people-every-frame": (lambda tmp, w, out: recon_args(w, out, keypoints=every_frame_empty(tmp, w)),
                                 ["frame_000000000000_keypoints.json"]),
    "negative-confidence": (_kp_row(negative_confidence), ["frame_000000000004_keypoints.json", "frame 4", "-0.5"]),
    "keypoints-length-74": (_kp_row(length_74), ["frame_000000000004_keypoints.json", "74 numbers"]),
    "bvh-0-frames": (_bvh_row(bvh_zero_frames), ["{tmp}/walk.bvh", "Frames: 0"]),
    "bvh-more-channels-than-values": (_bvh_row(bvh_short_line), ["{tmp}/walk.bvh", "values, expected"]),
    "bvh-frame-time-0": (_bvh_row(bvh_frame_time_0), ["{tmp}/walk.bvh", "Frame Time"]),
    "bvh-joint-cycle": (_bvh_row(bvh_cycle), ["{tmp}/walk.bvh", "'hip'"]),
    "camera-fx-0": (lambda tmp, w, out: recon_args(w, out, camera=camera_with(w, tmp, fx=0)),
                    ["{tmp}/camera.json", "fx"]),
    "segment-negative": (lambda tmp, w, out: recon_args(w, out, segments=segments_with(w, tmp, -0.3)),
                         ["{tmp}/segments.json", SEGMENT_NAMES[9]]),
    "segment-nan": (lambda tmp, w, out: recon_args(w, out, segments=segments_with(w, tmp, float("nan"))),
                    ["{tmp}/segments.json", SEGMENT_NAMES[9]]),
}


@pytest.mark.parametrize("row", list(ROWS))
def test_hostile_row(work, walker9, earlier, tmp_path, row):
    argv_of, words = ROWS[row]
    argv = argv_of(tmp_path, walker9, earlier)
    before = snapshot(earlier)
    proc = gaitjax_cli(work, *argv, "--quiet")
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    line = one_error_line(proc.stderr, f"gaitjax {argv[0]}: error: ")
    for w in words:
        assert w.format(tmp=tmp_path, out=earlier) in line, line
    assert snapshot(earlier) == before
    assert_no_leftovers(work)


def test_folder_of_10000_empty_files(work, walker9, earlier, ten_thousand_empty_files):
    before = snapshot(earlier)
    proc = gaitjax_cli(work, *recon_args(walker9, earlier, keypoints=ten_thousand_empty_files), "--quiet")
    assert proc.returncode == 2
    line = one_error_line(proc.stderr, "gaitjax reconstruct: error: ")
    assert str(ten_thousand_empty_files / "frame_000000000000_keypoints.json") in line
    assert snapshot(earlier) == before
    assert_no_leftovers(work)


def test_out_that_is_a_file(work, walker9, tmp_path):
    out = tmp_path / "result"
    out.write_text("keep")
    before = snapshot(out)
    proc = gaitjax_cli(work, *recon_args(walker9, out), "--quiet")
    assert proc.returncode == 2
    line = one_error_line(proc.stderr, "gaitjax reconstruct: error: ")
    assert f"--out {out}" in line and "not a folder" in line
    assert snapshot(out) == before
    assert_no_leftovers(work)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out(work, walker9, earlier):
    before = snapshot(earlier)
    earlier.chmod(0o555)
    try:
        proc = gaitjax_cli(work, *recon_args(walker9, earlier), "--quiet")
    finally:
        earlier.chmod(0o755)
    assert proc.returncode == 2
    line = one_error_line(proc.stderr, "gaitjax reconstruct: error: ")
    assert f"cannot write {earlier}/" in line and "Permission denied" in line
    assert snapshot(earlier) == before
    assert_no_leftovers(work)


def test_disk_full_mid_write(work, walker9, earlier):
    """The third file's fsync fails with ENOSPC after two were staged; without --quiet, so the
    error line comes after the progress output."""
    script = work.root / "disk_full.py"
    script.write_text(DISK_FULL)
    before = snapshot(earlier)
    # --traits fixed: one pass of the pipeline before the writes, which are what is tested
    proc = gaitjax_cli(work, *recon_args(walker9, earlier), "--traits", "fixed", script=script,
                       env={"FAIL_FSYNC_AT": "3", "FAIL_UNDER": str(earlier)})
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    line = one_error_line(proc.stderr, "gaitjax reconstruct: error: ")
    assert f"cannot write {earlier}/reconstruction.png: No space left on device" in line
    assert len(stderr_lines(proc.stderr)) > 1          # the progress output came before it
    assert snapshot(earlier) == before
    assert_no_leftovers(work)


# ---- interrupts ----

@pytest.fixture(scope="module")
def walker45(work) -> Path:
    return write_walker(work.root / "walker45", 45, seed=5)


#: (signal, seconds after the run has read its inputs); the long profile adds later stages.
STAGES = ([(s, t) for s in ("SIGINT", "SIGTERM", "SIGHUP") for t in (0.0, 2.0, 5.0, 9.0, 14.0)] if LONG else
          [("SIGINT", 0.0), ("SIGINT", 5.0), ("SIGTERM", 2.0), ("SIGTERM", 5.0), ("SIGHUP", 2.0)])


@pytest.mark.parametrize("signame, delay", STAGES, ids=[f"{s}-{t:g}s" for s, t in STAGES])
def test_interrupt_leaves_out_as_it_was(work, walker45, earlier, signame, delay):
    """The signal comes ``delay`` s after the run logged the keypoints' format (it is then past
    Python's start-up and gaitjax's imports, reading inputs; later: head pose, candidates,
    search, refinement, all compiling)."""
    before = snapshot(earlier)
    proc = subprocess.Popen([sys.executable, "-m", "gaitjax.cli", *recon_args(walker45, earlier)],
                            env=work.env, cwd=work.root, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    err = bytearray()

    def read_stderr():
        while chunk := proc.stderr.read1(4096):
            err.extend(chunk)

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    t0 = time.monotonic()
    while b"(--format auto)" not in err:
        if proc.poll() is not None or time.monotonic() - t0 > 120:
            proc.kill()
            proc.communicate()
            pytest.fail(f"the run ended or hung before reading its inputs: {err.decode()}")
        time.sleep(0.02)
    time.sleep(delay)
    assert proc.poll() is None, "the run finished before the signal; make the input longer"
    proc.send_signal(getattr(signal, signame))
    with proc:
        stdout = proc.stdout.read()
        rc = proc.wait(timeout=120)
        reader.join(timeout=10)
    stderr = err.decode()
    assert rc == 128 + getattr(signal, signame), (rc, stderr)
    assert stdout == b""
    one_error_line(stderr, f"gaitjax: interrupted by {signame}")
    assert snapshot(earlier) == before
    assert_no_leftovers(work)


# ---- determinism ----

def test_same_input_same_bytes(work, walker9, baseline, tmp_path):
    """A second run, with --json, gives the baseline's joints3d.csv byte for byte and equal
    arrays: two runs, --json or not, and a cold compilation cache (the baseline filled it) or
    a warm one.  (result.json differs by its timings, joints3d.npz by its zip time stamps.)"""
    again = tmp_path / "again"
    proc = gaitjax_cli(work, *recon_args(walker9, again), "--json", "--quiet")
    assert proc.returncode == 0 and json.loads(proc.stdout)["frames"] == 9
    assert (again / "joints3d.csv").read_bytes() == (baseline / "joints3d.csv").read_bytes()
    z0, z = npz_arrays(baseline / "joints3d.npz"), npz_arrays(again / "joints3d.npz")
    for key in z0:
        np.testing.assert_array_equal(z[key], z0[key])
    assert_no_leftovers(work)


# ---- load ----

def run_measured(work: Work, argv: list, log: Path) -> tuple[int, int, float]:
    """``(exit status, peak RSS in KiB, wall s)`` of one run; stdout and stderr to ``log``."""
    t0 = time.monotonic()
    with open(log, "wb") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "gaitjax.cli", *map(str, argv)], env=work.env,
                                cwd=work.root, stdout=fh, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(proc.pid, 0)   # this child's own rusage, not all children's
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, usage.ru_maxrss, time.monotonic() - t0


def test_load(work, baseline, capsys):
    """N runs on random walkers, 4 at a time: no failure, no leftovers, and the last runs' peak
    memory within 1.2 x the first ones' on the same inputs (a pool of inputs is cycled through,
    after one warm-up run of each fills the compilation cache)."""
    runs, pool_size, concurrent = (200, 8, 4) if LONG else (2, 1, 2)
    runs = int(os.environ.get("GAITJAX_HOSTILE_RUNS", runs))
    rng = np.random.default_rng(15)
    pool = [write_walker(work.root / f"load-input-{i}", 9, seed=int(rng.integers(1 << 30)),
                         view=float(rng.uniform(20, 70)), noise_px=float(rng.uniform(0.5, 3)))
            for i in range(pool_size)]
    load = work.root / "load"
    load.mkdir()

    def one(i):
        out = load / f"run-{i}"
        return run_measured(work, recon_args(pool[i % pool_size], out) + ["--json", "--quiet"], load / f"run-{i}.log")

    t0 = time.monotonic()
    with ThreadPoolExecutor(concurrent) as ex:
        warm = list(ex.map(one, range(-pool_size, 0)))
        measured = list(ex.map(one, range(runs)))
    wall = time.monotonic() - t0
    failed = [(i, load / f"run-{i}.log") for i, (rc, _, _) in zip(range(-pool_size, runs), warm + measured) if rc]
    assert not failed, [(i, p.read_text()[-2000:]) for i, p in failed[:3]]
    for i in range(-pool_size, runs):
        assert {p.name for p in (load / f"run-{i}").iterdir()} == RESULT_FILES
        assert json.loads((load / f"run-{i}.log").read_text())["frames"] == 9   # --quiet --json: one object
    assert_no_leftovers(work)
    peaks = [m for _, m, _ in measured]
    first, last = max(peaks[:pool_size]), max(peaks[-pool_size:])
    with capsys.disabled():
        print(f"\nload: {runs} runs (+{pool_size} warm-up), {concurrent} at a time, {wall:.0f} s; peak RSS "
              f"first {first / 1024:.0f} MiB, last {last / 1024:.0f} MiB, max {max(peaks) / 1024:.0f} MiB; "
              f"run wall median {np.median([w for *_, w in measured]):.1f} s; failures {len(failed)}")
    assert last <= 1.2 * first, (first, last, peaks)


def test_an_interrupt_inside_a_gc_callback_is_not_lost(capsys):
    """Python runs a signal's handler at the next bytecode, which can be a garbage-collection
    callback's (JAX has one): there the exception is printed as "ignored" and dropped. main's
    hook keeps it off stderr and sends the signal again; the second one ends the run."""
    import gc

    from gaitjax.cli import Interrupted, _Interrupts

    def callback(phase, info):
        if phase == "start" and callback in gc.callbacks:
            gc.callbacks.remove(callback)
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10_000):           # bytecodes for the handler to run in
                pass

    try:
        with pytest.raises(Interrupted) as exc, _Interrupts():
            gc.callbacks.append(callback)
            gc.collect()
            time.sleep(5)                     # the signal comes again after 50 ms
    finally:
        if callback in gc.callbacks:
            gc.callbacks.remove(callback)
    assert exc.value.signum == signal.SIGINT
    assert "Exception ignored" not in capsys.readouterr().err


def test_an_interrupt_whose_exception_is_dropped_ends_the_run_at_the_next_checkpoint():
    """Code that catches everything (a C extension's callback can) drops the handler's
    exception: the run must not go on as if no signal had come.  The progress bar's next step
    raises it again; before the signal, and outside ``main``, the checkpoints do nothing."""
    from gaitjax.cli import Interrupted, _Interrupts
    from gaitjax.cli._common import Progress
    from gaitjax.cli._signals import check

    progress = Progress(None, "", quiet=True)
    check()                                   # outside main: nothing
    dropped = []
    with pytest.raises(Interrupted) as exc, _Interrupts():
        progress.stage("candidates", 10)
        progress(1)                           # no signal yet: nothing
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10_000):           # bytecodes for the handler to run in
                pass
        except BaseException as e:            # noqa: BLE001 -- the careless callback
            dropped.append(e)
        progress(1)
    assert [type(e) for e in dropped] == [Interrupted]
    assert exc.value.signum == signal.SIGTERM
    check()                                   # main has ended: nothing


def test_an_interrupt_during_the_renames_waits_for_them(tmp_path, monkeypatch):
    """SIGINT while write_outputs publishes: the renames finish (the whole new result, not a
    mixture), then KeyboardInterrupt; no temporary file is left."""
    from gaitjax._report.output import write_outputs

    write_outputs(tmp_path, {"a.txt": "old a", "b.txt": "old b"})
    real_replace = os.replace

    def replace(src, dst):
        if dst.name == "a.txt":
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10_000):           # bytecodes for the handler to run in
                pass
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(KeyboardInterrupt):
        write_outputs(tmp_path, {"a.txt": "new a", "b.txt": "new b"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
    assert (tmp_path / "a.txt").read_text() == "new a" and (tmp_path / "b.txt").read_text() == "new b"
