"""tests/_extras.py: a missing extra skips a test, except where CI requires it (there it fails)."""

import pytest

from _extras import extra, missing


@pytest.mark.parametrize("env, kind, outcome", [
    (None, "python", pytest.skip.Exception), ("1", "python", pytest.fail.Exception),
    ("1", "browser", pytest.fail.Exception), ("python", "python", pytest.fail.Exception),
    ("python", "browser", pytest.skip.Exception), ("0", "python", pytest.skip.Exception)])
def test_a_missing_extra_skips_unless_ci_requires_it(monkeypatch, env, kind, outcome):
    if env is None:
        monkeypatch.delenv("GAITJAX_REQUIRE_EXTRAS", raising=False)
    else:
        monkeypatch.setenv("GAITJAX_REQUIRE_EXTRAS", env)
    with pytest.raises(outcome, match="why"):
        missing("why", kind)


def test_extra_imports_or_names_the_missing_package(monkeypatch):
    monkeypatch.delenv("GAITJAX_REQUIRE_EXTRAS", raising=False)
    assert extra("json").dumps([1]) == "[1]"
    with pytest.raises(pytest.skip.Exception, match="no_such_gaitjax_extra is not installed"):
        extra("no_such_gaitjax_extra")
