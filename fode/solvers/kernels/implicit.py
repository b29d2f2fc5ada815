r"""Compiled time loops of the implicit schemes on a uniform grid, one component or a system
(the ``fast`` extra): ``pi-trap`` (:class:`fode.solvers.schemes.pi_trap.PITrapezoid`) and
``flmm-trap`` / ``flmm-bdf2`` (:class:`fode.solvers.schemes.flmm.FLMMTrapezoid`).

Each step solves the stage ``y_n = base_n + c_0 f(t_n, y_n)`` from ``y_{n-1}`` by the scheme's
simplified Newton iteration (``pi-trap``: a new factor at every step, :mod:`.pitrap`; the
FLMMs: a factor kept between steps, :mod:`.flmm`), then keeps ``y_n``, ``f_n`` and folds
``f_n`` into the later rows of its block of the online convolution; small levels inside the
loop (:mod:`.levels`), larger ones by FFT in Python (``close_block``). A step the kernel cannot
finish (Newton fails, a non-finite value, a wrong shape from ``fun``) is handed back to the
scheme's Python loop from the state before it, which takes it again and stops with its own
status and message.
"""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np

from .flmm import SQRT_EPS, _all_finite, _eval1, _flmm_stage, _flmm_stage1
from .jit import Kernel, steps_signature
from .levels import (
    DIRECT_MAX,
    Outcome,
    PythonAdvance,
    eval_rows,
    keep_step,
    keep_step_rows,
    run_blocks,
    uniform_grid,
)
from .pitrap import _pitrap_stage, _pitrap_stage1

__all__ = ["implicit_advance", "implicit_steps"]

DONE, BLOCK_END, HAND_BACK = 0, 1, 2  # BLOCK_END: levels.BLOCK_END


def _implicit_scalar_steps(fun, n, stop, Y, F, H, K, c0, t0, h, N, t_end, block, direct_max, tol, scale, sqrt_eps, state):  # fmt: skip
    """Steps ``n .. stop-1`` of one component until a block ends; returns ``(code, n)``: the
    FLMMs' iteration where ``KEPT_FACTOR`` (a constant of each compiled copy, :func:`_copy`),
    else pi-trap's; ``state`` carries ``[factor (NaN: none yet), eta, nfev, njev]`` (on
    ``HAND_BACK`` the values from before step ``n``)."""
    lu = state[0]
    eta = state[1]
    nfev = 0
    njev = 0
    code = DONE
    x = np.empty(1)  # the argument of fun, refilled for every call (fun's value is read at once)
    while n < stop:
        t = t0 + h * n if n != N else t_end
        y = Y[n - 1]
        f, ok = _eval1(fun, t, y, x)
        if not ok:
            code = HAND_BACK
            break
        if KEPT_FACTOR:
            y, f, lu_n, eta_n, evals, jevs, ok = _flmm_stage1(fun, t, y, f, H[n], c0, lu, eta, tol, scale, sqrt_eps, x)  # fmt: skip
        else:
            y, f, evals, jevs, ok = _pitrap_stage1(fun, t, y, f, H[n], c0, tol, scale, sqrt_eps, x)
            lu_n, eta_n = lu, eta
        if not ok or y - y != 0.0 or f - f != 0.0:
            code = HAND_BACK
            break
        lu, eta = lu_n, eta_n
        nfev += 1 + evals
        njev += jevs
        code = keep_step(n, y, f, Y, F, H, K, 1, block, N, stop, direct_max)
        n += 1
        if code != DONE:  # BLOCK_END: an FFT level, Python adds it
            break
    state[0] = lu
    state[1] = eta
    state[2] += nfev
    state[3] += njev
    return code, n


def _implicit_system_steps(fun, n, stop, Y, F, H, K, c0, t0, h, N, t_end, block, direct_max, tol, scale, sqrt_eps, A, piv, state):  # fmt: skip
    """:func:`_implicit_scalar_steps` for ``nc`` components: ``state = [has factor, eta, nfev,
    njev]``, the FLMMs' kept factor in ``A, piv`` (pi-trap's work arrays); on ``HAND_BACK`` the
    state, kept factor included, is the one from before step ``n``."""
    nc = c0.size
    has = state[0] != 0.0
    eta = state[1]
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
        t = t0 + h * n if n != N else t_end
        y[:] = Y[n - 1]
        ok = eval_rows(fun, t, y, x, f)
        if ok and KEPT_FACTOR:
            A0[:, :] = A
            piv0[:] = piv
            has_n, eta_n, evals, jevs, ok = _flmm_stage(fun, t, y, f, H, n, c0, has, eta, tol, scale, sqrt_eps, A, piv, x, g)  # fmt: skip
        elif ok:
            evals, jevs, ok = _pitrap_stage(fun, t, y, f, H, n, c0, tol, scale, sqrt_eps, A, piv, x, g)
            has_n, eta_n = has, eta
        if not ok or not _all_finite(y, f):
            if KEPT_FACTOR:
                A[:, :] = A0
                piv[:] = piv0
            code = HAND_BACK
            break
        has, eta = has_n, eta_n
        nfev += 1 + evals
        njev += jevs
        code = keep_step_rows(n, y, f, Y, F, H, K, 1, block, N, stop, direct_max)
        n += 1
        if code != DONE:  # BLOCK_END: an FFT level, Python adds it
            break
    state[0] = 1.0 if has else 0.0
    state[1] = eta
    state[2] += nfev
    state[3] += njev
    return code, n


def _copy(loop: Any, name: str, kept_factor: bool) -> Any:
    """The time loop ``loop`` as a function ``name`` over globals in which ``KEPT_FACTOR`` is
    ``kept_factor``: numba compiles a global as a constant, so each scheme's compiled loop holds
    only its own Newton iteration (no test of the other's per step), from one source."""
    scope = dict(loop.__globals__, KEPT_FACTOR=kept_factor)
    copy = types.FunctionType(loop.__code__, scope, name, loop.__defaults__)
    copy.__qualname__, copy.__doc__ = name, loop.__doc__  # the qualified name keys numba's cache
    return copy


#: the FLMMs' iteration in the loops' source (a constant of each compiled copy, :func:`_copy`)
KEPT_FACTOR = False

_SCALAR = steps_signature("f8[:] f8[:] f8[::1] f8[::1] f8 f8 f8 i8 f8 i8 i8 f8 f8 f8 f8[::1]")
_SYSTEM = steps_signature(
    "f8[:,:] f8[:,:] f8[::1] f8[::1] f8[::1] f8 f8 i8 f8 i8 i8 f8 f8 f8 f8[:,::1] i4[::1] f8[::1]"
)

#: ``(scalar, system)`` loops by ``kept_factor``: pi-trap's (False) and the FLMMs' (True)
implicit_steps = {
    kept: (
        Kernel(_copy(_implicit_scalar_steps, f"_{name}_scalar_steps", kept), _SCALAR),
        Kernel(_copy(_implicit_system_steps, f"_{name}_system_steps", kept), _SYSTEM),
    )
    for kept, name in ((False, "pitrap"), (True, "flmm"))
}


def implicit_advance(
    scheme: Any, fun: Any, k: int, stop: int, Y: np.ndarray, times: np.ndarray, python_advance: PythonAdvance,
    *, kept_factor: bool, compiled: bool = True,
) -> Outcome:  # fmt: skip
    """``UniformScheme.advance`` (no monitor, no ``jac``) of a ``PITrapezoid``
    (``kept_factor=False``) or an ``FLMMTrapezoid`` (``True``: its starting block, steps ``<=
    scheme.s``, and its kept factor) by the kernels; the starting block and any step they hand
    back go to ``python_advance(k, stop, Y, times)`` (the scheme's Python loop), which also
    gives the status and message of a finished run. ``fun``: the numba function
    (:func:`.jit.compiled_rhs`); ``compiled=False`` runs the kernels' source as Python."""
    if kept_factor and k <= scheme.s:
        last, status, message = python_advance(k, min(stop, scheme.s + 1), Y, times)
        if status != 0 or last + 1 >= stop:
            return last, status, message
        k = last + 1
    conv, H, K, N, t0, h, t_end = uniform_grid(scheme, times)
    lu = scheme._lu if kept_factor else None
    eta = float(scheme._eta) if kept_factor else 1.0
    nc = scheme.alpha.size
    A, piv = np.zeros((nc, nc)), np.zeros(nc, dtype=np.int32)  # a system's factor
    c0: Any
    factor: tuple[np.ndarray, ...]
    steps = implicit_steps[kept_factor][0 if nc == 1 else 1]
    run = steps if compiled else steps.py
    if nc == 1:
        rows, c0, factor = (Y[:, 0], conv.F[:, 0]), float(scheme.c0[0]), ()
        state = np.array([math.nan if lu is None else float(lu), eta, 0.0, 0.0])
    else:
        rows, c0, factor = (Y, conv.F), np.ascontiguousarray(scheme.c0, dtype=float), (A, piv)
        if lu is not None:
            A[:], piv[:] = lu
        state = np.array([0.0 if lu is None else 1.0, eta, 0.0, 0.0])
    code, n = run_blocks(
        run, conv, fun, k, stop, *rows, H, K, c0, t0, h, N, t_end, conv.block, DIRECT_MAX, scheme.newton_tol,
        scheme.scale, SQRT_EPS, *factor, state,
    )  # fmt: skip
    scheme.stats.nfev += int(state[2])
    scheme.stats.njev += int(state[3])
    if kept_factor:  # the factor and eta the Python loop goes on with
        if nc == 1:
            scheme._lu = None if math.isnan(state[0]) else float(state[0])
        else:
            scheme._lu = (A, piv) if state[0] else None
        scheme._eta = float(state[1])
    return python_advance(n, stop, Y, times)  # DONE: n == stop (no step); HAND_BACK: step n again
