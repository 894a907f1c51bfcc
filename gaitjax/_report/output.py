"""Output files that appear whole or not at all, with the permissions the user's umask gives."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .._errors import InputError


def _umask() -> int:
    """The process's umask (``os.umask`` can only be read by setting it, so set it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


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
    stays untouched unless the new one is complete.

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
            try:
                staged.append((_stage(path, data, mode), path))
            except OSError as exc:
                raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
        for tmp, path in staged:
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
        raise
