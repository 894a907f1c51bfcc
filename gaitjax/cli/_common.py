"""Pieces the commands share: options, output folders, progress, JSON on stdout."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from .._errors import InputError


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative number, got {text!r}")
    return v


def int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"expected an integer >= {lo}, got {v}")
        return v
    return parse


def output_dir(out: str | None, prefix: str) -> Path:
    """The output folder: ``out`` (created if missing) or a fresh ``prefix-<time>`` folder."""
    if out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        path = Path(f"{prefix}-{stamp}")
        n = 1
        while path.exists():
            n += 1
            path = Path(f"{prefix}-{stamp}-{n}")
    else:
        path = Path(out)
        if path.exists() and not path.is_dir():
            raise InputError(f"--out {out}: exists and is not a folder")
    return path


def make_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder {path}: {exc.strerror}") from None
    return path


class Progress:
    """A tqdm bar on stderr, or nothing with ``quiet``."""

    def __init__(self, total: int, desc: str, quiet: bool):
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=False, unit="frame")

    def __call__(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def log(msg: str, quiet: bool = False) -> None:
    if not quiet:
        print(msg, file=sys.stderr)


def print_json(obj) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()
