"""``fode.solve``: the face of the solver core for Caputo systems.

It validates the problem and the arguments and hands the run to the uniform loop
(:func:`.drive.run_uniform`, over the schemes of :mod:`.schemes`) or the adaptive loop
(:func:`.adaptive.solve_adaptive`); both share the one event core (:mod:`.events`) and the
one step control (:mod:`.control`). ``AccuracyWarning``, ``MAX_UNIFORM_VALUES``,
``grid_times`` and ``first_step_damping`` live in :mod:`.drive` and are importable from here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .arguments import real_array, real_number, whole_number
from .drive import MAX_UNIFORM_VALUES, AccuracyWarning, first_step_damping, grid_times, run_uniform
from .events import normalize_events
from .problem import checked_rhs, validate_problem
from .result import FodeResult

__all__ = ["solve", "METHODS", "AccuracyWarning", "MAX_UNIFORM_VALUES", "grid_times", "first_step_damping"]


METHODS = ("pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2")

_OPTIONS = {
    "pi-rect": set(),
    "pece": {"corrector_iterations", "starting_correction"},
    "pi-trap": {"jac", "newton_tol", "starting_correction"},
    "flmm-trap": {"jac", "newton_tol"},
    "flmm-bdf2": {"jac", "newton_tol"},
}


def _check_run_arguments(
    first_step: Any, max_step: Any, t_eval: Any, block: Any, options: dict[str, Any]
) -> None:
    """Types of the step, output and option arguments (bools and strings are not numbers)."""
    if first_step is not None:
        real_number(first_step, "first_step", "a positive number")
    if max_step is not None:
        real_number(max_step, "max_step", "a positive number")
    if t_eval is not None:
        real_array(t_eval, "t_eval", "a 1-D array of times in t_span")
    if block is not None:
        b = whole_number(block, "block", "a power of two from 1 to 2**20")
        if b < 1 or b & (b - 1) or b > 2**20:
            raise ValueError(f"block must be a power of two from 1 to 2**20, got {block!r}")
    if "newton_tol" in options:
        real_number(options["newton_tol"], "newton_tol", "a number in (0, 1e-2)")
    if "corrector_iterations" in options:
        mu = whole_number(
            options["corrector_iterations"],
            "corrector_iterations",
            f"an integer in [1, {MAX_CORRECTOR_ITERATIONS}]",
        )
        if not 1 <= mu <= MAX_CORRECTOR_ITERATIONS:
            raise ValueError(
                f"corrector_iterations must be an integer in [1, {MAX_CORRECTOR_ITERATIONS}], got {mu!r} "
                "(more corrections only approach the implicit corrector: use pi-trap for that)"
            )
    jac = options.get("jac")
    if jac is not None and not callable(jac):
        raise ValueError(f"jac must be a callable jac(t, y) returning an (n, n) array, or None; got {jac!r}")


#: most corrections per step of ``pece`` (``P(EC)^m E``)
MAX_CORRECTOR_ITERATIONS = 100


def checked_jac(jac: Callable[..., Any], n: int) -> Callable[[float, np.ndarray], np.ndarray]:
    """``jac`` with its value checked at every evaluation: a real array of shape ``(n, n)``
    (``None``, complex values and other shapes raise a ``ValueError`` naming ``jac`` and ``t``)."""

    def checked(t: float, y: np.ndarray) -> np.ndarray:
        v = jac(t, y)
        if v is None:
            raise ValueError(
                f"jac(t, y) returned None at t = {t:g}; it must return an array of shape ({n}, {n})"
            )
        J = real_array(v, "jac(t, y)", f"a real array of shape ({n}, {n})")
        if n == 1 and J.size == 1:
            J = J.reshape(1, 1)
        if J.shape != (n, n):
            raise ValueError(
                f"jac(t, y) must return an array of shape ({n}, {n}), got shape {J.shape} at t = {t:g}"
            )
        return J

    return checked


def solve(
    fun: Callable[..., Any],
    t_span: Sequence[float],
    y0: npt.ArrayLike,
    alpha: npt.ArrayLike,
    *,
    h: float | None = None,
    n_steps: int | None = None,
    method: str = "pece",
    events: Callable[..., Any] | Sequence[Callable[..., Any]] | None = None,
    block: int | None = None,
    rtol: float | None = None,
    atol: npt.ArrayLike | None = None,
    first_step: float | None = None,
    max_step: float = math.inf,
    t_eval: npt.ArrayLike | None = None,
    **options: Any,
) -> FodeResult:
    """Solve the Caputo system ``D^{alpha_i} y_i(t) = f_i(t, y(t))`` on ``t_span``.

    Parameters
    ----------
    fun : callable
        ``fun(t, y) -> array (n,)``, the right-hand side.
    t_span : (float, float)
        ``(t0, t_end)`` with ``t_end > t0``.
    y0 : array_like
        Shape ``(n,)``: ``y(t0)``; or ``(m, n)``: ``y^{(k)}(t0)`` for ``k < m``. An order above 1
        needs ``y'(t0)`` (it is never assumed zero).
    alpha : float or array_like
        Order(s) in ``(0, 2]``, a scalar or one per component.
    h : float, optional
        Uniform step. A step that does not divide the span is shortened to
        ``(t_end - t0) / ceil((t_end - t0) / h)``; the last grid point is ``t_end`` exactly.
    n_steps : int, optional
        Number of uniform steps, instead of ``h``. Without ``h`` and ``n_steps`` the run is
        adaptive (``pece``, ``pi-trap``, ``pi-rect``), or 1000 uniform steps for the FLMMs.
    method : str
        ``"pece"`` (fractional Adams-Bashforth-Moulton, default; option
        ``corrector_iterations``, ``P(EC)^m E``, default 1 on uniform grids, up to 8 while they contract in adaptive runs), ``"pi-rect"``,
        ``"pi-trap"`` (implicit, Newton; options ``jac``, ``newton_tol``), ``"flmm-trap"``
        (trapezoidal convolution quadrature with starting weights; ``jac``, ``newton_tol``) or
        ``"flmm-bdf2"`` (the BDF2 convolution quadrature, same options; damps stiff modes that
        the trapezoidal rule leaves oscillating).
    events : callable or list of callables, optional
        ``g(t, y)`` with optional ``terminal`` and ``direction`` attributes, as in
        ``scipy.integrate.solve_ivp``, returning a real number (or an array of one element);
        or one function returning an array of ``k`` values (``k`` events, ``terminal`` and
        ``direction`` attributes a scalar or one per value), the stepper's form. One
        specification for both faces: :func:`fode.solvers.events.normalize_events`.
    block : int, optional
        Size of the directly summed history blocks of a uniform run (a power of two, default
        64; tuning only). An adaptive run has no such blocks: ``block`` with it is an error.
    rtol, atol : float, optional
        Tolerances of an adaptive run (defaults 1e-6 and 1e-9): the local error of each
        component is kept below ``atol + rtol * |y|`` (``atol`` a scalar or one per
        component); see :mod:`fode.solvers.adaptive`. The rules (``0 <= rtol < 1``, a nonzero
        ``rtol`` at least 1e-12, ``atol >= 0``, not both zero) are those of every fode face,
        :mod:`fode.solvers.tolerances`; a refusal is a ``ToleranceError``. Not with
        ``h``/``n_steps``, nor with the FLMMs, which are convolution quadratures on uniform
        grids.
    first_step : float, optional
        Initial step of an adaptive run (default: chosen by trial steps).
    max_step : float
        Largest step of an adaptive run (default: the span).
    t_eval : array_like, optional
        Times at which an adaptive run reports the solution; the steps land on them (nothing
        is interpolated).
    **options
        Method options (``jac``, ``newton_tol``, ``corrector_iterations``, ...), and for adaptive
        ``pece`` and ``pi-trap`` runs of one order in (0, 1) ``starting_correction`` (True, False
        or ``"auto"``, on wherever it applies and stopped early on one-component ``pece`` runs
        whose ``f`` shows no power below 1; default False): the product trapezoid rule made exact for the ``t^(k a)`` terms of the solution's
        start (:mod:`fode.solvers.starting_correction`). It takes fewer steps on such problems;
        one-component ``pece`` runs carry it on the float path and in the ``fast`` extra's
        compiled loop, the others on the array path.

    Returns
    -------
    FodeResult
        With ``t``, ``y`` (``(n, len(t))``), ``status`` (0 done, 1 terminal event, -1 failed:
        a non-finite solution, a Newton failure, or an explicit run past its stability limit,
        stopped by the growth test of :meth:`.schemes.base.UniformScheme.advance` with the steps
        before it kept), ``message``, ``success``, ``nfev``, ``njev``, ``nsteps``,
        ``nrejected``, ``t_events``, ``y_events``.

    Raises
    ------
    ValueError
        For invalid arguments, and when ``fun`` returns ``None``, complex values or an array
        of a shape other than ``(n,)`` at any evaluation (checked on every path).

    Warns
    -----
    AccuracyWarning
        When an explicit uniform run (``pece``, ``pi-rect``) finished but its first step's
        error survives to the end of the grid (small orders, where ``h^alpha`` is close to 1:
        :func:`first_step_damping`); the message of the result says so too.
    """
    prob = validate_problem(fun, t_span, y0, alpha)
    # every evaluation, on every path (uniform, adaptive, event location, Newton), is checked
    prob.fun = checked_rhs(prob.fun, prob.n)
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    unknown = set(options) - _OPTIONS[method]
    if unknown:
        allowed = ", ".join(sorted(_OPTIONS[method])) or "none"
        raise ValueError(
            f"unknown option(s) {', '.join(sorted(unknown))} for method {method!r} (allowed: {allowed})"
        )
    _check_run_arguments(first_step, max_step, t_eval, block, options)
    if options.get("jac") is not None:
        options["jac"] = checked_jac(options["jac"], prob.n)
    from .adaptive import adaptive_requested, solve_adaptive

    event_set = normalize_events(events)
    if event_set is not None:  # a vector function becomes one scalar function per value
        events = event_set.scalar_functions(prob.t0, prob.y0[0].copy())

    if adaptive_requested(method, h, n_steps, rtol, atol, first_step, max_step, t_eval):
        if block is not None:
            raise ValueError(
                "block applies to uniform runs only (h or n_steps): an adaptive run has no history blocks"
            )
        # (solve_adaptive checks the tolerances, with y0 as their scale, then the span)
        return solve_adaptive(
            prob,
            method,
            rtol=rtol,
            atol=atol,
            first_step=first_step,
            max_step=max_step,
            t_eval=t_eval,
            events=events,
            **options,
        )
    correct = options.pop("starting_correction", False)
    if not (correct is False or (isinstance(correct, str) and correct == "auto")):  # ("auto": off)
        raise ValueError(
            "starting_correction applies to adaptive runs only (rtol/atol, without h or n_steps)"
        )
    return run_uniform(prob, method, h, n_steps, block, events, options)
