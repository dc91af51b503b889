"""The graded tests' pytest plugin (registered by ``tests/conftest.py``).

    python -m pytest                                   # everything, exercises against solutions/
    python -m pytest --impl=exercises                  # only the graded tests, against exercises/
    python -m pytest --impl=/path/to/copy --gradescope=results.json   # a submission, for Gradescope
    python -m pytest --impl=... --hidden-tests=/instructor/hidden      # plus an instructor's hidden cases

Each graded test file declares ``EXERCISE = Exercise(...)`` (``rldt_course.grading.policy``) and
its tests take the fixture ``ex``: a ``StudentModule``, the handle on a child process that runs
the student's module (``rldt_course.grading.sandbox``).  The tests compute the reference here and
compare; the student's code never runs in this process.  Each graded test has points
(``@pytest.mark.points(n)``); at the end a table shows the points per exercise, and
``--gradescope=PATH`` writes Gradescope's results.json -- always, also when a child died or hung
(a placeholder is written first, so even a crash of pytest itself leaves a file).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from rldt_course.grading import loading, scoring
from rldt_course.grading.markers import COURSE_ROOT
from rldt_course.grading.policy import Exercise
from rldt_course.grading.sandbox import CheckoutWatch, Limits, ReferenceUseError, StudentModule, isolation_mode

EXERCISE_TESTS = COURSE_ROOT / "tests" / "exercises"
IMPORTING_AT_ONCE = 3  # children importing side by side, ahead of their exercise (more would fight for the CPU)

_STATE = pytest.StashKey[dict]()


def add_options(parser) -> None:
    """The plugin's command-line options (called from the conftest's ``pytest_addoption``)."""
    group = parser.getgroup("rldt-course grading")
    group.addoption(
        "--impl", default=None,
        help="where the graded exercise modules come from: 'solutions' (default), 'exercises' (the student's "
             "copy) or a folder path; also the RLDT_IMPL environment variable",
    )
    group.addoption("--gradescope", metavar="PATH", default=None, help="write Gradescope's results.json to PATH")
    group.addoption("--hidden-tests", metavar="DIR", default=None,
                    help="a folder of extra graded test files (an instructor's hidden cases, shown after publishing)")
    defaults = Limits()
    group.addoption("--exercise-timeout", type=float, default=None,
                    help=f"time limit in seconds of each graded test (default {defaults.test_seconds:g})")
    group.addoption("--import-timeout", type=float, default=None,
                    help=f"time limit in seconds to import an exercise module (default {defaults.import_seconds:g})")
    group.addoption("--exercise-budget", type=float, default=None,
                    help=f"time in seconds all of one exercise's tests may take (default {defaults.exercise_seconds:g})")


def pytest_configure(config):
    config.addinivalue_line("markers", "points(n): the points a graded exercise test is worth")
    impl = config.getoption("--impl") or os.environ.get(loading.IMPL_ENV_VAR) or loading.DEFAULT_IMPL
    try:
        directory = loading.impl_directory(impl)
    except FileNotFoundError as error:
        raise pytest.UsageError(str(error)) from None
    hidden = config.getoption("--hidden-tests")
    if hidden:
        hidden_dir = Path(hidden).expanduser().resolve()
        if not hidden_dir.is_dir():
            raise pytest.UsageError(f"--hidden-tests={hidden} is not a folder: give the folder of the hidden test files")
        config.args.append(str(hidden_dir))
    else:
        hidden_dir = None
    defaults = Limits()
    limits = Limits(
        test_seconds=_option(config, "--exercise-timeout", defaults.test_seconds),
        import_seconds=_option(config, "--import-timeout", defaults.import_seconds),
        exercise_seconds=_option(config, "--exercise-budget", defaults.exercise_seconds),
    )
    if not config.pluginmanager.has_plugin("rldt_course_grading_recorder"):
        config.pluginmanager.register(_Recorder(), "rldt_course_grading_recorder")
    config.stash[_STATE] = {
        "impl": impl, "directory": directory, "hidden": hidden_dir, "limits": limits, "results": {},
        "modules": {}, "order": [], "started": time.monotonic(), "watch": None,
    }
    if impl != loading.DEFAULT_IMPL:
        if config.option.tbstyle == "auto":
            config.option.tbstyle = "short"  # students get short tracebacks for wrong answers
        config.option.reportchars = ""  # the table of points replaces pytest's list of failed tests
    path = config.getoption("--gradescope")
    if path:  # a placeholder first: a results file exists whatever happens next
        scoring.write_gradescope(path, [], note="grading did not finish: the grader stopped before the end")


def _option(config, name: str, default: float) -> float:
    value = config.getoption(name)
    return default if value is None else value


def _state(config) -> dict:
    return config.stash[_STATE]


def is_graded(item) -> bool:
    path = Path(str(item.fspath)).resolve()
    hidden = _state(item.config)["hidden"]
    return EXERCISE_TESTS in path.parents or (hidden is not None and hidden in path.parents)


def _visibility(item) -> str:
    hidden = _state(item.config)["hidden"]
    path = Path(str(item.fspath)).resolve()
    return scoring.HIDDEN if hidden is not None and hidden in path.parents else scoring.VISIBLE


def exercise_of(item) -> str:
    """The exercise a graded test grades: its module's ``EXERCISE.name``."""
    declared = getattr(item.module, "EXERCISE", None)
    if isinstance(declared, Exercise):
        return declared.name
    return Path(str(item.fspath)).stem.removeprefix("test_")


def pytest_ignore_collect(collection_path, config):
    """Grading a student's copy: do not even import the reference package's own tests."""
    state = _state(config)
    if state["impl"] == loading.DEFAULT_IMPL:
        return None
    path = Path(collection_path).resolve()
    for graded in (EXERCISE_TESTS, state["hidden"]):
        if graded is None:
            continue
        if path == graded or graded in path.parents or (path.is_dir() and graded.is_relative_to(path)):
            return None
    return True


def pytest_collection_modifyitems(session, config, items):
    state = _state(config)
    if state["impl"] != loading.DEFAULT_IMPL:
        kept = [item for item in items if is_graded(item)]
        deselected = [item for item in items if not is_graded(item)]
        if deselected:
            config.hook.pytest_deselected(items=deselected)
            items[:] = kept
    order = []
    for item in items:
        if not is_graded(item):
            continue
        if item.get_closest_marker("points") is None:
            raise pytest.UsageError(f"{item.nodeid} is a graded test without @pytest.mark.points(n)")
        if not isinstance(getattr(item.module, "EXERCISE", None), Exercise):
            raise pytest.UsageError(f"{item.fspath} is a graded test file without EXERCISE = Exercise(...)")
        path = Path(str(item.fspath)).resolve()
        if path not in order:
            order.append(path)
    state["order"] = order


def _student_module(config, test_file: Path, module) -> StudentModule:
    state = _state(config)
    modules = state["modules"]
    if test_file not in modules:
        if state["watch"] is None:
            state["watch"] = CheckoutWatch(COURSE_ROOT, [state["directory"]])
        extra = [state["hidden"]] if state["hidden"] is not None else []
        protected = [COURSE_ROOT] + extra
        results = config.getoption("--gradescope")
        if results:  # the results file's folder, too: only this process writes there
            protected.append(Path(results).resolve().parent)
        modules[test_file] = StudentModule(
            module.EXERCISE, state["directory"], test_file, state["limits"], protected=protected,
            extra_paths=extra, watch=state["watch"],
        )
    return modules[test_file]


def _prestart(config) -> None:
    """Start the children of the coming exercises, so their imports overlap the tests being run.

    At most ``IMPORTING_AT_ONCE`` import at a time (a hung import holds its place until its
    timeout), and only when the child is kept from the checkout by the system (another user or a
    read-only mount): with the signature check alone, children run one at a time so that a change
    to the checkout is pinned on the exercise that made it.
    """
    if isolation_mode() == "signature only":
        return
    state = _state(config)
    for student in state["modules"].values():
        student.poll()
    importing = sum(student.importing for student in state["modules"].values())
    for path in state["order"]:
        if importing >= IMPORTING_AT_ONCE:
            break
        if path in state["modules"]:
            continue
        module = _module_of_path(config, path)
        if module is not None:
            student = _student_module(config, path, module)
            student.start()
            importing += student.importing


def _module_of_path(config, path: Path):
    for item in getattr(config, "_rldt_items", []):
        if Path(str(item.fspath)).resolve() == path:
            return item.module
    return None


def pytest_collection_finish(session):
    session.config._rldt_items = [item for item in session.items if is_graded(item)]


@pytest.fixture(scope="module")
def ex(request):
    """The student's exercise module, in its child process (see ``rldt_course.grading.sandbox``)."""
    test_file = Path(str(request.node.fspath)).resolve()
    student = _student_module(request.config, test_file, request.module)
    student.start()
    _prestart(request.config)
    yield student
    student.close()
    reason = student.disqualified
    if reason:
        _state(request.config).setdefault("disqualified", {})[request.module.EXERCISE.name] = reason


@pytest.fixture(autouse=True)
def _graded_test_clock(request):
    """Each graded test's calls into the child have the per-test time limit."""
    if "ex" in request.fixturenames:
        request.getfixturevalue("ex").start_test()
        _prestart(request.config)
    yield


@pytest.fixture(scope="session")
def impl(request) -> str:
    """The implementation being graded (``solutions``, ``exercises`` or a folder)."""
    return _state(request.config)["impl"]


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_makereport(item, call):
    """Grading a submission: a failed graded test's report is its short output, not a traceback.

    pytest's traceback of a hypothesis test takes seconds to format and says nothing a student
    can use that the assertion and the counterexample do not; with the solutions (an instructor
    checking the tests) pytest's own report is kept.
    """
    if (call.excinfo is None or call.when != "call" or not is_graded(item)
            or _state(item.config)["impl"] == loading.DEFAULT_IMPL or call.excinfo.errisinstance(pytest.skip.Exception)):
        return None
    status, message = scoring.describe_failure(call.excinfo.value)
    text = message if message is not None else failure_output(call, None)
    return pytest.TestReport(item.nodeid, item.location, {k: 1 for k in item.keywords}, "failed", text, call.when,
                             duration=call.duration, start=call.start, stop=call.stop,
                             user_properties=item.user_properties)


class _Recorder:
    """Records each graded test's result from its report (a plugin object of its own, because the
    module's ``pytest_runtest_makereport`` already makes the reports of graded failures)."""

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_makereport(self, item, call):
        outcome = yield
        report = outcome.get_result()
        if not is_graded(item):
            return
        results = _state(item.config)["results"]
        points = float(item.get_closest_marker("points").args[0])
        result = results.get(item.nodeid)
        if result is None:
            result = scoring.TestResult(item.nodeid, exercise_of(item), points, 0.0, scoring.PASSED,
                                        visibility=_visibility(item))
            results[item.nodeid] = result
        result.seconds += report.duration
        if report.failed:
            error = call.excinfo.value if call.excinfo is not None else None
            status, message = scoring.describe_failure(error) if error is not None else (scoring.ERROR, None)
            if message is not None:
                report.longrepr = message  # one line instead of a traceback
            if result.status == scoring.PASSED:  # keep the first problem of the test
                result.status = status
                result.output = message if message is not None else failure_output(call, report)
        elif report.skipped and result.status == scoring.PASSED:
            result.status, result.output = scoring.ERROR, "skipped"
        if report.when == "teardown" or (report.when == "setup" and report.failed):
            result.score = points if result.status == scoring.PASSED else 0.0


def failure_output(call, report, max_lines: int = 30) -> str:
    """What a student reads for a wrong answer: the assertion first, then the counterexample."""
    lines: list[str] = []
    error = call.excinfo.value if call.excinfo is not None else None
    if error is not None:
        message = str(error).strip()
        lines.append(f"{type(error).__name__}: {message}" if message else type(error).__name__)
        notes = [n for n in getattr(error, "__notes__", []) if "Falsifying" in n or "example" in n.lower()]
        for note in notes:
            lines.extend(note.splitlines())
        crash = getattr(getattr(report, "longrepr", None), "reprcrash", None) if report is not None else None
        if not message and crash is not None:  # a bare assert: pytest's rewritten message
            lines = [crash.message]
    if not lines and report is not None:
        lines = [line for line in (report.longreprtext or "").splitlines() if line.strip()][-max_lines:]
    lines = [line for line in lines if line.strip()]
    if len(lines) > max_lines:
        lines = lines[:max_lines - 1] + [f"... ({len(lines) - max_lines + 1} more lines)"]
    return "\n".join(lines)


def final_results(config) -> list[scoring.TestResult]:
    """The graded results, with the exercises that broke their rules at 0."""
    state = _state(config)
    results = list(state["results"].values())
    for exercise, reason in state.get("disqualified", {}).items():
        line = f"0 points for this exercise: {reason}"
        for result in results:
            if result.exercise == exercise:
                result.status, result.output, result.score = scoring.REFERENCE_USE, line, 0.0
    scoring.disqualify(results)
    return results


def pytest_sessionfinish(session, exitstatus):
    state = session.config.stash.get(_STATE, None)
    if state is None:
        return
    for student in state["modules"].values():
        student.close()  # children of exercises whose tests never ran (deselected, interrupted)
        if student.disqualified:
            state.setdefault("disqualified", {})[student.exercise.name] = student.disqualified
    path = session.config.getoption("--gradescope")
    if path:
        note = "" if exitstatus in (0, 1) else f"grading ended early (pytest exit status {int(exitstatus)})"
        scoring.write_gradescope(path, final_results(session.config), time.monotonic() - state["started"], note)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    results = final_results(config)
    if not results:
        return
    state = _state(config)
    terminalreporter.write_sep("=", f"rldt-course exercises graded against {state['impl']}")
    terminalreporter.write_line(scoring.format_summary(scoring.summarize(results)))
    path = config.getoption("--gradescope")
    if path:
        terminalreporter.write_line(f"Gradescope results written to {path}")


__all__ = ["ReferenceUseError", "add_options", "ex", "exercise_of", "failure_output", "final_results", "impl",
           "is_graded"]
