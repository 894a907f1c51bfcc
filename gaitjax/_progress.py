"""Progress of the long stages: candidates, the exact DP, the refinement.

The library draws no bar.  ``interpret(..., progress=p)`` takes either a callable ``p(n)``
(``n`` more frames done; the candidate stage only, as before) or an object that also has
``p.stage(name, total)``, which starts a stage of ``total`` units and returns the callable that
the stage then calls with each increment.  The command line's ``Progress`` (a tqdm bar that
shows the rate and the time left) is such an object.

The pipeline's DP reports once a window of frames (``_search.windowed``), from Python.  Called
on its own, ``exact_dp`` reports each stage from inside its jitted ``lax.scan`` by
``jax.debug.callback`` to ``tick``, one fixed module function, so that the compiled program does
not depend on who listens; ``bounded_dp`` runs its stages from Python and calls ``tick`` itself;
``reporting`` says who listens, for the duration of a call.  A program with a host callback is
not written to JAX 0.10's persistent compilation cache, which is why the pipeline does not use
one.
"""

from __future__ import annotations

import contextlib

_LISTENERS: list = []


def stage(progress, name: str, total: int):
    """The increment callable of stage ``name`` (``total`` units), or None where nobody listens:
    ``progress.stage(name, total)`` when it has one; a bare callable listens to the candidates only."""
    if progress is None:
        return None
    if hasattr(progress, "stage"):
        return progress.stage(name, int(total))
    return progress if name == "candidates" else None


class _Counter:
    """Turns a running index (possibly repeated) into increments of ``fn``."""

    def __init__(self, fn, start: int = 0):
        self.fn, self.done = fn, start

    def __call__(self, index) -> None:
        n = int(index) + 1
        if n > self.done:
            self.fn(n - self.done)
            self.done = n


def tick(index, *after) -> None:
    """Host callback: stage ``index`` (0-based) of the scan now running is done.  ``after``: a
    value of the stage's result, passed only so that the callback waits for it."""
    if _LISTENERS and _LISTENERS[-1] is not None:
        _LISTENERS[-1](index)


@contextlib.contextmanager
def reporting(fn):
    """While the block runs, ``tick(i)`` calls ``fn`` with the increments (``fn`` may be None)."""
    _LISTENERS.append(None if fn is None else _Counter(fn))
    try:
        yield
    finally:
        _LISTENERS.pop()
