"""The notebooks in notebooks/ run top to bottom in a clean kernel, in their short (CI) mode.

Every `*.ipynb` there is picked up. A cell that raises — including each notebook's final cell of
assertions on the numbers its prose states — fails the test. The notebooks write their figures to
a temporary folder here (`C4DRAKE_FIGURE_DIR`), so the committed ones in notebooks/figures stay.
"""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))


def test_notebooks_are_found():
    assert NOTEBOOKS, f"no notebooks in {NOTEBOOK_DIR}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), \
        f"{path.name} carries outputs: strip them before committing (see notebooks/README.md)"
    assert "assert" in code[-1].source, f"{path.name}: the last cell must assert the stated numbers"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path, monkeypatch):
    monkeypatch.setenv("C4DRAKE_NOTEBOOK_SHORT", "1")
    monkeypatch.setenv("C4DRAKE_FIGURE_DIR", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()                        # raises CellExecutionError on the first failing cell
    assert list(tmp_path.glob("*.png")), f"{path.name} wrote no figure"
