"""Feeding an exercise check a mistake that shows on one test case only (shared by the course tests)."""

from __future__ import annotations

import numpy as np


def differs(a, b, rtol: float = 1e-6, atol: float = 1e-9) -> bool:
    """Whether two answers (numbers, arrays, or tuples of them) differ beyond the tolerances."""
    if isinstance(a, tuple):
        return any(differs(u, v, rtol, atol) for u, v in zip(a, b, strict=True))
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape != b.shape or not np.allclose(a, b, rtol=rtol, atol=atol)


def only_on(case, wrong, right):
    """A learner whose mistake shows on this one case only: right everywhere else."""
    def fn(*args):
        same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(args, case, strict=True))
        return (wrong if same else right)(*args)
    return fn


def named_on_every_case(check, cases, right, wrong, text, *, rtol: float = 1e-6, atol: float = 1e-9):
    """The mistake is named on every case where it changes the answer, and there are at least two."""
    shown = [c for c in cases if differs(wrong(*c), right(*c), rtol, atol)]
    assert len(shown) >= 2, (text, len(shown))
    for case in shown:
        fb = check(only_on(case, wrong, right))
        assert fb.status == "incorrect" and text in fb.message, (text, case, fb)
