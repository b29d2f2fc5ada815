"""Events in fode.solve: located by re-taking the step with the exact shortened length."""

from __future__ import annotations

import functools

import mpmath as mp
import numpy as np
import pytest
from conftest import eoc

import fode
from fode.verification.reference import mittag_leffler_mp


@functools.cache
def exact_half_time(a: float) -> float:
    """t with E_a(-t^a) = 1/2, from mpmath (independent of fode)."""
    with mp.workdps(30):
        g = lambda t: mittag_leffler_mp(-(t**a), a, 1, 1, dps=30) - mp.mpf(1) / 2  # noqa: E731
        return float(mp.findroot(g, (mp.mpf("0.05"), mp.mpf("3.0")), solver="anderson"))


def half(t, y):
    return y[0] - 0.5


half.terminal = True


def _event_time_errors(a, method, Ns):
    te = exact_half_time(a)
    errs = []
    for N in Ns:
        h = 4.0 / N
        r = fode.solve(lambda t, y: -y, (0, 4), [1.0], a, h=h, method=method, events=half)
        assert r.status == 1 and "termination" in r.message
        t_ev = r.t_events[0][0]
        assert r.t[-1] == t_ev and r.y[0, -1] == pytest.approx(0.5, abs=1e-12)
        k = t_ev / h
        assert abs(k - round(k)) > 1e-6, "the located time must not be a grid point"
        errs.append(abs(t_ev - te))
    return np.array(errs)


@pytest.mark.parametrize("a", [0.5, 0.8])
def test_event_time_converges_at_the_method_order_pi_trap(a):
    errs = _event_time_errors(a, "pi-trap", [256, 512, 1024])
    assert eoc(errs)[-1] == pytest.approx(1 + a, abs=0.1)


@pytest.mark.parametrize("a", [0.5, 0.8])
@pytest.mark.parametrize("method", ["pece", "flmm-trap"])
def test_event_time_converges_at_the_method_order_fitted(a, method):
    # PECE's located state carries its last step's predictor-corrector defect, whose size
    # depends on where the root falls in the step: the EOC of successive halvings scatters
    # (e.g. 1.4, 1.2, 1.1, 2.2, 1.2 at a = 0.5), so the order is the least-squares slope of
    # log(error) against log(h) over six halvings
    # the FLMM (starting exponents up to 1) reaches its order 2 only from N ~ 1024 on: its
    # event-time errors at a = 0.5 decay like h^1.3 for N = 128 .. 1024 (EOC 1.26, 1.30, 1.38)
    # and like h^2 beyond (EOC 2.2, 2.0 over 1024 -> 4096 -> 16384), the grid error at the
    # step before the event at order 2 throughout (1.78, 1.90, 1.95)
    Ns = [128, 256, 512, 1024, 2048, 4096] if method == "pece" else [1024, 2048, 4096, 8192, 16384]
    errs = _event_time_errors(a, method, Ns)
    slope = -np.polyfit(np.log(Ns), np.log(errs), 1)[0]
    print(f"{method} a={a}: errors {errs}, EOC {eoc(errs).round(2)}, fitted order {slope:.2f}")
    if method == "pece":
        assert slope == pytest.approx(1 + a, abs=0.15)
    else:
        # the FLMM's event state is a product-integration re-take of the step, blended into
        # the grid values at both ends (fode.solvers.solve._handle_events): the re-take's own
        # O(h^(1+a)) defect varies smoothly across the step and is blended out to O(h^(2+a)),
        # leaving the FLMM's order 2. Measured over N = 1024 .. 16384: see the numbers printed;
        # band [2 - 0.15, 2 + 0.35] (the errors' scatter between halvings tilts the fit)
        assert 2.0 - 0.15 <= slope <= 2.0 + 0.35


def test_direction_filters_downward_zero_crossings_of_oscillator():
    # D^1.5 y = -y, y(0)=1, y'(0)=0: a damped oscillation; keep downward zeros only
    def zero(t, y):
        return y[0]

    zero.direction = -1
    T = 20.0
    r = fode.solve(lambda t, y: -y, (0, T), [[1.0], [0.0]], 1.5, n_steps=4000, events=zero)
    assert r.status == 0
    found = r.t_events[0]
    with mp.workdps(25):
        ts = np.linspace(0.01, T, 2001)
        vals = [float(mittag_leffler_mp(-(t**1.5), 1.5, 1, 1, dps=25)) for t in ts]
        brackets = [(ts[i], ts[i + 1]) for i in range(len(ts) - 1) if vals[i] > 0 >= vals[i + 1]]
        ups = [i for i in range(len(ts) - 1) if vals[i] < 0 <= vals[i + 1]]
        exact = [
            float(
                mp.findroot(lambda t: mittag_leffler_mp(-(t**1.5), 1.5, 1, 1, dps=25), b, solver="anderson")
            )
            for b in brackets
        ]
    assert len(ups) >= 1, "the problem has upward crossings to filter out"
    assert len(found) == len(exact) >= 2
    assert np.max(np.abs(found - np.array(exact))) < 1e-4
    assert np.all(np.abs(r.y_events[0][:, 0]) < 1e-10)


def test_event_at_t0_is_reported_once_when_it_leaves_zero_in_the_allowed_direction():
    def g(t, y):
        return 1.0 - y[0]  # zero at t0, increases as y decays

    g.direction = 1
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=50, events=g)
    assert r.t_events[0].tolist() == [0.0]
    g.direction = -1
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=50, events=g)
    assert r.t_events[0].size == 0
    g.direction, g.terminal = 0, True
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=50, events=g)
    assert r.status == 1 and r.t.tolist() == [0.0] and r.y.shape == (1, 1)


def test_touching_zero_without_sign_change_is_not_an_event():
    # g = (y - y(0.37))^2 >= 0 touches zero once between grid points: no sign change, no event
    def g(t, y):
        return (y[0] - 0.6) ** 2

    g.terminal = True
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=64, events=g)
    assert r.status == 0 and r.t_events[0].size == 0


def test_touching_zero_exactly_at_a_grid_point_is_reported_once():
    def g(t, y):
        return -((t - 0.5) ** 2)  # zero exactly at the grid point t = 0.5, negative elsewhere

    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=10, events=g)
    assert r.t_events[0].tolist() == [0.5]


def test_several_events_in_one_step_the_earliest_terminal_wins():
    def early(t, y):
        return t - 0.3031

    def late(t, y):
        return t - 0.3047

    early.terminal = True
    late.terminal = True
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=100, events=[late, early])
    assert r.status == 1
    assert r.t[-1] == pytest.approx(0.3031, abs=1e-13)
    assert r.t_events[1].tolist() == pytest.approx([0.3031], abs=1e-13) and r.t_events[0].size == 0
    # both non-terminal: both recorded, in their own lists
    early.terminal = late.terminal = False
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=100, events=[late, early])
    assert r.status == 0 and r.t_events[0][0] == pytest.approx(0.3047, abs=1e-13)
    assert r.t_events[1][0] == pytest.approx(0.3031, abs=1e-13)


def test_terminal_count():
    def g(t, y):
        return np.sin(20 * t)

    g.terminal = 3
    r = fode.solve(lambda t, y: -y, (0.01, 2), [1.0], 0.5, n_steps=400, events=g)
    assert r.status == 1 and r.t_events[0].size == 3
    assert r.t[-1] == pytest.approx(3 * np.pi / 20, abs=1e-12)


def test_event_values_and_states_are_consistent():
    r = fode.solve(lambda t, y: -y, (0, 4), [1.0], 0.6, n_steps=300, events=half)
    assert r.y_events[0].shape == (1, 1) and r.y_events[0][0, 0] == pytest.approx(0.5, abs=1e-12)


def test_bad_event_attributes():
    def g(t, y):
        return y[0]

    g.terminal = -1
    with pytest.raises(ValueError, match="terminal"):
        fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, events=g)
    with pytest.raises(ValueError, match="callable"):
        fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, events=[1.0])
