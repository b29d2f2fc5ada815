"""``pi-trap``: the implicit product-integration trapezoid rule (Garrappa 2010), for stiff problems.

The formula, once for both faces (:func:`trapezoid_stage`): solve ``y = B + c f(T, y)`` by
(simplified) Newton from a guess, ``B`` the known part of the trapezoid sum and ``c`` the
weight of ``f(T)``. :class:`PITrapezoid` (uniform steps, re-taken steps) and
:class:`fode.CaputoStepper` call it; :func:`trapezoid_error` is the estimate of a non-uniform step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..kernels import compiled_rhs, implicit_advance
from ..newton import NewtonStats, solve_implicit_stage
from .base import UniformScheme
from .interval import PreviousInterval
from .pi_rect import rectangle_error

__all__ = ["PITrapezoid", "trapezoid_stage", "trapezoid_error"]


def trapezoid_stage(
    fun: Callable[[float, np.ndarray], np.ndarray],
    T: float,
    base: np.ndarray,
    c: np.ndarray,
    guess: np.ndarray,
    jac: Callable | None,
    stats: NewtonStats,
    tol: float,
    scale: float,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(y, f(T, y), converged)`` of the trapezoid stage ``y = base + c f(T, y)``
    (:func:`..newton.solve_implicit_stage`, Newton tolerance ``tol`` relative to ``scale``)."""
    return solve_implicit_stage(fun, T, base, c, guess, jac, stats, tol=tol, scale=scale)


def trapezoid_error(
    f: np.ndarray, f_n: np.ndarray, c: np.ndarray | float, h: float, prev: PreviousInterval | None
) -> np.ndarray:
    """The local error estimate of a non-uniform ``pi-trap`` step to ``T = t_n + h`` (its stage
    solved to the Newton tolerance): the product trapezoid's interpolation term
    ``prev.interpolation(f - f_n, h)`` (:class:`.interval.PreviousInterval`); on the first step
    after a lower terminal (``prev`` None, or the components of unknown slope) the embedded
    rectangle rule :func:`.pi_rect.rectangle_error` ``c (f - f_n)``."""
    if prev is None:
        return rectangle_error(f, f_n, c)
    est = prev.interpolation(f - f_n, h)
    return prev.first_step(est, rectangle_error(f, f_n, c)) if prev.gaps else est


class PITrapezoid(UniformScheme):
    r"""Implicit product-integration trapezoid rule (``"pi-trap"``), Garrappa (2010), for stiff
    problems; order :math:`\min(2, 1 + \alpha)` on smooth solutions.

    Each step solves

    .. math::

        y_n = T(t_n) + h^\alpha \Big( \sum_{j=0}^{n-1} c_{n-j} f_j
              + (A_{n,0} - c_n) f_0 \Big) + h^\alpha c_0 f(t_n, y_n)

    by :func:`.newton.solve_implicit_stage` from the previous value.

    Parameters
    ----------
    prob, h, n_steps, block, **options
        As :class:`UniformScheme`.
    jac : callable or None, optional
        ``jac(t, y)`` returning the ``(n, n)`` Jacobian of ``f``; ``None``: forward differences.
    newton_tol : float, optional
        Relative tolerance of the Newton correction, in ``(0, 1e-2)``, default 1e-12.

    Raises
    ------
    ValueError
        If ``jac`` is neither callable nor ``None``, or ``newton_tol`` is out of range.
    """

    name = "pi-trap"
    kernels_needed = ("trap",)
    retake_kinds = ("trap",)

    def __init__(self, prob, h, n_steps, *, jac=None, newton_tol: float = 1e-12, **options):
        if jac is not None and not callable(jac):
            raise ValueError("jac must be a callable jac(t, y) returning an (n, n) array, or None")
        if not (0 < newton_tol < 1e-2):
            raise ValueError(f"newton_tol must be in (0, 1e-2), got {newton_tol!r}")
        self.jac = jac
        self.newton_tol = float(newton_tol)
        super().__init__(prob, h, n_steps, **options)
        self.scale = float(np.max(np.abs(prob.y0)))  # the size of the initial data (may be 0)

    def _implicit(self, t, base, c, guess):
        return trapezoid_stage(
            self.prob.fun, t, base, c, guess, self.jac, self.stats, self.newton_tol, self.scale
        )

    def step(self, n, t, y_prev):
        base = self.conv.current(n)[0]
        return self._implicit(t, base, self.c0, y_prev)

    def advance(self, k, stop, Y, times, monitor=None):
        plain = monitor is None and self.jac is None
        own = type(self).step is PITrapezoid.step  # not the FLMMs (their steps are their own)
        fast = compiled_rhs(self.prob.fun) if plain and own else None  # a numba fun (fast extra)
        if fast is None:
            return super().advance(k, stop, Y, times, monitor)
        return implicit_advance(self, fast, k, stop, Y, times, super().advance, kept_factor=False)

    def retake(self, n, T, y_prev):
        _, s_trap, w_T = self._retake_sums(n, T)
        y, _, _ = self._implicit(T, self.taylor(T) + s_trap, w_T, y_prev)
        return y
