"""Memory of the soft DP (issue 15): XLA's temporary buffers for the value and its gradient,
the hand-written reverse mode against JAX's own through checkpointed stages."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from gaitjax._continuous import soft_dp
from gaitjax._search.dp import block_size

from ._util import DT, F32, random_instance, table, timeit

PATHS = {"custom VJP": "_soft_scan", "autodiff (before)": "_soft_scan_autodiff"}
MIB = 2.0 ** 20


def _temp_mib(fn, n: int, m: int, grad: bool) -> float:
    """Compile only: temporary MiB of ``jit(fn)`` or ``jit(grad(fn))`` at N = n, M = m, float32."""
    block = block_size(m)
    shapes = (jax.ShapeDtypeStruct((n, 17, 3, m), F32), jax.ShapeDtypeStruct((n - 1, m, m), F32),
              jax.ShapeDtypeStruct((n, m), F32))

    def value(ab, pair, unary):
        return fn(ab, pair, unary, jnp.asarray(DT, F32), jnp.asarray(1.0, F32), block=block)

    g = jax.grad(value, argnums=(0, 2)) if grad else value
    return jax.jit(g).lower(*shapes).compile().memory_analysis().temp_size_in_bytes / MIB


def bench_soft_memory(quick: bool):
    n = 20 if quick else 60
    sizes = (100, 200) if quick else (100, 200, 400, 1000)
    rows, data = [], []
    for m in sizes:
        block = block_size(m)
        row = {"N": n, "M": m, "block": block}
        for label, name in PATHS.items():
            fn = getattr(soft_dp, name)
            row[f"{label} value MiB"] = _temp_mib(fn, n, m, grad=False)
            row[f"{label} grad MiB"] = _temp_mib(fn, n, m, grad=True)
        bound = ((n + 160 + 8 * block) * m * m + 153 * n * m) * 4 / MIB
        row["bound MiB"] = bound
        data.append(row)
        rows.append([n, m, block, row["autodiff (before) value MiB"], row["autodiff (before) grad MiB"],
                     row["custom VJP value MiB"], row["custom VJP grad MiB"], bound,
                     row["autodiff (before) grad MiB"] / row["custom VJP grad MiB"]])
    out = table(f"Soft DP memory: XLA temporaries (MiB), float32, compile only (N = {n})",
                ["N", "M", "block", "before: value", "before: grad", "after: value", "after: grad",
                 "bound (grad)", "grad before / after"], rows)

    # One timed value_and_grad (segment vectors and unaries), both paths, same inputs.
    n_t, m_t = (10, 60) if quick else (20, 120)
    rng = np.random.default_rng(0)
    pos, allowed, unary = random_instance(rng, n_t, m_t)
    pair = np.where(allowed, 0.0, np.inf)
    ab, pair_k, unary_k, block = soft_dp._kernel_inputs(jnp.asarray(pos, F32), np.ones((n_t, m_t), bool),
                                                        jnp.asarray(pair, F32), jnp.asarray(unary, F32))
    timed, trows = {}, []
    for label, name in PATHS.items():
        fn = getattr(soft_dp, name)
        vg = jax.jit(jax.value_and_grad(
            lambda a, u, fn=fn: fn(a, pair_k, u, jnp.asarray(DT, F32), jnp.asarray(50.0, F32), block=block),
            argnums=(0, 1)))
        t = timeit(lambda vg=vg: vg(ab, unary_k), repeats=3)
        v, (g_ab, g_u) = vg(ab, unary_k)
        timed[label] = {**t, "value": float(v), "grad_ab": np.asarray(g_ab), "grad_u": np.asarray(g_u)}
    ref = timed["autodiff (before)"]
    for label in PATHS:
        t = timed[label]
        err = float(np.abs(t["grad_ab"] - ref["grad_ab"]).max() / np.abs(ref["grad_ab"]).max())
        trows.append([label, t["wall_s"], t["cpu_s"], t["value"], err])
    out += "\n" + table(f"Soft DP value_and_grad, float32, N = {n_t}, M = {m_t}, block {block} (s, warm, median of 3)",
                        ["path", "wall s", "cpu s", "soft value", "max abs grad difference / max abs grad"], trows)
    data_t = {k: {kk: vv for kk, vv in v.items() if not kk.startswith("grad")} for k, v in timed.items()}
    return out, {"memory": data, "timed": data_t, "timed_size": {"N": n_t, "M": m_t, "block": block}}
