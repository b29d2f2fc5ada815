"""The starting correction of adaptive runs (:mod:`fode.solvers.starting_correction`, issue 17):
fewer steps on a Mittag-Leffler relaxation at the same error (mpmath reference), exactness for
a forcing in the corrected span (closed form), the option's checks, and the Python array path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_close_run, assert_same_run, compiled_loop_off, spy_adaptive_loop

import fode
from fode.solvers import adaptive as ad
from fode.solvers.kernels import numba_enabled
from fode.solvers.starting_correction import correction_exponents
from fode.studies.work_precision import reference_sample
from fode.verification import exact as ex

needs_numba = pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")


def test_exponents_are_the_flmm_starting_set():
    assert correction_exponents(0.3).tolist() == [0.3, 0.6, 0.9, 1.0]
    assert correction_exponents(0.7).tolist() == [0.7, 1.0]


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_relaxation_fewer_steps_same_error(method):
    """relax-a0.3 (D^0.3 y = -y) at rtol = atol = 1e-6: the plain rule takes 350-400 steps
    (f'' ~ t^(a-2) everywhere), the corrected one 56-90, within the tolerance of E_0.3(-t^0.3)."""
    p = ex.get_problem("relax-a0.3")
    plain = fode.solve(
        p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=1e-6, atol=1e-6, starting_correction=False
    )
    corr = fode.solve(
        p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=1e-6, atol=1e-6, starting_correction=True
    )
    assert corr.success and plain.success
    assert plain.nsteps >= 300
    assert corr.nsteps <= 120
    idx = reference_sample(corr.t.size, 60, 60)
    err = np.max(np.abs(corr.y[0, idx] - p.exact(corr.t[idx])[0]))
    assert err <= 2e-6


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_exact_for_a_forcing_in_the_span(method):
    """D^0.3 y = t^0.3 + t, y(0) = 0: y = Gamma(1.3)/Gamma(1.6) t^0.6 + t^1.3/Gamma(2.3) (power
    rule). The fitted powers include t^0.3 and t, so r = 0 and the corrected rule is exact to
    rounding at every node; the plain rule is not (its error is of the tolerance's size)."""
    a = 0.3

    def fun(t, y):
        return np.array([t**a + t])

    def exact(t):
        return math.gamma(1 + a) / math.gamma(1 + 2 * a) * t ** (2 * a) + t ** (1 + a) / math.gamma(2 + a)

    kw = dict(method=method, rtol=1e-6, atol=1e-6)
    corr = fode.solve(fun, (0.0, 1.0), [0.0], a, starting_correction=True, **kw)
    plain = fode.solve(fun, (0.0, 1.0), [0.0], a, starting_correction=False, **kw)
    assert np.max(np.abs(corr.y[0] - exact(corr.t))) <= 1e-12
    assert np.max(np.abs(plain.y[0] - exact(plain.t))) >= 1e-8


def test_t_eval_lands_and_agrees():
    p = ex.get_problem("relax-a0.5")
    te = np.linspace(0.0, 1.0, 11)
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=1e-6, atol=1e-6, t_eval=te, starting_correction=True)
    assert np.array_equal(r.t, te)
    assert np.max(np.abs(r.y[0] - p.closed_form(te)[0])) <= 2e-6


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(method="pi-rect", rtol=1e-6), "unknown option"),
        (dict(method="pece", rtol=1e-6, alpha=1.5), "one order in \\(0, 1\\)"),
        (dict(method="pece", rtol=1e-6, alpha=[0.3, 0.6]), "one order in \\(0, 1\\)"),
        (dict(method="pece", rtol=1e-6, value=1), "True, False or 'auto'"),
        (dict(method="pece", rtol=1e-6, value="on"), "True, False or 'auto'"),
        (dict(method="pece", n_steps=32), "adaptive runs only"),
        (dict(method="pece", n_steps=32, value=1), "adaptive runs only"),
        (dict(method="flmm-trap", n_steps=32), "unknown option"),
    ],
)
def test_option_checks(kwargs, match):
    alpha = kwargs.pop("alpha", 0.5)
    value = kwargs.pop("value", True)
    n = np.size(alpha)
    y0 = [[1.0] * n, [0.0] * n] if np.max(alpha) > 1 else [1.0] * n
    with pytest.raises(ValueError, match=match):
        fode.solve(lambda t, y: -y, (0.0, 1.0), y0, alpha, starting_correction=value, **kwargs)


def test_auto_is_on_where_it_applies():
    """``starting_correction="auto"`` is the corrected run for one order in (0, 1) (pece,
    pi-trap) and the plain one elsewhere (an order in (1, 2), two orders, pi-rect's default, a
    fixed-step run), without an error."""
    p = ex.get_problem("relax-a0.3")
    kw = dict(rtol=1e-5, atol=1e-5)
    for method in ("pece", "pi-trap"):
        auto = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, starting_correction="auto", **kw)
        on = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, starting_correction=True, **kw)
        assert_same_run(auto, on)
    for alpha, y0 in ((1.5, [[1.0], [0.0]]), ([0.3, 0.6], [1.0, 1.0])):
        auto = fode.solve(lambda t, y: -y, (0.0, 1.0), y0, alpha, starting_correction="auto", **kw)
        off = fode.solve(lambda t, y: -y, (0.0, 1.0), y0, alpha, starting_correction=False, **kw)
        assert_same_run(auto, off)
    fixed = fode.solve(p.fun, p.t_span, p.y0, p.alpha, n_steps=16, starting_correction="auto")
    assert np.array_equal(fixed.y, fode.solve(p.fun, p.t_span, p.y0, p.alpha, n_steps=16).y)


def test_paths_of_a_corrected_run(monkeypatch):
    """A one-component pece run carries the correction on the float path (the engine's
    ``_s_corr``) and its loop (:mod:`.kernels.adaptive_scalar`, here its source as Python);
    pi-trap takes the array path, without a loop."""
    seen = []
    import fode.solvers.kernels.adaptive_scalar as scalar_kernels
    import fode.solvers.kernels.adaptive_small as small_kernels

    for mod, name in ((scalar_kernels, "scalar_pece_loop"), (small_kernels, "small_pece_loop")):
        real = getattr(mod, name)

        def spy(eng, specs, *args, _real=real, **kw):
            loop = _real(eng, specs, py=True)
            seen.append((eng.scalar, eng._s_corr is not None, eng.correction is not None, loop is not None))
            return loop

        monkeypatch.setattr(mod, name, spy)
    p = ex.get_problem("relax-a0.5")
    for method in ("pece", "pi-trap"):
        fode.solve(
            p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=1e-4, atol=1e-4, starting_correction=True
        )
    assert seen == [(True, True, False, True), (False, False, True, False)]


def _njit(fun):
    import numba

    return numba.njit("float64[::1](float64, float64[::1])")(fun)


def _relax(t, y):  # D^a y = -y
    out = np.empty(1)
    out[0] = -y[0]
    return out


def _dff(t, y):  # Diethelm-Ford-Freed, a = 0.5 (y = t^8 - 3 t^4.25 + 9/4 t^0.5)
    out = np.empty(1)
    a = 0.5
    src = (
        40320.0 / math.gamma(9.0 - a) * t ** (8.0 - a)
        - 3.0 * math.gamma(5.0 + a / 2.0) / math.gamma(5.0 - a / 2.0) * t ** (4.0 - a / 2.0)
        + 9.0 / 4.0 * math.gamma(a + 1.0)
        + (1.5 * t ** (a / 2.0) - t**4) ** 3
    )
    out[0] = src - y[0] * math.sqrt(abs(y[0]))
    return out


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
@pytest.mark.parametrize("a, fun, y0", [(0.3, _relax, 1.0), (0.8, _relax, 1.0), (0.5, _dff, 0.0)])
def test_loop_carries_the_correction(monkeypatch, compiled, a, fun, y0):
    """The one-component loop (its source as Python, or compiled with a numba ``fun``) takes
    every step of a corrected run but the landing at ``t_end`` (the first step's trials, the
    first K steps, windows of several intervals below ``min_lag`` and the node arrays' doublings
    included) and gives the float path's run bit for bit (steps, evaluations, values), which
    plain runs keep too (``tests/test_kernels_adaptive_scalar.py``)."""
    import fode.solvers.kernels.adaptive_scalar as ksc

    state = spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")
    state["py"] = not compiled
    f = _njit(fun) if compiled else fun
    kw = dict(method="pece", rtol=1e-6, atol=1e-6, starting_correction=True)
    looped = fode.solve(f, (0.0, 1.0), [y0], a, **kw)
    assert state["steps"] == looped.nsteps - 1, (state, looped.nsteps)
    eng = state["eng"]
    if a == 0.3:  # (steps below min_lag at the start: a window of several intervals)
        assert eng.t[1] < eng.min_lag
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = fode.solve(f, (0.0, 1.0), [y0], a, **kw)
    assert_same_run(looped, plain)
    p = ex.get_problem(f"relax-a{a}" if fun is _relax else "dff-a0.5")  # (mpmath, closed form)
    idx = reference_sample(looped.t.size, 60, 60)
    assert np.max(np.abs(looped.y[0, idx] - p.exact(looped.t[idx])[0])) <= 2e-6


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
@pytest.mark.parametrize("a, tol", [(0.5, 1e-4), (0.8, 1e-6), (0.3, 1e-3)])
def test_loop_takes_the_first_k_steps(monkeypatch, compiled, a, tol):
    """The first step (its trials: the new node fitted alone) and the first K steps (the new
    node fitted with the others, ScalarCorrection.implicit) run in the loop: every step but
    the landing at ``t_end``, bit for bit with the float path. (K = 2 for a = 0.5 and 0.8, 4
    for a = 0.3.)"""
    import fode.solvers.kernels.adaptive_scalar as ksc

    state = spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")
    state["py"] = not compiled
    f = _njit(_relax) if compiled else _relax
    kw = dict(method="pece", rtol=tol, atol=tol, starting_correction=True)
    looped = fode.solve(f, (0.0, 1.0), [1.0], a, **kw)
    assert state["steps"] == looped.nsteps - 1, (state, looped.nsteps)
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = fode.solve(f, (0.0, 1.0), [1.0], a, **kw)
    assert_same_run(looped, plain)
    p = ex.get_problem(f"relax-a{a}")  # (mpmath)
    idx = reference_sample(looped.t.size, 60, 60)
    assert np.max(np.abs(looped.y[0, idx] - p.exact(looped.t[idx])[0])) <= 2 * tol


def test_float_path_is_the_array_paths_rule(monkeypatch):
    """The float path's correction (the powers' moments in the run's own history, the fit by
    Gaussian elimination) takes the array path's steps (its second engine on the powers,
    numpy's solve) on relax-a0.5, where one power is corrected, with the same values to
    rounding; both within the tolerance of E_0.5(-t^0.5)."""
    p = ex.get_problem("relax-a0.5")
    kw = dict(rtol=1e-6, atol=1e-6, starting_correction=True)
    flt = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)

    class ArrayEngine(ad._Engine):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.scalar = False

    monkeypatch.setattr(ad, "_Engine", ArrayEngine)
    arr = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)
    assert flt.nsteps == arr.nsteps and np.array_equal(flt.t, arr.t)
    assert np.max(np.abs(flt.y - arr.y)) <= 1e-13
    assert np.max(np.abs(flt.y[0] - p.exact(flt.t)[0])) <= 1e-6


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_no_harm_where_f_has_no_low_powers(method):
    """dff-a0.5 (Diethelm-Ford-Freed: f(t, y(t)) = 9/4 Gamma(1.5) plus powers t^3.75, t^7.5; y in
    closed form) at rtol = atol = 1e-7: the fitted c is not zero, and a fit whose nodes kept
    growing with T kept changing it, moving r on the early steps after they were taken (max
    error 1.0e-6 against the plain run's 1.6e-7, pece). With the fit's nodes capped
    (FIT_NODES K) c settles and the corrected run is no worse than the plain one."""
    p = ex.get_problem("dff-a0.5")
    kw = dict(method=method, rtol=1e-7, atol=1e-7)
    corr = fode.solve(p.fun, p.t_span, p.y0, p.alpha, starting_correction=True, **kw)
    plain = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)
    err = [np.max(np.abs(r.y[0] - p.exact(r.t)[0])) for r in (corr, plain)]
    assert err[0] <= 1.05 * err[1]
    assert corr.nsteps <= 1.01 * plain.nsteps


def _fold_spy(monkeypatch) -> list:
    """Record the node and time of each fold on the float path (:meth:`ScalarCorrection.fold`)."""
    from fode.solvers import starting_correction as sc

    where: list = []
    real = sc.ScalarCorrection.fold

    def fold(self, eng):
        where.append((eng.n, float(eng.t[eng.n])))
        return real(self, eng)

    monkeypatch.setattr(sc.ScalarCorrection, "fold", fold)
    return where


@pytest.mark.parametrize(
    "name, tol", [("relax-a0.3", 1e-8), ("relax-a0.5", 1e-8), ("forced-ml-a0.7", 1e-7), ("dff-a0.5", 1e-6)]
)
def test_fold_is_the_unfolded_rule(monkeypatch, name, tol):
    """Once ``c`` is fixed (a step fitted the last ``FIT_NODES K`` nodes) the run folds
    ``p = sum c_k s^gamma_k`` into its own history (:meth:`ScalarCorrection.fold`): the same
    steps, evaluations and values to rounding as the run that keeps the powers' moments to the
    end (``fold_due`` False), both within the tolerance of the mpmath solution."""
    from fode.solvers import starting_correction as sc

    p = ex.get_problem(name)
    kw = dict(method="pece", rtol=tol, atol=tol, starting_correction=True)
    where = _fold_spy(monkeypatch)
    folded = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)
    assert len(where) == 1 and where[0][0] < folded.nsteps, where  # (folded once, before the end)
    monkeypatch.setattr(sc.ScalarCorrection, "fold_due", lambda self, n, s_T: False)
    kept = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)
    counts = ("status", "nsteps", "nrejected", "nfev")
    assert [getattr(folded, k) for k in counts] == [getattr(kept, k) for k in counts]
    assert np.array_equal(folded.t, kept.t)
    assert np.max(np.abs(folded.y - kept.y) / np.abs(kept.y).clip(1e-3)) <= 1e-13
    assert not np.array_equal(folded.y, kept.y)  # (the fold ran: rounding moved)
    idx = reference_sample(folded.t.size, 60, 60)
    assert np.max(np.abs(folded.y[0, idx] - p.exact(folded.t[idx])[0])) <= 2 * tol


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
@pytest.mark.parametrize("a, tol", [(0.5, 1e-8), (0.3, 1e-7)])
def test_loop_folds_as_the_float_path(monkeypatch, compiled, a, tol):
    """The one-component loop folds the run where the float path would (inside the loop: the
    float path's ``fold`` is never called) and gives the float path's run bit for bit."""
    import fode.solvers.kernels.adaptive_scalar as ksc

    where = _fold_spy(monkeypatch)
    state = spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")
    state["py"] = not compiled
    f = _njit(_relax) if compiled else _relax
    kw = dict(method="pece", rtol=tol, atol=tol, starting_correction=True)
    looped = fode.solve(f, (0.0, 1.0), [1.0], a, **kw)
    corr = state["eng"]._s_corr
    assert where == [] and corr.folded and corr.state[4] == 1
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = fode.solve(f, (0.0, 1.0), [1.0], a, **kw)
    assert len(where) == 1
    assert_same_run(looped, plain)


def _corrections(monkeypatch) -> list:
    """Record each run's :class:`ScalarCorrection` (the float path's and its loop's)."""
    from fode.solvers import starting_correction as sc

    made: list = []
    real = sc.ScalarCorrection.__init__

    def init(self, eng, *args, **kwargs):
        real(self, eng, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(sc.ScalarCorrection, "__init__", init)
    return made


@pytest.mark.parametrize("name", ["forced-poly-a0.4", "dff-a0.5"])
@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_auto_stops_where_f_has_no_low_powers(monkeypatch, name, tol):
    """``starting_correction="auto"`` stops the correction where ``f(t, y(t)) - f_0`` has no
    power below 1 (forced-poly-a0.4: a polynomial solution; dff-a0.5: f = 9/4 Gamma(1.5) plus
    t^3.75, t^7.5): the lowest power's fitted coefficient grows with the fitted span (the smooth
    part's), so a fit of at most 2 K nodes moves it by more than STOP_REL of itself, and from
    the next commit on the run is the plain rule. ``True`` keeps it on. The stopped run takes
    at most the plain run's steps (within 1 %) at the plain run's error (within 10 %; exact
    solutions: closed forms)."""
    made = _corrections(monkeypatch)
    p = ex.get_problem(name)
    kw = dict(method="pece", rtol=tol, atol=tol)
    auto = fode.solve(p.fun, p.t_span, p.y0, p.alpha, starting_correction="auto", **kw)
    on = fode.solve(p.fun, p.t_span, p.y0, p.alpha, starting_correction=True, **kw)
    plain = fode.solve(p.fun, p.t_span, p.y0, p.alpha, starting_correction=False, **kw)
    assert [int(c.state[6]) for c in made] == [2, 0]  # (auto stopped, True did not)
    assert auto.nsteps <= plain.nsteps + max(1, 0.01 * plain.nsteps)
    err = [np.max(np.abs(r.y[0] - p.exact(r.t)[0])) for r in (auto, plain)]
    assert err[0] <= 1.1 * err[1]
    assert not np.array_equal(auto.y[0, -1], on.y[0, -1])


@pytest.mark.parametrize("name", ["relax-a0.3", "relax-a0.5", "relax-a0.8", "forced-ml-a0.7"])
def test_auto_keeps_the_correction_where_f_has_low_powers(monkeypatch, name):
    """Where ``f(t, y(t)) - f_0`` starts with ``c s^a`` (the Mittag-Leffler problems) the first
    fits' lowest coefficient stays put and ``"auto"`` is the corrected run bit for bit."""
    made = _corrections(monkeypatch)
    p = ex.get_problem(name)
    for tol in (1e-4, 1e-7):
        kw = dict(method="pece", rtol=tol, atol=tol)
        auto = fode.solve(p.fun, p.t_span, p.y0, p.alpha, starting_correction="auto", **kw)
        on = fode.solve(p.fun, p.t_span, p.y0, p.alpha, starting_correction=True, **kw)
        assert_same_run(auto, on)
    assert [int(c.state[6]) for c in made] == [0, 0, 0, 0]


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_loop_stops_as_the_float_path(monkeypatch, compiled, tol):
    """The one-component loop stops an ``"auto"`` correction where the float path does (the same
    stop test on the same fits, in the loop), takes every step (the landing on ``t_end`` too,
    the plain rule's after the stop) and gives the float path's run (bit for bit through the
    loop's source, to 1e-13 compiled: the landing's exponentials are the C library's)."""
    import fode.solvers.kernels.adaptive_scalar as ksc

    made = _corrections(monkeypatch)
    state = spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")
    state["py"] = not compiled
    f = _njit(_dff) if compiled else _dff
    kw = dict(method="pece", rtol=tol, atol=tol, starting_correction="auto")
    looped = fode.solve(f, (0.0, 1.0), [0.0], 0.5, **kw)
    assert state["steps"] == looped.nsteps, (state, looped.nsteps)
    assert state["eng"]._s_corr is None and made[0].state[6] == 2
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = fode.solve(f, (0.0, 1.0), [0.0], 0.5, **kw)
    assert made[1].state[6] == 2
    (assert_close_run if compiled else assert_same_run)(looped, plain)
