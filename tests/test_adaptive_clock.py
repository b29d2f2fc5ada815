"""The adaptive run's history clock: lattice steps far from ``t = 0`` and fine steps late in a run.

A lattice step moves the exponential moments by exactly ``h_j = exp(j q)``; the engine keeps
their time as the node time plus an offset (:func:`fode.solvers.kernels.adaptive_small.clock_step`,
a double-double), so every step whose time rounding does not matter
(:func:`~fode.solvers.kernels.adaptive_small.on_lattice`) takes the lattice's factors: in the
compiled loops too, where a step off the lattice goes back to the Python loop. Checked here: the
clock's sums are exact (:class:`fractions.Fraction`), shifted starts (``t0 = 1e3``, ``1e6``) take
their steps in the loops with the Python loop's run bit for bit and the accuracy of the run at
``t0 = 0`` (the Mittag-Leffler solution ``erfcx(sqrt(t - t0))``, scipy), and the rebound at
``rtol = 1e-10`` takes its fine late steps in the compiled loop with ``e`` against the
Mittag-Leffler value (:func:`fode.contact.analytic.analytic_rebound`, mpmath).
"""

from __future__ import annotations

import importlib
import math
from fractions import Fraction

import numpy as np
import pytest
from conftest import assert_same_run, compiled_loop_off, spy_adaptive_loop
from scipy.special import erfcx

import fode
import fode.solvers.kernels.adaptive_scalar as ksc
import fode.solvers.kernels.adaptive_small as kad
from fode.contact import Fractional
from fode.contact.analytic import analytic_rebound
from fode.solvers.adaptive import _OFF_LATTICE
from fode.solvers.kernels import numba_enabled

rebound_module = importlib.import_module("fode.contact.rebound")
needs_numba = pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")


def relax1(t, y):  # D^0.5 y = -y: erfcx(sqrt(t - t0))
    out = np.empty(1)
    out[0] = -y[0]
    return out


def relax2(t, y):  # the same twice (a small system; y0 = 1, 2)
    out = np.empty(2)
    out[0] = -y[0]
    out[1] = -y[1]
    return out


def test_clock_step_is_exact():
    """``T + offset'`` is exactly ``t + (offset + h)`` (TwoSum), ``T`` the nearest float to it
    (``|offset'|`` at most half an ulp of ``T``): seeded random times, offsets and steps."""
    rng = np.random.default_rng(11)
    for _ in range(2000):
        t = float(rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-4, 7))
        h = float(abs(t) * 10.0 ** rng.uniform(-16, 1))
        offset = float(rng.uniform(-0.5, 0.5) * math.ulp(t))
        T, rest = kad.clock_step(t, offset, h)
        assert Fraction(T) + Fraction(rest) == Fraction(t) + Fraction(offset + h)
        assert abs(rest) <= 0.5 * math.ulp(T)


def test_clock_keeps_the_exact_sum_of_many_steps():
    """50,000 lattice steps of ``e^-20`` from ``t = 1e3`` on the clock stay within half an ulp
    of their exact sum (the offset carries the rest); ``t += h`` drifts by hundreds of ulps
    (the rounding of ``t + h`` is the same at every step), which is what the moments, moved by
    exactly ``h`` at each step, would be shifted by without the clock."""
    h = math.exp(-20.0)
    t = naive = 1e3
    offset = 0.0
    for _ in range(50_000):
        t, offset = kad.clock_step(t, offset, h)
        naive += h
    exact = Fraction(1000) + 50_000 * Fraction(h)
    assert abs(Fraction(t) - exact) <= Fraction(math.ulp(t)) / 2 + 50_000 * Fraction(math.ulp(h))
    assert abs(Fraction(t) + Fraction(offset) - exact) <= 50_000 * Fraction(math.ulp(h))
    assert abs(Fraction(naive) - exact) > 100 * Fraction(math.ulp(t))


def _shifted(fun, m, t0, rtol):  # (the plain rule, whatever the default)
    y0 = np.arange(1.0, m + 1.0)
    return fode.solve(fun, (t0, t0 + 2.0), y0, 0.5, rtol=rtol, atol=1e-12, starting_correction=False)


def _max_error(res, t0):
    exact = erfcx(np.sqrt(res.t - t0))
    return max(float(np.max(np.abs(res.y[i] - (i + 1.0) * exact))) / (i + 1.0) for i in range(res.y.shape[0]))


@pytest.mark.parametrize(("module", "factory", "fun", "m"), [(ksc, "scalar_pece_loop", relax1, 1), (kad, "small_pece_loop", relax2, 2)])  # fmt: skip
def test_shifted_start_takes_its_steps_in_the_loop(monkeypatch, module, factory, fun, m):
    """``t0 = 1e3`` (an ulp of ``t`` is 1e-13, steps from 1e-8): the loop (its source run as
    Python) takes all but a few steps (before the clock, about half: ``T - t`` then differed from
    the lattice step by more than 1e-11 of it and the Python loop took the step with its own
    factors), the run is the Python loop's bit for bit and as accurate as the same run at
    ``t0 = 0``."""
    counted = spy_adaptive_loop(monkeypatch, module, factory)
    res = _shifted(fun, m, 1e3, 1e-6)
    assert res.success and counted["steps"] >= 0.97 * res.nsteps, (counted["steps"], res.nsteps)
    with compiled_loop_off(monkeypatch, module, factory):
        assert_same_run(res, _shifted(fun, m, 1e3, 1e-6))
        at_zero = _max_error(_shifted(fun, m, 0.0, 1e-6), 0.0)
    assert _max_error(res, 1e3) <= 1.1 * at_zero


@pytest.mark.parametrize(("module", "factory", "fun", "m"), [(ksc, "scalar_pece_loop", relax1, 1), (kad, "small_pece_loop", relax2, 2)])  # fmt: skip
def test_far_start_keeps_its_accuracy(monkeypatch, module, factory, fun, m):
    """``t0 = 1e6``: an ulp of ``t`` (1.2e-10) is 1e-2 of the first steps, where the solution's
    slope is ~1e4, so the lattice's time rounding would cost 1e-7 (measured with every step on
    the lattice: 3e-7 at rtol 1e-8); those steps take their own factors
    (:func:`~fode.solvers.kernels.adaptive_small.on_lattice`), later ones the lattice in the
    loop. The error stays that of the run at ``t0 = 0``, and the loop's run is the Python
    loop's bit for bit."""
    counted = spy_adaptive_loop(monkeypatch, module, factory)
    res = _shifted(fun, m, 1e6, 1e-7)
    eng = counted["eng"]
    off = int(np.sum(eng.J[: eng.n] == _OFF_LATTICE))
    assert res.success and 10 <= off <= 0.9 * res.nsteps and counted["steps"] >= 0.1 * res.nsteps
    with compiled_loop_off(monkeypatch, module, factory):
        assert_same_run(res, _shifted(fun, m, 1e6, 1e-7))
        at_zero = _max_error(_shifted(fun, m, 0.0, 1e-7), 0.0)
    assert _max_error(res, 1e6) <= 1.5 * at_zero


@needs_numba
def test_compiled_rebound_at_rtol_1e10_stays_in_the_loop(monkeypatch):
    """The rebound at rtol 1e-10 (a = 0.3): its late steps (``t ~ 1e-3``, ``h ~ 8e-9``, where
    ``T - t`` differs from the lattice step by ~3e-11 of it) are taken in the compiled loop:
    all but a few dozen of ~173,500 (before the clock, 26,000 went to the Python loop), with
    ``e`` within 5e-10 of the Mittag-Leffler value."""
    counted = spy_adaptive_loop(monkeypatch, kad, "small_pece_loop")
    counted["py"] = False
    law = Fractional(1e5, 10.0, 0.3)
    res = rebound_module.rebound(law, 0.01, 1.0, rtol=1e-10)
    assert res.nsteps > 150_000 and res.nsteps - counted["steps"] < 100, (res.nsteps, counted["steps"])
    assert abs(res.restitution - analytic_rebound(law, 0.01, 1.0).restitution) < 5e-10
