"""The course's exercises and their grader.

- ``markers``: ``exercises/`` generated from ``solutions/`` (``python -m rldt_course.grading generate``);
- ``policy``: what each exercise may use of ``rldt_course`` (``Exercise``), checked on the source;
- ``sandbox`` and ``child``: the trust boundary -- student code runs only in child processes, one per
  exercise, and comes back as plain data (``data``);
- ``scoring``: points per exercise and Gradescope's results.json;
- ``pytest_plugin``: the graded tests' pytest plugin (``--impl``, ``--gradescope``, the points table);
- ``autograder``: the Gradescope autograder zip (``make autograder``) and its ``run_autograder``;
- ``hints``: the exercises' tiered hints, revealed one at a time;
- ``loading``: ``load_exercise`` for the notebooks' your-turn cells (in the notebook's own process).

Command line::

    python -m rldt_course.grading generate   # rewrite exercises/ from solutions/
    python -m rldt_course.grading check      # exit 1 if exercises/ is not what generate would write
    python -m rldt_course.grading.autograder build --out dist/autograder.zip   # the Gradescope zip (make autograder)
"""

from rldt_course.grading.hints import hint
from rldt_course.grading.loading import DEFAULT_IMPL, IMPL_ENV_VAR, exercise_names, impl_directory, load_exercise
from rldt_course.grading.markers import (
    BEGIN_MARKER, COURSE_ROOT, END_MARKER, EXERCISES_DIR, HINT_MARKER, SOLUTIONS_DIR, MarkerError, check,
    expected_exercises, generate, make_exercise,
)
from rldt_course.grading.policy import Exercise, check_source
from rldt_course.grading.sandbox import (
    ExerciseImportError, ExerciseNotFoundError, ExerciseTimeout, Limits, ReferenceUseError, StudentCrash,
    StudentError, StudentModule,
)
from rldt_course.grading.scoring import (
    CRASHED, ERROR, FAILED, HIDDEN, IMPORT_ERROR, NOT_DONE, PASSED, REFERENCE_USE, TIMEOUT, VISIBLE, ExerciseScore,
    TestResult, describe_failure, disqualify, format_summary, gradescope_results, results_as_dicts, summarize,
    write_gradescope,
)

__all__ = [
    "BEGIN_MARKER", "COURSE_ROOT", "CRASHED", "DEFAULT_IMPL", "END_MARKER", "ERROR", "EXERCISES_DIR", "Exercise",
    "ExerciseImportError", "ExerciseNotFoundError", "ExerciseScore", "ExerciseTimeout", "FAILED", "HIDDEN",
    "HINT_MARKER", "IMPL_ENV_VAR", "IMPORT_ERROR", "Limits", "MarkerError", "NOT_DONE", "PASSED", "REFERENCE_USE",
    "ReferenceUseError", "SOLUTIONS_DIR", "StudentCrash", "StudentError", "StudentModule", "TIMEOUT", "TestResult",
    "VISIBLE", "check", "check_source", "describe_failure", "disqualify", "exercise_names", "expected_exercises",
    "format_summary", "generate", "gradescope_results", "hint", "impl_directory", "load_exercise", "make_exercise",
    "results_as_dicts", "summarize", "write_gradescope",
]
