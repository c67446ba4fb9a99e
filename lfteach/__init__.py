"""lfteach: learn multi-robot state estimation, one idea at a time.

A leader robot drives a predefined path with pure pursuit; followers keep a safe
distance with PID control; every robot estimates its own pose with an Extended
Kalman Filter fed by GPS, wheel encoders and a camera. Each idea of the paper
(``leader-follower-ekf``, Eqs. 1-33) is one module:

=====================  ==============================================  ==========
module                 idea                                            paper
=====================  ==============================================  ==========
``angles``             wrapping angles to [-pi, pi)                     Eq. 2, 21
``kinematics``         differential-drive motion and its Jacobians      Eqs. 1-2
``dead_reckoning``     integrating wheel encoders, growing covariance   Sec. II
``sensors``            GPS, encoder, camera models and noisy readers    Eqs. 5-8, 14-20, 27-33
``outages``            outage processes, GPS and link monitors          Eq. 30, Sec. VII-VIII
``ekf``                EKF predict and update                           Eqs. 3-4, 9-13
``lowpass``            first-order low-pass filter                      Eq. 22
``pid``                PID distance keeping                             Eqs. 23-25
``pure_pursuit``       path tracking                                    Eq. 26
``paths``              predefined paths and CSV paths                   Sec. VI
``errata``             the paper's printed (wrong) forms, for lessons   errata 1-8
``testing``            finite-difference Jacobian checks                --
``scenario``           scenario files (TOML) to a validated config      --
``sim``                the system's step, written once; one run         Sec. VI-VIII
``montecarlo``         many runs of it at once                          --
``result``             a run's arrays, events, metrics, ``.npz``        --
``plotting``           the run's figures (matplotlib)                   --
``cli``                the ``lfteach`` command                          --
=====================  ==============================================  ==========

The main job in three lines::

    import lfteach
    result = lfteach.simulate(lfteach.load_scenario(), seed=0)
    print(result.metrics()["robots"]["leader"]["rmse_position_m"])

Messages
--------
The monitors of §VII-VIII log what happens (a persistent GPS outage, a
communication loss and its end) on the ``"lfteach"`` logger. As the logging
HOWTO asks of a library, that logger has only a :class:`logging.NullHandler`:
nothing prints unless the program using lfteach says where messages go (the
events are in the result either way). The ``lfteach`` command prints them on
stderr; the course's notebooks call :func:`show_messages`, which prints them as
plain lines.
"""

import importlib
import logging
import sys

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

# The top-level names load their module on first use, so ``import lfteach`` stays
# quick and never pulls in the whole simulation (PEP 562).
_LAZY = {
    "simulate": "lfteach.sim",
    "load_scenario": "lfteach.scenario",
    "Scenario": "lfteach.scenario",
    "ScenarioError": "lfteach.scenario",
    "SimResult": "lfteach.result",
    "load_result": "lfteach.result",
}

__all__ = ["__version__", "show_messages", *_LAZY]


class _MessageLines(logging.Handler):
    """``lfteach: <message>`` on the *current* ``sys.stdout`` (``sys.stderr`` from ERROR up)."""

    def __init__(self, level: int, saved_level: int):
        super().__init__(level)
        self.saved_level = saved_level  # the logger's level before, restored on removal
        self.setFormatter(logging.Formatter("lfteach: %(message)s"))

    def emit(self, record):
        try:
            # looked up at each message: Jupyter, pytest or contextlib.redirect_stdout may swap the streams
            stream = sys.stderr if record.levelno >= logging.ERROR else sys.stdout
            stream.write(self.format(record) + "\n")
            stream.flush()
        except Exception:
            self.handleError(record)


def show_messages(enabled: bool = True, *, level: int = logging.INFO) -> None:
    """Print lfteach's log messages as plain ``lfteach: ...`` lines on stdout; for notebooks.

    In a notebook the monitors' messages are part of the lesson (``follower_1:
    communication lost at t=59.900 s ...``), but Python's fallback for a logger
    without a handler writes warnings to stderr, which JupyterLab shows in a red
    box that reads as an error. After ``show_messages()`` every message of the
    ``"lfteach"`` loggers at ``level`` or above is one line of ordinary output
    instead. Errors stay red: a record at ERROR or above goes to stderr, and
    exceptions and :func:`warnings.warn` are not touched.

    It is a call the course makes in its imports cell, not something lfteach
    does by itself on import inside IPython: a library that sets up logging on
    its own surprises the program that uses it (the logging HOWTO), and an
    explicit line tells the reader where the messages come from. Calling it
    again replaces the handler (re-running a cell prints each message once);
    ``show_messages(False)`` removes it and restores the logger's level.
    :func:`lfteach.lessons.outages.quiet_logs` still silences a block.

    Parameters
    ----------
    enabled : bool, optional
        Install the handler (``True``) or remove it (``False``).
    level : int, optional
        Lowest level shown (default ``logging.INFO``: the ends of outages and
        link losses too, as the command line prints them).

    Examples
    --------
    >>> import logging
    >>> show_messages()
    >>> logging.getLogger("lfteach.outages").warning("follower_1: communication lost at t=%.3f s", 59.9)
    lfteach: follower_1: communication lost at t=59.900 s
    >>> show_messages(False)
    >>> logging.getLogger("lfteach.outages").warning("not shown")
    """
    if not isinstance(enabled, bool):
        raise ValueError(f"enabled must be True or False, got {enabled!r}")
    if not isinstance(level, int) or isinstance(level, bool):
        raise ValueError(f"level must be a logging level (an int such as logging.INFO), got {level!r}")
    logger = logging.getLogger(__name__)
    for old in [h for h in logger.handlers if isinstance(h, _MessageLines)]:
        logger.removeHandler(old)
        logger.setLevel(old.saved_level)
        old.close()
    if enabled:
        logger.addHandler(_MessageLines(level, logger.level))
        logger.setLevel(level)


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lfteach' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LAZY])
