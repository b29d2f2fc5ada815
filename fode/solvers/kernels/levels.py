"""Small levels of the online convolution, summed directly inside the compiled loops.

:meth:`fode.solvers.history.fft.OnlineConvolution.close_block`: when step ``q`` ends a block, the
block ``f[q-s:q]`` of the level that ``q`` completes (``s`` the largest ``block * 2^i``
dividing ``q``) is added to ``H[q:q+m]``, ``m = min(s, N + 1 - q)``. The Python history adds
it by FFT; a compiled loop adds a level of at most ``DIRECT_MAX`` products per kernel itself
(about as fast as an FFT there, and no return to Python) and leaves the larger ones to
``close_block``. Same sums, another order (equal to rounding). :func:`keep_step` (and
:func:`keep_step_rows` for systems) ends every loop's step: it keeps the step's ``y``, ``f``,
folds ``f`` into the later rows of its block (the direct part of the convolution) and adds the
small level that the next step completes; :func:`eval_rows` is a system loop's evaluation of
``fun``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .jit import Kernel, signature

__all__ = [
    "BLOCK_END",
    "Outcome",
    "PythonAdvance",
    "run_blocks",
    "uniform_grid",
    "DIRECT_MAX",
    "level_span",
    "level_direct",
    "level_direct_kernel",
    "level_direct_rows",
    "level_direct_rows_kernel",
    "keep_step",
    "keep_step_kernel",
    "keep_step_rows",
    "keep_step_rows_kernel",
    "eval_rows",
    "eval_rows_kernel",
]

#: ``(last, status, message)`` of ``UniformScheme.advance``
Outcome = tuple[int, int, str]
#: a scheme's Python loop ``advance(k, stop, Y, times)``, for the steps a kernel leaves to it
PythonAdvance = Callable[[int, int, np.ndarray, np.ndarray], Outcome]

#: the code a step kernel returns when a block ends on a level too large for it (:func:`run_blocks`)
BLOCK_END = 1

#: largest level (``s * m`` products per kernel) that a compiled loop sums directly (s <= 128
#: with the default block of 64: the direct cost grows like s per step, an FFT's like log s)
DIRECT_MAX = 1 << 14


def level_span(q, block, N, direct_max):
    """``(s, stop)``: the level that step ``q`` completes adds ``f[q-s:q]`` to the rows
    ``q .. stop-1``; ``s = 0`` when ``q > N`` (nothing to add), ``s = -1`` when it has more than
    ``direct_max`` products (an FFT level, for Python)."""
    if q > N:
        return 0, q
    s = block
    while (q // s) % 2 == 0:
        s *= 2
    stop = min(q + s, N + 1)
    if s * (stop - q) > direct_max:
        return -1, stop
    return s, stop


level_span_kernel = Kernel(level_span, signature("i8 i8", "i8 i8 i8 i8"))


def level_direct(q, H, K, F, nk, block, N, direct_max):
    """Add the level that ``q`` completes to the flattened history ``H`` (row ``i`` of kernel
    ``c`` at ``nk * i + c``; ``K`` likewise) when it has at most ``direct_max`` products;
    returns whether it did (``True`` also when ``q > N``: nothing to add)."""
    s, stop = level_span(q, block, N, direct_max)
    if s <= 0:
        return s == 0
    # one axpy per value f_j (independent updates: no chain of dependent additions)
    for j in range(q - s, q):
        fj = F[j]
        for e in range(nk * q, nk * stop):
            H[e] += K[e - nk * j] * fj
    return True


level_direct_kernel = Kernel(level_direct, signature("b1", "i8 f8[::1] f8[::1] f8[:] i8 i8 i8 i8"))


def level_direct_rows(q, H, K, F, nk, block, N, direct_max):
    """:func:`level_direct` for systems: ``F`` is ``(rows, ncomp)``, a history row holds
    ``nk = n_kernels * ncomp`` values, entry ``e`` of a row belongs to component
    ``e % ncomp``."""
    s, stop = level_span(q, block, N, direct_max)
    if s <= 0:
        return s == 0
    nc = F.shape[1]
    for j in range(q - s, q):
        for e0 in range(nk * q, nk * stop, nc):  # one kernel's components of one row
            for c in range(nc):
                H[e0 + c] += K[e0 + c - nk * j] * F[j, c]
    return True


level_direct_rows_kernel = Kernel(
    level_direct_rows, signature("b1", "i8 f8[::1] f8[::1] f8[:,:] i8 i8 i8 i8")
)


def keep_step(n, y, f, Y, F, H, K, nk, block, N, stop, direct_max):
    """Keep step ``n`` of one component (``Y[n] = y``, ``F[n] = f``), fold ``f`` into the later
    rows of its block of the flattened history of ``nk`` kernels (``H[nk q + c] += K[nk (q - n)
    + c] f`` up to the block end), then add the level that step ``n + 1`` completes when it
    ends a block (:func:`level_direct`). Returns ``BLOCK_END`` when that level is one for
    Python (an FFT level, ``n + 1 < stop``), else 0."""
    Y[n] = y
    F[n] = f
    end = min(n - n % block + block, N + 1)
    for q in range(n + 1, end):
        for c in range(nk):
            H[nk * q + c] += K[nk * (q - n) + c] * f
    m = n + 1
    if m % block == 0 and m < stop and not level_direct(m, H, K, F, nk, block, N, direct_max):
        return BLOCK_END
    return 0


keep_step_kernel = Kernel(
    keep_step, signature("i8", "i8 f8 f8 f8[:] f8[:] f8[::1] f8[::1] i8 i8 i8 i8 i8"), inline=True
)


def keep_step_rows(n, y, f, Y, F, H, K, nk, block, N, stop, direct_max):
    """:func:`keep_step` for ``nc`` components: rows ``Y[n]``, ``F[n]``; history row ``q`` of
    ``nk nc`` values at ``nk nc q`` (kernel ``c``'s components at ``c nc``; ``K`` likewise);
    the level by :func:`level_direct_rows`."""
    nc = y.size
    w = nk * nc
    for i in range(nc):
        Y[n, i] = y[i]
        F[n, i] = f[i]
    end = min(n - n % block + block, N + 1)
    for q in range(n + 1, end):
        row, lag = w * q, w * (q - n)
        for i in range(nc):
            for c in range(nk):
                H[row + c * nc + i] += K[lag + c * nc + i] * f[i]
    m = n + 1
    if m % block == 0 and m < stop and not level_direct_rows(m, H, K, F, w, block, N, direct_max):
        return BLOCK_END
    return 0


keep_step_rows_kernel = Kernel(
    keep_step_rows,
    signature("i8", "i8 f8[::1] f8[::1] f8[:,:] f8[:,:] f8[::1] f8[::1] i8 i8 i8 i8 i8"),
    inline=True,
)


def eval_rows(fun, t, y, x, f):
    """``f = fun(t, y)`` for ``nc`` components (``x`` the argument buffer, refilled with ``y``);
    returns False, ``f`` as it was, when ``fun`` returns a wrong shape."""
    x[:] = y
    v = fun(t, x)
    if v.shape[0] != y.size:
        return False
    f[:] = v
    return True


eval_rows_kernel = Kernel(eval_rows, signature("b1", "rhs f8 f8[::1] f8[::1] f8[::1]"), inline=True)


def run_blocks(run: Callable, conv: Any, fun: Any, n: int, stop: int, *args: Any) -> tuple[int, int]:
    """``code, n = run(fun, n, stop, *args)`` (a step kernel) again after each ``BLOCK_END``,
    ``conv.close_block(n)`` (the FFT level) between the calls; returns the last ``(code, n)``."""
    while True:
        code, n = run(fun, n, stop, *args)
        if code != BLOCK_END:
            return code, n
        conv.close_block(n)


def uniform_grid(scheme: Any, times: Any) -> tuple[Any, Any, Any, int, float, float, float]:
    """``(conv, H, K, N, t0, h, t_end)`` of a uniform scheme's run for its step kernel: the online
    convolution, its history and kernel rows flattened (row ``m`` of ``nk`` values at ``nk m``),
    the step count and the grid ``t0 + h n`` (``t_end`` at ``n = N``)."""
    conv = scheme.conv
    H = conv.H_rows.reshape(-1)
    K = conv.K_rows.reshape(-1)
    return conv, H, K, scheme.N, float(times[0]), float(scheme.h), float(times[-1])
