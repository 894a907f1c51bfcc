"""The optional test dependencies (the ``test`` extra's OpenSim, ezc3d, bvhio, OpenCV, ...) and
Chromium (which ``.ci/run`` installs from Debian's packages).

Where one is missing the test skips with the reason, so that the suite runs on a platform without
it (OpenSim has wheels for CPython 3.11-3.13 on x86-64 Linux, macOS and Windows only).  Under
``GAITJAX_REQUIRE_EXTRAS=1``, which ``.ci/run`` sets, a missing one fails instead: in CI a skip
would hide an install that broke.  ``.ci/run`` leaves ``chromium`` out of it where Debian's
package cannot be installed (``GAITJAX_REQUIRE_EXTRAS=python``)."""

import importlib
import os
import warnings

import pytest


def _required(kind: str) -> bool:
    value = os.environ.get("GAITJAX_REQUIRE_EXTRAS", "")
    return value == "1" or (kind == "python" and value == "python")


def missing(reason: str, kind: str = "python"):
    """Skip the test with ``reason``, or fail it where CI requires this ``kind`` of extra
    (``"python"``: a package of the test extra; ``"browser"``: Chromium)."""
    if _required(kind):
        pytest.fail(f"{reason} (GAITJAX_REQUIRE_EXTRAS={os.environ['GAITJAX_REQUIRE_EXTRAS']}: required here)")
    pytest.skip(reason)


def extra(name: str):
    """The module ``name`` of the test extra, imported with its import-time warnings silenced
    (OpenSim's SWIG bindings warn); ``missing`` where it does not import."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return importlib.import_module(name)
    except ImportError as exc:
        missing(f"{name} is not installed ({exc}); pip install -e '.[test]'")
