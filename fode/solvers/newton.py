"""Newton iteration for the implicit stage ``y = base + c * f(t, y)`` of the implicit rules.

The tolerance is relative to the solution's own size (``tol * max(|y|, scale)``, ``scale``
the size of the initial data), not an absolute 1e-6 as in Garrappa's codes, whose default
stalls the error of the implicit methods near 1e-6; a problem posed in small units (overlaps
of micrometres) converges as tightly as the same problem in units of one.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.linalg

__all__ = ["NewtonStats", "numerical_jacobian", "solve_implicit_stage"]


class NewtonStats:
    """Counters shared by a run: right-hand side and Jacobian evaluations."""

    def __init__(self) -> None:
        self.nfev = 0
        self.njev = 0


def numerical_jacobian(fun: Callable, t: float, y: np.ndarray, f: np.ndarray,
                       scale: float = 1.0) -> np.ndarray:
    """Forward-difference Jacobian ``df/dy`` at ``(t, y)`` given ``f = fun(t, y)``.

    The increment is ``sqrt(eps)`` relative to each component, with a floor of ``1e-6`` of
    the solution's scale, so problems posed in small units keep an accurate Jacobian."""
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


def solve_implicit_stage(fun: Callable, t: float, base: np.ndarray, c: np.ndarray,
                         y_guess: np.ndarray, jac: Callable | None, stats: NewtonStats, *,
                         tol: float = 1e-12, scale: float = 1.0, max_iter: int = 30
                         ) -> tuple[np.ndarray, np.ndarray, bool]:
    """Solve ``G(y) = y - base - c * f(t, y) = 0`` by Newton's method.

    The Jacobian ``I - diag(c) J_f`` is formed once (at the guess) and reused (simplified
    Newton); it is refreshed if the iteration stops contracting. Returns ``(y, f(t, y), converged)``.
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
