"""The command line's signal handling: SIGINT, SIGTERM and SIGHUP as ``Interrupted`` in the
main thread (``main``), and ``check``, the checkpoint that ends a run whose interrupt some code
caught and dropped."""

from __future__ import annotations

import os
import signal
import sys
import threading


class Interrupted(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP, raised in the main thread as a ``KeyboardInterrupt``, so that
    every ``finally`` and ``except BaseException`` (the output writer's clean-up) runs."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: The signals ``main`` turns into ``Interrupted`` (SIGTERM's and SIGHUP's default action would
#: kill the process before the output writer removes its temporary files).
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

#: The ``_Interrupts`` of the ``main`` call that runs now, if any.
_ACTIVE: "_Interrupts | None" = None


def check() -> None:
    """The checkpoint: ``Interrupted`` if a signal came during this ``main`` call and its exception
    was lost on the way; nothing outside ``main``."""
    if _ACTIVE is not None:
        _ACTIVE.check()


class _Interrupts:
    """The signal handlers and the unraisable-exception hook of one ``main`` call.

    Python runs a signal's handler at the next bytecode of the main thread, which may be inside
    a garbage-collection callback (JAX registers one) or a ``__del__``: there an exception is
    "ignored" -- printed with a traceback and dropped, and the run would go on.  The hook keeps
    such an ``Interrupted`` off stderr and sends the signal again 50 ms later, when the
    interrupted code has returned."""

    def __init__(self):
        self.done = False
        self.pending: int | None = None  # the signal received and not yet seen to end the run
        self.old_hook = sys.unraisablehook
        self.old = {}

    def handler(self, signum, frame):
        if not self.done:               # a late copy of the signal once main has caught one
            self.pending = signum
            raise Interrupted(signum)

    def check(self) -> None:
        """Raise ``Interrupted`` again for a signal that came and has not ended the run: its
        exception was dropped by code that catches everything without telling (C extensions'
        callbacks can).  The progress bar's every step and ``_common.write_files`` call it (``check``)."""
        if self.pending is not None and not self.done and threading.current_thread() is threading.main_thread():
            raise Interrupted(self.pending)       # in the main thread only, where the handler raises

    def unraisable(self, u):
        if isinstance(u.exc_value, Interrupted):
            timer = threading.Timer(0.05, self.resend, (u.exc_value.signum,))
            timer.daemon = True
            timer.start()
        else:
            self.old_hook(u)

    def resend(self, signum: int) -> None:
        if not self.done:
            os.kill(os.getpid(), signum)

    def __enter__(self):
        global _ACTIVE
        _ACTIVE = self
        self.installed = threading.current_thread() is threading.main_thread()  # only it can set handlers
        if self.installed:
            self.old = {s: signal.signal(s, self.handler) for s in SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
            sys.unraisablehook = self.unraisable
        return self

    def __exit__(self, *exc):
        global _ACTIVE
        self.done = True
        if _ACTIVE is self:
            _ACTIVE = None
        if self.installed:
            for s, handler in self.old.items():
                signal.signal(s, signal.SIG_DFL if handler is None else handler)  # None: set outside Python
            sys.unraisablehook = self.old_hook
