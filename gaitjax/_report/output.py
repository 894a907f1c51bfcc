"""Output files that appear whole or not at all, with the permissions the user's umask gives."""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
from pathlib import Path

from .._errors import InputError


def _umask() -> int:
    """The process's umask (``os.umask`` can only be read by setting it, so set it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The signals whose Python handlers ``_signals_deferred`` holds back.
_DEFERRED = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextlib.contextmanager
def _signals_deferred():
    """Hold SIGINT, SIGTERM and SIGHUP back for the duration of the block, then deliver them.

    Creating a temporary file and recording its name, publishing the renames and removing
    the temporary files must not be cut in two by an interrupt (a rename half done mixes two
    results; a name not yet recorded is a leftover).  A signal that arrives meanwhile is
    recorded and re-raised with its own handler afterwards (``KeyboardInterrupt`` for SIGINT,
    the default action where no Python handler is set).  Outside the main thread, where
    handlers cannot be set, the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    old = {}
    for s in _DEFERRED:
        handler = signal.getsignal(s)
        if handler is not None and handler is not signal.SIG_IGN:  # None: a handler set outside Python
            old[s] = signal.signal(s, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(caught):
            signal.raise_signal(s)


def _stage(path: Path, data: bytes | str, mode: int) -> str:
    """Write ``data`` to a temporary file beside ``path`` with permissions ``mode``; its name.

    ``mkstemp`` creates the file 0600 whatever the umask; ``fchmod`` gives it the mode any
    other tool (``open(path, "w")``) would have given it, before ``os.replace`` publishes it.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb" if isinstance(data, bytes) else "w") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        os.unlink(tmp)
        raise
    return tmp


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write a file so that it either appears whole or not at all (mode ``0666 & ~umask``)."""
    write_outputs(Path(path).parent, {Path(path).name: data})


def write_outputs(out: Path, files: dict[str, bytes | str]) -> None:
    """Write every file of a result under the folder ``out``: all or none of them.

    Every file is first written in full to a temporary file beside its target; only when all
    were written (a full disk, a read-only folder or an interrupt fails here, and removes the
    temporary files) are they renamed over their targets, so an earlier result in ``out``
    stays untouched unless the new one is complete.  Interrupts (SIGINT, SIGTERM, SIGHUP) are
    held back while one file is staged, while the renames run and while the temporary files
    are removed, and delivered between those steps: ``out`` holds the earlier result or the
    whole new one, never a mixture or a temporary file.

    Raises
    ------
    InputError
        A file could not be written: names the file and the reason.
    """
    out = Path(out)
    mode = 0o666 & ~_umask()
    staged: list[tuple[str, Path]] = []
    try:
        for name, data in files.items():
            path = out / name
            with _signals_deferred():
                try:
                    staged.append((_stage(path, data, mode), path))
                except OSError as exc:
                    raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
        with _signals_deferred():
            for tmp, path in staged:
                try:
                    os.replace(tmp, path)
                except OSError as exc:
                    raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        with _signals_deferred():
            for tmp, _ in staged:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        raise
