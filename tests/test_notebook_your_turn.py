"""Notebook 8's "your tree learns the kick" cells with the course's own answers swapped in (RLDT_IMPL=solutions):
the student's RL-DT must then reproduce the reference exactly, episode for episode and tree for tree."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
SETUP_CELL = "08-01"  # imports, sizes, the fixed-ball table and its two best leg positions
YOUR_TURN = "08-yours-"


def your_turn_notebook():
    notebook = nbformat.read(NOTEBOOKS / "08_learning_to_kick.ipynb", as_version=4)
    cells = [cell for cell in notebook.cells if cell.get("id") == SETUP_CELL or cell.get("id", "").startswith(YOUR_TURN)]
    assert [c.id for c in cells][:2] == [SETUP_CELL, YOUR_TURN + "1"], "notebook 8 lost its set-up or your-turn cells"
    notebook.cells = cells
    return notebook


def outputs_of(cell):
    text = []
    for output in cell.outputs:
        if output.get("output_type") == "stream":
            text.append(output["text"])
        elif "data" in output:
            text.append(output["data"].get("text/plain", ""))
    return "\n".join(text)


def execute(notebook, monkeypatch, impl):
    monkeypatch.setenv("RLDT_FAST", "1")
    monkeypatch.setenv("RLDT_IMPL", impl)
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()
    return {cell.id: outputs_of(cell) for cell in notebook.cells if cell.cell_type == "code"}


@pytest.mark.slow
@pytest.mark.physics
@pytest.mark.timeout(600)
def test_with_the_solutions_your_rldt_reproduces_the_reference_exactly(monkeypatch):
    notebook = your_turn_notebook()
    # One more cell, for this test only: the comparison's verdicts, machine-readable.
    notebook.cells.append(nbformat.v4.new_code_cell(
        'print("VERDICT", identical, bool(yours_vs_reference["same model at the end"].all()), '
        '(yours_vs_reference["final leg (mm): yours"] == yours_vs_reference["final leg (mm): reference"]).all(), '
        'len(yours_vs_reference))', id="verdict"))
    outputs = execute(notebook, monkeypatch, "solutions")
    run = outputs[YOUR_TURN + "2"]
    assert "not written yet" not in run, run
    assert "RL-DT on your tree and your CHECK-POLICY" in run, run
    assert "identical to the reference in every episode" in run, run
    assert outputs["verdict"].split() == ["VERDICT", "True", "True", "True", "3"], outputs["verdict"]
    assert "trial 0 of RL-DT (yours)" in outputs[YOUR_TURN + "4"]
    assert "actions:" in outputs[YOUR_TURN + "6"] and "->" in outputs[YOUR_TURN + "6"]


@pytest.mark.slow
@pytest.mark.physics
@pytest.mark.timeout(600)
def test_until_the_exercises_are_written_the_cells_print_the_hints_and_show_the_reference(monkeypatch):
    outputs = execute(your_turn_notebook(), monkeypatch, "exercises")
    assert "your tree (ex02, ex03) is not written yet:" in outputs[YOUR_TURN + "2"]
    assert "Traceback" not in outputs[YOUR_TURN + "2"]
    assert "trial 0 of RL-DT (reference)" in outputs[YOUR_TURN + "4"]
