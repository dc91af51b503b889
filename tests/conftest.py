"""The course's pytest plugin: grade tests/exercises/ against solutions/ or a student's exercises/.

    python -m pytest                                   # everything, exercises against solutions/
    python -m pytest --impl=exercises                  # only the graded tests, against exercises/
    python -m pytest --impl=/path/to/copy --gradescope=results.json   # a submission, for Gradescope

The plugin itself is ``rldt_course.grading.pytest_plugin`` (registered here for the whole run,
so an instructor's ``--hidden-tests=DIR`` outside tests/ gets its fixtures too).  Student code
runs only in child processes, one per exercise; see ``rldt_course.grading.sandbox``.  (Write
``--gradescope=PATH`` with ``=``: given as two words before any test path, pytest takes PATH
for a test path and never loads this plugin.)
"""

import importlib.util
from pathlib import Path

import pytest

from rldt_course.grading import pytest_plugin

# The notebooks' helper module, loaded as the notebooks load it (it is not part of the package).
COURSE = Path(__file__).resolve().parents[1] / "notebooks" / "course.py"


def pytest_addoption(parser):
    pytest_plugin.add_options(parser)


def pytest_configure(config):
    if not config.pluginmanager.is_registered(pytest_plugin):
        config.pluginmanager.register(pytest_plugin, "rldt_course_grading")


@pytest.fixture(scope="module")
def course():
    """``notebooks/course.py`` as a module, loaded afresh for each test module."""
    spec = importlib.util.spec_from_file_location("course", COURSE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
