"""Exception types and the result codes of the searches (docs/design.md, "Failure").

Every error gaitjax raises on purpose is a ``GaitjaxError`` with one clear line; the command
line turns each into that line on stderr and exit status 2.  Beneath it:

- ``InputError`` (also a ``ValueError``): bad input, an error a user can cause; the message
  names the frame, joint, file or option and what is wrong.  ``NoCandidateError`` and
  ``NoPathError`` are the two ways the input can leave the search nothing to search.
- ``RefineError`` (also a ``RuntimeError``): the refinement did not converge and ``strict`` was
  asked for; not bad input (the answer it stopped at is usually usable).

``Result`` is what a search returns instead of raising when it is called with ``throw=False``.
"""

from __future__ import annotations

import enum


class GaitjaxError(Exception):
    """Base of every error gaitjax raises on purpose (one line, no traceback on the command line)."""


class InputError(GaitjaxError, ValueError):
    """Bad input: the message names the frame, joint, file or option and what is wrong."""


class NoCandidateError(InputError):
    """A frame where no candidate posture survives; names the frame and the last filter."""


class NoPathError(InputError):
    """No path through the biframe graph: names the stage (frame j to frame j + 1) left with no edge."""


class RefineError(GaitjaxError, RuntimeError):
    """The refinement did not converge and ``strict`` was asked for."""


class Result(enum.Enum):
    """How a search ended, as ``optimistix.RESULTS`` says how a solve ended.

    A search called with ``throw=True`` (the default) raises the matching error instead of
    returning anything but ``successful``; with ``throw=False`` it returns its result object
    with this code in ``result``, a cost of +inf and paths of -1 where it found none.  The
    value of each member is its one-line explanation.
    """

    successful = "successful"
    no_path = "no path through the biframe graph: every path uses a forbidden transition"
    max_paths_reached = "more paths lie within delta of the optimum than the search returns"
    not_converged = "the refinement stopped without converging"

    @property
    def ok(self) -> bool:
        """True for ``successful``."""
        return self is Result.successful
