r"""Starting correction of the adaptive product trapezoid rule (issue 17; option
``starting_correction=True`` of an adaptive :func:`fode.solve` run).

Let ``Q_n[g]`` be the product trapezoid rule for ``I^a g (t_n)`` on the run's mesh. Its defect
for a power is known exactly,

    e_n(gamma) = I^a[s^gamma](t_n) - Q_n[s^gamma],   I^a[s^gamma](t) = Gamma(gamma+1) / Gamma(gamma+1+a) t^(gamma+a)

(``s = t - t0``; zero for ``gamma`` in {0, 1}, where the rule is exact). For any coefficients
``c``, ``y_n = y_0 + Q_n[f] + sum_k c_k e_n(gamma_k)`` has the error
``I^a[r](t_n) - Q_n[r](t_n)`` of the rule applied to ``r = f - sum_k c_k s^gamma_k``: the
scheme integrates ``r`` instead of ``f``, whatever ``c`` is, so ``c`` may change from step to
step with nothing retroactive. On a Caputo problem of order ``a`` with a smooth right-hand side,
``f(t, y(t)) - f_0`` is a sum of ``t^(k + l a)`` (:func:`.starting_weights.exponent_set`) plus
smoother terms; the powers below 1 make ``f''`` singular at ``t0`` and set the steps of the
plain rule everywhere. With ``c`` their coefficients, ``r`` starts like ``t^(1 + a)`` or
``t^(2 a)`` beyond the set, and the steps follow that (Lubich's starting weights, for the
convolution quadratures on a uniform grid, do the same: :mod:`.starting_weights`).

The exponents are those of the FLMMs' starting weights (:func:`.starting_weights.starting_exponents`,
``gamma <= 1``). ``c`` is refitted at every step: least squares (basis ``(s / tau)^gamma``,
``tau`` the newest fitted node) of ``f_j - f_0`` on the nodes with
``t_j - t0 <= REFIT (T - t0)``, at least the first ``K`` (``K`` the number of exponents, with
``gamma = 1``); while the run has fewer than ``K`` nodes the new one takes part (its weight joins
the stage's ``M1``). ``Q_n[s^gamma]`` comes from a second engine that takes the same steps on
``f = s^gamma`` (its own exact window and SOE moments). The error estimate is the engine's,
applied to ``r`` (``f`` less the fitted powers at the step's three nodes), so the controller sees
the corrected scheme's error. Measured in ``benchmarks/bench_starting_correction.py`` (the
prototype of this rule) and ``tests/test_starting_correction.py``.

The refit has a price where ``f(t, y(t)) - f_0`` has no such powers: the error that a later ``c``
leaves on the early steps (``c`` less the true coefficients, times ``t^gamma``, interpolated on
steps that were sized for the earlier ``c``) is not re-estimated, since those steps are taken.
There (true ``c`` zero) the fitted ``c`` is small but not zero, and the error at tight
tolerances rises (the README's figures, ``benchmarks/bench_starting_correction.py``
part (c)). Hence an option, for problems whose ``f`` has the ``t^(k a)`` start.

Which runs: ``pece`` and ``pi-trap`` with one fractional order in (0, 1) for every component
(the exponents are built from it; a forcing with its own powers ``t^b``, ``b`` outside the set,
is not corrected for them). The run takes the engine's array path, never the float paths or the
compiled loops of the ``fast`` extra (:mod:`.kernels.adaptive_scalar`,
:mod:`.kernels.adaptive_small`), which do not carry the correction: each step also costs the
power engine's step and the fit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .starting_weights import starting_exponents

__all__ = ["REFIT", "correction_exponents", "StartingCorrection"]

#: the fit's nodes: ``t_j - t0 <= REFIT (T - t0)`` (at least the first K)
REFIT = 0.2


def correction_exponents(a: float) -> np.ndarray:
    """The fitted exponents ``gamma > 0`` for order ``a`` (``gamma <= 1``, 1 included).

    Examples
    --------
    >>> from fode.solvers.starting_correction import correction_exponents
    >>> correction_exponents(0.3).tolist(), correction_exponents(0.5).tolist()
    ([0.3, 0.6, 0.9, 1.0], [0.5, 1.0])
    """
    g = starting_exponents([a])
    return np.array([float(x) for x in g if x > 0.0])


class _PowerSystem:
    """``D^a p_k = (t - t0)^gamma_k``, ``p_k(t0) = 0``: the reduced-system interface that
    :class:`.adaptive._Engine` reads, for the power engine."""

    def __init__(self, a: float, gammas: np.ndarray, t0: float):
        self.gammas = gammas
        self.t0 = t0
        self.n = self.m = gammas.size
        self.alpha = np.full(self.m, a)
        self.high = np.empty(0, dtype=np.intp)
        self.z0 = np.zeros(self.m)
        self.user_jac = None
        self.jac = None
        self.user_fun = self.fun

    def fun(self, t: float, z: np.ndarray) -> np.ndarray:
        return np.maximum(t - self.t0, 0.0) ** self.gammas

    def lift(self, f: np.ndarray, z: np.ndarray) -> np.ndarray:
        return f


class StartingCorrection:
    """The correction of one engine (``eng``, one fractional order ``a``): :meth:`prepare`
    before a step's stage, :meth:`residual_shift` after it, :meth:`commit` with the engine's."""

    def __init__(self, eng: Any, engine_type: Any, span: float, rtol: float):
        a = float(eng.alpha[0])
        self.a = a
        self.t0 = float(eng.t0)
        self.fit_gammas = correction_exponents(a)
        self.K = self.fit_gammas.size
        # the powers whose defect is not zero: the power engine's components
        keep = [k for k, g in enumerate(self.fit_gammas.tolist()) if g != 1.0]
        self.defect_index = np.array(keep, dtype=np.intp)
        gammas = self.fit_gammas[self.defect_index]
        self.exact = np.array([math.gamma(g + 1.0) / math.gamma(g + 1.0 + a) for g in gammas.tolist()])
        self.powers = engine_type(
            _PowerSystem(a, gammas, self.t0),
            "pece",
            np.zeros(gammas.size),
            corrector_iterations=1,
            span=span,
            rtol=rtol,
            atol=np.full(gammas.size, np.inf),
        )
        self.powers.set_start(self.t0)
        self._pending: dict[tuple[float, int | None], Any] = {}
        self.F0 = np.array(eng.F[0], dtype=float)
        # running sums over the nodes 1..m of phi phi^T and phi (f - f_0), phi = s^gamma (unscaled)
        self._gram = [np.zeros((self.K, self.K))]
        self._rhs = [np.zeros((self.K, self.F0.size))]

    def _power_step(self, T: float, j: int | None) -> Any:
        key = (T, j)
        step = self._pending.get(key)
        if step is None:
            step = self._pending[key] = self.powers.attempt(T, j)
        return step

    def prepare(self, eng: Any, T: float, j: int | None) -> tuple[np.ndarray, np.ndarray, tuple]:
        """``(dbase, dc1, state)`` of the step to ``T``: the correction ``sum_k c_k e(gamma_k)``
        without the new node's part (added to the stage's known part), the weight of ``f(T) -
        f_0`` in it (added to ``M1``; nonzero only while the new node is fitted) and what
        :meth:`residual_shift` needs."""
        n, t0 = eng.n, self.t0
        s_T = T - t0
        e = np.zeros(self.K)  # the defects e(gamma) at T: exact minus the power engine's step
        q = self._power_step(T, j).y
        e[self.defect_index] = self.exact * s_T ** (self.fit_gammas[self.defect_index] + self.a) - q
        s_nodes = eng.t[1 : n + 1] - t0
        m = max(min(self.K, n), int(np.searchsorted(s_nodes, REFIT * s_T, side="right")))
        implicit = m < self.K  # (fewer than K nodes: the new one is fitted too)
        g = self.fit_gammas[: min(self.K, m + 1)] if implicit else self.fit_gammas
        F0 = self.F0
        if not implicit:  # the normal equations of the nodes 1..m, from their running sums
            tau = float(s_nodes[m - 1])
            d = tau**-g
            c = np.linalg.solve(self._gram[m] * d[:, None] * d[None, :], self._rhs[m] * d[:, None])
            return (e * d) @ c, np.zeros_like(F0), (c, g, tau, None, False, n)
        s_fit = np.append(s_nodes[:m], s_T)
        tau = float(s_fit[-1])
        P = np.linalg.pinv((s_fit[:, None] / tau) ** g[None, :])
        G = (e[: g.size] / tau**g) @ P  # the weights of f_j - f_0 on the fitted nodes
        known = eng.F[1 : m + 1] - F0
        dbase = G[:m] @ known - G[-1] * F0
        return dbase, np.zeros_like(F0) + G[-1], (P, g, tau, known, True, n)

    def residual_shift(
        self, eng: Any, state: tuple, T: float, f: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(fit(T) - fit(t_n), fit(t_n) - fit(t_(n-1)))``, ``fit = sum_k c_k (s/tau)^gamma_k``
        with this step's ``c``: subtracted from ``f(T) - f_n`` and the previous slope, they make
        the estimate the one of ``r``."""
        P, g, tau, known, implicit, n = state
        c = P @ np.vstack([known, f - self.F0]) if implicit else P  # (explicit: P is c)
        s = np.array([eng.t[n - 1] if n > 0 else eng.t[0], eng.t[n], T]) - self.t0
        vals = ((s / tau)[:, None] ** g[None, :]) @ c
        return vals[2] - vals[1], vals[1] - vals[0]

    def shifted(
        self, eng: Any, state: tuple, T: float, f: np.ndarray, f_used: np.ndarray, prev: Any
    ) -> tuple:
        """``(f, f_used, prev)`` of the estimate shifted to ``r`` (:meth:`residual_shift`); the
        first step's (``prev`` None: the embedded rectangle rule of ``f`` itself) unshifted."""
        if prev is None:
            return f, f_used, None
        d_new, d_prev = self.residual_shift(eng, state, T, f)
        return f - d_new, f_used - d_new, prev._replace(slope=prev.slope - d_prev)

    def commit(self, step: Any) -> None:
        self.powers.commit(self._power_step(step.T, step.j))
        self._pending.clear()
        phi = (step.T - self.t0) ** self.fit_gammas
        self._gram.append(self._gram[-1] + np.outer(phi, phi))
        self._rhs.append(self._rhs[-1] + np.outer(phi, np.asarray(step.f) - self.F0))
