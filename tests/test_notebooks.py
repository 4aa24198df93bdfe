"""The notebooks in notebooks/ run top to bottom in a clean kernel, in their short (CI) mode.

Every `*.ipynb` there is picked up. A cell that raises — including each notebook's final cell of
assertions on the numbers its prose states — fails the test. Each runs, as a user would, from a
folder holding a copy of the committed full-mode figures, with no `C4DRAKE_FIGURE_DIR`: short mode
must write elsewhere and leave that copy byte for byte as it was.
"""

import hashlib
import shutil
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))


def _digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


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
    from c4drake.paper.claims import SHORT_FIGURE_DIR

    monkeypatch.setenv("C4DRAKE_NOTEBOOK_SHORT", "1")
    monkeypatch.delenv("C4DRAKE_FIGURE_DIR", raising=False)
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    committed = tmp_path / "figures"
    shutil.copytree(NOTEBOOK_DIR / "figures", committed)
    before = _digests(committed)
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()                        # raises CellExecutionError on the first failing cell
    assert _digests(committed) == before, f"{path.name} (short mode) changed the full-mode figures"
    assert list((tmp_path / SHORT_FIGURE_DIR).glob("*.png")), f"{path.name} wrote no figure"
