"""``pece``: the fractional Adams-Bashforth-Moulton predictor-corrector (Diethelm, Ford, Freed 2002).

The formula, once for both faces (:func:`correct`): from the rectangle predictor ``y^P``,
``m`` corrections ``y <- B + c f(T, y)`` by the product trapezoid rule (P(EC)^m E), ``B`` the
known part of the trapezoid sum and ``c`` the weight of ``f(T)``. The uniform driver
(:class:`PECE`: its step and its re-taken step) and :class:`fode.CaputoStepper` call it; the
one-component fast path of :meth:`PECE.advance` is the same arithmetic on Python floats.

On a non-uniform grid (a step of any length, under error control) a step is
:func:`pece_stage` (the corrector repeated while it still moves ``y`` by more than a tenth of
the tolerance) and its local error estimate :func:`pece_error` (the interpolation term of
:func:`..control.interpolation_error` plus the corrector's defect); :class:`fode.CaputoStepper`
calls both.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..control import MAX_CORRECTIONS
from ..kernels import compiled_rhs, pece_advance
from ..problem import check_fun_output, unchecked
from .base import _DONE, GROWTH_FACTOR, GROWTH_STEPS, UniformScheme, _nonfinite_message
from .interval import PreviousInterval

__all__ = ["PECE", "correct", "pece_stage", "pece_error"]

#: a right-hand side ``fun(t, y)``, a weight (one per component or one for all), ``(y, f)``
Rhs = Callable[[float, np.ndarray], np.ndarray]
Coef = np.ndarray | float
Pair = tuple[np.ndarray, np.ndarray]


def correct(fun: Rhs, T: float, y_pred: np.ndarray, base: np.ndarray, c: Coef, corrections: int = 1) -> Pair:
    """The PECE corrector: ``y = base + c f(T, y_prev)``, ``corrections`` times from the predictor.

    Returns ``(y, f(T, y_pred))`` (the predictor's evaluation, which the error estimates use);
    ``f(T, y)`` of the result is the caller's final E.
    """
    fp = fun(T, y_pred)
    y = base + c * fp
    for _ in range(corrections - 1):
        y = base + c * fun(T, y)
    return y, fp


def pece_stage(
    fun: Rhs,
    T: float,
    y_pred: np.ndarray,
    base: np.ndarray,
    c: Coef,
    inv_scale: Coef | None = None,
    max_corrections: int = MAX_CORRECTIONS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """One non-uniform ``pece`` step from the predictor ``y_pred``: :func:`correct` once and
    the final evaluation (P E C E); under error control (``inv_scale``, the per-unit-step weight
    over the tolerance scale ``atol + rtol |y_n|``) the corrector is repeated, at most
    ``max_corrections`` times in all, while the next correction would still move ``y`` by more
    than a tenth of the (weighted) tolerance, ``max |c (f(T, y) - f_used)| inv_scale > 0.1``, and
    the corrections contract (each under half the previous one): P (EC)^m E.

    Returns ``(y, f(T, y), y_used, f_used, nfev)``: ``f_used = f(T, y_used)`` the last
    corrector input (the defect of :func:`pece_error` is ``c (f_used - f(T, y))``; ``y_used`` is
    the predictor when the corrector ran once) and the number of evaluations of ``fun``."""
    y, f_used = correct(fun, T, y_pred, base, c)
    f = fun(T, y)
    y_used = y_pred
    nfev = 2
    if inv_scale is None:
        return y, f, y_used, f_used, nfev
    with np.errstate(over="ignore", invalid="ignore"):
        size = float(np.max(np.abs(c * (f - f_used)) * inv_scale))
        for _ in range(max_corrections - 1):
            if not size > 0.1:
                break
            y_next = base + c * f
            f_next = fun(T, y_next)
            nfev += 1
            y_used, f_used, y, f = y, f, y_next, f_next
            new = float(np.max(np.abs(c * (f - f_used)) * inv_scale))
            if not new < 0.5 * size:
                break
            size = new
    return y, f, y_used, f_used, nfev


def pece_error(
    y: np.ndarray,
    y_pred: np.ndarray,
    f: np.ndarray,
    f_n: np.ndarray,
    f_used: np.ndarray,
    c: np.ndarray | float,
    h: float,
    prev: PreviousInterval | None,
) -> np.ndarray:
    """The local error estimate of a non-uniform ``pece`` step to ``T = t_n + h`` (derived in
    :mod:`fode.solvers.stepper`): where the previous interval ``prev`` is known, the
    interpolation term of the corrector plus its defect, ``prev.interpolation(f - f_n, h) + c
    (f_used - f)``; on the first step after a lower terminal (``prev`` None, or the components
    of unknown slope) the embedded rectangle rule ``y - y_pred`` (``= c (f_used - f_n)`` to
    rounding)."""
    if prev is None:
        return y - y_pred
    est = prev.interpolation(f - f_n, h)
    est += c * (f_used - f)
    return prev.first_step(est, y - y_pred) if prev.gaps else est


class PECE(UniformScheme):
    r"""Fractional Adams-Bashforth-Moulton predictor-corrector (``"pece"``), Diethelm, Ford and
    Freed (2002): P(EC)\ :sup:`m` E, order :math:`\min(2, 1 + \alpha)` on smooth solutions.

    The rectangle predictor :math:`y^P_n` (as :class:`PIRectangle`), then ``m`` corrections by
    the trapezoid rule

    .. math::

        y_n = T(t_n) + h^\alpha \Big( \sum_{j=0}^{n-1} c_{n-j} f_j
              + (A_{n,0} - c_n) f_0 + c_0 f(t_n, y_n^{\mathrm{prev}}) \Big),

    :math:`c_k` and :math:`A_{n,0}` of :func:`.weights.trapezoid_weights` and
    :func:`.weights.trapezoid_first_correction`, :math:`y_n^{\mathrm{prev}}` the predictor
    or the previous correction.

    Parameters
    ----------
    prob, h, n_steps, block, **options
        As :class:`UniformScheme`.
    corrector_iterations : int, optional
        Number ``m`` of corrections, an integer >= 1, default 1.

    Raises
    ------
    ValueError
        If ``corrector_iterations`` is not an integer >= 1.
    """

    name = "pece"
    kernels_needed = ("rect", "trap")

    def __init__(self, prob, h, n_steps, *, corrector_iterations: int = 1, **options):
        if int(corrector_iterations) != corrector_iterations or corrector_iterations < 1:
            raise ValueError(f"corrector_iterations must be an integer >= 1, got {corrector_iterations!r}")
        self.mu = int(corrector_iterations)
        super().__init__(prob, h, n_steps, **options)

    explicit = True

    def step(self, n, t, y_prev):
        fun = self.prob.fun
        yp, base = self.conv.current(n)  # initial-condition polynomial already folded in
        y, fp = correct(fun, t, yp, base, self.c0, self.mu)
        f = fun(t, y)
        self.stats.nfev += self.mu + 1
        self._predicted = (yp, fp)
        if n == 1:  # the secant of the first step (fode.solve's small-order check)
            self.first_secant = self._secant(y - yp, f - fp)
        return y, f, True

    def _step_amplification(self, n, y, f, y_prev):
        # the secant between the predictor's and the last evaluation of the step, both at t_n;
        # A = b_0 L (c_0 L)^m
        yp, fp = self._predicted
        mu, L = self._secant(y - yp, f - fp)
        b0 = self._b0()
        return b0 * mu, b0 * L * (float(np.max(self.c0)) * L) ** self.mu

    @property
    def amplification_power(self) -> int:  # type: ignore[override]
        return self.mu + 1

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
        block goes to the level sums of :class:`.history.fft.OnlineConvolution`. The arithmetic is
        that of :meth:`step`/``push`` summed in another order (equal to rounding).
        """
        fast = None if monitor is not None else compiled_rhs(self.prob.fun)  # a numba fun (fast extra)
        if fast is not None:
            growth = (GROWTH_FACTOR, GROWTH_STEPS)
            return pece_advance(self, fast, k, stop, Y, times, _DONE, _nonfinite_message, growth)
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
        # fun's value is checked here as by problem.checked_rhs (inlined: one call less per
        # evaluation on this hot path)
        fun = unchecked(self.prob.fun)
        check, ndarray, one, f64 = check_fun_output, np.ndarray, (1,), np.dtype(float)
        c0 = float(self.c0[0])
        mu1 = self.mu - 1
        t0, h, t_end = float(times[0]), self.h, float(times[-1])
        Yc = Y[:, 0]
        arr = np.array
        gs = k  # first step whose f is not folded yet (the history is complete before it)
        pend: list[float] = []
        r0 = k - k % G
        rows = Hf[2 * r0 : 2 * (r0 + G)].tolist()  # this group's history rows, as floats
        status, message, last = 0, _DONE, stop - 1
        nfev = 0
        ay_prev = abs(float(Yc[k - 1]))  # the growth test of UniformScheme.advance, on floats
        flagged = 0
        b0 = float(self.hpow[0]) / math.gamma(float(self.alpha[0]) + 1.0)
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
            if fp.__class__ is not ndarray or fp.shape != one or fp.dtype is not f64:
                fp = check(fp, 1, t)
            fp = fp[0]
            y = ht + c0 * fp
            for _ in range(mu1):
                fc = fun(t, arr((y,)))
                if fc.__class__ is not ndarray or fc.shape != one or fc.dtype is not f64:
                    fc = check(fc, 1, t)
                y = ht + c0 * fc[0]
            nfev += 1 + mu1
            if y - y != 0.0:  # NaN or infinite (a non-finite f_{n-1} shows here)
                status, message, last = -1, _nonfinite_message(t, n), n - 1
                break
            fv = fun(t, arr((y,)))
            nfev += 1
            if fv.__class__ is not ndarray or fv.shape != one or fv.dtype is not f64:
                fv = check(fv, 1, t)
            fv = float(fv[0])
            ay = abs(y)
            if n == 1:  # the secant of the first step (fode.solve's small-order check)
                self.first_secant = (0.0, abs((fv - fp) / (y - hr)) if y != hr else 0.0)
            if ay > 2.0 * ay_prev:  # test (1); the secant of (2) and (3): predictor to last value
                J = (fv - fp) / (y - hr) if y != hr else 0.0
                A = b0 * abs(J) * (c0 * abs(J)) ** self.mu
                flagged = flagged + 1 if (b0 * J < 1.0 and A > GROWTH_FACTOR) else 0
                if flagged == GROWTH_STEPS:
                    last, status, message = self._unstable_stop(n, t, arr((y,)), Y, A)
                    break
            else:
                flagged = 0
            ay_prev = ay
            Yc[n] = y
            F1[n] = fv
            pend.append(fv)
            q = n + 1
            if q % G == 0:
                if (
                    len(pend) == G
                ):  # a whole group: one product into its own later rows and the rest of its block
                    end = min(q - (q - 1) % r + r - 1, N + 1)  # the end of n's block
                    g0 = q - G
                    Hf[2 * g0 : 2 * end] += M[: 2 * (end - g0)] @ arr(pend)
                else:
                    self._gs = gs
                    self._fold_pending(n)
                pend = []
                gs = q
                if q % r == 0:
                    conv.close_block(q)
                rows = Hf[2 * q : 2 * (q + G)].tolist()
                r0 = q
            if monitor is not None:
                self._gs, self._done = gs, n
                if monitor(n, t):
                    status, message, last = 1, "", n
                    break
                if self._gs != gs:  # the monitor synchronised the history: re-read this group
                    gs, pend = self._gs, []
                    rows = Hf[2 * r0 : 2 * (r0 + G)].tolist()
        self.stats.nfev += nfev
        self._gs = gs
        self._fold_pending(last)
        return last, status, message

    def _group_matrix(self, G: int) -> np.ndarray:
        """``M[2 e + c, i] = K_c[e - i]`` (zero for ``e <= i``): row ``g + e`` of kernel ``c`` gains
        ``(M @ f[g:g+G])[2 e + c]``, for the group's own later rows and the rest of its block."""
        key = ("group", G)
        cached = getattr(self, "_group_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        r = self.conv.block
        lags = np.arange(r)[:, None] - np.arange(G)[None, :]  # (r, G)
        Kpad = np.zeros((r + 1, 2))
        m = min(r + 1, self.N + 1)
        Kpad[:m] = self.conv.K[:2, :m, 0].T
        Kpad[0] = 0.0  # lag 0 is the step's own value: not history
        M = Kpad[np.clip(lags, 0, None)] * (lags >= 1)[:, :, None]  # (r, G, 2)
        M = np.ascontiguousarray(M.transpose(0, 2, 1).reshape(2 * r, G))
        self._group_cache = (key, M)
        return M

    def _fold_pending(self, upto: int) -> None:
        """Fold ``f_j`` for ``_gs <= j <= upto`` into the later rows of their block, one by one."""
        conv = self.conv
        for j in range(getattr(self, "_gs", upto + 1), upto + 1):
            end = min(j - j % conv.block + conv.block, self.N + 1)
            if j + 1 < end:
                conv.H_rows[j + 1 : end] += conv.K_rows[1 : end - j] * conv.F[j]
        self._gs = upto + 1

    def sync(self):
        done = getattr(self, "_done", None)
        if done is not None and getattr(self, "_gs", done + 1) <= done:
            self._fold_pending(done)

    def retake(self, n, T, y_prev):
        s_rect, s_trap, w_T = self._retake_sums(n, T)
        tay = self.taylor(T)
        # the grid step's corrections: a full-length re-take is the grid value
        return correct(self.prob.fun, T, tay + s_rect, tay + s_trap, w_T, self.mu)[0]
