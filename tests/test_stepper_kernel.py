"""CaputoStepper kernel: SOE range, equivalence with the direct sum and exact solutions, the
bounded weight cache, first-step independence, and the attempt/accept error estimate."""

from __future__ import annotations

import copy
import tracemalloc

import numpy as np
import pytest
from conftest import ml_ref
from scipy.special import gamma

from fode import CaputoStepper
from fode.solvers.history.soe import soe_nodes, soe_weights


# ------------------------------------------------------------------ the kernel ---
@pytest.mark.parametrize("tol", [1e-6, 1e-10])
@pytest.mark.parametrize("a", [0.05, 0.5, 0.95])
def test_soe_kernel_is_within_tol_on_the_requested_lags_also_after_widening(tol, a):
    # the lags are the ones asked for, not the range the kernel reports for its own nodes, so
    # a kernel with nodes missing at either end fails (three nodes fewer: error 300x tol)
    k = soe_nodes(1e-6, 1e2, tol)
    for kern, lo, hi in (
        (k, 1e-6, 1e2),
        (k.covering(min_lag=1e-9, max_lag=1e4), 1e-9, 1e4),
        (k.covering(min_lag=1e-3), 1e-3, 1e2),
    ):
        x = np.logspace(np.log10(lo), np.log10(hi), 400)
        approx = np.exp(-np.outer(x, kern.lam)) @ soe_weights(kern, a)
        exact = x ** (a - 1) / gamma(a)
        assert np.max(np.abs(approx / exact - 1)) < tol


def test_widening_keeps_the_lattice_nodes():
    k = soe_nodes(1e-4, 1e1, 1e-10)
    w = k.covering(min_lag=1e-7, max_lag=1e3)
    assert w.k_lo < k.k_lo and w.k_hi > k.k_hi
    off = k.k_lo - w.k_lo
    assert np.array_equal(w.lam[1 + off : 1 + off + k.size - 1], k.lam[1:])


# ------------------------------------------------ equivalence with the direct sum ---
def _multi_order_run(history, steps):
    """Mixed orders, a component added mid-run, one removed, an order changed."""

    def fun(t, y):
        out = -y.copy()
        out[0] += np.sin(3 * t)
        out[1] += 0.5 * y[0]
        return out

    st = CaputoStepper(fun, 0.0, [1.0, 0.0, 2.0], [0.3, 0.7, 1.0], history=history)
    kernels = set()
    for k, h in enumerate(steps):
        st.step(h)
        if k == len(steps) // 4:
            st.add_components([0.5, 1.0], [0.45, 0.3])
        if k == len(steps) // 2:
            st.remove_components([2])  # the order-1 component
            st.set_orders([3], [0.6])
        if st._mem.kernel is not None:
            kernels.add((st._mem.kernel.k_lo, st._mem.kernel.k_hi))
    return st, kernels


def test_soe_agrees_with_the_direct_sum_on_steps_spanning_four_decades():
    # steps from 1e-9 (first) through 1e-5 .. 1e-1 and back: the SOE range must follow them
    k = np.arange(1500)
    steps = np.concatenate([[1e-9], 1e-3 * 10.0 ** (2 * np.sin(k / 60.0))])
    soe, kernels = _multi_order_run("soe", steps)
    direct, _ = _multi_order_run("direct", steps)
    his = {hi for _, hi in kernels}
    los = {lo for lo, _ in kernels}
    assert len(his) >= 3 and len(los) >= 2  # nodes were added and dropped at the top, added at the bottom
    assert soe.t == direct.t
    assert np.allclose(soe.y, direct.y, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("a", [0.3, 0.7])
def test_component_added_late_matches_mittag_leffler(a):
    # D^a w = -w from t* = 0.37 with w(t*) = 1: w = E_a(-(t - t*)^a); both histories equally close
    def fun(t, y):
        return -y

    out = {}
    for history in ["soe", "direct"]:
        st = CaputoStepper(fun, 0.0, [1.0], 1.0, history=history)
        while st.t < 0.37 - 1e-12:
            st.step(min(1e-3, 0.37 - st.t))
        st.add_component(1.0, a)
        for _ in range(2000):
            st.step(1e-3)
        out[history] = st.y[1]
    exact = ml_ref(-((st.t - 0.37) ** a), a)
    assert abs(out["direct"] - exact) < 2e-4
    assert out["soe"] == pytest.approx(out["direct"], rel=1e-9)


# ------------------------------------------------------ first-step independence ---
def test_tiny_first_step_does_not_set_the_cost_or_change_the_answer():
    def fun(t, y):
        return np.sin(3 * t) - 0.5 * y

    plain = CaputoStepper(fun, 0.0, [1.0], 0.5)
    tiny = CaputoStepper(fun, 0.0, [1.0], 0.5)
    exact = CaputoStepper(fun, 0.0, [1.0], 0.5, history="direct")
    tiny.step(1e-10)
    exact.step(1e-10)
    for k in range(2000):
        plain.step(1e-3)
        if k:
            tiny.step(1e-3)
            exact.step(1e-3)
    assert tiny.n_history_terms == plain.n_history_terms
    assert tiny.y[0] == pytest.approx(exact.y[0], rel=1e-9)


def test_large_first_step_does_not_leave_a_long_exact_window():
    # first step 0.5, then 2000 steps of 1e-4: with the split point at half the first step the
    # window would hold 2500 exact intervals; it must stay a few dozen terms plus the SOE
    def fun(t, y):
        return -y

    st = CaputoStepper(fun, 0.0, [1.0], 0.4)
    ref = CaputoStepper(fun, 0.0, [1.0], 0.4, history="direct")
    for s in (st, ref):
        s.step(0.5)
        for _ in range(2000):
            s.step(1e-4)
    assert st.n_history_terms < 200
    assert st.y[0] == pytest.approx(ref.y[0], rel=1e-9)


# ------------------------------------------------------------ the direct cache ---
def test_direct_history_cache_stays_bounded():
    st = CaputoStepper(lambda t, y: np.sin(3 * t) - 0.5 * y, 0.0, [1.0], 0.5, history="direct")
    tracemalloc.start()
    try:
        for k in range(1200):
            st.step(1e-3 * (1 + 0.5 * np.sin(k)))
        current, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # state: two rows of f per step (19 kB); a cache keyed by the whole history held ~7 MB here
    assert current < 1e6
    assert len(st._mem._cache) <= 4


# ------------------------------------------------------- attempt / accept API ---
def test_attempt_commits_nothing_and_a_retry_equals_a_fresh_attempt():
    def fun(t, y):
        return np.array([np.cos(t) - y[0], -y[1] + y[0]])

    a, b = (CaputoStepper(fun, 0.0, [1.0, 0.0], [0.6, 1.0]) for _ in range(2))
    for _ in range(100):
        a.step(0.01)
        b.step(0.01)
    H = a._mem.H.copy()
    t, y = a.t, a.y.copy()
    first = a.attempt(0.05)
    assert a.t == t and np.array_equal(a.y, y) and np.array_equal(a._mem.H, H)
    retry = a.attempt(0.02)  # rejected, retried smaller: only h-dependent parts recomputed
    assert np.array_equal(a._mem.H, H)
    fresh = b.attempt(0.02)
    assert np.array_equal(retry.y, fresh.y) and np.array_equal(retry.error, fresh.error)
    a.accept()
    assert a.t == pytest.approx(t + 0.02) and np.array_equal(a.y, retry.y)
    with pytest.raises(ValueError, match="current state"):
        a.accept(first)  # made before the commit
    b.step(0.02)  # step() is attempt + accept
    assert np.array_equal(a.y, b.y)
    c = b.attempt(0.01)
    b.add_component(0.0, 0.5)
    with pytest.raises(ValueError, match="current state"):
        b.accept(c)


def test_non_finite_attempt_cannot_be_accepted():
    st = CaputoStepper(lambda t, y: np.exp(y), 0.0, [1.0], 0.5)
    with np.errstate(all="ignore"):
        att = st.attempt(100.0)
    assert not att.finite
    with pytest.raises(ValueError, match="non-finite"):
        st.accept(att)


# ----------------------------------------------------------- the error estimate ---
def _start_constants(a, b):
    """est / d^C and est / d^P on the first step when f = f0 + f1 (s - tau)^b (derivation in
    fode.solvers.stepper)."""
    c_r = 1 / gamma(a + 2)
    m_b = gamma(b + 1) / gamma(a + b + 1)
    return c_r / (m_b - c_r), c_r / m_b


@pytest.mark.parametrize("a, h", [(0.3, 1e-10), (0.7, 1e-7)])
def test_error_estimate_on_the_first_step_has_the_derived_ratio_to_the_true_error(a, h):
    # D^a y = -y, y(0) = 1: f = -1 + t^a / Gamma(1+a) + ..., b = a; the history is exact
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a)
    att = st.attempt(h)
    exact = ml_ref(-(h**a), a)
    to_corrector, to_predictor = _start_constants(a, a)
    assert att.error[0] / (exact - att.y[0]) == pytest.approx(to_corrector, rel=0.02)
    assert att.error[0] / (exact - att.y_pred[0]) == pytest.approx(to_predictor, rel=0.02)


@pytest.mark.parametrize("a, h", [(0.3, 1e-10), (0.7, 1e-7)])
def test_error_estimate_after_a_contact_onset(a, h):
    # D^a w = 1 - w added at t* = 0.25 (w(t*) = 0): w = 1 - E_a(-(t - t*)^a), f = E_a(...)
    def fun(t, y):
        return np.array([-y[0]] + ([1.0 - y[1]] if y.size > 1 else []))

    st = CaputoStepper(fun, 0.0, [1.0], 1.0)
    for _ in range(25):
        st.step(0.01)
    st.add_component(0.0, a)
    att = st.attempt(h)
    exact = 1 - ml_ref(-(h**a), a)
    to_corrector, to_predictor = _start_constants(a, a)
    assert att.error[1] / (exact - att.y[1]) == pytest.approx(to_corrector, rel=0.02)
    assert att.error[1] / (exact - att.y_pred[1]) == pytest.approx(to_predictor, rel=0.02)


@pytest.mark.parametrize("a, low, high", [(0.3, 0.8, 3.0), (0.7, 0.8, 1.5), (1.0, 0.98, 1.02)])
def test_error_estimate_in_the_smooth_part_is_the_corrector_error(a, low, high):
    # after t = 0.5 on D^a y = -y: the true local error of a step of h = 1e-4 from the stored
    # history, by 200 sub-steps from a copy (converged: 10 ... 640 sub-steps agree to 4 %); the
    # estimate (divided difference + corrector defect) is the corrector's error y^C - y, and
    # far below the predictor's. For a < 1 it overstates it (2.6x at a = 0.3, 1.2x at 0.7): the
    # stored past is piecewise linear, and its kink at t_n adds a (t - t_n)^(1+a) part to the
    # local solution that the divided difference does not see but the defect term covers.
    for history in ["direct", "soe"]:
        st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a, history=history)
        for _ in range(500):
            st.step(1e-3)
        h = 1e-4
        ref = copy.deepcopy(st)
        att = st.attempt(h)
        for _ in range(200):
            ref.step(h / 200)
        d_pred = att.y_pred[0] - ref.y[0]
        d_corr = att.y[0] - ref.y[0]
        assert low < att.error[0] / d_corr < high
        assert abs(att.error[0]) < 0.1 * abs(d_pred)
