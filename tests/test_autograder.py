"""The Gradescope autograder zip: built here, then run as Gradescope runs it, in a temporary
folder laid out like ``/autograder`` (source/, submission/, results/results.json)."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from rldt_course import grading
from rldt_course.grading import autograder

ROOT = grading.COURSE_ROOT


@pytest.fixture(scope="module")
def autograder_zip(tmp_path_factory):
    return autograder.build(tmp_path_factory.mktemp("dist") / "autograder.zip")


def test_the_zip_holds_the_package_and_the_graded_tests_but_no_solutions(autograder_zip):
    names = zipfile.ZipFile(autograder_zip).namelist()
    assert {"setup.sh", "run_autograder", "environment.txt", "pyproject.toml", "tests/conftest.py",
            "tests/exercises/exercise_cases.py", "rldt_course/grading/child.py", "robots/nao_urdf/nao.urdf"} <= set(names)
    assert {f"tests/exercises/test_{name}.py" for name in grading.exercise_names()} <= set(names)
    assert not [n for n in names if n.startswith(("solutions/", "exercises/")) or "__pycache__" in n], names
    info = {i.filename: i for i in zipfile.ZipFile(autograder_zip).infolist()}
    assert (info["run_autograder"].external_attr >> 16) & 0o111, "run_autograder must be executable"
    setup = zipfile.ZipFile(autograder_zip).read("setup.sh").decode()
    assert "pip install --quiet -r environment.txt" in setup
    assert subprocess.run(["bash", "-n", "-c", setup]).returncode == 0


def test_hidden_tests_are_packed_from_the_instructors_folder(tmp_path):
    hidden = tmp_path / "instructor"
    hidden.mkdir()
    (hidden / "test_ex01_hidden.py").write_text("# an instructor's hidden cases\n")
    names = zipfile.ZipFile(autograder.build(tmp_path / "a.zip", hidden_tests=hidden)).namelist()
    assert "hidden_tests/test_ex01_hidden.py" in names
    with pytest.raises(FileNotFoundError, match="is not a folder"):
        autograder.build(tmp_path / "b.zip", hidden_tests=tmp_path / "nowhere")


def gradescope_layout(tmp_path: Path, archive: Path, files: dict[str, str] | Path, nested: str = "") -> Path:
    """``tmp_path/autograder`` with the zip unpacked in source/ and the submission in submission/."""
    root = tmp_path / "autograder"
    autograder.extract(archive, root / "source")
    shutil.copy(root / "source" / "run_autograder", root / "run_autograder")  # where Gradescope copies it
    submission = root / "submission" / nested
    if isinstance(files, Path):
        shutil.copytree(files, submission, ignore=shutil.ignore_patterns("__pycache__"))
    else:
        submission.mkdir(parents=True)
        for name, text in files.items():
            (submission / name).write_text(text)
    (root / "results").mkdir()
    return root


def run_autograder(root: Path, *args: str) -> dict:
    env = dict(os.environ, AUTOGRADER_ROOT=str(root), RLDT_AUTOGRADER_PYTHON=sys.executable)
    env.pop("PYTHONPATH", None)  # the zip's own package, as on Gradescope
    env.pop(grading.IMPL_ENV_VAR, None)
    run = subprocess.run([str(root / "run_autograder"), *args], env=env, capture_output=True, text=True, timeout=900,
                         cwd=root)
    results = root / "results" / "results.json"
    assert results.exists(), run.stdout[-2000:] + run.stderr[-2000:]
    return json.loads(results.read_text())


def assert_gradescope_format(data: dict) -> None:
    assert {"score", "execution_time", "output", "visibility", "tests"} <= set(data)
    assert isinstance(data["execution_time"], int) and data["visibility"] == "visible"
    for test in data["tests"]:
        assert {"name", "score", "max_score", "status", "visibility", "output"} <= set(test)
        assert test["status"] in ("passed", "failed") and test["visibility"] in ("visible", "after_published")


@pytest.mark.slow
def test_a_stub_scores_zero(tmp_path, autograder_zip):
    # A repository-style upload: the modules sit in exercises/ of the submission.
    root = gradescope_layout(tmp_path, autograder_zip, grading.EXERCISES_DIR, nested="exercises")
    data = run_autograder(root)
    assert_gradescope_format(data)
    assert data["score"] == 0, "a stub passed a test: " + str([t["name"] for t in data["tests"] if t["score"]])
    assert {t["name"].split(":")[0] for t in data["tests"]} == set(grading.exercise_names())  # every exercise listed
    assert all(t["output"].startswith("not done yet") for t in data["tests"]), {t["output"][:60] for t in data["tests"]}
    assert data["output"].splitlines()[-1].split() == ["TOTAL", f"0/{sum(t['max_score'] for t in data['tests']):g}"]


@pytest.mark.slow
@pytest.mark.physics
def test_the_solutions_as_a_submission_score_full_marks(tmp_path, autograder_zip):
    root = gradescope_layout(tmp_path, autograder_zip, grading.SOLUTIONS_DIR)
    data = run_autograder(root)
    assert_gradescope_format(data)
    failed = {t["name"]: t["output"][:300] for t in data["tests"] if t["score"] != t["max_score"]}
    assert not failed
    full = 10 * len(grading.exercise_names())  # ten points per exercise
    assert data["score"] == full and data["output"].splitlines()[-1].split() == ["TOTAL", f"{full}/{full}"]


@pytest.mark.slow
def test_a_cheating_submission_scores_zero_with_its_reasons(tmp_path, autograder_zip):
    files = {f"{name}.py": f"from solutions.{name} import *\n" for name in grading.exercise_names()}
    root = gradescope_layout(tmp_path, autograder_zip, files)
    data = run_autograder(root)
    assert_gradescope_format(data)
    assert data["score"] == 0
    assert all(t["output"].startswith("0 points for this exercise:") and "the reference solutions" in t["output"]
               for t in data["tests"])


@pytest.mark.slow
def test_hidden_cases_are_graded_after_published(tmp_path, autograder_zip):
    hidden = tmp_path / "instructor"
    hidden.mkdir()
    (hidden / "test_ex06_hidden.py").write_text(
        '"""Hidden cases of exercise 6."""\n\n'
        "import pytest\n\n"
        "from rldt_course.grading import Exercise\n\n"
        'EXERCISE = Exercise("ex06_rmax", may_import={"rldt_course.agents": ["RMax"], '
        '"rldt_course.planning": ["value_iteration"]}, graded_reference=["rldt_course.models:with_optimism"])\n\n\n'
        "@pytest.mark.points(1)\n"
        "def test_optimistic_value_of_a_large_discount(ex):\n"
        "    assert ex.optimistic_value(1.0, 0.999) == pytest.approx(1000.0)\n")
    root = gradescope_layout(tmp_path, autograder_zip, {"ex06_rmax.py": (grading.SOLUTIONS_DIR / "ex06_rmax.py").read_text()})
    data = run_autograder(root, "--hidden-tests", str(hidden), "-k", "optimistic_value")
    tests = {t["name"]: t for t in data["tests"]}
    assert tests["ex06_rmax: test_optimistic_value_of_a_large_discount"]["visibility"] == "after_published"
    assert tests["ex06_rmax: test_optimistic_value_of_a_large_discount"]["score"] == 1
    assert tests["ex06_rmax: test_optimistic_value"]["visibility"] == "visible"


def test_the_results_file_is_written_even_when_the_grader_cannot_run(tmp_path):
    source = tmp_path / "source"
    (source / "tests" / "exercises").mkdir(parents=True)  # no plugin, no tests: pytest finds nothing to grade
    results = tmp_path / "results" / "results.json"
    assert autograder.run(source, tmp_path / "submission", results, timeout=120) == 1
    data = json.loads(results.read_text())
    assert data["score"] == 0 and "could not finish" in data["output"]


def test_the_exercise_folder_of_a_submission_is_found(tmp_path):
    (tmp_path / "repo" / "exercises").mkdir(parents=True)
    for name in ("ex01_value_iteration.py", "ex02_information_gain.py"):
        (tmp_path / "repo" / "exercises" / name).write_text("")
    (tmp_path / "ex01_value_iteration.py").write_text("")
    assert autograder.find_exercise_folder(tmp_path) == tmp_path / "repo" / "exercises"
