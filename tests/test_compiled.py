"""Compiled programs stored across processes (``gaitjax/_compiled.py``): a stored program is
loaded instead of traced, gives the same answer to the last bit, and a stale, corrupt or
unexportable one falls back to compiling."""

import os
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaitjax import _compiled


def f(x, y):
    return {"s": jnp.sin(x) @ y, "n": jnp.sum(x * x)}


def _args(n=5):
    rng = np.random.default_rng(0)
    return jnp.asarray(rng.normal(size=(n, 3))), jnp.asarray(rng.normal(size=(3,)))


def test_a_stored_program_is_loaded_not_traced_and_gives_the_same_answer(tmp_path, monkeypatch):
    args = _args()
    want = jax.jit(f)(*args)
    first = _compiled.program("f", f, args, folder=str(tmp_path))
    files = list(tmp_path.glob("f-*.jaxexport"))
    assert len(files) == 1 and files[0].name.startswith(f"f-{_compiled.code_hash()}-")

    def no_export(*a, **kw):
        raise AssertionError("traced and exported again")

    monkeypatch.setattr(jax.export, "export", no_export)
    again = _compiled.program("f", f, args, folder=str(tmp_path))
    for got in (first(*args), again(*args)):
        assert jax.tree_util.tree_structure(got) == jax.tree_util.tree_structure(want)
        for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want)):
            assert np.array_equal(np.asarray(a), np.asarray(b))
    # other shapes, or other statics, are other programs
    monkeypatch.undo()
    _compiled.program("f", f, _args(7), folder=str(tmp_path))
    _compiled.program("f", f, args, statics=(1,), folder=str(tmp_path))
    assert len(list(tmp_path.glob("f-*.jaxexport"))) == 3


def test_a_corrupt_or_stale_program_is_replaced(tmp_path):
    args = _args()
    _compiled.program("f", f, args, folder=str(tmp_path))
    (path,) = tmp_path.glob("f-*.jaxexport")
    path.write_bytes(b"not a program")
    stale = tmp_path / "f-0123456789abcdef-0123456789abcdef.jaxexport"      # another version's code
    stale.write_bytes(b"old")
    other = tmp_path / "g-0123456789abcdef-0123456789abcdef.jaxexport"      # another program's
    other.write_bytes(b"old")
    got = _compiled.program("f", f, args, folder=str(tmp_path))(*args)
    assert np.array_equal(np.asarray(got["n"]), np.asarray(jax.jit(f)(*args)["n"]))
    assert jax.export.deserialize(bytearray(path.read_bytes())) is not None        # written anew
    assert not stale.exists() and other.exists()
    assert not list(tmp_path.glob("*.tmp"))


def test_what_cannot_be_exported_is_compiled_as_usual(tmp_path):
    def with_callback(x):
        return jax.pure_callback(lambda v: np.asarray(v) * 2.0, jax.ShapeDtypeStruct(x.shape, x.dtype), x)

    x = jnp.arange(4.0)
    got = _compiled.program("cb", with_callback, (x,), folder=str(tmp_path))(x)
    np.testing.assert_array_equal(np.asarray(got), 2.0 * np.arange(4.0))
    assert not list(tmp_path.iterdir())


def test_the_store_lives_in_the_persistent_cache_and_only_while_it_is_on(monkeypatch):
    def config(on, folder):
        return types.SimpleNamespace(jax_enable_compilation_cache=on, jax_compilation_cache_dir=folder)

    monkeypatch.setattr(_compiled.jax, "config", config(True, "/c"))
    assert _compiled.store_folder() == os.path.join("/c", _compiled.FOLDER)
    for on, folder in ((False, "/c"), (True, None), (True, "")):
        monkeypatch.setattr(_compiled.jax, "config", config(on, folder))
        assert _compiled.store_folder() is None


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_the_refinement_through_the_store_is_the_same_to_the_last_bit(tmp_path, monkeypatch):
    """The refinement's solve exported and stored gives the joints of the ordinary compiled solve
    exactly (that a stored program is then loaded, not traced, is the first test's)."""
    from gaitjax import synthetic_walk
    from gaitjax._continuous import refine as refine_module

    walk = synthetic_walk("front-right", frames=12, noise_px=1.0, seed=3)

    def run():
        return refine_module.refine(walk.joints3d, walk.joints2d, walk.body, walk.camera, walk.fps,
                                    head=False, rounds=1).joints3d

    plain = run()
    monkeypatch.setattr(_compiled, "store_folder", lambda: str(tmp_path))
    monkeypatch.setattr(refine_module, "_PROGRAMS", {})
    stored = run()
    assert len(list(tmp_path.glob("refine-solve-*.jaxexport"))) == 1
    assert np.array_equal(plain, stored)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_the_head_pose_and_the_feet_are_stored_loaded_and_the_same_to_the_last_bit(tmp_path, monkeypatch):
    """Both solves reach LAPACK's Householder products through lineax's QR, which ``jax.export``
    refuses unless told (``SAME_JAXLIB_ONLY``): they are stored, a later process's copy is loaded
    without tracing, and the head pose and the feet are those of the ordinary compiled solves."""
    from gaitjax import synthetic_walk
    from gaitjax._feet import fit as fit_module
    from gaitjax._feet.feet import reconstruct_feet
    from gaitjax._perception import headpose

    walk = synthetic_walk("front-right", frames=12, noise_px=1.0, seed=3)

    def run():
        pose = headpose.estimate_head_pose(walk.head2d, walk.head, walk.camera)
        feet = reconstruct_feet(walk.joints3d, walk.feet2d, walk.camera, walk.body, walk.fps, sigma_px=1.0)
        return [pose.R, pose.t, feet.stacked]

    plain = run()
    monkeypatch.setattr(_compiled, "store_folder", lambda: str(tmp_path))
    for module in (headpose, fit_module):
        monkeypatch.setattr(module._PROGRAMS, "compiled", {})
    stored = run()
    names = sorted(p.name.split("-" + _compiled.code_hash())[0] for p in tmp_path.glob("*.jaxexport"))
    assert names == ["feet-fit", "head-pose"]

    def no_export(*a, **kw):
        raise AssertionError("traced and exported again")

    monkeypatch.setattr(jax.export, "export", no_export)
    for module in (headpose, fit_module):
        monkeypatch.setattr(module._PROGRAMS, "compiled", {})
    loaded = run()
    for a, b, c in zip(plain, stored, loaded):
        assert np.array_equal(a, b, equal_nan=True) and np.array_equal(a, c, equal_nan=True)


def test_on_device_keeps_the_values_of_jax_s_own_conversion():
    """A float64 numpy array to float32, int32 and float64, a Python float and a JAX array: the
    values and dtypes of ``jnp.asarray``'s conversion."""
    x = np.random.default_rng(0).normal(size=(7, 5)) * 1e3
    for dtype in (jnp.float32, jnp.int32, jnp.float64):
        got = _compiled.on_device(x, dtype)
        assert got.dtype == dtype and np.array_equal(np.asarray(got), np.asarray(jnp.asarray(x, dtype=dtype)))
    assert _compiled.on_device(0.5).dtype == jnp.result_type(float)
    assert _compiled.on_device(jnp.arange(3.0), jnp.float32).dtype == jnp.float32


def test_on_device_compiles_nothing_for_numpy_inputs():
    """``jnp.asarray`` of a numpy array compiles a conversion (or a copy, "stage") per shape;
    ``on_device`` compiles none (checked through JAX's compile log)."""
    import logging

    records = []

    class Catch(logging.Handler):
        def emit(self, record):
            if "Compiling" in record.getMessage():
                records.append(record.getMessage())

    handler = Catch()
    logger = logging.getLogger("jax")
    logger.addHandler(handler)
    try:
        with jax.log_compiles(True):
            for shape in ((3, 11), (4, 13), (5, 17)):
                _compiled.on_device(np.zeros(shape), jnp.float32)
                _compiled.on_device(np.zeros(shape, np.float32))
            assert records == []
            jnp.asarray(np.zeros((6, 19)), dtype=jnp.float32)            # the check can fail
            assert records, "JAX's compile log did not show jnp.asarray's conversion"
    finally:
        logger.removeHandler(handler)
