"""Small levels of the online convolution, summed directly inside the compiled loops.

:meth:`fode.solvers.history.fft.OnlineConvolution.close_block`: when step ``q`` ends a block, the
block ``f[q-s:q]`` of the level that ``q`` completes (``s`` the largest ``block * 2^i``
dividing ``q``) is added to ``H[q:q+m]``, ``m = min(s, N + 1 - q)``. The Python history adds
it by FFT; a compiled loop adds a level of at most ``DIRECT_MAX`` products per kernel itself
(about as fast as an FFT there, and no return to Python) and leaves the larger ones to
``close_block``. Same sums, another order (equal to rounding). :func:`store_fold` (and
:func:`store_fold_rows` for systems) keeps a step's ``y``, ``f`` and folds ``f`` into the later
rows of its block (the direct part of the convolution).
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
    "store_fold",
    "store_fold_kernel",
    "store_fold_rows",
    "store_fold_rows_kernel",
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


def store_fold(n, y, f, Y, F, H, K, block, N):
    """Keep step ``n`` (``Y[n] = y``, ``F[n] = f``) and fold ``f`` into the later rows of its
    block of the one-component history ``H`` (``H[q] += K[q - n] f`` up to the block end)."""
    Y[n] = y
    F[n] = f
    end = min(n - n % block + block, N + 1)
    for q in range(n + 1, end):
        H[q] += K[q - n] * f


store_fold_kernel = Kernel(store_fold, signature("void", "i8 f8 f8 f8[:] f8[:] f8[::1] f8[::1] i8 i8"))


def store_fold_rows(n, y, f, Y, F, H, K, block, N):
    """:func:`store_fold` for ``nc`` components: rows ``Y[n]``, ``F[n]`` and the history row
    ``q`` at ``nc q`` of the flattened ``H`` (``K`` likewise)."""
    nc = y.size
    for i in range(nc):
        Y[n, i] = y[i]
        F[n, i] = f[i]
    end = min(n - n % block + block, N + 1)
    for q in range(n + 1, end):
        for i in range(nc):
            H[nc * q + i] += K[nc * (q - n) + i] * f[i]


store_fold_rows_kernel = Kernel(
    store_fold_rows, signature("void", "i8 f8[::1] f8[::1] f8[:,:] f8[:,:] f8[::1] f8[::1] i8 i8")
)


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
