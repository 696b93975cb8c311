"""The notebooks in ``notebooks/`` run top to bottom and are stored without outputs.

Each notebook asserts its own key facts in code, so executing it is a real test. They run
headless (the harness selects matplotlib's Agg backend) and offline, with the repository
root as the working directory, in the ``python3`` kernel.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
IDS = [p.stem for p in NOTEBOOKS]


def test_the_issue_notebooks_exist():
    names = {p.name for p in NOTEBOOKS}
    assert {
        "01_laplacian_trajectory_editing.ipynb",
        "02_multiresolution.ipynb",
        "03_wam4_obstacle_optimisation.ipynb",
        "04_constrained_optimiser.ipynb",
    } <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "a notebook without code cells tests nothing"
    for k, cell in enumerate(code):
        assert cell.outputs == [], f"code cell {k} has stored outputs"
        assert cell.execution_count is None, f"code cell {k} has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_executes(path, monkeypatch):
    # The kernelspec launches "python": make that the interpreter running the tests.
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        kernel_name="python3",
        timeout=300,
        resources={"metadata": {"path": str(ROOT)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert not errors
