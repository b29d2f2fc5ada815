r"""Compiled time loop of one-component ``pece`` on a uniform grid (the ``fast`` extra).

The same arithmetic as the Python fast path of :meth:`fode.solvers.schemes.pece.PECE.advance`
(Diethelm, Ford, Freed 2002: rectangle predictor, ``m`` trapezoid corrections), for a ``fun``
compiled by numba: per step read the complete history row ``(rect, trap)`` of step ``n``,
predict, correct, evaluate, and fold ``f_n`` into the later rows of its block of the online
convolution (:class:`fode.solvers.history.fft.OnlineConvolution`: the direct part of the
Hairer-Lubich-Schlichte splitting). At a block end the level that the block completes is
added by direct sums inside the loop when it is small (:mod:`.levels`); for a larger one the
loop returns to Python, which adds it by FFT (``close_block``) and calls the loop again. The growth test
and the non-finite stop are those of ``PECE.advance``; sums are taken in another order (equal
to rounding).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .jit import Kernel, signature, steps_signature
from .levels import (
    BLOCK_END,
    DIRECT_MAX,
    Outcome,
    eval_rows,
    keep_step_rows,
    level_direct,
    run_blocks,
    uniform_grid,
)

__all__ = ["pece_advance", "pece_scalar_steps", "pece_system_steps"]

# codes returned by the step kernels
DONE, NONFINITE, UNSTABLE, BAD_OUTPUT = 0, 2, 3, 4  # and levels.BLOCK_END (1)


def _growth_count(flagged, b0_mu, A, factor):
    """The counter of the growth test of ``UniformScheme.advance``: ``flagged + 1`` when the
    step grows while ``b_0 mu < 1`` and ``A > factor``, else 0."""
    if b0_mu < 1.0 and A > factor:
        return flagged + 1
    return 0


growth_count_kernel = Kernel(_growth_count, signature("i8", "i8 f8 f8 f8"), inline=True)


def _squared_norm(y):
    """``(|y|^2, every entry finite)``."""
    s = 0.0
    finite = True
    for i in range(y.size):
        s += y[i] * y[i]
        if y[i] - y[i] != 0.0:
            finite = False
    return s, finite


squared_norm_kernel = Kernel(_squared_norm, signature("f8 b1", "f8[::1]"), inline=True)


def finish(
    scheme: Any,
    code: int,
    n: int,
    stop: int,
    t: float,
    done_message: str,
    nonfinite_message: Callable[[float, int], str],
    Y: np.ndarray,
    y: np.ndarray,
    A: float,
) -> tuple[int, int, str]:
    """``(last, status, message)`` of ``UniformScheme.advance`` from a step kernel's ``code``
    at step ``n`` (time ``t``); ``Y`` the solution so far, ``y`` the value of an unstable or failed step, ``A`` the last
    growth estimate."""
    if code == DONE:
        return stop - 1, 0, done_message
    if code == NONFINITE:
        return n - 1, -1, nonfinite_message(t, n)
    if code == UNSTABLE:
        return scheme._unstable_stop(n, t, y, Y, A)
    scheme.prob.fun(t, y)  # BAD_OUTPUT: the checked fun raises the ValueError
    raise RuntimeError(f"fun returned an array of the wrong shape at t = {t:.10g}")  # pragma: no cover


def _pece_scalar_steps(
    fun, n, stop, Y, F, H, K, c0, mu, t0, h, N, t_end, b0, block, direct_max, growth, state
):  # fmt: skip
    """Steps ``n .. stop-1`` of one-component P(EC)^mu E until a block ends; returns
    ``(code, n)``. ``H``, ``K``: the history and kernel rows flattened (row ``m`` is
    ``[rect, trap]`` at ``2 m``, ``2 m + 1``); levels up to ``direct_max`` products are added
    here (:func:`.levels.level_direct`); ``growth = (factor, steps)`` of the growth test;
    ``state`` carries ``[|y_prev|, flagged, nfev, secant of step 1, A, y]`` between calls."""
    ay_prev = state[0]
    flagged = int(state[1])
    nfev = 0
    code = DONE
    x = np.empty(1)  # the argument of fun, refilled for every call (fun's value is read at once)
    y = 0.0
    A = 0.0
    while n < stop:
        t = t0 + h * n if n != N else t_end
        hr = H[2 * n]
        ht = H[2 * n + 1]
        x[0] = hr
        v = fun(t, x)
        if v.shape[0] != 1:
            code = BAD_OUTPUT
            y = hr
            break
        fp = v[0]
        y = ht + c0 * fp
        bad = False
        for _ in range(mu - 1):
            x[0] = y
            v = fun(t, x)
            if v.shape[0] != 1:
                bad = True
                break
            y = ht + c0 * v[0]
        if bad:
            code = BAD_OUTPUT
            break
        nfev += mu
        if y - y != 0.0:  # NaN or infinite
            code = NONFINITE
            break
        x[0] = y
        v = fun(t, x)
        if v.shape[0] != 1:
            code = BAD_OUTPUT
            break
        fv = v[0]
        nfev += 1
        ay = abs(y)
        if n == 1:
            state[3] = abs((fv - fp) / (y - hr)) if y != hr else 0.0
        if ay > 2.0 * ay_prev:
            J = (fv - fp) / (y - hr) if y != hr else 0.0
            A = b0 * abs(J) * (c0 * abs(J)) ** mu
            flagged = _growth_count(flagged, b0 * J, A, growth[0])
            if flagged == growth[1]:
                code = UNSTABLE
                break
        else:
            flagged = 0
        ay_prev = ay
        Y[n] = y
        F[n] = fv
        end = min(n - n % block + block, N + 1)
        for q in range(n + 1, end):  # the two kernels' rows (keep_step's fold, unrolled)
            H[2 * q] += K[2 * (q - n)] * fv
            H[2 * q + 1] += K[2 * (q - n) + 1] * fv
        n += 1
        if n % block == 0 and n < stop and not level_direct(n, H, K, F, 2, block, N, direct_max):
            code = BLOCK_END  # an FFT level: Python adds it
            break
    state[0] = ay_prev
    state[1] = flagged
    state[2] += nfev
    state[4] = A
    state[5] = y
    return code, n


pece_scalar_steps = Kernel(
    _pece_scalar_steps, steps_signature("f8[:] f8[:] f8[::1] f8[::1] f8 i8 f8 f8 i8 f8 f8 i8 i8 f8x2 f8[::1]")
)


def _secant_into(dy, df, out, at):
    """``out[at], out[at + 1] = (mu, L)`` of ``PECE._secant``: ``<df, dy> / |dy|^2`` and
    ``|df| / |dy|`` (0 and 0 where ``dy = 0``)."""
    d2 = 0.0
    dfdy = 0.0
    ff = 0.0
    for i in range(dy.size):
        d2 += dy[i] * dy[i]
        dfdy += df[i] * dy[i]
        ff += df[i] * df[i]
    if not d2 > 0.0:
        out[at] = 0.0
        out[at + 1] = 0.0
    else:
        out[at] = dfdy / d2
        out[at + 1] = math.sqrt(ff / d2)


def _growth_test(y, f, Y_ref, F_ref, i, s_prev, flagged, A, b0, c_max, power, growth, sec):
    """The non-finite stop and the growth test of ``UniformScheme.advance`` after an explicit
    system step to ``y``, ``f``: ``(code, |y|^2, flagged, A)``, ``code`` ``NONFINITE``,
    ``UNSTABLE`` (``growth[1]`` flagged steps in a row) or ``DONE``. Where ``|y|^2 > 4
    |y_prev|^2`` the amplification ``A = b_0 L (c_max L)^power`` comes from the secant ``(mu, L)``
    of ``(y - Y_ref[i], f - F_ref[i])`` (rows read only then; ``sec`` a work pair; pi-rect:
    ``power = 0``, the previous step; pece: the predictor, ``power = mu``)."""
    s, finite = _squared_norm(y)
    if not (s - s == 0.0) and not finite:
        return NONFINITE, s, flagged, A
    if s > 4.0 * s_prev:
        _secant_into(y - Y_ref[i], f - F_ref[i], sec, 0)
        L = sec[1]
        A = b0 * L * (c_max * L) ** power
        flagged = _growth_count(flagged, b0 * sec[0], A, growth[0])
        if flagged == growth[1]:
            return UNSTABLE, s, flagged, A
    else:
        flagged = 0
    return DONE, s, flagged, A


def _end_step(n, y, f, Y, F, H, K, nk, block, N, stop, direct_max, Y_ref, F_ref, i, s_prev, flagged, A, b0, c_max, power, growth, sec, ybuf):  # fmt: skip
    """The end of an explicit system step ``n`` to ``y``, ``f`` (pece and pi-rect): the
    non-finite stop and the growth test (:func:`_growth_test`; ``ybuf = y`` where it stops
    ``UNSTABLE``), then, where they pass, the step kept (:func:`.levels.keep_step_rows`, ``nk``
    kernels). Returns ``(code, |y|^2 or s_prev where it stops, flagged, A, n + 1 or n where it
    stops)``; ``code`` ``DONE``, ``BLOCK_END`` (an FFT level, for Python), ``NONFINITE`` or
    ``UNSTABLE``."""
    code, s, flagged, A = _growth_test(
        y, f, Y_ref, F_ref, i, s_prev, flagged, A, b0, c_max, power, growth, sec
    )
    if code != DONE:
        if code == UNSTABLE:
            ybuf[:] = y
        return code, s_prev, flagged, A, n
    code = keep_step_rows(n, y, f, Y, F, H, K, nk, block, N, stop, direct_max)
    return code, s, flagged, A, n + 1


def _pece_system_steps(
    fun, n, stop, Y, F, H, K, c0, mu, t0, h, N, t_end, b0, c0max, block, direct_max, growth, state, ybuf
):  # fmt: skip
    """Steps ``n .. stop-1`` of P(EC)^mu E for ``nc`` components (as ``UniformScheme.advance``
    with ``PECE.step``: ``f`` is evaluated before the non-finite test, the growth test uses the
    Euclidean norm and the secant of predictor and last value) until a block ends; returns
    ``(code, n)``. History rows flattened: row ``m`` is ``[rect_0..rect_{nc-1}, trap_0..]`` at
    ``2 nc m``. ``state`` carries ``[|y_prev|^2, flagged, nfev, secant mu and L of step 1, A,
    sq, sq]``; ``ybuf`` receives ``y`` of an unstable or failed step."""
    nc = c0.size
    w = 2 * nc
    s_prev = state[0]
    flagged = int(state[1])
    nfev = 0
    code = DONE
    A = 0.0
    x = np.empty(nc)
    yp = np.empty(nc)
    base = np.empty(nc)
    fp = np.empty(nc)
    yp1, fp1 = yp.reshape(1, nc), fp.reshape(1, nc)  # the predictor and its f as one-row views
    y = np.empty(nc)
    f = np.empty(nc)
    sec = np.empty(2)
    while n < stop:
        t = t0 + h * n if n != N else t_end
        for i in range(nc):
            yp[i] = H[w * n + i]
            base[i] = H[w * n + nc + i]
            x[i] = yp[i]
        v = fun(t, x)
        if v.shape[0] != nc:
            code = BAD_OUTPUT
            ybuf[:] = yp
            break
        for i in range(nc):
            fp[i] = v[i]
            y[i] = base[i] + c0[i] * fp[i]
        bad = False
        for _ in range(mu - 1):
            x[:] = y
            v = fun(t, x)
            if v.shape[0] != nc:
                bad = True
                break
            for i in range(nc):
                y[i] = base[i] + c0[i] * v[i]
        if bad:
            code = BAD_OUTPUT
            ybuf[:] = x
            break
        if not eval_rows(fun, t, y, x, f):
            code = BAD_OUTPUT
            ybuf[:] = y
            break
        nfev += mu + 1
        if n == 1:
            _secant_into(y - yp, f - fp, state, 3)
        code, s_prev, flagged, A, n = _end_step(
            n, y, f, Y, F, H, K, 2, block, N, stop, direct_max, yp1, fp1, 0, s_prev, flagged, A, b0, c0max, mu,
            growth, sec, ybuf,
        )  # fmt: skip
        if code != DONE:  # BLOCK_END: an FFT level, Python adds it; else the run stops
            break
    state[0] = s_prev
    state[1] = flagged
    state[2] += nfev
    state[5] = A
    return code, n


secant_kernel = Kernel(_secant_into, signature("void", "f8[::1] f8[::1] f8[::1] i8"))

end_step_kernel = Kernel(
    _end_step,
    signature(
        "i8 f8 i8 f8 i8",
        "i8 f8[::1] f8[::1] f8[:,:] f8[:,:] f8[::1] f8[::1] i8 i8 i8 i8 i8 f8[:,:] f8[:,:] i8 f8 i8 f8 f8 f8 i8 f8x2"
        " f8[::1] f8[::1]",
    ),
    inline=True,
)

growth_test_kernel = Kernel(
    _growth_test,
    signature("i8 f8 i8 f8", "f8[::1] f8[::1] f8[:,:] f8[:,:] i8 f8 i8 f8 f8 f8 i8 f8x2 f8[::1]"),
    inline=True,
)

pece_system_steps = Kernel(
    _pece_system_steps,
    steps_signature(
        "f8[:,:] f8[:,:] f8[::1] f8[::1] f8[::1] i8 f8 f8 i8 f8 f8 f8 i8 i8 f8x2 f8[::1] f8[::1]"
    ),
)


def pece_advance(
    scheme: Any, fun: Any, k: int, stop: int, Y: np.ndarray, times: np.ndarray,
    done_message: str, nonfinite_message: Callable[[float, int], str], growth: tuple[float, int],
    *, compiled: bool = True,
) -> Outcome:  # fmt: skip
    """:meth:`PECE.advance <fode.solvers.schemes.pece.PECE.advance>` (no monitor) by the kernel
    of one component or of a system: steps ``k .. stop-1`` of ``scheme`` into ``Y``; returns
    ``(last, status, message)`` as that method does. ``fun`` is the numba function
    (:func:`.jit.compiled_rhs`); ``compiled=False`` runs the kernel's source as Python (the
    reference)."""
    conv, H, K, N, t0, h, t_end = uniform_grid(scheme, times)
    ends = (conv.block, DIRECT_MAX, (float(growth[0]), int(growth[1])))
    if scheme.alpha.size == 1:
        b0 = float(scheme.hpow[0]) / math.gamma(float(scheme.alpha[0]) + 1.0)
        state = np.array([abs(float(Y[k - 1, 0])), 0.0, 0.0, math.nan, 0.0, 0.0])
        run = pece_scalar_steps if compiled else pece_scalar_steps.py
        code, n = run_blocks(
            run, conv, fun, k, stop, Y[:, 0], conv.F[:, 0], H, K, float(scheme.c0[0]), scheme.mu, t0, h, N, t_end,
            b0, *ends, state,
        )  # fmt: skip
        secant, y, A = (0.0, float(state[3])), np.array([state[5]]), float(state[4])
        scheme._gs = n  # the history is complete: nothing pending to fold (PECE.sync)
    else:
        c0 = np.ascontiguousarray(scheme.c0, dtype=float)
        state = np.array([float(Y[k - 1] @ Y[k - 1]), 0.0, 0.0, math.nan, math.nan, 0.0])
        y = np.zeros(c0.size)  # the value of an unstable or failed step
        run = pece_system_steps if compiled else pece_system_steps.py
        code, n = run_blocks(
            run, conv, fun, k, stop, Y, conv.F, H, K, c0, scheme.mu, t0, h, N, t_end, scheme._b0(),
            float(np.max(scheme.c0)), *ends, state, y,
        )  # fmt: skip
        secant, A = (float(state[3]), float(state[4])), float(state[5])
    scheme.stats.nfev += int(state[2])
    if not math.isnan(state[3]):  # step 1 was taken here
        scheme.first_secant = secant
    t = t0 + h * n if n != N else t_end
    return finish(scheme, code, n, stop, t, done_message, nonfinite_message, Y, y, A)
