"""Solver-core review items: event values of any scalar shape, an exact final time, the PECE
fast path against an independent O(N^2) sum, and event location whose cost does not grow with
the history (near/far split) against exact weights and an exact event time."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
from scipy.special import gamma

import fode
from fode.solvers import weights
from fode.solvers.problem import validate_problem
from fode.solvers.schemes import base as scheme_base
from fode.solvers.schemes.base import UniformScheme
from fode.solvers.schemes.pece import PECE
from fode.solvers.schemes.pi_trap import PITrapezoid
from fode.solvers.solve import grid_times
from fode.verification.reference import mittag_leffler_mp

METHODS = ["pece", "pi-rect", "pi-trap", "flmm-trap", "flmm-bdf2"]


def decay(t, y):
    return -y


# -- event functions: any value that squeezes to one real number ---------------------------


def test_event_returning_a_one_element_array_is_located_like_a_scalar():
    def as_array(t, y):
        return y - 0.5  # shape (1,): the solve_ivp idiom

    def as_scalar(t, y):
        return y[0] - 0.5

    def as_2d(t, y):
        return np.array([[y[0] - 0.5]])

    r = fode.solve(decay, (0, 2), [1.0], 0.5, n_steps=400, events=[as_array, as_scalar, as_2d])
    assert r.status == 0
    t_arr, t_sc, t_2d = (v for v in r.t_events)
    assert t_arr.shape == (1,) and t_arr[0] == t_sc[0] == t_2d[0]
    assert 0.5 < t_arr[0] < 0.7  # E_0.5(-t^0.5) = 1/2 near t = 0.59


@pytest.mark.parametrize(
    "value, words",
    [
        (lambda y: np.array([y[0], y[0]]), "shape (2,)"),
        (lambda y: "up", "real number"),
        (lambda y: None, "real number"),
        (lambda y: 1.0 + 2.0j, "real number"),
        (lambda y: float("nan"), "NaN"),
    ],
)
def test_bad_event_values_raise_naming_the_event(value, words):
    def ok(t, y):
        return y[0] - 0.5

    def my_event(t, y):
        return value(y)

    with pytest.raises(ValueError) as info:
        fode.solve(decay, (0, 1), [1.0], 0.5, n_steps=20, events=[ok, my_event])
    msg = str(info.value)
    assert "events[1]" in msg and "my_event" in msg and words in msg


# -- the last grid point is t_span[1] exactly ---------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "t_span, grid",
    [
        ((-0.7, 0.3), {"h": 0.003}),
        ((0.1, 0.7), {"h": 0.003}),
        ((-0.7, 0.3), {"n_steps": 333}),
        ((0.1, 0.7), {"n_steps": 7}),
        ((-3.3, -1.1), {"h": 0.01}),
    ],
)
def test_final_time_is_exactly_t_end(method, t_span, grid):
    r = fode.solve(decay, t_span, [1.0], 0.6, method=method, **grid)
    assert r.status == 0
    assert r.t[-1] == t_span[1] and r.t[0] == t_span[0]
    assert np.all(np.diff(r.t) > 0)
    h = np.diff(r.t)
    assert np.max(np.abs(h - r.h)) < 1e-12 * max(1.0, abs(t_span[0]))  # still the uniform grid


def test_final_time_is_exact_with_events_watched():
    def never(t, y):
        return 5.0 - y[0]

    r = fode.solve(decay, (-0.7, 0.3), [1.0], 0.6, h=0.003, events=never)
    assert r.t[-1] == 0.3 and r.t_events[0].size == 0


# -- PECE: the fast paths against an independent O(N^2) evaluation -------------------------


def pece_direct(fun, t0, T, y0, a, N, mu=1):
    """Fractional Adams-Bashforth-Moulton (Diethelm, Ford, Freed 2002) summed directly, for one
    component of order a <= 1: the textbook weights, no fode code."""
    h = (T - t0) / N
    t = t0 + h * np.arange(N + 1)
    y = np.empty(N + 1)
    f = np.empty(N + 1)
    y[0] = y0
    f[0] = fun(t[0], np.array([y0]))[0]
    c = h**a / gamma(a + 2)
    for n in range(N):  # computes y_{n+1}
        j = np.arange(n + 1)
        b = h**a / gamma(a + 1) * ((n + 1 - j) ** a - (n - j) ** a)
        yp = y0 + b @ f[: n + 1]
        aw = np.empty(n + 1)
        aw[0] = n ** (a + 1) - (n - a) * (n + 1) ** a
        k = j[1:]
        aw[1:] = (n - k + 2) ** (a + 1) + (n - k) ** (a + 1) - 2 * (n - k + 1) ** (a + 1)
        base = y0 + c * (aw @ f[: n + 1])
        yc = base + c * fun(t[n + 1], np.array([yp]))[0]
        for _ in range(mu - 1):
            yc = base + c * fun(t[n + 1], np.array([yc]))[0]
        y[n + 1] = yc
        f[n + 1] = fun(t[n + 1], np.array([yc]))[0]
    return t, y


@pytest.mark.parametrize(
    "a, fun, mu",
    [
        (0.5, lambda t, y: -y, 1),
        (0.3, lambda t, y: -y + np.sin(3 * t), 1),
        (0.8, lambda t, y: 1 - y**2, 2),
        (1.0, lambda t, y: -2 * y, 1),
    ],
)
def test_pece_one_component_fast_path_equals_direct_sum(a, fun, mu):
    N = 300  # several blocks of 64 and groups, and FFT levels
    t, y_ref = pece_direct(fun, 0.2, 2.2, 0.7, a, N, mu)
    r = fode.solve(fun, (0.2, 2.2), [0.7], a, n_steps=N, corrector_iterations=mu)
    assert r.status == 0
    np.testing.assert_allclose(r.y[0], y_ref, rtol=0, atol=2e-14 * N)


def test_pece_fast_path_matches_the_vector_path_and_mpmath():
    # the same scalar equation run as 1 component (float fast path) and as 2 identical
    # components (the generic vector path): equal to rounding; the error at T is Garrappa's
    # FDE12 figure on this grid (1.011e-07, an independent implementation)
    a, N = 0.5, 2**12
    r1 = fode.solve(decay, (0, 1), [1.0], a, n_steps=N)
    r2 = fode.solve(decay, (0, 1), [1.0, 1.0], a, n_steps=N)
    np.testing.assert_allclose(r1.y[0], r2.y[0], rtol=0, atol=1e-14)
    with mp.workdps(30):
        exact = float(mittag_leffler_mp(-1, a, 1, 1, dps=30))
    err = abs(r1.y[0, -1] - exact)
    assert err == pytest.approx(1.011e-7, abs=0.0006e-7)


def test_pece_grid_is_unchanged_by_watched_events():
    # events make the fast path stop and re-read its history after each located root
    levels = np.linspace(0.45, 0.95, 9)
    evs = [lambda t, y, c=c: y[0] - c for c in levels]
    r0 = fode.solve(decay, (0, 3), [1.0], 0.5, n_steps=1000)
    r1 = fode.solve(decay, (0, 3), [1.0], 0.5, n_steps=1000, events=evs)
    assert all(v.size == 1 for v in r1.t_events)
    np.testing.assert_allclose(r0.y, r1.y, rtol=0, atol=1e-14)  # (folds in another order)


def test_non_finite_pece_fast_path_stops_like_the_generic_loop():
    r = fode.solve(lambda t, y: y**2, (0, 1), [1.0], 0.5, h=1e-3)
    assert r.status == -1 and "non-finite" in r.message
    assert np.all(np.isfinite(r.y)) and 0.15 < r.t[-1] < 0.2


# -- event location: near/far split ---------------------------------------------------------


def _scheme(cls, alpha, N=3000, T=3.0, **kw):
    y0 = [[1.0], [0.2]] if alpha > 1 else [1.0]
    fun = lambda t, y: -y + 0.5 * np.cos(t)  # noqa: E731
    prob = validate_problem(fun, (0.0, T), y0, alpha)
    sc = cls(prob, T / N, N, **kw)
    f0 = np.asarray(fun(0.0, prob.y0[0].copy()), dtype=float)
    sc.start(f0)
    Y = np.empty((N + 1, 1))
    Y[0] = prob.y0[0]
    times = grid_times(0.0, T, T / N, N)
    return sc, Y, times


@pytest.mark.parametrize("alpha", [0.1, 0.5, 0.9, 1.0, 1.6])
@pytest.mark.parametrize("cls", [PECE, PITrapezoid])
def test_far_part_interpolation_matches_exact_weights(cls, alpha, monkeypatch):
    sc, Y, times = _scheme(cls, alpha)
    n = 2500
    sc.advance(1, n, Y, times)
    sc.sync()
    for theta in [1e-7, 0.13, 0.5, 0.77, 0.999]:
        T = times[n - 1] + theta * sc.h
        split = sc._retake_sums(n, T)
        with monkeypatch.context() as mpatch:
            mpatch.setattr(UniformScheme, "NEAR", 10**9)  # every weight exactly (the old path)
            exact = sc._retake_sums(n, T)
        used = [0, 1, 2] if "rect" in cls.retake_kinds else [1, 2]  # pi-trap needs no rectangle sum
        for i in used:
            np.testing.assert_allclose(split[i], exact[i], rtol=0, atol=1e-13)


def test_located_events_agree_with_exact_weights_and_the_exact_time(monkeypatch):
    a = 0.5
    with mp.workdps(30):
        g = lambda t: mittag_leffler_mp(-(t**a), a, 1, 1, dps=30) - mp.mpf("0.3")  # noqa: E731
        t_exact = float(mp.findroot(g, mp.mpf("2.5")))

    def level(t, y):
        return y[0] - 0.3

    for method in ["pece", "pi-rect", "pi-trap", "flmm-trap"]:
        kw = dict(n_steps=4000, method=method, events=level)  # the root is ~ 2900 steps in
        r = fode.solve(decay, (0, 4), [1.0], a, **kw)
        with monkeypatch.context() as mpatch:
            mpatch.setattr(UniformScheme, "NEAR", 10**9)
            r_exact_weights = fode.solve(decay, (0, 4), [1.0], a, **kw)
        t_split, t_full = r.t_events[0][0], r_exact_weights.t_events[0][0]
        assert abs(t_split - t_full) < 1e-12, method
        np.testing.assert_allclose(r.y_events[0], r_exact_weights.y_events[0], rtol=0, atol=1e-13)
        # the scheme's own accuracy at h = 1e-3 (measured: pece 2.5e-5, pi-rect 7.3e-4, pi-trap
        # 7.5e-6, flmm-trap 1.6e-7)
        tol = {"pece": 5e-5, "pi-rect": 1.5e-3, "pi-trap": 1.5e-5, "flmm-trap": 5e-7}[method]
        assert abs(t_split - t_exact) < tol, method


def test_event_location_never_weights_the_whole_history(monkeypatch):
    # a root-finder evaluation must cost O(NEAR), not O(n): no product-integration weights over
    # more than the near window are computed once the history is long
    calls = []
    real = scheme_base.pi_weights_at

    def spy(nodes, T, alpha):
        calls.append(len(nodes))
        return real(nodes, T, alpha)

    monkeypatch.setattr(scheme_base, "pi_weights_at", spy)

    def level(t, y):
        return y[0] - 0.3

    r = fode.solve(decay, (0, 4), [1.0], 0.5, n_steps=4000, method="pece", events=level)
    assert r.t_events[0].size == 1
    assert max(calls, default=0) <= UniformScheme.NEAR + UniformScheme.FAR_POINTS + 1
    assert weights.pi_weights_at is real  # (the module function itself is untouched)
