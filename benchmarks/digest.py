"""``python -m benchmarks.digest [--write FILE | --check FILE]``: the CLI's results, to the last digit.

Runs a fixed set of ``gaitjax`` commands (the demo on the three named views, the demo with
noise, refinement and the soft DP, the demo's revised A* with rules 3-5, ``evaluate`` on the
CMU excerpt in ``tests/data`` with an OpenPose export, ``reconstruct`` on that export, and
``paper``), each in a fresh process, and collects their JSON with the volatile keys removed
(timings, output folders and other paths).  ``--write`` stores the digest; ``--check``
compares the serialised text with a stored one exactly and lists the runs and keys that
differ.  A refactoring that claims "no behaviour change" must pass ``--check`` against a
digest written before it.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
BVH = os.path.join(ROOT, "tests", "data", "07_03_short.bvh")   # 241 frames at 120 fps

#: Keys whose values change from run to run or name files: dropped at any depth.
VOLATILE = {"timings_s", "run_time_s", "out", "file", "input", "export_openpose", "reconstruct_command"}

#: (name, arguments after ``gaitjax``); ``{tmp}`` is a fresh folder per digest.
RUNS = (
    ("demo front", ["demo", "--view", "front"]),
    ("demo front-right", ["demo", "--view", "front-right"]),
    ("demo side", ["demo", "--view", "side"]),
    ("demo front-right noise 1 px, refine, soft", ["demo", "--view", "front-right", "--noise-px", "1", "--refine",
                                                   "--soft", "0.01", "--frames", "12"]),
    ("demo front-right revised A* (FR rule, 8 paths)", ["demo", "--view", "front-right", "--frames", "18",
                                                         "--paths", "8", "--transitions", "fr"]),
    ("evaluate 07_03 dp", ["evaluate", BVH, "--frames", "20", "--solver", "dp",
                           "--export-openpose", "{tmp}/export"]),
    ("reconstruct the export", None),               # the command evaluate prints
    ("paper", ["paper"]),
)


def _gaitjax() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "gaitjax")
    if os.path.exists(exe):
        return [exe]
    found = shutil.which("gaitjax")
    if found is None:
        raise SystemExit("digest: no 'gaitjax' command next to this python or on PATH")
    return [found]


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _run(argv: list[str], out: str) -> dict:
    env = dict(os.environ, GAITJAX_NO_CACHE="1", MPLBACKEND="Agg")
    cmd = _gaitjax() + argv + ["--json", "--quiet", "--out", out]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"digest: {' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr}")
    return json.loads(proc.stdout)


def digest(only: list[str] | None = None) -> dict:
    """{run name: stripped JSON} of every run (or of the named ones)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        evaluated = None
        for i, (name, argv) in enumerate(RUNS):
            if only and name not in only and not (name == "reconstruct the export" and "evaluate 07_03 dp" in only):
                continue
            print(f"[digest] {name}", file=sys.stderr, flush=True)
            if argv is None:
                if evaluated is None:
                    continue
                argv = evaluated["reconstruct_command"].split()[1:]
            else:
                argv = [a.replace("{tmp}", tmp) for a in argv]
            result = _run(argv, os.path.join(tmp, f"run{i}"))
            if name.startswith("evaluate"):
                evaluated = result
            out[name] = _strip(result)
    return out


def _text(d: dict) -> str:
    return json.dumps(d, indent=1) + "\n"          # key order is behaviour too


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.digest", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", metavar="FILE", help="store the digest in FILE")
    g.add_argument("--check", metavar="FILE", help="compare with the digest in FILE, exactly")
    p.add_argument("--only", nargs="+", metavar="RUN", help="only these runs (names as in RUNS)")
    args = p.parse_args(argv)
    text = _text(digest(args.only))
    if args.write:
        with open(args.write, "w") as fh:
            fh.write(text)
        print(f"[digest] wrote {args.write} ({len(text)} characters)", file=sys.stderr)
        return 0
    with open(args.check) as fh:
        stored = json.load(fh)
    if args.only:
        stored = {k: v for k, v in stored.items() if k in json.loads(text)}
    want = _text(stored)
    if want == text:
        print(f"[digest] identical to {args.check} ({len(json.loads(text))} runs)", file=sys.stderr)
        return 0
    sys.stdout.writelines(difflib.unified_diff(want.splitlines(True), text.splitlines(True),
                                               args.check, "now", n=2))
    print("[digest] DIFFERENT", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
