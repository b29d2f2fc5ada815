"""Event functions in the ``scipy.integrate.solve_ivp`` style: detection and location.

An event is a callable ``g(t, y)`` with optional attributes ``terminal`` (bool, or the count
of occurrences after which to stop) and ``direction`` (> 0: only upward zero crossings,
< 0: only downward, 0: both).

Rules (documented so they can be tested):

* a step ``(t_old, t_new]`` holds a root when ``g`` changes sign across it in an allowed
  direction; ``g(t_new) == 0`` counts as a root at ``t_new`` (its direction is given by the
  sign of ``g(t_old)``);
* ``g(t0) == 0`` is a root at ``t0`` when ``g`` leaves zero in an allowed direction during the
  first step (events at ``t0`` are reported, once);
* later, ``g(t_old) == 0`` was already reported at the previous step's end and is skipped;
* a touch of zero without a sign change strictly inside a step cannot be seen from the grid
  values and is not reported (as in scipy);
* roots are located with Brent's method on the re-taken step: the solution at ``t_old + s``
  is recomputed by the scheme with the exact shortened step, never interpolated.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

__all__ = ["EventSpec", "prepare_events", "find_crossings", "locate_root"]


class EventSpec:
    """One event function with its terminal count and direction."""

    def __init__(self, fun: Callable, index: int):
        if not callable(fun):
            raise ValueError(f"events[{index}] must be a callable g(t, y)")
        self.fun = fun
        self.index = index
        self.label = f"events[{index}] ({getattr(fun, '__name__', type(fun).__name__)})"
        terminal = getattr(fun, "terminal", False)
        if isinstance(terminal, (bool, np.bool_)):
            self.max_count = 1 if terminal else None
        elif isinstance(terminal, (int, np.integer)) and terminal > 0:
            self.max_count = int(terminal)
        else:
            raise ValueError(f"events[{index}].terminal must be a bool or a positive integer, got {terminal!r}")
        direction = float(getattr(fun, "direction", 0.0))
        if not np.isfinite(direction):
            raise ValueError(f"events[{index}].direction must be a finite number, got {direction!r}")
        self.direction = np.sign(direction)
        self.count = 0

    def __call__(self, t: float, y: np.ndarray) -> float:
        return self.value(self.fun(t, y), t)

    def value(self, value, t: float) -> float:
        """The checked real number of a value returned by ``fun`` at ``t``."""
        if isinstance(value, float) and value == value:  # the common case (not NaN), no array round trip
            return value
        return _as_event_value(value, self.label, t)


def _as_event_value(value, label: str, t: float) -> float:
    """The real number an event function returned: a scalar, or any array that squeezes to one
    element (``y - 0.5`` on a 1-component ``y``, the common ``solve_ivp`` idiom). Anything else
    (several elements, a non-numeric or complex value, NaN) is a ``ValueError`` naming the event."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{label} must return a real number, got {value!r} of type "
                         f"{type(value).__name__} at t = {t:g}")
    if arr.size != 1:
        raise ValueError(f"{label} must return a real number (or an array of one element), "
                         f"got an array of shape {arr.shape} at t = {t:g}")
    out = float(arr.reshape(()))
    if math.isnan(out):
        raise ValueError(f"{label} returned NaN at t = {t:g}")
    return out


def prepare_events(events) -> list[EventSpec]:
    if events is None:
        return []
    if callable(events):
        events = [events]
    return [EventSpec(g, i) for i, g in enumerate(events)]


def _allowed(direction: float, going_up: bool) -> bool:
    return direction == 0 or (direction > 0 and going_up) or (direction < 0 and not going_up)


def find_crossings(specs: Sequence[EventSpec], g_old: np.ndarray, g_new: np.ndarray,
                   first_step: bool) -> list[tuple[int, str]]:
    """Events with a root in the step: ``(index, kind)``, kind ``"start"``, ``"end"`` or ``"inside"``."""
    out = []
    for i, spec in enumerate(specs):
        a, b = g_old[i], g_new[i]
        if a == 0.0:
            if first_step and b != 0.0 and _allowed(spec.direction, b > 0):
                out.append((i, "start"))
            continue
        if b == 0.0:
            if _allowed(spec.direction, a < 0):
                out.append((i, "end"))
        elif (a < 0) != (b < 0) and _allowed(spec.direction, b > 0):
            out.append((i, "inside"))
    return out


def locate_root(g_of_s: Callable[[float], float], length: float, g_start: float, g_end: float) -> float:
    """Offset ``s`` in ``(0, length)`` with ``g_of_s(s) = 0`` (Brent's method, near-machine tolerance)."""
    if g_start == 0.0:
        return 0.0
    if g_end == 0.0:
        return length
    return brentq(g_of_s, 0.0, length, xtol=4 * np.finfo(float).eps * length, rtol=4 * np.finfo(float).eps,
                  maxiter=200)
