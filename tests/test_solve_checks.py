"""fode.solve refuses what would be silent nonsense (issue 20): a value of fun of the wrong
shape, complex or None at any evaluation on any path, and an explicit scheme run past its
stability limit (stopped by the growth test long before overflow). References: mpmath."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import ml_negative_quad, ml_ref

import fode

UNIFORM = ["pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2"]


def _late(bad, t_bad=0.5):
    """-y until t_bad, then the value bad(y)."""
    return lambda t, y: -y if t < t_bad else bad(y)


def _runs(fun, y0):
    """fode.solve on every path: each uniform method, and adaptive pece / pi-trap / pi-rect."""
    for m in UNIFORM:
        yield m, lambda m=m: fode.solve(fun, (0, 1), y0, 0.5, method=m, n_steps=40)
    for m, rtol in (("pece", 1e-6), ("pi-trap", 1e-6), ("pi-rect", 1e-3)):  # (first order: coarse)
        yield f"adaptive {m}", lambda m=m, rtol=rtol: fode.solve(fun, (0, 1), y0, 0.5, method=m, rtol=rtol)


@pytest.mark.parametrize("y0", [[1.0], [1.0, 2.0]])
def test_a_wrong_shape_mid_run_is_an_error_on_every_path(y0):
    # one component returning two values (pece's one-component path used to read the first),
    # two components returning one (which numpy broadcasts)
    n = len(y0)
    fun = _late(lambda y: np.ones(3 - n))
    for _, run in _runs(fun, y0):
        with pytest.raises(ValueError, match=rf"shape \({n},\), got shape \({3 - n},\) at t = 0\.5"):
            run()


def test_a_complex_value_is_refused_not_cut_to_its_real_part():
    fun = _late(lambda y: -y + 0.5j)
    for _, run in _runs(fun, [1.0]):
        with pytest.raises(ValueError, match="complex"):
            run()


def test_none_is_refused_with_a_message_saying_fun_returned_none():
    def forgot_return(t, y):
        -y  # noqa: B018

    for _, run in _runs(forgot_return, [1.0]):
        with pytest.raises(ValueError, match="returned None at t = 0"):
            run()
    for _, run in _runs(_late(lambda y: None), [1.0]):
        with pytest.raises(ValueError, match="returned None at t = 0.5"):
            run()


def test_scalar_int_and_list_values_are_still_accepted():
    # a float for one component, integer arrays, lists: converted, not refused
    for fun in (lambda t, y: -float(y[0]), lambda t, y: [-y[0]], lambda t, y: np.zeros(1, dtype=int)):
        r = fode.solve(fun, (0, 1), [1.0], 0.5, n_steps=20)
        assert r.status == 0


# ----------------------------------------------------------------------- growth test ---
@pytest.mark.parametrize("method", ["pece", "pi-rect"])
@pytest.mark.parametrize("y0", [[1.0], [1.0, -2.0]])
def test_explicit_run_past_its_stability_limit_stops_long_before_overflow(method, y0):
    # h^a |lam| = 0.04^0.8 * 500 = 38: far outside the stability interval (pece grew to 4e147
    # with status 0). The exact solution E_a(-500 t^a) y0 stays within |y0|
    r = fode.solve(lambda t, y: -500 * y, (0, 2), y0, 0.8, method=method, n_steps=50)
    assert r.status == -1 and not r.success
    assert "unstable" in r.message and "pi-trap" in r.message and "t =" in r.message
    assert r.t.size == r.y.shape[1] >= 1 and r.t[-1] < 0.2
    assert np.all(np.abs(r.y) <= np.abs(np.asarray(y0))[:, None])  # only the good rows are kept


def test_explicit_run_inside_its_stability_limit_is_not_stopped():
    # z = h^a |lam| = 0.5 (stable); the result agrees with the mpmath E_0.8(-500 t^0.8)
    h = (0.5 / 500) ** (1 / 0.8)
    r = fode.solve(lambda t, y: -500 * y, (0, 400 * h), [1.0], 0.8, method="pece", n_steps=400)
    assert r.status == 0
    assert r.y[0, -1] == pytest.approx(ml_ref(-500 * r.t[-1] ** 0.8, 0.8), rel=1e-3)


@pytest.mark.parametrize("method", ["pece", "pi-rect"])
@pytest.mark.parametrize("N", [10, 200])
def test_a_genuinely_growing_solution_is_not_stopped(method, N):
    # D^0.5 y = y grows like exp(t): y(5) = E_0.5(sqrt 5) = 299.1 (mpmath); the coarse grid
    # (N = 10, h^a = 0.71) is inaccurate, but its growth is the solution's, not the scheme's
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fode.solvers.solve.AccuracyWarning)  # (N = 10 is coarse)
        r = fode.solve(lambda t, y: y, (0, 5), [1.0], 0.5, method=method, n_steps=N)
    assert r.status == 0 and r.t[-1] == 5.0
    if N == 200:
        assert r.y[0, -1] == pytest.approx(ml_ref(5**0.5, 0.5), rel=0.15)


@pytest.mark.parametrize("method", ["pece", "pi-rect"])
def test_blow_up_keeps_its_non_finite_status_and_message(method):
    # D^0.5 y = y^2 blows up at t* = 0.17625 (test_solve_hard_cases.py): the growth of the last
    # steps is the solution's (fun's rate 2 y along it explains the doubling)
    r = fode.solve(lambda t, y: y**2, (0, 2), [1.0], 0.5, method=method, n_steps=4000)
    assert r.status == -1 and "non-finite" in r.message and "blow-up" in r.message
    assert 0.17625 < r.t[-1] < 0.17625 + 20 * r.h


# ----------------------------------------------------------------------- small orders ---
def test_reference_quadrature_matches_a_closed_form():
    # E_a(-x) -> 1/(1 + x) as a -> 0 (the series sum_k (-x)^k for x < 1), within O(a)
    assert ml_negative_quad(0.5, 1e-8) == pytest.approx(2 / 3, abs=1e-7)
    assert ml_negative_quad(2.0, 1e-8) == pytest.approx(1 / 3, abs=1e-7)


@pytest.mark.parametrize("method", ["pece", "pi-rect"])
def test_explicit_scheme_at_a_tiny_order_warns_that_it_is_not_accurate(method):
    # alpha = 1e-4, 200 steps: y(1) was 0.898 (pece) / 0.951 (pi-rect) against E_1e-4(-1) =
    # 0.49999 with status 0 and no word
    exact = ml_negative_quad(1.0, 1e-4)
    with pytest.warns(fode.solvers.solve.AccuracyWarning, match="not accurate on this grid"):
        r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 1e-4, method=method, n_steps=200)
    assert abs(r.y[0, -1] - exact) > 0.3  # the inaccuracy that the warning reports
    assert "not accurate" in r.message and "pi-trap" in r.message


@pytest.mark.parametrize("method", ["pi-trap", "flmm-trap"])
def test_implicit_schemes_are_accurate_at_a_tiny_order_without_warning(method, recwarn):
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 1e-4, method=method, n_steps=200)
    assert r.status == 0 and abs(r.y[0, -1] - ml_negative_quad(1.0, 1e-4)) < 1e-6
    assert not [w for w in recwarn if issubclass(w.category, fode.solvers.solve.AccuracyWarning)]


@pytest.mark.parametrize("a,N", [(1e-3, 4096), (0.05, 1024), (0.1, 200)])
def test_no_warning_where_the_explicit_result_is_accurate(a, N, recwarn):
    # the first step's error is damped below 1e-3 over the grid: the result is within 1e-4
    for method in ("pece", "pi-rect"):
        r = fode.solve(lambda t, y: -y, (0, 1), [1.0], a, method=method, n_steps=N)
        assert r.status == 0 and abs(r.y[0, -1] - ml_negative_quad(1.0, a)) < 1e-4
    assert not [w for w in recwarn if issubclass(w.category, fode.solvers.solve.AccuracyWarning)]
