"""What the schemes' steps over one new interval ``[t_n, T]`` of any length share (a non-uniform
grid: :class:`fode.CaputoStepper`, an error-controlled driver).

A step of every product-integration scheme is written with the known part ``K`` (initial value
and the history before ``t_n``) and three coefficients per component: ``c_P`` of ``f_n`` in the
rectangle rule (``f`` held at ``f_n``) and ``c_L``, ``c_R`` of ``f_n`` and ``f(T)`` in the
trapezoid rule (``f`` linear over the interval), the kernel's moments against ``1`` and the two
hat functions of ``[t_n, T]`` (:mod:`..history.memory`); an order-1 component has Heun's
``h, h/2, h/2`` (:func:`interval_coefficients`). The schemes' formulas and estimates
(:func:`.pi_rect.rectangle_value`, :func:`.pece.pece_stage`, :func:`.pi_trap.trapezoid_stage`
and their ``*_error``) take these; the estimates read the interval before the new one from a
:class:`PreviousInterval` (``None`` on the first step after a lower terminal), whose
:meth:`~PreviousInterval.first_step` is the rule for the components that have no previous
interval; :func:`all_finite` is the step's finite test.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..control import interpolation_error

__all__ = ["interval_coefficients", "PreviousInterval", "all_finite"]


def interval_coefficients(
    h: float, n: int, fractional: np.ndarray, cP: np.ndarray, cL: np.ndarray, cR: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(c_P, c_L, c_R)`` of ``n`` components over an interval of length ``h``: the kernel
    moments ``cP, cL, cR`` at the indices ``fractional``, Heun's ``h, h/2, h/2`` (order 1)
    elsewhere."""
    cP_all = np.full(n, h)
    cL_all = np.full(n, 0.5 * h)
    cR_all = np.full(n, 0.5 * h)
    cP_all[fractional], cL_all[fractional], cR_all[fractional] = cP, cL, cR
    return cP_all, cL_all, cR_all


class PreviousInterval(NamedTuple):
    """What a step's error estimate knows of the interval before the new one: ``slope = f_n -
    f_(n-1)`` per component (NaN where it is unknown: a component new since the last step, or
    with a new order; then ``gaps``), its length ``h_prev``, and the constants ``q = a /
    Gamma(a + 3)`` and ``power = a + 2`` of :func:`..control.interpolation_error`."""

    slope: np.ndarray
    h_prev: float
    q: np.ndarray
    power: np.ndarray
    gaps: bool

    def interpolation(self, df_new: np.ndarray, h: float) -> np.ndarray:
        """:func:`..control.interpolation_error` of a new interval of length ``h`` with
        ``df_new = f(T) - f_n``: the trapezoid rule's interpolation term."""
        return interpolation_error(df_new, self.slope, h, self.h_prev, self.q, self.power)

    def first_step(self, est: np.ndarray, first: np.ndarray) -> np.ndarray:
        """The estimate ``est`` with the first-step form ``first`` (the embedded rectangle rule)
        in the components whose slope is unknown (NaN)."""
        return np.where(np.isnan(self.slope), first, est)


def all_finite(y: np.ndarray, f: np.ndarray) -> bool:
    """Whether every entry of ``y`` and ``f`` is finite (one dot product: any inf or NaN makes
    it non-finite, ``inf * 0 = nan``; a dot that overflows with finite terms is looked at closer)."""
    if math.isfinite(y @ f):
        return True
    return bool(np.all(np.isfinite(y)) and np.all(np.isfinite(f)))
