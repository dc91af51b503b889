"""Importing an exercise module in *this* process: for the notebooks' your-turn cells only.

The grader never does this (``rldt_course.grading.sandbox`` runs student code in child
processes); a notebook does, so a student can try their functions on the course's examples.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
import traceback
import types
from pathlib import Path

from rldt_course.grading.markers import EXERCISES_DIR, SOLUTIONS_DIR
from rldt_course.grading.sandbox import ExerciseImportError, ExerciseNotFoundError

IMPL_ENV_VAR = "RLDT_IMPL"  # the environment variable that picks the implementation, like --impl
DEFAULT_IMPL = "solutions"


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
        Import it afresh, with every other exercise module of the folder it imports (after
        editing a file in a notebook session: no kernel restart needed).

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
    package = _package_for(directory)
    qualified = f"{package}.{name}"
    if reload:
        # Every module of the folder, not only this one: ex03 imports ex02 from the same folder,
        # and an edit of ex02 must show up in ex03 too.
        importlib.invalidate_caches()
        for loaded in [m for m in sys.modules if m.startswith(package + ".")]:
            del sys.modules[loaded]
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


