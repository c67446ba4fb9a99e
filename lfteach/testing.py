"""Numerical Jacobians and a Jacobian checker with feedback a learner can act on.

An EKF is only as right as its Jacobians, and a wrong sign in one entry is
invisible to the eye (the paper's Eq. 18 is an example: erratum 1). The cure is
to compare every analytic Jacobian with central finite differences,

    J[i, j] ~= (f_i(x + h e_j) - f_i(x - h e_j)) / (2 h),

whose error is O(h^2). Outputs that are angles are differenced on the circle
(:func:`lfteach.angles.angle_diff`), so a bearing near +/-pi does not produce a
spurious 2*pi / (2h) entry.

The tests use these functions at hundreds of random states; the notebooks' exercise
checks use :func:`check_jacobian` to tell a learner *which* entry is wrong.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from lfteach._validate import check_positive
from lfteach.angles import angle_diff

__all__ = ["JacobianMismatch", "check_jacobian", "numerical_jacobian"]


class JacobianMismatch(AssertionError):
    """A Jacobian (yours, or the library's) disagrees with finite differences.

    Attributes ``row``, ``col``, ``analytic`` (the value given) and ``numeric``
    (finite differences) name the first wrong entry.
    """

    def __init__(self, message: str, row: int, col: int, analytic: float, numeric: float):
        super().__init__(message)
        self.row, self.col = row, col
        self.analytic, self.numeric = analytic, numeric


def numerical_jacobian(
    f: Callable[..., np.ndarray],
    x,
    *,
    args: Sequence = (),
    eps: float = 1e-6,
    angular_outputs: Sequence[int] = (),
) -> np.ndarray:
    """Central finite-difference Jacobian of ``f`` at ``x``.

    Parameters
    ----------
    f : callable
        ``f(x, *args) -> (..., m)`` for ``x`` of shape ``(..., n)``.
    x : array_like, shape (..., n)
        Point(s) at which to differentiate; leading axes are a batch.
    args : sequence, optional
        Extra positional arguments passed to ``f`` unchanged.
    eps : float, optional
        Relative step: entry ``j`` is perturbed by ``eps * max(1, |x_j|)``.
    angular_outputs : sequence of int, optional
        Indices of outputs that are angles; their differences are wrapped.

    Returns
    -------
    ndarray, shape (..., m, n)
        ``J[..., i, j] = d f_i / d x_j``.

    Examples
    --------
    >>> J = numerical_jacobian(lambda x: np.array([x[0] * x[1], np.sin(x[1])]), [2.0, 0.0])
    >>> J.round(6)
    array([[0., 2.],
           [0., 1.]])
    """
    check_positive("eps", eps)
    x = np.array(x, dtype=float)
    n = x.shape[-1]
    columns = []
    for j in range(n):
        h = eps * np.maximum(1.0, np.abs(x[..., j]))
        xp, xm = x.copy(), x.copy()
        xp[..., j] += h
        xm[..., j] -= h
        fp = np.asarray(f(xp, *args), dtype=float)
        fm = np.asarray(f(xm, *args), dtype=float)
        diff = fp - fm
        for i in angular_outputs:
            diff[..., i] = angle_diff(fp[..., i], fm[..., i])
        columns.append(diff / (2.0 * np.asarray(h)[..., None]))
    return np.stack(columns, axis=-1)


def check_jacobian(
    f: Callable[..., np.ndarray],
    jacobian: Callable[..., np.ndarray],
    x,
    *,
    args: Sequence = (),
    angular_outputs: Sequence[int] = (),
    atol: float = 1e-6,
    rtol: float = 1e-5,
    eps: float = 1e-6,
    output_names: Sequence[str] | None = None,
    input_names: Sequence[str] | None = None,
) -> float:
    """Assert that ``jacobian(x, *args)`` equals finite differences of ``f``.

    Parameters
    ----------
    f : callable
        The model, ``f(x, *args) -> (..., m)``.
    jacobian : callable
        Its claimed Jacobian, ``jacobian(x, *args) -> (..., m, n)``.
    x : array_like, shape (..., n)
        One state or a batch of states to check at.
    args, angular_outputs, eps
        As in :func:`numerical_jacobian`.
    atol, rtol : float, optional
        An entry passes when ``|analytic - numeric| <= atol + rtol * |numeric|``.
    output_names, input_names : sequence of str, optional
        Names used in the message, e.g. ``("d", "alpha")`` and ``("x", "y", "theta")``.

    Returns
    -------
    float
        The largest absolute difference found.

    Raises
    ------
    JacobianMismatch
        Naming the first wrong entry in row-major order (say, "d alpha / d x
        is wrong (entry [1, 0])"), your value and the finite-difference one, whether it
        looks like a flipped sign or a should-be zero, and how many other
        entries differ; never the whole matrix.

    Examples
    --------
    >>> f = lambda x: np.array([x[0] ** 2])
    >>> check_jacobian(f, lambda x: np.array([[2 * x[0]]]), [3.0]) < 1e-6
    True
    >>> check_jacobian(f, lambda x: np.array([[-2 * x[0]]]), [3.0])
    Traceback (most recent call last):
    ...
    lfteach.testing.JacobianMismatch: d f0 / d x0 is wrong (entry [0, 0]): yours -6, finite differences 6 ...
    """
    x = np.array(x, dtype=float)
    numeric = numerical_jacobian(f, x, args=args, eps=eps, angular_outputs=angular_outputs)
    analytic = np.asarray(jacobian(x, *args), dtype=float)
    if analytic.shape != numeric.shape:
        raise JacobianMismatch(
            f"the Jacobian has shape {analytic.shape}, but f maps {x.shape[-1]} inputs to "
            f"{numeric.shape[-2]} outputs: expected shape {numeric.shape}",
            -1, -1, float("nan"), float("nan"),
        )
    err = np.abs(analytic - numeric)
    bad = ~(err <= atol + rtol * np.abs(numeric))  # NaN counts as bad
    if bad.any():
        idx = tuple(int(v) for v in np.argwhere(bad)[0])  # the first wrong entry, in row-major order
        i, j = idx[-2], idx[-1]
        a, nval = float(analytic[idx]), float(numeric[idx])
        out_name = output_names[i] if output_names else f"f{i}"
        in_name = input_names[j] if input_names else f"x{j}"
        if np.isfinite(a) and abs(a + nval) <= atol + rtol * abs(nval) and abs(nval) > atol:
            why = " (the sign is flipped)"
        elif abs(nval) <= atol and abs(a) > atol:
            why = " (this entry should be zero)"
        else:
            why = ""
        at = x[idx[:-2]] if x.ndim > 1 else x
        n_bad, n_all = int(bad[idx[:-2]].sum()), bad.shape[-2] * bad.shape[-1]
        others = f"; {n_bad - 1} more of the {n_all} entries differ" if n_bad > 1 else ""
        raise JacobianMismatch(
            f"d {out_name} / d {in_name} is wrong (entry [{i}, {j}]): yours {a:.6g}, finite differences "
            f"{nval:.6g}{why} at x = {np.round(at, 6).tolist()}{others}",
            int(i), int(j), a, nval,
        )
    return float(np.nanmax(err, initial=0.0))
