"""How the searches report failure (docs/design.md, "Failure").

Every search takes ``throw: bool = True``.  A search that finds no path raises ``NoPathError``
with ``throw=True``; with ``throw=False`` it returns its usual result object, with
``Result.no_path`` in its ``result``, a cost of +inf and a path of -1 in every frame.  These
helpers build that error and that path, so that each search words them the same way.
"""

from __future__ import annotations

import numpy as np

from .._errors import NoPathError, Result


def failed_path(frames: int) -> np.ndarray:
    """The path of a search that found none: ``int64[frames]`` of -1 (the padding label)."""
    return np.full(int(frames), -1, dtype=np.int64)


def dead_stage(allowed, reach=None) -> int | None:
    """The first stage j (frame j to frame j + 1) that no path from frame 0 gets through.

    ``allowed [S, M, M]`` is True where the edge from candidate a of frame j to candidate b of
    frame j + 1 exists; the candidates of frame 0 are all reachable, or those where ``reach
    bool[M]`` is True.  None when every frame has a reachable candidate (then the search failed
    on infinite costs, not on the graph).
    """
    allowed = np.asarray(allowed, dtype=bool)
    reach = np.ones(allowed.shape[1], dtype=bool) if reach is None else np.asarray(reach, dtype=bool)
    for j in range(allowed.shape[0]):
        reach = np.any(reach[:, None] & allowed[j], axis=0)
        if not reach.any():
            return j
    return None


def no_path_error(pair, who: str = "", first: int = 0, reach=None) -> NoPathError:
    """The ``NoPathError`` of a search on transitions ``pair [N-1, M, M]`` (+inf forbidden) that
    found no path, naming the first stage no allowed transition gets through; ``who`` (e.g.
    ``"sequence 2"``) prefixes the message.  ``first``: the sequence's frame that ``pair``
    starts at; ``reach``: as ``dead_stage``'s (a window of a longer search, ``windowed``)."""
    j = dead_stage(np.isfinite(np.asarray(pair, dtype=np.float64)), reach)
    return NoPathError(_prefix(who) + _why(None if j is None else j + first))


def no_path_error_dense(C, who: str = "") -> NoPathError:
    """As ``no_path_error``, for a dense triple-cost tensor ``C [N-2, M, M, M]`` (+inf forbids a
    triple): the first stage whose biframe nodes no finite triple reaches."""
    fin = np.isfinite(np.asarray(C, dtype=np.float64))
    reach = np.ones(fin.shape[1:3], dtype=bool)         # biframe nodes (a, b) of frames 0, 1
    for i in range(fin.shape[0]):
        reach = np.any(reach[:, :, None] & fin[i], axis=0)   # nodes (b, c) of frames i + 1, i + 2
        if not reach.any():
            return NoPathError(_prefix(who) + f"no path through the biframe graph: no finite triple cost "
                               f"reaches frame {i + 2} (stage {i} of C)")
    return NoPathError(_prefix(who) + Result.no_path.value)


def _prefix(who: str) -> str:
    return f"{who}: " if who else ""


def _why(j: int | None) -> str:
    if j is None:
        return "no path through the biframe graph: every path has an infinite cost"
    return (f"no path through the biframe graph: no allowed transition reaches frame {j + 1} from "
            f"frame {j} (stage {j} has no edge)")
