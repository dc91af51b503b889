"""The course's pytest plugin: grade tests/exercises/ against solutions/ or a student's exercises/.

    python -m pytest                                   # everything, exercises against solutions/
    python -m pytest --impl=exercises                  # only the graded tests, against exercises/
    python -m pytest --impl=/path/to/copy --gradescope=results.json   # a submission, for Gradescope

``--impl`` (or the ``RLDT_IMPL`` environment variable) picks the folder the exercise modules are
imported from.  (Write ``--gradescope=PATH`` with ``=``: given as two words before any test path,
pytest takes PATH for a test path and never loads this plugin.)  ``--exercise-timeout=S`` sets the
time limit of each graded test (default 20 s).  Each graded test has points (``@pytest.mark.points(n)``); at the end of the run
a table shows the points per exercise.  A missing answer (NotImplementedError), a module that does
not import and a test that runs past its time limit are reported in one line, not a traceback.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from rldt_course import grading

EXERCISE_TESTS = Path(__file__).resolve().parent / "exercises"
DEFAULT_EXERCISE_TIMEOUT = 20.0  # seconds per graded test: stops an endless loop, never a correct answer

_RESULTS = pytest.StashKey[dict]()
_IMPL = pytest.StashKey[str]()


def pytest_addoption(parser):
    group = parser.getgroup("rldt-course grading")
    group.addoption(
        "--impl",
        default=None,
        help="where the graded exercise tests import the exercise modules from: 'solutions' (default), "
        "'exercises' (the student's copy) or a folder path; also the RLDT_IMPL environment variable",
    )
    group.addoption("--gradescope", metavar="PATH", default=None, help="write Gradescope's results.json to PATH")
    group.addoption(
        "--exercise-timeout",
        type=float,
        default=None,
        help=f"time limit in seconds of each graded test (default {DEFAULT_EXERCISE_TIMEOUT:g})",
    )


def pytest_configure(config):
    config.addinivalue_line("markers", "points(n): the points a graded exercise test is worth")
    impl = config.getoption("--impl") or os.environ.get(grading.IMPL_ENV_VAR) or grading.DEFAULT_IMPL
    try:
        grading.impl_directory(impl)
    except FileNotFoundError as error:
        raise pytest.UsageError(str(error)) from None
    config.stash[_IMPL] = impl
    config.stash[_RESULTS] = {}
    if impl != grading.DEFAULT_IMPL:
        if config.option.tbstyle == "auto":
            config.option.tbstyle = "short"  # students get short tracebacks for wrong answers
        config.option.reportchars = ""  # the table of points replaces pytest's list of failed tests


def _is_graded(item) -> bool:
    return EXERCISE_TESTS in Path(str(item.fspath)).resolve().parents


def exercise_of(item) -> str:
    """tests/exercises/test_ex01_value_iteration.py -> ex01_value_iteration."""
    return Path(str(item.fspath)).stem.removeprefix("test_")


def _timeout(config) -> float:
    value = config.getoption("--exercise-timeout")
    return DEFAULT_EXERCISE_TIMEOUT if value is None else value


def pytest_ignore_collect(collection_path, config):
    """Grading a student's copy: do not even import the reference package's own tests."""
    if config.stash[_IMPL] == grading.DEFAULT_IMPL:
        return None
    path = Path(collection_path).resolve()
    if path.is_dir() and (path == EXERCISE_TESTS or EXERCISE_TESTS.is_relative_to(path)):
        return None  # a folder on the way to tests/exercises
    if path == EXERCISE_TESTS or EXERCISE_TESTS in path.parents:
        return None
    return True


def pytest_collection_modifyitems(session, config, items):
    impl = config.stash[_IMPL]
    if impl != grading.DEFAULT_IMPL:
        # Grading a student's copy: the reference package's own tests do not depend on it.
        kept = [item for item in items if _is_graded(item)]
        deselected = [item for item in items if not _is_graded(item)]
        if deselected:
            config.hook.pytest_deselected(items=deselected)
            items[:] = kept
    for item in items:
        if _is_graded(item):
            if item.get_closest_marker("points") is None:
                raise pytest.UsageError(f"{item.nodeid} is a graded test without @pytest.mark.points(n)")
            if item.get_closest_marker("timeout") is None:
                item.add_marker(pytest.mark.timeout(_timeout(config)))


@pytest.hookimpl(tryfirst=True)
def pytest_timeout_set_timer(item, settings):
    """Graded tests time out by an exception that hypothesis and ``except Exception`` cannot swallow."""
    if not _is_graded(item) or settings.timeout is None or settings.timeout <= 0:
        return None  # pytest-timeout's own timer

    def handler(signum, frame):
        item._rldt_timed_out = True
        raise grading.ExerciseTimeout(f"timed out after {settings.timeout:g} s")

    def cancel():
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, signal.SIG_DFL)

    item.cancel_timeout = cancel
    signal.signal(signal.SIGALRM, handler)
    # Fire again every second, in case something catches the first one.
    signal.setitimer(signal.ITIMER_REAL, settings.timeout, 1.0)
    return True


@pytest.fixture(scope="module")
def ex(request):
    """The exercise module this test file grades, imported from the chosen implementation."""
    name = Path(str(request.node.fspath)).stem.removeprefix("test_")
    return grading.load_exercise(name, request.config.stash[_IMPL])


@pytest.fixture(scope="session")
def impl(request) -> str:
    """The implementation being graded (``solutions``, ``exercises`` or a folder)."""
    return request.config.stash[_IMPL]


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    if getattr(item, "_rldt_timed_out", False):
        signal.setitimer(signal.ITIMER_REAL, 0)  # it fired: stop repeating while the report is written
    outcome = yield
    report = outcome.get_result()
    if not _is_graded(item):
        return
    results = item.config.stash[_RESULTS]
    points = float(item.get_closest_marker("points").args[0])
    result = results.get(item.nodeid)
    if result is None:
        result = grading.TestResult(item.nodeid, exercise_of(item), points, 0.0, grading.PASSED)
        results[item.nodeid] = result
    if report.failed:
        error = call.excinfo.value if call.excinfo is not None else None
        status, message = grading.describe_failure(error) if error is not None else (grading.ERROR, None)
        if message is not None:
            report.longrepr = message  # one line instead of a traceback
        if result.status == grading.PASSED:  # keep the first problem of the test
            result.status = status
            result.output = message if message is not None else _short_output(report)
    elif report.skipped and result.status == grading.PASSED:
        result.status, result.output = grading.ERROR, "skipped"
    if report.when == "teardown" or (report.when == "setup" and report.failed):
        result.score = points if result.status == grading.PASSED else 0.0


def _short_output(report, max_lines: int = 25) -> str:
    """The end of a failure's report: the assertion and hypothesis' falsifying example."""
    text = report.longreprtext or ""
    lines = [line for line in text.splitlines() if line.strip()]
    return "\n".join(lines[-max_lines:])


def pytest_sessionfinish(session, exitstatus):
    path = session.config.getoption("--gradescope")
    results = list(session.config.stash.get(_RESULTS, {}).values())
    if path:
        grading.write_gradescope(path, results)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    results = list(config.stash.get(_RESULTS, {}).values())
    if not results:
        return
    impl = config.stash[_IMPL]
    terminalreporter.write_sep("=", f"rldt-course exercises graded against {impl}")
    terminalreporter.write_line(grading.format_summary(grading.summarize(results)))
    path = config.getoption("--gradescope")
    if path:
        terminalreporter.write_line(f"Gradescope results written to {path}")
