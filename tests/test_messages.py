"""The library's log messages: silent by default (a NullHandler), plain stdout lines in the course.

The monitors of §VII-VIII log on ``"lfteach.outages"``. Without a handler Python's
last resort would write the warnings to stderr, which JupyterLab shows as red
boxes; :func:`lfteach.show_messages` (called in the course's imports cells)
prints them as ordinary lines instead, and the ``lfteach`` command keeps its
own stderr lines.
"""

from __future__ import annotations

import logging
import subprocess
import sys

import pytest

import lfteach
from lfteach import outages
from lfteach.cli import main

#: A persistent GPS outage, then the fix that ends it: one WARNING, one INFO record.
_OUTAGE = """
from lfteach import outages
st = outages.gps_monitor_init(0.0)
for k in range(1, 31):
    st, _ = outages.gps_monitor_step(st, 0.1 * k, k > 25, timeout=2.0)
"""


def _python(code: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter: no pytest logging handlers that would hide the last resort."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


def test_a_script_prints_nothing_it_did_not_ask_for():
    quiet = _python(_OUTAGE)
    assert quiet.returncode == 0 and quiet.stdout == "" and quiet.stderr == "", quiet
    # the same without the library's NullHandler: Python's last resort writes the warning to stderr
    unhandled = _python(
        "import logging, lfteach\nlogging.getLogger('lfteach').handlers.clear()\n" + _OUTAGE
    )
    assert "leader: persistent GPS outage at t=2.000 s" in unhandled.stderr, unhandled


def test_show_messages_prints_plain_lines_on_stdout_and_errors_on_stderr():
    shown = _python("import lfteach\nlfteach.show_messages()\nlfteach.show_messages()\n" + _OUTAGE)
    assert shown.returncode == 0 and shown.stderr == "", shown
    assert shown.stdout.splitlines() == [  # once each, although show_messages ran twice
        "lfteach: leader: persistent GPS outage at t=2.000 s (no valid fix for 2.000 s, timeout 2.000 s)",
        "lfteach: leader: GPS restored at t=2.600 s after 2.600 s without a valid fix",
    ]
    errors = _python(
        "import logging, lfteach\nlfteach.show_messages()\n"
        "logging.getLogger('lfteach.outages').error('broken')\n"
    )
    assert errors.stdout == "" and errors.stderr == "lfteach: broken\n", errors


def test_show_messages_follows_the_current_stdout_and_comes_off_cleanly(capsys):
    logger = logging.getLogger("lfteach")
    before = logger.level, list(logger.handlers)
    lfteach.show_messages(level=logging.WARNING)
    try:
        st = outages.link_monitor_init(0.0)
        for k in range(1, 80):
            st, _ = outages.link_monitor_step(st, 0.1 * k, None if k < 70 else 0.1 * k, timeout=5.0)
        out = capsys.readouterr()
        assert out.out.startswith("lfteach: follower_1: communication lost at t=5.000 s"), out
        assert len(out.out.splitlines()) == 1 and out.err == ""  # the INFO "restored" is below WARNING
    finally:
        lfteach.show_messages(False)
    assert (logger.level, logger.handlers) == before
    with pytest.raises(ValueError, match=r"^enabled"):
        lfteach.show_messages("yes")
    with pytest.raises(ValueError, match=r"^level"):
        lfteach.show_messages(level="INFO")


def test_the_command_keeps_its_own_lines_after_show_messages(tmp_path, capsys):
    """In a notebook that called show_messages, ``lfteach run`` still prints each line once, on stderr."""
    scenario = tmp_path / "lossy.toml"
    scenario.write_text(
        "[simulation]\nduration = 12.0\n"
        '[[faults]]\nkind = "comm_loss"\nrobot = "follower_1"\nstart = 2.0\nend = 9.0\n'
    )
    lfteach.show_messages()
    try:
        handlers = list(logging.getLogger("lfteach").handlers)
        assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--no-plots"]) == 0
        out = capsys.readouterr()
        assert out.err.count("lfteach: follower_1: communication lost") == 1, out.err
        assert "communication" not in out.out
        assert logging.getLogger("lfteach").handlers == handlers  # show_messages' handler is back
    finally:
        lfteach.show_messages(False)
