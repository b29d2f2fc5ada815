"""Newton iteration for the implicit stage ``y = base + c * f(t, y)`` of the implicit rules.

The tolerance is relative to the solution's own size (``tol * max(|y|, scale)``, ``scale``
the size of the initial data), not an absolute 1e-6 as in Garrappa's codes, whose default
stalls the error of the implicit methods near 1e-6; a problem posed in small units (overlaps
of micrometres) converges as tightly as the same problem in units of one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.linalg

__all__ = ["NewtonStats", "numerical_jacobian", "solve_implicit_stage"]


class NewtonStats:
    """Counters shared by a run: right-hand side and Jacobian evaluations.

    Attributes
    ----------
    nfev : int
        Evaluations of ``fun`` (those of a finite-difference Jacobian included).
    njev : int
        Jacobians formed (analytic or by differences).

    Examples
    --------
    >>> from fode.solvers.newton import NewtonStats
    >>> stats = NewtonStats()
    >>> stats.nfev, stats.njev
    (0, 0)
    """

    def __init__(self) -> None:
        self.nfev = 0
        self.njev = 0


def numerical_jacobian(
    fun: Callable, t: float, y: np.ndarray, f: np.ndarray, scale: float = 1.0
) -> np.ndarray:
    r"""Forward-difference Jacobian :math:`\partial f / \partial y` at ``(t, y)``.

    Column ``i`` is :math:`(f(t, y + \delta_i e_i) - f) / \delta_i` with
    :math:`\delta_i = \sqrt{\varepsilon} \max(|y_i|, 10^{-6} s)` and
    :math:`s = \max(\max_i |y_i|, \mathrm{scale})` (1 where that is zero), so problems posed
    in small units keep an accurate Jacobian.

    Parameters
    ----------
    fun : callable
        ``fun(t, y)`` returning an array of shape ``(n,)``.
    t : float
        Time.
    y : ndarray, shape (n,)
        Point of differentiation.
    f : ndarray, shape (n,)
        ``fun(t, y)``, already computed.
    scale : float, optional
        Size of the initial data (floor of the increments), default 1.

    Returns
    -------
    ndarray, shape (n, n)
        ``J[k, i]`` approximates :math:`\partial f_k / \partial y_i` (error of order
        :math:`\sqrt{\varepsilon}` relative; ``n`` evaluations of ``fun``).

    Examples
    --------
    :math:`f(y) = (y_0^2, y_0 y_1)` at :math:`y = (1, 2)` has Jacobian
    :math:`[[2, 0], [2, 1]]`:

    >>> import numpy as np
    >>> from fode.solvers.newton import numerical_jacobian
    >>> fun = lambda t, y: np.array([y[0] ** 2, y[0] * y[1]])
    >>> y = np.array([1.0, 2.0])
    >>> J = numerical_jacobian(fun, 0.0, y, fun(0.0, y))
    >>> np.round(J, 6).tolist()
    [[2.0, 0.0], [2.0, 1.0]]
    """
    n = y.size
    J = np.empty((n, n))
    floor = 1e-6 * max(float(np.max(np.abs(y))), scale)
    if floor == 0.0:
        floor = 1.0
    delta = np.sqrt(np.finfo(float).eps) * np.maximum(np.abs(y), floor)
    for i in range(n):
        yi = y.copy()
        yi[i] += delta[i]
        J[:, i] = (np.asarray(fun(t, yi), dtype=float) - f) / delta[i]
    return J


def solve_implicit_stage(
    fun: Callable,
    t: float,
    base: np.ndarray,
    c: np.ndarray,
    y_guess: np.ndarray,
    jac: Callable | None,
    stats: NewtonStats,
    *,
    tol: float = 1e-12,
    scale: float = 1.0,
    max_iter: int = 30,
) -> tuple[np.ndarray, np.ndarray, bool]:
    r"""Solve :math:`G(y) = y - \mathrm{base} - c \odot f(t, y) = 0` by simplified Newton.

    The Jacobian :math:`I - \mathrm{diag}(c) J_f` is formed once (at the guess) and reused;
    it is refreshed whenever a correction is more than half the previous one (the iteration
    stops contracting). Converged when the last correction is at most
    :math:`\mathrm{tol} \cdot \max(\max_i |y_i|, \mathrm{scale})`.

    Parameters
    ----------
    fun : callable
        ``fun(t, y)`` returning an array of shape ``(n,)``.
    t : float
        Time of the stage.
    base : ndarray, shape (n,)
        The explicit part of the stage.
    c : ndarray, shape (n,)
        Coefficient of ``f`` per component (e.g. the scheme's weight times :math:`h^\alpha`).
    y_guess : ndarray, shape (n,)
        Starting point (the predictor).
    jac : callable or None
        ``jac(t, y)`` returning :math:`J_f` of shape ``(n, n)``; ``None``: forward differences
        (:func:`numerical_jacobian`).
    stats : NewtonStats
        Counters, incremented in place.
    tol : float, optional
        Relative tolerance of the correction, default 1e-12.
    scale : float, optional
        Size of the initial data (floor of the tolerance's scale), default 1.
    max_iter : int, optional
        Most corrections, default 30.

    Returns
    -------
    y : ndarray, shape (n,)
        The last iterate.
    f : ndarray, shape (n,)
        ``fun(t, y)`` at it.
    converged : bool
        False if the tolerance was not met in ``max_iter`` corrections or an iterate is not
        finite (the caller reports the failure).

    Raises
    ------
    ValueError
        If ``jac`` returns an array not of shape ``(n, n)``.

    Examples
    --------
    The stage :math:`y = 1 + 0.2 y^2` has the root :math:`(1 - \sqrt{0.2}) / 0.4` nearest the
    guess 1 (simplified Newton converges linearly, so the error is a few times the last
    correction, below 1e-12 relative here):

    >>> import math
    >>> import numpy as np
    >>> from fode.solvers.newton import NewtonStats, solve_implicit_stage
    >>> stats = NewtonStats()
    >>> y, f, ok = solve_implicit_stage(lambda t, y: y ** 2, 0.0, np.array([1.0]), np.array([0.2]),
    ...                                 np.array([1.0]), None, stats)
    >>> bool(ok), round(float(y[0]), 11), round((1 - math.sqrt(0.2)) / 0.4, 11)
    (True, 1.38196601125, 1.38196601125)
    >>> stats.njev  # one Jacobian (by differences) served every correction
    1
    """
    n = y_guess.size
    y = y_guess.copy()
    f = np.asarray(fun(t, y), dtype=float)
    stats.nfev += 1

    def factor(y, f):
        if jac is None:
            Jf = numerical_jacobian(fun, t, y, f, scale)
            stats.nfev += n
        else:
            Jf = np.atleast_2d(np.asarray(jac(t, y), dtype=float))
            if Jf.shape != (n, n):
                raise ValueError(f"jac(t, y) must return an array of shape ({n}, {n}), got {Jf.shape}")
        stats.njev += 1
        M = np.eye(n) - c[:, None] * Jf
        if n == 1:
            return M[0, 0]
        return scipy.linalg.lu_factor(M, check_finite=False)

    lu = factor(y, f)
    last = np.inf
    for _ in range(max_iter):
        G = y - base - c * f
        delta = -(G / lu) if n == 1 else -scipy.linalg.lu_solve(lu, G, check_finite=False)
        y = y + delta
        f = np.asarray(fun(t, y), dtype=float)
        stats.nfev += 1
        size = np.max(np.abs(delta))
        if not np.isfinite(size):
            return y, f, False
        if size <= tol * max(float(np.max(np.abs(y))), scale, 1e-300):
            return y, f, True
        if size > 0.5 * last:  # not contracting: refresh the Jacobian
            lu = factor(y, f)
        last = size
    return y, f, False
