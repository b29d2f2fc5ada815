"""fode.solve: orders of convergence against exact solutions, alpha = 1 against scipy,
orders in (1, 2), multi-order systems, stiffness. The error is measured at T (|y_N - y(T)|).
References come from mpmath (verification.reference) or closed forms, never from fode.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import eoc, ml_ref
from scipy.integrate import solve_ivp
from scipy.special import gamma

import fode

METHODS = ["pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2"]


def relax_final_error(method, a, N, T=1.0):
    r = fode.solve(lambda t, y: -y, (0.0, T), [1.0], a, n_steps=N, method=method)
    assert r.status == 0 and r.success
    return abs(r.y[0, -1] - ml_ref(-(T**a), a))


# theory at T on y = E_a(-t^a) ~ 1 - t^a/Gamma(1+a): PI rules 1 (rect) and 1 + a (trapezoid),
# the FLMM with starting weights 2 (its small orders are tested with the FLMM's own tests)
RELAX_CASES = [(m, a) for m in ("pi-rect", "pece", "pi-trap") for a in (0.05, 0.1, 0.3, 0.5, 0.8)] + [
    (m, a) for m in ("flmm-trap", "flmm-bdf2") for a in (0.3, 0.5, 0.8)
]
RELAX_ORDER = {
    "pi-rect": lambda a: 1.0,
    "pece": lambda a: 1 + a,
    "pi-trap": lambda a: 1 + a,
    "flmm-trap": lambda a: 2.0,
    "flmm-bdf2": lambda a: 2.0,
}


@pytest.mark.parametrize("method,a", RELAX_CASES)
def test_eoc_relaxation(method, a):
    Ns = [1024, 2048, 4096] if method == "pece" and a < 0.5 else [256, 512, 1024]
    errs = [relax_final_error(method, a, N) for N in Ns]
    order, expected = eoc(errs)[-1], RELAX_ORDER[method](a)
    if method == "pece" and a < 0.25:
        # PECE approaches 1 + a from above, slowly (the next error term is only a power h^a
        # smaller): measured 1.19 (a = 0.05) and 1.25 (a = 0.1) at N = 2048/4096, 1.14 at
        # a = 0.01 (test_solve_hard_cases.py); the band is [1 + a - 0.05, 1 + a + 0.2]
        assert expected - 0.05 < order < expected + 0.2, order
    elif method.startswith("flmm") and a < 0.4:
        # with the starting exponents up to 1 (0, 0.3, 0.6, 0.9, 1) the h^2 term's constant is
        # small and the h^(2+a) term has the other sign: the error at T changes sign between
        # N = 4096 and 16384 (flmm-trap: 8.9e-12, then -1.6e-13), so the EOC approaches 2 from
        # above over this range (measured 2.12 trap, 2.18 bdf2 at N = 512/1024); band
        # [2 - 0.1, 2 + 0.3]. A missing starting exponent (0.3) gives 1.3
        assert expected - 0.1 < order < expected + 0.3, order
    else:
        assert order == pytest.approx(expected, abs=0.1)


def dff_fun(a):
    c1, c2, c3 = 40320 / gamma(9 - a), 3 * gamma(5 + a / 2) / gamma(5 - a / 2), 9 / 4 * gamma(a + 1)

    def f(t, y):
        return (
            c1 * t ** (8 - a)
            - c2 * t ** (4 - a / 2)
            + c3
            + (1.5 * t ** (a / 2) - t**4) ** 3
            - np.abs(y) ** 1.5
        )

    return f


# Diethelm-Ford-Freed: y = t^8 - 3 t^(4+a/2) + 9/4 t^a, f along y is smooth (const + t^3.75 +
# t^7.5): the implicit trapezoid rules reach 2; PECE's predictor limits it to 1 + a.
@pytest.mark.parametrize(
    "method,order,Ns",
    [
        ("pi-rect", 1.0, [256, 512, 1024]),
        ("pece", 1.5, [4096, 8192, 16384]),
        ("pi-trap", 2.0, [256, 512, 1024]),
        ("flmm-trap", 2.0, [256, 512, 1024]),
        ("flmm-bdf2", 2.0, [256, 512, 1024]),
    ],
)
def test_eoc_diethelm_ford_freed(method, order, Ns):
    a = 0.5
    exact = 1 - 3 + 9 / 4
    errs = [
        abs(fode.solve(dff_fun(a), (0, 1), [0.0], a, n_steps=N, method=method).y[0, -1] - exact) for N in Ns
    ]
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


@pytest.mark.parametrize(
    "method,order",
    [("pi-rect", 1.0), ("pece", 2.0), ("pi-trap", 2.0), ("flmm-trap", 2.0), ("flmm-bdf2", 2.0)],
)
def test_order_above_one_with_initial_slope_and_dynamics(method, order):
    # D^1.5 y = -y, y(0) = 1, y'(0) = 1: y = E_1.5(-t^1.5) + t E_1.5,2(-t^1.5) (mpmath); the
    # slope term t y'(0) enters every f evaluation. D^1.5 y = -y is smooth in t^1.5 (exponents
    # 1.5, 2.5, 3, ...): the trapezoid rules reach 2
    exact = ml_ref(-1.0, 1.5) + ml_ref(-1.0, 1.5, 2.0)
    errs = [
        abs(
            fode.solve(lambda t, y: -y, (0, 1), [[1.0], [1.0]], 1.5, n_steps=N, method=method).y[0, -1]
            - exact
        )
        for N in [256, 512, 1024]
    ]
    assert eoc(errs)[-1] == pytest.approx(order, abs=0.1)
    # measured 5.9e-5 (pi-rect), <= 1.3e-7 (pece, pi-trap, flmm-trap) and 4.0e-7 (flmm-bdf2,
    # whose h^2 constant grows with the starting exponent 1 of Garrappa's FLMM2 set: 1.3e-7
    # without it; its EOC stays 1.98, 1.99, 1.99 over N = 256 .. 2048)
    assert errs[-1] < (1e-4 if method == "pi-rect" else 6e-7 if method == "flmm-bdf2" else 3e-7)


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
        if method.startswith("flmm") and comp == 0:
            # component 0 (E_0.6(-t^0.6)): the error C h^2 + D h^2.2 + ... has C and D of
            # opposite signs and changes sign between N = 1024 and 4096 (flmm-bdf2: 2.7e-9, then
            # -1.3e-11), so the EOC runs above 2 here (measured 2.44 trap, 2.70 bdf2): band
            # [2 - 0.15, 2 + 0.9] with the error's size (measured 1.4e-9, 2.7e-9). Dropping
            # the starting exponent 0.6 gives order 1.6
            assert expected - 0.15 < order < expected + 0.9, (comp, order)
            assert errs[-1, comp] < 5e-9, errs[-1, comp]
        else:
            assert order == pytest.approx(expected, abs=0.15), (comp, order)


STIFF_LAM, STIFF_A, STIFF_H = -1e5, 0.7, 0.01  # z = h^a lam = -3981: far outside PECE's stability interval


def _stiff(method, lam=STIFF_LAM, h=STIFF_H, T=1.0, **kw):
    return fode.solve(lambda t, y: lam * y, (0, T), [1.0], STIFF_A, h=h, method=method, **kw)


def _stiff_exact(t, lam=STIFF_LAM):
    return np.array([1.0 if ti == 0 else ml_ref(lam * ti**STIFF_A, STIFF_A) for ti in t])


def test_stiff_problem_pi_trap_is_accurate():
    exact = ml_ref(STIFF_LAM, STIFF_A)  # about 3.3e-6
    r = _stiff("pi-trap", jac=lambda t, y: np.array([[STIFF_LAM]]))
    assert r.status == 0 and np.all(np.isfinite(r.y))
    assert abs(r.y[0, -1] - exact) < 2e-5  # absolute, against y(0) = 1
    assert np.max(np.abs(r.y[0, 1:])) <= 1.0


def test_stiff_problem_flmm_trap_oscillates_as_its_generating_function_predicts():
    # The trapezoidal FLMM is A-stable, not L-stable. For |z| >> 1 the discrete solution is
    # Y(zeta) ~ G(zeta) / omega(zeta), G regular on the unit circle (the starting block), and
    # omega = ((1 + zeta) / (2 (1 - zeta)))^a vanishes like (1 + zeta)^a at zeta = -1: the
    # error is (-1)^n times an envelope ~ n^(a-1) (for 1 << n << |z|^(1/a) = 1.4e5), while the
    # exact solution is positive and ~ t^-a / (|lam| Gamma(1-a)).
    a = STIFF_A
    r = _stiff("flmm-trap", jac=lambda t, y: np.array([[STIFF_LAM]]))
    assert r.status == 0 and np.all(np.isfinite(r.y))
    n = np.arange(1, r.t.size)
    err = r.y[0, 1:] - _stiff_exact(r.t[1:])
    assert np.all(np.sign(err) == (-1.0) ** n), "a (-1)^n oscillation from the first step on"
    env = np.abs(err)
    slope = np.polyfit(np.log(n[9:]), np.log(env[9:]), 1)[0]  # n = 10 .. 100; measured -0.316
    assert slope == pytest.approx(a - 1, abs=0.05), slope
    assert np.all(env <= 1.0) and env[-1] < env[0]


def test_stiff_problem_flmm_bdf2_decays_monotonically_to_the_exact_solution():
    # the BDF2 quadrature's generating function has no zero on the unit circle but at 1: no
    # oscillation; after the first step (fixed by the starting block, exponents 0, 0.7, 1:
    # y_1 = -0.179, against the exact 8.4e-5) a positive monotone decay whose error at T is
    # the starting block's, 4.90e-4 measured, the same to 3 digits for lam = -1e6 (the limit
    # |z| -> infinity of the discrete solution does not depend on z) and with newton_tol =
    # 1e-14 (the Newton is exact here: linear f, exact jac). Without the exponent 1 the block
    # gives y_1 = -0.504 and 1.75e-4
    jac = lambda t, y: np.array([[STIFF_LAM]])  # noqa: E731
    r = _stiff("flmm-bdf2", jac=jac)
    assert r.status == 0 and np.all(np.diff(r.y[0, 2:]) <= 0) and np.all(r.y[0, 2:] > 0)
    err = np.abs(r.y[0, 1:] - _stiff_exact(r.t[1:]))
    assert err[-1] < 6e-4
    # the error decays with n (measured ~ n^-1.29 for n = 10 .. 100), it does not level off
    assert np.all(np.diff(err[9:]) < 0) and err[-1] < 0.1 * err[9]


def test_stiff_problem_pece_stops_outside_its_stability_interval_and_is_accurate_inside():
    # explicit: y_n is stable only for z = h^a |lam| below about 1.5 - 2 at a = 0.7 (measured:
    # 1.5 runs, 2 diverges); at z = 3981 it must stop with a status, keeping finite steps,
    # by the growth test (long before the values overflow)
    r = _stiff("pece")
    assert r.status == -1 and not r.success
    assert "unstable" in r.message and "t =" in r.message
    assert np.all(np.isfinite(r.y)) and r.t.size == r.y.shape[1] and r.t[-1] < 1.0
    # inside (z = 0.5), over 4000 steps (T = 1.07e-4, lam T^a = -166): relative error 6.4e-5 measured
    h = (0.5 / -STIFF_LAM) ** (1 / STIFF_A)
    r = _stiff("pece", h=h, T=4000 * h)
    assert r.status == 0
    exact = ml_ref(STIFF_LAM * r.t[-1] ** STIFF_A, STIFF_A)
    assert abs(r.y[0, -1] / exact - 1) < 1e-4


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


def test_corrector_iterations_raise_the_order_as_theory_predicts():
    # P(EC)^m E on a problem with smooth D^a y (Diethelm-Ford-Freed above, a = 0.5) has error
    # O(h^min(2, 1 + m a)) at T (Diethelm, Ford, Freed 2004): 1.5 for m = 1 (tested above), 2
    # from m = 2 on; and as m grows the iterates approach the implicit product trapezoid's
    # fixed point (pi-trap), each correction contracting the gap by about h^a L / Gamma(2 + a)
    a, exact, Ns = 0.5, 0.25, [256, 512, 1024]
    errs = {
        m: [
            fode.solve(dff_fun(a), (0, 1), [0.0], a, n_steps=N, method="pece", corrector_iterations=m).y[
                0, -1
            ]
            - exact
            for N in Ns
        ]
        for m in (2, 3)
    }
    for m in (2, 3):
        assert eoc(np.abs(errs[m]))[-1] == pytest.approx(2.0, abs=0.1), (m, eoc(np.abs(errs[m])))
    y_trap = fode.solve(dff_fun(a), (0, 1), [0.0], a, n_steps=Ns[0], method="pi-trap").y[0, -1]
    gaps = [
        abs(fode.solve(dff_fun(a), (0, 1), [0.0], a, n_steps=Ns[0], corrector_iterations=m).y[0, -1] - y_trap)
        for m in (1, 2, 3, 4)
    ]
    assert all(g1 < 0.2 * g0 for g0, g1 in zip(gaps, gaps[1:], strict=False)), gaps
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.8, n_steps=256, corrector_iterations=3)
    assert r.nfev == 1 + 4 * 256
