"""Give the heap's freed memory back to the operating system between the windows of a long run.

The DP and the refinement of a long recording allocate and free large numpy and XLA buffers a
window at a time.  glibc keeps what was freed in its arenas (one per thread that allocated),
so the resident size climbs to the high-water mark of every arena and stays there: 600 frames
of CMU 07_03 front-right held 920 MiB through the refinement, 650 MiB when the freed memory
was handed back, in the same wall time (``benchmarks/RESULTS.md``).  ``release`` calls glibc's
``malloc_trim(0)`` after each window; elsewhere (macOS, musl, Windows) it does nothing.  A trim
walks the whole heap (20-40 ms after a 60-frame run's search), so ``release`` skips it while less
than ``DUTY`` times the last trim's duration has passed since it: trims take at most about
1/``DUTY`` of a run, and a long run's windows, each longer than that, still trim after each one.

``Spill`` keeps arrays that are needed much later, once, in an anonymous temporary file, so
that what a run holds does not grow with the recording's length (the windowed DP's entry
values of the groups it rebuilds in the backtrack).
"""

from __future__ import annotations

import ctypes
import sys
import tempfile
import time

import numpy as np


def _malloc_trim():
    """glibc's ``malloc_trim``, or None where the C library has none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


_TRIM = _malloc_trim()
#: ``release`` trims again only after this many times the last trim's duration.
DUTY = 20.0
_last = {"end": -float("inf"), "took": 0.0}


def release(force: bool = False) -> bool:
    """Hand the heap's free pages back to the operating system (glibc; a no-op elsewhere), unless
    the last trim ended less than ``DUTY`` times its duration ago (``force``: trim anyway).
    Returns whether it trimmed."""
    if _TRIM is None:
        return False
    now = time.perf_counter()
    if not force and now - _last["end"] < DUTY * _last["took"]:
        return False
    _TRIM(0)
    _last["end"] = time.perf_counter()
    _last["took"] = _last["end"] - now
    return True


class Spilled:
    """An array written to a ``Spill``; ``load()`` reads it back."""

    __slots__ = ("_spill", "_offset", "shape", "dtype")

    def __init__(self, spill: "Spill", offset: int, shape: tuple, dtype):
        self._spill, self._offset, self.shape, self.dtype = spill, offset, shape, dtype

    def load(self) -> np.ndarray:
        out = np.empty(self.shape, self.dtype)
        f = self._spill._file
        f.seek(self._offset)
        if out.nbytes and f.readinto(memoryview(out).cast("B")) != out.nbytes:
            raise OSError("a spilled array could not be read back whole from its temporary file")
        return out


class Spill:
    """Arrays in an anonymous temporary file (``tempfile``'s directory; gone when closed or when
    the process ends).  ``put(a)`` writes ``a`` and returns a ``Spilled`` handle; use it as a
    context manager, or ``close()`` it."""

    def __init__(self):
        self._file = None

    def put(self, a: np.ndarray) -> Spilled:
        a = np.ascontiguousarray(a)
        if self._file is None:
            self._file = tempfile.TemporaryFile(prefix="gaitjax-")
        offset = self._file.seek(0, 2)
        if a.nbytes:
            self._file.write(memoryview(a).cast("B"))
        return Spilled(self, offset, a.shape, a.dtype)

    @property
    def nbytes(self) -> int:
        """Bytes written to the file so far (0 before the first ``put``)."""
        return 0 if self._file is None else self._file.seek(0, 2)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "Spill":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
