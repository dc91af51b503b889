"""Build step of rldt-course: the wheel carries the Nao URDF as package data.

``robots/nao_urdf/`` stays the one source of the robot model (``generate_urdf.py`` writes it
there).  Building copies its ``*.urdf`` files into the built package as
``rldt_course/data/nao_urdf/``, where ``rldt_course.nao.urdf`` finds them when there is no
checkout around the package.  Nothing is copied into the source tree, so no copy can drift.
Everything else about the package is in pyproject.toml.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

URDF_SOURCE = Path(__file__).resolve().parent / "robots" / "nao_urdf"
URDF_TARGET = Path("rldt_course") / "data" / "nao_urdf"


class BuildWithURDF(build_py):
    """``build_py`` that also copies robots/nao_urdf/*.urdf into the package (fails if there is none)."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install imports the checkout, which has robots/ itself
        urdfs = sorted(URDF_SOURCE.glob("*.urdf"))
        if not urdfs:
            raise SystemExit(f"no URDF in {URDF_SOURCE}: run `python robots/nao_urdf/generate_urdf.py` first")
        target = Path(self.build_lib) / URDF_TARGET
        self.mkpath(str(target))
        for urdf in urdfs:
            self.copy_file(str(urdf), str(target / urdf.name))


setup(cmdclass={"build_py": BuildWithURDF})
