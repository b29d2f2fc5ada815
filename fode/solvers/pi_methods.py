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

import math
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


_DONE = "The solver successfully reached the end of the integration interval."


def _nonfinite_message(t: float, n: int) -> str:
    return (f"the solution became non-finite at t = {t:.10g} (diverging or finite-time blow-up); "
            f"the {n - 1} steps before it are kept")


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
        rows = np.empty((n_steps + 1, len(self.kernels_needed), prob.alpha.size))  # the history's layout
        for i, name in enumerate(self.kernels_needed):  # filled in place: no stacked copy
            rows[:, i] = self._kernel(name)
        self.conv = OnlineConvolution(rows.transpose(1, 0, 2), block=block)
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

    def sync(self) -> None:
        """Make the history complete for every step taken (a fast path may defer folds)."""

    def advance(self, k: int, stop: int, Y: np.ndarray, times: np.ndarray,
                monitor: Callable[[int], bool] | None = None) -> tuple[int, int, str]:
        """Take steps ``k .. stop-1`` into ``Y`` (rows ``< k`` hold the values so far).

        After each accepted step ``monitor(n)`` (if given) may return ``True`` to stop. Returns
        ``(last, status, message)``: the last row computed, and ``status`` 0 (done), 1 (stopped
        by ``monitor`` after row ``last``) or -1 (failed: ``last`` is the last good row).
        """
        t0, h, N, t_end = float(times[0]), self.h, len(times) - 1, float(times[-1])
        for n in range(k, stop):
            t = t0 + h * n if n != N else t_end  # = times[n] (no list of the grid: memory)
            y, f, ok = self.step(n, t, Y[n - 1])
            if not ok:
                return n - 1, -1, f"Newton iteration did not converge at t = {t:.10g}; steps before it are kept"
            # one reduction: a NaN or infinity anywhere in y makes the sum non-finite (a
            # non-finite f_n shows in y_{n+1}, whose step then stops)
            if not math.isfinite(y.sum()) and not np.all(np.isfinite(y)):  # (huge finite values can overflow the sum)
                return n - 1, -1, _nonfinite_message(t, n)
            Y[n] = y
            self.commit(n, f)
            if monitor is not None and monitor(n):
                return n, 1, ""
        return stop - 1, 0, _DONE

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

    # -- the one-component fast path -----------------------------------------------------
    #: steps whose ``f`` values are folded into the history together (one small matrix
    #: product per group instead of one fold per step; inside a group the few pending terms
    #: are added as Python floats)
    GROUP = 4

    def advance(self, k, stop, Y, times, monitor=None):
        """As :meth:`UniformScheme.advance`; one component runs on Python floats.

        Per step: read the complete history row ``(rect, trap)`` of step ``n``, add the pending
        terms of the current group, predict, correct, evaluate. The stored values ``f_j`` of a
        group are folded into the later rows of their block at the group's end; a finished
        block goes to the level sums of :class:`.history.OnlineConvolution`. The arithmetic is
        that of :meth:`step`/``push`` summed in another order (equal to rounding).
        """
        if self.alpha.size != 1:
            return super().advance(k, stop, Y, times, monitor)
        conv = self.conv
        N, r = self.N, conv.block
        G = min(self.GROUP, r)
        Hf = conv.H_rows.reshape(-1)  # row n: [rect, trap]
        F1 = conv.F[:, 0]
        Kr = conv.K[0, : G + 1, 0].tolist()
        Kt = conv.K[1, : G + 1, 0].tolist()
        M = self._group_matrix(G)
        fun = self.prob.fun
        c0 = float(self.c0[0])
        mu1 = self.mu - 1
        t0, h, t_end = float(times[0]), self.h, float(times[-1])
        Yc = Y[:, 0]
        arr = np.array
        gs = k  # first step whose f is not folded yet (the history is complete before it)
        pend: list[float] = []
        r0 = k - k % G
        rows = Hf[2 * r0:2 * (r0 + G)].tolist()  # this group's history rows, as floats
        status, message, last = 0, _DONE, stop - 1
        nfev = 0
        for n in range(k, stop):
            t = t0 + h * n if n != N else t_end  # = times[n]
            i = 2 * (n - r0)
            hr = rows[i]
            ht = rows[i + 1]
            p = n - gs
            for j in range(p):  # the group's pending terms
                fj = pend[j]
                hr += Kr[p - j] * fj
                ht += Kt[p - j] * fj
            fp = fun(t, arr((hr,)))
            try:
                fp = fp[0]
            except (TypeError, IndexError):  # a scalar
                pass
            y = ht + c0 * fp
            for _ in range(mu1):
                fc = fun(t, arr((y,)))
                try:
                    fc = fc[0]
                except (TypeError, IndexError):
                    pass
                y = ht + c0 * fc
            nfev += 1 + mu1
            if y - y != 0.0:  # NaN or infinite (a non-finite f_{n-1} shows here)
                status, message, last = -1, _nonfinite_message(t, n), n - 1
                break
            fv = fun(t, arr((y,)))
            nfev += 1
            try:
                fv = float(fv[0])
            except (TypeError, IndexError):
                fv = float(fv)
            Yc[n] = y
            F1[n] = fv
            pend.append(fv)
            q = n + 1
            if q % G == 0:
                if len(pend) == G:  # a whole group: one product into the rest of its block
                    end = min(q - (q - 1) % r + r - 1, N + 1)  # the end of n's block
                    if end > q:
                        Hf[2 * q:2 * end] += M[: 2 * (end - q)] @ arr(pend)
                else:
                    self._gs = gs
                    self._fold_pending(n)
                pend = []
                gs = q
                if q % r == 0:
                    conv.close_block(q)
                rows = Hf[2 * q:2 * (q + G)].tolist()
                r0 = q
            if monitor is not None:
                self._gs, self._done = gs, n
                if monitor(n):
                    status, message, last = 1, "", n
                    break
                if self._gs != gs:  # the monitor synchronised the history: re-read this group
                    gs, pend = self._gs, []
                    rows = Hf[2 * r0:2 * (r0 + G)].tolist()
        self.stats.nfev += nfev
        self._gs = gs
        self._fold_pending(last)
        return last, status, message

    def _group_matrix(self, G: int) -> np.ndarray:
        """``M[2 d + c, i] = K_c[d + G - i]``: row ``g + G + d`` of kernel ``c`` gains ``M @ f[g:g+G]``."""
        key = ("group", G)
        cached = getattr(self, "_group_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        r = self.conv.block
        lags = np.arange(r)[:, None] + G - np.arange(G)[None, :]  # (r, G), >= 1
        Kpad = np.zeros((r + G + 1, 2))
        m = min(r + G + 1, self.N + 1)
        Kpad[:m] = self.conv.K[:2, :m, 0].T
        M = np.ascontiguousarray(Kpad[lags].transpose(0, 2, 1).reshape(2 * r, G))
        self._group_cache = (key, M)
        return M

    def _fold_pending(self, upto: int) -> None:
        """Fold ``f_j`` for ``_gs <= j <= upto`` into the later rows of their block, one by one."""
        conv = self.conv
        for j in range(getattr(self, "_gs", upto + 1), upto + 1):
            end = min(j - j % conv.block + conv.block, self.N + 1)
            if j + 1 < end:
                conv.H_rows[j + 1:end] += conv.K_rows[1:end - j] * conv.F[j]
        self._gs = upto + 1

    def sync(self):
        done = getattr(self, "_done", None)
        if done is not None and getattr(self, "_gs", done + 1) <= done:
            self._fold_pending(done)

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
