r"""Compiled time loop of one-component ``flmm-trap`` / ``flmm-bdf2`` on a uniform grid (the
``fast`` extra).

The steps after the starting block of :class:`fode.solvers.schemes.flmm.FLMMTrapezoid`: the simplified
Newton iteration of ``FLMMTrapezoid._newton`` on ``y = base + h^a omega_0 f(t, y)`` with the
kept factor ``1 - h^a omega_0 J`` (refreshed by the forward-difference Jacobian of
:func:`fode.solvers.newton.numerical_jacobian` when the iteration stops contracting), then
``f_n`` folded into the later rows of its block of the online convolution. At each block end
a small level is added by direct sums inside the loop (:mod:`.levels`), a larger one by FFT
in Python (``close_block``). A step the kernel cannot finish
(Newton fails, a non-finite value, a wrong shape from ``fun``) is handed back to the Python
path from the state before it, which takes it again and stops with its own status and message.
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
    level_direct,
    level_direct_rows,
    run_blocks,
    store_fold,
    store_fold_rows,
    uniform_grid,
)

__all__ = [
    "flmm_advance",
    "flmm_scalar_steps",
    "flmm_scalar_advance",
    "flmm_system_steps",
    "flmm_system_advance",
]

DONE, HAND_BACK = 0, 2  # and levels.BLOCK_END (1)

_SQRT_EPS = math.sqrt(np.finfo(float).eps)


def _eval1(fun, t, y, x):
    """``(f(t, y), ok)`` of a one-component ``fun`` (``x`` the argument buffer; ``ok`` False
    when ``fun`` returns a wrong shape)."""
    x[0] = y
    v = fun(t, x)
    if v.shape[0] != 1:
        return 0.0, False
    return v[0], True


eval1_kernel = Kernel(_eval1, signature("f8 b1", "rhs f8 f8 f8[::1]"), inline=True)


def _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x):
    """``(1 - c0 J, bad)``: ``J`` by the forward difference of ``numerical_jacobian`` at
    ``(t, y)``; ``bad`` when ``fun`` returns a wrong shape."""
    floor = 1e-6 * max(abs(y), scale)
    if floor == 0.0:
        floor = 1.0
    delta = sqrt_eps * max(abs(y), floor)
    x[0] = y + delta
    v = fun(t, x)
    if v.shape[0] != 1:
        return 1.0, True
    return 1.0 - c0 * ((v[0] - f) / delta), False


def _newton1(fun, t, y, base, c0, f, lu, x):
    """One simplified Newton correction of the one-component stage ``y = base + c0 f(t, y)``
    with the kept factor ``lu = 1 - c0 J``: ``(y_new, f(t, y_new), |correction|, ok)`` (``ok``
    False when ``fun`` returns a wrong shape)."""
    d = -(y - base - c0 * f) / lu
    y = y + d
    f, ok = _eval1(fun, t, y, x)
    return y, f, abs(d), ok


scalar_factor_kernel = Kernel(_scalar_factor, signature("f8 b1", "rhs f8 f8 f8 f8 f8 f8 f8[::1]"))

newton1_kernel = Kernel(_newton1, signature("f8 f8 f8 b1", "rhs f8 f8 f8 f8 f8 f8 f8[::1]"), inline=True)


def _flmm_scalar_steps(
    fun, n, stop, Y, F, H, K, c0, t0, h, N, t_end, block, direct_max, tol, scale, sqrt_eps, state
):  # fmt: skip
    """Steps ``n .. stop-1`` until a block ends; returns ``(code, n)``. ``state`` carries
    ``[factor (NaN: none yet), eta, nfev, njev]``; on ``HAND_BACK`` it holds the values from
    before step ``n``."""
    lu = state[0]
    eta_prev = state[1]
    nfev = 0
    njev = 0
    code = DONE
    x = np.empty(1)  # the argument of fun, refilled for every call (fun's value is read at once)
    while n < stop:
        lu_start, eta_start, nfev_start, njev_start = lu, eta_prev, nfev, njev
        t = t0 + h * n if n != N else t_end
        base = H[n]
        y = Y[n - 1]
        f, good = _eval1(fun, t, y, x)
        if not good:
            code = HAND_BACK
            break
        nfev += 1
        bad = False
        if lu != lu:  # no factor yet: the forward-difference Jacobian at the first value
            factor, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)
            if not bad:
                lu = factor
                nfev += 1
                njev += 1
        eta = max(eta_prev, 1e-16) ** 0.8
        last = 0.0
        refreshed = False
        ok = False
        if not bad:
            for _ in range(30):
                y, f, size, good = _newton1(fun, t, y, base, c0, f, lu, x)
                if not good:
                    bad = True
                    break
                nfev += 1
                ref = max(abs(y), scale, 1e-300)
                if not size < np.inf:
                    break
                if last > 0.0:
                    theta = size / last
                    if theta >= 0.5:  # not contracting: refresh the factor once
                        if refreshed:
                            break
                        lu, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)
                        if bad:
                            break
                        nfev += 1
                        njev += 1
                        refreshed = True
                        last = 0.0
                        eta = 1.0
                        continue
                    eta = theta / (1.0 - theta)
                if eta * size <= tol * ref or size <= 1e-15 * ref:
                    ok = True
                    break
                last = size
        if bad or not ok or y - y != 0.0 or f - f != 0.0:
            lu, eta_prev, nfev, njev = lu_start, eta_start, nfev_start, njev_start
            code = HAND_BACK
            break
        eta_prev = eta
        store_fold(n, y, f, Y, F, H, K, block, N)
        n += 1
        if n % block == 0 and n < stop and not level_direct(n, H, K, F, 1, block, N, direct_max):
            code = BLOCK_END  # an FFT level: Python adds it
            break
    state[0] = lu
    state[1] = eta_prev
    state[2] += nfev
    state[3] += njev
    return code, n


flmm_scalar_steps = Kernel(
    _flmm_scalar_steps, steps_signature("f8[:] f8[:] f8[::1] f8[::1] f8 f8 f8 i8 f8 i8 i8 f8 f8 f8 f8[::1]")
)


def flmm_scalar_advance(
    scheme: Any,
    fun: Any,
    k: int,
    stop: int,
    Y: np.ndarray,
    times: np.ndarray,
    python_advance: Callable[[int, int, np.ndarray, np.ndarray], tuple[int, int, str]],
    *,
    compiled: bool = True,
) -> tuple[int, int, str]:
    """``UniformScheme.advance`` (no monitor) of a one-component ``FLMMTrapezoid`` without ``jac``
    by the kernel: the starting block (steps ``<= scheme.s``) and any step the kernel hands back
    go to ``python_advance(k, stop, Y, times)`` (the scheme's Python loop); returns ``(last,
    status, message)``. ``compiled=False`` runs the kernel's source as Python (the reference)."""
    s = scheme.s
    if k <= s:
        last, status, message = python_advance(k, min(stop, s + 1), Y, times)
        if status != 0 or last + 1 >= stop:
            return last, status, message
        k = last + 1
    conv, H, K, N, t0, h, t_end = uniform_grid(scheme, times)
    F = conv.F[:, 0]
    lu = math.nan if scheme._lu is None else float(scheme._lu)
    state = np.array([lu, float(scheme._eta), 0.0, 0.0])
    run = flmm_scalar_steps if compiled else flmm_scalar_steps.py
    c0 = float(scheme.c0[0])
    n = k
    code, n = run_blocks(
        run, conv, fun, n, stop, Y[:, 0], F, H, K, c0, t0, h, N, t_end, conv.block, DIRECT_MAX, scheme.newton_tol,
        scheme.scale, _SQRT_EPS, state,
    )  # fmt: skip
    scheme.stats.nfev += int(state[2])
    scheme.stats.njev += int(state[3])
    scheme._lu = None if math.isnan(state[0]) else float(state[0])
    scheme._eta = float(state[1])
    # DONE: n == stop, and the Python loop over no step returns its own status and message;
    # HAND_BACK: the Python loop takes step n again from the state before it
    return python_advance(n, stop, Y, times)


def _lu_factor(A, piv):
    """LU factorisation with partial pivoting in place, LAPACK's ``getrf`` layout (unit lower
    ``L`` below the diagonal, ``U`` on and above, ``piv[j]`` the row swapped with ``j``; as
    ``scipy.linalg.lu_factor``). Returns False for an exactly singular matrix."""
    n = A.shape[0]
    for j in range(n):
        p = j
        big = abs(A[j, j])
        for i in range(j + 1, n):
            if abs(A[i, j]) > big:
                big = abs(A[i, j])
                p = i
        piv[j] = p
        if big == 0.0:
            return False
        if p != j:
            for c in range(n):
                A[j, c], A[p, c] = A[p, c], A[j, c]
        for i in range(j + 1, n):
            A[i, j] /= A[j, j]
        for i in range(j + 1, n):
            for c in range(j + 1, n):
                A[i, c] -= A[i, j] * A[j, c]
    return True


def _lu_solve(A, piv, b):
    """Solve with the factor of :func:`_lu_factor` (``scipy.linalg.lu_solve``); ``b`` in place."""
    n = A.shape[0]
    for j in range(n):
        p = piv[j]
        if p != j:
            b[j], b[p] = b[p], b[j]
    for i in range(n):
        for c in range(i):
            b[i] -= A[i, c] * b[c]
    for i in range(n - 1, -1, -1):
        for c in range(i + 1, n):
            b[i] -= A[i, c] * b[c]
        b[i] /= A[i, i]


def _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv):
    """``I - diag(c0) J`` factored into ``A, piv``, ``J`` the forward differences of
    ``numerical_jacobian`` at ``(t, y)``; returns 0 (done), 1 (a wrong shape from ``fun``) or
    2 (exactly singular)."""
    nc = y.size
    ymax = 0.0
    for i in range(nc):
        ymax = max(ymax, abs(y[i]))
    floor = 1e-6 * max(ymax, scale)
    if floor == 0.0:
        floor = 1.0
    for i in range(nc):
        d = sqrt_eps * max(abs(y[i]), floor)
        x[:] = y
        x[i] += d
        v = fun(t, x)
        if v.shape[0] != nc:
            return 1
        for r in range(nc):
            A[r, i] = -(c0[r] * ((v[r] - f[r]) / d))
    for r in range(nc):
        A[r, r] += 1.0
    return 0 if _lu_factor(A, piv) else 2


def _newton_update(A, piv, g, y, f, H, n, c0):
    """One simplified Newton correction of ``y = H_n + diag(c0) f(y)`` with the factor
    ``A, piv``: ``y -= (I - diag(c0) J)^{-1} (y - H_n - c0 f)`` in place (``g`` a work array);
    returns ``(max |correction|, max |y|)``."""
    nc = y.size
    for i in range(nc):
        g[i] = y[i] - H[nc * n + i] - c0[i] * f[i]
    _lu_solve(A, piv, g)
    size = 0.0
    ymax = 0.0
    for i in range(nc):
        y[i] = y[i] + (-g[i])
        size = max(size, abs(g[i]))
        ymax = max(ymax, abs(y[i]))
    return size, ymax


def _all_finite(y, f):
    """Whether every entry of ``y`` and ``f`` is finite (``x - x == 0``)."""
    finite = True
    for i in range(y.size):
        if y[i] - y[i] != 0.0 or f[i] - f[i] != 0.0:
            finite = False
    return finite


all_finite_kernel = Kernel(_all_finite, signature("b1", "f8[::1] f8[::1]"))


def _flmm_system_steps(
    fun, n, stop, Y, F, H, K, c0, t0, h, N, t_end, block, direct_max, tol, scale, sqrt_eps, A, piv, state
):  # fmt: skip
    """:func:`_flmm_scalar_steps` for ``nc`` components: the kept factor in ``A, piv``
    (``state[0]`` 1 when it holds one), ``state = [has factor, eta, nfev, njev]``; on
    ``HAND_BACK`` the state (factor included) is the one from before step ``n``."""
    nc = c0.size
    has = state[0] != 0.0
    eta_prev = state[1]
    nfev = 0
    njev = 0
    code = DONE
    x = np.empty(nc)
    y = np.empty(nc)
    f = np.empty(nc)
    g = np.empty(nc)
    A0 = np.empty_like(A)
    piv0 = np.empty_like(piv)
    while n < stop:
        has_start, eta_start, nfev_start, njev_start = has, eta_prev, nfev, njev
        A0[:, :] = A
        piv0[:] = piv
        t = t0 + h * n if n != N else t_end
        y[:] = Y[n - 1]
        x[:] = y
        v = fun(t, x)
        bad = v.shape[0] != nc
        if not bad:
            f[:] = v
            nfev += 1
            if not has:
                status = _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv)
                nfev += nc
                njev += 1
                bad = status != 0
                has = True
        eta = max(eta_prev, 1e-16) ** 0.8
        last = 0.0
        refreshed = False
        ok = False
        if not bad:
            for _ in range(30):
                size, ref = _newton_update(A, piv, g, y, f, H, n, c0)
                ref = max(ref, scale, 1e-300)
                x[:] = y
                v = fun(t, x)
                if v.shape[0] != nc:
                    bad = True
                    break
                f[:] = v
                nfev += 1
                if not size < np.inf:
                    break
                if last > 0.0:
                    theta = size / last
                    if theta >= 0.5:  # not contracting: refresh the factor once
                        if refreshed:
                            break
                        status = _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv)
                        nfev += nc
                        njev += 1
                        if status != 0:
                            bad = True
                            break
                        refreshed = True
                        last = 0.0
                        eta = 1.0
                        continue
                    eta = theta / (1.0 - theta)
                if eta * size <= tol * ref or size <= 1e-15 * ref:
                    ok = True
                    break
                last = size
        if bad or not ok or not _all_finite(y, f):
            has, eta_prev, nfev, njev = has_start, eta_start, nfev_start, njev_start
            A[:, :] = A0
            piv[:] = piv0
            code = HAND_BACK
            break
        eta_prev = eta
        store_fold_rows(n, y, f, Y, F, H, K, block, N)
        n += 1
        if n % block == 0 and n < stop and not level_direct_rows(n, H, K, F, nc, block, N, direct_max):
            code = BLOCK_END  # an FFT level: Python adds it
            break
    state[0] = 1.0 if has else 0.0
    state[1] = eta_prev
    state[2] += nfev
    state[3] += njev
    return code, n


lu_factor_kernel = Kernel(_lu_factor, signature("b1", "f8[:,::1] i4[::1]"))
lu_solve_kernel = Kernel(_lu_solve, signature("void", "f8[:,::1] i4[::1] f8[::1]"))
system_factor_kernel = Kernel(
    _system_factor, signature("i8", "rhs f8 f8[::1] f8[::1] f8[::1] f8 f8 f8[::1] f8[:,::1] i4[::1]")
)

newton_update_kernel = Kernel(
    _newton_update, signature("f8 f8", "f8[:,::1] i4[::1] f8[::1] f8[::1] f8[::1] f8[::1] i8 f8[::1]")
)

flmm_system_steps = Kernel(
    _flmm_system_steps,
    steps_signature(
        "f8[:,:] f8[:,:] f8[::1] f8[::1] f8[::1] f8 f8 i8 f8 i8 i8 f8 f8 f8 f8[:,::1] i4[::1] f8[::1]"
    ),
)


def flmm_system_advance(
    scheme: Any,
    fun: Any,
    k: int,
    stop: int,
    Y: np.ndarray,
    times: np.ndarray,
    python_advance: Callable[[int, int, np.ndarray, np.ndarray], tuple[int, int, str]],
    *,
    compiled: bool = True,
) -> tuple[int, int, str]:
    """:func:`flmm_scalar_advance` for a system (no ``jac``): the kept factor travels as the
    ``(lu, piv)`` pair of ``scipy.linalg.lu_factor``."""
    s = scheme.s
    if k <= s:
        last, status, message = python_advance(k, min(stop, s + 1), Y, times)
        if status != 0 or last + 1 >= stop:
            return last, status, message
        k = last + 1
    conv, H, K, N, t0, h, t_end = uniform_grid(scheme, times)
    nc = scheme.alpha.size
    A = np.zeros((nc, nc))
    piv = np.zeros(nc, dtype=np.int32)
    if scheme._lu is not None:
        A[:] = scheme._lu[0]
        piv[:] = scheme._lu[1]
    state = np.array([0.0 if scheme._lu is None else 1.0, float(scheme._eta), 0.0, 0.0])
    run = flmm_system_steps if compiled else flmm_system_steps.py
    c0 = np.ascontiguousarray(scheme.c0, dtype=float)
    n = k
    code, n = run_blocks(
        run, conv, fun, n, stop, Y, conv.F, H, K, c0, t0, h, N, t_end, conv.block, DIRECT_MAX, scheme.newton_tol,
        scheme.scale, _SQRT_EPS, A, piv, state,
    )  # fmt: skip
    scheme.stats.nfev += int(state[2])
    scheme.stats.njev += int(state[3])
    scheme._lu = (A, piv) if state[0] else None
    scheme._eta = float(state[1])
    return python_advance(n, stop, Y, times)  # DONE: n == stop (no step); HAND_BACK: step n again


def flmm_advance(
    scheme: Any,
    fun: Any,
    k: int,
    stop: int,
    Y: np.ndarray,
    times: np.ndarray,
    python_advance: Callable[[int, int, np.ndarray, np.ndarray], tuple[int, int, str]],
) -> tuple[int, int, str]:
    """:func:`flmm_scalar_advance` for one component, :func:`flmm_system_advance` for more."""
    advance = flmm_scalar_advance if scheme.alpha.size == 1 else flmm_system_advance
    return advance(scheme, fun, k, stop, Y, times, python_advance)
