r"""Benchmark problems with exact references from an independent source.

* :math:`D^a y = -y`, :math:`y(0) = 1` on :math:`[0, 1]`: the relaxation equation, exact
  solution :math:`y(t) = E_a(-t^a)` (Mittag-Leffler), evaluated with mpmath at high
  precision. The solution behaves like :math:`1 - t^a/\Gamma(1+a)` near 0, so it is *not*
  smooth: product integration rules reach order :math:`1 + a` at ``T``.
* Diethelm-Ford-Freed (2002/2004, "Detailed error analysis for a fractional Adams method",
  Numer. Algorithms 36, example 1):
  :math:`D^a y = \frac{40320}{\Gamma(9-a)} t^{8-a}
  - 3 \frac{\Gamma(5+a/2)}{\Gamma(5-a/2)} t^{4-a/2} + \frac{9}{4} \Gamma(a+1)
  + (\frac{3}{2} t^{a/2} - t^4)^3 - y^{3/2}`, :math:`y(0) = 0`, exact
  :math:`y = t^8 - 3 t^{4+a/2} + \frac{9}{4} t^a`.

The exact values never use fode's own (fast, float64) Mittag-Leffler code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mpmath
import numpy as np

__all__ = ["BenchmarkProblem", "relaxation_problem", "dff_problem", "benchmark_problems"]

ArrayFunction = Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class BenchmarkProblem:
    r"""A Caputo problem :math:`D^\alpha y = f(t, y)` with its exact solution.

    Parameters
    ----------
    name : str
    fun : callable
        ``fun(t, y)``.
    t_span : tuple of float
        ``(t0, T)``.
    y0 : numpy.ndarray
        Initial value, shape ``(n,)``.
    alpha : float
        Order.
    exact_final : numpy.ndarray
        :math:`y(T)`, shape ``(n,)``.
    exact : callable
        ``exact(t)``: the exact solution on an array of times, shape ``(n, len(t))``.
    jac : callable, optional
        ``jac(t, y)``, :math:`\partial f/\partial y` with shape ``(n, n)``.
    description : str, optional

    Examples
    --------
    >>> import numpy as np
    >>> from fode.studies.problems import BenchmarkProblem
    >>> p = BenchmarkProblem(name="decay", fun=lambda t, y: -y, t_span=(0.0, 1.0), y0=np.ones(1),
    ...                      alpha=1.0, exact_final=np.array([np.exp(-1.0)]),
    ...                      exact=lambda t: np.exp(-np.asarray(t))[None, :])
    >>> print(p.exact(np.array([0.0, 1.0])).shape, f"{p.exact_final[0]:.6f}")
    (1, 2) 0.367879
    """

    name: str
    fun: ArrayFunction
    t_span: tuple[float, float]
    y0: np.ndarray
    alpha: float
    exact_final: np.ndarray
    exact: Callable[[np.ndarray], np.ndarray]
    jac: ArrayFunction | None = None
    description: str = ""


def _mittag_leffler_series_mp(z: float, alpha: float, dps: int = 50) -> mpmath.mpf:
    """``E_alpha(z) = sum_k z^k / Gamma(alpha k + 1)`` summed in mpmath at ``dps`` digits.

    Only a fallback for ``|z| <= ~2`` (the terms stay O(1), so 50 digits are far more than
    enough); used when ``fode.verification.reference`` is not available.
    """
    if abs(z) > 4.0:
        raise ValueError(f"z must satisfy |z| <= 4 for the series fallback, got {z}")
    with mpmath.workdps(dps):
        zm = mpmath.mpf(z)
        am = mpmath.mpf(alpha)
        total = mpmath.mpf(0)
        eps = mpmath.mpf(10) ** (-dps - 5)
        k = 0
        while True:
            term = zm**k / mpmath.gamma(am * k + 1)
            total += term
            if k > 10 and abs(term) < eps:
                return +total
            k += 1


def _mittag_leffler_reference(z: float, alpha: float) -> float:
    """``E_alpha(z)`` to full float64 accuracy from an mpmath reference (independent of fode's
    fast code): ``fode.verification.reference.mittag_leffler_mp`` where present, else a
    50-digit power series."""
    try:
        from fode.verification.reference import mittag_leffler_mp
    except ImportError:
        return float(_mittag_leffler_series_mp(z, alpha, dps=50))
    return float(mittag_leffler_mp(z, alpha, 1, 1, dps=30))


def relaxation_problem(alpha: float, t_final: float = 1.0) -> BenchmarkProblem:
    r""":math:`D^\alpha y = -y`, :math:`y(0) = 1` on ``[0, t_final]``; exact :math:`y = E_\alpha(-t^\alpha)`.

    Parameters
    ----------
    alpha : float
        Order in (0, 1].
    t_final : float, optional
        Final time in (0, 1.5] (default 1).

    Returns
    -------
    BenchmarkProblem

    Raises
    ------
    ValueError
        If ``alpha`` is not a number in (0, 1] or ``t_final`` not in (0, 1.5].

    Examples
    --------
    :math:`E_{1/2}(-\sqrt{t}) = \operatorname{erfcx}(\sqrt{t})` (scipy's closed form):

    >>> import numpy as np
    >>> import scipy.special
    >>> from fode.studies.problems import relaxation_problem
    >>> p = relaxation_problem(0.5)
    >>> print(p.name, f"{p.exact_final[0]:.12f}", f"{scipy.special.erfcx(1.0):.12f}")
    relax-a0.5 0.427583576156 0.427583576156
    >>> print(f"{p.exact(np.array([0.25]))[0, 0]:.12f}", f"{scipy.special.erfcx(0.5):.12f}")
    0.615690344193 0.615690344193
    >>> relaxation_problem(1.2)
    Traceback (most recent call last):
        ...
    ValueError: alpha must be a number in (0, 1], got 1.2
    """
    if not (isinstance(alpha, (int, float)) and 0.0 < alpha <= 1.0 and math.isfinite(alpha)):
        raise ValueError(f"alpha must be a number in (0, 1], got {alpha!r}")
    if not (isinstance(t_final, (int, float)) and 0.0 < t_final <= 1.5):
        raise ValueError(f"t_final must be in (0, 1.5] (series reference), got {t_final!r}")

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return -y

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        return -np.eye(1)

    def exact(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        values = [_mittag_leffler_reference(-(float(s) ** alpha), alpha) for s in t]
        return np.asarray(values, dtype=float).reshape(1, -1)

    y_final = np.array([_mittag_leffler_reference(-(float(t_final) ** alpha), alpha)])
    return BenchmarkProblem(
        name=f"relax-a{alpha:g}",
        fun=fun,
        t_span=(0.0, float(t_final)),
        y0=np.array([1.0]),
        alpha=float(alpha),
        exact_final=y_final,
        exact=exact,
        jac=jac,
        description=f"D^{alpha:g} y = -y, y(0) = 1, exact E_{alpha:g}(-t^{alpha:g}) (mpmath)",
    )


def dff_problem(alpha: float = 0.5, t_final: float = 1.0) -> BenchmarkProblem:
    r"""The Diethelm-Ford-Freed test problem with exact :math:`y = t^8 - 3 t^{4+a/2} + \frac{9}{4} t^a`.

    :math:`y^{3/2}` is taken as :math:`y |y|^{1/2}` (equal for the exact solution, which is a
    square, :math:`(t^4 - \frac{3}{2} t^{a/2})^2 \ge 0`), so a numerical value that dips below
    0 gives no NaN.

    Parameters
    ----------
    alpha : float
        Order in (0, 1) (default 0.5).
    t_final : float, optional
        Positive finite final time (default 1).

    Returns
    -------
    BenchmarkProblem
        ``exact_final`` from the closed form in mpmath at 30 digits.

    Raises
    ------
    ValueError
        If ``alpha`` is not in (0, 1) or ``t_final`` is not positive and finite.

    Examples
    --------
    :math:`y(1) = 1 - 3 + 9/4`, and the closed form at :math:`t = 1/2`:

    >>> import numpy as np
    >>> from fode.studies.problems import dff_problem
    >>> p = dff_problem(0.5)
    >>> print(p.exact_final, p.y0)
    [0.25] [0.]
    >>> y = p.exact(np.array([0.5]))[0, 0]
    >>> print(f"{y:.12f}", f"{0.5**8 - 3 * 0.5**4.25 + 2.25 * 0.5**0.5:.12f}")
    1.437228429810 1.437228429810
    """
    if not (isinstance(alpha, (int, float)) and 0.0 < alpha < 1.0):
        raise ValueError(f"alpha must be a number in (0, 1), got {alpha!r}")
    if not (isinstance(t_final, (int, float)) and t_final > 0.0 and math.isfinite(t_final)):
        raise ValueError(f"t_final must be a positive finite number, got {t_final!r}")
    a = float(alpha)
    c8 = 40320.0 / math.gamma(9.0 - a)
    c4 = 3.0 * math.gamma(5.0 + a / 2.0) / math.gamma(5.0 - a / 2.0)
    c0 = 9.0 / 4.0 * math.gamma(a + 1.0)

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        source = c8 * t ** (8.0 - a) - c4 * t ** (4.0 - a / 2.0) + c0
        source += (1.5 * t ** (a / 2.0) - t**4) ** 3
        return source - y * np.sqrt(np.abs(y))

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        return np.reshape(-1.5 * np.sqrt(np.abs(y)), (1, 1))

    def exact(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return (t**8 - 3.0 * t ** (4.0 + a / 2.0) + 2.25 * t**a).reshape(1, -1)

    # y(T) from mpmath at 30 digits (the closed form, independent of the float64 path above)
    with mpmath.workdps(30):
        T = mpmath.mpf(t_final)
        am = mpmath.mpf(a)
        y_final = np.array([float(T**8 - 3 * T ** (4 + am / 2) + mpmath.mpf(9) / 4 * T**am)])
    return BenchmarkProblem(
        name=f"dff-a{a:g}",
        fun=fun,
        t_span=(0.0, float(t_final)),
        y0=np.array([0.0]),
        alpha=a,
        exact_final=y_final,
        exact=exact,
        jac=jac,
        description=f"Diethelm-Ford-Freed, a = {a:g}, exact t^8 - 3 t^(4+a/2) + 9/4 t^a",
    )


def benchmark_problems() -> list[BenchmarkProblem]:
    """The benchmark set of ``fode bench``: :math:`D^a y = -y` (a = 0.3, 0.5, 0.8) and DFF (a = 0.5).

    Returns
    -------
    list of BenchmarkProblem

    Examples
    --------
    >>> from fode.studies.problems import benchmark_problems
    >>> [p.name for p in benchmark_problems()]
    ['relax-a0.3', 'relax-a0.5', 'relax-a0.8', 'dff-a0.5']
    """
    return [relaxation_problem(0.3), relaxation_problem(0.5), relaxation_problem(0.8), dff_problem(0.5)]
