"""How notebook cells load the student's exercises (notebooks/course.py): afresh, from exercises/ or RLDT_IMPL."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rldt_course.agents import RLDT
from rldt_course.grading import SOLUTIONS_DIR


def test_unwritten_ex07_falls_back_to_the_reference_check_policy_with_the_hint(course, monkeypatch, capsys):
    monkeypatch.delenv("RLDT_IMPL", raising=False)  # the student's exercises/, as generated: nothing written
    agent, yours = course.your_rldt()
    assert (agent, yours) == (RLDT, False)
    assert "not written yet" in capsys.readouterr().out


def test_rldt_impl_swaps_in_the_solutions(course, monkeypatch):
    monkeypatch.setenv("RLDT_IMPL", "solutions")
    agent, yours = course.your_rldt()
    assert yours and agent.__name__ == "StudentRLDT" and issubclass(agent, RLDT)
    assert Path(course.your_exercise("ex03_c45_tree").__file__).parent == SOLUTIONS_DIR


def test_an_edit_shows_up_without_a_restart_in_the_module_and_in_the_one_it_uses(course, monkeypatch, tmp_path):
    for name in ("ex02_information_gain", "ex03_c45_tree"):
        shutil.copy(SOLUTIONS_DIR / f"{name}.py", tmp_path / f"{name}.py")
    monkeypatch.setenv("RLDT_IMPL", str(tmp_path))
    ex03 = course.your_exercise("ex03_c45_tree")
    assert ex03.default_splitter().__module__.endswith("ex02_information_gain")
    ex02_path = tmp_path / "ex02_information_gain.py"
    ex02_path.write_text(ex02_path.read_text() + "\n\ndef best_split(X, Y):\n    return None  # edited\n")
    (tmp_path / "ex03_c45_tree.py").write_text((tmp_path / "ex03_c45_tree.py").read_text() + "\nEDITED = True\n")
    ex03 = course.your_exercise("ex03_c45_tree")
    assert ex03.EDITED
    assert ex03.default_splitter()([[0], [1]], [0, 1]) is None  # the edited ex02, not the one imported first
