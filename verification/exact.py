"""Catalogue of Caputo problems with exact solutions, for convergence studies and tests.

Each :class:`Problem` is ``D^{alpha_i} y_i = f_i(t, y)`` on ``t_span`` with initial values
``y0`` in the convention of :func:`fode.solve` (shape ``(n,)``, or ``(m, n)`` with
``y^{(k)}(t0)`` for ``k < m`` when an order exceeds 1). ``exact(t)`` evaluates the closed
form with the mpmath Mittag-Leffler reference (:mod:`fode.verification.reference`) at
``dps`` digits and caches it; it never uses fode's own float64 Mittag-Leffler code.

``expected_order[method]`` is the theoretical empirical order of convergence of the error at
``T`` (max over components) for the fode methods, derived per problem from the regularity of
the integrand ``f(t, y(t))`` of the Volterra form:

* ``pi-rect`` (product rectangle): order 1.
* ``pece`` (product trapezoid predictor-corrector, one corrector): ``min(2, 1 + a)`` when
  ``D^a y`` is smooth (Diethelm-Ford-Freed 2004, Thm. 3.2); on solutions like ``t^a``
  (integrand ``~ t^sigma``) the product trapezoid gives ``min(2, 1 + sigma)`` at ``T``.
* ``pi-trap`` (implicit product trapezoid): 2 on smooth integrands, ``min(2, 1 + sigma)``
  on an integrand ``~ t^sigma``.
* ``flmm-trap`` (trapezoidal convolution quadrature, Lubich 1986): 2 when the starting
  weights cover the integrand's singular exponents; fode's cover ``{k + l a_i < 1}`` of the
  component's own order, so an exponent from another order (multi-order systems, forcing
  ``t^a`` in an order-``2-a`` equation) limits it to ``min(2, 1 + sigma)``.

:func:`volterra_residual` checks a problem's exact solution against its equation
independently, by mpmath quadrature of the Volterra integral form.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import mpmath as mp
import numpy as np

__all__ = ["Problem", "catalogue", "get_problem", "volterra_residual", "METHODS"]

#: the fode methods the expected orders refer to
METHODS = ("pi-rect", "pece", "pi-trap", "flmm-trap")

ArrayFunction = Callable[[float, np.ndarray], np.ndarray]


def _ml(z, alpha, beta=1, dps: int = 30):
    """E_{alpha,beta}(z) from the mpmath reference (imported late: a separate module)."""
    from fode.verification.reference import mittag_leffler_mp

    return mittag_leffler_mp(z, alpha, beta, 1, dps=dps)


@dataclass
class Problem:
    """A Caputo problem with its exact solution.

    ``exact_point(t)`` returns the exact solution at one time as a list of mpmath numbers;
    ``exact(t)`` evaluates it on an array (shape ``(n, len(t))``, float64, cached).
    ``alpha`` is a float or one order per component; ``expected_order`` maps each method to
    its theoretical EOC at ``T``; ``note`` says how smooth the solution is and why.
    """

    name: str
    fun: ArrayFunction
    t_span: tuple[float, float]
    y0: np.ndarray
    alpha: float | tuple[float, ...]
    exact_point: Callable[[mp.mpf], list]
    expected_order: dict[str, float]
    note: str
    jac: ArrayFunction | None = None
    dps: int = 30
    #: step counts of the convergence study (full and quick); the EOC judged is the finest pair's
    n_steps: tuple[int, ...] = (64, 128, 256, 512, 1024, 2048, 4096)
    n_steps_quick: tuple[int, ...] = (128, 256, 512, 1024)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def orders(self) -> np.ndarray:
        """One order per component (float array)."""
        a = np.atleast_1d(np.asarray(self.alpha, dtype=float))
        return np.full(self.n, a[0]) if a.size == 1 else a

    @property
    def n(self) -> int:
        return int(np.atleast_2d(self.y0).shape[1]) if np.ndim(self.y0) == 2 else int(np.size(self.y0))

    def exact(self, t) -> np.ndarray:
        """Exact solution at the times ``t`` (array-like), shape ``(n, len(t))``."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1 or not np.all(np.isfinite(tt)):
            raise ValueError("t must be a finite scalar or 1-D array")
        t0, t1 = self.t_span
        if np.any(tt < t0) or np.any(tt > t1 * (1 + 1e-12) + 1e-300):
            raise ValueError(f"t must lie in t_span = [{t0:g}, {t1:g}]")
        out = np.empty((self.n, tt.size))
        for j, tv in enumerate(tt):
            key = float(tv)
            if key not in self._cache:
                with mp.workdps(self.dps + 10):
                    vals = self.exact_point(mp.mpf(key))
                self._cache[key] = np.array([float(v) for v in vals])
            out[:, j] = self._cache[key]
        return out

    @property
    def exact_final(self) -> np.ndarray:
        """``y(T)``, shape ``(n,)``."""
        return self.exact(np.array([self.t_span[1]]))[:, 0]


# --------------------------------------------------------------------------------------------
# the problems
# --------------------------------------------------------------------------------------------
def relaxation(alpha: float, lam: float = -1.0, T: float = 1.0) -> Problem:
    """``D^a y = lam y``, ``y(0) = 1`` (and ``y'(0) = 0`` for ``a > 1``); exact ``E_a(lam t^a)``."""
    if not (0.0 < alpha < 2.0) or alpha == 1.0:
        raise ValueError(f"alpha must be in (0, 1) or (1, 2), got {alpha!r}")
    a = float(alpha)

    def fun(t, y):
        return lam * y

    def jac(t, y):
        return np.array([[lam]])

    def exact_point(t):
        return [_ml(lam * t**a, a, 1)]

    if a < 1:
        y0 = np.array([1.0])
        orders = {"pi-rect": 1.0, "pece": 1 + a, "pi-trap": 1 + a, "flmm-trap": 2.0}
        note = (f"y = 1 + lam t^{a:g}/Gamma(1+{a:g}) + ...: not smooth at 0; the integrand lam*y ~ t^{a:g} "
                f"gives the product trapezoid rules order 1+a = {1 + a:g} at T; FLMM starting weights "
                f"cover {{k + l a < 1}}, order 2")
    else:
        y0 = np.array([[1.0], [0.0]])
        orders = {"pi-rect": 1.0, "pece": 2.0, "pi-trap": 2.0, "flmm-trap": 2.0}
        note = (f"y'(0) = 0; y = 1 + lam t^{a:g}/Gamma(1+{a:g}) + ...: integrand ~ t^{a:g} with a > 1, "
                "product trapezoid and FLMM order 2")
    return Problem(name=f"relax-a{a:g}", fun=fun, t_span=(0.0, float(T)), y0=y0, alpha=a,
                   exact_point=exact_point, expected_order=orders, note=note, jac=jac)


def forced_ml(alpha: float = 0.7, lam: float = -2.0, c: float = 1.0, y_init: float = 1.0,
              T: float = 1.0) -> Problem:
    """``D^a y = lam y + c``, ``y(0) = y_init``, 0 < a < 1; exact
    ``y = y_init E_a(lam t^a) + c t^a E_{a,a+1}(lam t^a)`` (Laplace: (y_init p^(a-1) + c/p)/(p^a - lam))."""
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    a = float(alpha)

    def fun(t, y):
        return lam * y + c

    def jac(t, y):
        return np.array([[lam]])

    def exact_point(t):
        z = lam * t**a
        return [y_init * _ml(z, a, 1) + c * t**a * _ml(z, a, a + 1)]

    return Problem(name=f"forced-ml-a{a:g}", fun=fun, t_span=(0.0, float(T)), y0=np.array([y_init]),
                   alpha=a, exact_point=exact_point,
                   expected_order={"pi-rect": 1.0, "pece": 1 + a, "pi-trap": 1 + a, "flmm-trap": 2.0},
                   note=f"y ~ y0 + (lam y0 + c) t^{a:g}/Gamma(1+a): not smooth, as relaxation", jac=jac)


def forced_polynomial(alpha: float = 0.4, T: float = 1.0) -> Problem:
    """``D^a y = -y + 6 t^(3-a)/Gamma(4-a) + t^3``, ``y(0) = 0``; exact ``y = t^3``
    (the forcing is ``D^a t^3 + t^3``, power rule checked in :mod:`fode.verification.symbolic`)."""
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    a = float(alpha)
    c3 = 6.0 / math.gamma(4.0 - a)

    def fun(t, y):
        return -y + c3 * t ** (3.0 - a) + t**3

    def jac(t, y):
        return np.array([[-1.0]])

    def exact_point(t):
        return [t**3]

    return Problem(name=f"forced-poly-a{a:g}", fun=fun, t_span=(0.0, float(T)), y0=np.array([0.0]),
                   alpha=a, exact_point=exact_point,
                   expected_order={"pi-rect": 1.0, "pece": 1 + a, "pi-trap": 2.0, "flmm-trap": 2.0},
                   note=(f"smooth solution t^3; integrand D^a y = 6 t^(3-a)/Gamma(4-a) is C^2: PECE "
                         f"min(2, 1+a) = {1 + a:g} (DFF 2004), implicit trapezoid and FLMM 2"), jac=jac)


def diethelm_ford_freed(alpha: float = 0.5, T: float = 1.0) -> Problem:
    """Diethelm-Ford-Freed (Numer. Algorithms 36, 2004, Example 1):
    ``D^a y = 40320/Gamma(9-a) t^(8-a) - 3 Gamma(5+a/2)/Gamma(5-a/2) t^(4-a/2) + 9/4 Gamma(a+1)
    + (3/2 t^(a/2) - t^4)^3 - y^(3/2)``, ``y(0) = 0``; exact ``t^8 - 3 t^(4+a/2) + 9/4 t^a``.

    ``y^(3/2)`` is taken as ``y |y|^(1/2)``: equal on the exact solution, which is the square
    ``(t^4 - 3/2 t^(a/2))^2``, and finite if a numerical value dips below 0.
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    a = float(alpha)
    c8 = 40320.0 / math.gamma(9.0 - a)
    c4 = 3.0 * math.gamma(5.0 + a / 2.0) / math.gamma(5.0 - a / 2.0)
    c0 = 9.0 / 4.0 * math.gamma(a + 1.0)

    def fun(t, y):
        src = c8 * t ** (8.0 - a) - c4 * t ** (4.0 - a / 2.0) + c0 + (1.5 * t ** (a / 2.0) - t**4) ** 3
        return src - y * np.sqrt(np.abs(y))

    def jac(t, y):
        return np.reshape(-1.5 * np.sqrt(np.abs(y)), (1, 1))

    def exact_point(t):
        return [t**8 - 3 * t ** (4 + mp.mpf(a) / 2) + mp.mpf(9) / 4 * t ** mp.mpf(a)]

    return Problem(name=f"dff-a{a:g}", fun=fun, t_span=(0.0, float(T)), y0=np.array([0.0]), alpha=a,
                   exact_point=exact_point,
                   expected_order={"pi-rect": 1.0, "pece": min(2.0, 1 + a), "pi-trap": 2.0, "flmm-trap": 2.0},
                   note=("y ~ 9/4 t^a is not smooth, but the integrand D^a y (powers t^(8-a), t^(4-a/2), 1) "
                         "is C^3: PECE min(2, 1+a) (DFF 2004), implicit trapezoid and FLMM 2; PECE reaches "
                         "its order late (competing h^1.5 and h^2 terms: EOC 1.29 at N=512, 1.43 at 4096)"),
                   jac=jac, n_steps=(256, 512, 1024, 2048, 4096, 8192), n_steps_quick=(512, 1024, 2048, 4096))


def multi_order_system(a: float = 0.6, T: float = 1.0) -> Problem:
    """Triangular multi-order system, orders ``(a, 1)``::

        D^a y1 = -y1,       y1(0) = 1   ->  y1 = E_a(-t^a)
        y2'    = y1 - y2,   y2(0) = 0   ->  y2 = int_0^t e^-(t-s) y1(s) ds
                                               = sum_k (-1)^k t^(ak+1) E_{1,ak+2}(-t)

    (Laplace: Y2 = Y1/(p+1), and p^(-ak-1)/(p+1) is the transform of t^(ak+1) E_{1,ak+2}(-t));
    the double series ``sum_{k,j} (-1)^(k+j) t^(ak+j+1)/Gamma(ak+j+2)`` is summed in mpmath.
    """
    if not 0.0 < a < 1.0:
        raise ValueError(f"a must be in (0, 1), got {a!r}")
    a = float(a)
    coeff_cache: dict[int, list] = {}

    def fun(t, y):
        return np.array([-y[0], y[0] - y[1]])

    def jac(t, y):
        return np.array([[-1.0, 0.0], [1.0, -1.0]])

    def y2_series(t):
        dps = mp.mp.dps
        if dps not in coeff_cache:  # Horner coefficients c[k][j] = (-1)^(k+j)/Gamma(ak+j+2)
            am = mp.mpf(a)
            rows, k = [], 0
            tmax = mp.mpf(T)
            while True:
                rows.append([(-1) ** (k + j) * mp.rgamma(am * k + j + 2) for j in range(int(3 * T) + dps + 10)])
                if k > 3 and tmax ** (am * k + 1) * mp.rgamma(am * k + 2) < mp.mpf(10) ** (-dps - 5):
                    break
                k += 1
            coeff_cache[dps] = rows
        total = mp.mpf(0)
        am = mp.mpf(a)
        for k, row in enumerate(coeff_cache[dps]):
            poly = mp.mpf(0)
            for c in reversed(row):
                poly = poly * t + c
            total += t ** (am * k + 1) * poly
        return total

    def exact_point(t):
        return [_ml(-(t**a), a, 1), y2_series(t)]

    return Problem(name=f"multi-order-({a:g},1)", fun=fun, t_span=(0.0, float(T)), y0=np.array([1.0, 0.0]),
                   alpha=(a, 1.0), exact_point=exact_point,
                   expected_order={"pi-rect": 1.0, "pece": 1 + a, "pi-trap": 1 + a, "flmm-trap": 1 + a},
                   note=(f"y1 ~ 1 - t^{a:g}/Gamma(1+a) drives y2: integrands ~ t^{a:g} in both components; "
                         f"the order-1 component's FLMM starting weights (exponent 0 only) do not cover "
                         f"t^{a:g}, so all trapezoid rules give 1+a"), jac=jac)


def _contact_parameters(a: float, m: float, K: float, F: float, v0: float):
    if not 0.0 < a < 1.0:
        raise ValueError(f"a must be in (0, 1), got {a!r}")
    if not (m > 0 and K > 0):
        raise ValueError(f"m and K must be > 0, got m={m!r}, K={K!r}")
    return float(a), 2.0 - float(a), float(K) / float(m)


def _contact_exact(a: float, m: float, K: float, F: float, v0: float):
    """(z, z', w) at s from DESIGN.md, with w = D^a z = (F - m z'')/K:
    z = v0 s E_{g,2}(-lam s^g) + (F/m) s^2 E_{g,3}(-lam s^g)
    z' = v0 E_{g,1}(-lam s^g) + (F/m) s E_{g,2}(-lam s^g)
    w = (F/K) (1 - E_{g,1}(-lam s^g)) + v0 s^(g-1) E_{g,g}(-lam s^g)
    (z'' = -lam v0 s^(g-1) E_{g,g} + (F/m) E_{g,1} by termwise differentiation, m lam/K = 1)."""
    g = 2.0 - a
    lam = K / m

    def point(s):
        if s == 0:
            return [mp.mpf(0), mp.mpf(v0), mp.mpf(0)]
        x = -lam * s**g
        e1, e2, e3, eg = _ml(x, g, 1), _ml(x, g, 2), _ml(x, g, 3), _ml(x, g, g)
        z = v0 * s * e2 + F / m * s**2 * e3
        v = v0 * e1 + F / m * s * e2
        w = F / K * (1 - e1) + v0 * s ** (g - 1) * eg
        return [z, v, w]

    return point


def contact_system(a: float = 0.5, m: float = 1.0, K: float = 1.0, F: float = 0.5, v0: float = 1.0,
                   T: float = 1.0) -> Problem:
    """Contact phase ``m z'' + K D^a z = F`` as the multi-order system of DESIGN.md, orders
    ``(1, 1, 1-a)``: ``z' = v``, ``v' = (F - K w)/m``, ``D^(1-a) w = v``, ``w(0) = 0``."""
    a, g, lam = _contact_parameters(a, m, K, F, v0)
    point = _contact_exact(a, m, K, F, v0)

    def fun(t, y):
        return np.array([y[1], (F - K * y[2]) / m, y[1]])

    def jac(t, y):
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -K / m], [0.0, 1.0, 0.0]])

    b = 1.0 - a
    return Problem(name=f"contact-system-a{a:g}", fun=fun, t_span=(0.0, float(T)),
                   y0=np.array([0.0, v0, 0.0]), alpha=(1.0, 1.0, b), exact_point=point,
                   expected_order={"pi-rect": 1.0, "pece": 1 + b, "pi-trap": 1 + b, "flmm-trap": 1 + b},
                   note=(f"w ~ v0 s^{b:g}/Gamma({2 - a:g}) drives v' = (F - K w)/m: integrand ~ s^(1-a) in the "
                         f"order-1 equation, not covered by its starting weights: order 1 + (1-a) = {1 + b:g} "
                         f"for all trapezoid rules"), jac=jac)


def contact_oscillator(a: float = 0.5, m: float = 1.0, K: float = 1.0, F: float = 0.5, v0: float = 1.0,
                       T: float = 1.0) -> Problem:
    """The same contact phase as the single-term oscillator
    ``D^(2-a) z = -lam z + (F/m) t^a/Gamma(1+a)``, ``z(0) = 0``, ``z'(0) = v0`` (lam = K/m;
    the Laplace transforms agree, see :mod:`fode.verification.symbolic`)."""
    a, g, lam = _contact_parameters(a, m, K, F, v0)
    point = _contact_exact(a, m, K, F, v0)
    cf = F / m / math.gamma(1.0 + a)

    def fun(t, y):
        return -lam * y + cf * t**a

    def jac(t, y):
        return np.array([[-lam]])

    return Problem(name=f"contact-oscillator-a{a:g}", fun=fun, t_span=(0.0, float(T)),
                   y0=np.array([[0.0], [v0]]), alpha=g, exact_point=lambda s: point(s)[:1],
                   expected_order={"pi-rect": 1.0, "pece": 1 + a, "pi-trap": 1 + a, "flmm-trap": 1 + a},
                   note=(f"order 2-a = {g:g}; the forcing t^{a:g} is in the integrand and outside the starting "
                         f"exponents {{0}} of order {g:g}: order 1 + a = {1 + a:g} for all trapezoid rules"),
                   jac=jac)


def catalogue() -> list[Problem]:
    """Every problem of the catalogue (fresh objects; each caches its own exact values)."""
    return [
        relaxation(0.3), relaxation(0.5), relaxation(0.8), relaxation(1.5),
        forced_ml(0.7), forced_polynomial(0.4), diethelm_ford_freed(0.5),
        multi_order_system(0.6), contact_system(0.5), contact_oscillator(0.5),
    ]


def get_problem(name: str) -> Problem:
    """The catalogue problem called ``name``."""
    probs = {p.name: p for p in catalogue()}
    if name not in probs:
        raise ValueError(f"name must be one of {sorted(probs)}, got {name!r}")
    return probs[name]


# --------------------------------------------------------------------------------------------
# independent check: the Volterra integral form by mpmath quadrature
# --------------------------------------------------------------------------------------------
def volterra_residual(problem: Problem, times: Sequence[float], dps: int = 20) -> float:
    """Largest ``|y_i(t) - taylor_i(t) - I^{a_i}[f_i(s, y(s))](t)|`` over components and ``times``,
    with the exact ``y`` and the fractional integral by mpmath quadrature (substitution
    ``s = t (1 - u^(1/a))`` removes the kernel singularity); ``f`` is evaluated in float64,
    so the residual is at best ~1e-15."""
    t0 = float(problem.t_span[0])
    orders = problem.orders
    y0 = np.atleast_2d(problem.y0) if np.ndim(problem.y0) == 2 else np.asarray(problem.y0)[None, :]
    worst = 0.0
    with mp.workdps(dps):
        for tv in times:
            tv = float(tv)
            h = tv - t0
            y_t = problem.exact(np.array([tv]))[:, 0]
            for i, a in enumerate(orders):
                am = mp.mpf(float(a))

                def integrand(u, i=i, am=am):
                    sv = float(tv - h * u ** (1 / am))
                    ys = problem.exact(np.array([min(max(sv, t0), tv)]))[:, 0]
                    return mp.mpf(float(problem.fun(sv, ys)[i]))

                integral = mp.mpf(h) ** am / (am * mp.gamma(am)) * mp.quad(integrand, [0, 1])
                taylor = y0[0, i] + (y0[1, i] * h if (a > 1 and y0.shape[0] > 1) else 0.0)
                worst = max(worst, abs(float(y_t[i] - taylor - integral)))
    return worst
