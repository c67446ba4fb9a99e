"""Build hook: the wheel carries the course (``lfteach/_course/``), so ``pip install lfteach`` is enough.

Everything else about the package is in ``pyproject.toml``. Which files make up
the course is listed once, in ``lfteach/_coursefiles.py`` (standard library
only, loaded here by path because lfteach's dependencies are not in the build
environment). In an editable install (``pip install -e .``) nothing is copied:
lfteach then reads the course from the clone itself.
"""

import importlib.util
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


def _coursefiles():
    path = HERE / "lfteach" / "_coursefiles.py"
    spec = importlib.util.spec_from_file_location("_lfteach_coursefiles", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class build_py_with_course(build_py):
    """``build_py``, then the course's notebooks and data copied into ``lfteach/_course/``."""

    def run(self):
        super().run()
        if self.editable_mode:
            return
        cf = _coursefiles()
        files = cf.files_in(HERE, "repository")
        if not any(name.startswith("exercises/") for name in files):
            raise SystemExit("setup.py: no course notebooks in notebooks/exercises/: cannot build the wheel")
        target = Path(self.build_lib) / "lfteach" / cf.PACKAGED
        if target.exists():
            shutil.rmtree(target)
        for name, path in files.items():
            dest = target / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, dest)


setup(cmdclass={"build_py": build_py_with_course})
