"""Compiled programs kept across processes: ``jax.export`` of a jitted function, serialised beside
JAX's persistent compilation cache.

With the persistent cache filled, a later process still traces and lowers every program before
the cache can answer, and for the refinement's optimistix solve that is most of a cached run:
4.4 s of a 60-frame run's 8.9 s (``RESULTS.md``, 2026-12-24, "a cached run without tracing").  A
stored program is deserialised instead, and calling it lowers only a call of the stored module,
which the persistent cache then compiles from its entry: 0.9 s.

``program(name, fn, args)`` compiles ``fn(*args)`` for ``args``' shapes.  The store is
``<JAX's compilation cache folder>/gaitjax-programs``, used only while that cache is on (the
command line's default; never under pytest unless a test names a folder).  A program is stored
under its name, a hash of the code that traced it (this package's sources and the versions of
jax, jaxlib, equinox, optimistix and lineax) and a hash of its arguments' shapes and dtypes and
its statics, so changed code or shapes never load a stale program; storing a program removes
the same name's programs of other code.  ``args`` and the outputs must be pytrees of arrays in
tuples, lists and dicts (what ``jax.export`` serialises): callers flatten their own nodes.  A
file that cannot be read, or a store that cannot be written, falls back to compiling as usual.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import pathlib
import tempfile

import jax
import jax.numpy as jnp
import numpy as np

#: The store's folder inside JAX's compilation cache folder.
FOLDER = "gaitjax-programs"
_SUFFIX = ".jaxexport"


def store_folder() -> str | None:
    """The store's folder, or None while JAX's persistent compilation cache is off."""
    cache = jax.config.jax_compilation_cache_dir
    if not (jax.config.jax_enable_compilation_cache and cache):
        return None
    return os.path.join(cache, FOLDER)


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """A hash of what traces a program: this package's sources and the tracing libraries' versions."""
    h = hashlib.sha256()
    for dist in ("jax", "jaxlib", "equinox", "optimistix", "lineax"):
        try:
            h.update(f"{dist}={importlib.metadata.version(dist)};".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{dist}=none;".encode())
    root = pathlib.Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _signature(name: str, args, statics) -> str:
    """A hash of a program's arguments (tree, shapes, dtypes), statics and the JAX set-up."""
    leaves, tree = jax.tree_util.tree_flatten(args)
    text = repr((name, str(tree), [(tuple(x.shape), str(x.dtype)) for x in leaves], statics,
                 bool(jax.config.jax_enable_x64), jax.default_backend()))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _load(path: str):
    """The exported program stored at ``path``, or None where there is none or it cannot be read."""
    try:
        with open(path, "rb") as f:
            blob = f.read()
        return jax.export.deserialize(bytearray(blob))
    except Exception:                                   # missing, truncated, another format: export anew
        return None


def _store(folder: str, name: str, path: str, exported) -> None:
    """Write ``exported`` to ``path`` atomically and remove ``name``'s programs of other code."""
    try:
        blob = exported.serialize()
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
        for other in pathlib.Path(folder).glob(f"{name}-*{_SUFFIX}"):
            if not other.name.startswith(f"{name}-{code_hash()}-"):
                other.unlink(missing_ok=True)
    except Exception:                                   # read-only or full store, no flatbuffers: skip
        pass


def program(name: str, fn, args: tuple, statics=(), folder: str | None = None):
    """``fn`` compiled for ``args`` (a tuple of pytrees of arrays): a callable of arrays of the
    same shapes.  ``statics``: whatever else ``fn`` depends on (its closure's constants), hashed
    into the store's key.  ``folder``: the store (default: ``store_folder()``, so none while the
    persistent cache is off)."""
    folder = store_folder() if folder is None else folder
    if folder is None:
        return jax.jit(fn).lower(*args).compile()
    path = os.path.join(folder, f"{name}-{code_hash()}-{_signature(name, args, statics)}{_SUFFIX}")
    exported = _load(path)
    if exported is None:
        exported = _export(fn, args)
        if exported is None:
            return jax.jit(fn).lower(*args).compile()
        _store(folder, name, path, exported)
    return jax.jit(exported.call).lower(*args).compile()


#: LAPACK's Householder products, which optimistix's Levenberg-Marquardt reaches through lineax's
#: QR (the head pose's and the feet's solves): ``jax.export`` refuses them because their ABI may
#: change between jaxlib versions.  A stored program is only ever loaded by the versions that
#: wrote it (``code_hash``), so that guarantee is not needed here.
SAME_JAXLIB_ONLY = ("lapack_sormqr_ffi", "lapack_dormqr_ffi", "lapack_cunmqr_ffi", "lapack_zunmqr_ffi")


def on_device(x, dtype=None):
    """``x`` as a JAX array of ``dtype`` (default: JAX's default float width), a numpy input
    converted on the host.  ``jnp.asarray`` of a float64 numpy array to float32 runs a compiled
    conversion, one program per shape: 42 of the 63 programs of a cached 60-frame demo, each
    read from the persistent cache and lowered (``RESULTS.md``, 2026-12-25).  The host's cast
    rounds to nearest, as XLA's does, so the values are the same."""
    dtype = jnp.result_type(float) if dtype is None else jnp.dtype(dtype)
    if isinstance(x, jax.Array):
        return jnp.asarray(x, dtype=dtype)
    return jax.device_put(np.asarray(x, dtype=dtype))     # jnp.asarray compiles a copy ("stage") per shape


class Programs:
    """``fn`` compiled by ``program`` once per its arguments' shapes and dtypes, and kept for the
    process: ``Programs(name, fn)(args)`` is the compiled callable for ``args``."""

    def __init__(self, name: str, fn):
        self.name, self.fn, self.compiled = name, fn, {}

    def __call__(self, args: tuple):
        key = tuple((x.shape, str(x.dtype)) for x in jax.tree_util.tree_leaves(args))
        if key not in self.compiled:
            self.compiled[key] = program(self.name, self.fn, args)
        return self.compiled[key]


def _export(fn, args):
    """``jax.export`` of ``fn`` for ``args``, or None where it cannot be exported (a custom call
    without a compatibility guarantee beyond ``SAME_JAXLIB_ONLY``, or a host callback)."""
    checks = [jax.export.DisabledSafetyCheck.custom_call(t) for t in SAME_JAXLIB_ONLY]
    try:
        return jax.export.export(jax.jit(fn), disabled_checks=checks)(*args)
    except Exception:
        return None
