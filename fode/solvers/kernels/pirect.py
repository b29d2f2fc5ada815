r"""Compiled time loop of ``pi-rect`` on a uniform grid (the ``fast`` extra).

The explicit product-integration rectangle rule of
:class:`fode.solvers.schemes.pi_rect.PIRectangle`, one component or a system: per step read
the rectangle history row of step ``n`` (the initial-condition polynomial folded in), evaluate
``f``, fold it into the later rows of its block; the non-finite stop and the growth test of
``UniformScheme.advance`` (Euclidean norm, ``A = b_0 L`` from the secant between this step's
and the previous step's evaluation). Small history levels inside the loop (:mod:`.levels`),
larger ones by FFT in Python.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .jit import Kernel, steps_signature
from .levels import DIRECT_MAX, Outcome, eval_rows, run_blocks, uniform_grid
from .pece import BAD_OUTPUT, DONE, _end_step, finish

__all__ = ["pirect_steps", "pirect_advance"]


def _pirect_steps(fun, n, stop, Y, F, H, K, t0, h, N, t_end, b0, block, direct_max, growth, state, ybuf):  # fmt: skip
    """Steps ``n .. stop-1`` until a block ends; returns ``(code, n)``; ``state`` carries
    ``[|y_prev|^2, flagged, nfev, A]``, ``ybuf`` the ``y`` of an unstable or failed step."""
    nc = ybuf.size
    s_prev = state[0]
    flagged = int(state[1])
    nfev = 0
    code = DONE
    A = 0.0
    x = np.empty(nc)
    y = np.empty(nc)
    f = np.empty(nc)
    sec = np.empty(2)
    while n < stop:
        t = t0 + h * n if n != N else t_end
        for i in range(nc):
            y[i] = H[nc * n + i]
        if not eval_rows(fun, t, y, x, f):
            code = BAD_OUTPUT
            ybuf[:] = y
            break
        nfev += 1
        code, s_prev, flagged, A, n = _end_step(
            n, y, f, Y, F, H, K, 1, block, N, stop, direct_max, Y, F, n - 1, s_prev, flagged, A, b0, 1.0, 0,
            growth, sec, ybuf,
        )  # fmt: skip
        if code != DONE:  # BLOCK_END: an FFT level, Python adds it; else the run stops
            break
    state[0] = s_prev
    state[1] = flagged
    state[2] += nfev
    state[3] = A
    return code, n


pirect_steps = Kernel(
    _pirect_steps,
    steps_signature("f8[:,:] f8[:,:] f8[::1] f8[::1] f8 f8 i8 f8 f8 i8 i8 f8x2 f8[::1] f8[::1]"),
)


def pirect_advance(
    scheme: Any, fun: Any, k: int, stop: int, Y: np.ndarray, times: np.ndarray,
    done_message: str, nonfinite_message: Callable[[float, int], str], growth: tuple[float, int],
    *, compiled: bool = True,
) -> Outcome:  # fmt: skip
    """``UniformScheme.advance`` (no monitor) of a ``PIRectangle`` by the kernel; arguments and
    result as :func:`.pece.pece_advance`."""
    conv, H, K, N, t0, h, t_end = uniform_grid(scheme, times)
    state = np.array([float(Y[k - 1] @ Y[k - 1]), 0.0, 0.0, 0.0])
    ybuf = np.zeros(scheme.alpha.size)
    run = pirect_steps if compiled else pirect_steps.py
    growth = (float(growth[0]), int(growth[1]))
    n = k
    code, n = run_blocks(
        run, conv, fun, n, stop, Y, conv.F, H, K, t0, h, N, t_end, scheme._b0(), conv.block, DIRECT_MAX, growth,
        state, ybuf,
    )  # fmt: skip
    scheme.stats.nfev += int(state[2])
    t = t0 + h * n if n != N else t_end
    return finish(scheme, code, n, stop, t, done_message, nonfinite_message, Y, ybuf.copy(), float(state[3]))
