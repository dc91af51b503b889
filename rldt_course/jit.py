"""Compiling the course's inner loops with numba, and where the compiled code is kept.

``njit`` is ``numba.njit`` with an on-disk cache, so a process (a joblib worker, a notebook
kernel, a grading run) loads the machine code instead of compiling it again.  The cache lives in
the user's cache directory (``~/.cache/rldt-course/numba``, or ``NUMBA_CACHE_DIR`` when set), not
next to the sources: the course checkout is never written to, which the autograder's sandbox
enforces.
"""

from __future__ import annotations

import functools
import os
from typing import Any

import numba

if not numba.config.CACHE_DIR:  # the user did not choose a place (NUMBA_CACHE_DIR)
    numba.config.CACHE_DIR = os.path.join(os.path.expanduser("~"), ".cache", "rldt-course", "numba")

njit = functools.partial(numba.njit, cache=True, nogil=True)


def entry_point(dispatcher: Any, arguments: tuple) -> Any:
    """The compiled code that ``dispatcher`` runs for arguments of exactly these types, to be called directly.

    Calling a numba dispatcher types every argument and looks the types up among its compiled versions: a
    couple of microseconds for a call taking compiled views (``tree_group``), as much as the Python around
    it.  The code found once can be called directly by a caller that always passes arguments of these very
    types (the same kinds of views and arrays, Python ints, floats and bools, tuples of the same lengths): it
    converts each argument to its type without checking it.  Returns the dispatcher itself when it has no
    version of exactly these types, or compiles nothing (NUMBA_DISABLE_JIT).
    """
    overloads = getattr(dispatcher, "overloads", None)
    if overloads is None:
        return dispatcher
    compiled = overloads.get(tuple(dispatcher.typeof_pyval(argument) for argument in arguments))
    return dispatcher if compiled is None else compiled.entry_point
