"""Product-integration schemes on a uniform grid: ``pi-rect``, ``pece``, ``pi-trap``.

All three discretise the Volterra form ``y(t) = T(t) + I^a f(t)`` (see :mod:`.weights`):

* ``pi-rect``  explicit rectangle rule, order 1;
* ``pece``     fractional Adams-Bashforth-Moulton (Diethelm, Ford, Freed 2002): rectangle
               predictor, trapezoid corrector, ``corrector_iterations`` corrections
               (P(EC)^m E); order ``min(2, 1 + a)`` on smooth solutions;
* ``pi-trap``  implicit trapezoid rule solved by Newton's method (Garrappa 2010), for stiff
               problems; same order as ``pece``.

History sums use :class:`.history.OnlineConvolution` (``O(N log^2 N)``). Each scheme also
re-takes its last step with a shortened length (``retake``), with the weights of that exact
non-uniform step, which is how events are located.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .history import OnlineConvolution
from .newton import NewtonStats, solve_implicit_stage
from .problem import CaputoProblem
from .weights import pi_weights_at, rectangle_weights, trapezoid_first_correction, trapezoid_weights

__all__ = ["UniformScheme", "PIRectangle", "PECE", "PITrapezoid"]


def _per_component(func: Callable[[float, int], np.ndarray], alpha: np.ndarray, n_total: int) -> np.ndarray:
    """Stack ``func(a, n_total)`` into columns, computing once per distinct order."""
    out = np.empty((n_total, alpha.size))
    for a in np.unique(alpha):
        out[:, alpha == a] = func(float(a), n_total)[:, None]
    return out


class UniformScheme:
    """Common machinery: grid, kernels, history, step and re-take."""

    name = ""
    kernels_needed: tuple[str, ...] = ()

    def __init__(self, prob: CaputoProblem, h: float, n_steps: int, *, block: int = 64, **options):
        self.prob = prob
        self.h = h
        self.N = n_steps
        self.alpha = prob.alpha
        self.stats = NewtonStats()
        self.options = options
        self.hpow = h ** prob.alpha
        kernels = np.empty((len(self.kernels_needed), n_steps + 1, prob.alpha.size))
        for i, name in enumerate(self.kernels_needed):  # filled in place: no stacked copy
            kernels[i] = self._kernel(name)
        self.conv = OnlineConvolution(kernels, block=block)
        self.y00 = prob.y0[0].copy()
        self.slope = prob.slope
        self.c0 = self.hpow * _per_component(trapezoid_weights, self.alpha, 1)[0]

    # -- kernels -----------------------------------------------------------------------
    def _kernel(self, name: str) -> np.ndarray:
        N1 = self.N + 1
        if name == "rect":  # K_m = h^a b_{m-1}, K_0 unused
            K = np.zeros((N1, self.alpha.size))
            K[1:] = _per_component(rectangle_weights, self.alpha, self.N)
        elif name == "trap":
            K = _per_component(trapezoid_weights, self.alpha, N1)
        else:  # pragma: no cover - programming error
            raise KeyError(name)
        K *= self.hpow
        return K

    def taylor(self, t: float) -> np.ndarray:
        if self.slope is None:
            return self.y00
        return self.y00 + (t - self.prob.t0) * self.slope

    # -- stepping ----------------------------------------------------------------------
    def start(self, f0: np.ndarray) -> None:
        """Push ``f(t0, y0)``; fold the initial-condition polynomial into every history row,
        and give the trapezoid kernel its first-node correction."""
        self.conv.push(0, f0)
        self._fold_taylor()
        if "trap" in self.kernels_needed:
            k = self.kernels_needed.index("trap")
            corr = _per_component(trapezoid_first_correction, self.alpha, self.N + 1)
            corr *= self.hpow * f0
            self.conv.H[k] += corr

    def _fold_taylor(self) -> None:
        """``H[k, n] += T(t_n)`` so that a step reads ``T(t_n) + history`` in one value."""
        H = self.conv.H
        H += self.y00
        if self.slope is not None:
            H += (self.h * np.arange(self.N + 1))[:, None] * self.slope

    def step(self, n: int, t: float, y_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Compute ``y_n``, ``f_n`` (not pushed). Returns ``(y, f, ok)``."""
        raise NotImplementedError

    def commit(self, n: int, f: np.ndarray) -> None:
        self.conv.push(n, f)

    # -- re-taking the last step with another length -------------------------------------
    def _nonuniform_weights(self, n: int, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Weights at ``T`` for nodes ``t_0 .. t_{n-1}`` (rect: ``(n, ncomp)``, trap: ``(n+1, ncomp)``)."""
        nodes = self.prob.t0 + self.h * np.arange(n)
        T = max(T, nodes[-1])  # rounding must not make the last interval negative
        rect = np.empty((n, self.alpha.size))
        trap = np.empty((n + 1, self.alpha.size))
        for a in np.unique(self.alpha):
            r, tr = pi_weights_at(nodes, T, float(a))
            rect[:, self.alpha == a] = r[:, None]
            trap[:, self.alpha == a] = tr[:, None]
        return rect, trap

    def retake(self, n: int, T: float, y_prev: np.ndarray) -> np.ndarray:
        """``y(T)`` by the scheme for a last step from ``t_{n-1}`` to ``T`` (exact weights)."""
        raise NotImplementedError

    @property
    def F(self) -> np.ndarray:
        return self.conv.F


class PIRectangle(UniformScheme):
    name = "pi-rect"
    kernels_needed = ("rect",)

    def step(self, n, t, y_prev):
        y = self.conv.current(n)[0]
        f = self.prob.fun(t, y)
        self.stats.nfev += 1
        return y, f, True

    def retake(self, n, T, y_prev):
        rect, _ = self._nonuniform_weights(n, T)
        return self.taylor(T) + np.einsum("jc,jc->c", rect, self.F[:n])


class PECE(UniformScheme):
    name = "pece"
    kernels_needed = ("rect", "trap")

    def __init__(self, prob, h, n_steps, *, corrector_iterations: int = 1, **options):
        if int(corrector_iterations) != corrector_iterations or corrector_iterations < 1:
            raise ValueError(f"corrector_iterations must be an integer >= 1, got {corrector_iterations!r}")
        self.mu = int(corrector_iterations)
        super().__init__(prob, h, n_steps, **options)

    def step(self, n, t, y_prev):
        fun = self.prob.fun
        yp, base = self.conv.current(n)  # initial-condition polynomial already folded in
        y = base + self.c0 * fun(t, yp)
        for _ in range(self.mu - 1):
            y = base + self.c0 * fun(t, y)
        f = fun(t, y)
        self.stats.nfev += self.mu + 1
        return y, f, True

    def retake(self, n, T, y_prev):
        rect, trap = self._nonuniform_weights(n, T)
        Fp = self.F[:n]
        tay = self.taylor(T)
        yp = tay + np.einsum("jc,jc->c", rect, Fp)
        base = tay + np.einsum("jc,jc->c", trap[:-1], Fp)
        y = base + trap[-1] * self.prob.fun(T, yp)
        for _ in range(self.mu - 1):  # the grid step's corrections: a full-length re-take is the grid value
            y = base + trap[-1] * self.prob.fun(T, y)
        return y


class PITrapezoid(UniformScheme):
    name = "pi-trap"
    kernels_needed = ("trap",)

    def __init__(self, prob, h, n_steps, *, jac=None, newton_tol: float = 1e-12, **options):
        if jac is not None and not callable(jac):
            raise ValueError("jac must be a callable jac(t, y) returning an (n, n) array, or None")
        if not (0 < newton_tol < 1e-2):
            raise ValueError(f"newton_tol must be in (0, 1e-2), got {newton_tol!r}")
        self.jac = jac
        self.newton_tol = float(newton_tol)
        super().__init__(prob, h, n_steps, **options)
        self.scale = float(np.max(np.abs(prob.y0)))  # the size of the initial data (may be 0)

    def _implicit(self, t, base, c, guess):
        return solve_implicit_stage(self.prob.fun, t, base, c, guess, self.jac, self.stats,
                                    tol=self.newton_tol, scale=self.scale)

    def step(self, n, t, y_prev):
        base = self.conv.current(n)[0]
        return self._implicit(t, base, self.c0, y_prev)

    def retake(self, n, T, y_prev):
        _, trap = self._nonuniform_weights(n, T)
        base = self.taylor(T) + np.einsum("jc,jc->c", trap[:-1], self.F[:n])
        y, _, _ = self._implicit(T, base, trap[-1], y_prev)
        return y
