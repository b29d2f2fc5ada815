"""CaputoStepper: per-component lower terminals, add/remove, SOE history, vector events."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import gamma

from conftest import eoc, ml_ref
from fode import CaputoStepper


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


def test_removing_a_component_keeps_the_memory_of_the_others():
    # the same fractional component with and without a companion added and removed mid-run
    def fun(t, y):
        return np.concatenate([[np.cos(t) - y[0]], -y[1:]])

    ref = CaputoStepper(fun, 0.0, [0.0], 0.5, history="soe")
    run_to(ref, 1.0, 0.01)
    st = CaputoStepper(fun, 0.0, [0.0], 0.5, history="soe")
    run_to(st, 0.3, 0.01)
    st.add_components([1.0, 2.0], [0.8, 1.0])
    run_to(st, 0.6, 0.01)
    st.remove_components([1, 2])
    run_to(st, 1.0, 0.01)
    assert st.n_components == 1
    assert st.y[0] == pytest.approx(ref.y[0], rel=1e-12)


@pytest.mark.parametrize("a", [0.05, 0.5, 0.95])
def test_soe_history_agrees_with_direct_sum_to_its_tolerance(a):
    def fun(t, y):
        return np.array([np.sin(3 * t) - 0.5 * y[0]])

    out = {}
    for history in ["direct", "soe"]:
        st = CaputoStepper(fun, 0.0, [1.0], a, history=history, soe_tol=1e-10)
        h = 0.004
        for k in range(2000):  # irregular steps
            st.step(h * (1 + 0.5 * np.sin(k)))
        out[history] = st.y[0]
    assert out["soe"] == pytest.approx(out["direct"], rel=1e-8, abs=1e-9)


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
    # D^a y = -y from 1: event y = 1/2 located in the stepper, against fode.solve's pi-trap
    # event at a fine step (which converges at 1 + a, tests/test_events.py)
    a = 0.7
    times = []
    for N in [64, 128, 256, 512]:
        st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a)
        while True:
            rep = st.step(1.0 / N, events=lambda t, y: y - 0.5, direction=-1)
            if rep.fired.size:
                break
        times.append(rep.t)
    diffs = np.abs(np.diff(times))
    assert np.log2(diffs[:-1] / diffs[1:])[-1] == pytest.approx(1 + a, abs=0.15)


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
