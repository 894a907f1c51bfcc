"""Timing, machine description, tables and subprocess runs for the benchmarks."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

#: Frame interval (s) and the kernel's float type of the benchmarks.
DT = 1.0 / 30.0
F32 = jnp.float32


def block(x):
    """Wait for every jax array in ``x``."""
    return jax.block_until_ready(x)


def timeit(fn, repeats: int = 5, warmup: int = 1) -> dict:
    """Median wall and process-CPU seconds of ``fn()`` over ``repeats`` runs after ``warmup``.

    The CPU time (all threads of this process) is reported too because other processes
    share the cores: ``cpu_s`` is what the work costs, ``wall_s`` what a user waits.
    """
    for _ in range(warmup):
        block(fn())
    walls, cpus = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        block(fn())
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus),
            "wall_min_s": min(walls), "repeats": repeats}


@contextlib.contextmanager
def x64(enabled: bool = True):
    """Temporarily switch jax's float64 mode."""
    old = bool(jax.config.jax_enable_x64)
    jax.config.update("jax_enable_x64", enabled)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", old)


def peak_rss_mb() -> float:
    """This process's peak resident memory (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


#: The repository's root (the children run there, and git asks there).
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def code_version() -> str:
    """The repository's commit (short), with "+changes" when the tree differs from it."""
    git = ["git", "-C", ROOT]
    commit = subprocess.run(git + ["rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    if not commit:
        return "unknown"
    dirty = subprocess.run(git + ["status", "--porcelain", "--untracked-files=no"], capture_output=True,
                           text=True).stdout.strip()
    return commit + ("+changes" if dirty else "")


def machine() -> dict:
    info = {"python": platform.python_version(), "platform": platform.platform(),
            "jax": jax.__version__, "numpy": np.__version__, "cpus": os.cpu_count(),
            "jax_devices": [str(d) for d in jax.devices()]}
    try:
        import jaxlib
        info["jaxlib"] = jaxlib.__version__
    except Exception:  # pragma: no cover
        pass
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        keep = ("Model name", "CPU(s)", "Thread(s) per core", "L1d cache", "L2 cache", "L3 cache",
                "Hypervisor vendor")
        info["lscpu"] = {k.strip(): v.strip() for k, v in
                         (line.split(":", 1) for line in out.splitlines() if ":" in line)
                         if k.strip() in keep}
        info["avx512"] = " avx512f " in out
    except Exception:  # pragma: no cover
        info["lscpu"] = None
    try:
        info["load_average"] = os.getloadavg()
    except OSError:  # pragma: no cover
        pass
    return info


def run_child(module: str, args: dict, timeout: float) -> dict:
    """Run ``python -m module '<json args>'`` in a fresh process; it prints one JSON line."""
    env = dict(os.environ, GAITJAX_NO_CACHE="1")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", module, json.dumps(args)], capture_output=True,
                              text=True, timeout=timeout, env=env,
                              cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = wall
    return out


def fmt(x, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if x == 0 or not np.isfinite(x):
        return str(x)
    if abs(x) >= 1e5 or abs(x) < 1e-2:
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def table(title: str, header: list[str], rows: list[list]) -> str:
    """A GitHub-markdown table with a title line."""
    cells = [[fmt(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(header)]
    line = lambda r: "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    out = [f"### {title}", "", line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    out += [line(r) for r in cells]
    return "\n".join(out) + "\n"


def random_positions(rng, n, m):
    """Random candidate postures ``[n, m, 14, 3]`` about 3 m in front of the camera (m)."""
    return rng.normal(0.0, 0.3, (n, m, 14, 3)) + np.array([0.0, 0.0, 3.0])


def random_instance(rng, n, m, forbid=0.3):
    pos = random_positions(rng, n, m)
    allowed = rng.random((n - 1, m, m)) >= forbid
    allowed[:, 0, 0] = True                                         # keep one path feasible
    unary = rng.random((n, m)) * 5.0
    return pos, allowed, unary
