"""Event functions in the ``scipy.integrate.solve_ivp`` style: detection and location.

An event is a callable ``g(t, y)`` with optional attributes ``terminal`` (bool, or the count
of occurrences after which to stop) and ``direction`` (> 0: only upward zero crossings,
< 0: only downward, 0: both).

One specification for every face (:func:`normalize_events`, :class:`EventSet`):
:func:`fode.solve` and :class:`fode.CaputoStepper` both take ``events`` as

* a scalar function or a list of them, each with its ``terminal``/``direction`` attributes, or
* one function returning an array of ``k`` values (``k`` events), whose ``direction`` (and
  ``terminal``) attributes are a scalar or one per value; the stepper also takes the
  directions as its ``direction=`` argument.

The stepper ends its step at the earliest root of any event (its caller acts there), so it
reads ``direction`` but not ``terminal``; :meth:`fode.CaputoStepper.advance` stops at every
event.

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
  is recomputed by the scheme with the exact shortened step, never interpolated, to the one
  tolerance :data:`LOCATE_TOL`.

This module is the one event core: :func:`find_crossings` detects, :func:`locate_in_step`
locates (every root in time order for a driver that records them, or the earliest root just
past its crossing for the stepper) and :func:`record_events` applies the terminal rule. The
faces only say how a step is re-taken shorter.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from .arguments import real_array, real_number

__all__ = [
    "EventSpec",
    "EventSet",
    "LOCATE_TOL",
    "normalize_events",
    "prepare_events",
    "find_crossings",
    "locate_root",
    "locate_in_step",
    "record_events",
]


class EventSpec:
    """One event function with its terminal count and direction, as the solvers use it.

    Parameters
    ----------
    fun : callable
        ``g(t, y)`` returning a real number (or an array of one element). Its optional
        attributes ``terminal`` (bool, or a positive integer: the count of occurrences after
        which the run stops) and ``direction`` (> 0: upward crossings only, < 0: downward
        only, 0: both) are read here, once.
    index : int
        Its position in the ``events`` list (named in error messages).

    Attributes
    ----------
    max_count : int or None
        Occurrences after which to stop; ``None`` for a non-terminal event.
    direction : float
        The sign of ``fun.direction``: -1.0, 0.0 or 1.0.
    count : int
        Occurrences found so far (the solver increments it).
    label : str
        ``"events[index] (name)"``, for messages.

    Raises
    ------
    ValueError
        If ``fun`` is not callable, ``terminal`` is neither a bool nor a positive integer, or
        ``direction`` is not finite.

    Examples
    --------
    >>> from fode.solvers.events import EventSpec
    >>> def hit(t, y):
    ...     return y[0] - 0.5
    >>> hit.terminal, hit.direction = 2, -3.0
    >>> spec = EventSpec(hit, 0)
    >>> spec.label, spec.max_count, float(spec.direction)
    ('events[0] (hit)', 2, -1.0)
    >>> spec(0.0, [0.75])
    0.25
    """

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
            raise ValueError(
                f"events[{index}].terminal must be a bool or a positive integer, got {terminal!r}"
            )
        direction = real_number(
            getattr(fun, "direction", 0.0), f"events[{index}].direction", "a finite number"
        )
        if not np.isfinite(direction):
            raise ValueError(f"events[{index}].direction must be a finite number, got {direction!r}")
        self.direction = np.sign(direction)
        self.count = 0

    def __call__(self, t: float, y: np.ndarray) -> float:
        return self.value(self.fun(t, y), t)

    def value(self, value, t: float) -> float:
        """The checked real number of a value returned by ``fun`` at ``t``.

        Parameters
        ----------
        value : float or array_like
            What ``fun`` returned: a real scalar, or an array of exactly one element.
        t : float
            The time it was evaluated at (named in error messages).

        Returns
        -------
        float
            The value as a Python float.

        Raises
        ------
        ValueError
            If ``value`` is not real (complex, non-numeric), has several elements, or is NaN.

        Examples
        --------
        >>> import numpy as np
        >>> from fode.solvers.events import EventSpec
        >>> spec = EventSpec(lambda t, y: y[0], 3)
        >>> spec.value(np.array([[2.5]]), 0.0)
        2.5
        >>> spec.value(np.array([1.0, 2.0]), 0.5)
        Traceback (most recent call last):
        ...
        ValueError: events[3] (<lambda>) must return a real number (or an array of one element), got an array of shape (2,) at t = 0.5
        """
        if isinstance(value, float) and value == value:  # the common case (not NaN), no array round trip
            return value
        return _as_event_value(value, self.label, t)


def _as_event_value(value, label: str, t: float) -> float:
    """The real number an event function returned: a scalar, or any array that squeezes to one
    element (``y - 0.5`` on a 1-component ``y``, the common ``solve_ivp`` idiom). Anything else
    (several elements, a non-numeric or complex value, NaN) is a ``ValueError`` naming the event."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise ValueError(
            f"{label} must return a real number, got {value!r} of type {type(value).__name__} at t = {t:g}"
        )
    if arr.size != 1:
        raise ValueError(
            f"{label} must return a real number (or an array of one element), "
            f"got an array of shape {arr.shape} at t = {t:g}"
        )
    out = float(arr.reshape(()))
    if math.isnan(out):
        raise ValueError(f"{label} returned NaN at t = {t:g}")
    return out


def prepare_events(events) -> list[EventSpec]:
    """The :class:`EventSpec` of each event function, in order.

    Parameters
    ----------
    events : callable, sequence of callables, or None
        The ``events`` argument of a solver: one function ``g(t, y)``, a list of them, or
        ``None`` for none.

    Returns
    -------
    list of EventSpec
        One per function (empty for ``None``).

    Raises
    ------
    ValueError
        As :class:`EventSpec`, for the first invalid function.

    Examples
    --------
    >>> from fode.solvers.events import prepare_events
    >>> prepare_events(None)
    []
    >>> [s.label for s in prepare_events([lambda t, y: t - 1.0, abs])]
    ['events[0] (<lambda>)', 'events[1] (abs)']
    """
    if events is None:
        return []
    if callable(events):
        events = [events]
    return [EventSpec(g, i) for i, g in enumerate(events)]


#: event values or directions, one per event: a list (the hot loops build lists) or an array
Values = Sequence[float] | np.ndarray


def _allowed(direction: float, going_up: bool) -> bool:
    return direction == 0 or (direction > 0 and going_up) or (direction < 0 and not going_up)


def find_crossings(
    directions: Values, g_old: Values, g_new: Values, first_step: bool
) -> list[tuple[int, str]]:
    """Events with a root in the step ``(t_old, t_new]``, by the rules of the module docstring.

    The one detector of every face (:func:`fode.solve`'s uniform and adaptive loops and
    :class:`fode.CaputoStepper`).

    Parameters
    ----------
    directions : sequence of float
        One direction per event (> 0 upward, < 0 downward, 0 both).
    g_old, g_new : sequence of float
        The event values at the step's start and end, one per event.
    first_step : bool
        Whether this is the run's first step (a zero at ``t0`` then counts as a root when
        ``g`` leaves zero in an allowed direction).

    Returns
    -------
    list of tuple (int, str)
        ``(index, kind)`` per event with a root: kind ``"start"`` (a root at ``t_old``, first
        step only), ``"end"`` (a root at ``t_new``) or ``"inside"`` (a sign change).

    Examples
    --------
    Event 0 crosses upward, event 1 downward (but counts only upward crossings), event 2
    ends the step at zero coming from below:

    >>> from fode.solvers.events import find_crossings
    >>> find_crossings([0, 1, 0], [-1.0, 1.0, -2.0], [1.0, -1.0, 0.0], False)
    [(0, 'inside'), (2, 'end')]

    A zero at the first node counts when ``g`` leaves it (first step only):

    >>> find_crossings([0], [0.0], [0.5], True)
    [(0, 'start')]
    >>> find_crossings([0], [0.0], [0.5], False)
    []
    """
    out = []
    for i, d in enumerate(directions):
        a, b = g_old[i], g_new[i]
        if a == 0.0:
            if first_step and b != 0.0 and _allowed(d, b > 0):
                out.append((i, "start"))
            continue
        if b == 0.0:
            if _allowed(d, a < 0):
                out.append((i, "end"))
        elif (a < 0) != (b < 0) and _allowed(d, b > 0):
            out.append((i, "inside"))
    return out


#: the one location tolerance of every face: a root's offset ``s`` in a step of length ``h``
#: from ``t_old`` is located to ``LOCATE_TOL * max(h, |t_old|)`` (absolute, about the
#: resolution of the time itself) plus ``LOCATE_TOL * s`` (relative), by Brent's method
LOCATE_TOL = 4 * np.finfo(float).eps


def locate_root(
    g_of_s: Callable[[float], float], length: float, g_start: float, g_end: float, t_scale: float = 0.0
) -> float:
    r"""Offset ``s`` in ``[0, length]`` with ``g_of_s(s) = 0`` (Brent's method).

    The tolerance is near machine precision: ``LOCATE_TOL * max(length, |t_scale|)`` in ``s``
    and ``LOCATE_TOL`` relative (:data:`LOCATE_TOL`), at most 200 iterations.

    Parameters
    ----------
    g_of_s : callable
        ``s -> g(t_old + s, y(t_old + s))``, the event on the re-taken step.
    length : float
        The step length; the root is searched in ``[0, length]``.
    g_start, g_end : float
        ``g_of_s(0)`` and ``g_of_s(length)``, of opposite signs or one of them zero (a zero
        end is returned without iterating).
    t_scale : float
        The step's start time ``t_old`` (a time is resolved to about ``eps |t|``, no finer).

    Returns
    -------
    float
        The root's offset ``s``.

    Raises
    ------
    ValueError
        From :func:`scipy.optimize.brentq` if ``g_start`` and ``g_end`` are nonzero with the
        same sign.

    Examples
    --------
    The root of :math:`s^2 - 2` in ``[0, 2]`` is :math:`\sqrt 2`:

    >>> import math
    >>> from fode.solvers.events import locate_root
    >>> s = locate_root(lambda s: s * s - 2.0, 2.0, -2.0, 2.0)
    >>> abs(s - math.sqrt(2.0)) < 1e-15
    True
    >>> locate_root(lambda s: s - 1.0, 1.0, -1.0, 0.0)
    1.0
    """
    if g_start == 0.0:
        return 0.0
    if g_end == 0.0:
        return length
    return brentq(
        g_of_s,
        0.0,
        length,
        xtol=LOCATE_TOL * max(length, abs(t_scale)),
        rtol=LOCATE_TOL,
        maxiter=200,
    )


def _has_crossed(g_start: float, v: float) -> bool:
    """Whether ``g`` has reached zero or changed sign from ``g_start`` (nonzero) at value ``v``."""
    return (g_start < 0 and v >= 0) or (g_start > 0 and v <= 0)


def _along_step(g_at: Callable[[float, int], float], g_old: Values, i: int) -> Callable[[float], float]:
    """Event ``i`` as a function of the offset ``s`` into the step (for :func:`locate_root`):
    ``g_at(s, i)`` on the re-taken step, its known value ``g_old[i]`` at the start."""

    def g_of_s(s: float) -> float:
        return g_old[i] if s <= 0.0 else g_at(s, i)

    return g_of_s


def locate_in_step(
    hits: Sequence[tuple[int, str]],
    g_old: Values,
    g_at: Callable[[float, int], float],
    h: float,
    t_old: float,
    *,
    cut: bool = False,
) -> list[tuple[float, int]]:
    """The roots of the events ``hits`` (from :func:`find_crossings`) in the step ``(t_old, t_old + h]``.

    The one locator of every face. ``g_at(s, i)`` is event ``i`` at ``t_old + s`` on the step
    re-taken with the shorter length ``s`` (``0 < s <= h``; the scheme recomputes the state
    there, nothing is interpolated); roots are located by :func:`locate_root`.

    Parameters
    ----------
    hits : sequence of (int, str)
        The events with a root in the step and its kind (``"start"``, ``"end"``, ``"inside"``).
    g_old : sequence of float
        The event values at ``t_old``.
    g_at : callable
        ``(s, i) -> float``, as above.
    h : float
        The step's length.
    t_old : float
        The step's start.
    cut : bool
        ``False`` (a driver that records every root and stops at a terminal one): every
        root, in time order. ``True`` (the stepper, which ends its step at the earliest root so
        that its caller acts there): the earliest root only, moved right until the event has
        changed sign (or is zero) there, with every event that has crossed by then.

    Returns
    -------
    list of (float, int)
        ``(s, i)``: offset of the root and index of the event, sorted by ``s``.

    Examples
    --------
    Two events on the step ``(0, 1]`` of ``y = t``: ``y - 0.25`` and ``y - 0.75``:

    >>> from fode.solvers.events import locate_in_step
    >>> levels = [0.25, 0.75]
    >>> g_at = lambda s, i: s - levels[i]
    >>> [(round(s, 12), i) for s, i in locate_in_step([(1, "inside"), (0, "inside")], [-0.25, -0.75], g_at, 1.0, 0.0)]
    [(0.25, 0), (0.75, 1)]
    >>> [(round(s, 12), i) for s, i in locate_in_step([(0, "inside"), (1, "inside")], [-0.25, -0.75], g_at, 1.0, 0.0, cut=True)]
    [(0.25, 0)]
    """
    if cut:
        return _earliest_root(hits, g_old, g_at, h, t_old)
    located = []
    for i, kind in hits:
        if kind == "start":
            located.append((0.0, i))
            continue
        if kind == "end":
            located.append((h, i))
            continue
        g_end = g_at(h, i)
        if not _has_crossed(g_old[i], g_end):  # rounding moved the crossing to the end
            located.append((h, i))
            continue
        located.append((locate_root(_along_step(g_at, g_old, i), h, g_old[i], g_end, t_old), i))
    located.sort(key=lambda item: item[0])
    return located


def _earliest_root(
    hits: Sequence[tuple[int, str]],
    g_old: Values,
    g_at: Callable[[float, int], float],
    h: float,
    t_old: float,
) -> list[tuple[float, int]]:
    """``cut=True`` of :func:`locate_in_step`: the earliest root, just past its crossing."""
    cand = [i for i, kind in hits if kind != "start"]
    if not cand:
        return []
    s_hi = h  # the earliest known point where some candidate has crossed
    # the candidates by the linear-interpolation estimate of their root, earliest first
    g_end = {i: g_at(h, i) for i in cand}
    cand.sort(key=lambda i: g_old[i] / (g_old[i] - g_end[i]) if g_old[i] != g_end[i] else 1.0)
    for i in cand:
        gi_hi = g_end[i] if s_hi == h else g_at(s_hi, i)
        if not _has_crossed(g_old[i], gi_hi):
            continue  # its root lies after s_hi
        if gi_hi == 0.0:
            s_root = s_hi
        else:
            s_root = locate_root(_along_step(g_at, g_old, i), s_hi, g_old[i], gi_hi, max(h, abs(t_old)))
            # end just past the root: move right until the sign has changed
            step_right = LOCATE_TOL * max(h, abs(t_old))
            while s_root < s_hi:
                if _has_crossed(g_old[i], g_at(s_root, i)):
                    break
                s_root = min(s_hi, s_root + step_right)
                step_right *= 2
        s_hi = s_root
    return [(s_hi, i) for i in sorted(cand) if _has_crossed(g_old[i], g_at(s_hi, i))]


def record_events(
    located: Sequence[tuple[float, int]],
    specs: Sequence[EventSpec],
    at: Callable[[float], tuple[float, np.ndarray]],
    t_events: list[list[float]],
    y_events: list[list[np.ndarray]],
) -> tuple[float, float, np.ndarray] | None:
    """Record the located roots in time order and count them; stop at the first terminal one.

    The one terminal rule of the drivers that record events (:func:`fode.solve`, uniform and
    adaptive): an event with ``terminal = k`` stops the run at its ``k``-th root.

    Parameters
    ----------
    located : sequence of (float, int)
        ``(s, i)`` sorted by ``s`` (:func:`locate_in_step`).
    specs : sequence of EventSpec
        The events (their ``count`` is incremented).
    at : callable
        ``s -> (t, y)``: the time and state of the root at offset ``s``.
    t_events, y_events : list of lists
        Per event, the times and states recorded so far (appended to).

    Returns
    -------
    (float, float, ndarray) or None
        ``(s, t, y)`` of the terminal root that stops the run, else ``None``.
    """
    for s, i in located:
        T, y_at = at(s)
        spec = specs[i]
        t_events[i].append(T)
        y_events[i].append(np.array(y_at, dtype=float))
        spec.count += 1
        if spec.max_count is not None and spec.count >= spec.max_count:
            return s, T, y_at
    return None


# ------------------------------------------------------------ one event specification ---
class EventSet:
    """Any event specification of fode, in the two forms the drivers use.

    An event specification is either

    * a callable ``g(t, y)`` or a list of them, each returning one real number, with optional
      ``terminal``/``direction`` attributes (the ``scipy.integrate.solve_ivp`` form), or
    * one callable ``g(t, y)`` returning an array of ``k`` values (``k`` events), with
      ``direction`` (and ``terminal``) given as attributes of ``g`` (a scalar or one per
      value) or, for the stepper, as its ``direction=`` argument.

    :func:`fode.solve` reads it as a list of scalar functions (:meth:`scalar_functions`); the
    :class:`fode.CaputoStepper` as one vector function with one direction per value
    (:meth:`vector_function`). Build it with :func:`normalize_events`.
    """

    def __init__(self, functions: list[Callable] | None, vector: Callable | None, direction) -> None:
        self._functions = functions
        self._vector = vector
        self._direction = direction

    def vector_function(self) -> tuple[Callable, np.ndarray | float]:
        """``(G, direction)``: ``G(t, y)`` returns every event's value (a 1-D array) and
        ``direction`` is a scalar or one sign per value (> 0 upward, < 0 downward, 0 both)."""
        if self._vector is not None:
            return self._vector, self._direction
        assert self._functions is not None
        specs = [EventSpec(g, i) for i, g in enumerate(self._functions)]

        def G(t, y):
            return np.array([spec(t, y) for spec in specs])

        return G, np.array([spec.direction for spec in specs])

    def scalar_functions(self, t0: float, y0: np.ndarray) -> list[Callable]:
        """The events as a list of scalar functions with ``terminal``/``direction`` attributes;
        a vector function is evaluated once at ``(t0, y0)`` to count its values and split into
        one function per value (they share each evaluation)."""
        if self._functions is not None:
            return self._functions
        g = self._vector
        assert g is not None
        try:
            k = np.atleast_1d(np.asarray(g(t0, np.array(y0, dtype=float)), dtype=float)).size
        except (TypeError, ValueError):  # not real numbers: EventSpec names the problem
            return [g]
        name = getattr(g, "__name__", type(g).__name__)
        if k == 1 and (self._direction is None or self._direction is getattr(g, "direction", None)):
            return [g]  # one scalar event: it carries its own attributes
        d = np.broadcast_to(
            np.asarray(0.0 if self._direction is None else self._direction, dtype=float), (k,)
        )
        term = np.broadcast_to(np.asarray(getattr(g, "terminal", False), dtype=object), (k,))
        cache: dict = {}

        def values(t, y):
            key = (t, y.tobytes())
            if cache.get("key") != key:
                v = np.atleast_1d(np.asarray(g(t, y), dtype=float))
                if v.shape != (k,):
                    raise ValueError(
                        f"events {name}(t, y) must return {k} values, got shape {v.shape} at t = {t:g}"
                    )
                cache["key"], cache["v"] = key, v
            return cache["v"]

        out = []
        for i in range(k):

            def gi(t, y, i=i):
                return float(values(t, y)[i])

            gi.__name__ = f"{name}[{i}]"
            gi.terminal = term[i].item() if hasattr(term[i], "item") else term[i]  # type: ignore[attr-defined]
            gi.direction = float(d[i])  # type: ignore[attr-defined]
            out.append(gi)
        return out


def normalize_events(events, direction=None) -> EventSet | None:
    """The :class:`EventSet` of an event specification (``None`` for none).

    Parameters
    ----------
    events : callable, list of callables, or None
        Scalar functions with ``terminal``/``direction`` attributes, or one function returning
        an array of values (see :class:`EventSet`).
    direction : float or array_like, optional
        The directions of a single (vector) function, instead of its ``direction`` attribute;
        not with a list (each function there carries its own).

    Raises
    ------
    ValueError
        If ``events`` is neither a callable nor a list of callables (naming the first bad
        entry), or ``direction`` is given with a list or is not finite.

    Examples
    --------
    >>> import numpy as np
    >>> from fode.solvers.events import normalize_events
    >>> def low(t, y): return y[0] - 0.5
    >>> low.direction = -1
    >>> G, d = normalize_events([low, lambda t, y: t - 2.0]).vector_function()
    >>> G(0.0, np.array([1.0])).tolist(), d.tolist()
    ([0.5, -2.0], [-1.0, 0.0])
    >>> gs = normalize_events(lambda t, y: y - 0.5, direction=[1, -1]).scalar_functions(0.0, np.array([1.0, 0.0]))
    >>> [(g.__name__, g.direction, g(0.0, np.array([1.0, 0.0]))) for g in gs]
    [('<lambda>[0]', 1.0, 0.5), ('<lambda>[1]', -1.0, -0.5)]
    """
    if events is None:
        return None
    if direction is not None:
        d = real_array(direction, "direction", "a finite number or a 1-D array of them")
        if not np.all(np.isfinite(d)) or d.ndim > 1:
            raise ValueError(f"direction must be a finite number or a 1-D array of them, got {direction!r}")
    if callable(events):
        if direction is None:
            direction = getattr(events, "direction", None)
        return EventSet(None, events, direction)
    try:
        functions = list(events)
    except TypeError:
        raise ValueError(
            f"events must be a callable g(t, y) or a list of them, got {type(events).__name__}"
        ) from None
    if direction is not None:
        raise ValueError(
            "direction= is for one vector event function; a list of event functions carries "
            "each function's direction as its attribute"
        )
    for i, g in enumerate(functions):
        if not callable(g):
            raise ValueError(f"events[{i}] must be a callable g(t, y)")
    return EventSet(functions, None, None)
