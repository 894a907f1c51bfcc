"""Job functions for the batch's limit tests, run in the batch's worker processes as
``Job(id, "_batch_jobs_helpers:<name>", argv)`` (``tests/`` on the workers' PYTHONPATH).

Each is ``f(argv, out)`` and, if it ends, writes ``out/result.json`` as a command would."""

import json
import os
import time
from pathlib import Path


def _done(out, **result):
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "result.json").write_text(json.dumps({"frames": 1, **result}))


def quick(argv, out):
    """Ends at once; ``result.json`` holds this worker's pid."""
    _done(out, pid=os.getpid())


def sleepy(argv, out):
    """Sleeps ``argv[0]`` seconds, then ends."""
    time.sleep(float(argv[0]))
    _done(out)


def hog(argv, out):
    """Holds ``argv[0]`` MiB of touched memory for ``argv[1]`` seconds, then ends."""
    block = b"\x01" * (int(argv[0]) * 2**20)
    time.sleep(float(argv[1]))
    _done(out, held=len(block))
