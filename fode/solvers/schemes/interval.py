"""What the schemes' steps over one new interval ``[t_n, T]`` of any length share (a non-uniform
grid: :class:`fode.CaputoStepper`, an error-controlled driver).

A step of every product-integration scheme is written with the known part ``K`` (initial value
and the history before ``t_n``) and three coefficients per component: ``c_P`` of ``f_n`` in the
rectangle rule (``f`` held at ``f_n``) and ``c_L``, ``c_R`` of ``f_n`` and ``f(T)`` in the
trapezoid rule (``f`` linear over the interval), the kernel's moments against ``1`` and the two
hat functions of ``[t_n, T]`` (:mod:`..history.memory`); an order-1 component has Heun's
``h, h/2, h/2`` (:func:`interval_coefficients`). The schemes' formulas and estimates
(:func:`.pi_rect.rectangle_value`, :func:`.pece.pece_stage`, :func:`.pi_trap.trapezoid_stage`
and their ``*_error``) take these; :func:`first_step_error` is the estimate's rule for the
components that have no previous interval, :func:`all_finite` the step's finite test.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["interval_coefficients", "first_step_error", "all_finite"]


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


def first_step_error(est: np.ndarray, first: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """The estimate ``est`` with the first-step form ``first`` (the embedded rectangle rule) in
    the components whose previous interval is unknown (NaN in ``slope``: new since the last step,
    or with a new order)."""
    return np.where(np.isnan(slope), first, est)


def all_finite(y: np.ndarray, f: np.ndarray) -> bool:
    """Whether every entry of ``y`` and ``f`` is finite (one dot product: any inf or NaN makes
    it non-finite, ``inf * 0 = nan``; a dot that overflows with finite terms is looked at closer)."""
    if math.isfinite(y @ f):
        return True
    return bool(np.all(np.isfinite(y)) and np.all(np.isfinite(f)))
