"""``CaputoStepper``: a multi-order Caputo system stepped on a non-uniform grid.

Each component ``i`` has its own order ``a_i`` in ``(0, 1]`` and its own lower terminal
``tau_i`` (the time it was added):

    y_i(t) = y_i(tau_i) + 1/Gamma(a_i) int_{tau_i}^t (t-s)^(a_i-1) f_i(s, y(s)) ds.

Orders in ``(1, 2]`` are reduced exactly, as in :mod:`.adaptive`: ``D^a y = D^(a-1) (y')``, so
such a component is stepped as ``y' = v`` (order 1) and ``D^(a-1) v = f`` (order ``a - 1``,
``v(tau) = y'(tau)``, given as the second row of ``y0`` or as ``dy0`` of
:meth:`CaputoStepper.add_components`). The derivative components are internal: ``y``,
``alpha``, ``fun``, events, ``atol`` and component indices are those of the components given
(``dy`` shows the derivatives); a :class:`StepAttempt` holds the internal state.

This is what contact mechanics needs: a fractional contact's memory starts at its own onset,
not at ``t0``, and contacts come and go while the others keep their memory. Components are
added and removed between steps; a step may be any length, and a step that crosses a root of an
event function is re-taken with the exact shortened length (the product-integration weights of
that step are recomputed, nothing is interpolated).

Scheme (a predictor-corrector of fractional Adams-Bashforth-Moulton type, one correction):
``f`` is piecewise linear through the grid values; the predictor takes ``f`` constant (``f_n``)
on the new interval, the corrector linear through ``f_n`` and ``f(T, y^P)``:

    y^P = K + (c_L + c_R) f_n,    y^C = K + c_L f_n + c_R f(T, y^P),

with ``K`` the known part (initial value and all past intervals) and ``c_L``, ``c_R`` the
kernel's moments against the two hat functions of ``[t_n, T]``; order-1 components reduce to
Heun's method (``K = y_n``, ``c_L = c_R = h/2``). The history is kept by
:class:`.history.memory.CaputoMemory`: recent intervals exactly, older ones compressed by a sum of
exponentials (``history="soe"``, relative kernel error ``soe_tol``, cost per step independent of
the memory length) or every interval summed directly (``history="direct"``, ``O(n)`` per step).

Other schemes (``method``, :data:`STEPPER_METHODS`), on the same history and with the same
``K``, ``c_L``, ``c_R``:

* ``pi-trap``: the implicit product trapezoid rule ``y = K + c_L f_n + c_R f(T, y)``, solved by
  simplified Newton (:func:`.newton.solve_implicit_stage`, from the predictor ``y^P``;
  options ``jac`` and ``newton_tol``); a step whose Newton iteration does not converge counts as
  non-finite (rejected and retried shorter under error control). Its error estimate is the
  interpolation term below (the stage is solved to ``newton_tol``), ``c_R (f(T, y) - f_n)`` on
  the first step after a lower terminal; no stiff filter is applied.
* ``pi-rect``: the explicit product rectangle rule, ``f`` constant (its left value) on every
  interval: ``y = K + c_P f_n`` with the past stored piecewise constant (each node is a jump of
  the stored ``f``); estimate ``c_R (f(T, y) - f_n)``, the trapezoid's difference, ``~ h^(1+a)``.

On a uniform grid both give the results of :func:`fode.solve` with the same ``method`` (up to
rounding with ``history="direct"``).

Stepping is split into :meth:`CaputoStepper.attempt` (a proposed step with a local error
estimate, nothing committed) and :meth:`CaputoStepper.accept`; :meth:`CaputoStepper.step` is
an attempt, the event search, and the accept. :meth:`CaputoStepper.advance` steps to a target
time with error control (the estimate below, scaled by ``atol + rtol |y|`` as in solve_ivp, and
the PI controller of :mod:`.control`); after components are added the step is chosen
afresh by trial steps, so a contact onset restarts small steps for its ``(t - tau)^a`` start.
Error control is that of :func:`fode.solve`'s adaptive loop (:mod:`.adaptive`, "Controller"):
the estimate is weighted per unit step, ``((T - tau) / h)^a`` per component from its own lower
terminal ``tau`` (the order-1 component ``y`` of an order ``1 + b`` in (1, 2]: ``S(T - tau) / h``,
:func:`.control.start_layer_law` over the span ``t_limit - tau``, ``t_limit`` the target of the
run: equal local error per step on the ``t^b`` start), so that the local
errors the memory carries forward sum to the tolerance (without it, that order-1 component sums
the local errors of every step and the error at ``T`` grows with the step count); the
controller's power of ``h`` is that of the weighted estimate (2; 1 for pi-rect). Unlike
:mod:`.adaptive`, native order-1 components (order 1 or 2 as given, a scene's positions and
velocities) keep per-step control (weight 1; a system of only those: power 3, pi-rect 2): the
per-unit-step weight on them costs ``tol^(-1/2)`` steps instead of ``tol^(-1/3)`` (a two-bead
fractional column scene took 14x the steps at ``rtol = 1e-7``). Where some component is
fractional, an error-controlled ``pece`` step repeats its corrector while the next correction would still move ``y`` by more than a tenth of the
(weighted) tolerance (at most 8 in all), so the corrector's defect does not set the steps.
The stiff filters of :mod:`.adaptive` (pi-trap's ``J`` filter, scalar pece's secant filter) are
not applied: on a damped mode the stepper holds the per-unit-step budget, so it takes more
steps there than :func:`fode.solve` and ends further below the tolerance.

Local error estimate (``StepAttempt.error``). Write ``I_h[g]`` for the kernel integral of ``g``
over the new interval ``[t_n, T]``, ``h = T - t_n``, ``h' = t_n - t_(n-1)``. With the past taken as
it is stored, the predictor's local error is ``d^P = I_h[f - f_n]`` and the corrector's

    d^C = I_h[f - f_lin] + c_R (f(T, y^P) - f(T, y)),

an interpolation term plus the corrector's defect (one correction only).

* **Where the previous interval is known** (the usual step) the estimate is that of the
  corrector, as in :mod:`.adaptive`'s PECE: the quadratic through ``f_(n-1), f_n, f(T)`` differs
  from the line through the last two by ``f[t_(n-1), t_n, T] (s - t_n)(s - T)``, whose kernel
  integral over the new interval is ``-f[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3)``, and the
  defect is ``c_R (f(T, y^P) - f(T, y^C))`` (``f(T, y^C)`` is the scheme's final evaluation, so
  the estimate costs no call of ``fun``):

      error = f[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3) + c_R (f(T, y^P) - f(T, y^C))  ~ y^C - y.

  The divided difference uses the slope of the previous interval as it was stored, so a
  component whose ``f`` jumped at ``t_n`` (a contact released) is still measured on the new
  interval. Its powers: ``h^(2+a)`` for the first term, ``h^(1+2a)`` for the defect
  (``c_R ~ h^a`` times ``d^P ~ h^(1+a)``), so the controller assumes ``h^(1 + 2 a_min)``. For
  order 1 it is Heun's ``h^3 f''/12`` plus the defect. Checked against the true local error
  (``tests/test_stepper_kernel.py``): within 2 % for ``a = 1``; for ``a < 1`` it overstates it
  (2.6x at ``a = 0.3``, 1.2x at ``a = 0.7`` for ``D^a y = -y`` after ``t = 0.5``): the stored past
  is piecewise linear, its kink at ``t_n`` adds a ``(t - t_n)^(1+a)`` part to the local solution
  that the divided difference does not resolve and the defect term covers.
* **The first step after a lower terminal** (``t0``, or a contact onset where the component is
  added; likewise after :meth:`CaputoStepper.set_orders`) has no previous interval: its estimate
  is ``y^C - y^P = c_R (f(T, y^P) - f_n)``, the embedded rectangle rule, for the components
  concerned (the others keep the estimate above). The solution starts like
  ``(t - tau)^a``, so ``f = f_0 + f_1 (s - tau)^b + ...`` with ``b = a`` when ``f`` depends on
  that component (``D^a y = -y``: ``f_1 = 1/Gamma(1+a)``). On ``[tau, tau + h]``,
  ``I_h[(s - tau)^b] = h^(a+b) Gamma(b+1)/Gamma(a+b+1)`` and
  ``I_h[s - tau] h^(b-1) = h^(a+b)/Gamma(a+2)``, so

      d^P     = f_1 h^(a+b) Gamma(b+1)/Gamma(a+b+1),
      d^C     = f_1 h^(a+b) [Gamma(b+1)/Gamma(a+b+1) - 1/Gamma(a+2)] + O(h^(2a+b)),
      y^C-y^P = f_1 h^(a+b) / Gamma(a+2) + O(h^(2a+b)).

  The estimate has the true error's power ``h^(a+b)``, which the first-step search
  (:func:`.control.select_first_step`, start law ``h^(2a)``) uses. It overestimates
  ``d^C`` by ``[1/Gamma(a+2)] / [Gamma(b+1)/Gamma(a+b+1) - 1/Gamma(a+2)]`` (5.8 for
  ``a = b = 0.3``, 7.7 for ``a = b = 0.7``) and is ``Gamma(a+b+1)/(Gamma(b+1) Gamma(a+2))``
  times ``d^P`` (0.85, 0.88).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .control import (
    PIController,
    error_norm,
    estimate_constant,
    first_step_guess,
    min_step,
    select_first_step,
    start_layer_law,
    unit_step_weight,
    validate_tolerances,
)
from .events import find_crossings, locate_in_step, normalize_events
from .history.memory import CaputoMemory
from .newton import NewtonStats
from .problem import validate_orders
from .schemes.interval import PreviousInterval, all_finite, interval_coefficients
from .schemes.pece import pece_error, pece_stage
from .schemes.pi_rect import rectangle_error, rectangle_value
from .schemes.pi_trap import trapezoid_error, trapezoid_stage

__all__ = ["CaputoStepper", "StepAttempt", "StepReport", "STEPPER_METHODS"]

#: the product-integration schemes of the stepper (and so of :func:`fode.scenes.simulate` and a
#: scene file's ``[simulation] method``): one place to read them from
STEPPER_METHODS = ("pece", "pi-trap", "pi-rect")


def _deprecated(old: str, new: str) -> None:
    warnings.warn(
        f"{old} is deprecated and will be removed in the next release; use {new}",
        DeprecationWarning,
        stacklevel=3,
    )


def _deprecated_alias(owner: str, old: str, new: str, doc: str = "") -> property:
    """A read-only attribute ``old`` of class ``owner`` that warns (:func:`_deprecated`) and
    returns the attribute ``new``."""

    def get(self: Any) -> Any:
        _deprecated(f"{owner}.{old}", f"{owner}.{new}")
        return getattr(self, new)

    return property(get, doc=f"Deprecated alias of :attr:`{new}`{doc}.")


@dataclass
class StepReport:
    """What one call of :meth:`CaputoStepper.step`, :meth:`~CaputoStepper.advance` or
    :meth:`~CaputoStepper.adaptive_step` did, in the names of :class:`.result.FodeResult`.

    ``t`` the time reached, ``h`` the time advanced (``t`` minus the time before the call; 0
    when nothing was committed), ``fired`` the indices of the events that stopped it,
    ``status`` (0: the target reached, 1: an event stopped it, -1: failed), ``success``
    (``status >= 0``), ``message``, ``nsteps`` (accepted steps), ``nrejected`` (rejected
    trial steps) and ``nfev`` (evaluations of ``fun``) during the call. ``n_steps`` and
    ``n_rejected`` are deprecated aliases of ``nsteps`` and ``nrejected``.
    """

    t: float
    h: float
    fired: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=int))
    status: int = 0
    message: str = ""
    nsteps: int = 0
    nrejected: int = 0
    nfev: int = 0

    @property
    def success(self) -> bool:
        return self.status >= 0

    n_steps = _deprecated_alias("StepReport", "n_steps", "nsteps")
    n_rejected = _deprecated_alias("StepReport", "n_rejected", "nrejected")


def _vector_events(events, direction):
    """``(G, direction)``: the stepper's form of any event specification (``(None, 0)`` for
    none), by :func:`.events.normalize_events`."""
    if events is None:
        return None, 0
    spec = normalize_events(events, direction)
    assert spec is not None
    G, d = spec.vector_function()
    return G, 0 if d is None else d


class StepAttempt:
    """A proposed step from ``t_start`` to ``t`` (see :meth:`CaputoStepper.attempt`).

    Attributes: ``t_start``, ``t``, ``h``, ``y`` (the corrector ``y^C``), ``f`` (``f(t, y)``),
    ``y_pred`` (the predictor ``y^P``), ``finite`` (``y`` and ``f`` are finite) and ``error``
    (the local error estimate of ``y`` per component, derived in the module docstring: the
    corrector's error where the previous interval is known, ``y^C - y^P`` on the first step
    after a lower terminal or a change of the components).
    """

    __slots__ = ("t_start", "t", "h", "y", "f", "y_pred", "finite", "error", "_owner", "_version", "_weight")

    def __init__(self, t_start, t, h, y, f, y_pred, finite, error, owner, version):
        self.t_start, self.t, self.h = t_start, t, h
        self.y, self.f, self.y_pred, self.finite = y, f, y_pred, finite
        self.error = error
        self._owner, self._version = owner, version
        self._weight: np.ndarray | float = 1.0  # the per-unit-step weight of error control

    def __repr__(self) -> str:
        return f"StepAttempt(t_start={self.t_start!r}, t={self.t!r}, h={self.h!r}, finite={self.finite})"


class CaputoStepper:
    """Step ``D^{a_i} y_i = f_i(t, y)`` with per-component orders and lower terminals.

    Parameters
    ----------
    fun : ``fun(t, y) -> array`` of the current length of ``y``.
    t0 : start time (the lower terminal of the initial components).
    y0 : initial values, shape ``(n,)`` (``n`` may be 0: components can be added later), or
        ``(2, n)``: rows ``y(t0)`` and ``y'(t0)`` (needed for orders above 1).
    alpha : orders in ``(0, 2]``, scalar or one per component.
    history : ``"soe"`` (compressed, default for long runs), ``"direct"`` (exact sums), or
        ``"auto"`` (= ``"soe"``).
    soe_tol : relative accuracy of the exponential-sum kernel, in ``[1e-15, 1e-2)``
        (default 1e-10).
    min_lag : history closer than this to the current time is integrated exactly. Default
        ``None``: the split follows the steps (about one step is kept exact, whatever the first
        step was; see :mod:`.history.memory`).
    max_lag : longest memory the SOE must represent to ``soe_tol`` (default 1e3 time units;
        the range grows with the run up to it; longer memories stay accurate to about
        ``soe_tol * (lag / max_lag)``).
    method : ``"pece"`` (default), ``"pi-trap"`` or ``"pi-rect"`` (:data:`STEPPER_METHODS`; see
        the module docstring).
    jac, newton_tol : ``pi-trap`` only: ``jac(t, y) -> (n, n)`` (default: forward differences)
        and the Newton tolerance relative to the solution's size (default 1e-12).
    """

    def __init__(
        self,
        fun: Callable,
        t0: float,
        y0,
        alpha,
        *,
        history: str = "auto",
        soe_tol: float = 1e-10,
        min_lag: float | None = None,
        max_lag: float = 1e3,
        method: str = "pece",
        jac: Callable | None = None,
        newton_tol: float | None = None,
    ):
        if not callable(fun):
            raise ValueError("fun must be a callable fun(t, y)")
        if not isinstance(method, str) or method not in STEPPER_METHODS:
            raise ValueError(f"method must be one of {', '.join(STEPPER_METHODS)}, got {method!r}")
        if method != "pi-trap" and (jac is not None or newton_tol is not None):
            raise ValueError(f"jac and newton_tol apply to method 'pi-trap' only, got method {method!r}")
        if jac is not None and not callable(jac):
            raise ValueError("jac must be a callable jac(t, y) returning an (n, n) array, or None")
        newton_tol = 1e-12 if newton_tol is None else newton_tol
        if not (isinstance(newton_tol, (int, float)) and 0 < newton_tol < 1e-2):
            raise ValueError(f"newton_tol must be in (0, 1e-2), got {newton_tol!r}")
        if history not in ("auto", "soe", "direct"):
            raise ValueError(f"history must be 'auto', 'soe' or 'direct', got {history!r}")
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        y_in = np.asarray(y0, dtype=float)
        if y_in.ndim == 2 and y_in.shape[0] == 2:  # rows y(t0), y'(t0)
            y, dy = y_in[0].copy(), y_in[1].copy()
        elif y_in.ndim <= 1:
            y, dy = np.atleast_1d(y_in).copy(), None
        else:
            raise ValueError(
                f"y0 must have shape (n,) or (2, n) (rows y(t0), y'(t0)), got shape {y_in.shape}"
            )
        if not np.all(np.isfinite(y)) or (dy is not None and not np.all(np.isfinite(dy))):
            raise ValueError("y0 must be finite")
        a_user = validate_orders(alpha, y.size, high=2.0) if y.size else np.empty(0)
        if np.any(a_user > 1.0) and dy is None:
            raise ValueError(
                "orders above 1 need y'(t0) (it is never assumed zero): give y0 of shape (2, n), "
                "rows y(t0) and y'(t0)"
            )
        y, a, self._uix, self._vix = self._split(y, dy, a_user, 0)
        self._ua = a_user
        if not (isinstance(soe_tol, (int, float)) and 1e-15 <= soe_tol < 1e-2):
            raise ValueError(f"soe_tol must be in [1e-15, 1e-2), got {soe_tol!r}")
        if not (math.isfinite(max_lag) and max_lag > 0):
            raise ValueError(f"max_lag must be a positive finite number, got {max_lag!r}")
        if min_lag is not None and not (math.isfinite(min_lag) and 0 < min_lag < max_lag):
            raise ValueError(f"min_lag must be in (0, max_lag), got {min_lag!r}")
        self.fun = fun  # the user's right-hand side; self._fun is the one of the internal system
        self._fun = fun
        self.method = method
        self.jac = jac
        self.newton_tol = float(newton_tol)
        self.njev = 0
        # floor of the Newton tolerance's scale (as fode.solve's implicit rules)
        self._scale = float(np.max(np.abs(y))) if y.size and np.any(y) else 1.0
        self.history = "soe" if history == "auto" else history
        self.soe_tol = float(soe_tol)
        self.max_lag = float(max_lag)
        self.min_lag = None if min_lag is None else float(min_lag)
        self.t = t0
        self._z = y
        self._a = a
        self._tau = np.full(y.size, t0)
        self.nsteps = 0
        self.nfev = 0
        self.status = 0
        self.message = ""
        self._f = None  # f at the current node (computed lazily)
        # error estimate: the change of f over the previous interval per component (NaN where
        # the component is new or its order changed; None before the first step) and its length
        self._slope: np.ndarray | None = None
        self._slope_gaps = False  # some slope is NaN
        self._h_prev = 0.0
        self._f_stale = False  # True after the components changed: f must be re-evaluated
        self._version = 0  # changes with every commit and layout change
        self._layout = 0  # changes with every layout change
        self._last: StepAttempt | None = None
        self._ctrl: PIController | None = None  # step control of advance(); None: choose afresh
        self._h_next: float | None = None
        self._h_last: float | None = None
        # error control's view of the layout (_control_layout) and the layout it was made for
        self._control: tuple[float, np.ndarray, np.ndarray | None] = (1.0, np.empty(0), None)
        self._control_key = -1
        # the start-layer law (coef, p) of the order-1 halves' elapsed time, for (layout, t_limit)
        self._start_law: tuple[np.ndarray, np.ndarray] = (np.empty(0), np.empty(0))
        self._start_key: tuple[int, float] | None = None
        self._mem = CaputoMemory(self.history, self.soe_tol, self.min_lag, self.max_lag)
        self._layout_changed()
        frac = self._fi if self._fi is not None else slice(None)
        self._mem.add_columns(y[frac], a[frac])
        self._set_reduced()

    # ---------------------------------------------------- orders in (1, 2]: the reduction ---
    @staticmethod
    def _split(y, dy, a, first: int):
        """The internal components of new components ``y`` (orders ``a`` in (0, 2]) appended at
        internal index ``first``: ``y`` itself (order ``min(a, 1)``), then ``v = y'`` of each
        component of order ``a > 1`` (order ``a - 1``, value ``dy``): ``D^a y = D^(a-1) y'``.
        Returns ``(z, orders, user_index, derivative_index)`` (-1: no derivative component)."""
        high = np.flatnonzero(a > 1.0)
        z = np.concatenate([y, dy[high]]) if high.size else y
        orders = np.concatenate([np.minimum(a, 1.0), a[high] - 1.0])
        uix = first + np.arange(y.size)
        vix = np.full(y.size, -1, dtype=np.intp)
        vix[high] = first + y.size + np.arange(high.size)
        return z, orders, uix, vix

    def _set_reduced(self) -> None:
        hi = self._vix >= 0
        self._reduced = bool(np.any(hi))
        self._fun = self._reduced_fun if self._reduced else self.fun
        # the components of order above 1: where y' = v goes and where v and f of v are
        self._hi, self._hi_u, self._hi_v = hi, self._uix[hi], self._vix[hi]

    def _reduced_fun(self, t: float, z: np.ndarray) -> np.ndarray:
        """The internal right-hand side: the user's ``f`` for the components, ``v`` for the
        components of order above 1 (``y' = v``) and ``f`` for their derivatives."""
        uix = self._uix
        f = np.asarray(self.fun(t, z[uix]), dtype=float)
        if f.shape != uix.shape:
            raise ValueError(
                f"fun(t, y) must return an array of shape {uix.shape}, got {f.shape} at t = {t:g}"
            )
        out = np.empty(z.size)
        out[uix] = f
        out[self._hi_u] = z[self._hi_v]
        out[self._hi_v] = f[self._hi]
        return out

    def _internal_atol(self, atol: np.ndarray) -> np.ndarray:
        """Per-component ``atol`` on the internal components (a derivative takes its component's)."""
        if not self._reduced:
            return atol
        out = np.empty(self._z.size)
        out[self._uix] = atol
        hi = self._vix >= 0
        out[self._vix[hi]] = atol[hi]
        return out

    def _events(self, events, direction):
        """The stepper's vector form of an event specification, on the internal state."""
        G, d = _vector_events(events, direction)
        if G is not None and self._reduced:
            uix, user_G = self._uix, G

            def G(t, z):
                return user_G(t, z[uix])

        return G, d

    @property
    def y(self) -> np.ndarray:
        """The current values of the components (in the order they were given and added)."""
        return self._z[self._uix] if self._reduced else self._z

    @property
    def dy(self) -> np.ndarray:
        """``y'`` of the components of order above 1 (NaN for the others)."""
        out = np.full(self._uix.size, np.nan)
        hi = self._vix >= 0
        out[hi] = self._z[self._vix[hi]]
        return out

    @property
    def alpha(self) -> np.ndarray:
        """The orders of the components, each in the interval from 0 (excluded) to 2."""
        return self._ua

    @property
    def lower_terminal(self) -> np.ndarray:
        """Each component's lower terminal (the time it was added)."""
        return self._tau[self._uix] if self._reduced else self._tau

    # ----------------------------------------------------------------- components ---
    n_steps = _deprecated_alias("CaputoStepper", "n_steps", "nsteps", " (accepted steps so far)")

    @property
    def n_components(self) -> int:
        return self._uix.size

    @property
    def n_history_terms(self) -> int:
        """Exponential terms plus exact intervals each fractional component carries: the
        work of one step is proportional to this times the number of fractional components."""
        return self._mem.n_terms

    def add_component(self, y0: float, alpha: float, dy0: float | None = None) -> int:
        """Append a component whose lower terminal is the current time; returns its index."""
        return int(self.add_components([y0], [alpha], None if dy0 is None else [dy0])[0])

    def add_components(self, y0, alpha, dy0=None) -> np.ndarray:
        """Append components (lower terminal: now, zero history before it); returns indices.

        Orders in ``(0, 2]``; a component of order above 1 needs its derivative now, ``dy0``
        (one value per new component, read where the order is above 1)."""
        y0 = np.atleast_1d(np.asarray(y0, dtype=float))
        if y0.ndim != 1 or not np.all(np.isfinite(y0)):
            raise ValueError("y0 of new components must be a finite 1-D array")
        a_user = validate_orders(alpha, y0.size, high=2.0)
        dy = np.zeros(y0.size)
        if np.any(a_user > 1.0):
            if dy0 is None:
                raise ValueError(
                    "components of order above 1 need dy0, their derivative now (never assumed zero)"
                )
            dy = np.atleast_1d(np.asarray(dy0, dtype=float))
            if dy.shape != y0.shape or not np.all(np.isfinite(dy)):
                raise ValueError(f"dy0 must be finite with the shape of y0 {y0.shape}, got {dy.shape}")
        first_user = self._uix.size
        y0, a, uix, vix = self._split(y0, dy, a_user, self._z.size)
        self._add_internal(y0, a)
        self._uix = np.concatenate([self._uix, uix])
        self._vix = np.concatenate([self._vix, vix])
        self._ua = np.concatenate([self._ua, a_user])
        self._set_reduced()
        return np.arange(first_user, first_user + a_user.size)

    def _add_internal(self, y0: np.ndarray, a: np.ndarray) -> None:
        if self._f is None:  # before the first step: f is first evaluated on the full layout
            self._f = np.zeros(self._z.size)
        k = y0.size
        self._z = np.concatenate([self._z, y0])
        self._a = np.concatenate([self._a, a])
        self._tau = np.concatenate([self._tau, np.full(k, self.t)])
        self._f = np.concatenate([self._f, np.zeros(k)])
        self._f_stale = True
        if self._slope is not None:
            self._slope = np.concatenate([self._slope, np.full(k, np.nan)])
        frac = a < 1.0
        if np.any(frac):
            self._mem.add_columns(y0[frac], a[frac])
        self._layout_changed()
        self._h_next = None  # advance(): new components start like (t - tau)^a, restart small steps

    def remove_components(self, indices) -> None:
        """Remove components; the others keep their memory (indices shift as ``np.delete``)."""
        idx = np.atleast_1d(np.asarray(indices, dtype=int))
        if idx.size == 0:
            return
        n = self._uix.size
        if np.any(idx < 0) or np.any(idx >= n):
            raise ValueError(f"component indices must be in [0, {n}), got {idx.tolist()}")
        idx = np.unique(idx)
        if not self._reduced:
            self._remove_internal(idx)
            self._uix, self._vix, self._ua = (
                np.arange(n - idx.size),
                self._vix[: n - idx.size],
                np.delete(self._ua, idx),
            )
            self._set_reduced()
            return
        vix = self._vix[idx]
        internal = np.unique(np.concatenate([self._uix[idx], vix[vix >= 0]]))
        self._remove_internal(internal)
        keep = np.setdiff1d(np.arange(n), idx)
        uix, vix = self._uix[keep], self._vix[keep]
        self._uix = uix - np.searchsorted(internal, uix)
        self._vix = np.where(vix >= 0, vix - np.searchsorted(internal, vix), -1)
        self._ua = self._ua[keep]
        self._set_reduced()

    def _remove_internal(self, idx: np.ndarray) -> None:
        cols = self._columns_of(idx[self._a[idx] < 1.0])
        if cols.size:
            self._mem.delete_columns(cols)
        self._z = np.delete(self._z, idx)
        self._a = np.delete(self._a, idx)
        self._tau = np.delete(self._tau, idx)
        if self._f is not None:
            self._f = np.delete(self._f, idx)
            self._f_stale = True
        if self._slope is not None:
            self._slope = np.delete(self._slope, idx)
        self._layout_changed()

    def set_orders(self, indices, alpha) -> None:
        """Change the order of fractional components, keeping their lower terminals and history.

        Component ``i`` becomes ``y_i(t) = y_i(tau_i) + I^{a_new} f_i (t)`` over its *whole*
        history from ``tau_i`` (the stored values of ``f_i`` and the exponential moments do not
        depend on the order), and its current value is recomputed at the new order. Both the
        old and the new orders must lie in (0, 1): order-1 components carry no history.
        """
        idx = np.atleast_1d(np.asarray(indices, dtype=int))
        if idx.size == 0:
            return
        n = self._uix.size
        if np.any(idx < 0) or np.any(idx >= n):
            raise ValueError(f"component indices must be in [0, {n}), got {idx.tolist()}")
        a = validate_orders(alpha, idx.size, high=1.0)
        if np.any(a >= 1.0) or np.any(self._ua[idx] >= 1.0):
            raise ValueError("set_orders changes fractional orders only: old and new alpha must be in (0, 1)")
        self._ua = self._ua.copy()
        self._ua[idx] = a
        idx = self._uix[idx]
        self._a = self._a.copy()
        self._a[idx] = a
        if self._slope is not None:
            self._slope = self._slope.copy()
            self._slope[idx] = np.nan
        cols = self._columns_of(idx)
        self._mem.set_column_orders(cols, a)
        self._layout_changed()
        self._z = self._z.copy()
        self._z[idx] = self._mem.values_now()[cols]
        self._f_stale = True

    def _columns_of(self, idx: np.ndarray) -> np.ndarray:
        """Memory columns of fractional components ``idx``."""
        return np.searchsorted(np.flatnonzero(self._a < 1.0), idx)

    def _layout_changed(self) -> None:
        """Refresh the index of the fractional components after add/remove/set_orders."""
        frac = np.flatnonzero(self._a < 1.0)
        self._nf = frac.size
        # None: every component is fractional (no gather/scatter needed)
        self._fi = None if frac.size == self._a.size else frac
        # error estimate: f[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3) (module docstring)
        self._est_pow = self._a + 2.0
        self._est_q = estimate_constant(self._a)
        if self._slope is not None:
            self._slope_gaps = bool(np.isnan(self._slope).any())
        self._version += 1
        self._layout += 1
        self._last = None

    def _ensure_f(self) -> None:
        """``f`` at the current node, re-evaluated after the components changed."""
        if self._f is None or self._f_stale:
            f = np.asarray(self._fun(self.t, self._z), dtype=float)
            self.nfev += 1
            if f.shape != self._z.shape:
                raise ValueError(
                    f"fun(t, y) must return an array of shape {self._z.shape}, got {f.shape} at t = {self.t:g}"
                )
            self._f = f
            self._f_stale = False
            ff = f if self._fi is None else f[self._fi]
            if self._mem.nw < 0:
                self._mem.start(ff)
            else:  # the value going forward; the previous interval keeps its right value
                self._mem.set_current_left(ff)

    # ------------------------------------------------------------------ the scheme ---
    def attempt(self, h: float) -> StepAttempt:
        """Propose a step of length ``h`` from the current time, with its error estimate.

        Nothing is committed: :meth:`accept` commits the attempt; otherwise a new attempt (e.g.
        with a smaller ``h`` after a rejection) recomputes only what depends on ``h``: the
        weights of the exact window and the new interval, one exponential per SOE term, and the
        product with the stored history (the moments are not recomputed). ``StepAttempt.error``
        is the local error estimate derived in the module docstring.
        """
        h = float(h)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"h must be a positive finite number, got {h!r}")
        self._ensure_f()
        with np.errstate(over="ignore", invalid="ignore"):
            att = self._propose(h)
        self._last = att
        return att

    def _propose(self, h: float, T: float | None = None, inv_scale: np.ndarray | None = None) -> StepAttempt:
        """The step to ``T`` by the scheme's formula and estimate (:mod:`.schemes`); ``inv_scale``
        (error-controlled steps only: the per-unit-step weight over the tolerance scale) lets
        ``pece`` repeat its corrector (:func:`.schemes.pece.pece_stage`)."""
        if T is None:
            T = self.t + h
        f, fun = self._f, self._checked_fun
        yK, cP, cL, cR = self._known(h)
        slope = self._slope
        prev = (
            None
            if slope is None
            else PreviousInterval(slope, self._h_prev, self._est_q, self._est_pow, self._slope_gaps)
        )
        method = self.method
        yP = rectangle_value(yK, cP, f)
        if method == "pece":
            yK += cL * f
            y, fT, _, fU, nfev = pece_stage(fun, T, yP, yK, cR, inv_scale)
            self.nfev += nfev
            finite = all_finite(y, fT)
            est = pece_error(y, yP, fT, f, fU, cR, h, prev)
        elif method == "pi-trap":
            stats = NewtonStats()
            c = np.broadcast_to(np.asarray(cR, dtype=float), f.shape)
            y, fT, converged = trapezoid_stage(
                fun, T, yK + cL * f, c, yP, self.jac, stats, self.newton_tol, self._scale
            )
            self.nfev += stats.nfev
            self.njev += stats.njev
            finite = converged and all_finite(y, fT)
            est = trapezoid_error(fT, f, cR, h, prev)
        else:  # pi-rect
            y = yP
            fT = fun(T, y)
            self.nfev += 1
            finite = all_finite(y, fT)
            est = rectangle_error(fT, f, cR)
        return StepAttempt(self.t, T, h, y, fT, yP, finite, est, self, self._version)

    def _known(self, h: float):
        """``(K, c_P, c_L, c_R)`` of a step of length ``h`` (:mod:`.schemes.interval`): the known
        part from the memory (a fresh array) and the coefficients, Heun's for order-1
        components; the coefficients are kept with the memory's (cached) weights until the
        components change."""
        if not self._nf:
            return self._z.copy(), h, 0.5 * h, 0.5 * h
        base, w = self._mem.known(h)
        if self._fi is None:  # every component fractional
            return base, w.cP, w.cL, w.cR
        yK = self._z.copy()
        yK[self._fi] = base
        ext = w.ext
        if ext is None or ext[0] != self._layout:
            ext = w.ext = (self._layout, *interval_coefficients(h, self._z.size, self._fi, w.cP, w.cL, w.cR))
        return yK, ext[1], ext[2], ext[3]

    def _checked_fun(self, t: float, z: np.ndarray) -> np.ndarray:
        """``fun(t, z)`` as a float array of the state's shape (else a ``ValueError``)."""
        v = np.asarray(self._fun(t, z), dtype=float)
        self._check_shape(v, t)
        return v

    def _check_shape(self, v: np.ndarray, T: float) -> None:
        if v.shape != self._z.shape:
            raise ValueError(
                f"fun(t, y) must return an array of shape {self._z.shape}, got {v.shape} at t = {T:g}"
            )

    def accept(self, attempt: StepAttempt | None = None) -> None:
        """Commit ``attempt`` (default: the latest one), made from the current state.

        Raises ValueError for an attempt from another state (a step was committed or the
        components changed since) or with non-finite values.
        """
        att = self._last if attempt is None else attempt
        if att is None or att._owner is not self or att._version != self._version:
            raise ValueError(
                "attempt must be made from the current state (no step committed "
                "and no component changed since)"
            )
        if not att.finite:
            raise ValueError(f"cannot accept a non-finite step (from t = {att.t_start:.10g} to {att.t:.10g})")
        self._commit(att)

    def _commit(self, att: StepAttempt) -> None:
        f_old = self._f
        self._slope = att.f - self._f
        self._slope_gaps = False
        self._h_prev = att.h
        self.t = att.t
        self._z = att.y
        self._f = att.f
        self._f_stale = False
        if self._nf and self.method == "pi-rect":  # f constant (f_n) on the interval: a jump at T
            fi = self._fi
            self._mem.push(att.h, f_old if fi is None else f_old[fi])
            self._mem.set_current_left(att.f if fi is None else att.f[fi])
        elif self._nf:
            self._mem.push(att.h, att.f if self._fi is None else att.f[self._fi])
        else:
            self._mem.push(att.h, att.f[:0])
        self.nsteps += 1
        self._version += 1
        self._last = None

    # ------------------------------------------------------------------- stepping ---
    def step(self, h: float, events=None, direction=None) -> StepReport:
        """Advance by ``h``, or to the earliest root of ``events(t, y)`` inside the step.

        ``events`` is any fode event specification (:func:`.events.normalize_events`): one
        function returning a 1-D array (any length, fixed during the step), or scalar functions
        ``g(t, y)`` (one or a list) with ``direction`` attributes as for :func:`fode.solve`
        (``terminal`` is not read: every event ends the step). ``direction`` (scalar or per
        value of a vector function; default its ``direction`` attribute, else 0) keeps only
        upward (> 0) or downward (< 0) crossings. A root is
        located with Brent's method on re-taken steps and the step ends just past it (the
        event function has changed sign, or is zero, at the new time). Events whose value is
        exactly zero at the start of the step do not fire.
        """
        h = float(h)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"h must be a positive finite number, got {h!r}")
        if self.status < 0:
            return StepReport(self.t, 0.0, status=self.status, message=self.message)
        nfev0 = self.nfev
        events, direction = self._events(events, direction)
        self._ensure_f()
        with np.errstate(over="ignore", invalid="ignore"):
            att = self._propose(h)
        if not att.finite:
            self.status = -1
            self.message = f"the solution became non-finite in the step from t = {self.t:.10g} to {att.t:.10g}; state before it kept"
            return StepReport(self.t, 0.0, status=-1, message=self.message, nfev=self.nfev - nfev0)
        fired = np.empty(0, dtype=int)
        if events is not None:
            att, fired = self._cut_at_event(events, direction, att)
        t_old = self.t
        self._commit(att)
        status = 1 if fired.size else 0
        return StepReport(att.t, att.t - t_old, fired=fired, status=status, nsteps=1, nfev=self.nfev - nfev0)

    def _cut_at_event(self, events, direction, att: StepAttempt) -> tuple[StepAttempt, np.ndarray]:
        """The attempt cut at the earliest event root in it (just past it) and the events that
        fired there; ``att`` itself and no events when none crosses. Detection and location are
        :func:`.events.find_crossings` and :func:`.events.locate_in_step` (``cut=True``) over
        attempts re-taken shorter."""
        g0 = np.atleast_1d(np.asarray(events(self.t, self._z), dtype=float))
        g1 = np.atleast_1d(np.asarray(events(att.t, att.y), dtype=float))
        if g0.shape != g1.shape:
            raise ValueError("events(t, y) must return an array of one fixed length during a step")
        d = np.broadcast_to(np.sign(np.asarray(direction, dtype=float)), g0.shape)
        hits = find_crossings(d.tolist(), g0.tolist(), g1.tolist(), first_step=False)
        if not hits:
            return att, np.empty(0, dtype=int)
        h = att.h
        states = {h: att}
        values = {h: g1}

        def state(s: float) -> StepAttempt:
            if s not in states:
                with np.errstate(over="ignore", invalid="ignore"):
                    states[s] = self._propose(s)
            return states[s]

        def g_at(s: float, i: int) -> float:
            if s not in values:
                a = state(s)
                values[s] = np.atleast_1d(np.asarray(events(a.t, a.y), dtype=float))
            return float(values[s][i])

        located = locate_in_step(hits, g0.tolist(), g_at, h, self.t, cut=True)
        return state(located[0][0]), np.array([i for _, i in located], dtype=int)

    # ------------------------------------------------------------ adaptive stepping ---
    def advance(
        self,
        t_target: float,
        *,
        rtol: float = 1e-6,
        atol=1e-9,
        events=None,
        direction=None,
        first_step: float | None = None,
        max_step: float = math.inf,
        max_steps: int | None = None,
    ) -> StepReport:
        """Step with error control to ``t_target`` exactly, or to the earliest event root.

        Each step's local error estimate (``StepAttempt.error``, the corrector's error, see the
        module docstring), times the per-unit-step weight, is kept below
        ``atol + rtol * max(|y_n|, |y_n+1|)`` per component (:func:`.control.error_norm`; ``atol`` a scalar or one per current
        component, by the rules of :mod:`.tolerances`); rejected steps are retried shorter and
        the next step is proposed by a :class:`.control.PIController` for an error
        ``~ h^k`` (the estimate weighted per unit step as in :mod:`.adaptive`, see the module
        docstring: ``k = 2`` for pece and pi-trap, ``1`` for pi-rect; ``3`` and ``2`` when every
        component is of order 1). The first step, and
        the first after :meth:`add_components`, is found by trial steps for the
        ``h^(2 a)`` start law (:func:`.control.select_first_step`); ``first_step`` is its
        initial guess. A step that would end within 5 % of ``t_target`` ends on it (the last
        step lands on ``t_target`` bit for bit). ``events``/``direction`` as in :meth:`step`:
        the run stops just past the earliest root (report ``status = 1``, ``fired`` the events).
        A step below 16 ulps of ``t`` (:func:`.control.min_step`) or ``max_steps`` steps
        stop the run with ``status = -1`` (the stepper's too) and a message naming the time;
        what was computed is kept.

        Returns a :class:`StepReport` with ``t``, ``h`` (the time advanced), ``fired``,
        ``status`` (0: ``t_target`` reached, 1: an event, -1: failed), ``message``, ``nsteps``,
        ``nrejected`` and ``nfev``.
        """
        t_target = float(t_target)
        if not math.isfinite(t_target) or t_target < self.t:
            raise ValueError(f"t_target must be finite and >= the current time {self.t!r}, got {t_target!r}")
        if not (max_step > 0):
            raise ValueError(f"max_step must be > 0, got {max_step!r}")
        if first_step is not None and not (math.isfinite(first_step) and first_step > 0):
            raise ValueError(f"first_step must be a positive finite number, got {first_step!r}")
        if max_steps is not None and not (int(max_steps) == max_steps and max_steps >= 1):
            raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        rtol_f, atol_a = validate_tolerances(rtol, atol, self.n_components)
        atol_a = self._internal_atol(atol_a)
        events, direction = self._events(events, direction)
        t_start = self.t
        n0, nrej, nfev0 = self.nsteps, 0, self.nfev
        fired = np.empty(0, dtype=int)
        if self.status < 0:
            return StepReport(self.t, 0.0, status=self.status, message=self.message)
        if first_step is not None:
            self._h_next = None
        while self.t < t_target:
            if max_steps is not None and self.nsteps - n0 >= max_steps:
                self.status = -1
                self.message = f"max_steps = {max_steps} steps taken before t_target, at t = {self.t:.10g}"
                break
            if atol_a.size != self._z.size:  # components changed during the run (only via events)
                atol_a = np.broadcast_to(atol_a[:1] if atol_a.size else np.array([1e-9]), self._z.size)
            fired, rej = self._adaptive_step(
                t_target, rtol_f, atol_a, events, direction, first_step, max_step
            )
            first_step = None
            nrej += rej
            if self.status < 0 or fired.size:
                break
        status = self.status if self.status < 0 else (1 if fired.size else 0)
        message = self.message if status < 0 else ("an event occurred" if status == 1 else "t_target reached")
        return StepReport(
            self.t,
            self.t - t_start,
            fired=fired,
            status=status,
            message=message,
            nsteps=self.nsteps - n0,
            nrejected=nrej,
            nfev=self.nfev - nfev0,
        )

    def adaptive_step(
        self,
        t_limit: float,
        *,
        rtol: float = 1e-6,
        atol=1e-9,
        events=None,
        direction=None,
        max_step: float = math.inf,
    ) -> StepReport:
        """One error-controlled step (at most to ``t_limit``), as one step of :meth:`advance`.

        For drivers that act between steps (a scene engine); the step-size state is kept on
        the stepper between calls.
        """
        t_limit = float(t_limit)
        if not math.isfinite(t_limit) or t_limit <= self.t:
            raise ValueError(f"t_limit must be finite and > the current time {self.t!r}, got {t_limit!r}")
        rtol_f, atol_a = validate_tolerances(rtol, atol, self.n_components)
        atol_a = self._internal_atol(atol_a)
        events, direction = self._events(events, direction)
        if self.status < 0:
            return StepReport(self.t, 0.0, status=self.status, message=self.message)
        t_old, nfev0 = self.t, self.nfev
        fired, rej = self._adaptive_step(t_limit, rtol_f, atol_a, events, direction, None, max_step)
        return StepReport(
            self.t,
            self.t - t_old,
            fired=fired,
            status=self.status if self.status < 0 else (1 if fired.size else 0),
            message=self.message,
            nsteps=int(self.t > t_old),
            nrejected=rej,
            nfev=self.nfev - nfev0,
        )

    def _control_layout(self) -> tuple[float, np.ndarray, np.ndarray | None]:
        """What error control needs of the current layout, kept until it changes: the controller
        order (the power of ``h`` in the weighted estimate, as :mod:`.adaptive`: ``2`` for pece
        and pi-trap, ``h^(a+2)`` times the weight ``~ h^(-a)``; ``1`` for pi-rect; unweighted,
        only native order-1 components: ``3``, ``2``), the exponents of the per-unit-step weight
        (the orders, 0 for native order-1 components: their weight is ``x^0 = 1``) and the
        order-1 halves of the orders in (1, 2], whose elapsed time follows
        :func:`.control.start_layer_law` (``None``: none)."""
        if self._control_key != self._layout:
            a = self._a
            frac = a < 1.0
            if np.any(frac):  # a weighted estimate
                order = 1.0 if self.method == "pi-rect" else 2.0
            else:  # only native order-1 components (per-step control): Heun's h^3, the rectangle's h^2
                order = {"pece": 3.0, "pi-trap": 3.0, "pi-rect": 2.0}[self.method]
            one = a >= 1.0
            exponent, floored = a, None
            if np.any(one):  # only the order-1 part of an order in (1, 2) sums carried errors
                carries = np.zeros(a.size, dtype=bool)
                hi = self._vix >= 0
                carries[self._uix[hi]] = a[self._vix[hi]] < 1.0
                exponent = np.where(one & ~carries, 0.0, a)
                floored = carries if np.any(carries) else None
            self._control = (order, exponent, floored)
            self._control_key = self._layout
        return self._control

    def _start_exponent(self) -> float:
        """The start-law exponent ``2 a`` of the components that start now (lower terminal =
        now; else ``1 + a_min``) for the first-step search."""
        frac = self._a < 1.0
        a_min = float(np.min(self._a[frac])) if np.any(frac) else 1.0
        fresh = frac & (self._tau == self.t)
        return 2.0 * float(np.min(self._a[fresh])) if np.any(fresh) else 1.0 + a_min

    def _unit_step_weight(self, h: float, T: float, t_limit: float) -> np.ndarray | float:
        """The per-unit-step weight :func:`.control.unit_step_weight`, per component from its
        own lower terminal ``tau`` (the order-1 part of an order in (1, 2]: the elapsed time
        :func:`.control.start_layer_law` over ``t_limit - tau``); ``1`` for native order-1
        components (module docstring)
        and where the estimate is the first step's rectangle difference (no previous interval:
        the ``h^(2a)`` start law)."""
        slope = self._slope
        if slope is None:
            return 1.0
        _, exponent, floored = self._control_layout()
        tau = self._tau
        if floored is None:
            w = unit_step_weight(exponent, T - tau, h)
        else:
            if self._start_key != (self._layout, t_limit):
                b = np.zeros(tau.size)  # the order b of each order-1 half's v
                hi = self._vix >= 0
                b[self._uix[hi]] = self._a[self._vix[hi]]
                self._start_law = start_layer_law(b[floored], t_limit - tau[floored])
                self._start_key = (self._layout, t_limit)
            coef, power = self._start_law
            elapsed = T - tau
            elapsed[floored] = coef * elapsed[floored] ** power
            w = unit_step_weight(exponent, elapsed, h)
        if self._slope_gaps:
            w = np.where(np.isnan(slope), 1.0, w)
        return w

    def _adaptive_step(self, t_limit, rtol, atol, events, direction, first_step, max_step):
        """One accepted step (or a failure, status -1); returns ``(fired, n_rejected)``."""
        self._ensure_f()
        t = self.t
        h_max = min(max_step, t_limit - t)
        h_min = min_step(t)

        def land(h):
            # a step ending within 5 % of t_limit ends on it, exactly
            return (t_limit - t, t_limit) if t + 1.05 * h >= t_limit else (h, None)

        scale = atol + rtol * np.abs(self._z)
        # pece repeats its corrector where the estimate is weighted (a fractional component)
        corrections = self.method == "pece" and self._nf > 0

        def trial(h):
            hh, T = land(h)
            wgt = self._unit_step_weight(hh, hh + t if T is None else T, t_limit)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                att = self._propose(hh, T, wgt / scale if corrections else None)
            att._weight = wgt
            return weighted_norm(att), att

        def weighted_norm(att):
            if not att.finite:
                return math.inf
            return error_norm(att.error * att._weight, self._z, att.y, rtol, atol)

        order = self._control_layout()[0]
        rejected = 0
        if self._h_next is None or self._ctrl is None:
            start = self._start_exponent()
            self._ctrl = PIController(order)
            if first_step is not None:
                guess = first_step
            elif self._h_last is not None:
                guess = self._h_last
            else:
                guess = first_step_guess(self._f, atol + rtol * np.abs(self._z), start / 2.0, t_limit - t)
            guess = min(max(guess, 4 * h_min), h_max)
            h, att, rejected, err = select_first_step(trial, guess, exponent=start, h_max=h_max, h_min=h_min)
            if h is None:
                self.status = -1
                self.message = (
                    f"no step could meet the tolerance: the step fell below the minimum "
                    f"{h_min:.3g} at t = {t:.10g}; the state there is kept"
                )
                return np.empty(0, dtype=int), rejected
        else:
            self._ctrl.order = order
            h = min(self._h_next, h_max)
            while True:
                err, att = trial(h)
                if err <= 1.0:
                    break
                rejected += 1
                h = self._ctrl.reject(att.h, err)
                if h < h_min:
                    self.status = -1
                    why = (
                        "the solution or its error estimate is not finite"
                        if not math.isfinite(err)
                        else "the error estimate stays above the tolerance"
                    )
                    self.message = (
                        f"step size fell below the minimum {h_min:.3g} at t = {t:.10g} ({why}); "
                        f"the state there is kept"
                    )
                    return np.empty(0, dtype=int), rejected
        h_prop = h  # the step the controller asked for (before landing on t_limit)
        fired = np.empty(0, dtype=int)
        if events is not None:
            full = att
            att, fired = self._cut_at_event(events, direction, att)
            if att is not full:  # the shortened step's error, for the controller
                att._weight = self._unit_step_weight(att.h, att.t, t_limit)
                err = weighted_norm(att) if att.finite else err
        h_used = att.h
        self._commit(att)
        h_next = self._ctrl.accept(h_used, err)
        if h_used < h_prop:  # cut to land or at an event root: do not let that shrink the steps
            h_next = max(h_next, min(h_prop, h_used * self._ctrl.fac_max))
        self._h_next = h_next
        self._h_last = h_used
        return fired, rejected
