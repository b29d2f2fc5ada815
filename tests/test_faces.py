"""Every product-integration scheme through both faces of the solver core (issue 17).

The faces: :func:`fode.solve` (uniform ``n_steps``, and adaptive ``rtol``) and
:class:`fode.CaputoStepper` (fixed steps ``step(h)``, and error control ``advance``). The
problems are exact ones of the catalogue (:mod:`fode.verification.exact`): Mittag-Leffler
solutions at orders 0.3, 0.8 and 1.5 and a forced one at 0.7, whose values at ``T`` are
checked here first against a private mpmath power series (40 digits), so no expected value
comes from the code under test. The EOC at ``T`` is judged by the project's rule
(:func:`fode.verification.eoc_rule.judge_eoc`).

Theoretical orders at ``T``: the catalogue's ``expected_order`` for :func:`fode.solve`
(``min(2, 1 + a)`` for pece/pi-trap, 1 for pi-rect; 2 at order 1.5, where solve applies the
product rules to the kernel ``(t - s)^0.5`` directly). The stepper reaches orders in
``(1, 2)`` by the reduction ``y' = v``, ``D^(a-1) v = f``: its rules then act at order
``a - 1``, with ``1 + (a - 1) = a`` for pece/pi-trap (1 for pi-rect), so at 1.5 the stepper is
half an order below solve. On one uniform grid pi-trap and pi-rect are the same rule on both
faces; the stepper's pece predictor is ``K + (c_L + c_R) f_n`` (the trapezoid history, then
``f_n`` constant on the new interval), solve's the product rectangle rule over the whole
history (Diethelm-Ford-Freed), so the two pece faces differ by the methods' error.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

import fode
from fode.solvers.stepper import STEPPER_METHODS, CaputoStepper
from fode.verification import exact as ex
from fode.verification.eoc_rule import judge_eoc

N_STEPS = (64, 128, 256)


def _ml(z: float, a: float, b: float = 1.0) -> mp.mpf:
    """E_{a,b}(z) by its power series at 40 digits (|z| <= 2 here): not fode's code."""
    with mp.workdps(40):
        z, a, b = mp.mpf(z), mp.mpf(a), mp.mpf(b)
        return mp.nsum(lambda k: z**k * mp.rgamma(a * k + b), [0, mp.inf])


def _problems() -> dict[str, ex.Problem]:
    probs = [ex.relaxation(0.3), ex.relaxation(0.8), ex.forced_ml(0.7), ex.relaxation(1.5)]
    return {p.name: p for p in probs}


PROBLEMS = _problems()
NAMES = list(PROBLEMS)


def private_reference(name: str) -> float:
    """y(1) of the problem ``name`` from :func:`_ml` alone (the closed forms, T = 1)."""
    if name.startswith("relax-a"):
        a = float(name[len("relax-a") :])
        return float(_ml(-1.0, a))  # E_a(-t^a) at t = 1 (y'(0) = 0 at a > 1)
    assert name == "forced-ml-a0.7"
    # D^a y = lam y + c, y(0) = 1: y = E_a(lam t^a) + c t^a E_{a,a+1}(lam t^a); lam = -2, c = 1
    return float(_ml(-2.0, 0.7) + _ml(-2.0, 0.7, 1.7))


def stepper_order(p: ex.Problem, method: str) -> float:
    """Theoretical EOC at T of the stepper (module docstring: the reduction above order 1)."""
    a = float(p.orders.max())
    if method == "pi-rect":
        return 1.0
    return a if a > 1 else min(2.0, 1.0 + a)


def run_stepper(p: ex.Problem, method: str, n: int, **kw) -> tuple[np.ndarray, np.ndarray]:
    """``n`` fixed steps of the stepper over ``t_span``: the grid and ``y_0`` on it."""
    t0, t1 = p.t_span
    st = CaputoStepper(p.fun, t0, p.y0, p.alpha, method=method, **kw)
    h = (t1 - t0) / n
    ys = [float(st.y[0])]
    for _ in range(n):
        rep = st.step(h)
        assert rep.status == 0, rep.message
        ys.append(float(st.y[0]))
    return t0 + h * np.arange(n + 1), np.array(ys)


def run_solve(p: ex.Problem, method: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, n_steps=n, method=method)
    assert r.status == 0, r.message
    return r.t, r.y[0]


@pytest.mark.parametrize("name", NAMES)
def test_catalogue_reference_agrees_with_a_private_series(name):
    p = PROBLEMS[name]
    assert p.t_span == (0.0, 1.0)
    assert abs(p.exact_final[0] - private_reference(name)) < 1e-15


# -------------------------------------------------------------- fixed steps, both faces ---
@pytest.mark.parametrize("method", STEPPER_METHODS)
@pytest.mark.parametrize("name", NAMES)
def test_uniform_steps_converge_on_both_faces(name, method):
    p = PROBLEMS[name]
    y_T = private_reference(name)
    faces = {
        "solve": ([run_solve(p, method, n)[1][-1] for n in N_STEPS], p.expected_order[method]),
        "stepper": ([run_stepper(p, method, n)[1][-1] for n in N_STEPS], stepper_order(p, method)),
    }
    for face, (values, order) in faces.items():
        errs = [abs(v - y_T) for v in values]
        # error bound at N = 256: 1.5e-3 for the first-order pi-rect, 5e-5 for the others
        # (measured at most 6.9e-4 and 2.4e-5: pi-rect on solve at 1.5, pi-trap on the stepper
        # at 1.5)
        assert errs[-1] < (1.5e-3 if method == "pi-rect" else 5e-5), (face, errs)
        upper = None
        if face == "stepper" and method == "pi-rect" and p.orders.max() > 1:
            # the reduced system's rectangle rule reaches its order 1 from above (measured EOC
            # 1.74, 1.47, 1.23, 1.08 between N = 64 ... 1024): a wider upper band, stated here
            upper = 0.6
        verdict = judge_eoc(N_STEPS, errs, order, method, scale=abs(y_T), upper=upper)
        assert verdict["passed"], (face, order, verdict, errs)


@pytest.mark.parametrize("method", ["pi-trap", "pi-rect"])
@pytest.mark.parametrize("name", ["relax-a0.3", "relax-a0.8", "forced-ml-a0.7"])
def test_same_rule_on_both_faces_agrees_to_rounding_or_the_soe_tolerance(name, method):
    # orders below 1: the same product rule on the same uniform grid. With the exact history
    # only rounding differs; with the exponential-sum history the kernel's relative error
    # soe_tol enters the history sums, |dy| <= soe_tol max|f| t^a / Gamma(1 + a) ~ soe_tol
    # here, and grows with it. Measured 3e-4 to 2.3e-3 soe_tol (soe_tol 1e-12 ... 1e-6): the
    # sum's kernel error is well inside its nominal tolerance, so the bound is 1e-2 soe_tol
    # (a kernel built to 1000 soe_tol fails it)
    p = PROBLEMS[name]
    n = 128
    ref = run_solve(p, method, n)[1]
    direct = run_stepper(p, method, n, history="direct")[1]
    assert np.max(np.abs(direct - ref)) < 1e-13
    diffs = {}
    for soe_tol in (1e-10, 1e-6):
        soe = run_stepper(p, method, n, history="soe", soe_tol=soe_tol)[1]
        diffs[soe_tol] = float(np.max(np.abs(soe - ref)))
        assert diffs[soe_tol] < 1e-2 * soe_tol, diffs
    assert diffs[1e-6] > 10 * diffs[1e-10], diffs  # the difference is the SOE's


@pytest.mark.parametrize("method", STEPPER_METHODS)
@pytest.mark.parametrize("name", ["relax-a0.3", "forced-ml-a0.7", "relax-a1.5"])
def test_faces_that_differ_in_their_rule_agree_within_their_errors(name, method):
    # pece below order 1 (two predictors) and every method at order 1.5 (the reduction) are
    # different discretisations on the two faces: both converge to the exact solution, so at
    # every grid point they differ by at most the sum of their errors there, and the
    # difference at T falls at the lower of the two faces' orders (less the EOC rule's band)
    p = PROBLEMS[name]
    if method != "pece" and p.orders.max() < 1:
        pytest.skip("the same rule on both faces: the test above")
    diffs = []
    for n in (64, 128):
        t, y_solve = run_solve(p, method, n)
        y_stepper = run_stepper(p, method, n)[1]
        diff = np.abs(y_stepper - y_solve)
        if n == 64:
            y_exact = p.exact(t)[0]
            bound = np.abs(y_solve - y_exact) + np.abs(y_stepper - y_exact)
            assert np.all(diff <= bound * (1 + 1e-9) + 1e-14)
        diffs.append(float(diff[-1]))
    order = min(p.expected_order[method], stepper_order(p, method))
    # measured: 1.40 (relax-a0.3 pece), 1.77 (forced 0.7 pece), 1.48, 1.53, 1.02 (1.5: pece,
    # pi-trap, pi-rect); the largest differences over the grid are at the first steps
    assert diffs[0] > 1e-6 and math.log2(diffs[0] / diffs[1]) > order - 0.1, diffs


# ------------------------------------------------------------- error control, both faces ---
ADAPTIVE_RTOLS = (1e-4, 1e-6)


def run_advance(p: ex.Problem, method: str, rtol: float) -> tuple[float, int]:
    st = CaputoStepper(p.fun, p.t_span[0], p.y0, p.alpha, method=method)
    rep = st.advance(p.t_span[1], rtol=rtol, atol=1e-3 * rtol)
    assert rep.status == 0 and st.t == p.t_span[1], rep.message
    return float(st.y[0]), st.nsteps


def rtols_for(p: ex.Problem, method: str) -> tuple[float, float]:
    """Two tolerances two decades apart that each face reaches in well under a second (the
    first-order pi-rect needs ~ rtol^(-1/(1+a)) steps: looser ones)."""
    return (1e-3, 1e-4) if method == "pi-rect" else (1e-4, 1e-6)


@pytest.mark.parametrize("method", STEPPER_METHODS)
@pytest.mark.parametrize("name", NAMES)
def test_adaptive_solve_error_at_T_follows_the_tolerance(name, method):
    p = PROBLEMS[name]
    y_T = private_reference(name)
    errs = []
    # (the plain rule, as the stepper's, whatever the default; pi-rect has no such option)
    kw = {"starting_correction": False} if method in ("pece", "pi-trap") else {}
    for rtol in rtols_for(p, method):
        r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=rtol, atol=1e-3 * rtol, **kw)
        assert r.status == 0 and r.t[-1] == p.t_span[1], r.message
        errs.append(abs(r.y[0, -1] - y_T) / rtol)
    # fode.solve weights the estimate per unit step (fode.solvers.adaptive): error at T
    # measured 0.032-0.53 rtol (the least: pi-rect at order 1.5), and proportional to it
    assert max(errs) < 1.0, errs
    assert 1 / 3 < errs[1] / errs[0] < 3, errs


@pytest.mark.parametrize("method", STEPPER_METHODS)
@pytest.mark.parametrize("name", NAMES)
def test_adaptive_stepper_error_at_T_within_a_stated_factor_of_the_tolerance(name, method):
    p = PROBLEMS[name]
    y_T = private_reference(name)
    rtols = rtols_for(p, method)
    errs = []
    for rtol in rtols:
        y, _ = run_advance(p, method, rtol)
        errs.append(abs(y - y_T) / rtol)
    # the stepper weights its estimate per unit step as fode.solve does: error at T measured
    # 0.034-0.46 rtol (per-step control left up to 5.7 rtol below order 1, 28 at order 1.5)
    assert max(errs) < 1.0, errs


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_stepper_error_control_at_order_1_5_is_proportional_to_the_tolerance(method):
    # D^1.5 y = -y, y(0) = 1, y'(0) = 0: y = E_1.5(-t^1.5) (mpmath series). The stepper weights
    # its estimate per unit step as fode.solvers.adaptive does, so the reduction's order-1
    # component y' = v no longer sums the local errors of all steps: error at T measured
    # 0.25, 0.30 rtol (pece; pi-trap 0.24, 0.30; rtol 1e-4, 1e-6; per-step control gave 4.3, 28),
    # with about fode.solve's step counts until fode.solve integrated the order-1 half as the
    # product trapezoid of order 1.5 (adaptive.py, "Orders"): 106 and 852 steps against 33 and
    # 266 for pece (105 and 871 with the trapezoid on v, as the stepper's)
    p = PROBLEMS["relax-a1.5"]
    y_T = private_reference("relax-a1.5")
    runs = [run_advance(p, method, rtol) for rtol in (1e-4, 1e-6)]
    ratios = [abs(y - y_T) / rtol for (y, _), rtol in zip(runs, (1e-4, 1e-6), strict=True)]
    assert max(ratios) < 1.0 and ratios[1] / ratios[0] < 3.0, ratios
    for (_, n), rtol in zip(runs, (1e-4, 1e-6), strict=True):
        r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=rtol, atol=1e-3 * rtol)
        assert r.nsteps < n < 6.0 * r.nsteps, (n, r.nsteps)


def test_stepper_at_order_1_5_against_mittag_leffler():
    # issue 17, "what it must show": the stepper at order 1.5, fixed steps and error control,
    # against E_1.5(-t^1.5) (mpmath series); the derivative y' = -t^0.5 E_{1.5,1.5}(-t^1.5)
    p = PROBLEMS["relax-a1.5"]
    y_T, dy_T = private_reference("relax-a1.5"), -float(_ml(-1.0, 1.5, 1.5))
    errs = []
    for n in (100, 200, 400):
        st = CaputoStepper(p.fun, 0.0, [[1.0], [0.0]], 1.5)
        for _ in range(n):
            st.step(1.0 / n)
        assert st.t == pytest.approx(1.0, abs=1e-12)
        errs.append(abs(float(st.y[0]) - y_T))
        dy_errs = abs(float(st.dy[0]) - dy_T)
    # measured 7.5e-5, 2.7e-5, 9.9e-6: EOC 1.45, 1.47 towards 1 + (1.5 - 1); y'(T) 4.2e-6
    assert errs[-1] < 1.5e-5 and dy_errs < 1e-5, (errs, dy_errs)
    verdict = judge_eoc((100, 200, 400), errs, 1.5, "pece", scale=abs(y_T))
    assert verdict["passed"], (verdict, errs)
    st = CaputoStepper(p.fun, 0.0, [[1.0], [0.0]], 1.5)
    rep = st.advance(1.0, rtol=1e-6, atol=1e-9)
    assert rep.status == 0 and st.t == 1.0
    assert abs(float(st.y[0]) - y_T) < 50 * 1e-6  # measured 2.8e-5 (the xfail above)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["pece", "pi-trap"])
@pytest.mark.parametrize("a", [1.2, 1.5, 1.8])
def test_adaptive_solve_at_orders_above_1_is_proportional_down_to_1e_8(a, method):
    # the face the stepper's xfail above is measured against: D^a y = -y, y(0) = 1, y'(0) = 0,
    # y = E_a(-t^a); fode.solve's error at T measured 0.09-0.13 rtol (a = 1.2), 0.24-0.29 (1.5),
    # 0.28-0.36 (1.8) for rtol 1e-4 ... 1e-8 (start-layer law of the order-1 half, dff0fb2) (the stepper: pece 10 -> 674, 4.3 -> 181, 1.5 -> 46)
    y_T = float(_ml(-1.0, a))
    ratios = []
    for rtol in (1e-4, 1e-6, 1e-8):
        r = fode.solve(
            lambda t, y: -y, (0.0, 1.0), [[1.0], [0.0]], a, method=method, rtol=rtol, atol=1e-3 * rtol
        )
        assert r.status == 0, r.message
        ratios.append(abs(r.y[0, -1] - y_T) / rtol)
    assert max(ratios) < 1.0 and max(ratios) / min(ratios) < 3.0, ratios


@pytest.mark.parametrize("rtol", [None, 1e-6], ids=["uniform", "adaptive"])
def test_a_non_finite_start_gives_one_result_on_both_loops(rtol):
    # fun(t0, y0) = NaN: the uniform and the adaptive loop stop before any step with the same
    # result (drive.start_value), including one empty record per event (the uniform loop gave
    # t_events = None before)
    def event(t, y):
        return y[0] - 0.5

    kwargs = {"n_steps": 16} if rtol is None else {"rtol": rtol}
    r = fode.solve(lambda t, y: np.full(1, np.nan), (0.0, 1.0), [1.0], 0.5, events=event, **kwargs)
    assert r.status == -1 and not r.success
    assert r.message == "fun(t0, y0) is not finite at t = 0"
    assert r.nsteps == 0 and r.nfev == 1
    assert r.t.tolist() == [0.0] and r.y.tolist() == [[1.0]]
    assert r.t_events is not None and len(r.t_events) == 1 and r.t_events[0].size == 0
    assert r.y_events is not None and r.y_events[0].shape == (0, 1)
