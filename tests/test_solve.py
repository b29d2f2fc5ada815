"""fode.solve: orders of convergence against exact solutions, alpha = 1 against scipy,
orders in (1, 2), multi-order systems, stiffness. The error is measured at T (|y_N - y(T)|).
References come from mpmath (verification.reference) or closed forms, never from fode.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import gamma

import fode
from conftest import eoc, ml_ref

METHODS = ["pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2"]


def relax_final_error(method, a, N, T=1.0):
    r = fode.solve(lambda t, y: -y, (0.0, T), [1.0], a, n_steps=N, method=method)
    assert r.status == 0 and r.success
    return abs(r.y[0, -1] - ml_ref(-(T**a), a))


# theory at T on y = E_a(-t^a) ~ 1 - t^a/Gamma(1+a): PI rules 1 (rect) and 1 + a (trapezoid),
# the FLMM with starting weights 2
@pytest.mark.parametrize("a", [0.3, 0.5, 0.8])
@pytest.mark.parametrize("method,order", [("pi-rect", lambda a: 1.0), ("pece", lambda a: 1 + a),
                                          ("pi-trap", lambda a: 1 + a), ("flmm-trap", lambda a: 2.0),
                                          ("flmm-bdf2", lambda a: 2.0)])
def test_eoc_relaxation(method, order, a):
    Ns = [1024, 2048, 4096] if method in ("pece",) and a < 0.5 else [256, 512, 1024]
    errs = [relax_final_error(method, a, N) for N in Ns]
    assert eoc(errs)[-1] == pytest.approx(order(a), abs=0.1)


def dff_fun(a):
    c1, c2, c3 = 40320 / gamma(9 - a), 3 * gamma(5 + a / 2) / gamma(5 - a / 2), 9 / 4 * gamma(a + 1)

    def f(t, y):
        return c1 * t ** (8 - a) - c2 * t ** (4 - a / 2) + c3 + (1.5 * t ** (a / 2) - t**4) ** 3 - np.abs(y) ** 1.5

    return f


# Diethelm-Ford-Freed: y = t^8 - 3 t^(4+a/2) + 9/4 t^a, f along y is smooth (const + t^3.75 +
# t^7.5): the implicit trapezoid rules reach 2; PECE's predictor limits it to 1 + a.
@pytest.mark.parametrize("method,order,Ns", [("pi-rect", 1.0, [256, 512, 1024]),
                                             ("pece", 1.5, [4096, 8192, 16384]),
                                             ("pi-trap", 2.0, [256, 512, 1024]),
                                             ("flmm-trap", 2.0, [256, 512, 1024]),
                                             ("flmm-bdf2", 2.0, [256, 512, 1024])])
def test_eoc_diethelm_ford_freed(method, order, Ns):
    a = 0.5
    exact = 1 - 3 + 9 / 4
    errs = [abs(fode.solve(dff_fun(a), (0, 1), [0.0], a, n_steps=N, method=method).y[0, -1] - exact) for N in Ns]
    assert eoc(errs)[-1] == pytest.approx(order, abs=0.1)


def test_flmm_much_more_accurate_than_pece_on_nonsmooth_problem():
    e_pece = relax_final_error("pece", 0.5, 4096)
    e_flmm = relax_final_error("flmm-trap", 0.5, 4096)
    assert e_flmm < 1e-2 * e_pece


@pytest.mark.parametrize("method", METHODS)
def test_alpha_one_reproduces_solve_ivp(method):
    def f(t, y):
        return np.array([y[1], -np.sin(y[0]) - 0.1 * y[1] + 0.3 * np.cos(t)])

    ref = solve_ivp(f, (0, 3), [1.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    errs = []
    for N in [500, 1000, 2000]:
        r = fode.solve(f, (0, 3), [1.0, 0.0], 1.0, n_steps=N, method=method)
        errs.append(np.max(np.abs(r.y[:, -1] - ref)))
    expected = 1.0 if method == "pi-rect" else 2.0
    assert eoc(errs)[-1] == pytest.approx(expected, abs=0.1)
    assert errs[-1] < (1e-3 if method == "pi-rect" else 1e-6)


@pytest.mark.parametrize("method", ["pece", "pi-trap", "flmm-trap", "flmm-bdf2"])
def test_order_between_one_and_two_converges(method):
    # D^1.5 y = -y, y(0) = 1, y'(0) = 0: y = E_1.5(-t^1.5)
    errs = []
    for N in [256, 512, 1024]:
        r = fode.solve(lambda t, y: -y, (0, 1), [[1.0], [0.0]], 1.5, n_steps=N, method=method)
        errs.append(abs(r.y[0, -1] - ml_ref(-1.0, 1.5)))
    assert eoc(errs)[-1] == pytest.approx(2.0, abs=0.15)
    assert errs[-1] < 1e-5


def test_order_above_one_uses_initial_slope():
    # D^1.5 y = 0 with y(0) = 1, y'(0) = 2: y = 1 + 2 t exactly
    r = fode.solve(lambda t, y: 0 * y, (0, 1), [[1.0], [2.0]], 1.5, n_steps=16)
    assert np.allclose(r.y[0], 1 + 2 * r.t, atol=1e-14)


@pytest.mark.parametrize("method", METHODS)
def test_multi_order_system_converges_per_component(method):
    from fode.verification.exact import multi_order_system

    a = 0.6
    p = multi_order_system(a)
    ex = p.exact_final
    errs = []
    for N in [256, 512, 1024]:
        r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, n_steps=N, method=method)
        errs.append(np.abs(r.y[:, -1] - ex))
    errs = np.array(errs)
    # both components carry t^a terms: PI trapezoid rules 1 + a, the FLMM (starting weights
    # built from all the system's orders) 2
    expected = {"pi-rect": 1.0, "pece": 1 + a, "pi-trap": 1 + a, "flmm-trap": 2.0, "flmm-bdf2": 2.0}[method]
    for comp in range(2):
        order = eoc(errs[:, comp])[-1]
        assert order == pytest.approx(expected, abs=0.15), (comp, order)


def test_stiff_problem_implicit_methods_stay_bounded_and_pece_never_silently_nan():
    lam, a, h = -1e5, 0.7, 0.01
    exact = ml_ref(lam * 1.0**a, a)  # about 3.3e-6
    jac = lambda t, y: np.array([[lam]])  # noqa: E731
    r = fode.solve(lambda t, y: lam * y, (0, 1), [1.0], a, h=h, method="pi-trap", jac=jac)
    assert r.status == 0 and np.all(np.isfinite(r.y))
    assert abs(r.y[0, -1] - exact) < 2e-5  # absolute, against y(0) = 1
    assert np.max(np.abs(r.y[0, 1:])) <= 1.0
    # the trapezoidal FLMM is A-stable, not L-stable: bounded, decaying, but oscillating at this h
    r = fode.solve(lambda t, y: lam * y, (0, 1), [1.0], a, h=h, method="flmm-trap", jac=jac)
    assert r.status == 0 and np.all(np.isfinite(r.y))
    amp = np.abs(r.y[0])
    assert amp[-1] < amp[1] and np.max(amp[1:]) <= 1.0
    # the BDF2 quadrature damps the stiff mode: after the first step (fixed by the starting
    # weights, the same for both FLMMs: y_1 = -0.504) a positive monotone decay
    r = fode.solve(lambda t, y: lam * y, (0, 1), [1.0], a, h=h, method="flmm-bdf2", jac=jac)
    assert r.status == 0 and np.all(np.diff(r.y[0, 2:]) <= 0) and np.all(r.y[0, 2:] > 0)
    assert abs(r.y[0, -1] - exact) < 3e-4
    r = fode.solve(lambda t, y: lam * y, (0, 1), [1.0], a, h=h, method="pece")
    assert np.all(np.isfinite(r.y)), "kept steps must be finite"
    if r.status == 0:
        assert abs(r.y[0, -1] - exact) < 2e-5
    else:
        assert r.status == -1 and "non-finite" in r.message and "t =" in r.message
        assert r.t.size == r.y.shape[1] and r.t[-1] < 1.0


def test_result_follows_solve_ivp_conventions():
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0, 2.0], 0.5, n_steps=10)
    assert r.t.shape == (11,) and r.y.shape == (2, 11)
    assert r.t[0] == 0 and r.t[-1] == pytest.approx(1.0)
    assert r.success and r.status == 0 and isinstance(r.message, str)
    assert r.nfev == 1 + 2 * 10 and r.njev == 0 and r.nsteps == 10
    assert r.t_events is None
    r2 = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=10, method="pi-trap")
    assert r2.njev > 0


def test_step_that_does_not_divide_the_span_is_shortened():
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, h=0.3)
    assert len(r.t) == 5 and r.t[-1] == pytest.approx(1.0) and r.h == pytest.approx(0.25)


def test_corrector_iterations_option():
    e1 = relax_final_error("pece", 0.8, 256)
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.8, n_steps=256, corrector_iterations=3)
    e3 = abs(r.y[0, -1] - ml_ref(-1.0, 0.8))
    assert e3 != e1 and e3 < 2 * e1
    assert r.nfev == 1 + 4 * 256
