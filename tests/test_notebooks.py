"""The course notebooks: committed clean, and each one runs top to bottom in a fresh kernel.

CI executes every notebook in fast mode (``RLDT_FAST=1``: fewer trials and episodes, the same
steps), one test per notebook, so a change in the package that breaks a notebook fails here.
"""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAMES = sorted(path.name for path in NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
# Generous: a fast-mode notebook takes seconds to about a minute; a slow CI machine gets ten times that.
CELL_TIMEOUT_S = 600
NOTEBOOK_TIMEOUT_S = 900


def read(name: str):
    return nbformat.read(NOTEBOOKS / name, as_version=4)


def test_the_course_has_ten_numbered_notebooks():
    assert [name[:2] for name in NAMES] == [f"{number:02d}" for number in range(1, 11)], NAMES


@pytest.mark.parametrize("name", NAMES)
def test_notebook_is_committed_without_outputs_for_the_python3_kernel(name):
    notebook = read(name)
    nbformat.validate(notebook)
    assert notebook.metadata["kernelspec"]["name"] == "python3"
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, (
                f"{name}, cell {index} has outputs: clear them before committing "
                "(jupyter nbconvert --clear-output --inplace notebooks/*.ipynb)"
            )


@pytest.mark.parametrize("name", NAMES)
def test_notebook_ends_with_a_your_turn_pointing_at_an_exercise(name):
    markdown = "\n".join(cell.source for cell in read(name).cells if cell.cell_type == "markdown")
    assert "## Your turn" in markdown and "exercises/ex" in markdown, name


@pytest.mark.slow
@pytest.mark.timeout(NOTEBOOK_TIMEOUT_S)
@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs_top_to_bottom_in_fast_mode(name, monkeypatch):
    monkeypatch.setenv("RLDT_FAST", "1")  # the kernel inherits the environment
    notebook = read(name)
    client = nbclient.NotebookClient(
        notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}
    )
    client.execute()  # raises CellExecutionError, with the failing cell's traceback, if any cell fails
    errors = [output for cell in notebook.cells if cell.cell_type == "code"
              for output in cell.outputs if output.get("output_type") == "error"]
    assert not errors, errors
