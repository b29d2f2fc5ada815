"""Validation of Caputo problems: ``D^{alpha_i} y_i = f_i(t, y)`` with initial derivatives.

Every check raises a ``ValueError`` that names the parameter and its allowed range, so a
user never meets a silent NaN or a silently assumed zero derivative.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .arguments import real_array, real_number

__all__ = [
    "CaputoProblem",
    "validate_orders",
    "validate_problem",
    "check_fun_output",
    "checked_rhs",
    "unchecked",
    "CHECKED_FUN",
]

#: attribute of a rhs made by :func:`checked_rhs`: the function it checks. Its own name, not
#: ``__wrapped__``: a user's ``functools.wraps`` decorator sets ``__wrapped__`` too, and must
#: neither skip the checks nor be unwrapped.
CHECKED_FUN = "_fode_checked_fun"

#: arrays of at most this many values are checked in float arithmetic (numpy's calls cost more)
_FEW = 32


@dataclass
class CaputoProblem:
    r"""A validated Caputo initial-value problem
    :math:`D^{\alpha_i} y_i = f_i(t, y)`, :math:`t_0 < t \le t_\mathrm{end}`.

    Built by :func:`validate_problem`; the fields are not checked again here.

    Parameters
    ----------
    fun : callable
        ``fun(t, y)`` returning an array of shape ``(n,)``.
    t0, t_end : float
        The span, ``t0 < t_end``.
    y0 : ndarray, shape (m, n)
        ``y0[k, i]`` is :math:`y_i^{(k)}(t_0)` for ``k < m``, where
        :math:`m = \max_i \lceil \alpha_i \rceil`; components of order at most 1 use
        ``y0[0]`` only.
    alpha : ndarray, shape (n,)
        The orders, in :math:`(0, 2]`.

    Examples
    --------
    >>> from fode.solvers.problem import validate_problem
    >>> p = validate_problem(lambda t, y: -y, (0.0, 2.0), [[1.0, 3.0], [0.0, 0.5]], [0.5, 1.5])
    >>> p.n, p.slope.tolist()
    (2, [0.0, 0.5])
    >>> p.taylor(2.0).tolist()
    [1.0, 4.0]
    """

    fun: Callable
    t0: float
    t_end: float
    y0: np.ndarray
    alpha: np.ndarray

    @property
    def n(self) -> int:
        """Number of components."""
        return self.alpha.size

    @property
    def slope(self) -> np.ndarray | None:
        """:math:`y'(t_0)` for the components of order above 1 (zero elsewhere), or ``None``
        when no component has an order above 1."""
        if self.y0.shape[0] < 2:
            return None
        return np.where(self.alpha > 1.0, self.y0[1], 0.0)

    def taylor(self, t: float | np.ndarray) -> np.ndarray:
        r"""Initial-condition polynomial
        :math:`T_i(t) = \sum_{k < \lceil \alpha_i \rceil} y_i^{(k)}(t_0) (t - t_0)^k / k!`.

        Parameters
        ----------
        t : float or ndarray
            Time(s).

        Returns
        -------
        ndarray, shape ``t.shape + (n,)``
            :math:`T(t)` per component.
        """
        t = np.asarray(t, dtype=float)
        out = np.broadcast_to(self.y0[0], t.shape + (self.n,)).copy()
        slope = self.slope
        if slope is not None:
            out += (t - self.t0)[..., None] * slope
        return out


def validate_orders(
    alpha, n: int | None = None, *, low_open: float = 0.0, high: float = 2.0, name: str = "alpha"
) -> np.ndarray:
    """Orders as a float array in ``(low_open, high]``; a scalar is broadcast to ``n``.

    Parameters
    ----------
    alpha : float or array_like
        One order, or one per component.
    n : int, optional
        Number of components; a single order is repeated ``n`` times, and otherwise the
        length must be ``n``. ``None``: any length.
    low_open : float, optional
        Exclusive lower bound, default 0.
    high : float, optional
        Inclusive upper bound, default 2.
    name : str, optional
        Name of the parameter in error messages, default ``"alpha"``.

    Returns
    -------
    ndarray, shape (n,)
        The orders as floats.

    Raises
    ------
    ValueError
        If ``alpha`` is not a scalar or 1-D, has the wrong length, is not finite or has an
        order outside ``(low_open, high]`` (the message names the first such component).

    Examples
    --------
    >>> from fode.solvers.problem import validate_orders
    >>> validate_orders(0.5, 3).tolist()
    [0.5, 0.5, 0.5]
    >>> validate_orders([0.5, 2.5])
    Traceback (most recent call last):
    ...
    ValueError: alpha must be in (0, 2], got [2.5] (component 1)
    """
    if alpha.__class__ is float and n is not None and low_open < alpha <= high:  # type: ignore[operator]
        return np.full(n, alpha)  # (the usual single order: the checks below pass it unchanged)
    a = np.atleast_1d(real_array(alpha, name, f"an order in ({low_open:g}, {high:g}] or one per component"))
    if a.ndim != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D sequence of orders, got shape {a.shape}")
    if n is not None:
        if a.size == 1:
            a = np.full(n, a[0])
        elif a.size != n:
            raise ValueError(f"{name} must have one order per component ({n}), got {a.size}")
    if a.size <= _FEW and all(math.isfinite(v) and low_open < v <= high for v in a.tolist()):
        return a  # (a few orders, all good: checked in float arithmetic)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite and in ({low_open:g}, {high:g}], got {a.tolist()}")
    bad = (a <= low_open) | (a > high)
    if np.any(bad):
        raise ValueError(
            f"{name} must be in ({low_open:g}, {high:g}], got {a[bad].tolist()} "
            f"(component {int(np.flatnonzero(bad)[0])})"
        )
    return a


def validate_problem(fun: Callable, t_span, y0, alpha) -> CaputoProblem:
    """Check every argument of a Caputo problem and return it normalised.

    Parameters
    ----------
    fun : callable
        ``fun(t, y)`` returning an array of shape ``(n,)`` (checked later, on its first
        value, by :func:`check_fun_output`).
    t_span : pair of float
        ``(t0, t_end)``, finite, with ``t_end > t0``.
    y0 : array_like, shape (n,) or (m, n)
        Initial values; a second row holds :math:`y'(t_0)`, required when an order exceeds 1
        (never assumed zero). A scalar is one component.
    alpha : float or array_like
        Order(s) in :math:`(0, 2]`, one or one per component.

    Returns
    -------
    CaputoProblem
        With ``y0`` of shape ``(max(1, max ceil(alpha)), n)``.

    Raises
    ------
    ValueError
        Naming the parameter and its allowed range: ``fun`` not callable; ``t_span`` not two
        finite numbers with ``t_end > t0``; ``y0`` empty, not finite, of more than 2 dims or
        rows, or missing the derivative row an order above 1 needs; ``alpha`` as in
        :func:`validate_orders`.

    Examples
    --------
    >>> from fode.solvers.problem import validate_problem
    >>> p = validate_problem(lambda t, y: -y, (0, 1), 1.0, 0.8)
    >>> p.y0.shape, p.alpha.tolist(), (p.t0, p.t_end)
    ((1, 1), [0.8], (0.0, 1.0))
    >>> validate_problem(lambda t, y: -y, (0, 1), [1.0], 1.5)
    Traceback (most recent call last):
    ...
    ValueError: y0 must have shape (2, 1) holding y(t0) and y'(t0): alpha[0] = 1.5 > 1 needs the initial derivative (it is never assumed zero)
    """
    if not callable(fun):
        raise ValueError("fun must be a callable fun(t, y) returning an array of shape (n,)")
    pair = "a pair (t0, t_end) of real numbers"
    if isinstance(t_span, (str, bytes, dict)) or not hasattr(t_span, "__len__") or len(t_span) != 2:
        raise ValueError(f"t_span must be {pair}, got {t_span!r}")
    t0, t_end = (real_number(v, "t_span", pair) for v in t_span)
    if not (math.isfinite(t0) and math.isfinite(t_end)):
        raise ValueError(f"t_span must be finite, got ({t0}, {t_end})")
    if not t_end > t0:
        raise ValueError(
            f"t_span must satisfy t_end > t0 (reversed or empty spans are not allowed), got ({t0}, {t_end})"
        )
    y = real_array(y0, "y0", "real numbers, of shape (n,) or (m, n)")
    if y.ndim == 0:
        y = y.reshape(1, 1)
    elif y.ndim == 1:
        y = y.reshape(1, -1)
    elif y.ndim != 2:
        raise ValueError(f"y0 must have shape (n,) or (m, n), got {y.shape}")
    if y.shape[1] == 0:
        raise ValueError("y0 must hold at least one component")
    few = y.size <= _FEW
    if not (all(map(math.isfinite, y.ravel().tolist())) if few else np.all(np.isfinite(y))):
        raise ValueError("y0 must be finite")
    n = y.shape[1]
    a = validate_orders(alpha, n)
    top = max(a.tolist()) if a.size <= _FEW else a.max()
    need = 2 if top > 1.0 else 1  # (max ceil(alpha), the orders in (0, 2])
    if y.shape[0] < need:
        i = int(np.argmax(a))
        raise ValueError(
            f"y0 must have shape ({need}, {n}) holding y(t0) and y'(t0): alpha[{i}] = {a[i]:g} > 1 "
            f"needs the initial derivative (it is never assumed zero)"
        )
    if y.shape[0] > 2:
        raise ValueError(
            f"y0 may hold at most y(t0) and y'(t0) (orders are at most 2), got {y.shape[0]} rows"
        )
    return CaputoProblem(fun=fun, t0=t0, t_end=t_end, y0=y[: max(need, 1)].copy(), alpha=a)


def check_fun_output(value, n: int, t: float) -> np.ndarray:
    """One value of ``fun``: a float array of shape ``(n,)`` (a scalar is accepted for n = 1).

    Parameters
    ----------
    value : array_like
        What ``fun(t, y)`` returned.
    n : int
        Number of components.
    t : float
        Time of the evaluation (named in the message).

    Returns
    -------
    ndarray, shape (n,)
        ``value`` as floats.

    Raises
    ------
    ValueError
        If the value is ``None``, complex (never cut to its real part), not numeric, or of a
        shape other than ``(n,)`` (nor a scalar for ``n = 1``).

    Examples
    --------
    >>> from fode.solvers.problem import check_fun_output
    >>> check_fun_output(2, 1, 0.0).tolist()
    [2.0]
    >>> check_fun_output([1.0, 2.0], 3, 0.5)
    Traceback (most recent call last):
    ...
    ValueError: fun(t, y) must return an array of shape (3,), got shape (2,) at t = 0.5
    """
    if value is None:
        raise ValueError(
            f"fun(t, y) returned None at t = {t:g} (a missing return?); it must return an array of shape ({n},)"
        )
    v = np.asarray(value)
    if v.dtype.kind == "c":
        raise ValueError(
            f"fun(t, y) returned complex values at t = {t:g}; fode solves real systems: write the real "
            f"and imaginary parts as separate components"
        )
    if v.dtype.kind not in "biuf":
        raise ValueError(
            f"fun(t, y) must return real numbers (an array of shape ({n},)), got dtype {v.dtype} at t = {t:g}"
        )
    v = v.astype(float, copy=False)
    if v.shape == () and n == 1:
        v = v.reshape(1)
    if v.shape != (n,):
        raise ValueError(f"fun(t, y) must return an array of shape ({n},), got shape {v.shape} at t = {t:g}")
    return v


def checked_rhs(fun: Callable, n: int) -> Callable[[float, np.ndarray], np.ndarray]:
    """``fun`` with its value checked at every evaluation by :func:`check_fun_output`.

    A wrong shape part-way through a run (which numpy would broadcast), a complex value
    (which a float array would silently cut to its real part) or ``None`` raises a
    ``ValueError`` naming the time. The common case, a float64 array of shape ``(n,)``, is
    recognised by three identity/equality tests per evaluation (no per-component work).

    Examples
    --------
    >>> from fode.solvers.problem import checked_rhs
    >>> f = checked_rhs(lambda t, y: -y if t < 1 else (-y)[:1], 2)
    >>> f(0.0, np.ones(2)).tolist()
    [-1.0, -1.0]
    >>> f(1.5, np.ones(2))
    Traceback (most recent call last):
    ...
    ValueError: fun(t, y) must return an array of shape (2,), got shape (1,) at t = 1.5
    """
    shape = (n,)
    f64 = np.dtype(float)
    ndarray = np.ndarray

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        v = fun(t, y)
        if v.__class__ is ndarray and v.shape == shape and v.dtype is f64:
            return v
        return check_fun_output(v, n, t)

    rhs.__wrapped__ = fun  # type: ignore[attr-defined]  # (for inspect.signature)
    setattr(rhs, CHECKED_FUN, fun)
    return rhs


def unchecked(fun: Callable) -> Callable:
    """The function a :func:`checked_rhs` checks, or ``fun`` itself when it is not one.

    >>> f = lambda t, y: -y
    >>> unchecked(checked_rhs(f, 1)) is f, unchecked(f) is f
    (True, True)
    """
    return getattr(fun, CHECKED_FUN, fun)
