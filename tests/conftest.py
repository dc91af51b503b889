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

from rldt_course.grading import pytest_plugin


def pytest_addoption(parser):
    pytest_plugin.add_options(parser)


def pytest_configure(config):
    if not config.pluginmanager.is_registered(pytest_plugin):
        config.pluginmanager.register(pytest_plugin, "rldt_course_grading")
