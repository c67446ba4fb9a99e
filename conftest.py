"""Pytest set-up for the whole repository (the library's doctests, the tests, the notebooks).

The notebooks run in kernels that nbval starts; :mod:`tests.figure_labels` is installed in
each of them through an IPython startup file in a temporary ``IPYTHONDIR``, so that every
figure a notebook shows is checked for axis labels (see that module).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
_STARTUP = """import sys
sys.path.insert(0, {tests!r})
import figure_labels
figure_labels.install()
"""


def pytest_configure(config):
    if os.environ.get("LFTEACH_NO_FIGURE_CHECK"):
        return
    home = Path(tempfile.mkdtemp(prefix="lfteach-ipython-"))
    startup = home / "profile_default" / "startup"
    startup.mkdir(parents=True)
    (startup / "00-figure-labels.py").write_text(_STARTUP.format(tests=str(ROOT / "tests")))
    os.environ["IPYTHONDIR"] = str(home)


def pytest_unconfigure(config):
    home = os.environ.get("IPYTHONDIR", "")
    if Path(home).name.startswith("lfteach-ipython-"):
        import shutil

        shutil.rmtree(home, ignore_errors=True)
