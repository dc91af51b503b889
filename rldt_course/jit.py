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

import numba

if not numba.config.CACHE_DIR:  # the user did not choose a place (NUMBA_CACHE_DIR)
    numba.config.CACHE_DIR = os.path.join(os.path.expanduser("~"), ".cache", "rldt-course", "numba")

njit = functools.partial(numba.njit, cache=True, nogil=True)
