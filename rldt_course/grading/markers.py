"""Generating the students' ``exercises/`` from ``solutions/`` (the ``### BEGIN/END SOLUTION`` markers).

- ``solutions/`` holds the filled-in exercise modules.  The parts a student writes sit between
  ``### BEGIN SOLUTION`` and ``### END SOLUTION`` lines, optionally preceded by ``### HINT: ...``
  lines;
- ``exercises/`` is generated from them (``python -m rldt_course.grading generate``): every
  solution block becomes ``raise NotImplementedError("<function>() is not written yet: ...")``.
  The generated files are never edited by hand in the course repository
  (``python -m rldt_course.grading check`` fails when they drift); a student's copy of
  ``exercises/`` is where the student works.
"""

from __future__ import annotations

import ast
from pathlib import Path

# The repository's top folder (where solutions/, exercises/ and tests/ live).
COURSE_ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS_DIR = COURSE_ROOT / "solutions"
EXERCISES_DIR = COURSE_ROOT / "exercises"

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


