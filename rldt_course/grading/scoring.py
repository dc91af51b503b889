"""Scoring a graded run: one line per failure, points per exercise, and Gradescope's results.json.

The format written is Gradescope's documented ``results.json``: a top-level ``score``,
``execution_time`` (seconds), ``output`` (here the table of points per exercise),
``visibility`` and ``stdout_visibility``, and one entry per test with ``name``, ``score``,
``max_score``, ``status`` (``passed``/``failed``), ``visibility`` (``visible``, or
``after_published`` for an instructor's hidden cases) and ``output``, which starts with the
assertion and the counterexample.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from rldt_course.grading.sandbox import (
    ExerciseImportError, ExerciseNotFoundError, ExerciseTimeout, ReferenceUseError, StudentCrash, StudentError,
)

PASSED = "passed"
FAILED = "failed"  # a wrong answer
NOT_DONE = "not done"  # NotImplementedError: the stub is still there
IMPORT_ERROR = "import error"
TIMEOUT = "timeout"
ERROR = "error"  # any other exception raised by the student's code
CRASHED = "crashed"  # the child died: out of memory, killed, a flood of output
REFERENCE_USE = "reference use"  # used what the exercise does not allow: the exercise scores 0

VISIBLE = "visible"
HIDDEN = "after_published"  # an instructor's hidden cases: shown once grades are published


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
        One of ``passed``, ``failed``, ``not done``, ``import error``, ``timeout``, ``error``,
        ``crashed``, ``reference use``.
    output : str
        What the student sees: empty when passed, else the assertion and the counterexample, or
        a one-line explanation.
    visibility : str
        ``visible``, or ``after_published`` for an instructor's hidden test.
    seconds : float
        How long the test took.
    """

    __test__ = False  # not a pytest test class

    name: str
    exercise: str
    max_score: float
    score: float
    status: str
    output: str = ""
    visibility: str = VISIBLE
    seconds: float = 0.0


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
    message : str or None
        A short message to show instead of the traceback, or None to keep the assertion's report.
    """
    if isinstance(error, ReferenceUseError):
        return REFERENCE_USE, f"0 points for this exercise: {error}"
    if isinstance(error, NotImplementedError):
        return NOT_DONE, f"not done yet: {error}" if str(error) else "not done yet"
    if isinstance(error, ExerciseImportError):
        return IMPORT_ERROR, str(error)
    if isinstance(error, ExerciseTimeout):
        return TIMEOUT, f"{error} (an endless loop, or far too slow: look for a loop that never ends)"
    if isinstance(error, StudentCrash):
        return CRASHED, str(error)
    if isinstance(error, StudentError):
        return ERROR, f"your code raised {error}"
    if isinstance(error, AssertionError):
        return FAILED, None
    return ERROR, None


def disqualify(results: Iterable[TestResult]) -> None:
    """Zero every test of an exercise that broke its rules, each with the one-line reason."""
    results = list(results)
    reasons = {}
    for result in results:
        if result.status == REFERENCE_USE and result.exercise not in reasons:
            reasons[result.exercise] = result.output
    for result in results:
        if result.exercise in reasons:
            result.score = 0.0
            if result.status != REFERENCE_USE:
                result.status, result.output = REFERENCE_USE, reasons[result.exercise]


def summarize(results: Iterable[TestResult]) -> list[ExerciseScore]:
    """Points per exercise, in exercise order, with the most telling reason for lost points."""
    by_exercise: dict[str, list[TestResult]] = {}
    for result in results:
        by_exercise.setdefault(result.exercise, []).append(result)
    # The first problem worth telling a student: a broken rule, a broken import, a missing function, ...
    priority = [REFERENCE_USE, IMPORT_ERROR, NOT_DONE, TIMEOUT, CRASHED, ERROR, FAILED]
    scores = []
    for exercise in sorted(by_exercise):
        tests = by_exercise[exercise]
        note = ""
        for status in priority:
            failing = [t for t in tests if t.status == status]
            if failing:
                count = f"{len(failing)} test{'s' if len(failing) > 1 else ''}"
                detail = failing[0].output.splitlines()[0] if failing[0].output else ""
                detail = detail.removeprefix("not done yet: ").removeprefix("0 points for this exercise: ")
                note = f"{status} ({count})" + (f": {detail}" if detail and status != FAILED else "")
                break
        scores.append(ExerciseScore(
            exercise=exercise, score=sum(t.score for t in tests), max_score=sum(t.max_score for t in tests),
            n_passed=sum(t.status == PASSED for t in tests), n_tests=len(tests), note=note,
        ))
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


def gradescope_results(results: Sequence[TestResult], execution_time: float = 0.0, note: str = "") -> dict:
    """A run in Gradescope's results.json format (see the module's docstring)."""
    tests = [
        {
            "name": f"{r.exercise}: {r.name.split('::', 1)[-1]}",
            "score": r.score,
            "max_score": r.max_score,
            "status": "passed" if r.status == PASSED else "failed",
            "visibility": r.visibility,
            "output": r.output if r.output else r.status,
            "extra_data": {"status": r.status, "seconds": round(r.seconds, 3)},
        }
        for r in results
    ]
    output = format_summary(summarize(results)) if results else "no graded test ran"
    return {
        "score": sum(r.score for r in results),
        "execution_time": int(round(execution_time)),
        "output": (note + "\n\n" if note else "") + output,
        "visibility": VISIBLE,
        "stdout_visibility": "hidden",
        "tests": tests,
    }


def write_gradescope(path: str | os.PathLike, results: Sequence[TestResult], execution_time: float = 0.0,
                     note: str = "") -> Path:
    """Write ``gradescope_results`` as JSON to ``path`` (folders are created; written atomically)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(gradescope_results(results, execution_time, note), indent=2) + "\n",
                       encoding="utf-8")
    os.replace(partial, path)
    return path


def results_as_dicts(results: Sequence[TestResult]) -> list[dict]:
    """The results as plain dicts (for logs)."""
    return [asdict(r) for r in results]


def _number(value: float) -> str:
    return f"{value:g}"


__all__ = [
    "CRASHED", "ERROR", "ExerciseNotFoundError", "ExerciseScore", "FAILED", "HIDDEN", "IMPORT_ERROR", "NOT_DONE",
    "PASSED", "REFERENCE_USE", "TIMEOUT", "TestResult", "VISIBLE", "describe_failure", "disqualify",
    "format_summary", "gradescope_results", "results_as_dicts", "summarize", "write_gradescope",
]
