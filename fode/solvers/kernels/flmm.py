r"""The simplified Newton iteration of ``flmm-trap`` / ``flmm-bdf2`` in the compiled loops (the
``fast`` extra), and the Newton pieces every implicit kernel uses.

:func:`newton_verdict` is the stopping rule of ``FLMMTrapezoid._newton`` (the Python path calls
it too): the estimated error ``eta |delta|`` (``eta = theta / (1 - theta)``, ``theta`` the
contraction rate; Hairer and Wanner, Solving ODEs II, IV.8) against ``newton_tol`` times the
solution's size, one refresh of the factor when the iteration stops contracting.
:func:`_flmm_stage1` and :func:`_flmm_stage` solve the stage ``y = base + h^a omega_0 f(t, y)``
with the factor ``1 - h^a omega_0 J`` kept between steps (refreshed by the forward-difference
Jacobian of :func:`fode.solvers.newton.numerical_jacobian`); the time loop around them is
:mod:`.implicit`'s. The pieces: one evaluation (:func:`_eval1`), the factor
(:func:`_scalar_factor`, :func:`_system_factor` with an LU in place), one correction
(:func:`_newton1`, :func:`_newton_update`).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import Kernel, signature
from .levels import eval_rows

__all__ = ["CONVERGED", "FAILED", "GO_ON", "REFRESH", "newton_verdict"]

#: square root of the float64 epsilon: the relative step of the forward-difference Jacobian
SQRT_EPS = math.sqrt(np.finfo(float).eps)

#: verdicts of :func:`newton_verdict` on an iteration
GO_ON, CONVERGED, REFRESH, FAILED = 0, 1, 2, 3


def newton_verdict(size, last, eta, refreshed, tol, ref):
    """``(verdict, eta)`` after a simplified Newton correction of size ``size`` (``last``: the
    previous one, 0 after a new factor; ``eta``: the error factor so far; ``ref``: the
    solution's size): ``FAILED`` (``size`` not finite, or not contracting after the one
    refresh), ``REFRESH`` (``theta = size / last >= 0.5``), ``CONVERGED`` (``eta size <= tol
    ref`` or ``size <= 1e-15 ref``) or ``GO_ON``; ``eta = theta / (1 - theta)`` when ``theta``
    is known and below 0.5."""
    if not size < np.inf:  # NaN or infinite
        return FAILED, eta
    if last > 0.0:
        theta = size / last
        if theta >= 0.5:  # not contracting: refresh the factor once
            return (FAILED if refreshed else REFRESH), eta
        eta = theta / (1.0 - theta)
    if eta * size <= tol * ref or size <= 1e-15 * ref:
        return CONVERGED, eta
    return GO_ON, eta


newton_verdict_kernel = Kernel(newton_verdict, signature("i8 f8", "f8 f8 f8 b1 f8 f8"), inline=True)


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


def _flmm_stage1(fun, t, y, f, base, c0, lu, eta, tol, scale, sqrt_eps, x):
    """``FLMMTrapezoid._newton`` for one component from ``y`` (``f = f(t, y)``) with the kept
    factor ``lu`` (NaN: none yet, made here) and the previous step's ``eta``: ``(y, f, lu, eta,
    nfev, njev, ok)``, the evaluations after the first."""
    nfev = 0
    njev = 0
    if lu != lu:  # no factor yet: the forward-difference Jacobian at the first value
        lu, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)
        if bad:
            return y, f, lu, eta, nfev, njev, False
        nfev += 1
        njev += 1
    eta = max(eta, 1e-16) ** 0.8
    last = 0.0
    refreshed = False
    for _ in range(30):
        y, f, size, good = _newton1(fun, t, y, base, c0, f, lu, x)
        if not good:
            break
        nfev += 1
        verdict, eta = newton_verdict(size, last, eta, refreshed, tol, max(abs(y), scale, 1e-300))
        if verdict == CONVERGED:
            return y, f, lu, eta, nfev, njev, True
        if verdict == FAILED:
            break
        last = size
        if verdict == REFRESH:
            lu, bad = _scalar_factor(fun, t, y, f, c0, scale, sqrt_eps, x)
            if bad:
                break
            nfev += 1
            njev += 1
            refreshed, last, eta = True, 0.0, 1.0
    return y, f, lu, eta, nfev, njev, False


flmm_stage1_kernel = Kernel(
    _flmm_stage1, signature("f8 f8 f8 f8 i8 i8 b1", "rhs f8 f8 f8 f8 f8 f8 f8 f8 f8 f8 f8[::1]"), inline=True
)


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


def _newton_step(fun, t, A, piv, g, y, f, H, n, c0, x):
    """:func:`_newton_update` and the evaluation at the new ``y`` (into ``f``; the systems'
    :func:`_newton1`): returns ``(max |correction|, max |y|, ok)``, ``ok`` False (``f`` as it
    was) when ``fun`` returns a wrong shape."""
    size, ymax = _newton_update(A, piv, g, y, f, H, n, c0)
    return size, ymax, eval_rows(fun, t, y, x, f)


def _all_finite(y, f):
    """Whether every entry of ``y`` and ``f`` is finite (``x - x == 0``)."""
    finite = True
    for i in range(y.size):
        if y[i] - y[i] != 0.0 or f[i] - f[i] != 0.0:
            finite = False
    return finite


all_finite_kernel = Kernel(_all_finite, signature("b1", "f8[::1] f8[::1]"))


def _flmm_stage(fun, t, y, f, H, n, c0, has, eta, tol, scale, sqrt_eps, A, piv, x, g):
    """:func:`_flmm_stage1` for ``nc`` components: ``y``, ``f`` in place, the kept factor in
    ``A, piv`` (``has``: it holds one; else made here); returns ``(has, eta, nfev, njev, ok)``."""
    nc = y.size
    nfev = 0
    njev = 0
    bad = False
    if not has:
        bad = _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv) != 0
        nfev += nc
        njev += 1
        has = True
    eta = max(eta, 1e-16) ** 0.8
    last = 0.0
    refreshed = False
    ok = False
    if not bad:
        for _ in range(30):
            size, ymax, good = _newton_step(fun, t, A, piv, g, y, f, H, n, c0, x)
            if not good:
                break
            nfev += 1
            verdict, eta = newton_verdict(size, last, eta, refreshed, tol, max(ymax, scale, 1e-300))
            if verdict == CONVERGED:
                ok = True
                break
            if verdict == FAILED:
                break
            last = size
            if verdict == REFRESH:
                nfev += nc
                njev += 1
                if _system_factor(fun, t, y, f, c0, scale, sqrt_eps, x, A, piv) != 0:
                    break
                refreshed, last, eta = True, 0.0, 1.0
    return has, eta, nfev, njev, ok


lu_factor_kernel = Kernel(_lu_factor, signature("b1", "f8[:,::1] i4[::1]"))
lu_solve_kernel = Kernel(_lu_solve, signature("void", "f8[:,::1] i4[::1] f8[::1]"))
system_factor_kernel = Kernel(
    _system_factor, signature("i8", "rhs f8 f8[::1] f8[::1] f8[::1] f8 f8 f8[::1] f8[:,::1] i4[::1]")
)

newton_update_kernel = Kernel(
    _newton_update, signature("f8 f8", "f8[:,::1] i4[::1] f8[::1] f8[::1] f8[::1] f8[::1] i8 f8[::1]")
)

newton_step_kernel = Kernel(
    _newton_step,
    signature("f8 f8 b1", "rhs f8 f8[:,::1] i4[::1] f8[::1] f8[::1] f8[::1] f8[::1] i8 f8[::1] f8[::1]"),
    inline=True,
)

flmm_stage_kernel = Kernel(
    _flmm_stage,
    signature(
        "b1 f8 i8 i8 b1",
        "rhs f8 f8[::1] f8[::1] f8[::1] i8 f8[::1] b1 f8 f8 f8 f8 f8[:,::1] i4[::1] f8[::1] f8[::1]",
    ),
    inline=True,
)
