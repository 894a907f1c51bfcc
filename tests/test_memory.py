"""``_memory``: freed heap pages go back to the operating system (glibc); arrays spilled to a
temporary file come back unchanged."""

import numpy as np
import pytest

from gaitjax import _memory


def _rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS")


@pytest.mark.skipif(_memory._TRIM is None, reason="no glibc malloc_trim here")
def test_release_hands_freed_heap_memory_back():
    """160 MiB of 4 kB blocks, freed under a block still held (so free() cannot shrink the heap
    from its top): the resident size stays up until ``release``."""
    blocks = [bytearray(4096) for _ in range(40960)]
    pin = bytearray(4096)                                  # noqa: F841  keeps the heap's top in use
    del blocks
    before = _rss_mib()
    assert _memory.release(force=True)
    assert before - _rss_mib() > 100.0


def test_release_trims_at_most_a_share_of_the_time(monkeypatch):
    """A trim that took 10 ms is not repeated within DUTY x 10 ms; after that, or forced, it is."""
    import time
    calls = []
    monkeypatch.setattr(_memory, "_TRIM", lambda pad: (calls.append(pad), time.sleep(0.01)))
    monkeypatch.setattr(_memory, "_last", {"end": -float("inf"), "took": 0.0})
    monkeypatch.setattr(_memory, "DUTY", 5.0)
    assert _memory.release() and len(calls) == 1
    assert not _memory.release() and len(calls) == 1            # within 5 x 10 ms of the last
    assert _memory.release(force=True) and len(calls) == 2
    time.sleep(5.0 * _memory._last["took"] + 0.01)
    assert _memory.release() and len(calls) == 3


def test_spilled_arrays_come_back_bit_for_bit():
    rng = np.random.default_rng(0)
    arrays = [rng.normal(size=(37, 41)).astype(np.float32), np.full((5, 5), np.inf),
              rng.integers(-9, 9, (3, 4, 2)).astype(np.int16), np.zeros((0, 7)),
              np.asfortranarray(rng.normal(size=(6, 9)))]
    with _memory.Spill() as store:
        assert store.nbytes == 0
        handles = [store.put(a) for a in arrays]
        assert store.nbytes == sum(a.nbytes for a in arrays)
        for a, h in reversed(list(zip(arrays, handles))):          # any order, any number of times
            for _ in range(2):
                b = h.load()
                assert b.dtype == a.dtype and b.shape == a.shape
                np.testing.assert_array_equal(b, a)
    assert store.nbytes == 0                                       # closed: the file is gone
