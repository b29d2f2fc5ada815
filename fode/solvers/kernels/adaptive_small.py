r"""The adaptive loop of a small ``pece`` system, compiled: many quiet steps in one call.

:func:`fode.solve` without ``h`` takes the steps of a ``pece`` system of a few components
(:data:`fode.solvers.adaptive._SMALL_SYSTEM`; a rebound's contact phase) in float arithmetic
(:meth:`fode.solvers.adaptive._Engine._attempt_small`, :meth:`~fode.solvers.adaptive._Engine.commit`,
the PI controller of :class:`fode.solvers.control.PIController`). :func:`_steps` is that loop in
the numba-compatible subset of Python: on the engine's own arrays (``t``, ``L``, ``J``, ``Z``,
``F``, the exponential moments ``U``) it proposes the next lattice step ``exp(j q)`` (the nearest
to the controller's step, or the one below where that exceeds ``max_step``), attempts
it (the window's moments of the one interval before it, one product with the exponential
moments per order, and for the halves of orders in (1, 2) the same parts of order ``1 + b``,
the corrector start, P (EC)^m E, the estimate, the per-unit-step weight, the
scaled max norm), rejects it (PI retry) or commits it (the oldest window interval absorbed into
the moments, ``U <- e^(-lam h) (U + A0 f_p + A1 f_(p+1))``), with the same arithmetic in the same
order, and returns to the Python loop *before* a step that

* lands on a ``t_eval`` time or ``t_end`` (the loop's own landing rule: within 5 % and within
  ``max_step``),
* is not the usual one (a window of other than one interval, a new interval shorter than
  ``min_lag``, a tolerance scale of 0; the first step where the run has a given ``first_step``
  or events),
* is not finite, or a rejection whose retry would fall below the minimum step,
* is a second rejection in a row that shows a jump of ``f`` (:func:`fode.solvers.adaptive._not_smooth`),
* may hold an event: an event value (a component of ``y``, :data:`EVENT_COMPONENT`, or a short
  polynomial in them, :data:`EVENT_FORM`) that changes sign or lies within rounding of zero,
* is off the lattice (``T - t_n`` differs from its lattice step by more than the slack), or
  beyond the run's lattice table (:class:`SmallPeceLoop` then adds blocks to the table and calls
  the loop again).

Full node arrays are doubled between two calls (:meth:`SmallPeceLoop._call`, by the engine's
``grow``), with no Python step. The first step is the loop's too (:meth:`SmallPeceLoop.first`):
the trial steps of :func:`fode.solvers.control.select_first_step` from the first node (no window,
the moments zero: their products ``+0.0``, the weight 1 but a half's, the estimate the embedded
rectangle rule's ``M1 (f(T, y^P) - f_n)``), as :mod:`.adaptive_scalar`'s; a trial that lands or
lies off the lattice, a value that is not finite or a tolerance scale of 0 returns with nothing
changed (:data:`FIRST`), and the Python loop selects the first step.

The Python loop then takes that step as before, so a run gives the numpy path's steps,
rejections and values bit for bit: the factors of each lattice step are read from the run's one
table of ``e^(-z)``, ``phi1(z)``, ``phi2(z)`` over the products ``z = lam_l h_j``
(:class:`fode.solvers.history.lattice_table.LatticeTable`, filled by numpy; the loop fills its
own rows from it, :func:`_table_row`, with the arithmetic of
:meth:`~fode.solvers.adaptive._Engine._factors`, into factor tables that the runs of a thread on
the same kernel share, :func:`_thread_slot_tables`), and the products with the exponential
moments are ``np.dot`` calls, the same BLAS routines as the numpy path's ``@``
(``tests/test_kernels_adaptive.py``), but for the commit's ``A0 f_p + A1 f_(p+1)``, formed as
``fma(A1, f_(p+1), A0 f_p)`` where that is the numpy path's ``dgemm`` bit for bit
(:func:`fused_pair_product`). The columns of ``U`` of the halves' ``v`` are not moved: no
``pece`` step reads them.

The loop's skeleton (the next target and its landing rule, the verdict on an attempted step with
the rejection streak, the jump test, the PI controller and the new node's bookkeeping, the
factor rows) is written as inlined sub-kernels that the one-component loop
(:mod:`.adaptive_scalar`) shares; the loop's state lives in ``ist``/``fst`` and is updated in
place by them.

Which runs (:func:`small_pece_loop`): numba imported and not switched off (``FODE_NO_NUMBA``), a
``pece`` system of 2 to 8 components (one or more fractional orders with the SOE history, or
every order 1), every event marked (a component of ``y`` or a polynomial form in them), and a
compiled right-hand side: ``fun`` itself a numba function (:func:`.jit.compiled_rhs`) or a
plain ``fun`` that carries a compiled twin (:data:`COMPILED_TWIN`, e.g. the rebound's laws,
:mod:`fode.contact.rebound_twin`). Else the Python loop takes every step. ``steps_kernel.py``
runs the same source as plain Python; :data:`ENABLED` switches the loop off.
"""

from __future__ import annotations

import functools
import itertools
import math
import operator
import sys
import threading
from collections.abc import Sequence
from fractions import Fraction
from typing import Any, NamedTuple

import numpy as np

from ..control import FIRST_STEP_LEVEL, FIRST_STEP_MEASURED_FROM, first_step_exponent, first_step_retry
from ..history import soe as _soe
from ..history.soe import absorb_row
from ..problem import CHECKED_FUN
from .jit import Kernel, compiled_rhs, numba_enabled, signature

__all__ = [
    "COMPILED_TWIN",
    "EVENT_COMPONENT",
    "EVENT_FORM",
    "SmallPeceLoop",
    "capped_lattice_step",
    "clock_step",
    "closed_moments",
    "closed_moments_at",
    "on_lattice",
    "loop_parts",
    "small_pece_loop",
    "steps_kernel",
]

#: attribute of a plain ``fun(t, y)``: ``(g, extra)``, ``g`` a numba function with
#: ``g(t, x) == fun(t, y)`` for ``x = concatenate([y, extra])`` (the parameters of the law ride
#: along in ``x``, so one compiled ``g`` serves every parameter value)
COMPILED_TWIN = "fode_compiled"
#: attribute of an event function ``g(t, y)``: the index ``i`` with ``g(t, y) == y[i]``
EVENT_COMPONENT = "fode_component"
#: attribute of an event function ``g(t, y)``: terms ``((c_1, i_1, p_1), (c_2, i_2, p_2), ...)``
#: with ``g(t, y) == c_1 y[i_1]^p_1 + c_2 y[i_2]^p_2 + ...`` summed left to right, powers 1 or 2
#: (an energy; ``y^2`` as ``y * y``)
EVENT_FORM = "fode_form"

# why a call returned (the ``reason`` slot of the integer state)
(
    LANDING,
    NOT_USUAL,
    FULL,
    ZERO_SCALE,
    NOT_FINITE,
    JUMP,
    TOO_SHORT,
    EVENT,
    SHORT_INTERVAL,
    BATCH,
    MISSING,
    OFF_LATTICE,
) = range(12)
#: :func:`_verdict` of a step the loop rejects and retries (never a reason to return)
REJECTED = 12
#: :attr:`SmallPeceLoop.reason` of a run that did not call the loop: the back-off left the step
#: to the Python loop (:data:`MAX_BACKOFF`), or the one-component loop saw that it would take no
#: step (:meth:`.adaptive_scalar.ScalarPeceLoop.run`)
SKIPPED = 13
#: why a loop returned from the first node without a step (:meth:`SmallPeceLoop.first`): a
#: trial step would land on a stop or lie off the lattice, ``f`` or the step was not finite, a
#: tolerance scale was 0, or no trial met the tolerance; nothing changed, the Python loop selects
#: the first step (``select_first_step``). (14 is the one-component loop's own reason.)
FIRST = 15
#: why a loop returned after it took the landing on the next stop (``t_eval``, ``t_end``) and
#: committed it (:func:`_landing`): the Python loop records the stop and goes on from there
LANDED = 16
#: integer state: n, p, mu, nrejected (out), nfev (out), rejected_last, streak length, reason (out),
#: steps (out), most steps, whether the off-lattice row holds
#: the factors of interval n - 1, the lattice table's column of the kernel's first explicit node
#: (:func:`_table_row`)
_I_N, _I_P, _I_MU, _I_REJ, _I_NFEV, _I_RLAST, _I_STREAK, _I_REASON, _I_STEPS, _I_MAX, _I_OFFROW, _I_KOFF = (
    range(12)
)
#: (the system loop's own slot) whether its commit forms ``A0 f_p + A1 f_(p+1)`` as
#: ``fma(A1, f_(p+1), A0 f_p)`` (:func:`fused_pair_product`) instead of by ``np.dot``
_I_FUSED = 12
#: whether the loop takes the landing on the next stop itself (:func:`_landing`), then returns
#: (:data:`LANDED`)
_I_LAND = 13
#: float state: t0, t_n, h_next, the next landing time, rtol, lattice step q,
#: min_lag, safety, fac_min, fac_max, k1, k2, order, err_prev, the streak's last two (h, err),
#: the per-unit-step cap, the history clock's offset (:func:`clock_step`), the longest step
#: (``min(max_step, span)``), the clock's offset after the proposed lattice step, the span
#: ``t_end - t0`` (the weight of the halves of orders in (1, 2)); for a call from the first
#: node (:meth:`SmallPeceLoop.first`) the first trial step (0: no first step in the loop), the
#: trials' error exponent and the smallest step
(
    _F_T0,
    _F_T,
    _F_H,
    _F_STOP,
    _F_RTOL,
    _F_Q,
    _F_LAG,
    _F_SAFETY,
    _F_FMIN,
    _F_FMAX,
    _F_K1,
    _F_K2,
    _F_ORDER,
    _F_EPREV,
    _F_H1,
    _F_E1,
    _F_H2,
    _F_E2,
    _F_CAP,
    _F_CLOCK,
    _F_HMAX,
    _F_CNEXT,
    _F_SPAN,
    _F_FIRST,
    _F_FEXP,
    _F_FMIN,
) = range(26)
#: slots of the table of lattice factors (direct-mapped by ``j mod _SLOTS``; two more for
#: off-lattice intervals: the call's first interval, :meth:`SmallPeceLoop._fill`, and the
#: landing step's, :func:`_landing`)
_SLOTS = 256
#: lattice index of an interval off the lattice (``fode.solvers.adaptive._OFF_LATTICE``)
_OFF = np.iinfo(np.int64).min
#: after 2, 3, 4, ... calls in a row that took no step (a run that returns before every step: a
#: window that stays long, an event value that stays 0), the next 3, 7, 15, ... steps (at most
#: this many) are the Python loop's alone (the same steps, without the call)
MAX_BACKOFF = 63
#: an event value within this fraction of its terms' sizes of zero counts as a possible root
_EVENT_SLACK = 1e-12
#: most steps of one call
MAX_BATCH = 1 << 20
#: a lattice step whose end is rounded by at most this fraction of the step is taken
#: (:func:`on_lattice`)
LATTICE_SLACK = 1e-11
#: else it is taken where that rounding moves the solution, at the last step's slope, by at most
#: this fraction of each component's tolerance scale ``atol + rtol |y|`` (:func:`on_lattice`)
ROUNDING_SHARE = 1e-3


def _fma(a, b, c):
    """``a b + c`` rounded once (a fused multiply-add), exact: the compiled kernels use the
    hardware's (``llvm.fma``, :class:`_FusedKernel`)."""
    try:
        return float(Fraction(a) * Fraction(b) + Fraction(c))
    except (ValueError, OverflowError):  # (not finite, or beyond the floats: IEEE's a b + c)
        return a * b + c


def _pair_product(A, F2, out):
    """``out = A @ F2`` of an ``(L, 2)`` by a ``(2, m)`` array as ``fma(A1, f1, A0 f0)`` per
    element: the rounding of a BLAS ``dgemm`` with fused multiply-adds over ``k = 0, 1``
    (:func:`fused_pair_product` checks that it is the numpy path's)."""
    for i in range(A.shape[0]):
        a0 = A[i, 0]
        a1 = A[i, 1]
        for c in range(F2.shape[1]):
            out[i, c] = _fma(a1, F2[1, c], a0 * F2[0, c])


def _table_row(j, phi, koff, q, E, A, tab_j):
    """The row of the factor tables that holds lattice step ``j`` (``e^(-lam exp(j q))`` and
    ``[A0, A1]``, the tail's first), filled where not held yet from the run's lattice table
    ``phi`` (:class:`fode.solvers.history.lattice_table.LatticeTable`'s ``e^(-z)``,
    ``phi1(z)``, ``phi2(z)`` stacked, ``(3 split, columns)``; ``koff`` the column of the kernel's
    first explicit node for ``j // split = 0``) by the arithmetic of
    :meth:`fode.solvers.adaptive._Engine._factors`: ``A1 = h phi2``, ``A0 = h phi1 - A1``,
    ``h = exp(j q)``; -1 off the lattice or where the table lacks the step's columns."""
    if j == _OFF or phi.shape[0] == 0:
        return -1
    s = j % _SLOTS
    if s < 0:
        s += _SLOTS
    if tab_j[s] == j:
        return s
    split = phi.shape[0] // 3
    r = j % split
    if r < 0:
        r += split
    col = koff + (j - r) // split
    Lk = E.shape[1]
    if col < 0 or col + Lk - 1 > phi.shape[1]:
        return -1
    h = math.exp(j * q)
    a1 = h * 0.5  # the tail, lam = 0: E = 1, phi1 = 1, phi2 = 1/2
    E[s, 0] = 1.0
    A[s, 0] = h * 1.0 - a1
    A[s, 1] = a1
    for i in range(1, Lk):
        c = col + i - 1
        E[s, i] = phi[r, c]
        a1 = h * phi[2 * split + r, c]
        A[s, 2 * i] = h * phi[split + r, c] - a1
        A[s, 2 * i + 1] = a1
    tab_j[s] = j
    return s


def _step_rows(j, jp, off_held, tab_j, phi, koff, q, E, A):
    """The factor tables' rows of the step (lattice index ``j``) and of the interval before it
    (``jp``; off the lattice its own row, the last, where ``off_held``: the first step of a
    call), -1 where not held (:func:`_table_row`, which fills the lattice rows)."""
    sp = tab_j.size if (jp == _OFF and off_held) else _table_row(jp, phi, koff, q, E, A, tab_j)
    s = _table_row(j, phi, koff, q, E, A, tab_j)
    if sp >= 0 and sp < tab_j.size and tab_j[sp] != jp:  # (evicted by j's row: the Python loop)
        sp = -1
    return s, sp


def closed_moments(near, length, a, ga):
    """The kernel moments ``m0 = int u^(a-1) du / Gamma(a)`` and
    ``m1 = int u^(a-1) (far - u) / length du / Gamma(a)`` over ``u`` in ``[near, far]``,
    ``far = near + length``, in closed form (for an interval next to ``T``), written with
    ``expm1``/``log1p`` so that ``far^b - near^b = near^b expm1(b log1p(length/near))`` keeps
    its digits. The one source of the adaptive loop's closed forms
    (:func:`fode.solvers.adaptive._moment_pair` calls it, the compiled loop inlines it)."""
    if near <= 0.0:
        la = length**a / ga
        return la / a, la / (a * (a + 1.0))
    return closed_moments_at(near, near**a, length, a, ga)


def closed_moments_at(near, na, length, a, ga):
    """:func:`closed_moments` for ``near > 0`` with ``na = near^a`` given (a step's ``h^a``, which
    the loops have already: the same value, one power less)."""
    l1 = math.log1p(length / near)
    d0 = na * math.expm1(a * l1)
    d1 = near * na * math.expm1((a + 1.0) * l1)
    return d0 / (a * ga), ((near + length) * d0 / a - d1 / (a + 1.0)) / (length * ga)


def capped_lattice_step(h, q, h_max):
    """``(j, exp(j q))``: the lattice step nearest to ``h`` (``j`` rounded half to even, as
    Python's ``round``), or the one below where that exceeds ``h_max`` (``max_step``). The one
    source of the adaptive loop's lattice snap (``target`` in
    :func:`fode.solvers.adaptive.solve_adaptive` calls it, the compiled loop inlines it)."""
    u = math.log(h) / q
    j = int(math.floor(u))
    d = u - j
    if d > 0.5 or (d == 0.5 and j % 2 != 0):
        j += 1
    hj = math.exp(j * q)
    if hj > h_max:  # (the nearest lattice step may exceed max_step: the one below)
        j -= 1
        hj = math.exp(j * q)
    return j, hj


def clock_step(t, offset, hj):
    """``(T, offset')``: the end of the lattice step ``hj`` from node time ``t`` on the history
    clock. The exponential moments move by exactly ``hj`` (its lattice factors), so they are
    held at the exact sum of the steps, ``t + offset`` (the node time and the clock's offset,
    a double-double); ``T`` is that sum plus ``hj`` rounded to the nearest float and
    ``offset'`` the part rounded off (Knuth's TwoSum, exact): the nodes never drift from the
    moments' time by more than their own rounding, half an ulp of ``T``, however many steps are
    summed and however small ``hj`` is against ``t`` (``T - t`` then differs from ``hj`` by up
    to an ulp of ``T``). The one source of the adaptive loop's lattice targets and clock
    (:func:`fode.solvers.adaptive.solve_adaptive` and its engine's commit call it, the compiled
    loops inline it)."""
    s = offset + hj
    T = t + s
    b = T - t
    return T, (t - (T - b)) + (s - b)


def on_lattice(offset, hj, Z, Lg, n, atol, rtol):
    """Whether the lattice step ``hj`` from node ``n``, whose end is ``offset`` from the
    history clock's time after it (:func:`clock_step`), is taken: the solution is then the one
    at that time, reported at the rounded node time. Taken where ``|offset|`` is at most
    :data:`LATTICE_SLACK` of ``hj``, or where it moves no component ``y_i`` (``Z[n]``) by more
    than :data:`ROUNDING_SHARE` of its tolerance scale at the last step's slope
    ``(y_n - y_(n-1)) / L_(n-1)`` (``t0`` far from 0, a fine contact late in a run). Else
    (``t`` rounded coarsely against ``hj``: near a singular start at large ``t0``, a blow-up)
    the step is taken off the lattice with its own factors, which brings the clock back to
    the node time."""
    c = abs(offset)
    if c <= LATTICE_SLACK * hj:
        return True
    if n < 1:
        return False
    inv = c / Lg[n - 1]
    for i in range(Z.shape[1]):
        y = Z[n, i]
        if not abs(y - Z[n - 1, i]) * inv <= ROUNDING_SHARE * (atol[i] + rtol * abs(y)):
            return False
    return True


def _moment_pair(near, length, a, ga, gl16, gl4):
    """``fode.solvers.adaptive._moment_pair``: the kernel moments ``m0``, ``m1`` of one interval
    (:func:`closed_moments` next to ``T``, 16- or 4-point Gauss-Legendre farther away)."""
    if near < 4.0 * length:
        return closed_moments(near, length, a, ga)
    rule = gl4 if near >= 32.0 * length else gl16
    s0 = 0.0
    s1 = 0.0
    am1 = a - 1.0
    for i in range(rule.shape[1]):
        ua = (near + length * rule[0, i]) ** am1
        s0 += rule[1, i] * ua
        s1 += rule[2, i] * ua
    return length * s0 / ga, length * s1 / ga


def _largest(v):
    """``max(list)`` of Python: the first element unless a later one is larger (NaN-first stays)."""
    best = v[0]
    for i in range(1, v.size):
        if v[i] > best:
            best = v[i]
    return best


def _evaluate(rhs, T, z, x, out, n_user, high):
    """``out = f(T, z)`` of the reduced system (``fode.solvers.adaptive._Reduced.fun``: the user's
    ``f`` of ``z[:n_user]``, lifted for the orders in (1, 2]); False where ``f`` has the wrong
    size or is not finite."""
    for c in range(n_user):
        x[c] = z[c]
    fv = rhs(T, x)
    if fv.size != n_user:
        return False
    for c in range(n_user):
        out[c] = fv[c]
    for i in range(high.size):
        out[high[i]] = z[n_user + i]
    for i in range(high.size):
        out[n_user + i] = fv[high[i]]
    for c in range(out.size):
        if not math.isfinite(out[c]):
            return False
    return True


def _event_value(y, first, last, comp, power, coef):
    """The value of a marked event at ``y`` (the terms ``first`` to ``last - 1`` of
    :data:`EVENT_FORM`; a component is the one term ``1.0 y[i]``) and the sum of its terms'
    sizes (the value may differ from the event function's by the rounding of that size:
    ``y ** 2`` is not always ``y * y``)."""
    v = 0.0
    size = 0.0
    for k in range(first, last):
        u = y[comp[k]]
        term = coef[k] * (u * u if power[k] == 2 else u)
        v = term if k == first else v + term
        size += abs(term)
    return v, size


def _min_step(t):
    """``fode.solvers.control.min_step``: 16 ulps of ``t``, at least 1e-300."""
    at = abs(t)
    if at == 0.0:
        return 1e-300
    _, e = math.frexp(at)
    return max(16.0 * math.ldexp(1.0, e - 53), 1e-300)


def _next_target(ist, fst, memory, cap_n, Z, Lg, atol):
    """``(T, h, j, reason)``: the end ``T`` of the step the Python loop would attempt next from
    ``t_n`` with the proposed length (``fst``), its length ``h`` (on the lattice ``exp(j q)``,
    else ``T - t_n``), its lattice index ``j`` (``_OFF`` off the lattice) and ``BATCH``; or a
    reason to return before it: not the usual step (the first, a
    window of other than one interval, full arrays, ``h`` not finite), or a landing on the next
    stop (the loop's ``target``: within 5 % and within ``max_step``). On the lattice
    (``memory``) the step is the lattice step ``exp(j q)`` nearest to ``h`` (the one below
    where that exceeds ``max_step``) on the history clock (:func:`clock_step`; the clock's
    offset after it in ``fst``), or ``OFF_LATTICE`` where :func:`on_lattice` refuses it."""
    n = ist[_I_N]
    tn = fst[_F_T]
    h = fst[_F_H]
    stop = fst[_F_STOP]
    h_max = fst[_F_HMAX]
    if not (n > 0 and (n - ist[_I_P] == 1 or not memory) and n + 1 < cap_n):
        return tn, h, _OFF, NOT_USUAL if n + 1 < cap_n else FULL
    if tn + 1.05 * h >= stop and stop - tn <= h_max:
        return tn, h, _OFF, LANDING
    if not (h > 0.0 and h < math.inf):
        return tn, h, _OFF, NOT_USUAL
    if not memory:  # (every order 1: no lattice)
        T = tn + h
        return T, T - tn, _OFF, BATCH
    jj, hj = capped_lattice_step(h, fst[_F_Q], h_max)
    T, offset = clock_step(tn, fst[_F_CLOCK], hj)
    if not on_lattice(offset, hj, Z, Lg, n, atol, fst[_F_RTOL]):
        return tn, h, _OFF, OFF_LATTICE
    fst[_F_CNEXT] = offset
    return T, hj, jj, BATCH


def _landing(ist, fst, memory):
    """After :func:`_next_target`'s ``LANDING``: ``(T, h, reason)``, the landing step on the next
    stop (the Python loop's ``target``: ``T`` the stop, ``h = T - t_n - clock``, off the lattice)
    and ``BATCH`` where the loop takes it (``ist[_I_LAND]`` set; with a history, ``h`` at least
    ``min_lag``: the usual commit), else ``LANDING``: the Python loop's step."""
    T = fst[_F_STOP]
    h = T - fst[_F_T] - fst[_F_CLOCK]
    if ist[_I_LAND] == 0 or not h > 0.0 or (memory and not h >= fst[_F_LAG]):
        return T, h, LANDING
    return T, h, BATCH


def _landing_rows(h, jp, off_held, lam, tab_j, phi, koff, q, E, A):
    """The factor tables' rows of the landing step of length ``h`` (its own row, the last,
    filled by :func:`.soe.absorb_row`) and of the interval before it (``jp``, as
    :func:`_step_rows`; -1 where not held)."""
    sp = tab_j.size if (jp == _OFF and off_held) else _table_row(jp, phi, koff, q, E, A, tab_j)
    s = tab_j.size + 1
    absorb_row(lam, h, E[s], A[s])
    return s, sp


def _event_possible(yn, y, ev_start, ev_comp, ev_pow, ev_coef):
    """Whether a marked event may have a root in the step from ``yn`` to ``y``: a sign change,
    a value within rounding of zero (of either sign: the event function's own rounding may
    differ) or a value that is not finite (the Python loop decides)."""
    for i in range(ev_start.size - 1):
        ga_, sa = _event_value(yn, ev_start[i], ev_start[i + 1], ev_comp, ev_pow, ev_coef)
        gb, sb = _event_value(y, ev_start[i], ev_start[i + 1], ev_comp, ev_pow, ev_coef)
        near = abs(ga_) <= _EVENT_SLACK * sa or abs(gb) <= _EVENT_SLACK * sb
        if near or (ga_ < 0.0) != (gb < 0.0) or not math.isfinite(ga_ + gb):
            return True
    return False


def _verdict(err, evals, T, h, j, yn, y, too_short, t, Jl, Lg, ev_start, ev_comp, ev_pow, ev_coef, ist, fst):
    """The Python loop's verdict on the attempted step of length ``h`` to ``T`` (lattice index ``j``) with error
    norm ``err`` and ``evals`` evaluations of ``f``, from ``y_n = yn`` to ``y``, and its
    bookkeeping in ``ist``, ``fst``:

    * ``err > 1``: rejected (the rejection streak, the jump test of
      :func:`fode.solvers.adaptive._not_smooth` and the retry of
      :meth:`fode.solvers.control.PIController.reject`): ``REJECTED`` with the retry as the next
      proposal, or ``JUMP`` (two rejections in a row whose estimate falls more slowly than
      ``h``) or ``TOO_SHORT`` (a retry below the minimum step), where the Python loop takes it;
    * accepted: ``EVENT`` where a marked event may have a root (:func:`_event_possible`) and
      ``SHORT_INTERVAL`` where the new interval is shorter than ``min_lag`` (``too_short``), for
      the Python loop; else ``BATCH``: node ``n + 1`` is ``T`` (``t``, ``Jl``, ``Lg``), the step
      is counted and the next proposal is the PI controller's
      (:meth:`~fode.solvers.control.PIController.accept`, capped at ``max_step``); the caller
      stores the node's values.

    ``NOT_FINITE`` where ``err`` is not finite."""
    tn = fst[_F_T]
    order = fst[_F_ORDER]
    safety = fst[_F_SAFETY]
    fac_min = fst[_F_FMIN]
    if not math.isfinite(err):
        return NOT_FINITE
    if err > 1.0:
        streak = ist[_I_STREAK]
        if streak >= 1:
            h2 = fst[_F_H2]
            e2 = fst[_F_E2]
            ok = math.isfinite(e2) and math.isfinite(err) and err > 0.0 and h < h2
            if ok and math.log(e2 / err) / math.log(h2 / h) < 1.0:
                return JUMP
        fac = safety * err ** (-1.0 / order)
        retry = h * min(0.9, max(fac_min, fac))
        if retry < _min_step(tn):
            return TOO_SHORT
        ist[_I_REJ] += 1
        ist[_I_NFEV] += evals
        fst[_F_H1] = fst[_F_H2]
        fst[_F_E1] = fst[_F_E2]
        fst[_F_H2] = h
        fst[_F_E2] = err
        ist[_I_STREAK] = streak + 1
        ist[_I_RLAST] = 1
        fst[_F_H] = retry
        return REJECTED
    if _event_possible(yn, y, ev_start, ev_comp, ev_pow, ev_coef):
        return EVENT
    if too_short:
        return SHORT_INTERVAL
    n = ist[_I_N] + 1
    t[n] = T
    Jl[n - 1] = j
    Lg[n - 1] = h
    ist[_I_N] = n
    fst[_F_T] = T
    # the history clock's offset after a lattice step (from _next_target), 0 after another
    fst[_F_CLOCK] = fst[_F_CNEXT] if j != _OFF else 0.0
    ist[_I_NFEV] += evals
    ist[_I_STEPS] += 1
    ist[_I_STREAK] = 0
    # the PI controller's next step
    e_ = max(err, 1e-10)
    fac = safety * e_ ** (-fst[_F_K1] / order) * fst[_F_EPREV] ** (fst[_F_K2] / order)
    fac = min(fst[_F_FMAX], max(fac_min, fac))
    if ist[_I_RLAST] != 0:
        fac = min(fac, 1.0)
    fst[_F_EPREV] = e_
    ist[_I_RLAST] = 0
    fst[_F_H] = min(h * fac, fst[_F_HMAX])
    return BATCH


def _steps(
    rhs,
    x,
    t,
    Lg,
    Jl,
    Z,
    F,
    U,
    lam,
    soe_w,
    E,
    A,
    tab_j,
    phi,
    ag,
    group,
    q,
    z0,
    atol,
    start_law,
    ga,
    g1,
    g2,
    gl16,
    gl4,
    high,
    half_col,
    half_law,
    half_ord,
    ev_start,
    ev_comp,
    ev_pow,
    ev_coef,
    ist,
    fst,
):
    """Quiet steps of the adaptive ``pece`` loop of a small system (module docstring), from node
    ``ist[_I_N]``; the engine's arrays and the integer/float state ``ist``, ``fst`` are updated in
    place, ``ist[_I_REASON]`` says why it returned. The halves ``y`` of orders ``1 + b`` in (1, 2)
    (``fode.solvers.adaptive``, "Orders"): ``half_col[c]`` the column of its ``v`` (-2 at that ``v``,
    whose weight is 0; -1 elsewhere), ``half_law[c]`` its weight's ``(coef, p)`` and ``v0``,
    ``half_ord[g]`` ``(1 + b, Gamma(1 + b), Gamma(2 + b), Gamma(3 + b))`` of order ``b``'s group."""
    m = Z.shape[1]
    n_user = m - high.size
    G = ga.size
    Lk = lam.size
    mu = ist[_I_MU]
    n_start = ist[_I_N]
    t0 = fst[_F_T0]
    rtol = fst[_F_RTOL]
    min_lag = fst[_F_LAG]
    cap = fst[_F_CAP]
    cap_n = t.size
    memory = G > 0  # (else every order is 1: no history, no lattice)
    koff = ist[_I_KOFF]
    q_lat = fst[_F_Q]
    yn = np.empty(m)
    fn = np.empty(m)
    fp = np.empty(m)
    scale = np.empty(m)
    base = np.empty(m)
    c1 = np.empty(m)
    hpow = np.empty(m)
    wgt = np.empty(m)
    z = np.empty(m)
    f_used = np.empty(m)
    f = np.empty(m)
    y = np.empty(m)
    work = np.empty(m)
    gw = np.empty(G)  # per order: the window interval's weight
    gnew = np.empty(G)  # the weight of f_n
    gm1 = np.empty(G)  # M1 = h^a / Gamma(a+2)
    gha = np.empty(G)  # h^a
    gwt = np.empty(G)  # the per-unit-step weight
    soe = np.empty((G, m))
    wE = np.empty(Lk)
    sv = np.empty(m)  # (a product with the exponential moments: np.dot's gemv, without a new array)
    F2 = np.empty((2, m))
    add = np.empty((Lk, m))  # (the commit's A0 f_p + A1 f_(p+1))
    # the halves of orders 1 + b: per group b, the window interval's weight, the weight of f_n,
    # M1 and h^(1 + b) of order 1 + b, and the exponential moments integrated over the step
    hgw = np.empty(G)
    hgnew = np.empty(G)
    hgm1 = np.empty(G)
    hgha = np.empty(G)
    hsoe = np.empty((G, m))
    # and the weights w_l (A0 + A1)_l of the moments' integral, the weight's min(span / h, cap)^b;
    # all functions of the step's length h and the last interval's h' alone, kept for the next
    # attempt of the same two lengths (most steps of a run)
    hwE = np.empty((G, Lk))
    hw1 = np.empty(G)
    hkey = np.full(G, np.nan)  # (h, h') they hold, NaN: none
    hkey_prev = np.full(G, np.nan)
    # per group b: the last interval's length and its power 1 + b (the accepted step's h^(1 + b))
    hlast = np.full(G, -1.0)
    hlast_pow = np.empty(G)
    span = fst[_F_SPAN]
    # per group: whether a component other than a half's v reads its rule (the v of a half is not
    # stepped: its y is integrated directly, ``fode.solvers.adaptive``, "Orders")
    needed = np.zeros(G, dtype=np.bool_)
    for c in range(m):
        if group[c] >= 0 and half_col[c] != -2:
            needed[group[c]] = True
    # the columns of U the commit moves: all but those of the halves' v, which no pece step reads
    # (their group's moments are taken for the other components alone; their own rule is not
    # stepped), so they are left as they are
    upd = np.empty(m, dtype=np.int64)
    n_upd = 0
    for c in range(m):
        if half_col[c] != -2:
            upd[n_upd] = c
            n_upd += 1
    fused = ist[_I_FUSED] != 0
    # the first step's trials (select_first_step, from the first node with fst[_F_FIRST] set):
    # the next trial length, the last trial that met the tolerance (its end, length, lattice
    # index, clock offset, error, unsnapped length, y and f), the rejections and evaluations
    h_try = min(fst[_F_FIRST], fst[_F_HMAX])
    good = False
    g_hu = 0.0  # (the last good trial's unsnapped length; h1, e1: the last of a positive error)
    h1 = e1 = 0.0
    retried = False
    measured = False  # (a half: the growth by the measured exponent, select_first_step's measured)
    for c in range(m):
        if half_col[c] >= 0 and fst[_F_FEXP] >= FIRST_STEP_MEASURED_FROM:
            measured = True
    tries = 0
    f_rej = 0
    f_evals = 0
    g_T = g_h = g_off = g_err = 0.0
    g_j = _OFF
    g_y = np.empty(m)
    g_f = np.empty(m)
    reason = BATCH
    while ist[_I_STEPS] < ist[_I_MAX]:
        n = ist[_I_N]
        first = n == 0
        landing = False
        if first:  # a trial step: target(h) at t0, its landing or off-lattice end Python's
            tn = fst[_F_T]
            if fst[_F_FIRST] == 0.0 or not n + 1 < cap_n:
                reason = NOT_USUAL
                break
            if tn + 1.05 * h_try >= fst[_F_STOP] and fst[_F_STOP] - tn <= fst[_F_HMAX]:
                reason = FIRST
                break
            if not (h_try > 0.0 and h_try < math.inf):
                reason = FIRST
                break
            if memory:
                jj, h = capped_lattice_step(h_try, q_lat, fst[_F_HMAX])
                T, offset = clock_step(tn, fst[_F_CLOCK], h)
                if not on_lattice(offset, h, Z, Lg, 0, atol, rtol):
                    reason = FIRST
                    break
                fst[_F_CNEXT] = offset
            else:
                jj = _OFF
                T = tn + h_try
                h = T - tn
        else:  # the step the Python loop would attempt: target(h_next)
            T, h, jj, reason = _next_target(ist, fst, memory, cap_n, Z, Lg, atol)
            landing = reason == LANDING
            if landing:  # (the landing on the next stop, where the loop takes it; its own factors)
                T, h, reason = _landing(ist, fst, memory)
                for g in range(G):
                    hkey[g] = math.nan
            if reason != BATCH:
                break
        # the last node as floats
        for c in range(m):
            yn[c] = Z[n, c]
            fn[c] = F[n, c]
            fp[c] = F[n - 1, c] if n > 0 else fn[c]
            scale[c] = atol[c] + rtol * abs(yn[c])
            if not scale[c] > 0.0 and half_col[c] != -2:  # (a half's v: out of the norm)
                reason = ZERO_SCALE
        if reason == ZERO_SCALE:
            if first:
                reason = FIRST
            break
        elapsed = T - t0
        half = 0.5 * h
        if first:  # (no window, no moments yet: their products +0.0, no factor rows read)
            hprev = math.nan
            r = ratio = 0.0
            s = sp = 0
        else:
            hprev = Lg[n - 1]
            r = h / hprev
            ratio = min((T - t0) / h, cap)
            held = n == n_start and ist[_I_OFFROW] != 0
            if landing and memory:
                s, sp = _landing_rows(h, Jl[n - 1], held, lam, tab_j, phi, koff, q_lat, E, A)
            else:
                s, sp = _step_rows(jj, Jl[n - 1], held, tab_j, phi, koff, q_lat, E, A)
            if memory and (s < 0 or sp < 0):
                reason = MISSING
                break
        for g in range(G):
            a = ag[g]
            if needed[g] and first:  # (_attempt_small at the first node: k = 0)
                ha = h**a
                m1_new = ha / g2[g]
                gnew[g] = ha / g1[g] - m1_new + 0.0
                gm1[g] = m1_new
                gha[g] = ha
                for c in range(m):
                    soe[g, c] = 0.0
            elif needed[g]:
                ha = h**a
                m1_new = ha / g2[g]
                if h < 4.0 * hprev:  # (_moment_pair's closed form, h^a known)
                    m0i, m1i = closed_moments_at(h, ha, hprev, a, ga[g])
                else:
                    m0i, m1i = _moment_pair(h, hprev, a, ga[g], gl16, gl4)
                gw[g] = m0i - m1i + 0.0
                gnew[g] = ha / g1[g] - m1_new + m1i
                gm1[g] = m1_new
                gha[g] = ha
                gwt[g] = ratio**a
                for i in range(Lk):
                    wE[i] = soe_w[g, i] * E[s, i]
                np.dot(wE, U, sv)  # (the numpy path's product: BLAS's gemv, into sv)
                for c in range(m):
                    soe[g, c] = sv[c]
            ap = half_ord[g, 0]
            if ap > 0.0 and first:  # (the first node: the new interval's weight alone)
                hap = h**ap
                m1n = hap / half_ord[g, 3]
                hgnew[g] = hap / half_ord[g, 2] - m1n + 0.0
                hgm1[g] = m1n
                hgha[g] = hap
                hw1[g] = min(span / h, cap) ** a
                hkey[g] = math.nan
                for c in range(m):
                    hsoe[g, c] = 0.0
            elif ap > 0.0:  # y of order 1 + a: y_n + h v0 + I^(1+a)[f~](T) - I^(1+a)[f~](t_n)
                if h != hkey[g] or hprev != hkey_prev[g]:  # (else the last attempt's parts)
                    hap = h**ap
                    m1n = hap / half_ord[g, 3]
                    gap = half_ord[g, 1]
                    if h < 4.0 * hprev:  # (_moment_pair's closed form, h^(1 + a) known)
                        m0t, m1t = closed_moments_at(h, hap, hprev, ap, gap)
                    else:
                        m0t, m1t = _moment_pair(h, hprev, ap, gap, gl16, gl4)
                    # the interval seen from t_n (closed_moments at near = 0), its power that of
                    # the step that made it where this loop took that step
                    if hprev != hlast[g]:
                        hlast[g] = hprev
                        hlast_pow[g] = hprev**ap
                    la = hlast_pow[g] / gap
                    m0n, m1nn = la / ap, la / (ap * (ap + 1.0))
                    d1 = m1t - m1nn
                    hgw[g] = (m0t - m0n) - d1 + 0.0
                    hgnew[g] = hap / half_ord[g, 2] - m1n + d1
                    hgm1[g] = m1n
                    hgha[g] = hap
                    for i in range(Lk):  # (row s holds lattice step j, a function of h)
                        hwE[g, i] = soe_w[g, i] * (A[s, 2 * i] + A[s, 2 * i + 1])
                    hw1[g] = min(span / h, cap) ** a  # (a = b, the order of the group)
                    hkey[g] = h
                    hkey_prev[g] = hprev
                np.dot(hwE[g], U, sv)
                for c in range(m):
                    hsoe[g, c] = sv[c]
        for c in range(m):
            g = group[c]
            fc = fn[c]
            vc = half_col[c]
            if vc == -2:  # the v of a half: not stepped, its y = y_n + 0 f(T)
                base[c] = yn[c]
                c1[c] = 0.0
                hpow[c] = 0.0
                wgt[c] = 0.0
                z[c] = yn[c]
                continue
            if vc >= 0:  # a half y of order 1 + b (b the order of its v)
                gh = group[vc]
                b = yn[c] + h * half_law[c, 2] + hgnew[gh] * fc
                if not first:
                    b += hgw[gh] * fp[c]
                b += hsoe[gh, c]
                cc = hgm1[gh]
                hpow[c] = hgha[gh]
                wgt[c] = hw1[gh] * min(half_law[c, 0] * elapsed ** half_law[c, 1] / h, cap)
            elif g < 0:
                b = yn[c] + half * fc
                cc = half
                hpow[c] = h
                coef = start_law[c, 0]  # S(T - t0) / h (adaptive.py, "Controller")
                if first:
                    wgt[c] = 1.0
                else:
                    wgt[c] = min(coef * elapsed ** start_law[c, 1] / h, cap) if coef != 0.0 else ratio
            else:
                b = z0[c] + gnew[g] * fc
                if not first:
                    b += gw[g] * fp[c]
                b += soe[g, c]
                cc = gm1[g]
                hpow[c] = gha[g]
                wgt[c] = 1.0 if first else gwt[g]
            base[c] = b
            c1[c] = cc
            pc = b + cc * fc
            if not first:
                pc += cc * (fc - fp[c]) * r  # the trapezoid, f(T) extrapolated linearly
            z[c] = pc
        # P (EC)^m E: correct while the next correction would move y by more than a tenth of
        # the tolerance and the corrections contract
        if not _evaluate(rhs, T, z, x, f_used, n_user, high):
            reason = FIRST if first else NOT_FINITE
            break
        for c in range(m):  # (a half's reduced rhs is the f of its v)
            if half_col[c] >= 0:
                f_used[c] = f_used[half_col[c]]
        evals = 1
        size = math.inf
        failed = False
        for i in range(mu):
            if i:
                for c in range(m):
                    f_used[c] = f[c]
            for c in range(m):
                y[c] = base[c] + c1[c] * f_used[c]
            if not _evaluate(rhs, T, y, x, f, n_user, high):
                failed = True
                break
            for c in range(m):
                if half_col[c] >= 0:
                    f[c] = f[half_col[c]]
            evals += 1
            for c in range(m):
                work[c] = abs(f[c] - f_used[c]) * (c1[c] * wgt[c] / scale[c])
            new = _largest(work)
            if not (new > 0.1 and new < 0.5 * size):
                break
            size = new
        finite = not failed
        for c in range(m):
            if not math.isfinite(y[c]):
                finite = False
        if not finite:
            reason = FIRST if first else NOT_FINITE
            break
        # the estimate (interpolation error plus the corrector's defect) and its norm
        rr = r / (1.0 + r)
        err = 0.0
        for c in range(m):
            if half_col[c] == -2:  # (a half's v: no part in the norm)
                continue
            g_ = fn[c]
            uc = f[c]
            if first:  # (the embedded rectangle rule's M1 (f(T, y^P) - f_n))
                e = wgt[c] * (c1[c] * (f_used[c] - g_))
            else:
                e = wgt[c] * ((uc - g_ - (g_ - fp[c]) * r) * (q[c] * hpow[c] * rr) + c1[c] * (f_used[c] - uc))
            e = abs(e) / (atol[c] + rtol * max(abs(yn[c]), abs(y[c])))
            if not e <= err:  # (NaN: inf)
                err = e if e == e else math.inf
        if first:  # select_first_step (safety 0.8) on the trial's error
            tries += 1
            f_evals += evals
            take = False
            if err <= 1.0:
                good = True
                g_T, g_h, g_j, g_err, g_hu = T, h, jj, err, h_try
                g_off = fst[_F_CNEXT] if memory else 0.0
                for c in range(m):
                    g_y[c] = y[c]
                    g_f[c] = f[c]
                if err >= 0.05 or h_try >= fst[_F_HMAX] or retried:
                    take = True
                else:
                    if err > 0:
                        if measured:  # (aimed at the level where the later steps settle)
                            k = first_step_exponent(fst[_F_FEXP], h1, e1, h_try, err)
                            fac = min(1e4, (FIRST_STEP_LEVEL / err) ** (1.0 / k))
                        else:
                            fac = min(1e4, 0.8 * err ** (-1.0 / fst[_F_FEXP]))
                        h1, e1 = h_try, err
                    else:
                        fac = 1e4
                    h_try = min(h_try * fac, fst[_F_HMAX])
            else:
                f_rej += 1
                if good:  # (the grown step failed: (measured) one retry, else the last good one)
                    h_r = (
                        first_step_retry(h_try, err, h1, e1, g_hu, FIRST_STEP_LEVEL)
                        if measured and not retried
                        else 0.0
                    )
                    if h_r == 0.0:
                        take = True
                    else:
                        retried = True
                        h_try = h_r
                else:
                    fac = (
                        0.25
                        if not math.isfinite(err)
                        else max(1e-8, min(0.5, 0.8 * err ** (-1.0 / fst[_F_FEXP])))
                    )
                    h_try *= fac
                    if h_try < fst[_F_FMIN]:
                        reason = FIRST
                        break
            if not take and tries == 60:
                if not good:
                    reason = FIRST
                    break
                take = True
            if not take:
                continue
            # the pending first step accepted (_verdict: the node, the clock, the PI controller;
            # the commit's other case, n - p = 1, leaves the zero moments as they are)
            fst[_F_CNEXT] = g_off
            reason = _verdict(g_err, f_evals, g_T, g_h, g_j, yn, g_y, False, t, Jl, Lg, ev_start, ev_comp, ev_pow, ev_coef, ist, fst)  # fmt: skip
            if reason != BATCH:  # (a marked event may have a root: the Python loop's trials)
                ist[_I_NFEV] = 0
                ist[_I_STEPS] = 0
                reason = FIRST
                break
            ist[_I_REJ] += f_rej
            for c in range(m):
                Z[1, c] = g_y[c]
                F[1, c] = g_f[c]
            continue
        reason = _verdict(err, evals, T, h, jj, yn, y, memory and not h >= min_lag, t, Jl, Lg, ev_start, ev_comp, ev_pow, ev_coef, ist, fst)  # fmt: skip
        if reason == REJECTED:
            continue
        if reason != BATCH:
            break
        # commit: the new node's values, and interval n - 1 (the window's oldest) into the moments
        n += 1
        for c in range(m):
            Z[n, c] = y[c]
            F[n, c] = f[c]
        if memory:
            for c in range(m):
                F2[0, c] = F[n - 2, c]
                F2[1, c] = F[n - 1, c]
            if fused:  # (A0 f_p + A1 f_(p+1) with the rounding of the numpy path's dgemm)
                for k in range(n_upd):  # (column by column: each element's operations as before)
                    c = upd[k]
                    f0 = F2[0, c]
                    f1 = F2[1, c]
                    for i in range(Lk):
                        U[i, c] = (U[i, c] + _fma(A[sp, 2 * i + 1], f1, A[sp, 2 * i] * f0)) * E[s, i]
            else:
                np.dot(A[sp].reshape((Lk, 2)), F2, add)  # (the numpy path's product, BLAS's rounding)
                for k in range(n_upd):
                    c = upd[k]
                    for i in range(Lk):
                        U[i, c] = (U[i, c] + add[i, c]) * E[s, i]
            ist[_I_P] = n - 1
        for g in range(G):  # (the new interval's power 1 + b, for the next step's window)
            if half_ord[g, 0] > 0.0:
                hlast[g] = h
                hlast_pow[g] = hgha[g]
        if landing:  # (the stop's record is the Python loop's)
            reason = LANDED
            break
    ist[_I_REASON] = reason


class _FusedKernel(Kernel):
    """:func:`_fma` compiled as LLVM's ``llvm.fma.f64`` (one instruction where the CPU has it;
    numba has no ``math.fma``)."""

    def compiled(self) -> Any:
        if self._compiled is None:
            from numba.core import types as nbtypes
            from numba.extending import intrinsic

            @intrinsic
            def fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
                def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
                    return builder.fma(*args)

                return nbtypes.float64(nbtypes.float64, nbtypes.float64, nbtypes.float64), codegen

            self._compiled = fma
        return self._compiled


_fma_k = _FusedKernel(_fma, signature("f8", "f8 f8 f8"))
_pair_product_k = Kernel(_pair_product, signature("void", "f8[:,::1] f8[:,::1] f8[:,::1]"))
_table_row_k = Kernel(
    _table_row, signature("i8", "i8 f8[:,::1] i8 f8 f8[:,::1] f8[:,::1] i8[::1]"), inline=True
)
_step_rows_k = Kernel(
    _step_rows, signature("i8 i8", "i8 i8 b1 i8[::1] f8[:,::1] i8 f8 f8[:,::1] f8[:,::1]"), inline=True
)
#: the phi functions' series and closed forms (:mod:`.soe`'s, the one source) and the landing
#: step's factor row (:func:`.soe.absorb_row`), compiled
_phi_series_k = Kernel(_soe.phi_series, signature("f8 f8", "f8"), inline=True)
_phi_closed_k = Kernel(_soe.phi_closed, signature("f8 f8", "f8 f8"), inline=True)
absorb_row_k = Kernel(absorb_row, signature("void", "f8[::1] f8 f8[::1] f8[::1]"), inline=True)
_landing_k = Kernel(_landing, signature("f8 f8 i8", "i8[::1] f8[::1] b1"), inline=True)
_landing_rows_k = Kernel(
    _landing_rows,
    signature("i8 i8", "f8 i8 b1 f8[::1] i8[::1] f8[:,::1] i8 f8 f8[:,::1] f8[:,::1]"),
    inline=True,
)
closed_moments_at_k = Kernel(closed_moments_at, signature("f8 f8", "f8 f8 f8 f8 f8"), inline=True)
closed_moments_k = Kernel(closed_moments, signature("f8 f8", "f8 f8 f8 f8"), inline=True)
capped_lattice_step_k = Kernel(capped_lattice_step, signature("i8 f8", "f8 f8 f8"), inline=True)
clock_step_k = Kernel(clock_step, signature("f8 f8", "f8 f8 f8"), inline=True)
on_lattice_k = Kernel(on_lattice, signature("b1", "f8 f8 f8[:,::1] f8[::1] i8 f8[::1] f8"), inline=True)
_moment_pair_k = Kernel(_moment_pair, signature("f8 f8", "f8 f8 f8 f8 f8[:,::1] f8[:,::1]"), inline=True)
_largest_k = Kernel(_largest, signature("f8", "f8[::1]"), inline=True)
_evaluate_k = Kernel(_evaluate, signature("b1", "rhs f8 f8[::1] f8[::1] f8[::1] i8 i8[::1]"), inline=True)
_min_step_k = Kernel(_min_step, signature("f8", "f8"), inline=True)
first_step_exponent_k = Kernel(first_step_exponent, signature("f8", "f8 f8 f8 f8 f8"), inline=True)
first_step_retry_k = Kernel(first_step_retry, signature("f8", "f8 f8 f8 f8 f8 f8"), inline=True)
_event_value_k = Kernel(
    _event_value, signature("f8 f8", "f8[::1] i8 i8 i8[::1] i8[::1] f8[::1]"), inline=True
)
_next_target_k = Kernel(
    _next_target, signature("f8 f8 i8 i8", "i8[::1] f8[::1] b1 i8 f8[:,::1] f8[::1] f8[::1]"), inline=True
)
_event_possible_k = Kernel(
    _event_possible, signature("b1", "f8[::1] f8[::1] i8[::1] i8[::1] i8[::1] f8[::1]"), inline=True
)
_verdict_k = Kernel(
    _verdict,
    signature(
        "i8",
        "f8 i8 f8 f8 i8 f8[::1] f8[::1] b1 f8[::1] f8[::1] i8[::1] i8[::1] i8[::1] i8[::1] f8[::1] i8[::1] f8[::1]",
    ),
    inline=True,
)
#: the loop (:func:`_steps`); ``steps_kernel.py`` is its source run as Python
_SIGNATURE = (
    "rhs f8[::1] f8[::1] f8[::1] i8[::1] f8[:,::1] f8[:,::1] f8[:,::1] f8[::1] f8[:,::1] f8[:,::1] "
    "f8[:,::1] i8[::1] f8[:,::1] f8[::1] i8[::1] f8[::1] f8[::1] f8[::1] f8[:,::1] f8[::1] f8[::1] "
    "f8[::1] f8[:,::1] f8[:,::1] i8[::1] i8[::1] f8[:,::1] f8[:,::1] i8[::1] i8[::1] i8[::1] f8[::1] "
    "i8[::1] f8[::1]"
)
steps_kernel = Kernel(_steps, signature("void", _SIGNATURE))


def array_kinds(codes: str) -> tuple[tuple[np.dtype, int], ...]:
    """``(dtype, ndim)`` of each array argument after ``rhs`` in the argument codes ``codes``
    (:func:`.jit.signature`; C-contiguous arrays of ``f8`` or ``i8`` only)."""
    dtypes = {"f8": np.dtype(np.float64), "i8": np.dtype(np.int64)}
    return tuple((dtypes[code[:2]], 2 if "," in code else 1) for code in codes.split()[1:])


def as_signed(args: tuple, kinds: tuple[tuple[np.dtype, int], ...]) -> bool:
    """Whether ``args`` are C-contiguous arrays of the ``kinds`` (:func:`array_kinds`); the
    module's constant arrays (:func:`signed_constant`) are known without a look."""
    known = _SIGNED_CONSTANTS
    ndarray = np.ndarray
    for a, kind in zip(args, kinds, strict=True):
        if known.get(id(a)) == kind:
            continue
        dtype, ndim = kind
        if a.__class__ is not ndarray or a.ndim != ndim or a.dtype != dtype or not a.flags.c_contiguous:
            return False
    return True


#: ``id`` -> ``(dtype, ndim)`` of the loops' constant arrays: :func:`as_signed` trusts them
_SIGNED_CONSTANTS: dict[int, tuple[np.dtype, int]] = {}
#: the signed arrays themselves, held for the process's life, so that no ``id`` of
#: :data:`_SIGNED_CONSTANTS` is ever reused by another array
_SIGNED_HELD: list[np.ndarray] = []


def signed_constant(a: np.ndarray) -> np.ndarray:
    """Register ``a``, a C-contiguous float or int array the loops only read, with
    :func:`as_signed` (which then skips its checks); ``a`` is held for the process's life.
    Returns ``a``."""
    if a.__class__ is not np.ndarray or a.dtype.kind not in "fi" or not a.flags.c_contiguous:
        raise ValueError("only C-contiguous float or int arrays are signed constants")
    _SIGNED_HELD.append(a)
    _SIGNED_CONSTANTS[id(a)] = (a.dtype, a.ndim)
    return a


_ENTRIES: dict[Kernel, Any] = {}


@functools.cache
def _gauss_rules() -> tuple[np.ndarray, np.ndarray]:
    """The engine's 16- and 4-point Gauss-Legendre rules on [0, 1] (``adaptive._GL16``,
    ``_GL4``: rows of (node, weight, weight (1 - node))) as the loops read them, ``(3, points)``;
    constants, built once (the loops only read them)."""
    from ..adaptive import _GL4, _GL16

    return (
        signed_constant(np.array([[r[k] for r in _GL16] for k in range(3)], dtype=float)),
        signed_constant(np.array([[r[k] for r in _GL4] for k in range(3)], dtype=float)),
    )


def _per_component(value: Any, m: int) -> np.ndarray:
    """``value`` (a float, or an array of shape ``(m,)``) as a new float array of ``m`` values."""
    if value.__class__ is float:
        return np.full(m, value)
    if value.__class__ is np.ndarray and value.shape == (m,):
        return np.array(value, dtype=float)
    return np.array(np.broadcast_to(np.asarray(value, dtype=float), (m,)))


def entry_point(kernel: Kernel) -> Any:
    """The compiled ``kernel``'s one overload, to be called without numba's dispatch, which
    finds the types of all arguments again at every call (about 20 us for the loops here, most
    of it for the compiled ``fun``); the dispatcher itself where numba does not expose the
    overload. The overload does not check its arguments (a strided or int array is read as the
    signature's type without a word): call it with arguments that :func:`as_signed` passes."""
    found = _ENTRIES.get(kernel)
    if found is None:
        fn: Any = kernel.compiled()
        try:
            found = fn.overloads[fn.signatures[0]].entry_point
        except (AttributeError, IndexError, KeyError):  # pragma: no cover - another numba
            found = fn
        _ENTRIES[kernel] = found
    return found


@functools.cache
def fused_pair_product() -> bool:
    """Whether the compiled commit may form ``A0 f_p + A1 f_(p+1)`` by :func:`_pair_product`
    (two multiply-adds per element) instead of a ``dgemm`` call (:data:`_I_FUSED`): where that is
    the numpy path's ``np.dot`` bit for bit (a BLAS whose kernel fuses ``a1 b1 + a0 b0`` as
    ``fma(a1, b1, a0 b0)``), checked once per process on seeded products of the commit's shapes
    (``(L, 2) @ (2, m)``, ``m`` 2 to 8, values over a wide range of exponents)."""
    rng = np.random.default_rng(20261221)
    probe = _pair_product_k.compiled()
    for m in range(2, 9):
        for rows in (3, 61, 124):
            A = rng.standard_normal((rows, 2)) * np.exp2(rng.integers(-40, 40, (rows, 2)))
            F2 = rng.standard_normal((2, m)) * np.exp2(rng.integers(-40, 40, (2, m)))
            want = np.empty((rows, m))
            np.dot(A, F2, out=want)
            got = np.empty((rows, m))
            probe(A, F2, got)
            if not np.array_equal(got, want):
                return False
    return True


def _unwrap(fun: Any) -> Any:
    """``fun`` without the value checks :func:`~fode.solvers.problem.checked_rhs` wrapped around it
    (:data:`~fode.solvers.problem.CHECKED_FUN`; a user's own ``functools.wraps`` decorator stays),
    stopping at a numba function or a function with a :data:`COMPILED_TWIN`."""
    for _ in range(8):
        if hasattr(fun, COMPILED_TWIN) or type(fun).__name__ in ("CPUDispatcher", "Dispatcher"):
            return fun
        inner = getattr(fun, CHECKED_FUN, None)
        if inner is None:
            return fun
        fun = inner
    return fun


def _slot_tables(size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Empty factor tables of a kernel of ``size`` nodes: ``(E, A, tab_j)``, the rows of
    :func:`_table_row` (``_SLOTS`` lattice rows and the off-lattice row) and each lattice row's
    index (none held)."""
    return (
        np.empty((_SLOTS + 2, size)),
        np.empty((_SLOTS + 2, 2 * size)),
        np.full(_SLOTS, _OFF, dtype=np.int64),
    )


#: most factor tables a thread keeps for its compiled loops (:func:`_thread_slot_tables`)
THREAD_SLOT_TABLES = 4
_THREAD = threading.local()


def _thread_slot_tables(key: tuple, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The factor tables (:func:`_slot_tables`) of this thread's compiled loops on the lattice and
    kernel ``key`` (``q``, ``split``, ``k_lo``, ``size``, and whether the loop runs as Python),
    made on first use, at most :data:`THREAD_SLOT_TABLES` of them. A lattice row's values are a
    function of ``key`` and its index ``j`` only (:func:`_table_row`) and a row is read only where
    ``tab_j`` holds its ``j``, so a run reads the rows of the runs before it as its own: its
    results are the same, without a table of its own (about 1 MB) to allocate and fill. The
    off-lattice row is written by each call's :meth:`SmallPeceLoop._fill` and read in that call
    only; runs in other threads have their own tables."""
    store = getattr(_THREAD, "tables", None)
    if store is None:
        store = _THREAD.tables = {}
    tables = store.get(key)
    if tables is None:
        tables = _slot_tables(size)
        while len(store) >= THREAD_SLOT_TABLES:
            store.pop(next(iter(store)))
        store[key] = tables
    return tables


class _LoopConstants(NamedTuple):
    """The arguments of the compiled loops that depend only on an engine's order setup
    (``fode.solvers.adaptive._order_setup``: the orders, the span and the SOE settings), built
    once per setup (:func:`_loop_constants`). The loops only read them."""

    #: per component, its group (-1: order 1); per group a, Gamma(a), Gamma(a+1), Gamma(a+2); per
    #: component the estimate constant q
    per_order: tuple[np.ndarray, ...]
    #: (coef, p) of the start-layer law per component (coef 0: none); high; half (the v column
    #: of a half y, -2 at that v, -1 elsewhere); per group (1 + b, Gamma(1 + b), ...) of a half
    laws: tuple[np.ndarray, ...]
    #: (coef, p, v0) of each half y, v0 left 0 (the run's own)
    half_law: np.ndarray
    #: the float state with its constant slots (the weight's cap, the span) set
    fst: np.ndarray
    #: the SOE weights of the setup's kernel, one row per group (the loops' ``soe_w``)
    soe_w: np.ndarray


#: most :class:`_LoopConstants` kept (one per order setup, the oldest dropped)
_LOOP_CONSTANTS_KEPT = 64
_LOOP_CONSTANTS: dict[int, tuple[Any, _LoopConstants]] = {}
_LOOP_CONSTANTS_LOCK = threading.Lock()  # (runs in threads add and drop entries one at a time)
#: the event arrays of a run without events (read only by the loops)
_NO_EVENTS = (
    signed_constant(np.zeros(1, dtype=np.int64)),
    signed_constant(np.empty(0, dtype=np.int64)),
    signed_constant(np.empty(0, dtype=np.int64)),
    signed_constant(np.empty(0)),
)


def _loop_constants(eng: Any) -> _LoopConstants:
    """The :class:`_LoopConstants` of ``eng`` (an ``_Engine``): the process's for its order setup
    (``eng.setup``, by identity; ``pi-rect``'s own half law excluded: the loops run ``pece``), made
    on first use."""
    setup = eng.setup
    hit = _LOOP_CONSTANTS.get(id(setup))
    if hit is not None and hit[0] is setup and eng.half_coef is setup.half_coef:
        return hit[1]
    from ..control import EPUS_CAP

    m = eng.sys.m
    group = np.full(m, -1, dtype=np.int64)
    for g, (_, idx, *_rest) in enumerate(eng.groups):
        group[np.arange(m)[idx]] = g
    ag = np.array([a for a, *_ in eng.groups], dtype=float)
    ga = np.array(eng.gamma_a, dtype=float)
    g1 = np.array([g1 for _, _, g1, _ in eng.groups], dtype=float)
    g2 = np.array([g2 for *_, g2 in eng.groups], dtype=float)
    q = _per_component(eng.q, m)
    # (coef, p) of the elapsed time S of the order-1 halves and of the order-1 equations coupled
    # to fractional ones (adaptive.py, "Controller"), coef 0 elsewhere
    start_law = np.zeros((m, 2))
    start_law[eng.floored, 0], start_law[eng.floored, 1] = eng.start_coef, eng.start_power
    high = np.array(eng.sys.high, dtype=np.int64)
    half = np.full(m, -1, dtype=np.int64)
    half_law = np.zeros((m, 3))
    half_ord = np.zeros((max(len(eng.groups), 1), 4))
    for (c, g, vcol), coef, power in zip(
        eng.halves, eng.half_coef.tolist(), eng.half_power.tolist(), strict=True
    ):
        half[c], half[vcol] = vcol, -2
        half_law[c, :2] = coef, power
        half_ord[g] = eng.half_orders[g]
    fst = np.zeros(26)
    fst[_F_CAP] = EPUS_CAP
    fst[_F_SPAN] = eng.span
    soe_w = np.empty((0, 0))
    if setup.kernel is not None:
        soe_w = np.ascontiguousarray(np.array(setup.soe_w, dtype=float).reshape(len(eng.groups), -1))
    const = _LoopConstants(
        (group, ag, ga, g1, g2, q), (start_law, high, half, half_ord), half_law, fst, soe_w
    )
    if eng.half_coef is setup.half_coef:
        with _LOOP_CONSTANTS_LOCK:
            while len(_LOOP_CONSTANTS) >= _LOOP_CONSTANTS_KEPT:
                _LOOP_CONSTANTS.pop(next(iter(_LOOP_CONSTANTS)))
            _LOOP_CONSTANTS[id(setup)] = (setup, const)
    return const


class SmallPeceLoop:
    """The compiled loop bound to one run's engine (:func:`small_pece_loop` makes it).

    :meth:`run` takes quiet steps from the engine's current node and returns the next step
    length for the Python loop; the engine (``n``, ``p``, its arrays, ``stats.nfev``), the
    controller (``err_prev``, ``rejected_last``) and the rejection ``streak`` are left as the
    Python loop would have left them after the same steps. ``py=True`` runs the kernel's source
    as Python (the reference of the tests)."""

    #: the loop, and its array arguments' (dtype, ndim) after ``rhs`` (:meth:`_arguments`)
    loop = steps_kernel
    kinds = array_kinds(_SIGNATURE)
    #: whether :meth:`_call` doubles full node arrays (:meth:`fode.solvers.adaptive._Engine.grow`)
    #: and calls the loop again, without a Python step (the one-component loop does so in its own
    #: ``run``, where no starting correction holds arrays of the nodes' size)
    grows = True
    #: the starting correction (the one-component loop's; a system's runs with one take no loop)
    corr: Any = None

    def __init__(self, eng: Any, rhs: Any, extra: np.ndarray, forms: list[tuple], py: bool = False):

        sysm = eng.sys
        m = sysm.m
        self.rhs = rhs
        self.py = py
        self.x = (
            np.zeros(sysm.n)
            if not len(extra)
            else np.concatenate([np.zeros(sysm.n), np.asarray(extra, dtype=float)])
        )
        const = _loop_constants(eng)
        self._setup_soe = (eng.setup.kernel, const.soe_w)  # (the setup's kernel and its weights)
        self.group, self.ag, self.ga, self.g1, self.g2, self.q = const.per_order
        self.z0 = np.ascontiguousarray(sysm.z0, dtype=float)
        self.atol = _per_component(eng.atol, m)
        self.start_law, self.high, self.half, self.half_ord = const.laws
        self.half_law = const.half_law
        if eng.halves:  # (v0 of each half: the run's own)
            self.half_law = const.half_law.copy()
            for c, _, vcol in eng.halves:
                self.half_law[c, 2] = sysm.z0[vcol]
        self.gl16, self.gl4 = _gauss_rules()
        if forms:
            terms = [term for form in forms for term in form]
            self.ev_start = np.array([0, *itertools.accumulate(len(form) for form in forms)], dtype=np.int64)
            self.ev_comp = np.array([i for _, i, _ in terms], dtype=np.int64)
            self.ev_pow = np.array([pw for *_, pw in terms], dtype=np.int64)
            self.ev_coef = np.array([c for c, *_ in terms], dtype=float)
        else:
            self.ev_start, self.ev_comp, self.ev_pow, self.ev_coef = _NO_EVENTS
        self.ist = np.zeros(14, dtype=np.int64)
        if self.loop is steps_kernel and not py:  # (the system loop's commit; Python: np.dot)
            self.ist[_I_FUSED] = int(fused_pair_product())
        self.fst = const.fst.copy()
        self.kernel: Any = None
        self.lam: np.ndarray | None = None
        self.max_steps = MAX_BATCH
        self.steps = 0  # steps taken by the last run
        self.reason = BATCH  # why the last run returned (the loop's reason, or SKIPPED: no call)
        self.idle = 0  # calls in a row that took no step
        self.skip = 0  # calls left to the Python loop before the next try
        self._signed: tuple = ()  # the arguments of the last call that as_signed passed (held)
        self._phi: tuple = (None, None)  # the lattice table's array and the view the loop reads
        self._landed: tuple | None = None  # the loop's last landing: node, length, its factor rows
        #: the run's ``t_end`` (``solve_adaptive`` sets it): with marked events the loop takes the
        #: landing on it alone (:meth:`run`)
        self.end = math.nan

    def _tables(self, eng: Any) -> None:
        """The SOE nodes and weights of the engine's kernel, and its factor tables (this thread's
        for the kernel, :func:`_thread_slot_tables`; again after
        :meth:`fode.solvers.adaptive._Engine._narrow_window` widened the kernel)."""
        kernel = eng.kernel
        self.kernel = kernel
        if kernel is None:  # (every order 1: no history)
            self.lam, self.soe_w = np.empty(0), np.empty((0, 0))
            self.U = np.empty((0, eng.sys.m))
        else:
            self.lam = np.ascontiguousarray(kernel.lam, dtype=float)
            setup_kernel, setup_w = self._setup_soe
            if kernel is setup_kernel:  # (the engine's weights are the setup's: built once)
                self.soe_w = setup_w
            else:  # (a kernel widened by _narrow_window: its own weights)
                self.soe_w = np.ascontiguousarray(
                    np.array(eng.soe_w, dtype=float).reshape(len(eng.groups), -1)
                )
        if kernel is None:
            self.E, self.A, self.tab_j = _slot_tables(0)
        else:  # (the thread's tables for this lattice and kernel, their rows kept from runs before)
            key = (eng.lattice_q, eng.lattice_table.split, kernel.k_lo, kernel.size, self.py)
            self.E, self.A, self.tab_j = _thread_slot_tables(key, kernel.size)

    def _fill(self, eng: Any) -> None:
        """The off-lattice row of the factor tables: the last interval's factors where it is off
        the lattice (a landing, an event's re-take), from the engine's own
        :meth:`~fode.solvers.adaptive._Engine._factors` (the lattice rows the loop fills itself
        from the lattice table, :func:`_table_row`)."""
        n = eng.n
        off = n > 0 and int(eng.J[n - 1]) == _OFF
        if off:
            landed = self._landed
            if landed is not None and landed[0] == n and landed[1] == eng.L[n - 1]:
                self.E[_SLOTS] = landed[2]  # (the loop's own landing on that node: its factors)
                self.A[_SLOTS] = landed[3]
            else:
                col, mat = eng._factors(None, float(eng.L[n - 1]))[:2]
                self.E[_SLOTS] = col[:, 0]
                self.A[_SLOTS] = mat.ravel()
        self.ist[_I_OFFROW] = 1 if off else 0

    def _lattice_table(self, eng: Any) -> np.ndarray:
        """The engine's lattice table as the loop reads it (:func:`_table_row`: its three parts
        stacked, ``(3 split, columns)``), and its column offset set in the state."""
        table = eng.lattice_table
        if table is None:  # (every order 1: no history)
            return np.empty((0, 0))
        c0, phi = table.held
        self.ist[_I_KOFF] = eng.kernel.k_lo - c0
        if phi is not self._phi[0]:  # (one view per array the table holds: the same argument)
            self._phi = (phi, phi.reshape(3 * table.split, -1))
        return self._phi[1]

    def _cover(self, eng: Any) -> bool:
        """After a return for a missing row: the lattice table's columns of the proposed step and
        of the interval before it (by whole blocks); whether the table grew (else the step is
        off the lattice, or its row was evicted: the Python loop takes it)."""
        table, kernel = eng.lattice_table, eng.kernel
        n = int(self.ist[_I_N])
        wanted = [int(eng.J[n - 1])] if n > 0 else []
        h = float(self.fst[_F_H])
        if h > 0.0 and math.isfinite(h):
            wanted.append(capped_lattice_step(h, eng.lattice_q, float(self.fst[_F_HMAX]))[0])
        grew = False
        for j in wanted:
            if j != _OFF:
                grew = table.cover_step(kernel.k_lo, kernel.size, j) or grew
        return grew

    def run(
        self,
        eng: Any,
        ctrl: Any,
        h_next: float,
        stop: float,
        streak: list[tuple[float, float]],
        h_max: float,
    ) -> tuple[float, int]:
        """Quiet steps from the engine's node ``n`` with the next proposed length ``h_next``,
        the next landing time ``stop`` and the longest step ``h_max`` (the Python loop's
        ``min(max_step, span)``: the controller's next step, the lattice snap and the landing
        are capped at it, as there); returns ``(h_next, rejections)`` and updates ``streak`` in
        place."""
        if self.skip:  # (after calls that took no step: see MAX_BACKOFF)
            self.skip -= 1
            self.steps, self.reason = 0, SKIPPED
            return h_next, 0
        if eng.kernel is not self.kernel or self.lam is None:
            self._tables(eng)
        if eng.kernel is not None:
            self._fill(eng)
        ist, fst = self.ist, self.fst
        ist[_I_N], ist[_I_P], ist[_I_MU] = eng.n, eng.p, eng.mu
        ist[_I_RLAST] = 1 if ctrl.rejected_last else 0
        ist[_I_STREAK] = len(streak)
        ist[_I_MAX] = self.max_steps
        # the loop takes the landing on the stop (LANDED); with marked events only on t_end: its
        # factors' exponentials are the C library's, whose last bit moves the roots found after a
        # t_eval landing by the root finder's tolerance, not by rounding
        ist[_I_LAND] = 1 if self.ev_start.size <= 1 or stop == self.end else 0
        fst[_F_T0], fst[_F_T], fst[_F_H], fst[_F_STOP] = eng.t0, eng.t_now, h_next, stop
        fst[_F_CLOCK] = eng.clock
        fst[_F_HMAX] = h_max
        fst[_F_RTOL] = eng.rtol
        memory = eng.kernel is not None
        fst[_F_LAG], fst[_F_Q] = (eng.min_lag, eng.lattice_q) if memory else (math.inf, math.nan)
        fst[_F_SAFETY], fst[_F_FMIN], fst[_F_FMAX] = ctrl.safety, ctrl.fac_min, ctrl.fac_max
        fst[_F_K1], fst[_F_K2], fst[_F_ORDER], fst[_F_EPREV] = ctrl.k1, ctrl.k2, ctrl.order, ctrl.err_prev
        fst[_F_H1], fst[_F_E1] = streak[-2] if len(streak) >= 2 else (math.nan, math.nan)
        fst[_F_H2], fst[_F_E2] = streak[-1] if streak else (math.nan, math.nan)
        ist[_I_REJ] = ist[_I_NFEV] = ist[_I_STEPS] = 0  # (the loop counts on from these)
        self._call(eng, memory)
        self.steps = int(ist[_I_STEPS])
        self.reason = int(ist[_I_REASON])
        if self.reason == LANDED and memory:  # (its factors, for the next call's _fill)
            n = int(ist[_I_N])
            self._landed = (n, float(eng.L[n - 1]), self.E[_SLOTS + 1].copy(), self.A[_SLOTS + 1].copy())
        self.idle = 0 if self.steps else self.idle + 1
        self.skip = min(2**self.idle - 1, MAX_BACKOFF) if self.idle > 1 else 0
        if self.steps:
            eng.n, eng.p = int(ist[_I_N]), int(ist[_I_P])
            eng._t_now = float(fst[_F_T])
            eng.clock = float(fst[_F_CLOCK])
        eng.stats.nfev += int(ist[_I_NFEV])
        ctrl.err_prev = float(fst[_F_EPREV])
        ctrl.rejected_last = bool(ist[_I_RLAST])
        kept = int(ist[_I_STREAK])
        if kept == 0:
            streak.clear()
        elif kept > len(streak):  # (the kernel's rejections: only the last two matter)
            streak[:] = [(float(fst[_F_H1]), float(fst[_F_E1])), (float(fst[_F_H2]), float(fst[_F_E2]))]
            if kept == 1:
                del streak[0]
        return float(fst[_F_H]), int(ist[_I_REJ])

    def first(
        self,
        eng: Any,
        ctrl: Any,
        h_guess: float,
        stop: float,
        streak: list,
        h_max: float,
        exponent: float,
        h_min: float,
    ) -> tuple[float, int]:
        """:meth:`run` from the first node: the loop takes the first step too, by the trial steps
        of :func:`.control.select_first_step` (from ``h_guess``, error exponent ``exponent``,
        smallest step ``h_min``), then the quiet steps after it. Where it takes no step
        (:data:`FIRST`) nothing has changed and the Python loop selects the first step."""
        slots, i_first, i_exp, i_min = self._first_slots()
        slots[i_first], slots[i_exp], slots[i_min] = h_guess, exponent, h_min
        idle, skip = self.idle, self.skip
        try:
            out = self.run(eng, ctrl, h_guess, stop, streak, h_max)
        finally:
            slots[i_first] = 0.0
        if not self.steps:  # (not a call that took no step: the back-off as without it)
            self.idle, self.skip = idle, skip
        return out

    def _first_slots(self) -> tuple[np.ndarray, int, int, int]:
        """Where :meth:`first` hands the loop its trials' start, error exponent and smallest
        step: the float state ``fst`` and its slots (a first step is asked where the first is
        not 0)."""
        return self.fst, _F_FIRST, _F_FEXP, _F_FMIN

    def _call(self, eng: Any, memory: bool) -> None:
        """Calls of the loop on the engine's arrays and the state ``ist``, ``fst`` set by
        :meth:`run`, until it returns for another reason than a lattice step beyond the lattice
        table, which then grows (:meth:`_cover`), or full node arrays, which are doubled
        (:data:`grows`; no Python step is taken for either: the loop goes on from its node)."""
        ist = self.ist
        loop = self.loop
        while True:
            args = self._arguments(eng, memory)
            if self.py:
                kernel = loop.py
            elif self._signed and all(map(operator.is_, args, self._signed)):  # (the last signed)
                kernel = entry_point(loop)
            elif as_signed(args, self.kinds):
                kernel = entry_point(loop)
                self._signed = args
            else:
                kernel = loop
            kernel(self.rhs, *args)
            if ist[_I_REASON] == FULL and self.grows:
                # (eng.t ... eng.F replaced by arrays twice as long, node n's copied: the next call
                # writes into those; the loop's own steps are all on the lattice, so no off-lattice
                # row is read past the call's first node)
                n = int(ist[_I_N])
                if n != eng.n:
                    ist[_I_OFFROW] = 0
                eng.n = n
                eng.grow()
                continue
            if ist[_I_REASON] != MISSING or not memory or not self._cover(eng):
                break

    def _arguments(self, eng: Any, memory: bool) -> tuple:
        """The arguments of :func:`_steps` after ``rhs``."""
        U = eng.U if memory else self.U
        tables = (self.E, self.A, self.tab_j, self._lattice_table(eng))
        arrays = (eng.t, eng.L, eng.J, eng.Z, eng.F, U, self.lam, self.soe_w, *tables)
        per_component = (self.ag, self.group, self.q, self.z0, self.atol, self.start_law, self.ga, self.g1)
        events = (self.ev_start, self.ev_comp, self.ev_pow, self.ev_coef)
        return (
            self.x,
            *arrays,
            *per_component,
            self.g2,
            self.gl16,
            self.gl4,
            self.high,
            self.half,
            self.half_law,
            self.half_ord,
            *events,
            self.ist,
            self.fst,
        )


#: the switch: False makes every adaptive run take its steps in the Python loop
ENABLED = True


def _event_form(fun: Any, n: int) -> tuple | None:
    """The terms of a marked event function (:data:`EVENT_COMPONENT`, :data:`EVENT_FORM`), or None."""
    i = getattr(fun, EVENT_COMPONENT, None)
    if i is not None:
        return ((1.0, int(i), 1),) if isinstance(i, (int, np.integer)) and 0 <= i < n else None
    form = getattr(fun, EVENT_FORM, None)
    try:
        terms = tuple((float(c), int(i), int(pw)) for c, i, pw in form)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        return None
    if not terms or not all(0 <= i < n and pw in (1, 2) and math.isfinite(c) for c, i, pw in terms):
        return None
    return terms


def _form_value(form: tuple, y: np.ndarray) -> float:
    """:func:`_event_value` of ``form`` in Python (its value)."""
    v = 0.0
    for k, (c, i, pw) in enumerate(form):
        u = float(y[i])
        term = c * (u * u if pw == 2 else u)
        v = term if k == 0 else v + term
    return v


def small_pece_loop(eng: Any, specs: Sequence[Any], py: bool = False) -> SmallPeceLoop | None:
    """The compiled loop for the run of ``eng`` (an ``_Engine``) with the event specifications
    ``specs``, or None where it does not apply (module docstring, "Which runs")."""
    if not py and (not ENABLED or "numba" not in sys.modules or not numba_enabled()):
        return None
    memory_ok = eng.kernel is not None if eng.groups else True  # (the SOE history, or every order 1)
    if not (getattr(eng, "small", False) and memory_ok and eng.method == "pece"):
        return None
    parts = loop_parts(eng, specs, py)
    return None if parts is None else SmallPeceLoop(eng, *parts, py=py)


def loop_parts(
    eng: Any, specs: Sequence[Any], py: bool = False
) -> tuple[Any, np.ndarray, list[tuple]] | None:
    """``(rhs, extra, forms)`` of a compiled loop for the run of ``eng`` with the events ``specs``:
    the compiled right-hand side (its Python function with ``py``), the values that ride along in
    its argument (:data:`COMPILED_TWIN`) and each event's terms; None where ``fun`` is not
    compiled or an event is not marked (module docstring, "Which runs")."""
    forms = []
    y = eng.y_now[: eng.sys.n]
    for spec in specs:
        form = _event_form(getattr(spec, "fun", None), y.size)
        if form is None:
            return None
        # a mark that does not hold at the start (beyond rounding): the Python loop
        value, mine = spec(eng.t_now, y.copy()), _form_value(form, y)
        if not abs(value - mine) <= 1e-12 * (abs(value) + abs(mine)):
            return None
        forms.append(form)
    fun = _unwrap(eng.sys.user_fun)
    twin = getattr(fun, COMPILED_TWIN, None)
    g, extra = (fun, np.empty(0)) if twin is None else twin
    rhs = g if py else compiled_rhs(g)
    if rhs is None:
        return None
    return rhs, extra, forms
