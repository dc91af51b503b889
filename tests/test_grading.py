"""The exercises' generator, loader and grader (rldt_course.grading and the plugin in tests/conftest.py)."""

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from rldt_course import grading
from rldt_course.grading.__main__ import main as grading_main

ROOT = grading.COURSE_ROOT


# --- generating exercises/ ------------------------------------------------------------------------


def test_exercises_are_what_the_solutions_generate():
    problems = grading.check()
    assert problems == [], "exercises/ drifted from solutions/: run `python -m rldt_course.grading generate`\n" + "\n".join(problems)


def test_every_solution_has_solution_blocks_and_its_exercise_none():
    names = grading.exercise_names()
    assert len(names) >= 9
    for name in names:
        solution = (grading.SOLUTIONS_DIR / f"{name}.py").read_text()
        exercise = (grading.EXERCISES_DIR / f"{name}.py").read_text()
        assert solution.count(grading.BEGIN_MARKER) >= 3, f"{name} should have a few functions to write"
        assert grading.BEGIN_MARKER not in exercise and grading.END_MARKER not in exercise
        raises = sum(line.strip().startswith("raise NotImplementedError(") for line in exercise.splitlines())
        assert raises == solution.count(grading.BEGIN_MARKER)


SOLUTION = textwrap.dedent('''\
    """A module."""


    def double(x):
        """Twice x."""
        ### HINT 1: think of a multiplication.
        ### HINT 2: multiply by
        ### HINT 2: two.
        ### BEGIN SOLUTION
        y = 2 * x
        return y
        ### END SOLUTION


    class Box:
        def size(self):
            given = 1
            ### BEGIN SOLUTION
            return given + 1
            ### END SOLUTION
    ''')


def test_make_exercise_replaces_blocks_by_a_raise_and_keeps_the_hints_out():
    text = grading.make_exercise(SOLUTION, "ex99_demo.py")
    assert "y = 2 * x" not in text and "return given + 1" not in text
    assert "multiplication" not in text and "HINT" not in text  # hints are revealed one at a time, not printed here
    assert ("    raise NotImplementedError(\"double() is not written yet: see its docstring, or "
            "hint('ex99_demo.double') shows hint 1 of 2\")") in text
    assert "        raise NotImplementedError('size() is not written yet: see its docstring')" in text
    assert "        given = 1" in text  # code outside the markers is kept
    assert text.startswith("# Generated from solutions/ex99_demo.py")
    namespace = {}
    exec(compile(text, "ex99_demo.py", "exec"), namespace)
    with pytest.raises(NotImplementedError, match="double\\(\\) is not written yet"):
        namespace["double"](3)
    assert grading.markers.make_hints(SOLUTION, "ex99_demo.py") == {
        "ex99_demo.double": ["think of a multiplication.", "multiply by two."]}


def test_hints_are_revealed_one_tier_at_a_time(tmp_path, capsys):
    solutions, exercises = tmp_path / "solutions", tmp_path / "exercises"
    solutions.mkdir()
    (solutions / "ex99_demo.py").write_text(SOLUTION)
    grading.generate(solutions, exercises)
    assert grading.hint("ex99_demo.double", folder=exercises) == "hint 1 of 2 (call again for hint 2): think of a multiplication."
    assert grading.hint("ex99_demo.double", folder=exercises).startswith("hint 2 of 2 (the last one): multiply by two.")
    assert grading.hint("ex99_demo.double", 1, folder=exercises, show=False).startswith("hint 1 of 2")
    assert "think of a multiplication" in capsys.readouterr().out
    with pytest.raises(KeyError, match="try one of ex99_demo.double"):
        grading.hint("ex99_demo.triple", folder=exercises)
    with pytest.raises(ValueError, match="hints 1 to 2"):
        grading.hint("ex99_demo.double", 3, folder=exercises)


def test_every_exercise_function_has_tiered_hints():
    hints = grading.hints.all_hints(grading.EXERCISES_DIR)
    for name in grading.exercise_names():
        text = (grading.SOLUTIONS_DIR / f"{name}.py").read_text()
        assert text.count(grading.BEGIN_MARKER) == len([k for k in hints if k.startswith(name + ".")]), name


@pytest.mark.parametrize("broken, message", [
    ("def f():\n    ### BEGIN SOLUTION\n    return 1\n", "never closed"),
    ("def f():\n    return 1\n    ### END SOLUTION\n", "without a ### BEGIN SOLUTION"),
    ("### BEGIN SOLUTION\nx = 1\n### END SOLUTION\n", "inside a function"),
    ("def f():\n    ### HINT 1: a hint\n    return 1\n", "right before"),
    ("def f():\n    ### HINT 2: a hint\n    ### BEGIN SOLUTION\n    return 1\n    ### END SOLUTION\n", "number them"),
    ("def f():\n    ### BEGIN SOLUTION\n    ### BEGIN SOLUTION\n    return 1\n    ### END SOLUTION\n", "inside the block"),
    ("def f(:\n    pass\n", "not valid Python"),
])
def test_bad_markers_are_clear_errors(broken, message):
    with pytest.raises(grading.MarkerError, match=message):
        grading.make_exercise(broken, "ex99_bad.py")


def test_generate_and_check_round_trip(tmp_path):
    solutions, exercises = tmp_path / "solutions", tmp_path / "exercises"
    solutions.mkdir()
    (solutions / "ex99_demo.py").write_text(SOLUTION)
    (exercises).mkdir()
    (exercises / "ex98_stale.py").write_text("# no solution any more\n")
    assert any("has no solutions" in p for p in grading.check(solutions, exercises))
    grading.generate(solutions, exercises)
    assert sorted(p.name for p in exercises.iterdir()) == ["ex99_demo.py", "hints.json"]
    assert grading.check(solutions, exercises) == []
    (exercises / "ex99_demo.py").write_text("edited by hand\n")
    assert grading.check(solutions, exercises) == ["exercises/ex99_demo.py differs from what solutions/ex99_demo.py generates"]
    assert grading_main(["check", "--solutions", str(solutions), "--exercises", str(exercises)]) == 1
    assert grading_main(["generate", "--solutions", str(solutions), "--exercises", str(exercises)]) == 0
    assert grading_main(["check", "--solutions", str(solutions), "--exercises", str(exercises)]) == 0


# --- loading an implementation --------------------------------------------------------------------


def test_solutions_and_exercises_load_as_separate_modules():
    solution = grading.load_exercise("ex01_value_iteration", "solutions")
    exercise = grading.load_exercise("ex01_value_iteration", "exercises")
    assert solution is not exercise
    assert solution.__name__ != exercise.__name__
    assert Path(solution.__file__).parent == grading.SOLUTIONS_DIR
    assert Path(exercise.__file__).parent == grading.EXERCISES_DIR
    assert solution.greedy_policy([[0.0, 1.0]]).tolist() == [1]
    with pytest.raises(NotImplementedError, match="greedy_policy"):
        exercise.greedy_policy([[0.0, 1.0]])
    assert grading.load_exercise("ex01_value_iteration", "solutions") is solution  # imported once


def test_a_students_folder_and_its_relative_imports(tmp_path):
    (tmp_path / "ex02_information_gain.py").write_text("def best_split(X, Y):\n    return 'mine'\n")
    shutil.copy(grading.SOLUTIONS_DIR / "ex03_c45_tree.py", tmp_path)
    tree_module = grading.load_exercise("ex03_c45_tree", tmp_path)
    assert tree_module.default_splitter()(None, None) == "mine"  # ex03 uses the same folder's ex02


def test_reload_picks_up_edits_of_the_module_and_of_its_siblings(tmp_path):
    # A notebook's your-turn cell: the student edits ex02 and re-runs the cell that loads ex03.
    (tmp_path / "ex02_information_gain.py").write_text("def best_split(X, Y):\n    return 'first'\n")
    shutil.copy(grading.SOLUTIONS_DIR / "ex03_c45_tree.py", tmp_path)
    assert grading.load_exercise("ex03_c45_tree", tmp_path).default_splitter()(None, None) == "first"
    (tmp_path / "ex02_information_gain.py").write_text("def best_split(X, Y):\n    return 'edited'\n\n\n")
    assert grading.load_exercise("ex03_c45_tree", tmp_path).default_splitter()(None, None) == "first"  # cached
    assert grading.load_exercise("ex03_c45_tree", tmp_path, reload=True).default_splitter()(None, None) == "edited"


def test_broken_modules_are_clear_errors(tmp_path):
    (tmp_path / "ex01_syntax.py").write_text("def f(:\n    pass\n")
    (tmp_path / "ex02_raises.py").write_text("x = 1\nraise RuntimeError('oops')\n")
    with pytest.raises(grading.ExerciseImportError, match="ex01_syntax.py could not be imported: SyntaxError at line 1"):
        grading.load_exercise("ex01_syntax", tmp_path)
    with pytest.raises(grading.ExerciseImportError, match="RuntimeError: oops \\(at ex02_raises.py, line 2\\)"):
        grading.load_exercise("ex02_raises", tmp_path)
    with pytest.raises(grading.ExerciseNotFoundError, match="no exercise module"):
        grading.load_exercise("ex77_missing", tmp_path)
    with pytest.raises(FileNotFoundError, match="neither 'solutions', 'exercises' nor a folder"):
        grading.impl_directory(tmp_path / "nowhere")


# --- scoring --------------------------------------------------------------------------------------


def results():
    R = grading.TestResult
    return [
        R("t.py::a", "ex01_value_iteration", 2, 2, grading.PASSED),
        R("t.py::b", "ex01_value_iteration", 3, 0, grading.FAILED, "assert 1 == 2"),
        R("u.py::c", "ex02_information_gain", 1, 0, grading.NOT_DONE, "not done yet: entropy() is not written yet: count"),
        R("u.py::d", "ex02_information_gain", 4, 0, grading.IMPORT_ERROR, "ex02.py could not be imported: SyntaxError"),
    ]


def test_summary_per_exercise_and_total():
    scores = grading.summarize(results())
    assert [(s.exercise, s.score, s.max_score, s.n_passed, s.n_tests) for s in scores] == [
        ("ex01_value_iteration", 2, 5, 1, 2), ("ex02_information_gain", 0, 5, 0, 2)]
    assert scores[0].note == "failed (1 test)"
    assert scores[1].note.startswith("import error (1 test): ex02.py could not be imported")  # the import first
    table = grading.format_summary(scores)
    assert table.splitlines()[1].split()[:4] == ["ex01_value_iteration", "2/5", "1/2", "failed"]
    assert table.splitlines()[-1].split() == ["TOTAL", "2/10"]


def test_gradescope_json(tmp_path):
    path = grading.write_gradescope(tmp_path / "out" / "results.json", results())
    data = json.loads(path.read_text())
    assert data["score"] == 2
    assert data["output"] == grading.format_summary(grading.summarize(results()))
    assert [t["max_score"] for t in data["tests"]] == [2, 3, 1, 4]
    assert data["tests"][0] == {"name": "ex01_value_iteration: a", "score": 2, "max_score": 2, "output": "passed",
                                "status": "passed", "visibility": "visible",
                                "extra_data": {"status": "passed", "seconds": 0.0}}
    assert data["tests"][1]["status"] == "failed" and data["tests"][1]["output"] == "assert 1 == 2"
    assert data["visibility"] == "visible" and isinstance(data["execution_time"], int)
    assert data["tests"][2]["output"].startswith("not done yet")


def test_failures_are_described_in_one_line():
    assert grading.describe_failure(NotImplementedError("f() is not written yet: hint")) == (
        grading.NOT_DONE, "not done yet: f() is not written yet: hint")
    assert grading.describe_failure(grading.ExerciseTimeout("timed out after 2 s"))[0] == grading.TIMEOUT
    assert grading.describe_failure(AssertionError("no")) == (grading.FAILED, None)
    assert grading.describe_failure(ZeroDivisionError()) == (grading.ERROR, None)


# --- the whole grader, as a student runs it ---------------------------------------------------------


def run_grader(*args, timeout=600, **env_vars):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop(grading.IMPL_ENV_VAR, None)
    env.update(env_vars)
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_a_broken_copy_is_graded_exercise_by_exercise(tmp_path):
    copy = tmp_path / "student"
    shutil.copytree(grading.SOLUTIONS_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "ex02_information_gain.py").write_text("def entropy(outcomes:\n    return 0\n")  # a syntax error
    (copy / "ex01_value_iteration.py").unlink()  # not submitted
    q_learning = (copy / "ex05_q_learning.py").read_text()
    marker = "    if rng.random() < epsilon:\n"
    assert marker in q_learning
    (copy / "ex05_q_learning.py").write_text(q_learning.replace(marker, "    while True:\n        pass\n" + marker, 1))
    out = tmp_path / "results.json"
    run = run_grader(f"--impl={copy}", "tests/exercises/test_ex01_value_iteration.py",
                     "tests/exercises/test_ex02_information_gain.py", "tests/exercises/test_ex04_relative_effects.py",
                     "tests/exercises/test_ex05_q_learning.py",
                     "--exercise-timeout=8", f"--gradescope={out}")
    tests = json.loads(out.read_text())["tests"]
    by_exercise = {}
    for test in tests:
        by_exercise.setdefault(test["name"].split(":")[0], []).append(test)
    assert all(t["score"] == 0 and "no exercise module" in t["output"] for t in by_exercise["ex01_value_iteration"])
    assert all(t["score"] == t["max_score"] for t in by_exercise["ex04_relative_effects"])  # the others still graded
    assert all(t["score"] == 0 and "could not be imported: SyntaxError at line 1" in t["output"]
               for t in by_exercise["ex02_information_gain"])
    q_tests = {t["name"].split(": ")[1]: t for t in by_exercise["ex05_q_learning"]}
    for name in ("test_epsilon_greedy_draws_like_the_reference_agent", "test_epsilon_greedy_explores_epsilon_of_the_time",
                 "test_student_q_learning_follows_the_reference_on_the_gridworld"):
        assert q_tests[name]["score"] == 0 and "timed out after 8 s" in q_tests[name]["output"]
    assert q_tests["test_q_learning_update_matches_the_reference_agent"]["score"] == 3
    assert any(line.split()[:2] == ["ex05_q_learning", "4/10"] for line in run.stdout.splitlines()), run.stdout[-2000:]


@pytest.mark.slow
def test_the_environment_variable_picks_the_implementation_like_the_option(tmp_path):
    out = tmp_path / "results.json"
    run_grader("tests/exercises/test_ex06_rmax.py", f"--gradescope={out}", RLDT_IMPL="exercises")
    assert json.loads(out.read_text())["score"] == 0
    run_grader("tests/exercises/test_ex06_rmax.py", f"--gradescope={out}", RLDT_IMPL="solutions")
    data = json.loads(out.read_text())
    assert data["score"] == sum(t["max_score"] for t in data["tests"]) > 0
