"""``flmm-trap``: trapezoidal convolution quadrature with starting weights (Lubich 1986).

The weights ``omega_k`` of ``I^a`` are the Taylor coefficients of the generating function
``((1 + z) / (2 (1 - z)))^a`` (the trapezoidal rule's ``delta(z) = 2 (1-z)/(1+z)`` raised to
``-a``). Alone they give order ``1 + a`` on solutions behaving like ``t^a``; the *starting
weights* ``w_{n,j}`` (``j = 0..s``) restore order 2 by making the rule exact for ``t^gamma``,
``gamma`` in ``A = {k + l a < 1}``:

    sum_{j=0}^{s} w_{n,j} j^gamma = Gamma(gamma+1)/Gamma(gamma+1+a) n^(gamma+a) - sum_{j=0}^{n} omega_{n-j} j^gamma

(in units of the step). The matrix ``V[gamma, j] = j^gamma`` is badly conditioned for small
``a`` (Diethelm, Ford, Ford, Weilbeer 2006): it is inverted in 50-digit mpmath, and ``A`` is
capped at ``MAX_STARTING_EXPONENTS`` (for ``a < 0.25`` the omitted exponents lower the order
near ``t0``). The first ``s`` steps are coupled and solved together (scipy ``root``), later
steps by Newton's method on ``y_n = base + h^a omega_0 f(t_n, y_n)``.

A shortened last step (event location) has no convolution-quadrature weights; it is re-taken
with the product trapezoid rule on the stored values (order ``min(2, 1 + a)`` at the event).
"""
from __future__ import annotations

import mpmath
import numpy as np
import scipy.optimize
import scipy.signal
from scipy.special import gamma

from .pi_methods import PITrapezoid, _per_component

__all__ = ["FLMMTrapezoid", "cq_trapezoid_weights", "starting_exponents", "starting_weights"]

MAX_STARTING_EXPONENTS = 4


def cq_trapezoid_weights(alpha: float, n: int) -> np.ndarray:
    """``omega_0 .. omega_{n-1}``: coefficients of ``((1+z)/(2(1-z)))^alpha``."""
    k = np.arange(1, n, dtype=float)
    u = np.concatenate([[1.0], np.cumprod((k - 1 + alpha) / k)])  # (1-z)^(-a)
    v = np.concatenate([[1.0], np.cumprod((alpha - k + 1) / k)])  # (1+z)^a
    return scipy.signal.fftconvolve(u, v)[:n] / 2.0**alpha


def starting_exponents(alpha: float) -> np.ndarray:
    """The exponent set ``{k + l alpha < 1}``, smallest first, at most ``MAX_STARTING_EXPONENTS``."""
    vals = set()
    for k in range(2):
        for l in range(int(1 / alpha) + 2):
            g = k + l * alpha
            if g < 1 - 1e-12:
                vals.add(round(g, 14))
    return np.array(sorted(vals)[:MAX_STARTING_EXPONENTS])


def starting_weights(alpha: float, omega: np.ndarray) -> np.ndarray:
    """``w[n, j]`` for ``n = 0..len(omega)-1``, ``j = 0..s`` (step units)."""
    gam = starting_exponents(alpha)
    s1 = gam.size
    mpmath.mp.dps = 50
    V = mpmath.matrix(s1, s1)
    for r, g in enumerate(gam):
        for j in range(s1):
            V[r, j] = mpmath.mpf(j) ** mpmath.mpf(g) if j > 0 else (1 if g == 0 else 0)
    Vinv = np.array((V**-1).tolist(), dtype=float)
    n_total = omega.size
    nn = np.arange(n_total, dtype=float)
    rhs = np.empty((n_total, s1))
    for r, g in enumerate(gam):
        powers = nn**g
        powers[0] = 1.0 if g == 0 else 0.0
        quad = scipy.signal.fftconvolve(omega, powers)[:n_total]
        exact = gamma(g + 1) / gamma(g + 1 + alpha) * nn ** (g + alpha)
        rhs[:, r] = exact - quad
    rhs[0] = 0.0
    return rhs @ Vinv.T


class FLMMTrapezoid(PITrapezoid):
    """Trapezoidal FLMM; ``retake``/Newton come from :class:`PITrapezoid`."""

    name = "flmm-trap"
    kernels_needed = ("cq",)

    def _kernel(self, name):
        if name != "cq":
            return super()._kernel(name)
        return _per_component(cq_trapezoid_weights, self.alpha, self.N + 1) * self.hpow

    def __init__(self, prob, h, n_steps, **options):
        super().__init__(prob, h, n_steps, **options)
        self.omega0 = self.conv.K[0, 0].copy()  # h^a omega_0 per component
        self.c0 = self.omega0
        self.W = None  # starting weights (N+1, s+1, n) scaled by h^a
        self.s = 0

    def start(self, f0):
        N1 = self.N + 1
        n = self.alpha.size
        per_order = {}
        s = 0
        for a in np.unique(self.alpha):
            omega = cq_trapezoid_weights(float(a), N1)
            per_order[a] = starting_weights(float(a), omega)
            s = max(s, per_order[a].shape[1] - 1)
        W = np.zeros((N1, s + 1, n))
        for a, w in per_order.items():
            W[:, : w.shape[1], self.alpha == a] = w[:, :, None]
        self.W = W * self.hpow
        self.s = min(s, self.N)
        self.conv.push(0, f0)
        self._fold_taylor()
        if self.s > 0:
            self._solve_starting_block(f0)
        else:
            self._add_starting_terms()

    def _solve_starting_block(self, f0):
        """Solve for ``y_1..y_s`` together: they all enter every starting-weight sum."""
        s, n, h = self.s, self.alpha.size, self.h
        t = self.prob.t0 + h * np.arange(s + 1)
        omega = self.conv.K[0]  # (N+1, n), scaled
        fun = self.prob.fun
        tay = np.array([self.taylor(ti) for ti in t])

        def residual(flat):
            Y = flat.reshape(s, n)
            F = np.vstack([f0] + [np.asarray(fun(t[i + 1], Y[i]), dtype=float) for i in range(s)])
            self.stats.nfev += s
            res = np.empty((s, n))
            for m in range(1, s + 1):
                conv = np.einsum("jc,jc->c", omega[m::-1][: m + 1], F[: m + 1])
                res[m - 1] = Y[m - 1] - tay[m] - conv - np.einsum("jc,jc->c", self.W[m, : s + 1], F)
            return res.ravel()

        guess = np.tile(self.y00, s)
        sol = scipy.optimize.root(residual, guess, method="hybr", options={"xtol": 1e-14})
        Y = sol.x.reshape(s, n)
        self._start_values = Y
        self._start_ok = bool(sol.success) or np.max(np.abs(residual(sol.x))) < 1e-12 * (1 + np.max(np.abs(Y)))

    def _add_starting_terms(self):
        """Once ``f_0..f_s`` are known, add ``sum_j w_{n,j} f_j`` to every later history."""
        Fs = self.conv.F[: self.s + 1]
        self.conv.H[0] += np.einsum("njc,jc->nc", self.W[:, : self.s + 1], Fs)

    def step(self, n, t, y_prev):
        if n <= self.s:
            if not self._start_ok:
                return y_prev, y_prev, False
            y = self._start_values[n - 1]
            f = np.asarray(self.prob.fun(t, y), dtype=float)
            self.stats.nfev += 1
            return y, f, True
        return super().step(n, t, y_prev)

    def commit(self, n, f):
        super().commit(n, f)
        if n == self.s:
            self._add_starting_terms()
