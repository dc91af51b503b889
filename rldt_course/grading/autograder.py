"""The Gradescope autograder: building its zip (``make autograder``) and what ``run_autograder`` runs.

Gradescope takes a zip with ``setup.sh`` (installs the dependencies once, when the image is
built) and ``run_autograder`` (grades one submission) at its root, unpacked into
``/autograder/source``; the student's files arrive in ``/autograder/submission`` and the
results go to ``/autograder/results/results.json``.  The zip built here holds the
``rldt_course`` package, the Nao model (``robots/``), the graded tests (``tests/exercises`` and
the plugin's ``tests/conftest.py``), ``pyproject.toml`` and ``environment.txt`` -- never
``solutions/`` -- plus, when the instructor gives one, a folder of hidden test files
(``hidden_tests/``, shown to students after grades are published).

``run_autograder`` calls ``python -m rldt_course.grading.autograder run``, which finds the folder
of the submission holding the exercise modules, runs the graded tests on it through pytest
(student code only ever runs in the grader's child processes) and makes sure a results file is
written whatever happens.  Every path is configurable, so CI runs it in a temporary folder laid
out like Gradescope's::

    python -m rldt_course.grading autograder --out dist/autograder.zip [--hidden-tests DIR]
    AUTOGRADER_ROOT=/tmp/ag /tmp/ag/run_autograder       # /tmp/ag/{source,submission,results}
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
import zipfile
from collections.abc import Sequence
from pathlib import Path

from rldt_course.grading import scoring
from rldt_course.grading.markers import COURSE_ROOT

# What the zip holds, relative to the course root (folders are walked; caches left out).
CONTENTS = ("rldt_course", "robots", "tests/conftest.py", "tests/exercises", "pyproject.toml", "setup.py",
            "environment.txt", "README.md")
LEFT_OUT = ("solutions", "exercises", ".venv", "results")
HIDDEN_FOLDER = "hidden_tests"
EXERCISE_FILE = re.compile(r"^ex\d\d_\w+\.py$")
GRADING_SECONDS = 40 * 60  # Gradescope's default limit; the grader's own limits end far sooner

SETUP_SH = """#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder image.
set -euo pipefail
cd /autograder/source
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
PY=""
for candidate in python3.13 python3.12 python3.11; do
    if command -v "$candidate" >/dev/null; then PY="$candidate"; break; fi
done
if [ -z "$PY" ]; then
    apt-get install -y -q python3.11 python3.11-venv
    PY=python3.11
fi
apt-get install -y -q "${PY}-venv" || apt-get install -y -q python3-venv
"$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r environment.txt
.venv/bin/python -m pip install --quiet --no-deps -e .
# The grader's children run as the user nobody: they must be able to read the course and run the venv.
chmod -R a+rX /autograder/source
"""

RUN_AUTOGRADER = """#!/usr/bin/env bash
# Gradescope runs this for every submission.  Paths are configurable for tests:
#   AUTOGRADER_ROOT (default /autograder): its source/, submission/ and results/results.json
#   RLDT_AUTOGRADER_PYTHON (default $AUTOGRADER_ROOT/source/.venv/bin/python)
ROOT="${AUTOGRADER_ROOT:-/autograder}"
SOURCE="$ROOT/source"
PYTHON="${RLDT_AUTOGRADER_PYTHON:-$SOURCE/.venv/bin/python}"
cd "$SOURCE" || exit 1
export PYTHONPATH="$SOURCE" MPLBACKEND=Agg
exec "$PYTHON" -m rldt_course.grading.autograder run --source "$SOURCE" \\
    --submission "$ROOT/submission" --results "$ROOT/results/results.json" "$@"
"""


# ------------------------------------------------------------------------------------------------
# Building the zip
# ------------------------------------------------------------------------------------------------
def build(out: Path, root: Path = COURSE_ROOT, hidden_tests: Path | None = None) -> Path:
    """Write the autograder zip to ``out`` and return its path.

    Parameters
    ----------
    out : Path
        The zip to write (its folder is created).
    root : Path
        The course checkout to take the package and the graded tests from.
    hidden_tests : Path, optional
        An instructor-only folder of extra graded test files (``test_exNN_*.py`` in the same
        format as ``tests/exercises``); stored as ``hidden_tests/`` and graded with visibility
        ``after_published``.

    Raises
    ------
    FileNotFoundError
        When a part of the zip is missing from ``root`` or ``hidden_tests`` is not a folder.
    """
    root, out = Path(root), Path(out)
    if hidden_tests is not None and not Path(hidden_tests).is_dir():
        raise FileNotFoundError(f"--hidden-tests {hidden_tests} is not a folder: give the folder of the hidden test files")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        _add_script(archive, "setup.sh", SETUP_SH)
        _add_script(archive, "run_autograder", RUN_AUTOGRADER)
        for item in CONTENTS:
            path = root / item
            if not path.exists():
                raise FileNotFoundError(f"{path} is missing: build the autograder from a full course checkout")
            for file in _files(path):
                archive.write(file, file.relative_to(root).as_posix())
        if hidden_tests is not None:
            for file in _files(Path(hidden_tests)):
                archive.write(file, (Path(HIDDEN_FOLDER) / file.relative_to(hidden_tests)).as_posix())
    os.replace(partial, out)
    return out


def _add_script(archive: zipfile.ZipFile, name: str, text: str) -> None:
    info = zipfile.ZipInfo(name, date_time=(2024, 1, 1, 0, 0, 0))
    info.external_attr = (0o100755 & 0xFFFF) << 16  # executable
    info.compress_type = zipfile.ZIP_DEFLATED
    archive.writestr(info, text)


def _files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    files = []
    for directory, subdirectories, names in os.walk(path):
        subdirectories[:] = sorted(d for d in subdirectories if d not in ("__pycache__", ".pytest_cache", ".hypothesis")
                                   and d not in LEFT_OUT)
        files += [Path(directory) / n for n in sorted(names) if not n.endswith((".pyc", ".partial"))]
    return files


def extract(archive: Path, source: Path) -> None:
    """Unpack the zip as Gradescope does, keeping the scripts executable."""
    with zipfile.ZipFile(archive) as opened:
        for info in opened.infolist():
            path = Path(opened.extract(info, source))
            mode = (info.external_attr >> 16) & 0o777
            if mode:
                path.chmod(mode)


# ------------------------------------------------------------------------------------------------
# Grading one submission
# ------------------------------------------------------------------------------------------------
def find_exercise_folder(submission: Path) -> Path:
    """The folder of the submission holding the exercise modules (``exNN_*.py``).

    Students upload either the files themselves or their repository; the folder with the most
    exercise modules wins (the shallowest on ties).  A submission with none is graded as an
    empty folder (every exercise "not found").
    """
    best, best_count = Path(submission), -1
    candidates = [Path(submission)] + sorted(p for p in Path(submission).rglob("*") if p.is_dir() and not p.is_symlink())
    for folder in candidates:
        if any(part.startswith(".") or part == "__pycache__" for part in folder.relative_to(submission).parts):
            continue
        count = sum(1 for f in folder.iterdir() if f.is_file() and EXERCISE_FILE.match(f.name))
        if count > best_count:
            best, best_count = folder, count
    return best


def run(source: Path, submission: Path, results: Path, hidden_tests: Path | None = None,
        extra_args: Sequence[str] = (), timeout: float = GRADING_SECONDS) -> int:
    """Grade ``submission`` with the graded tests in ``source``; always leave ``results``.

    Returns
    -------
    int
        0 when a results file from the grader was written, 1 when the fallback one was.
    """
    source, submission, results = Path(source).resolve(), Path(submission).resolve(), Path(results).resolve()
    results.parent.mkdir(parents=True, exist_ok=True)
    if results.exists():
        results.unlink()  # never report a stale file
    folder = find_exercise_folder(submission) if submission.is_dir() else submission
    if hidden_tests is None and (source / HIDDEN_FOLDER).is_dir():
        hidden_tests = source / HIDDEN_FOLDER
    command = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "--rootdir", str(source),
               str(source / "tests" / "exercises"), f"--impl={folder}", f"--gradescope={results}", *extra_args]
    if hidden_tests is not None:
        command.append(f"--hidden-tests={Path(hidden_tests).resolve()}")
    started = time.monotonic()
    environment = dict(os.environ, PYTHONPATH=str(source), MPLBACKEND="Agg")
    environment.pop("RLDT_IMPL", None)
    problem = ""
    try:
        completed = subprocess.run(command, cwd=source, env=environment, timeout=timeout, capture_output=True, text=True)
        print(completed.stdout[-20000:])
        print(completed.stderr[-5000:], file=sys.stderr)
        if completed.returncode not in (0, 1):
            problem = f"the grader ended with status {completed.returncode}"
    except subprocess.TimeoutExpired:
        problem = f"grading took more than {timeout:g} s"
    if _finished(results):
        return 0
    note = f"The grader could not finish ({problem or 'no results were written'}): your score is 0 for now; " \
           "tell the course staff."
    scoring.write_gradescope(results, [], time.monotonic() - started, note)
    return 1


def _finished(results: Path) -> bool:
    try:
        data = json.loads(results.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and bool(data.get("tests"))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rldt_course.grading.autograder",
                                     description="Build the Gradescope autograder zip, or grade one submission with it.")
    commands = parser.add_subparsers(dest="command", required=True)
    make = commands.add_parser("build", help="write the autograder zip")
    make.add_argument("--out", type=Path, default=COURSE_ROOT / "dist" / "autograder.zip")
    make.add_argument("--hidden-tests", type=Path, default=None, help="an instructor-only folder of hidden test files")
    grade = commands.add_parser("run", help="grade one submission (what run_autograder calls)")
    grade.add_argument("--source", type=Path, default=Path("/autograder/source"))
    grade.add_argument("--submission", type=Path, default=Path("/autograder/submission"))
    grade.add_argument("--results", type=Path, default=Path("/autograder/results/results.json"))
    grade.add_argument("--hidden-tests", type=Path, default=None)
    args, extra = parser.parse_known_args(argv)
    if args.command == "build":
        if extra:
            parser.error(f"unknown arguments {extra}")
        try:
            path = build(args.out, hidden_tests=args.hidden_tests)
        except FileNotFoundError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f"wrote {path}")
        return 0
    return run(args.source, args.submission, args.results, args.hidden_tests, extra)


if __name__ == "__main__":
    sys.exit(main())
