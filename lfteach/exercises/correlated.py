"""Checks for the exercises of notebook 13b (correlated errors down the chain: the consider update).

* :func:`check_consider_S`: the innovation covariance of a reading that depends on
  two estimates with correlated errors, ``S = H P H^T + H C J^T + J C^T H^T + J P_l J^T + R``,
  on camera Jacobians at several geometries; names the usual mistakes (the cross terms
  left out, i.e. erratum 6's folded noise; one of them only, or doubled; subtracted;
  ``P_l`` without its ``J``; a term missing);
* :func:`check_relative_cross`: a sensor the notebook did not use, a reading of the
  predecessor's position relative to the follower in world axes,
  ``z = [x_l - x, y_l - y] + v``: the cross-covariance ``C'`` after one consider
  update. Names the gain without ``C J^T``, ``S`` without its cross terms, ``C`` ignored
  altogether, ``- K J P_l`` left out or added, a sign of ``H`` or ``J`` (only one of
  them: flipping both is the same sensor read the other way), ``(I - K H)`` forgotten,
  and an answer that does not follow its inputs.

Both checks never raise: an answer that is not a matrix of the right shape gets a message.

Examples
--------
>>> check_consider_S(consider_S).status
'correct'
>>> print(check_consider_S(lambda H, J, P, C, P_l, R: H @ P @ H.T + J @ P_l @ J.T + R))
... # doctest: +ELLIPSIS
[incorrect] consider S: for test case 1 of 4 ...
The cross terms are missing...
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lfteach.exercises import (
    Feedback,
    NotAttempted,
    call_attempt,
    correct,
    format_value,
    incorrect,
    matches,
    not_attempted,
)
from lfteach.progress import exercise
from lfteach.sensors import camera_jacobian, camera_jacobian_leader

__all__ = [
    "CONSIDER_CASES",
    "RELATIVE_CASES",
    "RELATIVE_H",
    "RELATIVE_J",
    "check_consider_S",
    "check_relative_cross",
    "consider_S",
    "relative_cross",
]

_RTOL, _ATOL = 1e-7, 1e-12


def _joint(seed: int, scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P (3x3), C (3x2), P_l (2x2)`` of a random joint covariance of [follower pose, predecessor xy]."""
    rng = np.random.default_rng([seed, 1613])
    A = rng.standard_normal((5, 5)) * scale
    Pj = A @ A.T + 1e-3 * np.eye(5)
    return Pj[:3, :3], Pj[:3, 3:], Pj[3:, 3:]


def _camera_case(x, leader_xy, seed, scale, r_std):
    x, leader_xy = np.array(x, dtype=float), np.array(leader_xy, dtype=float)
    P, C, P_l = _joint(seed, scale)
    R = np.diag(np.square(r_std))
    return (camera_jacobian(x, leader_xy), camera_jacobian_leader(x, leader_xy), P, C, P_l, R)


#: Exercise 1: ``(H, J, P, C, P_l, R)``: camera Jacobians (follower pose, predecessor position) at four
#: geometries, cross-covariances of both signs, camera noise of 0.05 m and 1 degree (and others).
CONSIDER_CASES = (
    _camera_case([20.0, 22.0, 0.3], [25.0, 26.0], 1, 0.15, [0.05, np.radians(1.0)]),
    _camera_case([0.0, 0.0, 2.0], [-3.0, 1.5], 2, 0.1, [0.05, np.radians(1.0)]),
    _camera_case([5.0, -4.0, -2.5], [2.0, -8.0], 3, 0.2, [0.1, np.radians(2.0)]),
    _camera_case([-1.0, 3.0, 3.1], [3.5, 3.2], 4, 0.05, [0.02, np.radians(0.5)]),
)


def _S(H, J, P, C, P_l, R, *, cross=(1.0, 1.0), jpj=True, hph=True, r=True):
    H, J, P, C, P_l, R = (np.asarray(a, dtype=float) for a in (H, J, P, C, P_l, R))
    S = cross[0] * H @ C @ J.T + cross[1] * J @ C.T @ H.T
    if hph:
        S = S + H @ P @ H.T
    if jpj is True:
        S = S + J @ P_l @ J.T
    elif jpj == "bare":
        S = S + P_l
    return S + R if r else S


def consider_S(H, J, P, C, P_l, R) -> np.ndarray:
    """The reference of exercise 1: ``S = H P H^T + H C J^T + J C^T H^T + J P_l J^T + R``.

    The covariance of ``y = H e_f + J e_l + v`` when ``E[e_f e_f^T] = P``, ``E[e_l e_l^T] = P_l``,
    ``E[e_f e_l^T] = C`` and ``v`` (covariance ``R``) is independent of both.

    Parameters
    ----------
    H : array_like, shape (m, n)
        Jacobian of the reading with respect to the follower's state.
    J : array_like, shape (m, k)
        Jacobian with respect to the predecessor's state.
    P, C, P_l : array_like, shapes (n, n), (n, k), (k, k)
        The follower's covariance, the cross-covariance, the predecessor's covariance.
    R : array_like, shape (m, m)
        The reading's noise covariance.

    Returns
    -------
    ndarray, shape (m, m)

    Examples
    --------
    >>> consider_S(-np.eye(1), np.eye(1), [[0.04]], [[0.03]], [[0.04]], [[0.01]]).round(4)
    array([[0.03]])
    """
    return _S(H, J, P, C, P_l, R)


_S_MISTAKES: list[tuple[Callable, str]] = [
    (lambda *a: _S(*a, cross=(0.0, 0.0)),
     "The cross terms are missing: that is erratum 6's folded noise, S with C = 0, the S that made the "
     "followers overconfident. y = H e_f + J e_l + v, and E[e_f e_l^T] = C, so E[y y^T] also holds "
     "H C J^T and its transpose J C^T H^T."),
    (lambda *a: _S(*a, cross=(1.0, 0.0)),
     "Only H C J^T is there: expanding E[(H e_f + J e_l)(H e_f + J e_l)^T] gives it and its transpose "
     "J C^T H^T. (S is a covariance: if yours is not symmetric, a transpose is missing.)"),
    (lambda *a: _S(*a, cross=(0.0, 1.0)),
     "Only J C^T H^T is there: expanding E[(H e_f + J e_l)(H e_f + J e_l)^T] gives it and its transpose "
     "H C J^T. (S is a covariance: if yours is not symmetric, a transpose is missing.)"),
    (lambda *a: _S(*a, cross=(2.0, 0.0)),
     "You doubled H C J^T: the two cross terms are transposes of each other, H C J^T + J C^T H^T, and "
     "they are equal only when H C J^T is symmetric, which it is not in general."),
    (lambda *a: _S(*a, cross=(-1.0, -1.0)),
     "The cross terms have the wrong sign: y = H e_f + J e_l + v, and both terms enter E[y y^T] with a "
     "plus. For a camera H and J have opposite signs already (moving the predecessor is like moving the "
     "follower the other way): the minus is in the Jacobians, not in the formula."),
    (lambda *a: _S(*a, jpj="bare"),
     "P_l needs its Jacobian: J P_l J^T carries the predecessor's covariance (m^2) into the units of "
     "the reading (range and bearing); P_l alone mixes metres and radians."),
    (lambda *a: _S(*a, jpj=False),
     "J P_l J^T is missing: the predecessor's own uncertainty is part of the reading's spread (erratum 6)."),
    (lambda *a: _S(*a, r=False),
     "R is missing: the camera's own noise is part of the innovation's spread."),
    (lambda *a: _S(*a, hph=False),
     "H P H^T is missing: the follower's own uncertainty is part of the innovation's spread."),
]


# ------------------------------------------------------------ exercise 2: a relative-position sensor
#: Exercise 2's sensor, ``z = [x_l - x, y_l - y] + v``: its Jacobian with respect to ``[x, y, theta]``...
RELATIVE_H = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: ...and with respect to the predecessor's position ``[x_l, y_l]``.
RELATIVE_J = np.eye(2)


def _relative_case(seed, scale, r_std):
    P, C, P_l = _joint(seed, scale)
    return (P, C, P_l, np.diag(np.square(r_std)))


#: Exercise 2: ``(P, C, P_l, R)``: the follower's pose covariance, its cross-covariance with the
#: predecessor's position, the predecessor's position covariance, the reading's noise.
RELATIVE_CASES = (
    _relative_case(11, 0.15, [0.05, 0.05]),
    _relative_case(12, 0.1, [0.02, 0.08]),
    _relative_case(13, 0.25, [0.1, 0.1]),
    _relative_case(14, 0.05, [0.03, 0.01]),
)


def _cross(P, C, P_l, R, *, H=RELATIVE_H, J=RELATIVE_J, gain_c=True, s_cross=True, c_prior=True,
           kjp=-1.0, ikh=True):
    P, C, P_l, R = (np.asarray(a, dtype=float) for a in (P, C, P_l, R))
    C0 = C if c_prior else np.zeros_like(C)
    S = _S(H, J, P, C0, P_l, R, cross=(1.0, 1.0) if s_cross else (0.0, 0.0))
    K = (P @ H.T + (C0 @ J.T if gain_c else 0.0)) @ np.linalg.inv(S)
    A = np.eye(P.shape[0]) - K @ H if ikh else np.eye(P.shape[0])
    return A @ C0 + kjp * K @ J @ P_l


def relative_cross(P, C, P_l, R) -> np.ndarray:
    """The reference of exercise 2: ``C' = (I - K H) C - K J P_l`` for ``z = [x_l - x, y_l - y] + v``.

    ``H = [[-1, 0, 0], [0, -1, 0]]`` (:data:`RELATIVE_H`), ``J = I`` (:data:`RELATIVE_J`),
    ``S = H P H^T + H C J^T + J C^T H^T + J P_l J^T + R`` and ``K = (P H^T + C J^T) S^-1``.

    Parameters
    ----------
    P : array_like, shape (3, 3)
        The follower's pose covariance (m^2, rad^2).
    C : array_like, shape (3, 2)
        ``E[e_f e_l^T]``, the follower's pose error against the predecessor's position error.
    P_l : array_like, shape (2, 2)
        The predecessor's position covariance, m^2.
    R : array_like, shape (2, 2)
        The reading's noise covariance, m^2.

    Returns
    -------
    ndarray, shape (3, 2)

    Examples
    --------
    >>> C = relative_cross(np.diag([0.04, 0.04, 0.01]), np.zeros((3, 2)), np.eye(2) * 0.04, np.eye(2) * 0.01)
    >>> C.round(4)[:2]      # no correlation before; after it, the follower has taken in 4/9 of e_l
    array([[0.0178, 0.    ],
           [0.    , 0.0178]])
    """
    return _cross(P, C, P_l, R)


_FLIPPED_H, _FLIPPED_J = -RELATIVE_H, -RELATIVE_J

_CROSS_MISTAKES: list[tuple[Callable, str]] = [
    (lambda *a: _cross(*a, gain_c=False),
     "The gain lacks C J^T: K = (P H^T + C J^T) S^-1. The reading is correlated with the follower's error "
     "through the predecessor's error too, E[e_f y^T] = P H^T + C J^T."),
    (lambda *a: _cross(*a, s_cross=False),
     "S lacks its cross terms H C J^T + J C^T H^T (exercise 1): with them the shared part of the two "
     "errors drops out of the reading's spread."),
    (lambda *a: _cross(*a, c_prior=False),
     "You left C out of the whole update (C = 0 in S, in K and in (I - K H) C): that is erratum 6 alone, "
     "the update that counts the predecessor's error as fresh noise. Use the C you are given."),
    (lambda *a: _cross(*a, kjp=0.0),
     "- K J P_l is missing: C' = E[(e_f - K y) e_l^T] = C - K E[y e_l^T], and E[y e_l^T] = H C + J P_l. "
     "The update takes part of the predecessor's error into the follower's: that is the K J P_l term."),
    (lambda *a: _cross(*a, kjp=1.0),
     "K J P_l has the wrong sign: the new error is e_f - K y, so C' = (I - K H) C - K J P_l."),
    (lambda *a: _cross(*a, ikh=False),
     "(I - K H) is missing in front of C: C' = E[(e_f - K y) e_l^T] = C - K (H C + J P_l) = "
     "(I - K H) C - K J P_l."),
    (lambda *a: _cross(*a, H=_FLIPPED_H),
     "The sign of H: z = [x_l - x, y_l - y], so dz/dx = -1 and dz/dy = -1, H = [[-1, 0, 0], [0, -1, 0]]. "
     "(Flipping H and J together would be the same sensor read the other way; only one is flipped here.)"),
    (lambda *a: _cross(*a, J=_FLIPPED_J),
     "The sign of J: z = [x_l - x, y_l - y] grows with x_l and y_l, so J = dz/d[x_l, y_l] = +I. "
     "(Flipping H and J together would be the same sensor read the other way; only one is flipped here.)"),
]


# ------------------------------------------------------------ the shared runner
def _difference(got: np.ndarray, expected: np.ndarray) -> str:
    if expected.size <= 4:
        return f"expected {format_value(expected)}, got {format_value(got)}"
    bad = ~np.isclose(got, expected, rtol=_RTOL, atol=_ATOL, equal_nan=True)
    idx = tuple(int(v) for v in np.argwhere(bad)[0])
    more = f"; {int(bad.sum()) - 1} more of its {expected.size} entries differ" if bad.sum() > 1 else ""
    return (f"entry {list(idx)} of the {expected.shape} result: expected {expected[idx]:.6g}, "
            f"got {got[idx]:.6g}{more}")


def _as_matrix(out, shape) -> np.ndarray | None:
    try:
        arr = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == shape else None


def _named(got, args, mistakes) -> list[str]:
    found = []
    for wrong, message in mistakes:
        try:
            w = np.asarray(wrong(*args), dtype=float)
        except Exception:  # a variant that cannot run on this case says nothing
            continue
        if matches(got, w, rtol=_RTOL, atol=_ATOL):
            found.append(message)
    return found


def _hard_coded(fn, cases, k, got, reference) -> str | None:
    for j, other in enumerate(cases):
        if j == k or matches(reference(*other), reference(*cases[k]), rtol=_RTOL, atol=_ATOL):
            continue
        try:
            if matches(call_attempt(fn, *other), got, rtol=_RTOL, atol=_ATOL):
                return (f"your answer is the same as for test case {j + 1}, whose right answer differs: it "
                        "does not follow its inputs. Numbers written out for one example only fit that "
                        "example; compute the answer from the arguments.")
        except Exception:  # the attempt fails elsewhere: that tells us nothing here
            continue
    return None


def _check(fn, reference, cases, mistakes, *, name, what, table, fallback) -> Feedback:
    """Compare ``fn`` with ``reference`` on ``cases``; name a known mistake; never raise."""
    try:
        for k, args in enumerate(cases):
            expected = np.asarray(reference(*args), dtype=float)
            where = f"for test case {k + 1} of {len(cases)} (lfteach.exercises.correlated.{table}[{k}])"
            try:
                out = call_attempt(fn, *args)
            except NotAttempted:
                return not_attempted(name)
            except Exception as exc:  # the learner's code failed: say how, do not crash the notebook
                return incorrect(name, f"{where} it raised {type(exc).__name__}: {exc}")
            got = _as_matrix(out, expected.shape)
            if got is None:
                try:
                    shape = f"shape {np.shape(np.asarray(out, dtype=float))}"
                except (TypeError, ValueError):
                    shape = f"{type(out).__name__} {out!r:.60}"
                return incorrect(name, f"{where} it returned {shape}; expected a {expected.shape[0]}x"
                                       f"{expected.shape[1]} matrix of numbers ({format_value(expected)}).")
            if np.allclose(got, expected, rtol=_RTOL, atol=_ATOL):
                continue
            msg = f"{where} {_difference(got, expected)}."
            named = _named(got, args, mistakes)
            if len(named) == 1:
                hint = named[0]
            elif named:                        # two mistakes that give the same numbers on this case
                hint = ("Two known mistakes give exactly your answer on this case; it is one of them:\n"
                        + "\n".join(f"* {m}" for m in named))
            else:
                hint = _hard_coded(fn, cases, k, got, reference) or fallback
            return incorrect(name, f"{msg}\n{hint}")
    except Exception as exc:  # never crash a notebook
        return incorrect(name, f"the check could not run your function: {type(exc).__name__}: {exc}")
    return correct(name, what)


@exercise("13b", 1)
def check_consider_S(fn) -> Feedback:
    """Check ``fn(H, J, P, C, P_l, R) -> S``: the innovation covariance with the cross terms.

    Parameters
    ----------
    fn : callable
        The learner's function.

    Returns
    -------
    Feedback
        Compared with :func:`consider_S` on :data:`CONSIDER_CASES`; a mismatch names the
        known mistake, or else says what to expand.

    Examples
    --------
    >>> print(check_consider_S(None))     # doctest: +ELLIPSIS
    [not attempted] consider S: not attempted yet. ...
    """
    return _check(
        fn, consider_S, CONSIDER_CASES, _S_MISTAKES, name="consider S", table="CONSIDER_CASES",
        what=f"S = H P H^T + H C J^T + J C^T H^T + J P_l J^T + R on all {len(CONSIDER_CASES)} camera "
             "geometries, cross-covariances of both signs included.",
        fallback="Expand E[y y^T] for y = H e_f + J e_l + v term by term: H P H^T, H C J^T, J C^T H^T, "
                 "J P_l J^T and R, with C = E[e_f e_l^T].",
    )


@exercise("13b", 2)
def check_relative_cross(fn) -> Feedback:
    """Check ``fn(P, C, P_l, R) -> C'``: the cross-covariance after one relative-position update.

    Parameters
    ----------
    fn : callable
        The learner's function.

    Returns
    -------
    Feedback
        Compared with :func:`relative_cross` on :data:`RELATIVE_CASES`; a mismatch names the
        known mistake, an answer that does not follow its inputs, or else what to compute.

    Examples
    --------
    >>> check_relative_cross(relative_cross).status
    'correct'
    """
    return _check(
        fn, relative_cross, RELATIVE_CASES, _CROSS_MISTAKES, name="relative-position C'",
        table="RELATIVE_CASES",
        what=f"C' = (I - K H) C - K J P_l with H = [[-1, 0, 0], [0, -1, 0]], J = I on all "
             f"{len(RELATIVE_CASES)} cases.",
        fallback="Work out H = dz/d[x, y, theta] and J = dz/d[x_l, y_l] for z = [x_l - x, y_l - y] first, "
                 "then S (with its cross terms), K = (P H^T + C J^T) S^-1 and C' = (I - K H) C - K J P_l.",
    )
