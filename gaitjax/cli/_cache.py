"""The per-user XLA compilation cache of the command line.

Switching it on changes JAX's global configuration, which is the application's business, not
the library's: only ``gaitjax.cli.main`` calls ``enable_compilation_cache``.
"""

from __future__ import annotations

import os

import jax


def enable_compilation_cache(path: str | None = None) -> str | None:
    """Persist compiled XLA programs in a per-user folder, so a second run skips compilation.

    The folder is ``path``, else ``$GAITJAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/gaitjax/jax``
    (``~/.cache/gaitjax/jax``).  Does nothing (returns None) when ``$GAITJAX_NO_CACHE`` is set,
    under pytest unless a folder is named explicitly, or when the folder cannot be created.
    Call it before the first compilation.  Returns the folder used.
    """
    if os.environ.get("GAITJAX_NO_CACHE"):
        return None
    path = path or os.environ.get("GAITJAX_CACHE_DIR")
    if path is None:
        if "PYTEST_CURRENT_TEST" in os.environ:
            return None
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = os.path.join(base, "gaitjax", "jax")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    # Cache every program, however fast it compiled (JAX's default keeps those over 1 s).  With
    # 0.2 s a 60-frame reconstruct still recompiled about a second of small programs in every
    # process (13.9 -> 12.8 s a run; benchmarks/RESULTS.md, "CLI compilation cache"); the whole
    # cache of such a run is 68 entries, 1.3 MB.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return path
