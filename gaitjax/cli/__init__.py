"""Command-line entry point: ``gaitjax <command> ...``.

Each command lives in its own module exposing ``add_parser(subparsers)`` (which sets
``func``); every error gaitjax raises on purpose (``GaitjaxError``: bad input, no candidate, no
path, a ``--strict`` refinement that did not converge) ends with one line on stderr and exit
status 2.  SIGINT, SIGTERM and SIGHUP end a run with one line and the shell's status 128 + the signal's number
(130, 143, 129), after the output writer has removed its temporary files: ``--out`` is left as
it was (``_Interrupts``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading

from .._errors import GaitjaxError
from ._cache import enable_compilation_cache

#: Modules that define commands, in the order ``--help`` lists them.
COMMANDS = ("gaitjax.cli.demo", "gaitjax.cli.paper", "gaitjax.cli.evaluate", "gaitjax.cli.reconstruct")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gaitjax",
        description="Knowledge-guided 3-D gait from one camera (Chen & Lee 1992), in JAX, "
        "with an exact-search verifier.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return parser


class Interrupted(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP, raised in the main thread as a ``KeyboardInterrupt``, so that
    every ``finally`` and ``except BaseException`` (the output writer's clean-up) runs."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: The signals ``main`` turns into ``Interrupted`` (SIGTERM's and SIGHUP's default action would
#: kill the process before the output writer removes its temporary files).
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class _Interrupts:
    """The signal handlers and the unraisable-exception hook of one ``main`` call.

    Python runs a signal's handler at the next bytecode of the main thread, which may be inside
    a garbage-collection callback (JAX registers one) or a ``__del__``: there an exception is
    "ignored" -- printed with a traceback and dropped, and the run would go on.  The hook keeps
    such an ``Interrupted`` off stderr and sends the signal again 50 ms later, when the
    interrupted code has returned."""

    def __init__(self):
        self.done = False
        self.old_hook = sys.unraisablehook
        self.old = {}

    def handler(self, signum, frame):
        if not self.done:               # a late copy of the signal once main has caught one
            raise Interrupted(signum)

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
        self.installed = threading.current_thread() is threading.main_thread()  # only it can set handlers
        if self.installed:
            self.old = {s: signal.signal(s, self.handler) for s in SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
            sys.unraisablehook = self.unraisable
        return self

    def __exit__(self, *exc):
        self.done = True
        if self.installed:
            for s, handler in self.old.items():
                signal.signal(s, signal.SIG_DFL if handler is None else handler)  # None: set outside Python
            sys.unraisablehook = self.old_hook


def main(argv: list[str] | None = None) -> int:
    with _Interrupts() as interrupts:
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
            enable_compilation_cache()  # per-user XLA cache: a second run skips compilation
            try:
                return int(args.func(args) or 0)
            except GaitjaxError as exc:
                print(f"gaitjax {args.command}: error: {exc}", file=sys.stderr)
                return 2
        except KeyboardInterrupt as exc:
            interrupts.done = True
            signum = getattr(exc, "signum", signal.SIGINT)
            print(f"gaitjax: interrupted by {signal.Signals(signum).name}", file=sys.stderr)
            return 128 + signum


def entry() -> None:
    """The ``gaitjax`` console script and ``python -m gaitjax.cli``: ``main``, then exit.

    After an interrupt the process ends at once (``os._exit``, stdout and stderr flushed),
    without the interpreter's finalisation: a compilation cut short leaves XLA's threads in a
    state that crashes it (SIGSEGV, seen when SIGINT hit ``compile_or_get_cached``).  The
    output writer and every ``finally`` have run by then.
    """
    code = main()
    if code in {128 + s for s in SIGNALS}:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
