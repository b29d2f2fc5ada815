r"""The simplified Newton iteration of ``pi-trap`` in the compiled loops (the ``fast`` extra).

:func:`fode.solvers.newton.solve_implicit_stage` on the stage ``y_n = base_n + h^a c_0 f(t_n,
y_n)`` of :class:`fode.solvers.schemes.pi_trap.PITrapezoid` from the guess ``y_{n-1}``: the
factor ``1 - h^a c_0 J`` from the forward-difference Jacobian of
:func:`fode.solvers.newton.numerical_jacobian` at the guess (no factor is kept between steps),
refreshed whenever a correction is more than half the previous one; converged when a
correction is at most ``newton_tol`` times the solution's size. The time loop around it is
:mod:`.implicit`'s (shared with ``flmm-trap``, whose iteration is :mod:`.flmm`'s).
"""

from __future__ import annotations

import numpy as np

from .flmm import _newton1, _newton_step, _scalar_factor, _system_factor
from .jit import Kernel, signature

__all__: list[str] = []


def _pitrap_stage1(fun, t, y, f, base, c0, tol, scale, sqrt_eps, x):
    """``solve_implicit_stage`` for one component from ``y`` (``f = f(t, y)``): ``(y, f, nfev,
    njev, ok)``, the evaluations after the first."""
    lu, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)  # at the guess
    nfev = 1
    njev = 1
    if bad:
        return y, f, nfev, njev, False
    last = np.inf
    for _ in range(30):
        y, f, size, good = _newton1(fun, t, y, base, c0, f, lu, x)
        if not good:
            break
        nfev += 1
        if not size < np.inf:
            break
        if size <= tol * max(abs(y), scale, 1e-300):
            return y, f, nfev, njev, True
        if size > 0.5 * last:  # not contracting: refresh the factor
            lu, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)
            nfev += 1
            njev += 1
            if bad:
                break
        last = size
    return y, f, nfev, njev, False


def _pitrap_stage(fun, t, y, f, H, n, c0, tol, scale, sqrt_eps, A, piv, x, g):
    """:func:`_pitrap_stage1` for ``nc`` components (the LU factor of ``I - diag(c0) J`` in the
    work arrays ``A, piv``): ``y``, ``f`` in place; returns ``(nfev, njev, ok)``."""
    nc = y.size
    nfev = nc
    njev = 1
    ok = False
    bad = _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv) != 0  # at the guess
    last = np.inf
    if not bad:
        for _ in range(30):
            size, ymax, good = _newton_step(fun, t, A, piv, g, y, f, H, n, c0, x)
            if not good:
                break
            nfev += 1
            if not size < np.inf:
                break
            if size <= tol * max(ymax, scale, 1e-300):
                ok = True
                break
            if size > 0.5 * last:  # not contracting: refresh the factor
                nfev += nc
                njev += 1
                if _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv) != 0:
                    break
            last = size
    return nfev, njev, ok


pitrap_stage1_kernel = Kernel(
    _pitrap_stage1, signature("f8 f8 i8 i8 b1", "rhs f8 f8 f8 f8 f8 f8 f8 f8 f8[::1]"), inline=True
)

pitrap_stage_kernel = Kernel(
    _pitrap_stage,
    signature(
        "i8 i8 b1", "rhs f8 f8[::1] f8[::1] f8[::1] i8 f8[::1] f8 f8 f8 f8[:,::1] i4[::1] f8[::1] f8[::1]"
    ),
    inline=True,
)
