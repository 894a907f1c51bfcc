"""Execute the committed notebooks with this interpreter's kernel, so they cannot rot."""

import json
import sys
from pathlib import Path

import pytest
from _extras import extra

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"

#: notebook -> (extra environment, texts its outputs must contain)
CASES = {
    "01_paper_walkthrough.ipynb": ({"JAX_ENABLE_X64": "1"},
                                   ("path 1: cost", "nodes expanded", "path 2")),
    "02_relaxation_and_refinement.ipynb": ({}, ("discrete MPJPE", "max length residual", "soft value",
                                                "relative gap", "final error mm")),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_notebook_is_committed_without_outputs(name):
    nb = json.loads((NOTEBOOKS / name).read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell.get("outputs") == [] and cell.get("execution_count") is None


@pytest.mark.parametrize("name", sorted(CASES))
def test_notebook_executes(name, tmp_path, monkeypatch):
    nbformat = extra("nbformat")
    nbclient = extra("nbclient")
    kernelspec = extra("ipykernel.kernelspec")
    # A kernel spec for *this* interpreter (the venv's python, fresh venvs included), found
    # through JUPYTER_PATH so nothing is installed outside the temporary folder.
    kernels = tmp_path / "jupyter" / "kernels"
    kernelspec.write_kernel_spec(str(kernels / "gaitjax-test"),
                                 overrides={"argv": [sys.executable, "-m", "ipykernel_launcher", "-f",
                                                     "{connection_file}"], "display_name": "gaitjax test"})
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    env, expected = CASES[name]
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    path = NOTEBOOKS / name
    nb = nbformat.read(str(path), as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name="gaitjax-test", timeout=300,
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    for needle in expected:
        assert needle in text, needle
