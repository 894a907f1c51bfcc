"""Command-line entry point: ``gaitjax <command> ...``.

Each command lives in its own module exposing ``add_parser(subparsers)`` (which sets
``func``); every error gaitjax raises on purpose (``GaitjaxError``: bad input, no candidate, no
path, a ``--strict`` refinement that did not converge) ends with one line on stderr and exit
status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    enable_compilation_cache()  # per-user XLA cache: a second run skips compilation
    try:
        return int(args.func(args) or 0)
    except GaitjaxError as exc:
        print(f"gaitjax {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gaitjax: interrupted", file=sys.stderr)
        return 130
