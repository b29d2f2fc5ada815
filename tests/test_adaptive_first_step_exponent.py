"""The first step's trials grow by the exponent they measure (:func:`fode.solvers.control.select_first_step`).

The a priori exponent of the first step's error is ``2 a_min`` (the ``t^a`` start of a Caputo
solution), but a run's error can fall faster: the lone half of ``D^1.5 y = -2 y`` (``a_min`` 0.5,
exponent 1) has an estimate of about ``h^1.7``. Two accepted trials measure
``log(e2 / e1) / log(h2 / h1)``; the growth takes that where it is the larger, and a grown trial
that fails after an accepted one is retried once on their log-log line. The rule is that of the
runs with an order in (1, 2) (``measured``); it runs in the Python loop and in the system loop's
trials (compiled, and its source as Python), bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_same_run, compiled_loop_off, spy_adaptive_loop

import fode
import fode.solvers.kernels.adaptive_small as kad
from fode.solvers import adaptive
from fode.solvers.control import first_step_exponent, first_step_retry, select_first_step
from fode.solvers.kernels import numba_enabled
from fode.verification.exact import catalogue


def _law(c: float, k: float):
    """A trial whose error norm is ``(h / c)^k``, and the lengths it was asked for."""
    asked: list[float] = []

    def trial(h: float):
        asked.append(h)
        return (h / c) ** k, h

    return trial, asked


def test_the_growth_takes_the_exponent_two_trials_measure():
    """err = (h / 0.05)^3 from h = 1e-9 with the a priori exponent 1: the second trial (1e-5,
    grown by the cap 1e4) measures 3, the growth to it lands at the settle level of a k = 2 PI
    controller, 0.8^(2/0.3), without a rejection (with exponent 1 it grew by 1e4 again, failed and
    kept h = 1e-5, err 8e-12)."""
    trial, asked = _law(0.05, 3.0)
    h, payload, rejected, err = select_first_step(
        trial, 1e-9, exponent=1.0, h_max=1.0, h_min=1e-300, measured=True
    )
    assert rejected == 0 and len(asked) == 3
    assert h == payload == asked[-1]
    assert math.isclose(err, 0.8 ** (2 / 0.3), rel_tol=1e-9)


def test_a_failed_growth_is_retried_on_the_measured_line():
    """err = (h / 3e-3)^2 from h = 1e-6: one accepted trial measures nothing, the growth by 1e4
    fails (err 11), and the retry on the line through the two trials (exponent 2) has the error
    it aims at, the settle level 0.8^(2/0.3) (without it: h = 1e-6, err 1.1e-7)."""
    trial, asked = _law(3e-3, 2.0)
    h, _, rejected, err = select_first_step(trial, 1e-6, exponent=1.0, h_max=1.0, h_min=1e-300, measured=True)
    assert rejected == 1 and len(asked) == 3
    assert math.isclose(err, 0.8 ** (2 / 0.3), rel_tol=1e-9) and h > 1e-3


def test_the_measured_exponent_never_lowers_the_a_priori_one():
    """A measured exponent below ``exponent`` (noise, a floor) leaves ``exponent``; no retry
    without an accepted trial of positive error, from a non-finite error, or not above the
    accepted step."""
    assert first_step_exponent(2.0, 1e-6, 1e-8, 1e-4, 1e-7) == 2.0
    assert first_step_exponent(1.0, 1e-6, 1e-8, 1e-4, 1e-4) == pytest.approx(2.0, rel=1e-12)
    assert first_step_exponent(1.0, 0.0, 0.0, 1e-4, 1e-4) == 1.0
    assert first_step_retry(1e-2, 11.0, 0.0, 0.0, 1e-6, 0.8) == 0.0
    assert first_step_retry(1e-2, math.inf, 1e-6, 1e-7, 1e-6, 0.8) == 0.0
    assert first_step_retry(2e-6, 1.5, 1e-6, 0.9, 1e-6, 0.8) == 0.0  # (aimed at 0.8: below the accepted 0.9)
    assert first_step_retry(1e-2, 11.0, 1e-6, 1.1e-7, 1e-5, 0.8) == 0.0  # (not the accepted trial)


def test_a_low_a_priori_exponent_keeps_the_a_priori_growth():
    """``measured`` with ``exponent`` below FIRST_STEP_MEASURED_FROM (the h^(2b) start of an order
    1 + b, b < 1/2): the growth is the a priori one, as without ``measured``."""
    runs = []
    for measured in (False, True):
        trial, asked = _law(3e-3, 2.0)
        runs.append(
            (select_first_step(trial, 1e-9, exponent=0.4, h_max=1.0, h_min=1e-300, measured=measured), asked)
        )
    assert runs[0] == runs[1]
    trial, asked = _law(3e-3, 2.0)
    other = select_first_step(trial, 1e-9, exponent=1.0, h_max=1.0, h_min=1e-300, measured=True)
    assert other != runs[0][0]


def _relax15():
    return next(p for p in catalogue() if p.name == "relax-a1.5")


@pytest.mark.parametrize("tol", [1e-4, 1e-5, 1e-6, 1e-7])
def test_the_order_one_point_five_first_step_uses_its_tolerance(monkeypatch, tol):
    """D^1.5 y = -2 y, y(0) = 1, y'(0) = 0 (closed form: the catalogue's Mittag-Leffler value):
    the accepted first step's error norm is at least 0.05 (the trials' stop), and the first node
    is within the tolerance of the exact solution. (With the growth by the a priori exponent 1
    the grown trial failed and the first step kept a norm of 8.8e-5 at 1e-4, 3.7e-7 at 1e-5.)"""
    p = _relax15()
    seen = []
    select = adaptive.select_first_step

    def spying(*args, **kw):
        out = select(*args, **kw)
        seen.append(out)
        return out

    monkeypatch.setattr(adaptive, "select_first_step", spying)
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pece")
    assert r.success and len(seen) == 1
    h, _, _, err = seen[0]
    assert 0.05 <= err <= 1.0, err
    exact = p.exact(r.t[:2])
    assert abs(r.y[0, 1] - exact[0, 1]) <= tol * (1.0 + abs(exact[0, 1]))
    assert r.t[1] == pytest.approx(h, rel=0.03)  # (its lattice step)


def _njit(fun):
    import numba

    return numba.njit("float64[::1](float64, float64[::1])")(fun)


def _relax_rhs(t, y):
    out = np.empty(1)
    out[0] = -2.0 * y[0]
    return out


def _mixed_rhs(t, y):  # orders 1.5 and 0.5 coupled: a half with another fractional component
    out = np.empty(2)
    out[0] = -y[0] + 0.3 * y[1]
    out[1] = -y[1] + np.sin(2.0 * t)
    return out


_RUNS = {
    "lone": (_relax_rhs, dict(t_span=(0.0, 0.5), y0=[[1.0], [0.0]], alpha=1.5)),
    "mixed": (_mixed_rhs, dict(t_span=(0.0, 1.0), y0=[[1.0, 0.5], [0.2, 0.0]], alpha=[1.5, 0.5])),
}


@pytest.mark.parametrize("py", [True, False])
@pytest.mark.parametrize("tol", [1e-4, 1e-6])
@pytest.mark.parametrize("name", sorted(_RUNS))
def test_the_system_loop_takes_the_same_first_step(monkeypatch, py, tol, name):
    """A run with a half takes its first step in the system loop's trials (its source as Python,
    and compiled): the Python loop's run bit for bit, and the Python loop's first step is the
    rule's (``measured``)."""
    if not py and not numba_enabled():
        pytest.skip("numba not installed (the fast extra)")
    counted = spy_adaptive_loop(monkeypatch, kad, "small_pece_loop")
    counted["py"] = py
    rhs, problem = _RUNS[name]
    fun = rhs if py else _njit(rhs)
    run = dict(problem, method="pece", rtol=tol, atol=tol)
    res = fode.solve(fun, **run)
    assert counted["steps"] >= 1 and counted["steps"] + 1 >= res.nsteps // 2  # (the first step in the loop)
    seen = []
    select = adaptive.select_first_step

    def spying(*args, **kw):
        seen.append(kw["measured"])
        return select(*args, **kw)

    monkeypatch.setattr(adaptive, "select_first_step", spying)
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        ref = fode.solve(fun, **run)
    assert seen == [True]
    assert_same_run(res, ref)
    if name == "lone":  # (the a priori growth kept 2e-5 at both tolerances; mixed: its b = 0.5's)
        assert res.t[1] > 1e-4


def test_without_a_half_the_growth_is_the_a_priori_one():
    """``measured`` off (the default; every run without an order in (1, 2)): the trials of
    err = (h / 0.05)^3 grow by the cap and keep h = 1e-5 after the failed growth, the rule the
    runs without a half keep."""
    trial, asked = _law(0.05, 3.0)
    h, _, rejected, err = select_first_step(trial, 1e-9, exponent=1.0, h_max=1.0, h_min=1e-300)
    assert asked == [1e-9, 1e-5, 0.1] and rejected == 1
    assert h == 1e-5 and err == pytest.approx(8e-12, rel=1e-9)
