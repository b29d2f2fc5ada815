r"""The adaptive loop of a one-component ``pece`` run, compiled: many quiet steps in one call.

:func:`fode.solve` without ``h`` takes the steps of a one-component ``pece`` run in float
arithmetic (:meth:`fode.solvers.adaptive._Engine._attempt_scalar`, its
:meth:`~fode.solvers.adaptive._Engine.commit` and the PI controller of
:class:`fode.solvers.control.PIController`). :func:`_scalar_steps` is that loop in the
numba-compatible subset of Python, on the engine's own arrays: the lattice step, the history
(``z0``, one dot product of the weighted factors ``w_l e^(-lam_l h)`` with the exponential
moments, the moments of the window's one interval), the corrector start (the trapezoid with
``f(T)`` extrapolated linearly), P (EC)^m E, the estimate (the interpolation error plus the
corrector's defect, per unit step), the secant filter, the error norm, the PI controller's
accept/reject and the commit with its absorb ``U <- e^(-lam h) (U + A0 f_p + A1 f_(p+1))``, with
the scalar path's arithmetic in its order. Order 1 (no history) runs the same loop without the
lattice. With the starting correction (``starting_correction=True``,
:class:`.starting_correction.ScalarCorrection`) the loop also takes the corrected powers'
quadrature from the same weights and factors, the explicit fit
(:func:`.starting_correction.solve_normal`, again only where the fit's node count changed), the
estimate of ``f`` less the fit, and at the commit the powers' moments and the fit's sums; each
``s^gamma`` is computed once per attempt (the same values as the float path's pows). The first
step's trials (the new node fitted alone), the first K steps (the new node fitted too: the
square fit of :meth:`.starting_correction.ScalarCorrection.implicit`), windows of several
intervals and the node arrays' doublings run in the loop too.

It is :mod:`.adaptive_small`'s loop for one component: the same hand-back rules (it returns to
the Python loop before a landing on ``t_eval``/``t_end``, a non-finite value, a jump, a step
below the minimum, a possible event, an off-lattice step or one beyond the lattice table; with
the starting correction also before a step whose commit would fold the run other than in the
usual case, since the fold follows the absorb of the window's old intervals). It also takes the first step (the
trial steps of :func:`.control.select_first_step`, :meth:`ScalarPeceLoop.first`; a trial that
lands or lies off the lattice leaves the selection to Python) and the steps of a window of
several intervals (steps below ``min_lag``), returning between them for the Python loop's
absorb of old intervals (:data:`ABSORB`: numpy's ``exp`` decays) and for the doubling of full
node arrays, and calling again. It has the
same sub-kernels (the lattice target, the factor rows read from the run's lattice table, the
window's moments, the retry and the controller's factor, the marked events' values; inlined)
and the same driver (:class:`~.adaptive_small.SmallPeceLoop`: factor tables, integer/float
state). Only the attempt
and the commit are its own, since the scalar path's sums run in another order than the
system's. A run therefore gives the Python scalar path's steps, rejections, evaluations, values
and events bit for bit (``tests/test_kernels_adaptive_scalar.py``).

Which runs (:func:`scalar_pece_loop`): numba imported and not switched off (``FODE_NO_NUMBA``,
:data:`.adaptive_small.ENABLED`), a one-component ``pece`` run (an order in (0, 1) with the SOE
history, or order 1), every event marked (:data:`~.adaptive_small.EVENT_COMPONENT`,
:data:`~.adaptive_small.EVENT_FORM`) and a compiled right-hand side (``fun`` a numba function, or
one with a :data:`~.adaptive_small.COMPILED_TWIN`). ``scalar_kernel.py`` runs the same source as
plain Python.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..starting_correction import REFIT, solve_normal, stop_test
from . import adaptive_small as _small
from .adaptive_small import (
    _F_CAP,
    _F_CLOCK,
    _F_CNEXT,
    _F_H,
    _F_HMAX,
    _F_LAG,
    _F_Q,
    _F_RTOL,
    _F_STOP,
    _F_T,
    _F_T0,
    _I_KOFF,
    _I_MAX,
    _I_MU,
    _I_N,
    _I_NFEV,
    _I_OFFROW,
    _I_P,
    _I_REASON,
    _I_REJ,
    _I_STEPS,
    _OFF,
    BATCH,
    FIRST,
    FULL,
    LANDED,
    LANDING,
    MISSING,
    NOT_FINITE,
    NOT_USUAL,
    REJECTED,
    ZERO_SCALE,
    SmallPeceLoop,
    _evaluate,
    _landing,
    _landing_rows,
    _moment_pair,
    _next_target,
    _step_rows,
    _table_row,
    _verdict,
    array_kinds,
    capped_lattice_step,
    clock_step,
    closed_moments_at,
    loop_parts,
    on_lattice,
    signed_constant,
)
from .jit import Kernel, numba_enabled, signature

__all__ = ["ScalarPeceLoop", "scalar_kernel", "scalar_pece_loop"]

#: slots of the scalar constants ``par``: the order a (the per-unit-step weight's power), the
#: estimate constant q_a, the secant filter's gain, atol, y0, Gamma(a+1), Gamma(a+2), Gamma(a);
#: for a call from the first node (:meth:`ScalarPeceLoop.first`) the first trial step (0: no
#: first step in the loop), the trials' error exponent and the smallest step
_P_A, _P_Q, _P_GAIN, _P_ATOL, _P_Z0, _P_G1, _P_G2, _P_GA, _P_FIRST, _P_FEXP, _P_FMIN = range(11)
#: most intervals in the exact window before ``min_lag`` is shortened
#: (``fode.solvers.adaptive._WINDOW_MAX`` is this one)
WINDOW_MAX = 4
#: why :func:`_scalar_steps` returned, beyond :mod:`.adaptive_small`'s reasons: the step just
#: committed (its node, ``U <- e^(-lam h) U``) leaves intervals of the window older than
#: ``min_lag``, or more than :data:`WINDOW_MAX` of them; their absorb (decayed by numpy's
#: ``exp``, whose rounding the loop does not reproduce) and the window's narrowing are the
#: Python loop's (:meth:`ScalarPeceLoop.run`), after which the loop goes on
ABSORB = 14


def _corrector(rhs, T, zc, x, fc, no_high, base, c1, pred, f_pred, passes, inv_scale, p_T):
    """P (EC)^m E of one component (:meth:`.adaptive._Engine._attempt_scalar`), from the
    predictor ``pred`` whose ``f`` is ``f_pred``: ``y = base + c1 f`` corrected at most
    ``passes`` times while the next correction would move ``y`` by more than a tenth of the
    (weighted, ``inv_scale``) tolerance and the corrections contract; each ``f`` less ``p_T`` (a
    folded starting correction's ``p(T)``, else 0). Returns ``(y, y_used, f, f_used, evals,
    failed)``: ``y_used``/``f_used`` the last pass's input, ``failed`` a non-finite ``f``."""
    f_used = f_pred
    evals = 1
    y_used = pred
    y = pred
    f = pred
    size = math.inf
    failed = False
    for i in range(passes):
        if i:
            f_used = f
            y_used = y
        y = base + c1 * f_used
        zc[0] = y
        if not _evaluate(rhs, T, zc, x, fc, 1, no_high):
            failed = True
            break
        f = fc[0] - p_T
        evals += 1
        new = abs(c1 * (f - f_used)) * inv_scale
        if not (new > 0.1 and new < 0.5 * size):
            break
        size = new
    return y, y_used, f, f_used, evals, failed


def _first_correction(T, base, c1, w_new, a, ct0, cS, cW, ctab, cdi, cK, cnd, cphi, cpar):
    """The starting correction of a first-step trial (:meth:`.adaptive._Engine._scalar_correction`
    at the first node: no moments, no window, the new node fitted alone,
    :meth:`.starting_correction.ScalarCorrection.implicit` with no nodes): ``(base, c1)``
    corrected, ``w_new`` the weight of ``f_0``; ``cphi`` left with ``s_T^gamma``."""
    s_T = T - ct0
    for r in range(cK):
        ctab[4, r] = 0.0
        cphi[r] = s_T ** ctab[0, r]
    for i in range(cnd):
        kn = 0.0
        qi = kn + w_new * cS[0, i] + c1 * cphi[cdi[i]]
        ctab[4, cdi[i]] = ctab[3, i] * s_T ** (ctab[2, i] + a) - qi
    cW[0, 0] = 1.0 ** ctab[0, 0]  # (V of the new node alone, x = 1; V^T G = e / tau^gamma)
    cW[0, 1] = ctab[4, 0] / s_T ** ctab[0, 0]
    solve_normal(cW, 1)
    gnew = cW[0, 1]
    return base + (0.0 - gnew * cpar[1]), c1 + gnew


def _commit_powers(n1, f, cS, cG, cR, cdi, cK, cnd, clast, cphi, cpar):
    """Node ``n1`` (``f`` there, ``cphi`` its ``s^gamma``) joins the starting correction: its
    powers and, up to the fit's last node, the fit's running sums
    (:meth:`.starting_correction.ScalarCorrection.commit`, its order)."""
    for i in range(cnd):
        cS[n1, i] = cphi[cdi[i]]  # ((T - t0)^gamma: the attempt's)
    if n1 <= clast:
        for r in range(cK):
            for c in range(cK):
                cG[n1, r * cK + c] = cG[n1 - 1, r * cK + c] + cphi[r] * cphi[c]
        for r in range(cK):
            cR[n1, r] = cR[n1 - 1, r] + cphi[r] * (f - cpar[1])


def _scalar_steps(rhs, x, t, Lg, Jl, Z, F, U, soe_w, lam, E, A, tab_j, phi, par, cU, cS, cG, cR, cW, ctab, cdi, cst, cpar, gl16, gl4, ev_start, ev_comp, ev_pow, ev_coef, ist, fst):  # fmt: skip
    """Quiet steps of the adaptive ``pece`` loop of one component (module docstring) from node
    ``ist[_I_N]``: ``Z``, ``F`` hold one column, ``U`` is the exponential moments' column and
    ``soe_w`` the order's SOE weights (empty for order 1); the arrays and the state ``ist``,
    ``fst`` are updated in place (:func:`.adaptive_small._steps`), ``ist[_I_REASON]`` says why
    it returned; ``lam`` the SOE nodes (the landing step's factors, :func:`.adaptive_small._landing`). ``cU`` ... ``cpar``: the starting correction's arrays
    (:meth:`.starting_correction.ScalarCorrection.loop_arrays`; ``cst[0] = 0``: none)."""
    Lk = soe_w.size
    cK = cst[0]  # the starting correction's fitted powers (0: none)
    if cK > 0 and cst[6] == 2:  # (stopped, starting_correction="auto": the plain rule)
        cK = 0
    cnd = cst[1]
    clast = cst[2]
    ct0 = cpar[0]
    cphi = np.empty(max(cK, 1))  # s_T^gamma of the fitted powers (each pow once per attempt)
    crow = np.full(max(cK, 1), -1, dtype=np.int64)  # the column of S holding each power (-1: gamma = 1)
    cV = np.empty((max(cK, 1), max(cK, 1)))  # the first K steps' square fit (ScalarCorrection.implicit)
    cwts = np.empty(WINDOW_MAX + 1)  # the window's weights of f at its nodes p .. n - 1
    implicit = False  # (this attempt's fit takes the new node: fewer than K nodes)
    mfit = -1  # (this attempt's fitted nodes)
    isize = 0
    itau = 1.0
    for i in range(cnd):
        crow[cdi[i]] = i
    memory = Lk > 0  # (else order 1: no history, no lattice)
    n_start = ist[_I_N]
    koff = ist[_I_KOFF]
    q_lat = fst[_F_Q]
    a = par[_P_A]
    atol = par[_P_ATOL]
    atol_c = np.full(1, atol)  # (as an array: the lattice's rounding test, on_lattice)
    rtol = fst[_F_RTOL]
    wE = np.empty(Lk)
    F2 = np.empty(2)
    add = np.empty(Lk)  # (the commit's A0 f_p + A1 f_(p+1))
    zc = np.empty(1)  # the argument of f, and its value
    fc = np.empty(1)
    no_high = np.empty(0, dtype=np.int64)
    ya = np.empty(1)  # the two nodes' y, for the event values
    yb = np.empty(1)
    reason = BATCH
    lag = fst[_F_LAG]
    while ist[_I_STEPS] < ist[_I_MAX]:
        if ist[_I_N] == 0:  # the first step: select_first_step's trials (par[_P_FIRST] set)
            if par[_P_FIRST] == 0.0:
                reason = NOT_USUAL
                break
            reason = BATCH
            tn = fst[_F_T]
            stop = fst[_F_STOP]
            h_max = fst[_F_HMAX]
            yn = Z[0, 0]
            fn = F[0, 0]
            scale = atol + rtol * abs(yn)
            expo = par[_P_FEXP]
            hg = min(par[_P_FIRST], h_max)
            good = False
            g_T = g_h = g_y = g_f = g_err = g_off = g_hp = 0.0
            g_j = _OFF
            rejected = 0
            evals_all = 0
            for _try in range(60):
                # target(h) at t0 (the Python loop's): a landing or an off-lattice trial: Python's
                if tn + 1.05 * hg >= stop and stop - tn <= h_max:
                    reason = FIRST
                    break
                if not (hg > 0.0 and hg < math.inf):
                    reason = FIRST
                    break
                offset = 0.0
                if memory:
                    jj, h = capped_lattice_step(hg, q_lat, h_max)
                    T, offset = clock_step(tn, fst[_F_CLOCK], h)
                    if not on_lattice(offset, h, Z, Lg, 0, atol_c, rtol):
                        reason = FIRST
                        break
                else:
                    jj = _OFF
                    T = tn + hg
                    h = T - tn
                # _attempt_scalar at the first node: no window, no moments (their product +0.0)
                if memory:
                    ha = h**a
                    m0_new = ha / par[_P_G1]
                    c1 = ha / par[_P_G2]
                    known = par[_P_Z0]
                    known += 0.0
                    base = known + (m0_new - c1 + 0.0) * fn
                    if cK > 0:  # the starting correction's first step: the new node fitted alone
                        base, c1 = _first_correction(T, base, c1, m0_new - c1 + 0.0, a, ct0, cS, cW, ctab, cdi, cK, cnd, cphi, cpar)  # fmt: skip
                    pred = base + c1 * fn
                else:
                    c1 = 0.5 * h
                    base = yn + c1 * fn
                    pred = yn + h * fn
                zc[0] = pred
                if not _evaluate(rhs, T, zc, x, fc, 1, no_high):
                    reason = FIRST
                    break
                mu = ist[_I_MU]
                control = mu > 1 and scale > 0.0
                inv_scale = 1.0 / scale if control else 0.0
                y, _, f, f_used, evals, failed = _corrector(
                    rhs, T, zc, x, fc, no_high, base, c1, pred, fc[0], mu if control else 1, inv_scale, 0.0
                )
                if failed or not math.isfinite(y):
                    reason = FIRST
                    break
                evals_all += evals
                est = c1 * (f_used - fn)
                est *= 1.0
                sc = atol + rtol * max(abs(yn), abs(y))
                err = abs(est) / sc if sc > 0.0 else (0.0 if est == 0.0 else math.inf)
                if not math.isfinite(err):
                    err = math.inf
                # select_first_step (safety 0.8)
                if err <= 1.0:
                    good = True
                    g_T, g_h, g_j, g_y, g_f, g_err, g_off, g_hp = T, h, jj, y, f, err, offset, hg
                    if err >= 0.05 or hg >= h_max:
                        break
                    fac = min(1e4, 0.8 * err ** (-1.0 / expo)) if err > 0 else 1e4
                    hg = min(hg * fac, h_max)
                    continue
                rejected += 1
                if good:
                    break
                fac = 0.25 if not math.isfinite(err) else max(1e-8, min(0.5, 0.8 * err ** (-1.0 / expo)))
                hg *= fac
                if hg < par[_P_FMIN]:
                    reason = FIRST
                    break
            if reason != BATCH or not good:  # (no state changed: the Python loop's select_first_step)
                reason = FIRST
                break
            s = _table_row(g_j, phi, koff, q_lat, E, A, tab_j) if memory else 0
            if s < 0:  # (its row: the table grown, the trials taken again)
                fst[_F_H] = g_hp
                reason = MISSING
                break
            # the pending first step accepted (_verdict: the node, the clock, the PI controller)
            fst[_F_CNEXT] = g_off
            ya[0] = yn
            yb[0] = g_y
            reason = _verdict(g_err, evals_all, g_T, g_h, g_j, ya, yb, False, t, Jl, Lg, ev_start, ev_comp, ev_pow, ev_coef, ist, fst)  # fmt: skip
            if reason != BATCH:  # (a marked event may have a root: the Python loop's)
                ist[_I_NFEV] = 0
                ist[_I_STEPS] = 0
                reason = FIRST
                break
            ist[_I_REJ] += rejected
            Z[1, 0] = g_y
            F[1, 0] = g_f
            if cK > 0:  # (the node's powers and the fit's sums: ScalarCorrection.commit, its pows)
                for r in range(cK):
                    cphi[r] = (g_T - ct0) ** ctab[0, r]
                _commit_powers(1, g_f, cS, cG, cR, cdi, cK, cnd, clast, cphi, cpar)
            if memory:  # (_Engine.commit's other case, n - p = 1: U <- e^(-lam h) U)
                for i in range(Lk):
                    U[i] *= E[s, i]
                for i in range(cnd):  # (the powers' moments too)
                    for li in range(Lk):
                        cU[i, li] *= E[s, li]
            continue
        # the step the Python loop would attempt: target(h_next); a window of several intervals
        # (steps below min_lag) is taken too, without the starting correction
        # (_next_target's window test is that of a window of one interval: it is given one)
        p = ist[_I_P]
        k = ist[_I_N] - p
        if k > 1:
            ist[_I_P] = ist[_I_N] - 1
        T, h, jj, reason = _next_target(ist, fst, memory, t.size, Z, Lg, atol_c)
        ist[_I_P] = p
        landing = reason == LANDING
        if landing:  # (the landing on the next stop: the loop's with a window of one interval, uncorrected)
            T, h, reason = _landing(ist, fst, memory)
            if reason == BATCH and ((memory and k != 1) or cK > 0):
                reason = LANDING
        if reason != BATCH:
            break
        n = ist[_I_N]
        if cK > 0 and memory and cst[4] == 0 and not (k == 1 and h >= lag):
            # (a fold due at a commit other than the usual one: the Python loop's step, whose
            # fold follows the absorb of the window's old intervals; ScalarCorrection.fold_due)
            if n >= clast and t[clast] - ct0 <= REFIT * (T - ct0):
                reason = NOT_USUAL
                break
        yn = Z[n, 0]
        fn = F[n, 0]
        fp = F[n - 1, 0]
        hp = Lg[n - 1]
        scale = atol + rtol * abs(yn)
        if not scale > 0.0:
            reason = ZERO_SCALE
            break
        held = n == n_start and ist[_I_OFFROW] != 0
        if landing and memory:  # (its own factors: .soe.absorb_row)
            s, sp = _landing_rows(h, Jl[n - 1], held, lam, tab_j, phi, koff, q_lat, E, A)
        else:
            s, sp = _step_rows(jj, Jl[n - 1], held, tab_j, phi, koff, q_lat, E, A)
        if memory and (s < 0 or (k == 1 and sp < 0)):  # (a wider window: interval n - 1 not absorbed)
            reason = MISSING
            break
        # _attempt_scalar: the history, the corrector start
        if memory:
            ha = h**a
            m0_new = ha / par[_P_G1]
            c1 = ha / par[_P_G2]
            for i in range(Lk):
                wE[i] = soe_w[i] * E[s, i]
            known = par[_P_Z0]
            known += np.dot(wE, U)  # (the numpy path's product: BLAS's order of summation)
            if k == 1:
                if h < 4.0 * hp:  # (_moment_pair's closed form, h^a known)
                    m0i, m1_prev = closed_moments_at(h, ha, hp, a, par[_P_GA])
                else:
                    m0i, m1_prev = _moment_pair(h, hp, a, par[_P_GA], gl16, gl4)
                known += (m0i - m1_prev) * fp
                cwts[0] = m0i - m1_prev
            else:  # the window's k intervals, each seen from T (_attempt_scalar's sum, its order)
                m1_prev = 0.0
                for i in range(k):
                    m0i, m1i = _moment_pair(T - t[p + 1 + i], Lg[p + i], a, par[_P_GA], gl16, gl4)
                    w = m0i - m1i + m1_prev
                    known += w * F[p + i, 0]
                    cwts[i] = w
                    m1_prev = m1i
            base = known + (m0_new - c1 + m1_prev) * fn
            folded = cK > 0 and cst[4] != 0
            p_T = 0.0
            if folded:  # c fixed: the run carries r = f - p (ScalarCorrection.fold, folded_terms)
                s_T = T - ct0
                Ip_T = 0.0
                sa = s_T**a
                pw = sa  # (s_T^(l a): the corrected exponents are a, 2a, ...)
                for i in range(cnd):
                    ci = ctab[1, cdi[i]]
                    p_T += ci * pw
                    Ip_T += ci * (ctab[3, i] * (pw * sa))
                    pw *= sa
                base = base + Ip_T
            elif cK > 0:  # the starting correction (_Engine._scalar_correction, explicit fit)
                s_T = T - ct0
                w_new = m0_new - c1 + m1_prev
                for r in range(cK):
                    ctab[4, r] = 0.0
                    cphi[r] = s_T ** ctab[0, r]  # (the same pow as every use below: one call)
                for i in range(cnd):
                    kn = 0.0
                    kn += np.dot(wE, cU[i])
                    for ri in range(k):  # (the window's nodes p .. n - 1)
                        kn += cwts[ri] * cS[p + ri, i]
                    qi = kn + w_new * cS[n, i] + c1 * cphi[cdi[i]]
                    ctab[4, cdi[i]] = ctab[3, i] * s_T ** (ctab[2, i] + a) - qi
                lim = min(n, clast)
                xs = REFIT * s_T
                cnt = 0
                while cnt < lim and t[cnt + 1] - ct0 <= xs:
                    cnt += 1
                mfit = max(min(cK, n), cnt)
                implicit = mfit < cK
                if implicit:  # the first K steps: the new node fitted too (ScalarCorrection.implicit)
                    isize = mfit + 1
                    itau = s_T
                    for jn in range(isize):  # V[j][i] = (s_j / tau)^gamma_i, the new node's x = 1
                        xj = (t[jn + 1] - ct0) / itau if jn < mfit else 1.0
                        for r in range(isize):
                            cV[jn, r] = xj ** ctab[0, r]
                    for r in range(isize):  # V^T G = e / tau^gamma
                        for c in range(isize):
                            cW[r, c] = cV[c, r]
                        cW[r, isize] = ctab[4, r] / itau ** ctab[0, r]
                    solve_normal(cW, isize)
                    dbase = 0.0
                    for r in range(mfit):
                        dbase += cW[r, isize] * (F[r + 1, 0] - cpar[1])
                    gnew = cW[mfit, isize]
                    base = base + (dbase - gnew * cpar[1])
                    c1 = c1 + gnew
                elif mfit != cst[3]:  # ScalarCorrection.coefficients
                    tau = t[mfit] - ct0
                    for r in range(cK):
                        ctab[5, r] = tau ** -ctab[0, r]
                    for r in range(cK):
                        for c in range(cK):
                            cW[r, c] = cG[mfit, r * cK + c] * ctab[5, r] * ctab[5, c]
                        cW[r, cK] = cR[mfit, r] * ctab[5, r]
                    solve_normal(cW, cK)
                    for r in range(cK):
                        ctab[1, r] = cW[r, cK] * ctab[5, r]
                    cst[3] = mfit
                    if cst[5] != 0 and mfit <= 2 * cK:  # ("auto": ScalarCorrection.coefficients)
                        stop_test(mfit, ctab[1, 0], cK, cst, cpar)
                if not implicit:
                    dbase = 0.0
                    for r in range(cK):
                        dbase += ctab[4, r] * ctab[1, r]
                    base = base + dbase
            pred = base + c1 * fn
            pred += c1 * (fn - fp) * (h / hp)  # the trapezoid, f(T) extrapolated linearly
            if folded:  # (f = r + p extrapolated)
                pred += c1 * ((cpar[3] - p_T) + (cpar[3] - cpar[2]) * (h / hp))
        else:  # order 1
            ha = h
            c1 = 0.5 * h
            base = yn + c1 * fn
            pred = yn + h * fn
            folded = False
            p_T = 0.0
        wgt = min((T - fst[_F_T0]) / h, fst[_F_CAP]) ** a
        # P (EC)^m E: correct while the next correction would move y by more than a tenth of
        # the (weighted) tolerance and the corrections contract
        zc[0] = pred
        if not _evaluate(rhs, T, zc, x, fc, 1, no_high):
            reason = NOT_FINITE
            break
        mu = ist[_I_MU]
        control = mu > 1
        inv_scale = wgt / scale if control else 0.0
        y, y_used, f, f_used, evals, failed = _corrector(
            rhs, T, zc, x, fc, no_high, base, c1, pred, fc[0] - p_T, mu if control else 1, inv_scale, p_T
        )
        if failed or not math.isfinite(y):
            reason = NOT_FINITE
            break
        # the estimate (interpolation error plus the corrector's defect), weighted, filtered
        r = h / hp
        # (the estimate of r, f less the explicit fit, as _Engine._scalar_correction; the first K steps' fit,
        # implicit, passes through f at the step's nodes: the estimate of f, as _scalar_values)
        if cK > 0 and not implicit and not folded:
            # (s^gamma at the nodes: S's columns, s itself at gamma = 1, s_T^gamma: cphi; the
            # fit's values at t_(n-1), t_n and T)
            v0 = v1 = v2 = 0.0
            s0, s1 = t[n - 1] - ct0, t[n] - ct0
            for k in range(cK):
                ck = ctab[1, k]
                col = crow[k]
                v0 += ck * (s0 if col < 0 else cS[n - 1, col])
                v1 += ck * (s1 if col < 0 else cS[n, col])
                v2 += ck * cphi[k]
            d_new = v2 - v1
            d_prev = v1 - v0
            est = (f - d_new - fn - (fn - fp - d_prev) * r) * (par[_P_Q] * ha * (r / (1.0 + r)))
        else:
            est = (f - fn - (fn - fp) * r) * (par[_P_Q] * ha * (r / (1.0 + r)))
        est += c1 * (f_used - f)
        est *= wgt
        u = (y - y_used) / scale  # the secant filter (_Engine._secant_filter)
        uu = u * u
        if uu > 1e-24 * (yn / scale) * (yn / scale) and math.isfinite(uu):
            rho = u * ((f - f_used) / scale) / uu
            if rho < 0.0:
                est /= 1.0 - c1 * wgt * par[_P_GAIN] * rho
        err = abs(est) / (atol + rtol * max(abs(yn), abs(y)))
        ya[0] = yn
        yb[0] = y
        reason = _verdict(err, evals, T, h, jj, ya, yb, False, t, Jl, Lg, ev_start, ev_comp, ev_pow, ev_coef, ist, fst)  # fmt: skip
        if reason == REJECTED:
            continue
        if reason != BATCH:
            break
        # commit: the new node's values, and interval n - 1 (the window's oldest) into the moments
        if cK > 0 and cst[6] == 1:  # (the correction stopped: the plain rule from here on, _Engine.commit)
            cst[6] = 2
            cK = 0
        Z[n + 1, 0] = y
        F[n + 1, 0] = f
        if memory and not (n + 1 - p == 2 and h >= lag):  # _Engine.commit's other case: U <- e^(-lam h) U
            for i in range(Lk):
                U[i] *= E[s, i]
            if folded:  # (p at the new node: the last node's)
                cpar[2] = cpar[3]
                cpar[3] = p_T
            elif cK > 0:  # the node's powers and the fit's sums, the powers' moments U <- e^(-lam h) U
                _commit_powers(n + 1, f, cS, cG, cR, cdi, cK, cnd, clast, cphi, cpar)
                for i in range(cnd):
                    for li in range(Lk):
                        cU[i, li] *= E[s, li]
            # (the absorb of the window's old intervals, decayed by numpy's exp, and the narrowing
            # of a long window: the Python loop's, _Engine.absorb_window)
            if (n + 1 - p >= 2 and t[n + 1] - t[p + 1] >= lag) or n + 1 - p > WINDOW_MAX:
                reason = ABSORB
                break
        elif memory:
            F2[0] = fp
            F2[1] = fn
            np.dot(A[sp].reshape((Lk, 2)), F2, add)  # (the numpy path's product, BLAS's rounding)
            for i in range(Lk):
                U[i] = (U[i] + add[i]) * E[s, i]
            if folded:  # (p at the new node: the last node's)
                cpar[2] = cpar[3]
                cpar[3] = p_T
            elif cK > 0:  # the node's powers, the fit's sums, the powers' moments (ScalarCorrection)
                _commit_powers(n + 1, f, cS, cG, cR, cdi, cK, cnd, clast, cphi, cpar)
                for i in range(cnd):  # (ScalarCorrection.absorb_usual: elementwise, its order)
                    sa = cS[n - 1, i]
                    sb = cS[n, i]
                    for li in range(Lk):
                        cU[i, li] = (cU[i, li] + (sa * A[sp, 2 * li] + sb * A[sp, 2 * li + 1])) * E[s, li]
                if not implicit and mfit == clast:  # ScalarCorrection.fold_due, then fold
                    for i in range(cnd):
                        ci = ctab[1, cdi[i]]
                        for li in range(Lk):
                            U[li] -= ci * cU[i, li]
                    if cnd > 0:
                        for jn in range(n + 2):
                            pj = ctab[1, cdi[0]] * cS[jn, 0]
                            for i in range(1, cnd):
                                pj += ctab[1, cdi[i]] * cS[jn, i]
                            F[jn, 0] -= pj
                            if jn >= n:  # (p at the last two nodes, for the predictor)
                                cpar[2 + jn - n] = pj
                    cst[4] = 1
            ist[_I_P] = n
        if landing:  # (the stop's record is the Python loop's)
            reason = LANDED
            break
    ist[_I_REASON] = reason


#: :func:`.starting_correction.solve_normal` compiled (the loop's fit)
solve_normal_k = Kernel(solve_normal, signature("void", "f8[:,::1] i8"), inline=True)
#: :func:`.starting_correction.stop_test` compiled (the loop's stop test, "auto")
stop_test_k = Kernel(stop_test, signature("void", "i8 f8 i8 i8[::1] f8[::1]"), inline=True)
#: the starting correction of a first-step trial, compiled (:func:`_first_correction`)
_first_correction_k = Kernel(
    _first_correction,
    signature("f8 f8", "f8 f8 f8 f8 f8 f8 f8[:,::1] f8[:,::1] f8[:,::1] i8[::1] i8 i8 f8[::1] f8[::1]"),
    inline=True,
)
#: a node's powers and the fit's sums, compiled (:func:`_commit_powers`)
_commit_powers_k = Kernel(
    _commit_powers,
    signature("void", "i8 f8 f8[:,::1] f8[:,::1] f8[:,::1] i8[::1] i8 i8 i8 f8[::1] f8[::1]"),
    inline=True,
)
#: the one component's corrector passes, compiled (the loop's and its first step's)
_corrector_k = Kernel(
    _corrector,
    signature("f8 f8 f8 f8 i8 b1", "rhs f8 f8[::1] f8[::1] f8[::1] i8[::1] f8 f8 f8 f8 i8 f8 f8"),
    inline=True,
)

#: the loop's argument codes (:func:`.jit.signature`)
_SIGNATURE = (
    "rhs f8[::1] f8[::1] f8[::1] i8[::1] f8[:,::1] f8[:,::1] f8[::1] f8[::1] f8[::1] f8[:,::1] f8[:,::1] "
    "i8[::1] f8[:,::1] f8[::1] f8[:,::1] f8[:,::1] f8[:,::1] f8[:,::1] f8[:,::1] f8[:,::1] "
    "i8[::1] i8[::1] f8[::1] f8[:,::1] f8[:,::1] i8[::1] i8[::1] i8[::1] f8[::1] i8[::1] f8[::1]"
)
#: the loop (:func:`_scalar_steps`); ``scalar_kernel.py`` is its source run as Python
scalar_kernel = Kernel(_scalar_steps, signature("void", _SIGNATURE))


#: the correction's arrays of a run without it (``cst[0] = 0``: the loop reads ``cst`` and ``cpar[0]``
#: only, and writes none of them)
_E2 = signed_constant(np.empty((0, 0)))
_NO_CORRECTION = (
    _E2,
    _E2,
    _E2,
    _E2,
    _E2,
    _E2,
    signed_constant(np.empty(0, dtype=np.int64)),
    signed_constant(np.zeros(7, dtype=np.int64)),
    signed_constant(np.zeros(5)),
)


class ScalarPeceLoop(SmallPeceLoop):
    """The compiled loop bound to one run's one-component engine (:func:`scalar_pece_loop`
    makes it): :class:`~.adaptive_small.SmallPeceLoop`'s driver (tables, state, hand-back)
    around :func:`_scalar_steps`, which after a call also leaves the scalar path's floats of the
    last two nodes (``_s_t``, ``_s_y``, ``_s_f``, ``_s_fprev``, ``_s_h``, ``_s_j``) as
    :meth:`fode.solvers.adaptive._Engine.commit` would have."""

    loop = scalar_kernel
    kinds = array_kinds(_SIGNATURE)
    grows = False  # (run doubles full arrays itself, a corrected run's powers with them)

    def __init__(self, eng: Any, rhs: Any, extra: np.ndarray, forms: list[tuple], py: bool = False):
        super().__init__(eng, rhs, extra, forms, py=py)
        if eng.groups:
            (_, _, g1, g2), ga = eng.groups[0], eng.gamma_a[0]
        else:  # (order 1: no history)
            g1 = g2 = ga = math.nan
        par = np.zeros(11)
        par[_P_A], par[_P_Q], par[_P_GAIN] = eng._s_a, eng._s_q, eng._s_gain
        par[_P_ATOL], par[_P_Z0] = eng._s_atol, eng._s_z0
        par[_P_G1], par[_P_G2], par[_P_GA] = g1, g2, ga
        self.par = par
        self.corr = getattr(eng, "_s_corr", None)
        self.none = _NO_CORRECTION
        self._w: tuple = (None, None)  # the SOE weights' table and its row the loop reads

    def run(self, eng: Any, ctrl: Any, h_next: float, *rest: Any) -> tuple[float, int]:
        """:meth:`.SmallPeceLoop.run` (``rest``: the next stop, the rejection streak, the longest
        step), called again after each return for an absorb (:data:`ABSORB`: the Python loop's
        :meth:`~fode.solvers.adaptive._Engine.absorb_window` between the calls) and for full
        node arrays (doubled, a corrected run's powers too)."""
        corr = self.corr
        if corr is not None and eng._s_corr is not corr:  # (stopped on the float path, "auto")
            self.corr = corr = None
        if corr is not None:
            corr.ensure(eng.t.size)
        h_next, rejected = super().run(eng, ctrl, h_next, *rest)
        steps = self.steps
        while self.reason == ABSORB or self.reason == FULL:
            if self.reason == FULL:  # (full node arrays: doubled, as _Engine.commit would)
                eng.grow()
                if corr is not None:  # (the powers' node values too)
                    corr.ensure(eng.t.size)
            else:
                n = eng.n
                j = int(eng.J[n - 1])
                eng.absorb_window(None if j == _OFF else j, float(eng.L[n - 1]))
            h_next, more = super().run(eng, ctrl, h_next, *rest)
            rejected += more
            steps += self.steps
        self.steps = steps
        out = h_next, rejected
        if corr is not None and corr.state[6] == 2:  # (stopped in the loop, "auto")
            eng._s_corr = self.corr = corr = None
        if corr is not None and self.steps:
            corr.sync(eng.t, eng.n)
        if self.steps:  # the floats _Engine.commit keeps for _attempt_scalar
            n = eng.n
            j = int(eng.J[n - 1])
            eng._s_t = eng._t_now
            eng._s_y, eng._s_f = float(eng.Z[n, 0]), float(eng.F[n, 0])
            eng._s_fprev, eng._s_h = float(eng.F[n - 1, 0]), float(eng.L[n - 1])
            eng._s_j = None if j == _OFF else j
        return out

    def _first_slots(self) -> tuple[np.ndarray, int, int, int]:
        """:meth:`.SmallPeceLoop._first_slots`: the one-component loop reads its first step's
        values from its parameters ``par``."""
        return self.par, _P_FIRST, _P_FEXP, _P_FMIN

    def _arguments(self, eng: Any, memory: bool) -> tuple:
        """The arguments of :func:`_scalar_steps` after ``rhs``."""
        if memory and self._w[0] is not self.soe_w:  # (one row view per table: the same argument)
            self._w = (self.soe_w, self.soe_w[0])
        U, soe_w = (eng._s_U, self._w[1]) if memory else (self.lam, self.lam)
        tables = (self.E, self.A, self.tab_j, self._lattice_table(eng))
        corr = self.corr.loop_arrays() if self.corr is not None else self.none
        arrays = (eng.t, eng.L, eng.J, eng.Z, eng.F, U, soe_w, self.lam, *tables, self.par, *corr)
        events = (self.ev_start, self.ev_comp, self.ev_pow, self.ev_coef)
        return (self.x, *arrays, self.gl16, self.gl4, *events, self.ist, self.fst)


def scalar_pece_loop(eng: Any, specs: Sequence[Any], py: bool = False) -> ScalarPeceLoop | None:
    """The compiled loop for the one-component run of ``eng`` (an ``_Engine``) with the event
    specifications ``specs``, or None where it does not apply (module docstring, "Which
    runs"); ``py``: the loop's source run as Python (the tests' reference)."""
    if not py and (not _small.ENABLED or "numba" not in sys.modules or not numba_enabled()):
        return None
    memory_ok = eng.kernel is not None if eng.groups else True  # (the SOE history, or order 1)
    if not (getattr(eng, "scalar", False) and memory_ok and eng.method == "pece"):
        return None
    parts = loop_parts(eng, specs, py)
    return None if parts is None else ScalarPeceLoop(eng, *parts, py=py)
