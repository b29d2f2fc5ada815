"""Validation of Caputo problems: ``D^{alpha_i} y_i = f_i(t, y)`` with initial derivatives.

Every check raises a ``ValueError`` that names the parameter and its allowed range, so a
user never meets a silent NaN or a silently assumed zero derivative.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["CaputoProblem", "validate_orders", "validate_problem", "check_fun_output"]


@dataclass
class CaputoProblem:
    """A validated Caputo initial-value problem.

    ``y0`` has shape ``(m, n)``: ``y0[k, i] = y_i^{(k)}(t0)`` for ``k < m``, where
    ``m = max_i ceil(alpha_i)``; components of order at most 1 use ``y0[0]`` only.
    """

    fun: Callable
    t0: float
    t_end: float
    y0: np.ndarray
    alpha: np.ndarray

    @property
    def n(self) -> int:
        return self.alpha.size

    @property
    def slope(self) -> np.ndarray | None:
        """``y'(t0)`` for the components of order above 1 (zero elsewhere), or ``None``."""
        if self.y0.shape[0] < 2:
            return None
        return np.where(self.alpha > 1.0, self.y0[1], 0.0)

    def taylor(self, t: float | np.ndarray) -> np.ndarray:
        """Initial-condition polynomial ``sum_{k<ceil(alpha)} y^{(k)}(t0) (t-t0)^k / k!``."""
        t = np.asarray(t, dtype=float)
        out = np.broadcast_to(self.y0[0], t.shape + (self.n,)).copy()
        slope = self.slope
        if slope is not None:
            out += (t - self.t0)[..., None] * slope
        return out


def validate_orders(alpha, n: int | None = None, *, low_open: float = 0.0, high: float = 2.0,
                    name: str = "alpha") -> np.ndarray:
    """Orders as a float array in ``(low_open, high]``; a scalar is broadcast to ``n``."""
    a = np.atleast_1d(np.asarray(alpha, dtype=float))
    if a.ndim != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D sequence of orders, got shape {a.shape}")
    if n is not None:
        if a.size == 1:
            a = np.full(n, a[0])
        elif a.size != n:
            raise ValueError(f"{name} must have one order per component ({n}), got {a.size}")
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
    """Check every argument of a Caputo problem and return it normalised."""
    if not callable(fun):
        raise ValueError("fun must be a callable fun(t, y) returning an array of shape (n,)")
    try:
        t0, t_end = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"t_span must be a pair (t0, t_end) of numbers, got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t_end)):
        raise ValueError(f"t_span must be finite, got ({t0}, {t_end})")
    if not t_end > t0:
        raise ValueError(f"t_span must satisfy t_end > t0 (reversed or empty spans are not allowed), got ({t0}, {t_end})")
    y = np.asarray(y0, dtype=float)
    if y.ndim == 0:
        y = y.reshape(1, 1)
    elif y.ndim == 1:
        y = y.reshape(1, -1)
    elif y.ndim != 2:
        raise ValueError(f"y0 must have shape (n,) or (m, n), got {y.shape}")
    if y.shape[1] == 0:
        raise ValueError("y0 must hold at least one component")
    if not np.all(np.isfinite(y)):
        raise ValueError("y0 must be finite")
    n = y.shape[1]
    a = validate_orders(alpha, n)
    need = int(np.max(np.ceil(a)))
    if y.shape[0] < need:
        i = int(np.argmax(a))
        raise ValueError(
            f"y0 must have shape ({need}, {n}) holding y(t0) and y'(t0): alpha[{i}] = {a[i]:g} > 1 "
            f"needs the initial derivative (it is never assumed zero)"
        )
    if y.shape[0] > 2:
        raise ValueError(f"y0 may hold at most y(t0) and y'(t0) (orders are at most 2), got {y.shape[0]} rows")
    return CaputoProblem(fun=fun, t0=t0, t_end=t_end, y0=y[:max(need, 1)].copy(), alpha=a)


def check_fun_output(value, n: int, t: float) -> np.ndarray:
    """The first value of ``fun``: a float array of shape ``(n,)`` (a scalar is accepted for n = 1)."""
    v = np.asarray(value, dtype=float)
    if v.shape == () and n == 1:
        v = v.reshape(1)
    if v.shape != (n,):
        raise ValueError(f"fun(t, y) must return an array of shape ({n},), got shape {v.shape} at t = {t:g}")
    return v
