"""Packaging: pyproject.toml lists every package, and the verifier installs as gaitjax_verify."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _listed() -> set[str]:
    text = (ROOT / "pyproject.toml").read_text()
    block = re.search(r"^packages = \[(.*?)\]", text, flags=re.M | re.S).group(1)
    return set(re.findall(r'"([\w.]+)"', block))


def test_every_package_is_listed():
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "gaitjax").rglob("__init__.py")}
    assert found | {"gaitjax_verify"} == _listed()


def test_the_verifier_installs_as_gaitjax_verify():
    import gaitjax_verify

    assert pathlib.Path(gaitjax_verify.__file__).parent.name in ("verify", "gaitjax_verify")
    assert "verify" not in _listed()
