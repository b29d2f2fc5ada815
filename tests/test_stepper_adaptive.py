"""CaputoStepper.advance: error-controlled stepping against exact Mittag-Leffler solutions."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from fode import CaputoStepper, mittag_leffler


def relax_exact(t, a, t0=0.0):
    """``D^a y = -y``, ``y(t0) = 1``: ``y = E_a(-(t - t0)^a)``."""
    return np.real(mittag_leffler(-((np.asarray(t) - t0) ** a), a))


def run_to(st, t_end, **kw):
    ts, ys = [st.t], [st.y.copy()]
    while st.t < t_end:
        rep = st.adaptive_step(t_end, **kw)
        assert rep.status == 0
        ts.append(st.t)
        ys.append(st.y.copy())
    return np.array(ts), np.array(ys)


@pytest.mark.parametrize("a", [0.3, 0.7])
def test_error_proportional_to_tolerance(a):
    tols = [1e-2, 1e-3, 1e-4]
    errs = []
    for tol in tols:
        st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a)
        ts, ys = run_to(st, 2.0, rtol=tol, atol=tol)
        assert ts[-1] == 2.0
        errs.append(np.max(np.abs(ys[:, 0] - relax_exact(ts, a))))
    errs = np.array(errs)
    assert np.all(errs <= 10 * np.array(tols)), errs
    assert np.all(np.diff(errs) < 0), errs
    slope = np.log(errs[-1] / errs[0]) / np.log(tols[-1] / tols[0])
    assert 0.7 <= slope <= 1.3, (slope, errs)


def test_order_one_steps_follow_the_correctors_error():
    # y'' = -y over one period: the estimate is Heun's local error (~ h^3), so 100x tighter
    # tolerances take 100^(1/3) = 4.6x the steps (measured 662 -> 2985 from 1e-6 to 1e-8); the
    # embedded rectangle-rule difference y^C - y^P (~ h^2) would take 10x (64,267 at 1e-8)
    steps = []
    for tol in (1e-6, 1e-8):
        st = CaputoStepper(lambda t, y: np.array([y[1], -y[0]]), 0.0, [1.0, 0.0], 1.0)
        rep = st.advance(2 * np.pi, rtol=tol, atol=tol)
        assert rep.status == 0
        # the global error: a phase error of about N times the local one (4.8e-6 at 1e-8)
        assert max(abs(st.y[0] - 1.0), abs(st.y[1])) < 1e3 * tol
        steps.append(st.nsteps)
    assert 3.5 < steps[1] / steps[0] < 6.0, steps
    assert steps[1] < 6000, steps


def test_advance_lands_exactly_and_counts():
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.5)
    for target in (0.1, 0.3, 1.0 / 3.0, 1.7):
        rep = st.advance(target, rtol=1e-5, atol=1e-8)
        assert rep.status == 0 and st.t == target and rep.t == target
        assert rep.nsteps >= 1
    assert abs(st.y[0] - relax_exact(1.7, 0.5)) < 1e-4
    rep = st.advance(1.7, rtol=1e-5)  # already there: nothing to do
    assert rep.nsteps == 0 and rep.h == 0.0


def test_component_added_mid_run_restarts_small_steps():
    a1, a2, tol = 0.7, 0.3, 1e-4
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a1)
    st.advance(1.0, rtol=tol, atol=tol)
    h_before = st._h_last
    st.add_component(1.0, a2)
    hs, ts, zs = [], [], []
    while st.t < 2.0:
        rep = st.adaptive_step(2.0, rtol=tol, atol=tol)
        hs.append(rep.h)
        ts.append(st.t)
        zs.append(st.y[1])
    # the t^a start after the onset: the first steps are far shorter than before it, then grow
    assert hs[0] < 1e-3 * h_before
    assert max(hs) > 1e3 * hs[0]
    err = np.max(np.abs(np.array(zs) - relax_exact(np.array(ts), a2, 1.0)))
    assert err < 10 * tol
    # the old component keeps its memory and accuracy
    assert abs(st.y[0] - relax_exact(2.0, a1)) < 10 * tol


def test_event_stops_at_root():
    a, tol = 0.6, 1e-5
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], a)
    rep = st.advance(3.0, rtol=tol, atol=tol, events=lambda t, y: np.array([y[0] - 0.5]), direction=-1)
    t_root = brentq(lambda t: relax_exact(t, a) - 0.5, 0.1, 3.0, xtol=1e-14)
    assert rep.status == 1 and rep.fired.tolist() == [0]
    assert abs(rep.t - t_root) < 1e-3
    assert st.y[0] <= 0.5
    rep = st.advance(3.0, rtol=tol, atol=tol)  # goes on to the target afterwards
    assert rep.status == 0 and st.t == 3.0


def test_unresolvable_step_stops_with_status_and_time():
    # f is not finite past t = 0.3: steps shrink to the minimum there and the run stops
    st = CaputoStepper(lambda t, y: -y if t <= 0.3 else np.full_like(y, np.nan), 0.0, [1.0], 0.5)
    rep = st.advance(1.0, rtol=1e-4, atol=1e-4)
    assert rep.status == -1 and st.status == -1
    assert "t = 0.3" in rep.message
    assert 0.3 - 1e-9 < st.t <= 0.3 and np.all(np.isfinite(st.y))
    assert abs(st.y[0] - relax_exact(st.t, 0.5)) < 1e-3
    rep = st.advance(1.0)  # a stopped stepper stays stopped
    assert rep.status == -1 and rep.nsteps == 0


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(rtol=-1.0), "rtol"),
        (dict(rtol=0.0, atol=0.0), "rtol"),
        (dict(atol=[1e-6, 1e-6]), "atol"),
        (dict(rtol=float("nan")), "rtol"),
        (dict(max_step=0.0), "max_step"),
        (dict(first_step=-1.0), "first_step"),
    ],
)
def test_bad_input_names_parameter(kw, name):
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.5)
    with pytest.raises(ValueError, match=name):
        st.advance(1.0, **kw)


def test_bad_target():
    st = CaputoStepper(lambda t, y: -y, 1.0, [1.0], 0.5)
    with pytest.raises(ValueError, match="t_target"):
        st.advance(0.5)
    with pytest.raises(ValueError, match="t_target"):
        st.advance(math.inf)
