"""CaputoStepper: per-component lower terminals, add/remove, SOE history, vector events."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
from conftest import eoc, ml_ref
from scipy.special import gamma

from fode import CaputoStepper
from fode.verification.reference import mittag_leffler_mp


def run_to(st, T, h, events=None, direction=0):
    reps = []
    while st.t < T - 1e-14:
        reps.append(st.step(min(h, T - st.t), events=events, direction=direction))
    return reps


@pytest.mark.parametrize("history", ["direct", "soe"])
@pytest.mark.parametrize("a", [0.3, 0.7])
def test_relaxation_converges_at_order_one_plus_a(history, a):
    errs = []
    for N in [128, 256, 512]:
        st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a, history=history)
        run_to(st, 1.0, 1.0 / N)
        errs.append(abs(st.y[0] - ml_ref(-1.0, a)))
    assert eoc(errs)[-1] == pytest.approx(1 + a, abs=0.1)


def _added_at(tstar, h, a, rhs, history="direct"):
    """Order-1 component from 0; at t* (not a grid point) add D^a w = rhs(w) from t*."""

    def fun(t, y):
        out = [-y[0]]
        if y.size > 1:
            out.append(rhs(y[1]))
        return np.array(out)

    st = CaputoStepper(fun, 0.0, [1.0], 1.0, history=history)
    run_to(st, tstar, h)
    assert st.t == pytest.approx(tstar, abs=1e-15)
    st.add_component(0.0, a)
    assert st.lower_terminal[1] == st.t
    run_to(st, 1.0, h)
    return st


@pytest.mark.parametrize("history", ["direct", "soe"])
def test_component_added_between_grid_points_has_its_own_lower_terminal(history):
    # D^a w = 1 from t*: w = (t - t*)^a / Gamma(1+a); the rule is exact for constant f, so a
    # wrong lower terminal (t0 instead of t*) would show as an O(1) error
    a, tstar = 0.4, 0.3141
    st = _added_at(tstar, 1 / 64, a, lambda w: 1.0, history)
    assert st.y[1] == pytest.approx((1 - tstar) ** a / gamma(1 + a), rel=1e-9)


@pytest.mark.parametrize("history", ["direct", "soe"])
def test_component_added_between_grid_points_converges_at_scheme_order(history):
    # D^a w = 1 - w, w(t*) = 0: w = 1 - E_a(-(t - t*)^a)
    a, tstar = 0.6, 0.3141
    errs = []
    for N in [64, 128, 256, 512]:
        st = _added_at(tstar, 1 / N, a, lambda w: 1.0 - w, history)
        errs.append(abs(st.y[1] - (1 - ml_ref(-((1 - tstar) ** a), a))))
    assert eoc(errs)[-1] == pytest.approx(1 + a, abs=0.1)


@pytest.mark.parametrize("history", ["direct", "soe"])
def test_removing_components_keeps_the_memory_they_left_in_the_others(history):
    # D^a y0 = y1 + y2 while the companions exist (added at t1 = 0.3 from 0: y1' = 1, so
    # y1 = t - t1, and D^0.8 y2 = 1, so y2 = (t - t1)^0.8 / Gamma(1.8)), D^a y0 = 0 after their
    # removal at t2 = 0.6 (a jump of the kept component's f). The kept component carries the
    # coupled window in its memory: y0(1) = I^a[y1 + y2 on (t1, t2)](1), an mpmath quadrature
    a, t1, t2, T = 0.5, 0.3, 0.6, 1.0

    def fun(t, y):
        out = np.zeros(y.size)
        if y.size > 1:
            out[:] = [y[1] + y[2], 1.0, 1.0]
        return out

    with mp.workdps(30):
        g = lambda s: (s - t1) + (s - t1) ** 0.8 / mp.gamma(1.8)  # noqa: E731
        exact = float(mp.quad(lambda s: (T - s) ** (a - 1) * g(s), [t1, t2]) / mp.gamma(a))
    errs = []
    for h in (0.01, 0.005):
        st = CaputoStepper(fun, 0.0, [0.0], a, history=history)
        run_to(st, t1, h)
        st.add_components([0.0, 0.0], [1.0, 0.8])
        run_to(st, t2, h)
        # the rule is exact for constant f: the companions are exact at removal
        assert st.y[1] == pytest.approx(t2 - t1, rel=1e-13)
        assert st.y[2] == pytest.approx((t2 - t1) ** 0.8 / gamma(1.8), rel=1e-12)
        st.remove_components([1, 2])
        run_to(st, T, h)
        assert st.n_components == 1
        errs.append(abs(st.y[0] - exact))
    # the product trapezoid on f ~ (t - t1)^0.8: measured 1.6e-5 and 4.9e-6 (EOC 1.74)
    assert errs[-1] < 6e-6
    assert eoc(errs)[-1] == pytest.approx(1.75, abs=0.15)


@pytest.mark.parametrize("a", [0.05, 0.5, 0.95])
def test_soe_history_agrees_with_direct_sum_to_its_tolerance(a):
    def fun(t, y):
        return np.array([np.sin(3 * t) - 0.5 * y[0]])

    # A relative kernel error eps changes the memory integral by at most eps I^a|f|(t); the
    # stable equation (D^a e = -e/2 + that change) passes it on amplified by at most
    # 1 + int |resolvent| <= 2. So |y_soe - y_direct| <= 2 eps max|f| T^a / Gamma(1 + a) at T,
    # the promise of soe_tol (measured: 5e-4 to 5e-3 of it, for eps = 1e-10 and 1e-6)
    def run(history, tol):
        st = CaputoStepper(fun, 0.0, [1.0], a, history=history, soe_tol=tol)
        h, fmax = 0.004, 0.0
        for k in range(2000):  # irregular steps
            st.step(h * (1 + 0.5 * np.sin(k)))
            fmax = max(fmax, abs(fun(st.t, st.y)[0]))
        return st.y[0], st.t, fmax

    y_direct, T, fmax = run("direct", 1e-10)
    for tol in (1e-10, 1e-6):
        y_soe, _, _ = run("soe", tol)
        bound = 2 * tol * fmax * T**a / gamma(1 + a)
        assert abs(y_soe - y_direct) <= bound, (tol, abs(y_soe - y_direct), bound)


def test_vector_events_fire_at_the_earliest_root_with_direction():
    # clocks y = (t, 2t, 1 - t) against 1/2: the second crosses upward at 0.25 but only
    # downward crossings count for it; the first (up) and third (down) cross together at 0.5
    def fun(t, y):
        return np.array([1.0, 2.0, -1.0])

    st = CaputoStepper(fun, 0.0, [0.0, 0.0, 1.0], 1.0)

    def g(t, y):
        return y - 0.5

    direction = np.array([1, -1, -1])
    rep = st.step(0.4, events=g, direction=direction)
    assert rep.fired.size == 0 and rep.t == pytest.approx(0.4)
    rep = st.step(0.4, events=g, direction=direction)
    assert rep.t == pytest.approx(0.5, abs=1e-12) and rep.h == pytest.approx(0.1, abs=1e-12)
    assert set(rep.fired.tolist()) == {0, 2}
    # the step ends at or just past the roots: no re-firing from the new start
    rep = st.step(0.1, events=g, direction=direction)
    assert rep.fired.size == 0


def test_event_at_step_start_does_not_fire_and_upward_only_filter():
    st = CaputoStepper(lambda t, y: np.array([1.0]), 0.0, [0.0], 1.0)

    def g(t, y):
        return np.array([y[0], 0.3 - y[0]])  # first exactly zero at the start; second goes down

    rep = st.step(0.5, events=g, direction=np.array([1, 1]))
    assert rep.fired.size == 0 and rep.t == pytest.approx(0.5)
    rep = st.step(0.5, events=lambda t, y: np.array([0.7 - y[0]]), direction=-1)
    assert rep.fired.tolist() == [0] and rep.t == pytest.approx(0.7, abs=1e-12)


def test_located_event_time_converges_for_fractional_component():
    # D^a y = -y from 1: the event y = 1/2 located in the stepper, against the exact time
    # t_e with E_a(-t_e^a) = 1/2 (mpmath root); order 1 + a like the scheme (measured 1.77)
    a = 0.7
    with mp.workdps(30):
        t_exact = float(
            mp.findroot(
                lambda t: mittag_leffler_mp(-(t**a), a, 1, 1, dps=30) - mp.mpf(1) / 2,
                (mp.mpf("0.05"), mp.mpf("3.0")),
                solver="anderson",
            )
        )
    errs = []
    for N in [64, 128, 256, 512]:
        st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a)
        while True:
            rep = st.step(1.0 / N, events=lambda t, y: y - 0.5, direction=-1)
            if rep.fired.size:
                break
        assert st.y[0] == pytest.approx(0.5, abs=1e-12)
        errs.append(abs(rep.t - t_exact))
    assert eoc(errs)[-1] == pytest.approx(1 + a, abs=0.15)
    assert errs[-1] < 6e-6  # measured 4.1e-6


def test_non_finite_solution_stops_with_status():
    st = CaputoStepper(lambda t, y: y**2, 0.0, [1.0], 0.5)
    with np.errstate(all="raise"):
        for _ in range(10000):
            rep = st.step(0.001)
            if rep.status:
                break
    assert rep.status == -1 and "non-finite" in rep.message and st.status == -1
    assert np.all(np.isfinite(st.y))


def test_bad_input():
    with pytest.raises(ValueError, match="alpha must be in"):
        CaputoStepper(lambda t, y: -y, 0.0, [[1.0], [0.0]], 2.5)
    with pytest.raises(ValueError, match=r"orders above 1 need y'\(t0\)"):  # (orders in (1, 2]: give y')
        CaputoStepper(lambda t, y: -y, 0.0, [1.0], 1.5)
    with pytest.raises(ValueError, match="history"):
        CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.5, history="fft")
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.5)
    with pytest.raises(ValueError, match="h must be a positive"):
        st.step(0.0)
    with pytest.raises(ValueError, match="component indices"):
        st.remove_components([3])
    with pytest.raises(ValueError, match="alpha must be in"):
        st.add_component(0.0, 0.0)


def test_components_added_before_the_first_step_see_the_full_layout():
    sizes = []

    def fun(t, y):
        sizes.append(y.size)
        return np.array([1.0, -y[0]])  # needs both components

    st = CaputoStepper(fun, 0.0, np.zeros(0), 0.5)
    st.add_components([0.0, 1.0], [0.5, 1.0])
    st.step(0.1)
    assert set(sizes) == {2}
