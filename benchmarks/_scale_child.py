"""One scale run in a fresh process (so its peak resident memory is its own).

``python -m benchmarks._scale_child '{"n": 1000, "m": 128}'`` prints one JSON line.
"""

import json
import resource
import sys
import time

t_start = time.perf_counter()

import numpy as np  # noqa: E402

from gaitjax import exact_dp  # noqa: E402


def _peak_rss_mb() -> float:
    """This process's resident high-water mark (MiB).  ``VmHWM`` belongs to the address space,
    so unlike ``ru_maxrss`` (kept across exec) it does not include the parent that forked us."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main():
    args = json.loads(sys.argv[1])
    n, m, seed = int(args["n"]), int(args["m"]), int(args.get("seed", 0))
    rng = np.random.default_rng(seed)
    ab = (0.3 * rng.standard_normal((n, 17, 3, m))).astype(np.float32)
    pair = np.zeros((n - 1, m, m), np.float32)
    unary = rng.random((n, m)).astype(np.float32)
    t0 = time.perf_counter()
    cost, path = exact_dp(ab, pair, unary, 1.0 / 30.0)
    dp = time.perf_counter() - t0
    warm = None
    if dp < 20.0:                                   # a second, compiled run: the warm rate
        t0 = time.perf_counter()
        exact_dp(ab, pair, unary, 1.0 / 30.0)
        warm = time.perf_counter() - t0
    print(json.dumps({
        "dp_warm_s": warm, "warm_triples_per_s": (n - 2) * m ** 3 / warm if warm else None,
        "n": n, "m": m, "dp_wall_s": dp, "since_start_s": time.perf_counter() - t_start,
        "triples_per_s": (n - 2) * m ** 3 / dp, "cost": cost, "path_len": len(path),
        "peak_rss_mb": _peak_rss_mb(),
    }))


if __name__ == "__main__":
    main()
