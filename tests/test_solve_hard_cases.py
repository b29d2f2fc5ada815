"""Hard cases and bad input for fode.solve."""

from __future__ import annotations

import math
import tracemalloc

import mpmath as mp
import numpy as np
import pytest
from conftest import eoc, ml_ref

import fode


@pytest.mark.parametrize("a", [0.01, 0.99])
@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_extreme_fractional_orders_converge(a, method):
    # order 1 + a; at a = 0.01 PECE approaches it from above (1.17 at N = 512, 1.14 at 4096)
    errs = []
    for N in [128, 256, 512]:
        r = fode.solve(lambda t, y: -y, (0, 1), [1.0], a, n_steps=N, method=method)
        errs.append(abs(r.y[0, -1] - ml_ref(-1.0, a)))
    assert errs[-1] < 5e-5
    order = eoc(errs)[-1]
    if method == "pece" and a < 0.1:
        assert 1 + a - 0.05 < order < 1 + a + 0.3
    else:
        assert order == pytest.approx(1 + a, abs=0.1)


def test_order_one_is_plain_heun_exactly():
    # PECE with alpha = 1 is Heun's method: y_{n+1} = y_n (1 - h + h^2/2) for y' = -y
    h = 0.01
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 1.0, h=h, method="pece")
    assert r.y[0, -1] == pytest.approx((1 - h + h * h / 2) ** 100, rel=1e-13)


def test_nearly_undamped_oscillator_alpha_199_long_time():
    # D^1.99 y = -y, y(0) = 1, y'(0) = 0 over T = 50: y = E_1.99(-t^1.99)
    T = 50.0
    exact = ml_ref(-(T**1.99), 1.99, dps=40)
    errs = []
    for N in [2**13, 2**14]:
        r = fode.solve(
            lambda t, y: -y,
            (0, T),
            [[1.0], [0.0]],
            1.99,
            n_steps=N,
            method="pi-trap",
            jac=lambda t, y: np.array([[-1.0]]),
        )
        assert r.status == 0
        errs.append(abs(r.y[0, -1] - exact))
    assert errs[-1] < 1e-3
    assert eoc(errs)[-1] == pytest.approx(2.0, abs=0.15)


def blow_up_time(K: int = 400, m: int = 6, dps: int = 30) -> float:
    """Blow-up time of D^(1/2) y = y^2, y(0) = 1, independently of fode.

    y = sum_k c_k s^k with s = t^(1/2): D^(1/2) t^(k/2) = Gamma(k/2 + 1)/Gamma(k/2 + 1/2) t^((k-1)/2)
    gives c_0 = 1, c_{k+1} = Gamma(k/2 + 1)/Gamma(k/2 + 3/2) sum_{i<=k} c_i c_{k-i} (mpmath).
    All c_k > 0, so by Pringsheim's theorem the series' radius R is a singularity on the
    positive axis, where y -> infinity: t* = R^2. R from the ratios c_{k+1}/c_k = 1/R + b_1/k
    + ... (Domb-Sykes), the b's fitted through m + 1 ratios near k = K. K = 400 agrees with
    K = 3000 (t* = 0.17625265891) to 1e-9.
    """
    with mp.workdps(dps):
        half = mp.mpf(1) / 2
        g = [mp.gamma(k * half + 1) for k in range(K + 2)]
        c = [mp.mpf(1)]
        for k in range(K):
            c.append(mp.fsum(c[i] * c[k - i] for i in range(k + 1)) * g[k] / g[k + 1])
        ks = [K - 1 - 10 * j for j in range(m + 1)]
        A = mp.matrix([[mp.mpf(k) ** -p for p in range(m + 1)] for k in ks])
        x = mp.lu_solve(A, mp.matrix([c[k + 1] / c[k] for k in ks]))
        return float(1 / x[0] ** 2)


def test_finite_time_blow_up_stops_with_status_and_message_at_the_blow_up_time():
    # D^0.5 y = y^2, y(0) = 1 blows up in finite time at t* = 0.1762526589
    t_star = blow_up_time()
    assert t_star == pytest.approx(0.17625265891, abs=1e-8)
    offsets = []
    for N in (4000, 8000):
        with np.errstate(all="raise"):  # no floating-point warning may escape
            r = fode.solve(lambda t, y: y**2, (0, 2), [1.0], 0.5, n_steps=N)
        assert r.status == -1 and not r.success
        assert "non-finite" in r.message and "t =" in r.message
        assert np.all(np.isfinite(r.y)) and r.y.shape[1] == r.t.size > 100
        offsets.append(r.t[-1] - t_star)
        # the explicit method overshoots t* by a few steps: measured 6.5 h and 7.0 h
        assert 0 < offsets[-1] < 10 * r.h, (offsets[-1], r.h)
    # and the last kept time converges to t* at first order in h
    assert offsets[0] / offsets[1] == pytest.approx(2.0, abs=0.4)


def _peak_memory_ratio(N: int) -> float:
    fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=8)  # lazy imports are not the run's memory
    tracemalloc.start()
    r = fode.solve(lambda t, y: -y, (0, 100), [1.0], 0.5, n_steps=N, method="pece")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert r.status == 0
    assert abs(r.y[0, -1] - ml_ref(-10.0, 0.5)) < 1e-5
    return peak / (r.y.nbytes + r.t.nbytes)


def test_memory_stays_a_few_times_the_solution():
    # the kernels, the history and the values are a few arrays of the solution's length;
    # nothing of size N^2 or N x levels
    assert _peak_memory_ratio(2**15) < 8


@pytest.mark.slow
def test_long_run_memory_stays_a_few_times_the_solution():
    assert _peak_memory_ratio(2**18) < 8  # T = 100, N = 2^18 (measured: about 5.8)


# ------------------------------------------------------------------------- bad input ---
f = lambda t, y: -y  # noqa: E731


@pytest.mark.parametrize(
    "alpha,match",
    [
        (0.0, "alpha must be in"),
        (-0.5, "alpha must be in"),
        (2.5, "alpha must be in"),
        (math.nan, "alpha must be finite"),
        (math.inf, "alpha must be finite"),
    ],
)
def test_bad_orders(alpha, match):
    with pytest.raises(ValueError, match=match):
        fode.solve(f, (0, 1), [1.0], alpha)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(h=0.0), "h must be a positive"),
        (dict(h=-1e-3), "h must be a positive"),
        (dict(h=math.nan), "h must be a positive"),
        (dict(h=math.inf), "h must be a positive"),
        (dict(n_steps=0), "n_steps must be an integer >= 1"),
        (dict(n_steps=2.5), "n_steps must be an integer"),
        (dict(h=0.1, n_steps=10), "either h or n_steps"),
    ],
)
def test_bad_steps(kw, match):
    with pytest.raises(ValueError, match=match):
        fode.solve(f, (0, 1), [1.0], 0.5, **kw)


@pytest.mark.parametrize("span", [(1, 0), (0, 0), (0, math.nan), (0, math.inf), (0,), "ab"])
def test_bad_t_span(span):
    with pytest.raises(ValueError, match="t_span"):
        fode.solve(f, span, [1.0], 0.5)


def test_bad_y0():
    with pytest.raises(ValueError, match="y0 must be finite"):
        fode.solve(f, (0, 1), [math.nan], 0.5)
    with pytest.raises(ValueError, match=r"y'\(t0\)"):
        fode.solve(f, (0, 1), [1.0], 1.5)  # order above 1 without the initial slope
    with pytest.raises(ValueError, match="one order per component"):
        fode.solve(f, (0, 1), [1.0, 2.0], [0.5, 0.6, 0.7])


def test_fun_with_wrong_shape():
    with pytest.raises(ValueError, match=r"fun\(t, y\) must return an array of shape \(2,\)"):
        fode.solve(lambda t, y: np.zeros(3), (0, 1), [1.0, 1.0], 0.5)


def _decorated(fun, calls):
    """``fun`` behind a user's own ``functools.wraps`` decorator that counts its calls."""
    import functools

    @functools.wraps(fun)
    def counted(t, y):
        calls.append(t)
        return fun(t, y)

    return counted


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
@pytest.mark.parametrize("grid", [{"rtol": 1e-6}, {"n_steps": 64}])
def test_a_decorated_fun_is_called_not_unwrapped(method, grid):
    """A user's ``functools.wraps`` decorator sets ``__wrapped__``: the solver must call the
    decorated function (its value checks unwrap only their own mark, ``problem.CHECKED_FUN``)."""
    calls: list[float] = []
    fun = _decorated(lambda t, y: -y, calls)
    r = fode.solve(fun, (0, 1), [1.0], 0.5, method=method, **grid)
    assert r.success and len(calls) >= r.nfev > 0


def test_a_decorated_fun_is_checked_by_the_adaptive_engine():
    """``solve_adaptive`` on a problem whose ``fun`` is not yet checked calls the user's decorated
    function (not the one behind its ``__wrapped__``) and checks its values."""
    from fode.solvers.adaptive import solve_adaptive
    from fode.solvers.problem import validate_problem

    calls: list[float] = []
    good = _decorated(lambda t, y: -y, calls)
    r = solve_adaptive(validate_problem(good, (0, 1), [1.0], 0.5), "pece", rtol=1e-6)
    assert r.success and len(calls) >= r.nfev > 0  # (the decorator ran at every evaluation)
    bad = _decorated(lambda t, y: np.zeros(2) if t > 0.5 else -y, calls)
    prob = validate_problem(bad, (0, 1), [1.0], 0.5)
    with pytest.raises(ValueError, match=r"fun\(t, y\) must return an array of shape \(1,\)"):
        solve_adaptive(prob, "pece", rtol=1e-6)


def test_unknown_method_and_options():
    with pytest.raises(ValueError, match="method must be one of"):
        fode.solve(f, (0, 1), [1.0], 0.5, method="rk4")
    with pytest.raises(ValueError, match="unknown option"):
        fode.solve(f, (0, 1), [1.0], 0.5, method="pece", jac=None)
    with pytest.raises(ValueError, match="corrector_iterations"):
        fode.solve(f, (0, 1), [1.0], 0.5, method="pece", corrector_iterations=0)
    with pytest.raises(ValueError, match="newton_tol"):
        fode.solve(f, (0, 1), [1.0], 0.5, method="pi-trap", newton_tol=0.5)


# ------------------------------------------------------- regressions found in review ---
@pytest.mark.parametrize("method", ["flmm-trap", "flmm-bdf2"])
@pytest.mark.parametrize("N", [1, 2, 3])
def test_flmm_with_fewer_steps_than_starting_exponents(method, N):
    # D^0.3 y = 1: y(1) = 1/Gamma(1.3); the starting set {0, .3, .6, .9} must shrink to N + 1
    from scipy.special import gamma

    r = fode.solve(lambda t, y: np.ones(1), (0, 1), [0.0], 0.3, n_steps=N, method=method)
    assert r.y[0, -1] == pytest.approx(1 / gamma(1.3), rel=1e-12)


@pytest.mark.parametrize("S", [1e-6, 1e-12])
def test_implicit_methods_are_scale_invariant(S):
    # D^0.6 y = -y^2 / S, y(0) = S is S times D^0.6 u = -u^2, u(0) = 1
    ref = fode.solve(lambda t, y: -(y**2), (0, 1), [1.0], 0.6, n_steps=200, method="pi-trap")
    r = fode.solve(lambda t, y: -(y**2) / S, (0, 1), [S], 0.6, n_steps=200, method="pi-trap")
    assert np.max(np.abs(r.y[0] / S - ref.y[0])) < 1e-12


def test_flmm_leaves_the_users_mpmath_precision_alone():
    import mpmath

    with mpmath.workdps(80):
        fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.3, n_steps=16, method="flmm-trap")
        assert mpmath.mp.dps == 80


def test_huge_but_finite_values_are_not_a_failure():
    r = fode.solve(lambda t, y: np.zeros(2), (0, 1), [1e308, 1e308], 0.5, n_steps=4)
    assert r.status == 0 and r.t.size == 5
