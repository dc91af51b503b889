"""The course's exercises and their grader: generating ``exercises/`` from ``solutions/``, loading a
student's module, and scoring a test run (a summary table and Gradescope's results.json).

The exercises live in two folders at the top of the repository:

- ``solutions/`` holds the filled-in exercise modules.  The parts a student writes sit between
  ``### BEGIN SOLUTION`` and ``### END SOLUTION`` lines, optionally preceded by ``### HINT: ...``
  lines;
- ``exercises/`` is generated from them (``python -m rldt_course.grading generate``): every
  solution block becomes ``raise NotImplementedError("<function>() is not written yet: <hint>")``
  with the hint also left as a comment.  The generated files are never edited by hand in the
  course repository (``python -m rldt_course.grading check`` fails when they drift); a student's
  copy of ``exercises/`` is where the student works.

The graded tests (``tests/exercises/``) load a module with ``load_exercise``, from the folder the
``--impl`` option of pytest names (``solutions``, ``exercises`` or any folder holding a student's
copy), so the same tests grade the reference solutions in CI and a student's answers.  This module
also holds what the pytest plugin (``tests/conftest.py``) uses to score a run: how a failure is
described in one line, the table of points per exercise and the Gradescope JSON.

Command line::

    python -m rldt_course.grading generate   # rewrite exercises/ from solutions/
    python -m rldt_course.grading check      # exit 1 if exercises/ is not what generate would write
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import importlib
import json
import os
import sys
import traceback
import types
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

# The repository's top folder (where solutions/, exercises/ and tests/ live).
COURSE_ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS_DIR = COURSE_ROOT / "solutions"
EXERCISES_DIR = COURSE_ROOT / "exercises"
IMPL_ENV_VAR = "RLDT_IMPL"  # the environment variable that picks the implementation, like --impl
DEFAULT_IMPL = "solutions"

BEGIN_MARKER = "### BEGIN SOLUTION"
END_MARKER = "### END SOLUTION"
HINT_MARKER = "### HINT:"


# ------------------------------------------------------------------------------------------------
# Generating exercises/ from solutions/
# ------------------------------------------------------------------------------------------------
class MarkerError(ValueError):
    """A solution file whose ``### BEGIN SOLUTION`` / ``### END SOLUTION`` markers do not pair up."""


def make_exercise(solution_source: str, filename: str = "<solution>") -> str:
    """The exercise (student) version of one solution module.

    Every block between ``### BEGIN SOLUTION`` and ``### END SOLUTION`` is replaced by a
    ``raise NotImplementedError`` at the marker's indentation, whose message names the enclosing
    function and carries the hint (the ``### HINT:`` lines right above the block, also kept as a
    comment).  Everything else is kept as it is.

    Parameters
    ----------
    solution_source : str
        The text of a module in ``solutions/``.
    filename : str
        Its name, for error messages and the header.

    Returns
    -------
    str
        The text of the matching module in ``exercises/``.

    Raises
    ------
    MarkerError
        When a marker is unpaired, nested, outside a function, or the result is not valid Python.
    """
    try:
        tree = ast.parse(solution_source, filename=filename)
    except SyntaxError as error:
        raise MarkerError(f"{filename} is not valid Python ({error.msg}, line {error.lineno}): fix the solution first") from None
    functions = [node for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]

    def enclosing_function(line_number: int) -> str:
        inside = [f for f in functions if f.lineno <= line_number <= (f.end_lineno or f.lineno)]
        if not inside:
            raise MarkerError(
                f"{filename}, line {line_number}: a solution block must sit inside a function or method body"
            )
        return max(inside, key=lambda f: f.lineno).name  # the innermost one

    lines = solution_source.splitlines()
    output: list[str] = []
    hint_lines: list[str] = []
    inside_block = False
    begin_line = 0
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if inside_block:
            if stripped.startswith(BEGIN_MARKER):
                raise MarkerError(f"{filename}, line {number}: {BEGIN_MARKER} inside the block opened at line {begin_line}")
            if stripped.startswith(END_MARKER):
                inside_block = False
            continue
        if stripped.startswith(HINT_MARKER):
            hint_lines.append(stripped[len(HINT_MARKER):].strip())
            continue
        if stripped.startswith(END_MARKER):
            raise MarkerError(f"{filename}, line {number}: {END_MARKER} without a {BEGIN_MARKER} before it")
        if stripped.startswith(BEGIN_MARKER):
            inside_block, begin_line = True, number
            indent = line[: len(line) - len(line.lstrip())]
            function = enclosing_function(number)
            # The message (what a student sees in the grade report) carries the first hint line;
            # the comment left in the exercise carries all of them.
            hint = hint_lines[0] if hint_lines else "see its docstring"
            for hint_line in hint_lines:
                output.append(f"{indent}# Hint: {hint_line}" if hint_line else f"{indent}#")
            output.append(f"{indent}# TODO: your code here (replace the raise below).")
            output.append(f"{indent}raise NotImplementedError({f'{function}() is not written yet: {hint}'!r})")
            hint_lines = []
            continue
        if hint_lines:
            raise MarkerError(f"{filename}, line {number - 1}: {HINT_MARKER} lines must come right before {BEGIN_MARKER}")
        output.append(line)
    if inside_block:
        raise MarkerError(f"{filename}, line {begin_line}: {BEGIN_MARKER} is never closed by {END_MARKER}")
    if hint_lines:
        raise MarkerError(f"{filename}: {HINT_MARKER} lines at the end of the file belong to no solution block")

    header = (
        f"# Generated from solutions/{Path(filename).name} by `python -m rldt_course.grading generate`:\n"
        "# in the course repository regenerate it instead of editing it.  Students: this copy is yours;\n"
        "# replace each `raise NotImplementedError(...)` with your code and grade it with\n"
        "# `python -m pytest --impl=exercises`.\n"
    )
    text = header + "\n".join(output) + "\n"
    try:
        ast.parse(text, filename=filename)
    except SyntaxError as error:  # e.g. a block that was a function's whole body and left nothing valid
        raise MarkerError(
            f"{filename}: the generated exercise is not valid Python ({error.msg}, line {error.lineno}): "
            "check the indentation of the markers"
        ) from None
    return text


def expected_exercises(solutions_dir: Path = SOLUTIONS_DIR) -> dict[str, str]:
    """``file name -> generated text`` for every module of ``solutions_dir``."""
    solutions_dir = Path(solutions_dir)
    if not solutions_dir.is_dir():
        raise FileNotFoundError(f"no solutions folder at {solutions_dir}: run from a checkout of the course repository")
    return {
        path.name: make_exercise(path.read_text(encoding="utf-8"), path.name)
        for path in sorted(solutions_dir.glob("*.py"))
    }


def generate(solutions_dir: Path = SOLUTIONS_DIR, exercises_dir: Path = EXERCISES_DIR) -> list[Path]:
    """Write ``exercises_dir`` from ``solutions_dir`` (and remove exercise modules with no solution).

    Returns
    -------
    list of Path
        The files written.
    """
    expected = expected_exercises(solutions_dir)
    exercises_dir = Path(exercises_dir)
    exercises_dir.mkdir(parents=True, exist_ok=True)
    for stale in exercises_dir.glob("*.py"):
        if stale.name not in expected:
            stale.unlink()
    written = []
    for name, text in expected.items():
        path = exercises_dir / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def check(solutions_dir: Path = SOLUTIONS_DIR, exercises_dir: Path = EXERCISES_DIR) -> list[str]:
    """What differs between ``exercises_dir`` and what ``generate`` would write; empty when up to date."""
    expected = expected_exercises(solutions_dir)
    exercises_dir = Path(exercises_dir)
    present = {path.name: path for path in exercises_dir.glob("*.py")} if exercises_dir.is_dir() else {}
    problems = []
    for name in sorted(set(expected) | set(present)):
        if name not in present:
            problems.append(f"exercises/{name} is missing")
        elif name not in expected:
            problems.append(f"exercises/{name} has no solutions/{name}")
        elif present[name].read_text(encoding="utf-8") != expected[name]:
            problems.append(f"exercises/{name} differs from what solutions/{name} generates")
    return problems


# ------------------------------------------------------------------------------------------------
# Loading a student's (or the reference) module
# ------------------------------------------------------------------------------------------------
class ExerciseImportError(ImportError):
    """An exercise module that could not be imported (a syntax error, a failing import, ...)."""


class ExerciseNotFoundError(ExerciseImportError):
    """An exercise module missing from the implementation's folder (e.g. not in a submission)."""


def exercise_names(solutions_dir: Path = SOLUTIONS_DIR) -> list[str]:
    """The exercise modules, e.g. ``["ex01_value_iteration", ...]``, from the solutions folder."""
    return sorted(path.stem for path in Path(solutions_dir).glob("ex*.py"))


def impl_directory(impl: str | os.PathLike | None = None) -> Path:
    """The folder an implementation lives in.

    Parameters
    ----------
    impl : {"solutions", "exercises"} or path, optional
        ``"solutions"`` and ``"exercises"`` are the repository's folders; anything else is taken as
        the path of a folder holding a student's copy (e.g. a Gradescope submission).  By default
        the ``RLDT_IMPL`` environment variable, else ``"solutions"``.
    """
    if impl is None:
        impl = os.environ.get(IMPL_ENV_VAR) or DEFAULT_IMPL
    if str(impl) == "solutions":
        return SOLUTIONS_DIR
    if str(impl) == "exercises":
        return EXERCISES_DIR
    path = Path(impl).expanduser().resolve()
    if not path.is_dir():
        raise FileNotFoundError(
            f"--impl={impl} is neither 'solutions', 'exercises' nor a folder: give one of those, "
            "or the path of a folder with the exercise modules"
        )
    return path


def _package_for(directory: Path) -> str:
    """A package name of its own for each implementation folder, so two impls never share modules."""
    if directory == SOLUTIONS_DIR:
        tag = "solutions"
    elif directory == EXERCISES_DIR:
        tag = "exercises"
    else:
        tag = "dir_" + hashlib.sha1(str(directory).encode()).hexdigest()[:12]
    name = f"rldt_course_impl_{tag}"
    if name not in sys.modules:
        package = types.ModuleType(name, f"exercise modules loaded from {directory}")
        package.__path__ = [str(directory)]  # a namespace-like package: its modules import each other relatively
        package.__package__ = name
        sys.modules[name] = package
    return name


def load_exercise(name: str, impl: str | os.PathLike | None = None, *, reload: bool = False) -> types.ModuleType:
    """Import exercise module ``name`` from the chosen implementation folder.

    Parameters
    ----------
    name : str
        The module, e.g. ``"ex03_c45_tree"``.
    impl : {"solutions", "exercises"} or path, optional
        Where to load it from (see ``impl_directory``; default ``RLDT_IMPL`` or ``"solutions"``).
    reload : bool
        Import it afresh (after editing the file in a notebook session).

    Returns
    -------
    module
        Imported as ``rldt_course_impl_<impl>.<name>``: the solutions and a student's copy are
        different modules and never replace each other in ``sys.modules``.

    Raises
    ------
    ExerciseNotFoundError
        (an ExerciseImportError) when the folder has no ``<name>.py``.
    ExerciseImportError
        When the module fails to import; the message says where and why.
    """
    directory = impl_directory(impl)
    path = directory / f"{name}.py"
    if not path.is_file():
        raise ExerciseNotFoundError(
            f"no exercise module {path}: is the name right (e.g. 'ex01_value_iteration'), and is the file there?"
        )
    qualified = f"{_package_for(directory)}.{name}"
    if reload:
        sys.modules.pop(qualified, None)
    try:
        return importlib.import_module(qualified)
    except SyntaxError as error:
        raise ExerciseImportError(
            f"{path.name} could not be imported: SyntaxError at line {error.lineno}: {error.msg}"
        ) from error
    except Exception as error:
        place = _last_frame_in(traceback.extract_tb(error.__traceback__), directory)
        raise ExerciseImportError(
            f"{path.name} could not be imported: {type(error).__name__}: {error}{place}"
        ) from error


def _last_frame_in(frames: traceback.StackSummary, directory: Path) -> str:
    for frame in reversed(frames):
        if Path(frame.filename).resolve().parent == directory:
            return f" (at {Path(frame.filename).name}, line {frame.lineno})"
    return ""


# ------------------------------------------------------------------------------------------------
# Scoring a test run
# ------------------------------------------------------------------------------------------------
PASSED = "passed"
FAILED = "failed"  # a wrong answer
NOT_DONE = "not done"  # NotImplementedError: the stub is still there
IMPORT_ERROR = "import error"
TIMEOUT = "timeout"
ERROR = "error"  # any other exception raised by the student's code


class ExerciseTimeout(BaseException):
    """Raised into a test that ran past its time limit.

    A ``BaseException`` so that neither the student's ``except Exception`` nor hypothesis'
    example search swallows it: the test stops and the next one runs.
    """


@dataclass
class TestResult:
    """One graded test.

    Attributes
    ----------
    name : str
        The test's id, e.g. ``"tests/exercises/test_ex01_value_iteration.py::test_backup"``.
    exercise : str
        Its exercise module, e.g. ``"ex01_value_iteration"``.
    max_score : float
        Its points.
    score : float
        Points earned (all or nothing).
    status : str
        One of ``passed``, ``failed``, ``not done``, ``import error``, ``timeout``, ``error``.
    output : str
        What the student sees: empty when passed, else a short explanation.
    """

    __test__ = False  # not a pytest test class

    name: str
    exercise: str
    max_score: float
    score: float
    status: str
    output: str = ""


@dataclass
class ExerciseScore:
    """The points of one exercise and, when it lost points, why (one line)."""

    exercise: str
    score: float
    max_score: float
    n_passed: int
    n_tests: int
    note: str


def describe_failure(error: BaseException) -> tuple[str, str | None]:
    """The status of a failed test and, for the kinds that need no traceback, a one-line message.

    Returns
    -------
    status : str
        ``not done``, ``import error``, ``timeout``, ``failed`` (an assertion) or ``error``.
    message : str or None
        A short message to show instead of the traceback, or None to keep pytest's report.
    """
    if isinstance(error, NotImplementedError):
        return NOT_DONE, f"not done yet: {error}" if str(error) else "not done yet"
    if isinstance(error, ExerciseImportError):
        return IMPORT_ERROR, str(error)
    if isinstance(error, ExerciseTimeout):
        return TIMEOUT, f"{error} (an endless loop, or far too slow: look for a loop that never ends)"
    if isinstance(error, AssertionError):
        return FAILED, None
    return ERROR, None


def summarize(results: Iterable[TestResult]) -> list[ExerciseScore]:
    """Points per exercise, in exercise order, with the most telling reason for lost points."""
    by_exercise: dict[str, list[TestResult]] = {}
    for result in results:
        by_exercise.setdefault(result.exercise, []).append(result)
    # The first problem worth telling a student: a broken import, then a missing function, ...
    priority = [IMPORT_ERROR, NOT_DONE, TIMEOUT, ERROR, FAILED]
    scores = []
    for exercise in sorted(by_exercise):
        tests = by_exercise[exercise]
        note = ""
        for status in priority:
            failing = [t for t in tests if t.status == status]
            if failing:
                count = f"{len(failing)} test{'s' if len(failing) > 1 else ''}"
                detail = failing[0].output.splitlines()[0] if failing[0].output else ""
                detail = detail.removeprefix("not done yet: ")
                note = f"{status} ({count})" + (f": {detail}" if detail and status != FAILED else "")
                break
        scores.append(
            ExerciseScore(
                exercise=exercise,
                score=sum(t.score for t in tests),
                max_score=sum(t.max_score for t in tests),
                n_passed=sum(t.status == PASSED for t in tests),
                n_tests=len(tests),
                note=note,
            )
        )
    return scores


def format_summary(scores: Sequence[ExerciseScore], note_width: int = 90) -> str:
    """The per-exercise table and the total, as text for the terminal."""
    name_width = max([len("exercise")] + [len(s.exercise) for s in scores])
    lines = [f"{'exercise':<{name_width}}  {'points':>9}  {'tests':>7}  notes"]
    for s in scores:
        note = s.note if len(s.note) <= note_width else s.note[: note_width - 3] + "..."
        points = f"{_number(s.score)}/{_number(s.max_score)}"
        lines.append(f"{s.exercise:<{name_width}}  {points:>9}  {f'{s.n_passed}/{s.n_tests}':>7}  {note}")
    total = sum(s.score for s in scores)
    possible = sum(s.max_score for s in scores)
    lines.append(f"{'TOTAL':<{name_width}}  {f'{_number(total)}/{_number(possible)}':>9}")
    return "\n".join(lines)


def gradescope_results(results: Sequence[TestResult]) -> dict:
    """A run in Gradescope's results.json format.

    ``{"score", "output", "tests": [{"name", "score", "max_score", "output"}]}``: the total, the
    table of points per exercise (shown above the tests), and one entry per graded test.
    """
    tests = [
        {
            "name": f"{r.exercise}: {r.name.split('::', 1)[-1]}",
            "score": r.score,
            "max_score": r.max_score,
            "output": r.output if r.output else r.status,
        }
        for r in results
    ]
    return {"score": sum(r.score for r in results), "output": format_summary(summarize(results)), "tests": tests}


def write_gradescope(path: str | os.PathLike, results: Sequence[TestResult]) -> Path:
    """Write ``gradescope_results`` as JSON to ``path`` (folders are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(gradescope_results(results), indent=2) + "\n", encoding="utf-8")
    return path


def results_as_dicts(results: Sequence[TestResult]) -> list[dict]:
    """The results as plain dicts (for logs)."""
    return [asdict(r) for r in results]


def _number(value: float) -> str:
    return f"{value:g}"


# ------------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rldt_course.grading",
        description="Generate the students' exercises/ from solutions/, or check that they are up to date.",
    )
    parser.add_argument("command", choices=["generate", "check"])
    parser.add_argument("--solutions", type=Path, default=SOLUTIONS_DIR, help="folder of solution modules")
    parser.add_argument("--exercises", type=Path, default=EXERCISES_DIR, help="folder to write / check")
    args = parser.parse_args(argv)
    try:
        if args.command == "generate":
            for path in generate(args.solutions, args.exercises):
                print(f"wrote {path}")
            return 0
        problems = check(args.solutions, args.exercises)
    except (MarkerError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if problems:
        for problem in problems:
            print(problem, file=sys.stderr)
        print("exercises/ is out of date: run `python -m rldt_course.grading generate`", file=sys.stderr)
        return 1
    print("exercises/ is up to date with solutions/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
