"""Compiled twins of the rebound's right-hand sides: the ``fast`` extra (numba).

An error-controlled :func:`fode.contact.rebound.rebound` solves ``z, zdot`` (and a fractional
law's memory ``w``) with :func:`fode.solve`'s adaptive ``pece`` loop. Where numba is installed
and not switched off (``FODE_NO_NUMBA``), :func:`attach_twins` gives that run's plain Python
``fun`` a compiled twin (:data:`fode.solvers.kernels.adaptive_small.COMPILED_TWIN`: one numba
function per law, the law's parameters passed after ``y``, so no compilation per contact), and
:func:`mark_events` (with or without numba) marks the events that are one component of ``y``
(the overlap, the rate) or a quadratic form in them (the linear law's energy):
:mod:`fode.solvers.kernels.adaptive_small` then takes the quiet steps in one compiled loop,
with the same arithmetic as ``fun``:

* fractional law with memory, ``x = (z, zdot, w, K, m, g)``: ``(zdot, g - K w / m, zdot)``;
* linear spring-dashpot, ``x = (z, zdot, k, c, m, g)``: ``(zdot, g - (c zdot + k z) / m)``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from fode.contact.laws import ContactLaw, Fractional, LinearSpringDashpot
from fode.solvers.kernels.adaptive_small import COMPILED_TWIN, EVENT_COMPONENT, EVENT_FORM
from fode.solvers.kernels.jit import Kernel, numba_enabled, signature

__all__ = ["attach_twins", "mark_events", "memory_rhs", "linear_rhs"]


def _memory_rhs(t, x):
    """``(zdot, g - K w / m, zdot)`` of ``x = (z, zdot, w, K, m, g)`` (the memory law's ``fun``)."""
    zd = x[1]
    p = x[3] * x[2]
    out = np.empty(3)
    out[0] = zd
    out[1] = x[5] - p / x[4]
    out[2] = zd
    return out


def _linear_rhs(t, x):
    """``(zdot, g - (c zdot + k z) / m)`` of ``x = (z, zdot, k, c, m, g)`` (the linear law's ``fun``)."""
    out = np.empty(2)
    out[0] = x[1]
    out[1] = x[5] - (x[3] * x[1] + x[2] * x[0]) / x[4]
    return out


memory_rhs = Kernel(_memory_rhs, signature("f8[::1]", "f8 f8[::1]"))
linear_rhs = Kernel(_linear_rhs, signature("f8[::1]", "f8 f8[::1]"))


def mark_events(events: Sequence[Callable], marks: Sequence[int | tuple | None]) -> None:
    """Give each event its mark (``marks``: a component of ``y``, the terms of a polynomial form,
    or None), with or without numba: the compiled loop reads the marked values, and the Python
    loop reads a marked component of its float state in place of calling the event."""
    for event, mark in zip(events, marks, strict=True):
        if isinstance(mark, int):
            setattr(event, EVENT_COMPONENT, mark)
        elif mark is not None:
            setattr(event, EVENT_FORM, mark)


def attach_twins(fun: Callable, law: ContactLaw, mass: float, gravity: float) -> None:
    """Give ``fun`` (the contact phase's ``fun(t, y)`` of ``z, zdot[, w]``) its compiled twin,
    where numba is enabled and the law has a twin; else nothing."""
    if not numba_enabled():
        return
    extra: tuple[float, ...]
    if isinstance(law, Fractional) and law.memory_order is not None:
        twin, extra = memory_rhs, (law.stiffness_factor, mass, gravity)
    elif type(law) is LinearSpringDashpot:
        twin, extra = linear_rhs, (law.k, law.c, mass, gravity)
    else:
        return
    setattr(fun, COMPILED_TWIN, (twin.compiled(), np.array(extra, dtype=float)))
