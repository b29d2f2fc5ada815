"""The uniform loop of :func:`fode.solve`: a scheme stepped over the grid ``t_k = t0 + k h``.

:func:`run_uniform` builds the scheme (:mod:`.schemes`), runs its steps
(:meth:`.schemes.base.UniformScheme.advance`), stops with ``status = -1`` (keeping every step
computed) when the solution turns non-finite, and hands the event handling to the one event
core (:mod:`.events`: detection on the grid values, location over the scheme's re-taken step,
terminal stops). The adaptive loop is :mod:`.adaptive`; :func:`fode.solve` validates the
arguments and picks one of the two.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .arguments import real_number, whole_number
from .events import EventSpec, find_crossings, locate_in_step, prepare_events, record_events
from .problem import _FEW, CaputoProblem, check_fun_output
from .result import FodeResult

if TYPE_CHECKING:  # (imported lazily at run time: the scheme modules are heavy)
    from .schemes.base import UniformScheme

__all__ = ["run_uniform", "grid_times", "first_step_damping", "AccuracyWarning", "MAX_UNIFORM_VALUES"]


class AccuracyWarning(RuntimeWarning):
    """A run finished, but its result is not accurate on the grid it was given (see
    :func:`first_step_damping`); the message says why and what to change."""


def _schemes() -> dict[str, type[UniformScheme]]:
    from .schemes.flmm import FLMMBDF2, FLMMTrapezoid
    from .schemes.pece import PECE
    from .schemes.pi_rect import PIRectangle
    from .schemes.pi_trap import PITrapezoid

    return {
        "pi-rect": PIRectangle,
        "pece": PECE,
        "pi-trap": PITrapezoid,
        "flmm-trap": FLMMTrapezoid,
        "flmm-bdf2": FLMMBDF2,
    }


#: most values ``(N + 1) * n`` of a uniform run's solution array: each scheme keeps a few arrays
#: of this size (8 bytes a value), so beyond it a run fails on memory or runs for hours
MAX_UNIFORM_VALUES = 10**8


def _grid(
    t0: float, t_end: float, h: float | None, n_steps: int | None, n_comp: int = 1
) -> tuple[float, int]:
    if h is not None and n_steps is not None:
        raise ValueError("give either h or n_steps, not both")
    if h is None and n_steps is None:
        n_steps = 1000
    if n_steps is not None:
        n = whole_number(n_steps, "n_steps", "an integer >= 1")
        if n < 1:
            raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
        _check_grid_size(n, "n_steps", n_steps, t0, t_end, n_comp)
        return (t_end - t0) / n, n
    assert h is not None  # (h and n_steps both None gave n_steps = 1000 above)
    h = real_number(h, "h", "a positive finite number")
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"h must be a positive finite number, got {h!r}")
    steps = (t_end - t0) / h * (1 - 1e-12)
    _check_grid_size(steps, "h", h, t0, t_end, n_comp)
    N = max(1, math.ceil(steps))
    return (t_end - t0) / N, N


def _check_grid_size(steps: float, name: str, value: Any, t0: float, t_end: float, n: int) -> None:
    if steps * n > MAX_UNIFORM_VALUES:
        raise ValueError(
            f"{name} = {value!r} gives {steps:.3g} uniform steps on t_span = ({t0:g}, {t_end:g}); "
            f"a uniform run holds at most {MAX_UNIFORM_VALUES:.0e} values (steps x components) in "
            "memory: give a larger h (fewer n_steps), or tolerances for an adaptive run"
        )


def grid_times(t0: float, t_end: float, h: float, N: int) -> np.ndarray:
    """The uniform grid ``t_k = t0 + k h``, ``k = 0..N``, whose last node is exactly ``t_end``
    (``t0 + N h`` can miss it by an ulp, e.g. ``(-0.7, 0.3)`` with ``h = 0.003``)."""
    times = t0 + h * np.arange(N + 1)
    times[-1] = t_end
    return times


_F64 = np.dtype(float)


def start_value(
    prob: CaputoProblem, method: str, specs: Sequence[EventSpec] | None, **fields: Any
) -> tuple[np.ndarray, FodeResult | None]:
    """``f(t0, y0)`` (its shape checked) and, when it is not finite, the result of a run that
    stops there: status -1, the initial state only, empty event records (one per event of
    ``specs``), ``fields`` (``h``) added; ``None`` otherwise. The uniform and the adaptive loop
    start with it."""
    t0, n = prob.t0, prob.n
    f0 = prob.fun(t0, prob.y0[0].copy())
    if not (f0.__class__ is np.ndarray and f0.shape == (n,) and f0.dtype == _F64):
        f0 = check_fun_output(f0, n, t0)  # (a value of fode.solve's checked fun passes as it is)
    if all(map(math.isfinite, f0.tolist())) if n <= _FEW else np.all(np.isfinite(f0)):
        return f0, None
    failed = FodeResult(
        t=np.array([t0]),
        y=prob.y0[0][:, None].copy(),
        status=-1,
        message=f"fun(t0, y0) is not finite at t = {t0:g}",
        nfev=1,
        method=method,
        alpha=prob.alpha,
        t_events=[np.empty(0) for _ in specs] if specs else None,
        y_events=[np.empty((0, n)) for _ in specs] if specs else None,
        **fields,
    )
    return f0, failed


def run_uniform(
    prob: CaputoProblem,
    method: str,
    h: float | None,
    n_steps: int | None,
    block: int | None,
    events: Callable[..., Any] | Sequence[Callable[..., Any]] | None,
    options: dict[str, Any],
) -> FodeResult:
    """A uniform run of ``method`` on the validated problem ``prob`` (the arguments as
    :func:`fode.solve` takes them, already checked there)."""
    h, N = _grid(prob.t0, prob.t_end, h, n_steps, prob.n)
    specs = prepare_events(events)

    t0 = prob.t0
    n = prob.n
    f0, failed = start_value(prob, method, specs, h=h)
    scheme = _schemes()[method](prob, h, N, block=64 if block is None else block, **options)
    scheme.stats.nfev += 1
    if failed is not None:
        return failed
    scheme.start(f0)

    Y = np.empty((N + 1, n))
    Y[0] = prob.y0[0]
    times = grid_times(t0, prob.t_end, h, N)
    with np.errstate(over="ignore", invalid="ignore"):
        if specs:
            last, status, message, stop, t_events, y_events = _march_with_events(scheme, specs, Y, times)
        else:
            (last, status, message), stop, t_events, y_events = (
                scheme.advance(1, N + 1, Y, times),
                None,
                [],
                [],
            )

    if status >= 0 and last >= 1 and scheme.explicit:
        warning = _small_order_warning(scheme, Y, times, N)
        if warning:
            message = f"{message} Warning: {warning}"
            warnings.warn(warning, AccuracyWarning, stacklevel=2)
    t_grid = times[: last + 1]
    y_out = Y[: last + 1]
    if stop is not None and stop[0] > t_grid[-1]:  # (a terminal event at t_old ends on the grid)
        t_grid = np.append(t_grid, stop[0])
        y_out = np.vstack([y_out, stop[1]])
    return FodeResult(
        t=t_grid,
        y=np.ascontiguousarray(y_out.T),
        status=status,
        message=message,
        nfev=scheme.stats.nfev,
        njev=scheme.stats.njev,
        nsteps=int(len(t_grid) - 1),
        t_events=[np.array(v) for v in t_events] if specs else None,
        y_events=[np.array(v).reshape(-1, n) for v in y_events] if specs else None,
        method=method,
        h=h,
        alpha=prob.alpha,
    )


_Stop = tuple[float, np.ndarray]  # (t, y) of a terminal event


def _march_with_events(
    scheme: UniformScheme, specs: list[EventSpec], Y: np.ndarray, times: np.ndarray
) -> tuple[int, int, str, _Stop | None, list[list[float]], list[list[np.ndarray]]]:
    """The step loop when events are watched: after each step the event functions are evaluated
    on the new grid value (the scheme stops at a non-finite value before they see it), and a
    sign change is located by :func:`_handle_events`.

    Returns ``(last, status, message, stop, t_events, y_events)``: the last grid index kept,
    the status and message, ``(t, y)`` of a terminal event (or ``None``), and the located events.
    """
    N = len(times) - 1
    t_events: list[list[float]] = [[] for _ in specs]
    y_events: list[list[np.ndarray]] = [[] for _ in specs]
    g_old = [g(float(times[0]), Y[0]) for g in specs]
    stop: _Stop | None = None

    funs = [(g.fun, g) for g in specs]
    directions = [g.direction for g in specs]

    def monitor(k: int, t: float) -> bool:
        nonlocal g_old, stop
        y = Y[k]
        g_new = []
        for fun, spec in funs:  # (EventSpec.__call__ inlined: this runs after every step)
            v = fun(t, y)
            g_new.append(v if isinstance(v, float) and v == v else spec.value(v, t))
        for a, b in zip(g_old, g_new, strict=False):  # the common case: no zero and no sign change
            if a == 0.0 or b == 0.0 or (a < 0.0) != (b < 0.0):
                break
        else:
            g_old = g_new
            return False
        hits = find_crossings(directions, g_old, g_new, first_step=(k == 1))
        if hits:
            stop = _handle_events(
                scheme,
                specs,
                hits,
                k,
                float(times[k - 1]),
                float(times[k] - times[k - 1]),
                Y[k - 1],
                y.copy(),
                g_old,
                t_events,
                y_events,
            )
            if stop is not None:
                return True
        g_old = g_new
        return False

    # (advance calls monitor(n, t_n), as its docstring says; its annotation in schemes/base.py,
    # Callable[[int], bool], drops the time argument)
    last, status, message = scheme.advance(1, N + 1, Y, times, monitor)  # type: ignore[arg-type]
    if status == 1:
        last, message = last - 1, "A termination event occurred."
    return last, status, message, stop, t_events, y_events


def _handle_events(
    scheme: UniformScheme,
    specs: list[EventSpec],
    hits: list[tuple[int, str]],
    k: int,
    t_old: float,
    h: float,
    y_old: np.ndarray,
    y_new: np.ndarray,
    g_old: list[float],
    t_events: list[list[float]],
    y_events: list[list[np.ndarray]],
) -> _Stop | None:
    """Locate the roots of this step; record them in time order; return the terminal stop or None."""
    # The state at ``t_old + s`` is the scheme's step of length ``s`` (the weights of that exact
    # step), made continuous with the grid at both ends. PECE (whose stored f values are the
    # final evaluations, not those its corrector used) and the FLMM (re-taken with product-
    # integration weights) leave defects of the scheme's order, ``d0 = y_old - retake(0+)`` and
    # ``d1 = y_new - retake(h)`` (zero for PECE and the PI rules), blended out linearly:
    # ``y(s) = retake(s) + (1 - s/h) d0 + (s/h) d1``. So y(0) = y_old, y(h) = y_new, and a
    # located root is a root of the solution the grid carries.
    scheme.sync()
    d0 = y_old - scheme.retake(k, t_old, y_old)
    d1 = y_new - scheme.retake(k, t_old + h, y_old)

    def state(s: float) -> np.ndarray:
        theta = s / h
        return scheme.retake(k, t_old + s, y_old) + (1.0 - theta) * d0 + theta * d1

    def g_at(s: float, i: int) -> float:
        return specs[i](t_old + s, state(s))

    def at(s: float) -> tuple[float, np.ndarray]:
        if s <= 0.0:
            return t_old, y_old.copy()
        return t_old + s, (state(s) if s < h else y_new)

    located = locate_in_step(hits, g_old, g_at, h, t_old)
    found = record_events(located, specs, at, t_events, y_events)
    return None if found is None else (found[1], found[2])


#: an explicit run warns when the first step's error is damped by less than this over the grid
DAMPING_LIMIT = 1e-3


def first_step_damping(scheme: UniformScheme, Y: np.ndarray, times: np.ndarray) -> tuple[float, float] | None:
    r"""``(A, A^(N-1))``: how much an explicit scheme damps an error of its first step per step
    and over the grid (``N`` steps); ``None`` outside the regime where this describes the
    scheme (below).

    The product-integration weights at ``t_N`` total ``N^a h^a / Gamma(1 + a)``, of which the
    last interval carries ``b_0 = h^a / Gamma(1 + a)``: the memory (all other intervals) is
    ``N^a - 1`` times the last interval. Where ``N^a - 1 < 1`` (``N < 2^(1/a)``: every grid of
    a small order, e.g. ``N < 10^3010`` at ``a = 1e-4``) the memory is weak and the explicit
    schemes are close to the maps ``y_n = T(t_n) + b_0 f(y_{n-1})`` (``pi-rect``) and
    ``y_n = T(t_n) + c_0 f(T + b_0 f(y_{n-1}))`` (``pece``, ``c_0 = h^a / Gamma(2 + a)``),
    which multiply a perturbation by ``A = b_0 L`` or ``A = b_0 L (c_0 L)^m`` per step, ``L``
    the secant norm of ``fun`` (the growth test's ``A``, :meth:`.schemes.base.UniformScheme.advance`).
    For a small order ``b_0`` is close to 1 for every practical step (the kernel
    ``(t - s)^(a-1) / Gamma(a)`` is nearly non-integrable: the fraction ``N^-a`` of its mass
    lies on the last step; ``h^a <= 1/2`` needs ``h <= 2^(-1/a)``). The first step cannot
    resolve the solution's initial layer (for ``D^a y = -y`` it is ``~ e^(-1/a)`` wide: ``y``
    falls from 1 to about 1/2 inside it) and makes an error of the size of the solution's
    change, which survives to ``t_N`` as ``~ A^(N-1)`` of itself (``D^1e-4 y = -y``, 200 steps:
    ``pece`` ``A^(N-1) = 0.81``, error 0.40; ``pi-rect`` 0.91 and 0.45). ``L`` is taken from
    the first step: the secant between ``y_0`` and ``y_1`` (``pi-rect``) or between the
    predictor and ``y_1`` (``pece``).
    """
    from .schemes.pece import PECE

    N = len(times) - 1
    if not float(N) ** float(np.max(scheme.alpha)) - 1.0 < 1.0:  # strong memory: not this model
        return None
    b0 = scheme._b0()
    if isinstance(scheme, PECE):
        if scheme.first_secant is None:
            return None
        L = scheme.first_secant[1]
        A = b0 * L * (float(np.max(scheme.c0)) * L) ** scheme.mu
    else:
        _, L = scheme._secant(Y[1] - Y[0], scheme.F[1] - scheme.F[0])
        A = b0 * L
    with np.errstate(over="ignore", under="ignore"):
        return A, float(np.float64(A) ** (N - 1))


def _small_order_warning(scheme: UniformScheme, Y: np.ndarray, times: np.ndarray, N: int) -> str:
    """The warning of an explicit run whose first-step error survives (:func:`first_step_damping`),
    or ``""``."""
    found = first_step_damping(scheme, Y, times)
    if found is None or not found[1] > DAMPING_LIMIT:
        return ""
    A, damping = found
    a = float(np.min(scheme.alpha))
    why = (
        f" (with alpha = {a:g}, h^alpha is close to 1 for every practical step: the kernel "
        f"(t-s)^(alpha-1) is nearly non-integrable)"
        if a < 0.1
        else ""
    )
    return (
        f"{scheme.name} is not accurate on this grid: its first step's error is damped only by a "
        f"factor A = {A:.4g} per step, A^(N-1) = {damping:.3g} over the {N} steps (above "
        f"{DAMPING_LIMIT:g}); the weight h^alpha/Gamma(1+alpha) = {scheme._b0():.4g} of the last "
        f"interval is not small{why}; use the implicit method 'pi-trap' or 'flmm-trap', or more steps"
    )
