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
import json
import re
from pathlib import Path

# The repository's top folder (where solutions/, exercises/ and tests/ live).
COURSE_ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS_DIR = COURSE_ROOT / "solutions"
EXERCISES_DIR = COURSE_ROOT / "exercises"

BEGIN_MARKER = "### BEGIN SOLUTION"
END_MARKER = "### END SOLUTION"
HINT_MARKER = "### HINT"  # "### HINT 1: ...", "### HINT 2: ...": tiers revealed one at a time


# ------------------------------------------------------------------------------------------------
# Generating exercises/ from solutions/
# ------------------------------------------------------------------------------------------------
class MarkerError(ValueError):
    """A solution file whose ``### BEGIN SOLUTION`` / ``### END SOLUTION`` markers do not pair up."""


HINT_LINE = re.compile(r"^### HINT(?: (\d+))?:(.*)$")
HINTS_FILE = "hints.json"


def _parse(solution_source: str, filename: str):
    """The solution's lines, and for each solution block: (begin line, end line, qualified name, tiers)."""
    try:
        tree = ast.parse(solution_source, filename=filename)
    except SyntaxError as error:
        raise MarkerError(f"{filename} is not valid Python ({error.msg}, line {error.lineno}): fix the solution first") from None
    functions = []  # (first line, last line, qualified name)

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    functions.append((child.lineno, child.end_lineno or child.lineno, name))
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(tree, "")

    def enclosing_function(line_number: int) -> str:
        inside = [f for f in functions if f[0] <= line_number <= f[1]]
        if not inside:
            raise MarkerError(
                f"{filename}, line {line_number}: a solution block must sit inside a function or method body"
            )
        return max(inside, key=lambda f: f[0])[2]  # the innermost one

    lines = solution_source.splitlines()
    blocks = []
    tiers: list[str] = []
    inside_block = False
    begin_line = 0
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if inside_block:
            if stripped.startswith(BEGIN_MARKER):
                raise MarkerError(f"{filename}, line {number}: {BEGIN_MARKER} inside the block opened at line {begin_line}")
            if stripped.startswith(END_MARKER):
                inside_block = False
                blocks[-1][1] = number
            continue
        hint = HINT_LINE.match(stripped)
        if hint:
            tier, text = hint.group(1), hint.group(2).strip()
            if tier is None or (tiers and int(tier) == len(tiers)):
                if not tiers:
                    tiers.append(text)
                else:
                    tiers[-1] = f"{tiers[-1]} {text}".strip()
            elif int(tier) == len(tiers) + 1:
                tiers.append(text)
            else:
                raise MarkerError(f"{filename}, line {number}: hint {tier} follows hint {len(tiers)}: number them 1, 2, 3")
            continue
        if stripped.startswith(END_MARKER):
            raise MarkerError(f"{filename}, line {number}: {END_MARKER} without a {BEGIN_MARKER} before it")
        if stripped.startswith(BEGIN_MARKER):
            inside_block, begin_line = True, number
            blocks.append([number, None, enclosing_function(number), tiers])
            tiers = []
            continue
        if tiers:
            raise MarkerError(f"{filename}, line {number - 1}: {HINT_MARKER} lines must come right before {BEGIN_MARKER}")
    if inside_block:
        raise MarkerError(f"{filename}, line {begin_line}: {BEGIN_MARKER} is never closed by {END_MARKER}")
    if tiers:
        raise MarkerError(f"{filename}: {HINT_MARKER} lines at the end of the file belong to no solution block")
    return lines, blocks


def make_exercise(solution_source: str, filename: str = "<solution>") -> str:
    """The exercise (student) version of one solution module.

    Every block between ``### BEGIN SOLUTION`` and ``### END SOLUTION`` is replaced by a
    ``raise NotImplementedError`` at the marker's indentation, whose message names the enclosing
    function and says how to reveal its hints.  The hints themselves (the ``### HINT 1: ...``,
    ``### HINT 2: ...`` lines right above the block, one tier per number) are not copied into the
    exercise: they go to ``hints.json`` (``make_hints``), revealed one at a time by
    ``rldt_course.grading.hint("<module>.<function>")``.  Everything else is kept as it is.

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
        When a marker is unpaired, nested, outside a function, hints are misnumbered or
        misplaced, or the result is not valid Python.
    """
    lines, blocks = _parse(solution_source, filename)
    module = Path(filename).stem
    output: list[str] = []
    skip_until = 0
    block_at = {b[0]: b for b in blocks}
    for number, line in enumerate(lines, start=1):
        if number <= skip_until or HINT_LINE.match(line.strip()):
            continue
        if number in block_at:
            _, end, function, tiers = block_at[number]
            skip_until = end
            indent = line[: len(line) - len(line.lstrip())]
            short = function.rsplit(".", 1)[-1]
            if tiers:
                how = f"hint({f'{module}.{function}'!r}) shows hint 1 of {len(tiers)}"
                output.append(f"{indent}# TODO: your code here (replace the raise below).  Stuck? {how}.")
                message = f"{short}() is not written yet: see its docstring, or {how}"
            else:
                output.append(f"{indent}# TODO: your code here (replace the raise below).")
                message = f"{short}() is not written yet: see its docstring"
            output.append(f"{indent}raise NotImplementedError({message!r})")
            continue
        output.append(line)

    header = (
        f"# Generated from solutions/{Path(filename).name} by `python -m rldt_course.grading generate`:\n"
        "# in the course repository regenerate it instead of editing it.  Students: this copy is yours;\n"
        "# replace each `raise NotImplementedError(...)` with your code and grade it with\n"
        "# `python -m pytest --impl=exercises`.  Hints, one at a time:\n"
        "# `from rldt_course.grading import hint; hint(\"<module>.<function>\")`.\n"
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


def make_hints(solution_source: str, filename: str = "<solution>") -> dict[str, list[str]]:
    """``"<module>.<function>" -> [hint 1, hint 2, ...]`` for the solution blocks of one module."""
    _, blocks = _parse(solution_source, filename)
    module = Path(filename).stem
    return {f"{module}.{function}": tiers for _, _, function, tiers in blocks if tiers}


def expected_exercises(solutions_dir: Path = SOLUTIONS_DIR) -> dict[str, str]:
    """``file name -> generated text`` for every module of ``solutions_dir``, and ``hints.json``."""
    solutions_dir = Path(solutions_dir)
    if not solutions_dir.is_dir():
        raise FileNotFoundError(f"no solutions folder at {solutions_dir}: run from a checkout of the course repository")
    expected, hints = {}, {}
    for path in sorted(solutions_dir.glob("*.py")):
        source = path.read_text(encoding="utf-8")
        expected[path.name] = make_exercise(source, path.name)
        hints.update(make_hints(source, path.name))
    expected[HINTS_FILE] = json.dumps(hints, indent=1, ensure_ascii=False) + "\n"
    return expected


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
    if (exercises_dir / HINTS_FILE).is_file():
        present[HINTS_FILE] = exercises_dir / HINTS_FILE
    problems = []
    for name in sorted(set(expected) | set(present)):
        if name not in present:
            problems.append(f"exercises/{name} is missing")
        elif name not in expected:
            problems.append(f"exercises/{name} has no solutions/{name}")
        elif name == HINTS_FILE and present[name].read_text(encoding="utf-8") != expected[name]:
            problems.append(f"exercises/{HINTS_FILE} differs from the hints in solutions/")
        elif present[name].read_text(encoding="utf-8") != expected[name]:
            problems.append(f"exercises/{name} differs from what solutions/{name} generates")
    return problems


