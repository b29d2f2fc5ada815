"""``flmm-trap``, ``flmm-bdf2``: order-2 convolution quadratures with starting weights (Lubich 1986).

The weights ``omega_k`` of ``I^a`` are the Taylor coefficients of the generating function
``((1 + z) / (2 (1 - z)))^a`` (trapezoidal rule, ``flmm-trap``) or ``(3/2 - 2z + z^2/2)^(-a)``
(BDF2, ``flmm-bdf2``). Alone they give order ``1 + a`` on solutions behaving like ``t^a``; the
*starting weights* ``w_{n,j}`` (``j = 0..s``, :mod:`.starting_weights`) make the rule exact for
``t^gamma``, ``gamma`` in Lubich's set ``A = {k + sum_i l_i a_i <= 1}`` built from all the
system's orders, which restores order 2 at every ``t_n``:

    y_n = T(t_n) + h^a (sum_{j=0}^{n} omega_{n-j} f_j + sum_{j=0}^{s} w_{n,j} f_j).

Order at small ``a``. ``A`` has about ``1/a`` exponents and the matrix ``V[gamma, j] = j^gamma``
of the starting-weight systems becomes a badly conditioned Muntz-Vandermonde matrix
(``||V^{-1}||_1`` = 8e4 for ``a = 0.2``, 5e12 for ``a = 0.1``, 1e37 for ``a = 0.05`` with all of
``A``; Diethelm, Ford, Ford, Weilbeer 2006). The exponents used are the smallest ones of ``A``
that keep ``||V^{-1}||_1 <= MAX_INVERSE_NORM`` (1e7), so that float64 rounding stays at its own
level in the starting sums; when some ``gamma* < 1`` is left out the order at ``T`` is
``1 + gamma*`` (:func:`flmm_order`). All of ``A`` fits for ``a >= 0.15``: order 2 (for
``a = 0.2`` the measured EOC rises slowly, 1.52 -> 1.75 from N = 64 to 4096, because the
left-over terms ``h^(2+ka)`` separate from ``h^2`` only like ``h^a``). Below: ``a = 0.1`` uses
``{0, .1, ..., .5}``, order 1.6 (EOC measured 1.39-1.44 at N = 64..4096), ``a = 0.05``
``{0, .05, ..., .2}``, order 1.25 (EOC 1.16-1.17). With ``gamma <= 1`` (not ``< 1``) this is
also the set of Garrappa's FLMM2, whose results these reproduce to the printed digits at
``a = 0.5``.

The first ``s`` steps are coupled (every starting sum contains ``f_1..f_s``) and solved
together by Newton's method on the ``s n`` unknowns; later steps by a simplified Newton
iteration whose Jacobian ``I - h^a omega_0 J`` is kept from step to step and refreshed only
when the iteration stops contracting.

A shortened last step (event location) has no convolution-quadrature weights; it is re-taken
with the product trapezoid rule on the stored values (order ``min(2, 1 + a)`` at the event).

Stiffness: the trapezoidal rule is A-stable but not L-stable. On a stiff problem whose initial
layer the step does not resolve (``D^0.7 y = -1e5 y`` with ``h = 0.01``) the solution stays
bounded but carries a slowly decaying ``(-1)^n`` oscillation; ``pi-trap``, whose weights are
positive, and ``flmm-bdf2`` (:class:`FLMMBDF2`, the BDF2 generating function) damp it. Use one
of those for such problems.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal

from .. import starting_weights as _sw
from ..kernels import compiled_rhs, implicit_advance
from ..kernels.flmm import CONVERGED, FAILED, REFRESH, newton_verdict
from ..newton import numerical_jacobian
from ..starting_weights import MAX_INVERSE_NORM, exponent_set, flmm_order
from .base import _per_component
from .pi_trap import PITrapezoid

__all__ = [
    "FLMMTrapezoid",
    "FLMMBDF2",
    "cq_trapezoid_weights",
    "cq_bdf2_weights",
    "starting_exponents",
    "starting_weights",
    "exponent_set",
    "flmm_order",
    "MAX_INVERSE_NORM",
]


def cq_trapezoid_weights(alpha: float, n: int) -> np.ndarray:
    """``omega_0 .. omega_{n-1}``: coefficients of ``((1+z)/(2(1-z)))^alpha``."""
    k = np.arange(1, n, dtype=float)
    u = np.concatenate([[1.0], np.cumprod((k - 1 + alpha) / k)])  # (1-z)^(-a)
    v = np.concatenate([[1.0], np.cumprod((alpha - k + 1) / k)])  # (1+z)^a
    return scipy.signal.fftconvolve(u, v)[:n] / 2.0**alpha


def cq_bdf2_weights(alpha: float, n: int) -> np.ndarray:
    """``omega_0 .. omega_{n-1}``: coefficients of ``(3/2 - 2z + z^2/2)^(-alpha)``.

    ``3/2 - 2z + z^2/2 = (3/2)(1 - z)(1 - z/3)``, so the weights are the convolution of the
    coefficients of ``(1-z)^(-a)`` and ``(1-z/3)^(-a)``, scaled by ``(3/2)^(-a)``.
    """
    k = np.arange(1, n, dtype=float)
    u = np.concatenate([[1.0], np.cumprod((k - 1 + alpha) / k)])  # (1-z)^(-a)
    v = u * 3.0 ** -np.arange(n, dtype=float)  # (1-z/3)^(-a)
    cut = min(n, 80)  # 3^-k u_k is below 1e-36 beyond: a short direct convolution
    return np.convolve(u, v[:cut])[:n] * 1.5**-alpha


def starting_exponents(orders, kind: str = "trap") -> np.ndarray:
    """The starting exponents used for a system of ``orders``: the smallest exponents of
    :func:`exponent_set` (``gamma <= 1``) whose weights stay accurate in float64."""
    return _sw.starting_exponents(orders, kind)


def starting_weights(alpha: float, omega: np.ndarray, exponents=None, kind: str = "trap") -> np.ndarray:
    """``w[n, j]`` for ``n = 0..len(omega)-1``, ``j = 0..s`` (step units), exact for ``t^gamma``,
    ``gamma`` in ``exponents`` (default: :func:`starting_exponents` of ``alpha``); ``omega`` must
    be the ``kind`` rule's weights."""
    gam = starting_exponents(alpha, kind) if exponents is None else np.asarray(exponents, dtype=float)
    return _sw.starting_weights(alpha, omega, gam, kind)


class FLMMTrapezoid(PITrapezoid):
    """Trapezoidal FLMM; the event re-take comes from :class:`PITrapezoid`."""

    name = "flmm-trap"
    kernels_needed = ("cq",)
    cq_weights = staticmethod(cq_trapezoid_weights)
    cq_kind = "trap"

    def _kernel(self, name):
        if name != "cq":
            return super()._kernel(name)
        K = _per_component(self.cq_weights, self.alpha, self.N + 1)
        K *= self.hpow
        return K

    def __init__(self, prob, h, n_steps, **options):
        super().__init__(prob, h, n_steps, **options)
        self.omega0 = self.conv.K[0, 0].copy()  # h^a omega_0 per component
        self.c0 = self.omega0
        self.W = None  # starting weights (N+1, s+1, n) scaled by h^a
        self.s = 0
        self._lu = None  # kept factor of I - diag(c0) J for the steps after the start
        self._eta = 1.0  # contraction estimate theta / (1 - theta) of the last iteration

    def start(self, f0):
        N1 = self.N + 1
        n = self.alpha.size
        exponents = starting_exponents(self.alpha, self.cq_kind)[:N1]  # N + 1 nodes: at most N + 1
        self.exponents = exponents
        per_order = {}
        for a in np.unique(self.alpha):
            omega = self.cq_weights(float(a), N1)
            per_order[a] = starting_weights(float(a), omega, exponents, self.cq_kind)
        s = exponents.size - 1
        W = np.zeros((N1, s + 1, n))
        for a, w in per_order.items():
            W[:, :, self.alpha == a] = w[:, :, None]
        self.W = W * self.hpow
        self.s = s
        self.conv.push(0, f0)
        self._fold_taylor()
        if self.s > 0:
            self._solve_starting_block(f0)
        else:
            self._add_starting_terms()

    def _jacobian(self, t, y, f):
        if self.jac is None:
            J = numerical_jacobian(self.prob.fun, t, y, f, self.scale)
            self.stats.nfev += y.size
        else:
            J = np.atleast_2d(np.asarray(self.jac(t, y), dtype=float))
            if J.shape != (y.size, y.size):
                raise ValueError(
                    f"jac(t, y) must return an array of shape ({y.size}, {y.size}), got {J.shape}"
                )
        self.stats.njev += 1
        return J

    def _solve_starting_block(self, f0):
        """Solve for ``y_1..y_s`` together by Newton's method: they all enter every starting
        sum, ``y_m = T(t_m) + sum_{j<=m} h^a omega_{m-j} f_j + sum_{j<=s} h^a w_{m,j} f_j``."""
        s, n, h = self.s, self.alpha.size, self.h
        t = self.prob.t0 + h * np.arange(s + 1)
        omega = self.conv.K[0]  # (N+1, n), scaled
        fun = self.prob.fun
        # C[m-1, j] (m = 1..s, j = 0..s): the coefficient of f_j in y_m, per component
        C = np.zeros((s, s + 1, n))
        for m in range(1, s + 1):
            C[m - 1, : m + 1] = omega[m::-1]
            C[m - 1] += self.W[m]
        tay = np.array([self.taylor(ti) for ti in t[1:]])
        known = tay + C[:, 0] * f0  # the t0 terms
        Y = np.tile(self.y00, (s, 1))
        F = np.array([np.asarray(fun(t[i + 1], Y[i]), dtype=float) for i in range(s)])
        self.stats.nfev += s
        ref = max(self.scale, 1e-300)
        ok, last = False, np.inf
        for _ in range(30):
            G = Y - known - np.einsum("mjc,jc->mc", C[:, 1:], F)
            J = [self._jacobian(t[j + 1], Y[j], F[j]) for j in range(s)]
            M = np.eye(s * n)
            for m in range(s):
                for j in range(s):
                    M[m * n : (m + 1) * n, j * n : (j + 1) * n] -= C[m, j + 1][:, None] * J[j]
            delta = -scipy.linalg.solve(M, G.ravel(), check_finite=False).reshape(s, n)
            Y = Y + delta
            F = np.array([np.asarray(fun(t[i + 1], Y[i]), dtype=float) for i in range(s)])
            self.stats.nfev += s
            size = float(np.max(np.abs(delta)))
            ref = max(ref, float(np.max(np.abs(Y))))
            if not np.isfinite(size):
                break
            if size <= self.newton_tol * ref or (size >= 0.5 * last and size <= 1e-10 * ref):
                ok = True  # converged, or stalled at the rounding level of the coupled system
                break
            last = size
        self._start_values = Y
        self._start_ok = ok

    def _add_starting_terms(self):
        """Once ``f_0..f_s`` are known, add ``sum_j w_{n,j} f_j`` to every later history."""
        Fs = self.conv.F[: self.s + 1]
        self.conv.H[0] += np.einsum("njc,jc->nc", self.W[:, : self.s + 1], Fs)

    def _factor(self, t, y, f):
        M = np.eye(y.size) - self.c0[:, None] * self._jacobian(t, y, f)
        self._lu = float(M[0, 0]) if y.size == 1 else scipy.linalg.lu_factor(M, check_finite=False)

    def _solve(self, G):
        if self.alpha.size == 1:
            return G / self._lu
        return scipy.linalg.lu_solve(self._lu, G, check_finite=False)

    def _newton(self, t, base, y):
        """Simplified Newton on ``y = base + h^a omega_0 f(t, y)`` with the kept factor. It stops
        when the estimated error ``eta |delta|`` (``eta = theta / (1 - theta)``, ``theta`` the
        contraction rate, from the previous step on the first iteration; Hairer and Wanner,
        Solving ODEs II, IV.8) is below ``newton_tol`` times the solution's size: the rule of
        :func:`fode.solvers.kernels.flmm.newton_verdict`, which the compiled loop applies too."""
        fun, c, tol = self.prob.fun, self.c0, self.newton_tol
        scalar = self.alpha.size == 1
        f = np.asarray(fun(t, y), dtype=float)
        nfev = 1
        if self._lu is None:
            self._factor(t, y, f)
        eta = max(self._eta, 1e-16) ** 0.8
        last = 0.0
        refreshed = False
        for _ in range(30):
            if scalar:  # float arithmetic: no array reductions
                d = -(y[0] - base[0] - c[0] * f[0]) / self._lu
                y = np.array([y[0] + d])
                size, ref = abs(d), max(abs(y[0]), self.scale, 1e-300)
            else:
                delta = -self._solve(y - base - c * f)
                y = y + delta
                size = float(np.abs(delta).max())
                ref = max(float(np.abs(y).max()), self.scale, 1e-300)
            f = np.asarray(fun(t, y), dtype=float)
            nfev += 1
            verdict, eta = newton_verdict(size, last, eta, refreshed, tol, ref)
            if verdict == CONVERGED:
                self._eta = eta
                self.stats.nfev += nfev
                return y, f, True
            if verdict == FAILED:
                break
            last = size
            if verdict == REFRESH:  # not contracting: refresh the Jacobian once
                self._factor(t, y, f)
                refreshed, last, eta = True, 0.0, 1.0
        self.stats.nfev += nfev
        self._eta = 1.0
        return y, f, False

    def advance(self, k, stop, Y, times, monitor=None):
        plain = monitor is None and self.jac is None
        fast = compiled_rhs(self.prob.fun) if plain else None  # a numba fun (fast extra)
        if fast is None:
            return super().advance(k, stop, Y, times, monitor)
        return implicit_advance(self, fast, k, stop, Y, times, super().advance, kept_factor=True)

    def step(self, n, t, y_prev):
        if n <= self.s:
            if not self._start_ok:
                return y_prev, y_prev, False
            y = self._start_values[n - 1]
            f = np.asarray(self.prob.fun(t, y), dtype=float)
            self.stats.nfev += 1
            return y, f, True
        base = self.conv.current(n)[0]
        return self._newton(t, base, y_prev.copy())

    def commit(self, n, f):
        super().commit(n, f)
        if n == self.s:
            self._add_starting_terms()


class FLMMBDF2(FLMMTrapezoid):
    """Second-order BDF convolution quadrature (Lubich 1986) with starting weights of its own.

    Order 2 like ``flmm-trap`` (same exponent rule), but its generating function
    ``(3/2 - 2z + z^2/2)^(-a)`` has no zero on the unit circle: the stiff components are
    damped (L-stable behaviour), so an unresolved initial layer (``D^0.7 y = -1e5 y`` at
    ``h = 0.01``) leaves no oscillation.
    """

    name = "flmm-bdf2"
    cq_weights = staticmethod(cq_bdf2_weights)
    cq_kind = "bdf2"
