"""The exact DP over a sequence, one window of frames at a time (docs/design.md, "Windows").

Window k covers frames ``[s_k, e_k)``, and the next one starts two frames before that end,
``s_{k+1} = e_k - 2``: the two windows share the biframe node ``(x_{e_k - 2}, x_{e_k - 1})``, which
is the DP's state.  The values ``V`` over that node that window k ends with are the first values
of window k + 1 (``dp.streamed_dp``'s ``v0``).  So the optimum and its path are the whole
sequence's, ``dp.exact_dp``'s, with ties going to the smallest index as there.  This buys:

- **Speed.** Each window is padded to its own largest candidate count, rounded up by ``bucket``,
  not to the sequence's.  Real walks keep from 26 to 768 candidates a frame, and a stage's work
  is ``M^3`` (``M^2`` x the rows visited in the bounded DP).
- **Memory.** ``build(s, e)`` makes a window's graph when the forward pass reaches it, so a long
  recording never holds all its candidates at once.  The back-pointers (and ``build``'s extra and
  entry values) of the *latest* windows are kept up to ``budget`` bytes: when a new window does
  not fit, the oldest kept ones are dropped, so the dropped windows are always the first ones.
  Before a window is dropped, the kept windows' back-pointers are compressed (``Packed``): in a
  pruned window most nodes are off every optimal path and point at candidate 0 (95-97 % on a
  Bandai walk of 400-768 candidates a frame, which zlib's fastest level makes 165-200 times
  smaller at about 3 ms a frame), so a recording of thousands of frames keeps them all.
  The backtrack meets the kept windows first and frees them as it passes; for the dropped ones it
  calls ``build`` again and reruns the forward pass, a group of ``GROUP`` windows at a time, from
  the values the group began with, which wait in a temporary file (``_memory.Spill``: ``M^2``
  floats every ``GROUP x (length - 2)`` frames).  The windows held at once are then at most
  ``budget`` bytes or ``GROUP`` windows, whichever is more (not their sum), whatever the
  recording's length.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from typing import Callable, NamedTuple

import numpy as np

from .. import _memory, _progress
from .._errors import Result
from .bounded_dp import bounded_forward
from .cost_to_go import ABS, REL
from .dp import forward
from .failure import failed_path, no_path_error

#: Frames per window.  Measured on CMU walks (``python -m benchmarks e2e``): 32 frames keep a
#: window's largest candidate count near the typical one, while a window's fixed cost (a
#: dispatch, the bounded DP's tables) stays small.
WINDOW = 32

#: Bytes of back-pointers and window extras the forward pass keeps for the backtrack; windows
#: beyond it are rebuilt there.  A window of 32 frames at 768 candidates a frame takes 44 MB,
#: so 60 frames of a front or side view (up to 768-896 candidates) still need no rebuild; at
#: 250 candidates a frame the budget holds about 600 frames.
BUDGET = 128 * 2**20

#: Windows beyond the budget keep their entry values only every ``GROUP`` windows; the backtrack
#: reruns a group's forward pass from its first window's values, keeping the group's back-pointers
#: while it walks back through them.
GROUP = 8


#: Bytes of built windows ``Cached`` keeps for the passes after the first.  60 frames of a front
#: view (two windows of up to 768 candidates) take about 170 MB with float32 transitions.
GRAPH_BUDGET = 256 * 2**20


class Cached:
    """``build`` with its windows kept, so that the passes after the first (the cost to go's
    backward pass and beam, the DP's forward pass, its backtrack) do not build them again, while
    they all fit in ``budget`` bytes.  Once they do not, none is kept from then on: a long
    recording builds each window once a pass, and its memory stays bounded.  The transitions are
    cast to ``dtype`` (the DP kernel's), kept or not, so that every call gives the same arrays.
    ``budget``: bytes (default ``GRAPH_BUDGET``); ``on = False`` keeps no more windows."""

    def __init__(self, build: Callable, budget: int | None = None, dtype=None):
        self._build, self._budget, self._dtype = build, GRAPH_BUDGET if budget is None else budget, dtype
        self._kept, self._size, self._frames, self.on = {}, 0, 0, True

    def __call__(self, s: int, e: int):
        out = self._kept.get((s, e))
        if out is not None:
            return out
        ab, pair, unary, extra = self._build(s, e)
        if self._dtype is not None:
            pair = np.asarray(pair, self._dtype)
        out = (ab, pair, unary, extra)
        if self.on:
            self._size += _nbytes(out)
            self._frames += e - s
            if self._size <= self._budget:
                self._kept[(s, e)] = out
            else:
                self.clear()
                self.on = False
        return out

    def fits(self, frames: int) -> bool:
        """Whether ``frames`` frames would fit the budget, at the kept windows' bytes a frame."""
        return self._frames > 0 and self._size / self._frames * frames <= self._budget

    def clear(self) -> None:
        """Drop every window kept."""
        self._kept, self._size, self._frames = {}, 0, 0
        _memory.release()


def bucket(m: int) -> int:
    """``m`` rounded up to 8, 10, 12 or 14 times a power of two up to 128, and to a multiple of
    32 beyond: at most 25 % padding, and few distinct shapes to compile."""
    if m > 128:
        return -(-m // 32) * 32
    k = 0
    while True:
        for q in (8, 10, 12, 14):
            if q << k >= m:
                return q << k
        k += 1


def spans(n: int, length: int = WINDOW) -> list[tuple[int, int]]:
    """The windows ``[(s, e), ...]`` of ``n`` frames: ``length`` frames each (the last may be
    shorter), consecutive windows sharing two frames.  Every window has at least 3 frames."""
    if length < 3:
        raise ValueError(f"a window needs at least 3 frames, got {length}")
    out, s = [], 0
    while True:
        e = min(n, s + length)
        out.append((s, e))
        if e == n:
            return out
        s = e - 2


@dataclasses.dataclass(frozen=True)
class WindowedStats:
    """How the windowed DP ran.

    spans : list of (first frame, end frame)    the windows
    methods : list of str                     "full" or "bounded", per window
    padded : list of int                      the candidate count each window ran at
    rebuilt : int                             windows whose graph the backtrack built again
    held : int                                the most bytes of windows' back-pointers, extras
                                              and entry values held at once (forward pass or
                                              backtrack)
    tries : int                               forward passes run: more than 1 where an upper
                                              bound of the pruning was below the optimum
    """

    spans: list
    methods: list
    padded: list
    rebuilt: int
    held: int = 0
    tries: int = 1

    @property
    def method(self) -> str:
        """"full", "bounded", or "full+bounded" when the windows differ."""
        return "+".join(x for x in ("full", "bounded") if x in self.methods)


class WindowedDPResult(NamedTuple):
    """``cost, path, stats = windowed_dp(...)``: ``exact_dp``'s ``(cost, path)`` (+inf and -1
    in every frame when no path is feasible) and the ``WindowedStats``."""

    cost: float
    path: np.ndarray
    stats: WindowedStats

    @property
    def result(self) -> Result:
        return Result.successful if math.isfinite(self.cost) else Result.no_path


@dataclasses.dataclass
class _Window:
    s: int
    e: int
    method: str
    padded: int
    v_in: object                 # entry values [m, m]: a kept window's, or a group's first's
    #                              (a ``_memory.Spilled``); None for window 0 and the others
    back: "np.ndarray | Packed | None"
    extra: object
    first: bool = False          # the first window of a group rebuilt together (``GROUP``)

    @property
    def nbytes(self) -> int:
        return _nbytes(self.back) + _nbytes(self.extra) + _nbytes(self.v_in)


class Packed:
    """An integer array kept zlib-compressed (the fastest level); ``array()`` gives it back."""

    def __init__(self, a: np.ndarray):
        self.shape, self.dtype, self.data = a.shape, a.dtype, zlib.compress(np.ascontiguousarray(a).data, 1)

    @property
    def nbytes(self) -> int:
        return len(self.data)

    def array(self) -> np.ndarray:
        return np.frombuffer(zlib.decompress(self.data), self.dtype).reshape(self.shape)


def _pack(kept: list, size: int, budget: int) -> int:
    """Compress the back-pointers of the ``kept`` windows, oldest first, until ``size`` (their
    bytes) is within ``budget``; returns the new size."""
    for w in kept:
        if size <= budget:
            break
        if isinstance(w.back, np.ndarray):
            before = w.back.nbytes
            w.back = Packed(w.back)
            size -= before - w.back.nbytes
    return size


def _run(method: str, ab, pair, unary, dt, dtype, v_in, padded, prune=None):
    """One window's forward pass: ``(V_last [m, m], back [w-2, m, m])``; ``prune = (CostToGo of
    the window, ub)`` for a bounded window."""
    if method == "bounded":
        togo, ub = prune if prune is not None else (None, math.inf)
        v_last, back, _, _ = bounded_forward(ab, pair, unary, dt, dtype, v0=v_in, m_pad=padded, togo=togo, ub=ub)
    else:
        v_last, back = forward(ab, pair, unary, dt, dtype, v0=v_in, m_pad=padded)
    small = np.int16 if ab.shape[-1] <= np.iinfo(np.int16).max else np.int32
    return v_last, back.astype(small)


def _fit(v: np.ndarray, m: int) -> np.ndarray:
    """The values over the shared node ``[m', m']`` re-padded (+inf) or cut to this window's ``m``:
    the entries cut are padding, +inf, since the shared frames have at most ``m`` candidates."""
    k = v.shape[0]
    if k >= m:
        return np.ascontiguousarray(v[:m, :m])
    return np.pad(v, ((0, m - k), (0, m - k)), constant_values=np.inf)


def _nbytes(x) -> int:
    if isinstance(x, np.ndarray):
        return x.nbytes
    if isinstance(x, dict):
        return sum(_nbytes(v) for v in x.values())
    if isinstance(x, (tuple, list)):
        return sum(_nbytes(v) for v in x)
    return getattr(x, "nbytes", 0)


def windowed_dp(n: int, build: Callable, dt: float, *, length: int = WINDOW, method: str = "auto",
                bounded_from: int = 64, budget: int | None = None, dtype=None, throw: bool = True,
                take: Callable | None = None, progress=None, label: str = "exact DP",
                togo=None) -> WindowedDPResult:
    """The exact optimum of an ``n``-frame sequence whose graph ``build`` makes a window at a time.

    Parameters
    ----------
    build : callable(s, e) -> (ab [w, 17, 3, m], pair [w-1, m, m], unary [w, m], extra)
        The graph of frames ``s .. e-1`` (``w = e - s``), in ``exact_dp``'s layout, at the
        window's own candidate count ``m`` (a frame's candidates keep their indices in every
        window); ``extra`` is the caller's, handed back to ``take``.  It must give the same
        arrays each time it is called for a window.
    method : "full", "bounded" or "auto" (bounded from ``bounded_from`` candidates a window on)
    budget : bytes of back-pointers and extras kept for the backtrack (default ``BUDGET``; see
        the module's docstring)
    take : callable(s, e, extra, path int64[w]), optional
        Called once per window as the backtrack passes it, last window first, with the path's
        candidates in frames ``s .. e-1``.
    togo : ``cost_to_go.CostToGo`` of all ``n`` frames, optional
        Prune the bounded windows by it, below ``togo.upper``, a real path's cost: the optimum and
        its path are then the unpruned DP's.  Should the optimum found lie above that bound (it
        cannot, but for rounding), the forward pass runs again unpruned (``stats.tries``).
    progress : ``_progress`` protocol; stage ``label`` counts the frames of the forward pass,
        stage "backtrack" those of the windows built again
    throw : as ``exact_dp``'s

    Returns ``WindowedDPResult(cost, path, stats)``: the cost in the kernel's dtype and
    ``int64[n]`` candidate indices, as ``exact_dp``.
    """
    tries = (math.inf,) if togo is None or not math.isfinite(togo.upper) else (togo.upper, math.inf)
    for k, ub in enumerate(tries):
        last = k == len(tries) - 1
        prune = None if not math.isfinite(ub) else (togo, ub)
        with _memory.Spill() as store:
            res = _windowed_dp(n, build, dt, length, method, bounded_from, BUDGET if budget is None else budget,
                               dtype, throw and last, take, progress, label, store, prune)
        if res is not None and (last or math.isfinite(res.cost)):
            return res._replace(stats=dataclasses.replace(res.stats, tries=k + 1))
    raise AssertionError("the last try prunes nothing")       # pragma: no cover


def _windowed_dp(n, build, dt, length, method, bounded_from, budget, dtype, throw, take, progress, label,
                 store, prune=None) -> WindowedDPResult | None:
    """One forward pass and the backtrack; with ``prune = (togo, ub)``, None when the optimum
    found lies above ``ub`` (it is then not proven), before the backtrack calls ``take``."""
    windows = spans(n, length)
    tick = _progress.stage(progress, label, n)
    done, kept, v, dropped, held = [], [], None, 0, 0
    cut = None if prune is None else (prune[0], prune[1] * (1 + REL) + ABS)
    for s, e in windows:
        ab, pair, unary, extra = build(s, e)
        m = ab.shape[-1]
        how = method if method != "auto" else ("bounded" if m >= bounded_from else "full")
        v_in = None if v is None else _fit(v, m)
        padded = bucket(m)
        here = None if cut is None or how != "bounded" else (cut[0].window(s, e, m), cut[1])
        v, back = _run(how, ab, pair, unary, dt, dtype, v_in, padded, here)
        if not np.isfinite(v).any():
            if prune is not None:
                return None
            if throw:
                raise (no_path_error(pair) if v_in is None else
                       no_path_error(pair[1:], first=s + 1, reach=np.isfinite(v_in).any(0)))
            return WindowedDPResult(np.inf, failed_path(n), WindowedStats(windows, [], [], 0))
        w = _Window(s, e, how, padded, v_in, back, extra)
        kept.append(w)
        done.append(w)
        size = _pack(kept, sum(x.nbytes for x in kept), budget)
        held = max(held, size)
        while kept and size > budget:                       # drop the oldest: a prefix of the windows
            old = kept.pop(0)
            size -= old.nbytes
            old.first = dropped % GROUP == 0
            old.back = old.extra = None
            old.v_in = store.put(old.v_in) if old.first and old.v_in is not None else None
            dropped += 1
        _memory.release()
        if tick is not None:
            tick(e - (s if v_in is None else s + 2))
    flat = int(np.argmin(v))
    cost = float(v.flat[flat])
    if prune is not None and not cost <= cut[1]:
        return None
    path = np.zeros(n, dtype=np.int64)
    path[n - 2], path[n - 1] = divmod(flat, v.shape[0])
    rebuilt = [w for w in done if w.back is None]
    again = _progress.stage(progress, "backtrack", sum(w.e - w.s for w in rebuilt)) if rebuilt else None
    for k in range(len(done) - 1, -1, -1):
        w = done[k]
        if w.back is None:
            held = max(held, _rerun(done, k, build, dt, dtype, again, cut))
        back = w.back.array() if isinstance(w.back, Packed) else w.back
        b, c = path[w.e - 2], path[w.e - 1]
        for j in range(w.e - w.s - 3, -1, -1):
            a = int(back[j, b, c])
            path[w.s + j] = a
            b, c = a, b
        if take is not None:
            take(w.s, w.e, w.extra, path[w.s:w.e].copy())
        w.back = w.extra = w.v_in = back = None           # free as the backtrack passes
    _memory.release()
    stats = WindowedStats(windows, [w.method for w in done], [w.padded for w in done], len(rebuilt), held)
    return WindowedDPResult(cost, path, stats)


def _rerun(done: list, k: int, build, dt, dtype, again, cut=None) -> int:
    """Rebuild the group of windows that ends with window ``k``: its graphs, and its forward pass
    from the entry values of its first window, keeping each window's back-pointers and extra.
    Returns the bytes the windows up to ``k`` then hold (the group's)."""
    g = k
    while not done[g].first:
        g -= 1
    v = None
    for w in done[g:k + 1]:
        ab, pair, unary, w.extra = build(w.s, w.e)
        if w.first:                                  # None (window 0), or read back from the spill
            v_in = w.v_in.load() if isinstance(w.v_in, _memory.Spilled) else w.v_in
        else:
            v_in = _fit(v, ab.shape[-1])
        here = None if cut is None or w.method != "bounded" else (cut[0].window(w.s, w.e, ab.shape[-1]), cut[1])
        v, w.back = _run(w.method, ab, pair, unary, dt, dtype, v_in, w.padded, here)
        _memory.release()
        if again is not None:
            again(w.e - w.s)
    return sum(x.nbytes for x in done[:k + 1])
