"""Execute notebooks/02_relaxation_and_refinement.ipynb with this interpreter's kernel."""

import json
import sys
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "02_relaxation_and_refinement.ipynb"


def test_notebook_is_committed_without_outputs():
    nb = json.loads(NOTEBOOK.read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell.get("outputs") == [] and cell.get("execution_count") is None


def test_notebook_executes(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    kernelspec = pytest.importorskip("ipykernel.kernelspec")
    # A kernel spec for *this* interpreter (the venv's python, fresh venvs included), found
    # through JUPYTER_PATH so nothing is installed outside the temporary folder.
    kernels = tmp_path / "jupyter" / "kernels"
    kernelspec.write_kernel_spec(str(kernels / "gaitjax-test"),
                                 overrides={"argv": [sys.executable, "-m", "ipykernel_launcher", "-f",
                                                     "{connection_file}"], "display_name": "gaitjax test"})
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(str(NOTEBOOK), as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name="gaitjax-test", timeout=300,
                                     resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "discrete MPJPE" in text and "max length residual" in text
    assert "soft value" in text and "relative gap" in text
    assert "final error mm" in text
