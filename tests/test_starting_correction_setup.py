"""The set-up and the first K steps of a corrected one-component run
(:class:`fode.solvers.starting_correction.ScalarCorrection`): the written-out square fits of
:meth:`~.ScalarCorrection.implicit` are
:func:`~.starting_correction.solve_normal`'s operations bit for bit (pivots, swaps, skipped zero
factors), the order's constants are made once and read only, ``fit_count`` is the module's
rule, and the fit the compiled loop leaves is the float path's (bit for bit runs with landings
and events, the loop's source run as Python or compiled)."""

from __future__ import annotations

import random

import numpy as np
import pytest
from conftest import assert_same_run, compiled_loop_off, spy_adaptive_loop

import fode
from fode.solvers import starting_correction as sc
from fode.solvers.kernels import numba_enabled
from fode.verification import exact as ex

needs_numba = pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")


def _bits(values) -> list[str]:
    """Each float's exact bits (``float.hex``: the sign of a zero included)."""
    return [float(v).hex() for v in values]


def _implicit_reference(s_nodes, m, s_T, e, F, f0, exps):
    """:meth:`ScalarCorrection.implicit` as main 6001251 wrote it (lists and
    :func:`solve_normal`): ``(dbase, G_new, (V, g, tau, known))``."""
    size = m + 1
    g = exps[:size]
    tau = s_T
    x = [s / tau for s in s_nodes[:m]] + [1.0]
    V = [[xi**gk for gk in g] for xi in x]
    W = [[V[j][i] for j in range(size)] + [e[i] / tau ** g[i]] for i in range(size)]
    sc.solve_normal(W, size)
    known = [fj - f0 for fj in F[:m]]
    dbase = 0.0
    for i in range(m):
        dbase += W[i][size] * known[i]
    G_new = W[m][size]
    return dbase - G_new * f0, G_new, (V, g, tau, known)


@pytest.mark.parametrize("a", [0.1, 0.3, 0.25, 0.4, 0.5, 0.7])
def test_square_fit_is_the_lists_rule(a):
    """The generated fit of each ``m < K`` gives main's list-and-solve_normal values bit for
    bit (dbase, the new node's weight, V, the exponents, tau, the known values) on random nodes
    (increasing, fractions of ``s_T``), defects of both signs (zeros among them) and ``f``."""
    rng = random.Random(17)
    exps = sc.correction_exponents(a).tolist()
    K = len(exps)
    for m in range(K):
        fit = sc._square_fit(m, exps)
        for _ in range(200):
            s_T = 10.0 ** rng.uniform(-12, 0)
            s_nodes = sorted(s_T * rng.uniform(1e-6, 0.999) for _ in range(m))
            e = [rng.choice([0.0, -0.0, rng.uniform(-1, 1) * 10.0 ** rng.uniform(-20, 0)]) for _ in range(K)]
            F = [rng.uniform(-3, 3) for _ in range(m)]
            f0 = rng.choice([0.0, rng.uniform(-2, 2)])
            got = fit(s_nodes, s_T, e, F, f0)
            ref = _implicit_reference(s_nodes, m, s_T, e, F, f0, exps)
            assert _bits(got[:2]) == _bits(ref[:2])
            V, g, tau, known = got[2]
            assert [_bits(r) for r in V] == [_bits(r) for r in ref[2][0]]
            assert g == ref[2][1] and tau == ref[2][2] and _bits(known) == _bits(ref[2][3])


def test_fit_count_is_the_modules_rule():
    """The method's written-out count is :func:`fit_count` (nodes with ``s_j <= REFIT s_T``,
    at least ``min(K, n)``, at most ``FIT_NODES K``) for every ``n`` and ``s_T``."""
    rng = random.Random(3)
    p = ex.get_problem("relax-a0.3")
    corr = _correction_of(p)
    K = corr.K
    s_nodes = sorted(rng.uniform(0.0, 1.0) for _ in range(corr.last + 5))
    corr.s_nodes = s_nodes[: corr.last]
    for n in range(0, corr.last + 5):
        for s_T in [*(rng.uniform(0.0, 6.0) for _ in range(20)), 0.0, 5 * s_nodes[min(n, corr.last) - 1]]:
            assert corr.fit_count(n, s_T) == sc.fit_count(corr.s_nodes, n, s_T, K), (n, s_T)


def _correction_of(p):
    """The :class:`ScalarCorrection` of a corrected run of ``p`` (recorded at its set-up)."""
    made = []
    real = sc.ScalarCorrection.__init__

    def init(self, eng, *args, **kwargs):
        real(self, eng, *args, **kwargs)
        made.append(self)

    sc.ScalarCorrection.__init__ = init
    try:
        fode.solve(p.fun, (0.0, 1e-6), p.y0, p.alpha, rtol=1e-4, atol=1e-4, starting_correction=True)
    finally:
        sc.ScalarCorrection.__init__ = real
    return made[0]


@pytest.mark.parametrize("a", [0.3, 0.5])
def test_order_constants_are_made_once_and_read_only(a):
    """Two runs of one order share its constants (:func:`_scalar_constants`), which are those of
    :func:`_defects`, and no run can write them (their arrays are read only)."""
    p = ex.get_problem(f"relax-a{a}")
    c1, c2 = _correction_of(p), _correction_of(p)
    assert c1.exps is c2.exps and c1._fits is c2._fits and c1.defect_rows is c2.defect_rows
    fit, keep, exact = sc._defects(a)
    assert c1.exps.tolist() == fit.tolist() == c1.exps_list and c1.defect_list == keep
    assert c1.exact == exact and c1.dexps == [fit[k] for k in keep]
    assert c1.columns == [keep.index(k) if k in keep else -1 for k in range(fit.size)]
    tab0, cdi = c1._loop_table
    for arr in (c1.exps, c1.defect_index, tab0, cdi):
        with pytest.raises(ValueError):
            arr[0] = 0.0
    tab = c1.loop_arrays()[5]  # (a run's own copy, written by the loop)
    assert tab.flags.writeable and tab is not tab0
    assert tab[0].tolist() == fit.tolist() and tab[3, : len(keep)].tolist() == exact
    assert tab[2, : len(keep)].tolist() == [fit[k] for k in keep]


def _relax(t, y):
    return -y


def _njit(fun):
    import numba

    return numba.njit(fun)


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
@pytest.mark.parametrize("a, tol", [(0.3, 1e-4), (0.5, 1e-5), (0.7, 1e-6)])
def test_loop_leaves_the_float_paths_fit(monkeypatch, compiled, a, tol):
    """After each call of the one-component loop the float path keeps the loop's last explicit
    fit (its node count and coefficients), which is the float path's own bit for bit (a fresh
    solve of the same sums); runs with many landings (``t_eval``) and an event, where the float
    path takes the steps the loop hands back, are the float path's runs bit for bit."""
    import fode.solvers.kernels.adaptive_scalar as ksc

    made = []
    real = sc.ScalarCorrection.sync

    def sync(self, t, n):
        real(self, t, n)
        if not self.folded and int(self.state[3]) >= self.K:
            m, cd = self._fit
            self._fit = None
            assert m == int(self.state[3]) and _bits(self.coefficients(m)) == _bits(cd)
            made.append(m)

    monkeypatch.setattr(sc.ScalarCorrection, "sync", sync)
    state = spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")
    state["py"] = not compiled
    f = _njit(_relax) if compiled else _relax

    def ev(t, y):  # (y (y - 0.6), marked: the loop hands back the steps near its root)
        return y[0] * y[0] - 0.6 * y[0]

    ev.fode_form = ((1.0, 0, 2), (-0.6, 0, 1))  # type: ignore[attr-defined]
    te = np.concatenate([[1e-7, 1e-5, 1e-3], np.linspace(0.01, 1.0, 12)])
    kw = dict(method="pece", rtol=tol, atol=tol, starting_correction=True, t_eval=te, events=[ev])
    looped = fode.solve(f, (0.0, 1.0), [1.0], a, **kw)
    assert state["steps"] > 0 and made, (state, made)
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = fode.solve(f, (0.0, 1.0), [1.0], a, **kw)
    assert_same_run(looped, plain)
    assert looped.t_events[0].size == 1


def test_float_path_reads_the_loops_fit(monkeypatch):
    """The float path's step after a loop call solves no fit of the node count the loop left
    (:meth:`ScalarCorrection.sync` keeps it): with many landings, fewer of the float path's
    fits are solved than its explicit steps ask for."""
    import fode.solvers.kernels.adaptive_scalar as ksc

    solved = []
    real = sc.ScalarCorrection.coefficients

    def coefficients(self, m):
        if self._fit is None or self._fit[0] != m:
            solved.append(m)
        return real(self, m)

    monkeypatch.setattr(sc.ScalarCorrection, "coefficients", coefficients)
    state = spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")
    state["py"] = True
    te = np.linspace(0.05, 1.0, 20)
    kw = dict(method="pece", rtol=1e-4, atol=1e-4, starting_correction=True, t_eval=te)
    fode.solve(_relax, (0.0, 1.0), [1.0], 0.3, **kw)
    looped = len(solved)
    solved.clear()
    monkeypatch.setattr(sc.ScalarCorrection, "sync", lambda self, t, n: _sync_no_fit(self, t, n))
    fode.solve(_relax, (0.0, 1.0), [1.0], 0.3, **kw)
    assert looped < len(solved), (looped, len(solved))


def _sync_no_fit(self, t, n):
    """:meth:`ScalarCorrection.sync` as main 6001251 wrote it (no fit kept)."""
    s_nodes, t0 = self.s_nodes, self.t0
    for j in range(len(s_nodes) + 1, min(n, self.last) + 1):
        s_nodes.append(float(t[j]) - t0)
    if not self.folded and self.state[4]:
        tab = self._loop_parts[1]
        self.fold_c = [float(tab[1, k]) for k in self.defect_list]
        self.folded = True
    if self.folded:
        self.p_nodes = self.par[2:4].tolist()
