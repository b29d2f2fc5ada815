"""Adaptive ``fode.solve`` (no h/n_steps): tolerances, controller, events, t_eval, bad input.

Exact values come from the catalogue's mpmath closed forms (``fode.verification.exact``) or
from scipy's solve_ivp for order 1; none from fode's own float64 code.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
import scipy.integrate

import fode
from fode.solvers.adaptive import _Engine, _Reduced, solve_adaptive
from fode.solvers.problem import validate_problem
from fode.verification import exact as ex


def decay(t, y):
    return -y


def max_err(problem, res):
    return float(np.max(np.abs(res.y - problem.exact(res.t))))


# ------------------------------------------------------------------------- bad input ---
@pytest.mark.parametrize(
    "kw, word",
    [
        (dict(rtol=-1e-6), "rtol"),
        (dict(rtol=math.nan), "rtol"),
        (dict(rtol="x"), "rtol"),
        (dict(atol=-1.0), "atol"),
        (dict(atol=[math.nan]), "atol"),
        (dict(atol=[1e-6, 1e-6, 1e-6]), "atol"),
        (dict(rtol=0.0, atol=0.0), "both be zero"),
        (dict(rtol=1e-6, h=0.01), "h or n_steps"),
        (dict(atol=1e-6, n_steps=100), "rtol/atol"),
        (dict(method="flmm-trap", rtol=1e-6), "convolution quadratures"),
        (dict(method="flmm-bdf2", atol=1e-6), "uniform grids"),
        (dict(t_eval=[0.5, 1.5]), "t_eval"),
        (dict(t_eval=[-0.1, 0.5]), "t_eval"),
        (dict(t_eval=[0.5, 0.2]), "t_eval must be sorted"),
        (dict(t_eval=[[0.5]]), "t_eval"),
        (dict(first_step=-1.0), "first_step"),
        (dict(first_step=2.0), "first_step"),
        (dict(max_step=0.0), "max_step"),
        (dict(max_step=math.nan), "max_step"),
        (dict(h=0.1, t_eval=[0.5]), "t_eval"),
    ],
)
def test_bad_input_names_the_parameter(kw, word):
    with pytest.raises(ValueError, match=word):
        fode.solve(decay, (0, 1), [1.0, 2.0], 0.5, **kw)


def test_flmm_without_step_keeps_the_uniform_default():
    r = fode.solve(decay, (0, 1), [1.0], 0.5, method="flmm-trap")
    assert r.nsteps == 1000 and r.nrejected == 0


# --------------------------------------------------------------------------- defaults ---
def test_default_is_adaptive_and_lands_on_t_end():
    p = ex.relaxation(0.5)
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, atol=1e-6)
    assert r.status == 0 and r.t[-1] == 1.0 and r.t[0] == 0.0
    assert r.h is None  # no uniform step (issue 17: was NaN)
    h = np.diff(r.t)
    assert h.max() / h.min() > 100  # a graded start, not a uniform grid
    assert max_err(p, r) < 1e-5  # default rtol = 1e-6
    assert r.nsteps < 2000


@pytest.mark.slow
# ------------------------------------------------------------------ proportionality ---
@pytest.mark.parametrize("method", ["pece", "pi-trap"])
@pytest.mark.parametrize(
    "make",
    [
        lambda: ex.relaxation(0.3),
        lambda: ex.relaxation(0.8),
        lambda: ex.multi_order_system(0.6),
        lambda: ex.relaxation(1.5),
    ],
)
def test_tolerance_proportionality(make, method):
    p = make()
    tols = [1e-3, 1e-4, 1e-5, 1e-6]
    errs = []
    for tol in tols:
        r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method=method)
        assert r.status == 0
        errs.append(max_err(p, r))
    slope = np.polyfit(np.log10(tols), np.log10(errs), 1)[0]
    assert 0.7 <= slope <= 1.3, (errs, slope)
    # achieved error within [0.1, 3] x tol (measured 0.21 - 1.9); the estimate constant itself is
    # pinned by tests/test_adaptive_proportionality.py
    assert all(0.1 * t < e < 3 * t for e, t in zip(errs, tols, strict=False)), errs


def test_proportionality_quick():
    p = ex.relaxation(0.5)
    tols = [1e-3, 1e-4, 1e-5]
    errs = [max_err(p, fode.solve(p.fun, p.t_span, p.y0, 0.5, rtol=t, atol=t)) for t in tols]
    slope = np.polyfit(np.log10(tols), np.log10(errs), 1)[0]
    assert 0.7 <= slope <= 1.3 and all(0.1 * t < e < 3 * t for e, t in zip(errs, tols, strict=False)), errs


def test_pi_rect_adaptive_converges():
    p = ex.relaxation(0.5)
    errs = [
        max_err(p, fode.solve(p.fun, p.t_span, p.y0, 0.5, rtol=tol, atol=tol, method="pi-rect"))
        for tol in (1e-2, 1e-3, 1e-4)
    ]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-3


def test_per_component_atol():
    p = ex.multi_order_system(0.6)
    loose = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=0.0, atol=[1e-3, 1e-3])
    tight = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=0.0, atol=[1e-3, 1e-7])
    e_loose = np.max(np.abs(loose.y - p.exact(loose.t)), axis=1)
    e_tight = np.max(np.abs(tight.y - p.exact(tight.t)), axis=1)
    assert e_tight[1] < 1e-6 < e_loose[1]
    assert tight.nsteps > loose.nsteps


@pytest.mark.slow
def test_soe_history_matches_direct_sums():
    p = ex.forced_ml(0.7)
    prob = validate_problem(p.fun, p.t_span, p.y0, p.alpha)
    a = solve_adaptive(prob, "pece", rtol=1e-8, atol=1e-8, history="soe")
    b = solve_adaptive(prob, "pece", rtol=1e-8, atol=1e-8, history="direct")
    assert a.nsteps == b.nsteps
    assert np.max(np.abs(a.y - b.y)) < 1e-10


# -------------------------------------------------------------- the error estimate ---
@pytest.mark.parametrize("method", ["pece", "pi-trap"])
@pytest.mark.parametrize("a", [0.3, 0.7])
def test_first_step_estimate_follows_the_h_2a_law(method, a):
    """On the t^a start both the first step's error and its estimate scale like h^(2a), and the
    estimate overstates the error by the derived factor for f ~ t^a (rectangle against trapezoid:
    ``G(a+1)/G(2a+1)`` against ``G(a+1)/G(2a+1) - 1/G(a+2)``), within a factor 1.5."""
    p = ex.relaxation(a)
    prob = validate_problem(p.fun, p.t_span, p.y0, p.alpha)
    sys_ = _Reduced(prob, None)
    errs, ests = [], []
    for h in (1e-6, 1e-7, 1e-8):
        eng = _Engine(sys_, method, sys_.fun(0.0, sys_.z0), rtol=1e-14, atol=1e-14)
        eng.set_start(0.0)
        st = eng.attempt(h)
        errs.append(abs(st.y[0] - float(p.exact(np.array([h]))[0, 0])))
        ests.append(abs(float(np.ravel(st.est)[0])))
    g = math.gamma
    derived = (g(a + 1) / g(2 * a + 1)) / (g(a + 1) / g(2 * a + 1) - 1 / g(a + 2))
    for e, est in zip(errs, ests, strict=False):
        assert derived / 1.5 <= est / e <= 1.5 * derived
    for seq in (errs, ests):
        slope = math.log10(seq[0] / seq[2]) / 2
        assert abs(slope - 2 * a) < 0.05


@pytest.mark.slow
# ------------------------------------------------------------------------ long run ---
def test_long_relaxation_beats_uniform_pece():
    p = ex.relaxation(0.3, T=10.0)
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=1e-6)
    assert r.status == 0 and r.nsteps <= 2000
    assert max_err(p, r) < 1e-5


@pytest.mark.slow
# ---------------------------------------------------------------------- hard cases ---
def test_stiff_pi_trap_bounded_steps():
    # steps set by accuracy, not by the stiff mode (adaptive.py, "Stiff modes"); the bound is
    # issue 17's target (5000 steps; the filter on the unweighted defect took 57,462)
    p = ex.relaxation(0.7, lam=-1e5)
    r = fode.solve(p.fun, p.t_span, p.y0, 0.7, rtol=1e-6, atol=1e-9, method="pi-trap", jac=p.jac)
    assert r.status == 0 and r.nsteps < 5000
    idx = np.linspace(0, r.t.size - 1, 60).astype(int)
    Y = p.exact(r.t[idx])
    assert np.max(np.abs(r.y[:, idx] - Y) / (1e-9 + 1e-6 * np.abs(Y))) < 10


@pytest.mark.slow
def test_stiff_pi_trap_holds_the_stiff_level():
    # issue 17's stiff target (rtol 1e-6, atol 1e-12: <= 5000 steps, error <= 10 tol; 6080 steps
    # at the accumulation-factor gain). In the stiff tail the error is local and held at
    # _STIFF_LEVEL = 1.5 tolerances (adaptive.py, "Stiff modes"): neither far above nor
    # over-resolved. Reference: the Mittag-Leffler solution (mpmath)
    p = ex.relaxation(0.7, lam=-1e5)
    r = fode.solve(p.fun, p.t_span, p.y0, 0.7, rtol=1e-6, atol=1e-12, method="pi-trap", jac=p.jac)
    assert r.status == 0 and r.nsteps <= 5000
    idx = np.unique(np.geomspace(1, r.t.size - 1, 80).astype(int))
    Y = p.exact(r.t[idx])
    ratio = (np.abs(r.y[:, idx] - Y) / (1e-12 + 1e-6 * np.abs(Y)))[0]
    assert ratio.max() <= 10
    tail = ratio[r.t[idx] > 1e-4]  # |lam| t^a > 1e2: the stiff regime
    assert 0.75 <= tail.max() <= 3.0, tail.max()


@pytest.mark.slow
def test_blow_up_stops_near_the_blow_up_time():
    # t* = 0.17625265891 from the mpmath series (test_solve_hard_cases.py::blow_up_time); the
    # run stops just before it, with a gap of first order in the tolerance (measured 2.6e-5
    # at 1e-4, 2.6e-6 at 1e-5) and in a bounded number of steps (the capped error-per-unit-step
    # weight: 9964 and 25610 steps)
    def f(t, y):
        return y**2

    t_star = 0.17625265891
    gaps = []
    for tol in (1e-4, 1e-5):
        r = fode.solve(f, (0, 3), [1.0], 0.5, rtol=tol, atol=tol)
        assert r.status == -1 and "t = " in r.message
        assert np.all(np.isfinite(r.y)) and r.y[0, -1] > 1e5
        assert r.nsteps < 100_000
        gaps.append(t_star - r.t[-1])
        assert 0 < gaps[-1] < tol
    assert 5 < gaps[0] / gaps[1] < 20


@pytest.mark.slow
def test_order_one_agrees_with_solve_ivp():
    def osc(t, y):
        return np.array([y[1], -y[0] - 0.1 * y[1] + np.sin(3 * t)])

    ref = scipy.integrate.solve_ivp(
        osc, (0, 10), [1.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True
    )
    # rtol = 1e-7: the trapezoid rule is of order 2, so rtol = 1e-9 took ~2e5 steps (4 minutes)
    for method in ("pece", "pi-trap"):
        r = fode.solve(osc, (0, 10), [1.0, 0.0], 1.0, rtol=1e-7, atol=1e-7, method=method)
        assert r.status == 0
        assert np.max(np.abs(r.y - ref.sol(r.t))) < 1e-5


@pytest.mark.slow
def test_order_two_against_cosine():
    r = fode.solve(decay, (0, 5), [[1.0], [0.0]], 2.0, rtol=1e-8, atol=1e-8)
    assert np.max(np.abs(r.y[0] - np.cos(r.t))) < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("a, tol", [(0.01, 1e-4), (0.99, 1e-6)])
def test_extreme_orders(a, tol):
    p = ex.relaxation(a)
    r = fode.solve(p.fun, p.t_span, p.y0, a, rtol=tol, atol=tol, method="pi-trap", jac=p.jac)
    assert r.status == 0
    assert max_err(p, r) < 10 * tol


def _exact_jump(t, a=0.6):
    from fode.verification.reference import mittag_leffler_mp

    v = mittag_leffler_mp(-(mp.mpf(t) ** a), a, 1, 1, dps=25)
    if t > 0.5:
        s = mp.mpf(t) - mp.mpf("0.5")
        v += s**a * mittag_leffler_mp(-(s**a), a, 1 + a, 1, dps=25)
    return float(v)


@pytest.mark.slow
def test_jump_in_forcing_rejects_then_recovers():
    def f(t, y):
        return -y + (1.0 if t >= 0.5 else 0.0)

    r = fode.solve(f, (0, 2), [1.0], 0.6, rtol=1e-6, atol=1e-6)
    assert r.status == 0 and r.nrejected > 0
    h = np.diff(r.t)
    k = int(np.searchsorted(r.t, 0.5))
    # the jump is resolved by short steps (against the step at t = 0.45, before the approach: a
    # controller that does not know where the jump is approaches it over several shrinking steps)
    assert h[k - 3 : k + 2].min() < 1e-3 * h[int(np.searchsorted(r.t, 0.45))]
    assert h[-1] > 100 * h[k - 3 : k + 2].min()  # and the steps grow again afterwards
    for i in list(range(k - 3, k + 4)) + [r.t.size - 1]:
        assert abs(r.y[0, i] - _exact_jump(r.t[i])) < 1e-5


# ---------------------------------------------------------------- events, t_eval ---
def test_event_at_t0_and_two_events_in_one_step():
    def g0(t, y):
        return t - 0.0

    def g1(t, y):
        return t - 0.6000

    def g2(t, y):
        return t - 0.6001

    r = fode.solve(decay, (0, 1), [1.0], 0.5, rtol=1e-3, max_step=0.5, events=[g0, g1, g2])
    assert list(r.t_events[0]) == [0.0]
    steps_containing = [int(np.searchsorted(r.t, v)) for v in (0.6000, 0.6001)]
    assert steps_containing[0] == steps_containing[1]  # both roots lie in one step
    assert abs(r.t_events[1][0] - 0.6) < 1e-12 and abs(r.t_events[2][0] - 0.6001) < 1e-12


def test_state_event_located_on_the_retaken_step():
    p = ex.relaxation(0.5)
    target = mp.findroot(lambda t: p.exact_point(t)[0] - mp.mpf("0.5"), 0.5)

    def g(t, y):
        return y[0] - 0.5

    g.terminal = True
    r = fode.solve(p.fun, p.t_span, p.y0, 0.5, rtol=1e-6, atol=1e-6, events=g)
    assert r.status == 1 and r.t[-1] == r.t_events[0][0]
    assert abs(r.t_events[0][0] - float(target)) < 1e-4
    assert abs(r.y_events[0][0, 0] - 0.5) < 1e-12


def test_t_eval_is_landed_on():
    p = ex.relaxation(0.5)
    te = np.array([0.0, 0.1, 0.25, 0.7, 1.0])
    r = fode.solve(p.fun, p.t_span, p.y0, 0.5, rtol=1e-5, atol=1e-5, t_eval=te)
    assert np.array_equal(r.t, te)
    assert np.max(np.abs(r.y - p.exact(te))) < 1e-4
    # the same run without t_eval does not pass through 0.25: the steps moved to land there
    free = fode.solve(p.fun, p.t_span, p.y0, 0.5, rtol=1e-5, atol=1e-5)
    assert 0.25 not in free.t


def test_nonfinite_rhs_at_start_stops():
    r = fode.solve(lambda t, y: y / 0.0 * 0.0, (0, 1), [1.0], 0.5)
    assert r.status == -1 and r.nsteps == 0


def test_order_0p01_starts_on_a_1e_300_step_and_meets_the_tolerance():
    # y = E_0.01(-t^0.01) changes by 1e-3 already at t = 1e-300: the first step sits at the
    # smallest representable scale, and the next estimate's divided difference must not
    # overflow there (it did: status -1 at t = 4e-300)
    from fode.verification import exact as ex

    p = ex.relaxation(0.01)
    r = fode.solve(p.fun, p.t_span, p.y0, 0.01, rtol=1e-5, atol=1e-5, method="pi-trap", jac=p.jac)
    assert r.status == 0, r.message
    assert r.t[1] < 1e-290
    idx = np.unique(np.r_[0:20, 0 : r.t.size : 16, r.t.size - 1])  # the start, then every 16th
    assert np.max(np.abs(r.y[0, idx] - p.exact(r.t[idx])[0])) < 1e-5


def test_forcing_with_a_jump_is_stepped_over_and_recovers():
    # D^0.6 y = -y + H(t - 0.5), y(0) = 1: y = E_a(-t^a) + s^a E_{a,a+1}(-s^a), s = t - 0.5.
    # At the jump the weighted estimate Delta f h^a ((T-t0)/h)^a does not fall with h: the
    # step must be recognised as non-smooth and controlled per step (it stopped at t = 0.5)
    from fode.verification.reference import mittag_leffler_mp

    a = 0.6

    def exact(t):
        with mp.workdps(30):
            v = mittag_leffler_mp(-(mp.mpf(t) ** a), a, 1, 1, dps=30)
            if t > 0.5:
                s = mp.mpf(t) - mp.mpf("0.5")
                v += s**a * mittag_leffler_mp(-(s**a), a, a + 1, 1, dps=30)
            return float(v)

    r = fode.solve(lambda t, y: -y + (1.0 if t >= 0.5 else 0.0), (0, 2), [1.0], a, rtol=1e-7, atol=1e-7)
    assert r.status == 0, r.message
    assert r.nrejected > 0
    k = int(np.searchsorted(r.t, 0.5))
    h = np.diff(r.t)
    assert h[k - 3 : k + 3].min() < 1e-9 < h[min(k + 40, h.size - 1)]  # small at the jump, then grows
    idx = np.unique(np.r_[np.linspace(0, r.t.size - 1, 40).astype(int), k - 5 : k + 20])
    err = max(abs(r.y[0, i] - exact(r.t[i])) for i in idx)
    assert err < 1e-6, err


# ------------------------------------------------------------------- start-up layer ---
def test_start_layer_of_order_one_point_five_stays_within_the_tolerance():
    """``D^1.5 y = -2 y``, ``y(0) = 1``, ``y'(0) = 0`` on [0, 0.5] (exact: E_1.5(-2 t^1.5), mpmath):
    the order-1 part of the reduction sums its local errors; with the elapsed time of its weight
    bounded below by the start-layer law (adaptive.py, "Controller") the max error over the grid
    stays below rtol (it was 1.7 rtol with the unfloored weight, whose sum grows like ln(T / h_1))."""
    p = ex.relaxation(1.5, lam=-2.0, T=0.5)
    tol = 1e-6
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pece")
    assert r.status == 0
    idx = np.unique(np.r_[np.arange(min(150, r.t.size)), np.linspace(0, r.t.size - 1, 150).astype(int)])
    err = float(np.max(np.abs(r.y[:, idx] - p.exact(r.t[idx]))))
    assert 0.2 * tol < err <= tol


@pytest.mark.parametrize(
    ("a", "lam", "T", "bound"),
    # measured N sqrt(err): 0.105, 0.128 and 0.195 (182, 153 and 247 steps at 0.33, 0.70 and
    # 0.63 tol); with y the trapezoid on v (f267493) 0.40, 0.40 and 0.40 (558, 460 and 401 steps),
    # with its older floored weight max(T - t0, span / 4) / h 0.62 and 0.47
    [(1.2, -1.0, 1.0, 0.2), (1.5, -2.0, 0.5, 0.2), (1.8, -1.0, 1.0, 0.3)],
)
def test_order_above_one_spends_its_steps_at_equal_local_error(a, lam, T, bound):
    """``D^a y = lam y``, ``y(0) = 1``, ``y'(0) = 0`` (exact: E_a(lam t^a), mpmath) at rtol 1e-6:
    the half ``y`` is the product trapezoid of order ``a`` on ``v``'s own representation
    (adaptive.py, "Orders"), whose carried local errors add up under the weight of "Controller";
    the steps for a given sum are fewest when every step's share is the same. The work at equal
    error, ``N sqrt(max error)`` (``N ~ err^(-1/2)`` for a second-order rule), stays below a
    bound that the trapezoid rule on ``v``'s node values (local error ``~ h^3 t^(b-2)`` on the
    start) exceeded by 2x and more, under either of its weights."""
    p = ex.relaxation(a, lam=lam, T=T)
    tol = 1e-6
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pece")
    assert r.status == 0
    idx = np.unique(np.r_[np.arange(min(400, r.t.size)), np.linspace(0, r.t.size - 1, 400).astype(int)])
    err = float(np.max(np.abs(r.y[:, idx] - p.exact(r.t[idx]))))
    assert err <= tol and r.nsteps * math.sqrt(err) < bound, (r.nsteps, err / tol)


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_order_one_point_five_takes_fewer_steps_than_uniform_pece(method):
    """The catalogue's ``D^1.5 y = -y``, ``y(0) = 1``, ``y'(0) = 0`` on [0, 1] (exact:
    E_1.5(-t^1.5), mpmath) at rtol = atol = 1e-6: within the tolerance in fewer steps than
    uniform ``pece`` needs for that error (N = 256 for 6.9e-7: the direct product trapezoid of
    order 1.5, error ~ 0.045 / N^2). The adaptive half ``y`` is that same rule on its own mesh
    (adaptive.py, "Orders"; 192 steps, 5.3e-7, measured); as the trapezoid on ``v`` it took 570
    (pece) and 576 (pi-trap) steps."""
    p = ex.relaxation(1.5)
    tol = 1e-6
    kw = {"jac": p.jac} if method == "pi-trap" else {}
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method=method, **kw)
    assert r.status == 0
    err = _sampled_error(p, r, first=150, spread=150)
    assert err <= tol and r.nsteps < 256, (r.nsteps, err / tol)


def test_order_one_point_five_pi_rect_meets_the_tolerance():
    """``D^1.5 y = -y`` (catalogue, exact E_1.5(-t^1.5), mpmath) with ``pi-rect`` at rtol 1e-3:
    the half's budget takes the rectangle rule's carried error and its controller's settle level
    (adaptive.py, "Controller"; 277 steps at 0.81 tol measured, 2.0 tol with ``pece``'s; the
    trapezoid on ``v`` took 423 steps for 1.27 tol)."""
    p = ex.relaxation(1.5)
    tol = 1e-3
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pi-rect")
    assert r.status == 0
    err = _sampled_error(p, r, first=150, spread=150)
    assert 0.3 * tol < err <= tol and r.nsteps < 423, (r.nsteps, err / tol)


@pytest.mark.parametrize(
    ("a", "y0", "jump", "options"),
    [
        (1.5, [[1.0], [0.0]], False, {}),
        (1.7, [[0.2], [1.0]], False, {"t_eval": [0.25, 0.5, 1.0]}),
        (1.3, [[1.0], [-0.5]], False, {"corrector_iterations": 1}),
        (1.5, [[0.0], [0.0]], True, {}),
        (1.5, [[1.0], [0.0]], False, {"atol": 0.0}),
    ],
)
def test_lone_half_float_path_gives_the_small_system_run(monkeypatch, a, y0, jump, options):
    """One user component of an order in (1, 2) (a lone half, its ``v`` not stepped) takes its
    usual steps on its own float path (``_Engine._attempt_lone_half``): the same run, bit for
    bit, as the small-system path it specializes (``_attempt_small``, switched on here by
    leaving ``_m_lone`` unset), on ``D^a y = -y + cos 3t`` with and without a ``v0``, ``t_eval``
    landings, one corrector pass, a forcing that jumps at ``t = 0.3`` (the steps across it
    unweighted; the accuracy of these runs is the catalogue tests' above) and ``atol = 0`` with
    ``v0 = 0`` (``v``'s tolerance scale 0, which its commit, :meth:`_Engine._commit_lists`, does
    not ask: every step stays on the float path)."""

    def fun(t, y):
        return -y + ((1.0 if t < 0.3 else -2.0) if jump else np.cos(3.0 * t))

    calls = {"lone": 0}
    lone = _Engine._lone_step  # (the step of _attempt_lone_half and of its quiet steps, _quiet_lone)

    def counted(self, *args):
        calls["lone"] += 1
        return lone(self, *args)

    kw = {"method": "pece", "rtol": 1e-6, "atol": 1e-9, **options}
    with monkeypatch.context() as m:
        m.setattr(_Engine, "_lone_step", counted)
        fast = fode.solve(fun, (0.0, 1.0), y0, a, **kw)
    assert calls["lone"] > 0.9 * fast.nsteps, (calls, fast.nsteps)
    init = _Engine.__init__

    def without(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self._m_lone = None

    with monkeypatch.context() as m:
        m.setattr(_Engine, "__init__", without)
        m.setattr(_Engine, "_lone_step", None)  # (never reached without _m_lone)
        want = fode.solve(fun, (0.0, 1.0), y0, a, **kw)
    assert fast.status == 0 and (fast.nrejected > 2 or not jump)
    for key in ("nsteps", "nrejected", "nfev"):
        assert getattr(fast, key) == getattr(want, key)
    assert np.array_equal(fast.t, want.t) and np.array_equal(fast.y, want.y)


def test_order_one_point_five_keeps_the_error_proportional_from_its_first_step():
    """``D^1.5 y = -y`` (catalogue, exact E_1.5(-t^1.5), mpmath) at rtol 1e-4 and 1e-7: the max
    error over the grid stays within the tolerance and proportional to it. The half's first
    step takes its weight too (adaptive.py, "Controller"): the error of the first step is
    carried ``(span / h_1)^b``-fold, and unweighted it left 3.6 tolerances at rtol 1e-7
    (measured; now 0.29 and 0.55 tol)."""
    p = ex.relaxation(1.5)
    level = []
    for tol in (1e-4, 1e-7):
        r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pece")
        assert r.status == 0
        level.append(_sampled_error(p, r, first=150, spread=150) / tol)
    assert max(level) <= 1.0 and level[1] / level[0] < 3.0, level


def _sampled_error(problem, res, first=120, spread=120):
    """Max error over the first ``first`` grid points (the ``t^a`` start) and ``spread`` more
    spread over the run, against the catalogue's mpmath solution."""
    n = res.t.size
    idx = np.unique(np.r_[np.arange(min(first, n)), np.linspace(0, n - 1, spread).astype(int)])
    return float(np.max(np.abs(res.y[:, idx] - problem.exact(res.t[idx]))))


def test_order_one_coupled_to_a_memory_keeps_the_error_proportional():
    """The contact system ``z' = v``, ``v' = (F - K w)/m``, ``D^0.5 w = v`` (exact: the
    Mittag-Leffler forms of the catalogue, mpmath): its order-1 equations add up their local
    errors, undamped. Under the start-layer law of "Controller" (``S ~ t^((2-b)/3)``, a fixed
    budget) the max error over the tolerance stays put as the tolerance falls; under the
    per-unit-step weight ``(T - t0)/h`` it had before, whose budget ``ln(span / h_1)`` grows as
    the first step shrinks, it grew (measured 1.24 -> 2.27 tol from rtol 1e-5 to 1e-7; now
    1.13 -> 1.37)."""
    p = ex.contact_system(0.5)
    level = []
    for tol in (1e-5, 1e-7):
        r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pece")
        assert r.status == 0
        level.append(_sampled_error(p, r) / tol)
    assert max(level) < 1.6 and level[1] / level[0] < 1.4, level


def test_order_one_coupled_to_a_memory_spends_its_steps_where_the_error_is():
    """The (0.6, 1) system ``D^0.6 y1 = -y1``, ``y2' = y1 - y2`` (exact: mpmath series) at
    rtol 1e-6: the damped order-1 ``y2`` set the late steps under the per-unit-step weight
    ``(T - t0)/h`` while its error stayed below ``y1``'s; the start-layer law of "Controller"
    takes fewer steps there. The work at equal error, ``N sqrt(max error)``, is below a bound
    the old weight exceeded (measured 0.39 with 535 steps at 0.54 tol; now 0.30, 482 steps at
    0.40 tol; a graded mesh ``t_j = (j/N)^2`` of the same scheme needs 430 steps for 0.54 tol)."""
    p = ex.multi_order_system(0.6)
    tol = 1e-6
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pece")
    assert r.status == 0
    err = _sampled_error(p, r, first=60, spread=60)
    assert err <= tol and r.nsteps * math.sqrt(err) < 0.35, (r.nsteps, err / tol)


def test_order_two_keeps_the_error_proportional():
    """``D^2 y = -y``, ``y(0) = 1``, ``y'(0) = 0`` on ``[0, 2 pi]`` (exact: cos t): the lower half
    ``v' = -y`` is an order-1 equation whose local errors ``y = int v`` adds up. Under the
    start-layer law of "Controller" the max error over the tolerance stays put as the tolerance
    falls, within the tolerance; under the per-unit-step weight ``(T - t0)/h`` it had before it
    grew past it (measured 1.25 -> 1.58 tol from rtol 1e-4 to 1e-7; now 0.93 -> 0.94)."""
    level = []
    for tol in (1e-4, 1e-7):
        r = fode.solve(decay, (0.0, 2 * math.pi), [[1.0], [0.0]], 2.0, rtol=tol, atol=tol, method="pece")
        assert r.status == 0
        level.append(float(np.max(np.abs(r.y[0] - np.cos(r.t)))) / tol)
    assert max(level) <= 1.0 and level[1] / level[0] < 1.1, level


def test_order_too_small_to_start_names_alpha_and_the_remedy():
    # (1e-300)^(2 alpha) = 0.87 for alpha = 1e-4: no step in double precision meets rtol = 1e-6
    r = fode.solve(decay, (0, 1), [1.0], 1e-4)
    assert r.status == -1 and r.nsteps == 0
    assert "alpha = 0.0001 is too small" in r.message and "uniform grid (h or n_steps)" in r.message
    assert r.t.size == 1 and r.y[0, 0] == 1.0
    # an order that can start says nothing of the kind
    ok = fode.solve(decay, (0, 1), [1.0], 0.05, rtol=1e-4)
    assert ok.status == 0 and "too small" not in ok.message


# ------------------------------------------------------------------------ max_step ---
@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_max_step_bounds_every_step(method):
    """``max_step`` holds on every step, not only the first: ``D^0.5 y = -y`` on [0, 10] (free
    steps reach 0.3-0.4 there at rtol 1e-4) under ``max_step = 0.05``, whose value at T still
    meets the exact ``erfcx(sqrt(t))``; and a two-component system (y and an order-1 ``z' = -z``,
    free steps 0.02-0.04) under 0.005, the kind of run a compiled loop takes."""
    from scipy.special import erfcx

    for y0, alpha, cap in (([1.0], 0.5, 0.05), ([1.0, 1.0], [0.5, 1.0], 0.005)):
        free = fode.solve(decay, (0.0, 10.0), y0, alpha, rtol=1e-4, method=method)
        assert np.max(np.diff(free.t)) > 2 * cap  # (the cap binds)
        res = fode.solve(decay, (0.0, 10.0), y0, alpha, rtol=1e-4, method=method, max_step=cap)
        assert res.status == 0 and res.t[-1] == 10.0
        assert np.max(np.diff(res.t)) <= cap * (1.0 + 1e-12)
        assert abs(res.y[0, -1] - erfcx(math.sqrt(10.0))) < 1e-4 * 0.17
        if len(y0) == 2:
            assert abs(res.y[1, -1] - math.exp(-10.0)) < 1e-6
