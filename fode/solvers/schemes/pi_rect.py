"""``pi-rect``: the explicit product-integration rectangle rule, order 1.

The formula, once for both faces: ``y(T) = K + c_P f_n`` (:func:`rectangle_value`), ``K`` the
known part (initial-condition polynomial and the history before ``t_n``), ``c_P`` the kernel's
integral over the new interval (``h^a / Gamma(a + 1)`` on a uniform grid). On the uniform
grid :class:`PIRectangle` folds ``c_P f_n`` into its history rows; the stepper calls
:func:`rectangle_value` with its own weights, and :func:`rectangle_error` for its estimate.
"""

from __future__ import annotations

import numpy as np

from ..kernels import compiled_rhs, pirect_advance
from .base import _DONE, GROWTH_FACTOR, GROWTH_STEPS, UniformScheme, _nonfinite_message

__all__ = ["PIRectangle", "rectangle_value", "rectangle_error"]


def rectangle_value(known: np.ndarray, c: np.ndarray | float, f_last: np.ndarray) -> np.ndarray:
    """The rectangle rule's value ``K + c f_n`` (also the predictor of ``pece`` and ``pi-trap``'s
    starting guess): ``f`` held at its value ``f_n`` over the new interval."""
    return known + c * f_last


def rectangle_error(f_new: np.ndarray, f_last: np.ndarray, c: np.ndarray | float) -> np.ndarray:
    """The rectangle rule's local error estimate on a non-uniform step, ``c_R (f(T, y) - f_n)``:
    the trapezoid rule's difference from it (``c_R`` the weight of ``f(T)`` in the trapezoid
    rule), ``~ h^(1+a)``; also the first-step estimate of the trapezoid schemes (the embedded
    rectangle rule)."""
    return c * (f_new - f_last)


class PIRectangle(UniformScheme):
    r"""Explicit product-integration rectangle rule (``"pi-rect"``), order 1.

    .. math::

        y_n = T(t_n) + h^\alpha \sum_{j=0}^{n-1} b_{n-1-j} f(t_j, y_j), \qquad
        b_k = \frac{(k+1)^\alpha - k^\alpha}{\Gamma(\alpha + 1)}.

    Parameters
    ----------
    prob, h, n_steps, block, **options
        As :class:`UniformScheme`.
    """

    name = "pi-rect"
    kernels_needed = ("rect",)
    retake_kinds = ("rect",)
    explicit = True

    def step(self, n, t, y_prev):
        y = self.conv.current(n)[0]
        f = self.prob.fun(t, y)
        self.stats.nfev += 1
        return y, f, True

    def advance(self, k, stop, Y, times, monitor=None):
        fast = None if monitor is not None else compiled_rhs(self.prob.fun)  # a numba fun (fast extra)
        if fast is None:
            return super().advance(k, stop, Y, times, monitor)
        growth = (GROWTH_FACTOR, GROWTH_STEPS)
        return pirect_advance(self, fast, k, stop, Y, times, _DONE, _nonfinite_message, growth)

    def _step_amplification(self, n, y, f, y_prev):
        # the secant between this step's evaluation and the previous one; A = b_0 L
        mu, L = self._secant(y - y_prev, f - self.F[n - 1])
        b0 = self._b0()
        return b0 * mu, b0 * L

    def retake(self, n, T, y_prev):
        return self.taylor(T) + self._retake_sums(n, T)[0]
