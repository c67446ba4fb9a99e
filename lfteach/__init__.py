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
``kernels``            the 3-state EKF step written out in floats       Eqs. 2-13, 14-21
``scenario``           scenario files (TOML) to a validated config      --
``sim``                the whole system in one run                      Sec. VI-VIII
``result``             a run's arrays, events, metrics, ``.npz``        --
``plotting``           the run's figures (matplotlib)                   --
``cli``                the ``lfteach`` command                          --
=====================  ==============================================  ==========

The main job in three lines::

    import lfteach
    result = lfteach.simulate(lfteach.load_scenario(), seed=0)
    print(result.metrics()["robots"]["leader"]["rmse_position_m"])
"""

import importlib

__version__ = "0.1.0"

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

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lfteach' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LAZY])
