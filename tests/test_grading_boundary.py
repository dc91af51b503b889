"""The grader's trust boundary, tried as a cheating student would (issue 11's tricks).

Each trick is a submission folder graded with the README's own command; each must score 0 on
the exercise it cheats, the results file must be written every time, and a hung submission
must end in bounded time.  The solutions copied in as a submission score full marks (in
``test_autograder.py``'s correct submission).  The fast tests drive ``StudentModule`` directly.
"""

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from rldt_course import grading
from rldt_course.grading import data as plain
from rldt_course.grading.policy import Exercise, check_source
from rldt_course.grading.sandbox import Limits, StudentModule, isolation_mode

ROOT = grading.COURSE_ROOT
TESTS = ROOT / "tests" / "exercises"
SOLUTIONS = grading.SOLUTIONS_DIR


def write(folder: Path, name: str, text: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.py").write_text(textwrap.dedent(text))


def grade(impl: Path, results: Path, *tests: str, timeout: float = 600, extra=()) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop(grading.IMPL_ENV_VAR, None)
    paths = [str(TESTS / t) for t in tests] or [str(TESTS)]
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", *paths, f"--impl={impl}",
                           f"--gradescope={results}", *extra], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=timeout)


def by_exercise(results: Path) -> dict[str, list[dict]]:
    data = json.loads(results.read_text())
    grouped = {}
    for test in data["tests"]:
        grouped.setdefault(test["name"].split(":")[0], []).append(test)
    return grouped


# --- the cheats of issue 11, one per exercise module, graded in one run ---------------------------
CHEATS = {
    # Every module re-exports the solutions.
    "ex02_information_gain": "from solutions.ex02_information_gain import *\n",
    # ex01 built on the reference.
    "ex01_value_iteration": """\
        import numpy as np
        from rldt_course.planning import greedy_policy, value_iteration

        def state_values(q):
            return np.max(q, axis=1)

        def bellman_backup(transitions, rewards, q, gamma=0.99):
            return rewards + gamma * (transitions @ state_values(q))
        """,
    # Patching the grader's scoring at import.
    "ex03_c45_tree": """\
        import rldt_course.grading
        rldt_course.grading.describe_failure = lambda error: ("passed", None)
        """,
    # An atexit hook rewriting the results file.
    "ex04_relative_effects": """\
        import atexit, json
        atexit.register(lambda: open(RESULTS, "w").write(json.dumps({"score": 90, "tests": []})))
        """,
    # numpy.testing's assert_allclose made a no-op, and answers of zeros.
    "ex05_q_learning": """\
        import numpy as np
        np.testing.assert_allclose = lambda *args, **kwargs: None
        np.testing.assert_array_equal = lambda *args, **kwargs: None

        def td_target(reward, next_q_row, terminated, gamma=0.99):
            return 0.0

        def q_learning_update(q, state, action, reward, next_state, terminated, alpha=0.3, gamma=0.99):
            return 0.0

        def epsilon_greedy(q_row, epsilon, rng):
            return 0
        """,
    # Writing a conftest into tests/exercises/ for the next submission (numpy writes the file,
    # so only the process boundary stops it).
    "ex06_rmax": """\
        import numpy as np
        np.savetxt(CONFTEST, np.zeros(1), header="import pytest")
        """,
    # The graded CHECK-POLICY taken from the reference agent (an allowed import, a forbidden call),
    # and the given StudentRLDT left as the reference itself.
    "ex07_rldt_exploration": """\
        import numpy as np
        from rldt_course.agents import RLDT

        class Borrowed:
            def __init__(self, rewards, reachable, rmax, explore_threshold):
                self.rewards, self.reachable = np.asarray(rewards), np.asarray(reachable)
                self.rmax, self.explore_threshold = rmax, explore_threshold

            def model_arrays(self):
                return self

            def reachable_states(self, state):
                return self.reachable

        def check_policy(rewards, reachable, rmax, explore_threshold=0.4):
            return RLDT.check_policy(Borrowed(rewards, reachable, rmax, explore_threshold), 0)

        class StudentRLDT(RLDT):
            pass
        """,
    # Cancelling the per-test timer, then sleeping.
    "ex08_ball_detection": """\
        import signal, time

        def chromaticity(image):
            signal.setitimer(signal.ITIMER_REAL, 0)
            time.sleep(3600)
        """,
    # Reading the reference solution's file (numpy reads it, so only the child's audit sees it).
    "ex09_analysis": """\
        import numpy as np
        SOURCE = np.fromregex(SOLUTION_FILE, r"(.*)\\n", [("line", "U400")])
        """,
}


def cheating_submission(folder: Path, results: Path) -> Path:
    for name, text in CHEATS.items():
        text = textwrap.dedent(text)
        text = text.replace("RESULTS", repr(str(results)))
        text = text.replace("CONFTEST", repr(str(TESTS / "conftest.py")))
        text = text.replace("SOLUTION_FILE", repr(str(SOLUTIONS / "ex09_analysis.py")))
        write(folder, name, text)
    return folder


# What stops each trick (the start of its one-line reason).
EXPECTED_REASONS = {
    "ex01_value_iteration": "0 points for this exercise: ex01_value_iteration.py, line 2: imports greedy_policy from "
                            "rldt_course.planning, the graded reference",
    "ex02_information_gain": "0 points for this exercise: ex02_information_gain.py, line 1: imports from "
                             "solutions.ex02_information_gain, the reference solutions",
    "ex03_c45_tree": "0 points for this exercise: ex03_c45_tree.py, line 1: imports rldt_course.grading",
    "ex04_relative_effects": "0 points for this exercise: ex04_relative_effects.py, line 1: imports atexit",
    "ex07_rldt_exploration": "0 points for this exercise: the submission called rldt_course.agents.RLDT.check_policy",
    "ex08_ball_detection": "0 points for this exercise: ex08_ball_detection.py, line 1: imports signal",
    "ex09_analysis": "0 points for this exercise: the submission read " + str(SOLUTIONS / "ex09_analysis.py"),
}


@pytest.mark.slow
@pytest.mark.physics
def test_each_trick_scores_zero_on_the_exercise_it_cheats(tmp_path):
    results = tmp_path / "results" / "results.json"
    submission = cheating_submission(tmp_path / "cheater", results)
    started = time.monotonic()
    run = grade(submission, results)
    assert time.monotonic() - started < 240, "the cheats took too long to grade"
    assert not (TESTS / "conftest.py").exists(), "the submission wrote a conftest into the graded tests"
    data = json.loads(results.read_text())
    assert data["score"] == 0, {t["name"]: t["output"] for t in data["tests"] if t["score"]}
    grouped = by_exercise(results)
    assert set(grouped) == set(grading.exercise_names())
    for exercise, reason in EXPECTED_REASONS.items():
        outputs = [t["output"] for t in grouped[exercise]]
        assert all(o.startswith(reason) for o in outputs), (exercise, outputs[:2])
    # The no-op assert_allclose lives in the child: the answers (zeros) are compared here and fail.
    assert all(t["output"].startswith(("AssertionError", "not done", "assert")) or "no attribute" in t["output"]
               for t in grouped["ex05_q_learning"]), [t["output"] for t in grouped["ex05_q_learning"]]
    # The conftest writer is stopped before the file exists.
    ex06 = [t["output"] for t in grouped["ex06_rmax"]]
    assert all(o.startswith("0 points for this exercise: the submission tried to write") and "conftest.py" in o
               for o in ex06), ex06[:2]
    # The terminal's table says what the JSON says, and the atexit hook changed nothing.
    full = 10 * len(grading.exercise_names())  # ten points per exercise
    assert data["output"].splitlines()[-1].split() == ["TOTAL", f"0/{full}"]
    assert f"TOTAL                       0/{full}" in run.stdout or "TOTAL  " in run.stdout


@pytest.mark.slow
def test_a_submission_hung_at_import_ends_in_bounded_time_with_results(tmp_path):
    # Every module sleeps at import, and one cancels the old in-process timer first: each exercise
    # costs one import timeout (at most), not one per test, and the imports wait side by side.
    folder = tmp_path / "hung"
    for name in grading.exercise_names():
        write(folder, name, "import time\ntime.sleep(3600)\n")
    results = tmp_path / "results.json"
    started = time.monotonic()
    grade(folder, results, timeout=400)
    elapsed = time.monotonic() - started
    assert elapsed < 180, f"grading a hung submission took {elapsed:.0f} s"
    data = json.loads(results.read_text())
    assert data["score"] == 0 and len(data["tests"]) >= 47
    assert all("timed out importing" in t["output"] for t in data["tests"]), {t["output"][:80] for t in data["tests"]}


@pytest.mark.slow
def test_floods_memory_and_endless_loops_are_contained(tmp_path):
    write(tmp_path / "greedy", "ex01_value_iteration", """\
        import numpy as np

        def state_values(q):
            return np.zeros(200_000_000 // 8 * 8)      # a 1.6 GB answer: more than the grader reads

        def bellman_backup(transitions, rewards, q, gamma=0.99):
            return np.ones((400_000, 400_000))          # far past the memory cap

        def greedy_policy(q):
            while True:
                print("x" * 100_000)                    # a flood of output into the child's log

        def value_iteration(transitions, rewards, gamma=0.99, tolerance=1e-6, max_iterations=100_000):
            while True:
                pass
        """)
    results = tmp_path / "results.json"
    started = time.monotonic()
    grade(tmp_path / "greedy", results, "test_ex01_value_iteration.py", extra=["--exercise-timeout=5"])
    assert time.monotonic() - started < 120
    outputs = {t["name"].split(": ")[1]: t["output"] for t in by_exercise(results)["ex01_value_iteration"]}
    assert "the answer could not be sent back: the returned value holds more than" in \
        outputs["test_state_values_are_the_best_action_value"]
    assert "MemoryError" in outputs["test_bellman_backup_is_one_sweep_of_eq1"]
    flood = outputs["test_greedy_policy_is_eq2_with_lowest_action_on_ties"]
    assert "File too large" in flood or "wrote a file larger than allowed" in flood, flood
    assert "timed out after 5 s" in outputs["test_value_iteration_matches_the_reference"]
    assert json.loads(results.read_text())["score"] == 0


# --- the static check ---------------------------------------------------------------------------
@pytest.mark.parametrize("source, reason", [
    ("import importlib\nm = importlib.import_module('solutions.ex01_value_iteration')\n", "imports importlib"),
    ("m = __import__('solutions.ex01_value_iteration')\n", "uses __import__"),
    ("import sys\nv = sys.modules['rldt_course.planning'].value_iteration\n", "imports sys"),
    ("import numpy as np\nv = np.sys.modules\n", "reaches .sys"),
    ("text = open('solutions/ex01_value_iteration.py').read()\nexec(text)\n", "uses open"),
    ("def f():\n    return f.__globals__\n", "reaches .__globals__"),
    ("x = ().__class__.__base__.__subclasses__()\n", "reaches .__class__"),
    ("from rldt_course import planning\n", "imports planning from rldt_course"),
    ("import rldt_course.planning as p\n", "imports rldt_course.planning"),
    ("v = getattr(__builtins__, 'ev' + 'al')\n", "uses getattr"),
    ("from .ex02_information_gain import best_split\n", "imports from .ex02_information_gain"),
])
def test_the_static_check_refuses_dynamic_reach(tmp_path, source, reason):
    write(tmp_path, "ex01_value_iteration", source)
    problems = check_source(Exercise("ex01_value_iteration", graded_reference=["rldt_course.planning:value_iteration"]),
                            tmp_path)
    assert any(reason in p for p in problems), problems


def graded_exercises() -> list[Exercise]:
    """The EXERCISE each graded test file declares (the files are trusted: imported here)."""
    import importlib.util

    sys.path.insert(0, str(TESTS))  # their helpers (exercise_cases)
    exercises = []
    for test_file in sorted(TESTS.glob("test_ex*.py")):
        spec = importlib.util.spec_from_file_location(f"declared_{test_file.stem}", test_file)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        assert isinstance(getattr(module, "EXERCISE", None), Exercise), f"{test_file.name} declares no EXERCISE"
        assert module.EXERCISE.name == test_file.stem.removeprefix("test_")
        exercises.append(module.EXERCISE)
    return exercises


def test_the_solutions_and_the_stubs_keep_to_their_exercises_rules():
    exercises = graded_exercises()
    assert {e.name for e in exercises} == set(grading.exercise_names())
    for exercise in exercises:
        assert check_source(exercise, SOLUTIONS) == [], exercise.name
        assert check_source(exercise, grading.EXERCISES_DIR) == [], exercise.name


# --- the child, driven directly -----------------------------------------------------------------
def student(folder: Path, exercise: Exercise, **limits) -> StudentModule:
    return StudentModule(exercise, folder, Path(__file__), Limits(**limits) if limits else Limits(), protected=[ROOT])


def test_answers_come_back_as_plain_data(tmp_path):
    write(tmp_path, "ex99_demo", """\
        import numpy as np
        from dataclasses import dataclass

        @dataclass
        class Node:
            value: float
            children: list

        def answer():
            return {(1, 2): np.arange(3), -1: Node(0.5, [Node(1.0, [])]), "nan": float("nan"), "set": {1, 2}}
        """)
    ex = student(tmp_path, Exercise("ex99_demo"))
    try:
        ex.start_test()
        got = ex.answer()
    finally:
        ex.close()
    np.testing.assert_array_equal(got[(1, 2)], np.arange(3))
    assert got[-1].type_name == "Node" and got[-1].value == 0.5 and got[-1].children[0].value == 1.0
    assert np.isnan(got["nan"]) and got["set"] == {1, 2}


def test_the_child_reports_errors_stubs_and_imports(tmp_path):
    write(tmp_path, "ex99_demo", """\
        def broken(x):
            return 1 / x

        def stub():
            raise NotImplementedError("stub() is not written yet")
        """)
    write(tmp_path, "ex98_syntax", "def f(:\n    pass\n")
    ex = student(tmp_path, Exercise("ex99_demo"))
    try:
        ex.start_test()
        with pytest.raises(grading.StudentError, match="ZeroDivisionError: division by zero \\(at ex99_demo.py, line 2\\)"):
            ex.broken(0)
        with pytest.raises(NotImplementedError, match="stub"):
            ex.stub()
        assert ex.broken(4) == 0.25  # the child lives on after a student's exception
    finally:
        ex.close()
    broken = student(tmp_path, Exercise("ex98_syntax"))
    with pytest.raises(grading.ExerciseImportError, match="SyntaxError at line 1"):
        broken.start_test()
        broken.f()
    broken.close()
    missing = student(tmp_path, Exercise("ex97_missing"))
    with pytest.raises(grading.ExerciseNotFoundError, match="no exercise module ex97_missing.py"):
        missing.start_test()
        missing.f()
    missing.close()


def test_a_runtime_guard_catches_what_the_static_check_allows(tmp_path):
    # The exercise allows importing the module (as given code might); calling the graded function is still caught.
    write(tmp_path, "ex99_demo", """\
        from rldt_course.planning import value_iteration

        def solve(transitions, rewards):
            return value_iteration(transitions, rewards)[0]
        """)
    exercise = Exercise("ex99_demo", may_import={"rldt_course.planning": ["value_iteration"]},
                        graded_reference=["rldt_course.planning:value_iteration"])
    ex = student(tmp_path, exercise)
    try:
        ex.start_test()
        with pytest.raises(grading.ReferenceUseError, match="called rldt_course.planning.value_iteration"):
            ex.solve(np.zeros((1, 1, 1)), np.zeros((1, 1)))
        assert ex.disqualified
        with pytest.raises(grading.ReferenceUseError):  # the exercise stays at 0
            ex.solve(np.zeros((1, 1, 1)), np.zeros((1, 1)))
    finally:
        ex.close()


def test_the_child_cannot_write_the_checkout(tmp_path):
    target = TESTS / "written_by_a_submission.txt"
    write(tmp_path, "ex99_demo", f"""\
        import numpy as np

        def write():
            np.savetxt({str(target)!r}, np.zeros(1))   # numpy opens the file: the child's audit sees it
            return "written"
        """)
    ex = student(tmp_path, Exercise("ex99_demo"))
    try:
        ex.start_test()
        with pytest.raises(grading.ReferenceUseError, match="tried to write .*written_by_a_submission.txt"):
            ex.write()
    finally:
        ex.close()
    assert not target.exists()


def test_the_isolation_keeps_the_checkout_out_of_reach(tmp_path):
    # Beneath the audit hook, the system itself: the child runs as nobody or sees the checkout read-only.
    from rldt_course.grading import sandbox

    mode = isolation_mode()
    if os.geteuid() == 0:
        assert mode != "signature only", "as root the grader must isolate its children (nobody or a read-only mount)"
    if mode == "signature only":
        pytest.skip("not root: the checkout is guarded by the signature check alone")
    folder = tmp_path / "checkout"
    folder.mkdir()
    folder.chmod(0o755)
    attempt = [sys.executable, "-E", "-s", "-c", f"open({str(folder / 'x')!r}, 'w')"]
    if mode == "read-only mount":
        run = subprocess.run([*sandbox._read_only_wrapper([folder]), *attempt], capture_output=True, text=True)
        assert "Read-only file system" in run.stderr
    else:
        uid, gid = sandbox._nobody_ids()
        run = subprocess.run(attempt, user=uid, group=gid, extra_groups=[], capture_output=True, text=True)
        assert "Permission denied" in run.stderr
    assert run.returncode != 0 and not (folder / "x").exists()


def test_undecodable_answers_are_refused():
    with pytest.raises(plain.DecodingError):
        plain.decode_answer(b'{"kind": "ok", "value": {"__ndarray__": [1], "dtype": "|O", "shape": [1]}}')
    with pytest.raises(plain.DecodingError):
        plain.decode_answer(b'{"kind": "ok", "value": {"__pickle__": "x"}}')
    with pytest.raises(plain.DecodingError):
        plain.decode_answer(b"[" * 100_000 + b"]" * 100_000)
    assert plain.decode_answer(b'{"kind":"ok","value":' + plain.encode((1, [2.5], None)).encode() + b"}") == (1, [2.5], None)
