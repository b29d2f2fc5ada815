r"""Compiled time loop of ``pi-trap`` on a uniform grid, one component or a system (the
``fast`` extra).

The steps of :class:`fode.solvers.schemes.pi_trap.PITrapezoid`: each solves
``y_n = base_n + h^a c_0 f(t_n, y_n)`` by the simplified Newton iteration of
:func:`fode.solvers.newton.solve_implicit_stage` from ``y_{n-1}`` (factor ``1 - h^a c_0 J``
from the forward-difference Jacobian of :func:`fode.solvers.newton.numerical_jacobian` at the
guess, refreshed when a correction is more than half the previous one), then ``f_n`` is folded
into the later rows of its block (the trapezoid kernel of the online convolution); small
levels inside the loop (:mod:`.levels`), larger ones by FFT in Python. A step the kernel cannot
finish (Newton fails, a non-finite value, a wrong shape from ``fun``) is handed back to the
Python loop, which takes it again and stops with its own status and message.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .flmm import (
    _SQRT_EPS,
    BLOCK_END,
    DONE,
    HAND_BACK,
    _all_finite,
    _eval1,
    _newton1,
    _newton_update,
    _scalar_factor,
    _system_factor,
)
from .jit import Kernel, steps_signature
from .levels import (
    DIRECT_MAX,
    level_direct,
    level_direct_rows,
    run_blocks,
    store_fold,
    store_fold_rows,
    uniform_grid,
)

__all__ = ["pitrap_advance", "pitrap_scalar_steps", "pitrap_scalar_advance", "pitrap_system_steps"]


def _pitrap_scalar_steps(fun, n, stop, Y, F, H, K, c0, t0, h, N, t_end, block, direct_max, tol, scale, sqrt_eps, state):  # fmt: skip
    """Steps ``n .. stop-1`` until a block ends; returns ``(code, n)``; ``state`` carries
    ``[nfev, njev]`` (on ``HAND_BACK`` the counts from before step ``n``)."""
    nfev = 0
    njev = 0
    code = DONE
    x = np.empty(1)  # the argument of fun, refilled for every call (fun's value is read at once)
    while n < stop:
        nfev_start, njev_start = nfev, njev
        t = t0 + h * n if n != N else t_end
        base = H[n]
        y = Y[n - 1]
        f, good = _eval1(fun, t, y, x)
        if not good:
            code = HAND_BACK
            break
        nfev += 1
        ok = False
        lu, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)  # at the guess
        nfev += 1
        njev += 1
        last = np.inf
        if not bad:
            for _ in range(30):
                y, f, size, good = _newton1(fun, t, y, base, c0, f, lu, x)
                if not good:
                    bad = True
                    break
                nfev += 1
                if not size < np.inf:
                    break
                if size <= tol * max(abs(y), scale, 1e-300):
                    ok = True
                    break
                if size > 0.5 * last:  # not contracting: refresh the factor
                    lu, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)
                    nfev += 1
                    njev += 1
                    if bad:
                        break
                last = size
        if bad or not ok or y - y != 0.0 or f - f != 0.0:
            nfev, njev = nfev_start, njev_start
            code = HAND_BACK
            break
        store_fold(n, y, f, Y, F, H, K, block, N)
        n += 1
        if n % block == 0 and n < stop and not level_direct(n, H, K, F, 1, block, N, direct_max):
            code = BLOCK_END  # an FFT level: Python adds it
            break
    state[0] += nfev
    state[1] += njev
    return code, n


pitrap_scalar_steps = Kernel(
    _pitrap_scalar_steps, steps_signature("f8[:] f8[:] f8[::1] f8[::1] f8 f8 f8 i8 f8 i8 i8 f8 f8 f8 f8[::1]")
)


def pitrap_scalar_advance(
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
    """``UniformScheme.advance`` (no monitor) of a one-component ``PITrapezoid`` without ``jac``
    by the kernel; a step it hands back goes to ``python_advance(k, stop, Y, times)`` (the
    scheme's Python loop), which also gives the status and message of a finished run."""
    conv, H, K, N, t0, h, t_end = uniform_grid(scheme, times)
    state = np.zeros(2)
    run = pitrap_scalar_steps if compiled else pitrap_scalar_steps.py
    c0 = float(scheme.c0[0])
    n = k
    code, n = run_blocks(
        run, conv, fun, n, stop, Y[:, 0], conv.F[:, 0], H, K, c0, t0, h, N, t_end, conv.block, DIRECT_MAX,
        scheme.newton_tol, scheme.scale, _SQRT_EPS, state,
    )  # fmt: skip
    scheme.stats.nfev += int(state[0])
    scheme.stats.njev += int(state[1])
    return python_advance(n, stop, Y, times)  # DONE: n == stop (no step); HAND_BACK: step n again


def _pitrap_system_steps(
    fun, n, stop, Y, F, H, K, c0, t0, h, N, t_end, block, direct_max, tol, scale, sqrt_eps, state
):  # fmt: skip
    """:func:`_pitrap_scalar_steps` for ``nc`` components (``solve_implicit_stage`` with the LU
    factor of ``I - diag(c0) J``); ``state`` carries ``[nfev, njev]``."""
    nc = c0.size
    nfev = 0
    njev = 0
    code = DONE
    x = np.empty(nc)
    y = np.empty(nc)
    f = np.empty(nc)
    g = np.empty(nc)
    A = np.empty((nc, nc))
    piv = np.empty(nc, dtype=np.int32)
    while n < stop:
        nfev_start, njev_start = nfev, njev
        t = t0 + h * n if n != N else t_end
        y[:] = Y[n - 1]
        x[:] = y
        v = fun(t, x)
        bad = v.shape[0] != nc
        ok = False
        if not bad:
            f[:] = v
            nfev += 1
            bad = _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv) != 0  # at the guess
            nfev += nc
            njev += 1
        last = np.inf
        if not bad:
            for _ in range(30):
                size, ymax = _newton_update(A, piv, g, y, f, H, n, c0)
                x[:] = y
                v = fun(t, x)
                if v.shape[0] != nc:
                    bad = True
                    break
                f[:] = v
                nfev += 1
                if not size < np.inf:
                    break
                if size <= tol * max(ymax, scale, 1e-300):
                    ok = True
                    break
                if size > 0.5 * last:  # not contracting: refresh the factor
                    bad = _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv) != 0
                    nfev += nc
                    njev += 1
                    if bad:
                        break
                last = size
        if bad or not ok or not _all_finite(y, f):
            nfev, njev = nfev_start, njev_start
            code = HAND_BACK
            break
        store_fold_rows(n, y, f, Y, F, H, K, block, N)
        n += 1
        if n % block == 0 and n < stop and not level_direct_rows(n, H, K, F, nc, block, N, direct_max):
            code = BLOCK_END  # an FFT level: Python adds it
            break
    state[0] += nfev
    state[1] += njev
    return code, n


pitrap_system_steps = Kernel(
    _pitrap_system_steps,
    steps_signature("f8[:,:] f8[:,:] f8[::1] f8[::1] f8[::1] f8 f8 i8 f8 i8 i8 f8 f8 f8 f8[::1]"),
)


def pitrap_advance(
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
    """:func:`pitrap_scalar_advance` for one component; for a system the same with the system
    kernel."""
    if scheme.alpha.size == 1:
        return pitrap_scalar_advance(scheme, fun, k, stop, Y, times, python_advance, compiled=compiled)
    conv, H, K, N, t0, h, t_end = uniform_grid(scheme, times)
    state = np.zeros(2)
    run = pitrap_system_steps if compiled else pitrap_system_steps.py
    c0 = np.ascontiguousarray(scheme.c0, dtype=float)
    n = k
    code, n = run_blocks(
        run, conv, fun, n, stop, Y, conv.F, H, K, c0, t0, h, N, t_end, conv.block, DIRECT_MAX, scheme.newton_tol,
        scheme.scale, _SQRT_EPS, state,
    )  # fmt: skip
    scheme.stats.nfev += int(state[0])
    scheme.stats.njev += int(state[1])
    return python_advance(n, stop, Y, times)  # DONE: n == stop (no step); HAND_BACK: step n again
