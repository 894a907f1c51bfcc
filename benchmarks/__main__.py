"""``python -m benchmarks [--quick] [--only SECTION ...] [--json PATH] [--markdown PATH]``.

Prints one markdown table per section on stdout (progress on stderr) and writes every
measurement, with the machine description, as JSON.  ``python -m benchmarks fidelity ...`` runs
the accuracy sweep instead (``benchmarks/fidelity.py``); ``python -m benchmarks e2e ...``
``gaitjax reconstruct`` end to end against a baseline revision (``benchmarks/e2e.py``); ``python -m
benchmarks lengths ...`` the segment lengths from the height alone (``benchmarks/lengths.py``);
``python -m benchmarks decide WALK YAW`` what decides each limb's labels (``benchmarks/decide.py``);
``python -m benchmarks gait`` the gait parameters against the motion capture (``benchmarks/gait.py``);
``python -m benchmarks real_trial --data DIR`` four real cameras, each scored against the others
(``benchmarks/real_trial.py``); ``python -m benchmarks detector_error --data DIR`` a real detector's
2-D error model, each camera against the other three (``benchmarks/detector_error.py``); ``python -m
benchmarks detector_check`` a detector's own points against the joints at matched noise
(``benchmarks/detector_check.py``); ``python -m
benchmarks jobs`` many evaluate jobs on the batch's pool against sequential calls, and a worker's
memory over them (``benchmarks/jobs.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

SECTIONS = ("kernel", "exact", "bounded", "pruned", "batch", "astar", "scale", "refine", "refine_step", "refine_bodies", "explore", "cli_cache", "soft_memory")
QUICK = ("kernel", "exact", "bounded", "batch", "scale")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["fidelity"]:
        from . import fidelity
        return fidelity.main(argv[1:])
    if argv[:1] == ["e2e"]:
        from . import e2e
        return e2e.main(argv[1:])
    if argv[:1] == ["lengths"]:
        from . import lengths
        return lengths.main(argv[1:])
    if argv[:1] == ["decide"]:
        from . import decide
        return decide.main(argv[1:])
    if argv[:1] == ["gait"]:
        from . import gait
        return gait.main(argv[1:])
    if argv[:1] == ["real_trial"]:
        from . import real_trial
        return real_trial.main(argv[1:])
    if argv[:1] == ["jobs"]:
        from . import jobs
        return jobs.main(argv[1:])
    if argv[:1] == ["detector_check"]:
        from . import detector_check
        return detector_check.main(argv[1:])
    if argv[:1] == ["detector_error"]:
        from . import detector_error
        return detector_error.main(argv[1:])
    here = os.path.dirname(os.path.abspath(__file__))
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    p.add_argument("--quick", action="store_true", help="small sizes, under a minute")
    p.add_argument("--only", nargs="+", choices=SECTIONS, help="run only these sections")
    p.add_argument("--json", default=None, help="JSON output (default benchmarks/results/<mode>.json)")
    p.add_argument("--markdown", default=None, help="also write the tables to this markdown file")
    p.add_argument("--max-triples", type=float, default=1.1e10,
                   help="scale: skip N x M combinations with more triples than this (full mode)")
    args = p.parse_args(argv)
    os.environ.setdefault("GAITJAX_NO_CACHE", "1")

    from . import _suites
    from ._util import machine

    mode = "quick" if args.quick else "full"
    sections = args.only or (QUICK if args.quick else SECTIONS)
    results = {"mode": mode, "machine": machine(), "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    md = [f"## gaitjax benchmarks ({mode})", ""]
    t_all = time.perf_counter()
    for name in sections:
        print(f"[benchmarks] {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        if name == "scale":
            table, data = _suites.bench_scale(args.quick, args.max_triples)
        else:
            table, data = getattr(_suites, f"bench_{name}")(args.quick)
        results[name] = data
        results.setdefault("section_s", {})[name] = time.perf_counter() - t0
        print(table, flush=True)
        md.append(table)
    results["total_s"] = time.perf_counter() - t_all
    print(f"[benchmarks] done in {results['total_s']:.1f} s", file=sys.stderr)
    path = args.json or os.path.join(here, "results", f"{mode}.json")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(results, f, indent=1, default=str)
    os.replace(tmp, path)
    print(f"[benchmarks] wrote {path}", file=sys.stderr)
    if args.markdown:
        with open(args.markdown + ".tmp", "w") as f:
            f.write("\n".join(md))
        os.replace(args.markdown + ".tmp", args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
