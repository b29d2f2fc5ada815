"""Step-size control for error-controlled time stepping: tolerances, error norm, the error
estimate's constant, PI controller, first step.

The pieces are independent of the integration scheme, so any stepper that produces a local
error estimate can use them:

* :func:`validate_tolerances` (from :mod:`.tolerances`, the one rule set of every face) checks
  ``rtol``/``atol``;
* :func:`error_norm` is the scaled max norm ``max_i |est_i| / (atol_i + rtol * max(|y_i|, |y_new_i|))``
  (a step is acceptable when it is at most 1);
* :func:`estimate_constant` is the one constant ``a / Gamma(a + 3)`` of the interpolation
  error estimate :func:`interpolation_error` (the adaptive loop and the stepper read it here);
* :func:`first_step_guess` is the one initial guess of a first step;
* :class:`PIController` proposes the next step from the last two error norms, with Gustafsson's
  PI rule as in Hairer-Wanner II (IV.2) and Soderlind (2002):
  ``h_new = h * safety * err_n^(-k1/k) * err_(n-1)^(k2/k)``, ``k`` the power of ``h`` in the
  local error, growth and shrink bounded, no growth right after a rejected step;
* :func:`unit_step_weight` is the per-unit-step weight of the estimate (:mod:`.adaptive`,
  "Controller"), capped at :data:`EPUS_CAP`; :func:`start_layer_law` is the elapsed time in the
  weight of the order-1 half of an order 2 and of an order-1 equation coupled to fractional
  ones;
* :func:`half_layer_law` is the weight's law of the half ``y`` of an order ``1 + b`` in (1, 2),
  integrated as the product trapezoid of that order;
* :func:`select_first_step` finds the first step by trial steps. A Caputo solution behaves
  like ``y0 + c t^a`` at the start, so the first step's error grows like ``h^(2a)`` (not
  ``h^(p+1)``): for small ``a`` the first step must be tiny (``~ tol^(1/(2a))``) and the controller
  then grows the steps geometrically (a graded mesh).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.special import gamma

from .tolerances import validate_tolerances

__all__ = [
    "validate_tolerances",
    "error_norm",
    "estimate_constant",
    "interpolation_error",
    "first_step_guess",
    "PIController",
    "select_first_step",
    "min_step",
    "unit_step_weight",
    "start_layer_law",
    "half_layer_law",
    "HALF_LEVEL",
    "MAX_CORRECTIONS",
    "EPUS_CAP",
    "START_LAYER_BUDGET",
    "COUPLED_BUDGET",
]

#: most corrector passes of an error-controlled ``pece`` step (P (EC)^m E, ``m <= 8``): the
#: adaptive loop's default ``corrector_iterations`` and the stepper's
MAX_CORRECTIONS = 8
#: largest (elapsed time / step) ratio of the per-unit-step weight ``((T - t0) / h)^a`` of the
#: error estimate (:mod:`.adaptive`, "Controller": a singularity the steps chase then meets the
#: minimum step after a bounded number of steps)
EPUS_CAP = 1e6
#: the bound, in units of the controller's settle level times the tolerance, of the sum of the
#: order-1 half's local errors under :func:`start_layer_law` (that of the weight
#: ``max(T - t0, span / 4) / h`` it replaces: ``1 + ln 4``)
START_LAYER_BUDGET = 1.0 + math.log(4.0)


def error_norm(est: np.ndarray, y_old: np.ndarray, y_new: np.ndarray, rtol: float, atol: np.ndarray) -> float:
    """Scaled max norm of a local error estimate; NaN/inf estimates give ``inf``."""
    scale = atol + rtol * np.maximum(np.abs(y_old), np.abs(y_new))
    with np.errstate(invalid="ignore", over="ignore"):
        e = float(np.max(np.abs(est) / scale)) if est.size else 0.0
    return e if math.isfinite(e) else math.inf


def estimate_constant(a: np.ndarray | float) -> np.ndarray:
    r"""The constant ``q = a / Gamma(a + 3)`` of the interpolation error estimate: the kernel
    integral over the new interval of the quadratic term,
    :math:`\frac{1}{\Gamma(a)} \int_0^h u^{a-1} (h - u)\, u\, du` over ``h^(a+2)`` with
    ``u = T - s``, is ``B(a+1, 2) / Gamma(a) = a / Gamma(a + 3)`` (for ``a = 1``: ``1/6``,
    Simpson's error term of the trapezoid). One per order, as an array.

    Examples
    --------
    ``Gamma(3.5) = 15 sqrt(pi) / 8``, so ``q(1/2) = 4 / (15 sqrt(pi))``:

    >>> import math
    >>> from fode.solvers.control import estimate_constant
    >>> q = estimate_constant([1.0, 0.5])
    >>> bool(abs(q[0] - 1 / 6) < 1e-16), bool(abs(q[1] - 4 / (15 * math.sqrt(math.pi))) < 1e-16)
    (True, True)
    """
    a = np.asarray(a, dtype=float)
    return a / gamma(a + 3.0)


def first_step_guess(f0: np.ndarray, scale: np.ndarray, a: float, span: float) -> float:
    """The initial guess of a first step: the first step changes ``y`` by about
    ``f0 h^a / Gamma(1 + a)``; start where that is 1 % of the tolerance scale
    ``scale = atol + rtol |y0|`` (``span * 1e-6`` when ``f0 = 0``). ``a`` is the smallest order
    of the components that start (at least 1e-3). A zero scale under a changing component
    (``atol = 0`` where ``y0 = 0``) leaves no room: the guess is 0, and the caller's smallest
    step is tried; a component with ``f0 = 0`` and a zero scale does not count."""
    if f0.__class__ is np.ndarray and scale.__class__ is np.ndarray and f0.ndim == 1 and 0 < f0.size <= 32:
        if f0.shape == scale.shape:  # (a few components: the same quotients, in floats)
            guess = first_step_guess_floats(f0.tolist(), scale.tolist(), a, span)
            if guess is not None:
                return guess
    if not np.size(f0):
        d1 = 0.0
    else:
        with np.errstate(divide="ignore", invalid="ignore"):  # (zero scales: inf, or 0/0 left out)
            d1 = float(np.max(np.nan_to_num(np.abs(f0) / scale, nan=0.0, posinf=math.inf)))
    return _guess_of(d1, a, span)


def first_step_guess_floats(f0: list[float], scale: list[float], a: float, span: float) -> float | None:
    """:func:`first_step_guess` of a few components given as floats (``f0`` and ``scale`` of one
    length), by the same float operations; None where a scale is not positive (the array rule
    decides those)."""
    if not min(scale) > 0.0:
        return None
    return _guess_of(max([abs(f) / w for f, w in zip(f0, scale, strict=True)]), a, span)


def _guess_of(d1: float, a: float, span: float) -> float:
    """``(0.01 Gamma(1 + a) / d1)^(1 / a)`` (:func:`first_step_guess`), from ``d1 = max |f0| / scale``."""
    if d1 == math.inf:
        return 0.0
    a = max(a, 1e-3)
    return span * 1e-6 if d1 == 0 else (0.01 * math.gamma(1 + a) / d1) ** (1.0 / a)


def interpolation_error(
    df_new: np.ndarray,
    df_prev: np.ndarray,
    h: float,
    h_prev: float,
    q: np.ndarray | float,
    power: np.ndarray | float,
) -> np.ndarray:
    """Kernel integral over the new interval ``[t_n, t_n + h]`` of the quadratic through
    ``f_(n-1), f_n, f(T)`` minus the line through the last two:
    ``f[t_(n-1), t_n, T] h^power q`` (``power = a + 2``, ``q = a / Gamma(a + 3)``; derivation in
    :mod:`.adaptive`), from the changes ``df_new = f(T) - f_n`` and ``df_prev = f_n - f_(n-1)``.
    Written without dividing by ``h``, so it does not overflow on the tiny steps of a ``t^a``
    start (``h ~ 1e-300`` at ``a = 0.01``)."""
    r = h / h_prev
    return (df_new - df_prev * r) * (q * h ** (power - 2.0) * (r / (1.0 + r)))


def unit_step_weight(a: np.ndarray, elapsed: np.ndarray | float, h: float) -> np.ndarray:
    """The per-unit-step weight of a local error estimate over a step of length ``h`` (derived in
    :mod:`.adaptive`, "Controller"): ``min(elapsed / h, EPUS_CAP)^a`` per component of order
    ``a``, ``elapsed = T - tau`` the time from its lower terminal, so that the local errors the
    memory carries forward sum to the tolerance (for the order-1 half of an order in (1, 2],
    ``elapsed`` is :func:`start_layer_law`'s ``S(T - tau)``, its order ``a`` 1)."""
    return np.minimum(elapsed / h, EPUS_CAP) ** a


def start_layer_law(
    b: np.ndarray | float, span: np.ndarray | float, budget: float = START_LAYER_BUDGET
) -> tuple[np.ndarray, np.ndarray]:
    """The elapsed time ``S(t) = coef t^p`` that weights the estimate of the order-1 half ``y``
    (``y' = v``, the trapezoid rule on ``v``) of an order 2 (``b = 1``) as ``S(T - t0) / h`` (derived in
    :mod:`.adaptive`, "Controller"): ``p = (2 - b) / 3`` and
    ``coef = span^(1 - p) / ((1 - p) budget)``, so that ``int_0^span dt / S(t)`` is
    ``budget`` (:data:`START_LAYER_BUDGET`; :data:`COUPLED_BUDGET` for an order-1 equation
    coupled to fractional ones of smallest order ``b``). Returns ``(coef, p)``, one per order
    ``b`` (in (0, 1]) and span.

    Examples
    --------
    At ``b = 1/2``, ``p = 1/2`` and ``int_0^1 dt / (coef sqrt(t)) = 2 / coef``:

    >>> import math
    >>> from fode.solvers.control import start_layer_law
    >>> coef, p = start_layer_law([0.5], 1.0)
    >>> float(p[0]), bool(abs(2.0 / coef[0] - (1.0 + math.log(4.0))) < 1e-15)
    (0.5, True)
    """
    b = np.asarray(b, dtype=float)
    p = (2.0 - b) / 3.0
    return span ** (1.0 - p) / ((1.0 - p) * budget), p


def min_step(t: float) -> float:
    """The smallest step the time ``t`` can resolve: 16 ulps of ``t`` (at least 1e-300)."""
    return max(16.0 * np.spacing(abs(t)), 1e-300)


class PIController:
    """PI step-size controller.

    Parameters
    ----------
    order : ``k``, the power of ``h`` in the local error estimate (``est ~ C h^k``).
    safety : factor below the step the error model predicts (default 0.8).
    fac_min, fac_max : bounds of one step's change (defaults 0.2 and 5).
    k1, k2 : PI gains (defaults 0.7 and 0.4: Hairer-Wanner's choice; ``k2 = 0`` is the classical
        I controller ``h (1/err)^(1/k)``).
    """

    def __init__(
        self,
        order: float,
        *,
        safety: float = 0.8,
        fac_min: float = 0.2,
        fac_max: float = 5.0,
        k1: float = 0.7,
        k2: float = 0.4,
    ):
        if not (order > 0 and math.isfinite(order)):
            raise ValueError(f"order must be a positive number, got {order!r}")
        if not (0 < safety <= 1):
            raise ValueError(f"safety must be in (0, 1], got {safety!r}")
        if not (0 < fac_min < 1 < fac_max):
            raise ValueError(f"need 0 < fac_min < 1 < fac_max, got {fac_min!r}, {fac_max!r}")
        self.order = float(order)
        self.safety = safety
        self.fac_min = fac_min
        self.fac_max = fac_max
        self.k1 = k1
        self.k2 = k2
        self.err_prev = 1.0
        self.rejected_last = False

    @property
    def settle_level(self) -> float:
        """The error norm where the steps settle on a smooth problem: ``h`` stays put when
        ``safety * err^(-(k1 - k2)/k) = 1``, so ``err = safety^(k / (k1 - k2))`` (0.23 for the
        defaults and ``k = 2``; the safety applies ``1/(k1 - k2)`` times over).

        Examples
        --------
        >>> from fode.solvers.control import PIController
        >>> round(PIController(2.0).settle_level, 4), round(0.8 ** (2 / 0.3), 4)
        (0.2259, 0.2259)
        """
        gain = self.k1 - self.k2
        return self.safety ** (self.order / gain) if gain > 0 else math.nan

    def accept(self, h: float, err: float) -> float:
        """The step after an accepted one of length ``h`` and error norm ``err <= 1``."""
        err = max(err, 1e-10)
        fac = self.safety * err ** (-self.k1 / self.order) * self.err_prev ** (self.k2 / self.order)
        fac = min(self.fac_max, max(self.fac_min, fac))
        if self.rejected_last:
            fac = min(fac, 1.0)
        self.err_prev = err
        self.rejected_last = False
        return h * fac

    def reject(self, h: float, err: float, order: float | None = None) -> float:
        """The retry length after a rejected step (``err > 1``; ``inf`` for a failed step).

        ``order`` overrides the power of ``h`` for this retry (a step across a jump of ``f``,
        whose error falls like ``h^a`` only)."""
        self.rejected_last = True
        if not math.isfinite(err):
            return h * 0.25
        k = self.order if order is None else order
        fac = self.safety * err ** (-1.0 / k)
        return h * min(0.9, max(self.fac_min, fac))


#: the bound, in units of the tolerance, of the sum of the weighted estimates of an order-1
#: equation the user couples to fractional ones under :func:`start_layer_law` (:mod:`.adaptive`,
#: "Controller"): ``1 / theta``, ``theta`` the level where the controller's steps settle, so that
#: the estimates held at ``theta tol h / S`` sum to the tolerance
COUPLED_BUDGET = 1.0 / PIController(2.0).settle_level


def select_first_step(
    trial: Callable[[float], tuple[float, Any]],
    h_guess: float,
    *,
    exponent: float,
    h_max: float,
    h_min: float,
    safety: float = 0.8,
    max_tries: int = 60,
    measured: bool = False,
) -> tuple[float | None, Any, int, float]:
    """First step by trial steps, for an error that behaves like ``C h^k``, ``k >= exponent``.

    ``trial(h)`` takes the step and returns ``(err, payload)`` (``err`` the error norm, ``inf``
    when the step failed). Starting from ``h_guess`` the step is shrunk until ``err <= 1``, or
    grown by ``safety err^(-1/exponent)`` (at most 1e4 per trial) while ``err < 0.05`` and
    ``h < h_max``, so the result is neither rejected nor needlessly timid; a grown step that
    fails keeps the last accepted one. ``measured`` (a run with an order in (1, 2), whose
    estimate falls faster than ``h^exponent``; taken where ``exponent`` is at least
    :data:`FIRST_STEP_MEASURED_FROM`): the growth's power is
    ``k = max(exponent, log(err / err_1) / log(h / h_1))`` (:func:`first_step_exponent`, the
    exponent the last two accepted trials measure), each growth aims at the error norm
    :data:`FIRST_STEP_LEVEL` (``h (level / err)^(1/k)``), and a grown step that fails after an
    accepted one is retried once, at ``h (level / err)^(1/k)`` with ``k`` the exponent the failed
    and the accepted trial measure (:func:`first_step_retry`), where that lies above the accepted
    step. Returns ``(h, payload, n_rejected, err)``, with ``h = None`` when the step would fall
    below ``h_min``.
    """
    measured = measured and exponent >= FIRST_STEP_MEASURED_FROM
    h = min(h_guess, h_max)
    good = None
    h1 = e1 = 0.0  # the last accepted trial with a positive error (none: e1 = 0)
    retried = False
    rejected = 0
    for _ in range(max_tries):
        err, payload = trial(h)
        if err <= 1.0:
            good = (h, payload, err)
            if err >= 0.05 or h >= h_max or retried:
                break
            if err > 0:
                if measured:  # (aimed at the level where the later steps settle)
                    k = first_step_exponent(exponent, h1, e1, h, err)
                    fac = min(1e4, (FIRST_STEP_LEVEL / err) ** (1.0 / k))
                else:
                    fac = min(1e4, safety * err ** (-1.0 / exponent))
                h1, e1 = h, err
            else:
                fac = 1e4
            h = min(h * fac, h_max)
            continue
        rejected += 1
        if good is not None:  # the grown step failed: (measured) one retry, else the last good one
            h_r = (
                first_step_retry(h, err, h1, e1, good[0], FIRST_STEP_LEVEL)
                if measured and not retried
                else 0.0
            )
            if h_r == 0.0:
                break
            retried = True
            h = h_r
            continue
        fac = 0.25 if not math.isfinite(err) else max(1e-8, min(0.5, safety * err ** (-1.0 / exponent)))
        h *= fac
        if h < h_min:
            return None, None, rejected, err
    if good is None:
        return None, None, rejected, math.inf
    return good[0], good[1], rejected, good[2]


def first_step_exponent(exponent: float, h1: float, e1: float, h2: float, e2: float) -> float:
    """The power of ``h`` of :func:`select_first_step`'s growth: ``exponent``, or the one two
    accepted trials ``(h1, e1)``, ``(h2, e2)`` measure, ``log(e2 / e1) / log(h2 / h1)``, where that
    is larger (``e1 = 0``: no earlier trial)."""
    if e1 > 0.0 and h2 > h1:
        k = math.log(e2 / e1) / math.log(h2 / h1)
        if k > exponent:
            return k
    return exponent


def first_step_retry(h: float, err: float, h1: float, e1: float, h_good: float, level: float) -> float:
    """:func:`select_first_step`'s retry after the failed trial ``(h, err)``, ``err > 1``, from the
    last accepted one ``(h1, e1)`` of a positive error: ``h (level / err)^(1/k)``,
    ``k = log(err / e1) / log(h / h1)``; 0 where there is none (no such trial, ``err`` not finite,
    or the retry not above the accepted step ``h_good``)."""
    if not (e1 > 0.0 and h1 == h_good and h > h1 and err < math.inf):
        return 0.0
    k = math.log(err / e1) / math.log(h / h1)
    h_r = h * (level / err) ** (1.0 / k)
    return h_r if h_r > h_good else 0.0


#: the error norm a measured first step aims at (:func:`select_first_step`, ``measured``): the
#: level where the controller's later steps settle (:attr:`PIController.settle_level`, ``k = 2``),
#: so that the first step, weighted as the others ("Controller" in :mod:`.adaptive`), takes no
#: larger share of the tolerance than they do (aimed at ``0.8^k``, the first step of an order 1.2
#: took 0.6 tolerances and the error at ``T`` over ``rtol`` spread 3.2-fold over rtol 1e-4 ... 1e-8)
FIRST_STEP_LEVEL = PIController(2.0).settle_level

#: the least a priori exponent ``2 a_min`` of :func:`select_first_step` that takes the measured
#: growth (``b >= 1/2`` of an order ``1 + b``): below it the first step keeps the a priori rule
#: (measured on an order 1.2, ``D^1.2 y = -y``, rtol 1e-4 ... 1e-8: 42 -> 36 steps at 1e-4, the error
#: at ``T`` unchanged at 0.18 rtol there but 0.062 -> 0.060 at 1e-8, the tolerance proportionality
#: of test_faces past its bound of 3)
FIRST_STEP_MEASURED_FROM = 1.0


#: the bound, in units of the tolerance, of the carried local errors of the half ``y`` of an order
#: in (1, 2) under :func:`half_layer_law` (:mod:`.adaptive`, "Controller"); a choice below 1, with
#: room for the controller's scatter about its settle level
HALF_LEVEL = 0.75


def half_layer_law(
    b: float, span: float, level: float = HALF_LEVEL, rect: bool = False
) -> tuple[float, float]:
    """``(coef, p)`` of the weight ``min(span / h, EPUS_CAP)^b min(S(T - t0) / h, EPUS_CAP)``,
    ``S(t) = coef t^p``, of the estimate of the half ``y`` of an order ``a = 1 + b`` in (1, 2)
    (``b`` in (0, 1)), integrated as the product trapezoid of order ``a`` (derived in
    :mod:`.adaptive`, "Controller"): ``p = (1 - b) / 3`` and
    ``int_0^span dt / S = level / (theta c_a)``, ``theta`` the controller's settle level and
    ``c_a = Gamma(a + 3) / (6 a Gamma(a))`` the ratio of a step's carried error to its estimate,
    so that the carried errors sum to ``level`` tolerances. ``rect``: for ``pi-rect``, whose
    estimate ``M1 (f(T) - f_n) ~ f' h^(a+1) / Gamma(a+2)`` leaves ``f' h^2 / 2`` to be carried
    (``c_a = a (a + 1) / 2``) and whose controller (``k = 1``) settles at its own ``theta``.

    Examples
    --------
    At ``b = 1/2``, ``p = 1/6``; ``int_0^1 dt / (coef t^p) = 1 / ((1 - p) coef)``:

    >>> import math
    >>> from fode.solvers.control import HALF_LEVEL, PIController, half_layer_law
    >>> coef, p = half_layer_law(0.5, 1.0)
    >>> c = math.gamma(4.5) / (6 * 1.5 * math.gamma(1.5))
    >>> round(p, 6), abs(1 / ((1 - p) * coef) - HALF_LEVEL / (PIController(2.0).settle_level * c)) < 1e-14
    (0.166667, True)
    """
    if not 0.0 < b < 1.0:
        raise ValueError(f"b must be in (0, 1) (the order 1 + b in (1, 2)), got {b!r}")
    a = 1.0 + b
    carry = a * (a + 1.0) / 2.0 if rect else math.gamma(a + 3.0) / (6.0 * a * math.gamma(a))
    budget = level / (PIController(1.0 if rect else 2.0).settle_level * carry)
    p = (1.0 - b) / 3.0
    return span ** (1.0 - p) / ((1.0 - p) * budget), p
