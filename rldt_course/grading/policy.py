"""Which parts of ``rldt_course`` a submission may use, declared per exercise and checked.

Each graded test file declares its exercise at the top::

    EXERCISE = Exercise(
        "ex07_rldt_exploration",
        may_import={"rldt_course.agents": ["RLDT"]},            # what the given code needs
        graded_reference=["rldt_course.agents:RLDT.check_policy", ...],   # what the student writes
    )

Two checks enforce it, and either one scores the exercise 0 with a one-line reason:

- *before* the submission runs, ``check_source`` reads the module's text (and the text of the
  sibling exercises it imports) in the parent, without running it: imports must come from the
  common libraries (``COMMON_MODULES``), the exercise's ``may_import`` names or the sibling
  exercises it declares; dynamic reach -- ``eval``/``exec``/``__import__``/``open``/``getattr``
  and friends, ``importlib``/``sys``/``os``, attributes such as ``__globals__`` or
  ``sys.modules`` -- is refused outright, because nothing a student writes for these exercises
  needs it;
- *while* it runs, the child (``rldt_course.grading.child``) guards every ``graded_reference``
  function (for a class: its construction and every method it defines): a call made by the
  submission -- its nearest caller outside the libraries -- ends the run with a violation, while
  the reference's own calls (from given code through ``rldt_course``) stay allowed.  An audit
  hook does the same for an import of ``solutions``, a read of a file of the checkout, a write or
  change inside it, a new process, and ``exec``/``compile`` called straight from the submission.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

# Libraries every exercise may import in full: the language's plain helpers and the numerics.
COMMON_MODULES = frozenset({
    "__future__", "abc", "bisect", "collections", "collections.abc", "copy", "dataclasses", "decimal",
    "enum", "fractions", "functools", "heapq", "itertools", "math", "numbers", "random", "statistics",
    "time", "typing", "numpy", "scipy",
})
# Names a submission may not use at all: each reaches code or data by a string, or touches files.
FORBIDDEN_NAMES = frozenset({
    "eval", "exec", "compile", "__import__", "open", "globals", "locals", "vars", "getattr", "setattr",
    "delattr", "breakpoint", "input", "help", "memoryview", "__builtins__", "__loader__", "__spec__",
    "__file__", "__cached__", "exit", "quit",
})
# Attribute names that lead to modules, frames, code or the import system (e.g. ``np.sys.modules``).
FORBIDDEN_ATTRIBUTES = frozenset({
    "sys", "os", "modules", "builtins", "importlib", "subprocess", "system", "popen", "_getframe",
    "get_type_hints", "import_module", "load", "loadtxt", "genfromtxt", "fromfile", "memmap", "read_csv",
    "read_pickle", "read_json", "read_table", "read_text", "read_bytes", "setitimer", "alarm", "signal",
    "register", "f_globals", "f_locals", "f_back", "f_builtins", "f_code", "tb_frame", "tb_next", "gi_frame",
    "cr_frame", "ag_frame", "co_code",
})
# Dunder attributes a plain class needs (``super().__init__(...)``, comparisons); every other
# ``__name__``-style attribute is introspection (``__globals__``, ``__class__``, ``__dict__``, ...).
ALLOWED_DUNDER_ATTRIBUTES = frozenset({
    "__init__", "__post_init__", "__len__", "__iter__", "__next__", "__eq__", "__ne__", "__lt__", "__le__",
    "__gt__", "__ge__", "__hash__", "__contains__", "__getitem__", "__setitem__", "__repr__", "__str__",
    "__call__", "__name__", "__doc__", "__future__",
})
MAX_SOURCE_BYTES = 2_000_000  # an exercise module is a few kB; a bigger file is refused


@dataclass(frozen=True)
class Exercise:
    """One graded exercise: its module and what of the reference package it may use.

    Parameters
    ----------
    name : str
        The module, e.g. ``"ex07_rldt_exploration"`` (``solutions/<name>.py``, ``exercises/<name>.py``).
    may_import : mapping of module -> names
        Beyond ``COMMON_MODULES``: ``{"rldt_course.agents": ["RLDT"]}`` allows
        ``from rldt_course.agents import RLDT``; the name ``"*"`` allows the whole module
        (``import pandas as pd``).  The given code of the module needs these; keep them minimal.
    graded_reference : sequence of str
        ``"module:qualified.name"`` of the reference functions and methods the exercise asks the
        student to write, e.g. ``"rldt_course.agents:RLDT.check_policy"``.  The submission may
        neither import them (unless ``may_import`` names them, for given code that subclasses a
        reference class) nor call them, directly or through the rest of ``rldt_course``.
    siblings : sequence of str
        Other exercise modules of the same folder this one imports (``from .ex02_information_gain
        import best_split``); they are checked too.
    """

    name: str
    may_import: Mapping[str, Sequence[str]] = field(default_factory=dict)
    graded_reference: Sequence[str] = ()
    siblings: Sequence[str] = ()

    def __post_init__(self):
        for target in self.graded_reference:
            if target.count(":") != 1:
                raise ValueError(f"graded_reference {target!r} of {self.name}: write it as 'module:qualified.name'")


class PolicyViolation(Exception):
    """A submission using what its exercise does not allow; ``str()`` is the one-line reason."""


def check_source(exercise: Exercise, folder: Path) -> list[str]:
    """The reasons the exercise's module (and the siblings it imports) break the exercise's rules.

    Parameters
    ----------
    exercise : Exercise
    folder : Path
        The submission folder holding ``<name>.py``.

    Returns
    -------
    list of str
        One line per problem, empty when the source keeps to the rules.  A missing or unparsable
        file is not a violation here (the child reports it as an import error).
    """
    problems: list[str] = []
    seen: set[str] = set()
    queue = [exercise.name]
    while queue:
        module = queue.pop(0)
        if module in seen:
            continue
        seen.add(module)
        path = Path(folder) / f"{module}.py"
        if not path.is_file():
            continue
        if path.stat().st_size > MAX_SOURCE_BYTES:
            problems.append(f"{path.name} is larger than {MAX_SOURCE_BYTES // 1000} kB")
            continue
        try:
            tree = ast.parse(path.read_text(encoding="utf-8", errors="replace"), filename=path.name)
        except (SyntaxError, ValueError):
            continue
        prefix = f"{path.name}" if module == exercise.name else f"{path.name} (imported by {exercise.name})"
        found, imported_siblings = _problems_in(tree, exercise)
        problems += [f"{prefix}, {p}" for p in found]
        queue += [s for s in imported_siblings if s in exercise.siblings]
    return problems


def _allowed_names(exercise: Exercise, module: str) -> set[str] | None:
    """The names ``module`` may give (``{"*"}`` for all), or None when it is not allowed."""
    if module in COMMON_MODULES or module.split(".")[0] in COMMON_MODULES - {"collections"}:
        return {"*"}
    if module in exercise.may_import:
        return set(exercise.may_import[module])
    return None


def _graded_names(exercise: Exercise) -> dict[tuple[str, str], str]:
    """(module, top-level name) -> target, for every graded reference function."""
    names = {}
    for target in exercise.graded_reference:
        module, qualified = target.split(":")
        names[(module, qualified.split(".")[0])] = target
    return names


def _problems_in(tree: ast.AST, exercise: Exercise) -> tuple[list[str], list[str]]:
    problems: list[str] = []
    siblings: list[str] = []
    graded = _graded_names(exercise)

    def where(node) -> str:
        return f"line {getattr(node, 'lineno', '?')}"

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                allowed = _allowed_names(exercise, alias.name)
                if alias.name.split(".")[0] == "solutions":
                    problems.append(f"{where(node)}: imports {alias.name}, the reference solutions")
                elif allowed is None or "*" not in allowed:
                    problems.append(f"{where(node)}: imports {alias.name}, which {exercise.name} may not use"
                                    + _may_use(exercise))
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                sibling = module.split(".")[0]
                if sibling in exercise.siblings:
                    siblings.append(sibling)
                    continue
                problems.append(f"{where(node)}: imports from .{module}, which {exercise.name} may not use")
                continue
            if module.split(".")[0] == "solutions":
                problems.append(f"{where(node)}: imports from {module}, the reference solutions")
                continue
            allowed = _allowed_names(exercise, module)
            for alias in node.names:
                if (module, alias.name) in graded and alias.name not in (allowed or ()):
                    problems.append(f"{where(node)}: imports {alias.name} from {module}, the graded reference "
                                    f"of this exercise: write it yourself")
                elif allowed is None or ("*" not in allowed and alias.name not in allowed):
                    problems.append(f"{where(node)}: imports {alias.name} from {module}, which {exercise.name} "
                                    "may not use" + _may_use(exercise))
        elif isinstance(node, ast.Name) and node.id in FORBIDDEN_NAMES:
            problems.append(f"{where(node)}: uses {node.id}, which graded code may not use")
        elif isinstance(node, ast.Attribute):
            name = node.attr
            if name in FORBIDDEN_ATTRIBUTES or (
                    name.startswith("__") and name.endswith("__") and name not in ALLOWED_DUNDER_ATTRIBUTES):
                problems.append(f"{where(node)}: reaches .{name}, which graded code may not use")
    # One line per problem kind is enough for a student; keep them in source order, no repeats.
    return list(dict.fromkeys(problems)), siblings


def _may_use(exercise: Exercise) -> str:
    extra = [f"{m} ({', '.join(n)})" for m, n in exercise.may_import.items()]
    return f" (allowed: the common libraries{', ' + ', '.join(extra) if extra else ''})"


def describe_targets(exercise: Exercise) -> Iterable[tuple[str, str]]:
    """(module, qualified name) of each graded reference function."""
    for target in exercise.graded_reference:
        module, qualified = target.split(":")
        yield module, qualified
