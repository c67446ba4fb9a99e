"""Exercise checks: specific feedback for a learner's attempt, and kindness for no attempt.

Every course notebook ends with a few exercises. Each exercise cell is followed
by a check cell that calls a function from ``lfteach.exercises.<topic>``, e.g.
``check_unicycle_step(my_unicycle_step)``. A check never raises; it returns a
:class:`Feedback` that the notebook displays:

* ``correct``: what was verified (so the learner knows the check is not empty);
* ``incorrect``: *which* case failed, expected against got, and, where the
  mistake is a known one, what it is ("the sign of d(alpha)/dx is flipped:
  differentiate atan2(dy, dx) with respect to x again");
* ``not attempted``: the exercise still holds its placeholder (a function that
  raises ``NotImplementedError``, or a value that is ``None``/``...``). This is
  reported kindly and is not a failure, so the exercise notebooks run in CI.

This package holds the shared machinery; one module per notebook holds the checks
(:mod:`lfteach.exercises.kinematics` and so on).

Examples
--------
>>> import numpy as np
>>> def double(x):
...     return 2 * x
>>> check_function(double, lambda x: 2 * x, [(1.0,), (np.array([1.0, 2.0]),)], name="double").status
'correct'
>>> def todo(x):
...     raise NotImplementedError
>>> print(check_function(todo, lambda x: 2 * x, [(1.0,)], name="double"))
[not attempted] double: not attempted yet. Write your code in the exercise cell (replace the
``raise NotImplementedError`` line), run it, then run this check again.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np

from lfteach.testing import JacobianMismatch, check_jacobian

__all__ = [
    "CORRECT",
    "INCORRECT",
    "NOT_ATTEMPTED",
    "Feedback",
    "NotAttempted",
    "attempted",
    "call_attempt",
    "check_function",
    "check_jacobian_attempt",
    "check_jacobian_cases",
    "check_value",
    "correct",
    "diagnose_by_variants",
    "format_value",
    "incorrect",
    "known_mistake",
    "matches",
    "mistake_diagnosis",
    "not_attempted",
]

CORRECT, INCORRECT, NOT_ATTEMPTED = "correct", "incorrect", "not attempted"
_ICON = {CORRECT: "✅", INCORRECT: "❌", NOT_ATTEMPTED: "✏️"}
_COLOUR = {CORRECT: "#1a7f37", INCORRECT: "#cf222e", NOT_ATTEMPTED: "#6e7781"}


class Feedback(NamedTuple):
    """The outcome of one exercise check.

    Attributes
    ----------
    status : str
        ``"correct"``, ``"incorrect"`` or ``"not attempted"``.
    exercise : str
        Which exercise (a short name).
    message : str
        What was checked, or what is wrong and how to find it.
    """

    status: str
    exercise: str
    message: str

    @property
    def ok(self) -> bool:
        """True when correct (``not attempted`` is not ok, but it is not a failure either)."""
        return self.status == CORRECT

    def __str__(self) -> str:
        return f"[{self.status}] {self.exercise}: {self.message}"

    def _repr_html_(self) -> str:
        colour = _COLOUR[self.status]
        body = html.escape(self.message).replace("\n", "<br>")
        return (
            f'<div style="border-left:4px solid {colour};padding:4px 10px;margin:4px 0">'
            f"{_ICON[self.status]} <b>{html.escape(self.exercise)}</b> "
            f'<span style="color:{colour}">({self.status})</span><br>{body}</div>'
        )

    def _repr_pretty_(self, p, cycle) -> None:  # IPython's plain-text display
        p.text(str(self))


def correct(exercise: str, message: str) -> Feedback:
    """A passed check; ``message`` says what was verified."""
    return Feedback(CORRECT, exercise, message)


def incorrect(exercise: str, message: str) -> Feedback:
    """A failed check; ``message`` says what is wrong and how to find it."""
    return Feedback(INCORRECT, exercise, message)


def not_attempted(exercise: str, what: str = "") -> Feedback:
    """The kind reply to an exercise that still holds its placeholder."""
    where = what or (
        "Write your code in the exercise cell (replace the\n``raise NotImplementedError`` "
        "line), run it, then run this check again."
    )
    return Feedback(NOT_ATTEMPTED, exercise, f"not attempted yet. {where}")


class NotAttempted(Exception):
    """Raised by :func:`call_attempt` when the learner's code is still the placeholder."""


def attempted(value) -> bool:
    """Whether a value answer has been filled in (``None`` and ``...`` are placeholders).

    >>> attempted(None), attempted(...), attempted(0.0)
    (False, False, True)
    """
    return value is not None and value is not Ellipsis


def call_attempt(fn: Callable, *args, **kwargs):
    """Call the learner's function; :class:`NotAttempted` if it is still the placeholder.

    The placeholder raises ``NotImplementedError`` or returns ``None``/``...``.
    Any other exception propagates, so :func:`check_function` can report it.
    Array arguments are passed as copies, so an attempt that changes its input
    in place cannot change the check's cases.
    """
    if fn is None or fn is Ellipsis:
        raise NotAttempted
    # copies of the array arguments: an attempt that changes its input in place cannot change the cases
    args = tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args)
    kwargs = {k: np.array(v) if isinstance(v, np.ndarray) else v for k, v in kwargs.items()}
    try:
        out = fn(*args, **kwargs)
    except NotImplementedError:
        raise NotAttempted from None
    if not attempted(out):
        raise NotAttempted
    return out


def _fmt(value) -> str:
    arr = np.asarray(value, dtype=float) if _numeric(value) else None
    if arr is None:
        return repr(value)
    if arr.ndim == 0:
        return f"{float(arr):.6g}"
    return np.array2string(arr, precision=5, suppress_small=True, separator=", ")


format_value = _fmt  # public name: how checks print numbers and arrays


def _numeric(value) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _args_text(args: Sequence) -> str:
    return ", ".join(_fmt(a) for a in args)


#: An array answer with more entries than this is not printed whole: its first difference is.
WHOLE_UP_TO = 4


def _difference_text(got, expected, rtol: float, atol: float) -> str:
    """``expected ..., got ...``: both whole when small, else the first differing entry and its index."""
    g, e = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
    if e.size <= WHOLE_UP_TO:
        return f"expected {_fmt(expected)}, got {_fmt(got)}"
    with np.errstate(invalid="ignore"):
        bad = ~np.isclose(g, e, rtol=rtol, atol=atol, equal_nan=True)
    idx = tuple(int(v) for v in np.argwhere(bad)[0])
    n_bad = int(bad.sum())
    more = (f"; {n_bad - 1} more of the {e.size} entries differ" if n_bad > 1
            else " (the only one that differs)")
    return f"entry {list(idx)} of the {e.shape} result: expected {e[idx]:.6g}, got {g[idx]:.6g}{more}"


def matches(got, candidate, rtol: float = 1e-6, atol: float = 1e-9) -> bool:
    """Whether an answer equals a candidate (same shape, ``numpy.allclose``); False if not numeric.

    >>> matches([1.0, 2.0], (1.0, 2.0 + 1e-12)), matches(1.0, [1.0, 1.0]), matches("a", 1.0)
    (True, False, False)
    """
    try:
        g = np.asarray(got, dtype=float)
        c = np.asarray(candidate, dtype=float)
    except (TypeError, ValueError):
        return False
    return g.shape == c.shape and bool(np.allclose(g, c, rtol=rtol, atol=atol))


def known_mistake(
    got, mistakes: Sequence[tuple[object, str]], rtol: float = 1e-6, atol: float = 1e-9
) -> str | None:
    """The message of the first known wrong answer that ``got`` equals, if any.

    ``mistakes`` pairs a wrong answer (computed for the failing case) with what
    the mistake is and how to fix it.

    >>> known_mistake(-2.0, [(2.0, "no"), (-2.0, "the sign is flipped")])
    'the sign is flipped'
    """
    for candidate, message in mistakes:
        if matches(got, candidate, rtol=rtol, atol=atol):
            return message
    return None


def diagnose_by_variants(variants: Sequence[tuple[Callable, str]], rtol: float = 1e-9, atol: float = 0.0):
    """A ``diagnose`` callback for :func:`lfteach.exercises.check_function` from known mistakes.

    Parameters
    ----------
    variants : sequence of (callable, str)
        Each callable is a known wrong version with the reference's signature;
        the string says what the mistake is and how to fix it.
    rtol, atol : float, optional
        How close the learner's answer must be to a variant's to name it.

    Returns
    -------
    callable
        ``diagnose(got, expected, args) -> str or None``: the message of the
        first variant that gives the learner's answer on the failing case.

    Examples
    --------
    >>> diag = diagnose_by_variants([(lambda x: -x, "the sign is flipped")])
    >>> diag(-2.0, 2.0, (2.0,))
    'the sign is flipped'
    >>> diag(5.0, 2.0, (2.0,)) is None
    True
    """
    variants = list(variants)

    def diagnose(got, expected, args):
        try:
            g = np.asarray(got, dtype=float)
        except (TypeError, ValueError):
            return None
        for wrong, message in variants:
            try:
                w = np.asarray(wrong(*args), dtype=float)
            except Exception:  # a variant that cannot run on this case says nothing
                continue
            if w.shape == g.shape and np.allclose(g, w, rtol=rtol, atol=atol, equal_nan=True):
                return message
        return None

    return diagnose


def check_function(
    fn: Callable,
    reference: Callable,
    cases: Iterable[Sequence],
    *,
    name: str,
    rtol: float = 1e-9,
    atol: float = 1e-9,
    diagnose: Callable[[Any, Any, Sequence], str | None] | None = None,
    what: str | None = None,
) -> Feedback:
    """Compare a learner's function with a reference on a list of argument tuples.

    Parameters
    ----------
    fn : callable
        The learner's function.
    reference : callable
        The library's version (or any trusted reference) with the same signature.
    cases : iterable of tuple
        Positional arguments of each call.
    name : str
        The exercise's name, used in the feedback.
    rtol, atol : float
        Tolerances of ``numpy.allclose``.
    diagnose : callable, optional
        ``diagnose(got, expected, args) -> str or None``: for a mismatch, a
        sentence naming a known mistake (a flipped sign, a missing wrap).
    what : str, optional
        What a pass means, for the ``correct`` message.

    Returns
    -------
    Feedback
    """
    cases = [tuple(c) for c in cases]
    for args in cases:
        expected = reference(*args)
        try:
            got = call_attempt(fn, *args)
        except NotAttempted:
            return not_attempted(name)
        except Exception as exc:  # the learner's code failed: say how, do not crash the notebook
            return incorrect(name, f"calling it with ({_args_text(args)}) raised {type(exc).__name__}: {exc}")
        try:
            g = np.asarray(got, dtype=float)
            e = np.asarray(expected, dtype=float)
        except (TypeError, ValueError):
            return incorrect(
                name,
                f"for ({_args_text(args)}) it returned {got!r}, which is not a number "
                f"or an array of numbers; expected {_fmt(expected)}",
            )
        if g.shape != e.shape:
            return incorrect(
                name,
                f"for ({_args_text(args)}) the result has shape {g.shape}; "
                f"expected shape {e.shape} ({_fmt(expected)})",
            )
        if not np.allclose(g, e, rtol=rtol, atol=atol, equal_nan=True):
            msg = f"for ({_args_text(args)}) {_difference_text(got, expected, rtol, atol)}."
            hint = diagnose(got, expected, args) if diagnose is not None else None
            if hint:
                msg += f"\n{hint}"
            return incorrect(name, msg)
    return correct(name, what or f"matches the reference on all {len(cases)} test cases.")


def check_value(
    value,
    expected,
    *,
    name: str,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    hint: str | None = None,
    what: str = "",
) -> Feedback:
    """Compare a learner's numeric answer with the expected one.

    >>> check_value(0.25, 0.25, name="variance").status
    'correct'
    >>> print(check_value(0.5, 0.25, name="variance", hint="a variance is a std squared"))
    [incorrect] variance: expected 0.25, got 0.5.
    a variance is a std squared
    """
    if not attempted(value):
        return not_attempted(
            name, "Replace ``None`` with your answer, run the cell, then run this check again."
        )
    try:
        ok = np.allclose(
            np.asarray(value, dtype=float), np.asarray(expected, dtype=float), rtol=rtol, atol=atol
        )
    except (TypeError, ValueError):
        return incorrect(name, f"expected a number like {_fmt(expected)}, got {value!r}")
    if not ok:
        if np.shape(value) != np.shape(expected):
            msg = f"expected shape {np.shape(expected)} ({_fmt(expected)}), got shape {np.shape(value)}."
        else:
            msg = f"{_difference_text(value, expected, rtol, atol)}."
        return incorrect(name, msg + (f"\n{hint}" if hint else ""))
    return correct(name, what or f"{_fmt(value)} is right.")


def _is_transposed(model, J, x, args, angular_outputs) -> bool:
    """Whether a square matrix that fails the check would pass transposed (rows and columns swapped)."""
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != J.shape[1] or np.allclose(J, J.T):
        return False
    try:
        check_jacobian(model, lambda x_, *a: J.T, x, args=tuple(args), angular_outputs=tuple(angular_outputs))
    except (JacobianMismatch, ValueError):
        return False
    return True


def check_jacobian_attempt(
    jacobian: Callable,
    model: Callable,
    points: Iterable,
    *,
    name: str,
    args: Sequence = (),
    angular_outputs: Sequence[int] = (),
    output_names: Sequence[str] | None = None,
    input_names: Sequence[str] | None = None,
    hints: dict[tuple[int, int], str] | None = None,
) -> Feedback:
    """Check a learner's Jacobian against central finite differences of ``model``.

    Uses :func:`lfteach.testing.check_jacobian`; on a mismatch the feedback
    names the first wrong entry with its index and both values, says whether its
    sign is flipped, and adds ``hints[(row, col)]`` when there is one for that
    entry; a square matrix that is right transposed is called so.
    """
    pts = [np.asarray(p, dtype=float) for p in points]
    for x in pts:
        try:
            J = call_attempt(jacobian, x, *args)
        except NotAttempted:
            return not_attempted(name)
        except Exception as exc:
            return incorrect(name, f"calling it at x = {_fmt(x)} raised {type(exc).__name__}: {exc}")
        try:
            J = np.asarray(J, dtype=float)
        except (TypeError, ValueError):
            return incorrect(name, f"at x = {_fmt(x)} it returned {J!r}, which is not a matrix of numbers")
        try:
            check_jacobian(
                model,
                lambda x_, *a, J=J: np.asarray(J, dtype=float),
                x,
                args=tuple(args),
                angular_outputs=tuple(angular_outputs),
                output_names=output_names,
                input_names=input_names,
            )
        except JacobianMismatch as exc:
            if _is_transposed(model, J, x, args, angular_outputs):
                return incorrect(name, f"at x = {_fmt(x)}: your matrix is the transpose of the Jacobian. "
                                       "Row i belongs to output i and column j to input j: entry [i, j] is "
                                       "d output_i / d input_j.")
            msg = f"at x = {_fmt(x)}: {exc}"
            extra = (hints or {}).get((exc.row, exc.col))
            if extra:
                msg += f"\n{extra}"
            return incorrect(name, msg)
        except ValueError as exc:
            return incorrect(name, f"at x = {_fmt(x)}: {exc}")
    return correct(name, f"agrees with central finite differences at {len(pts)} states.")


# ---------------------------------------------------------------- naming a mistake, or a hard-coded answer
# A known wrong variant first, else an answer that does not change with the case, which is what a
# matrix written out for the notebook's example does.


def _same_args(a, b) -> bool:
    if len(a) != len(b):
        return False
    return all(np.array_equal(np.asarray(u), np.asarray(v)) for u, v in zip(a, b, strict=True))


def _same_answer_elsewhere(fn, cases, reference, got, expected, args) -> str | None:
    """A message if ``fn`` returns ``got`` on another case too, whose right answer is not ``expected``."""
    for k, other in enumerate(cases, start=1):
        if _same_args(other, args):
            continue
        try:
            if matches(reference(*other), expected):
                continue
            if matches(call_attempt(fn, *other), got):
                return (f"your answer here is the same as for test case {k}, whose right answer differs: it "
                        "does not follow its inputs. A matrix written out for one example only fits that "
                        "example; build the answer from the arguments.")
        except Exception:  # a learner's function that fails on the other case tells us nothing here
            continue
    return None


def mistake_diagnosis(fn, cases, reference, variants, *, rtol=1e-9, atol=1e-12):
    """A ``diagnose`` for :func:`lfteach.exercises.check_function`: a known mistake, else a hard-coded answer.

    Parameters
    ----------
    fn : callable
        The learner's function (called again on the other cases to tell a hard-coded answer).
    cases : sequence of tuple
        The check's cases, the positional arguments of each call.
    reference : callable
        The right answer, with ``fn``'s signature.
    variants : sequence of (callable, str)
        Known wrong versions with ``fn``'s signature, and what each mistake is.
    rtol, atol : float, optional
        How close the learner's answer must be to a variant's.

    Returns
    -------
    callable
        ``diagnose(got, expected, args) -> str or None``; it never raises.

    Examples
    --------
    >>> cases = [(1.0,), (2.0,)]
    >>> diag = mistake_diagnosis(lambda x: 3.0, cases, lambda x: 2 * x, [(lambda x: -2 * x, "the sign")])
    >>> diag(-4.0, 4.0, (2.0,))
    'the sign'
    >>> diag(3.0, 4.0, (2.0,))[:40]
    'your answer here is the same as for test'
    """
    by_variant = diagnose_by_variants(variants, rtol=rtol, atol=atol)

    def diagnose(got, expected, args):
        try:
            return by_variant(got, expected, args) or _same_answer_elsewhere(
                fn, cases, reference, got, expected, args)
        except Exception:
            return None

    return diagnose


def check_jacobian_cases(jacobian, model, reference, cases, variants, *, name, what,
                                  angular_outputs=(), output_names=None, input_names=None,
                                  shape_hint=None, where=None) -> Feedback:
    """A Jacobian against finite differences case by case (``cases`` are ``(x, *args)``), naming a mistake.

    :func:`lfteach.exercises.check_jacobian_attempt` names the entry that is off; a
    variant of ``variants`` (wrong Jacobians with the learner's signature) that gives
    the learner's matrix on the failing case says which mistake it is; ``where(*args)``,
    if given, describes the case's other arguments (a beacon's position). Never raises.
    """
    diagnose = mistake_diagnosis(jacobian, cases, reference, variants, atol=1e-9)
    for x, *args in cases:
        fb = check_jacobian_attempt(jacobian, model, [x], name=name, args=tuple(args),
                                    angular_outputs=angular_outputs, output_names=output_names,
                                    input_names=input_names)
        if fb.status == CORRECT:
            continue
        if fb.status == INCORRECT:
            try:
                got = np.asarray(call_attempt(jacobian, np.asarray(x, dtype=float), *args), dtype=float)
            except Exception:
                return fb
            expected = reference(x, *args)
            if got.shape != expected.shape:
                extra = shape_hint
            else:
                extra = diagnose(got, expected, (x, *args))
            message = f"{where(*args)}, {fb.message}" if where is not None else fb.message
            fb = incorrect(name, f"{message}\n{extra}" if extra else message)
        return fb
    return correct(name, what)
