"""fode.solvers.kernels.adaptive_small: the system loop takes the first step and doubles full node
arrays in its call.

The first step's trial steps (:func:`fode.solvers.control.select_first_step`) are taken by the
loop (:meth:`kad.SmallPeceLoop.first`), and full node arrays are doubled between calls of the
loop without a Python step (:meth:`kad.SmallPeceLoop._call`), and the loop takes the landing on
``t_end`` (:data:`kad.LANDED`), so a run without other landings takes every step in one call. Where a case is not covered (a trial
that lands or lies off the lattice, a value that is not finite, a tolerance scale of 0, a given
``first_step``, events) the loop hands the first step back untouched. Either way the run is the
Python loop's bit for bit through the loop's source as Python, and to 1e-13 compiled (where numba
is installed: the landing's exponentials are the C library's, :func:`conftest.assert_close_run`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import (
    assert_close_run,
    assert_same_run,
    compiled_loop_off,
    forced_three,
    loop_rhs,
    needs_numba,
    spy_adaptive_loop,
)

import fode
import fode.solvers.kernels.adaptive_small as kad
from fode.solvers import adaptive


def rising(t, y):  # D^1.5 y = -y: reduced to y' = v, D^0.5 v = -y (a lone half)
    out = np.empty(1)
    out[0] = -y[0]
    return out


three = forced_three  # orders 1, 0.6, 0.6: nonlinear, forced


def mixed(t, y):  # orders 1.5 and 0.5 coupled: a half with another fractional component
    out = np.empty(2)
    out[0] = -y[0] + 0.3 * y[1]
    out[1] = -y[1] + np.sin(2.0 * t)
    return out


def cliff(t, y):  # D^0.6 y = -y, z' = y, f not finite from t = 1e-6 (the first trials reach it)
    out = np.empty(2)
    out[0] = -y[0] if t < 1e-6 else math.nan
    out[1] = y[0]
    return out


# name: (fun, y0, alpha, t_span)
PROBLEMS = {
    "rising": (rising, [[1.0], [0.0]], 1.5, (0.0, 1.0)),
    "three": (three, [1.0, 0.5, -0.2], [1.0, 0.6, 0.6], (0.0, 0.5)),
    "mixed": (mixed, [[1.0, 0.5], [0.2, 0.0]], [1.5, 0.5], (0.0, 1.0)),
}


_needs, _fun = needs_numba, loop_rhs


@pytest.fixture
def counted(monkeypatch):
    """The system loop spied on (:func:`conftest.spy_adaptive_loop`), and its first-step calls:
    ``firsts`` holds ``(steps, reason)`` of each."""
    state = spy_adaptive_loop(monkeypatch, kad, "small_pece_loop")
    state["firsts"] = []
    first = kad.SmallPeceLoop.first

    def spying(self, *args):
        out = first(self, *args)
        state["firsts"].append((self.steps, self.reason))
        return out

    monkeypatch.setattr(kad.SmallPeceLoop, "first", spying)
    return state


def _solve(name, fun, rtol, **options):
    _, y0, alpha, span = PROBLEMS[name]
    return fode.solve(fun, span, y0, alpha, method="pece", rtol=rtol, atol=1e-8, **options)


@pytest.mark.parametrize("py", [True, False])
@pytest.mark.parametrize(
    ("name", "rtol"),
    # (mixed at 1e-6 steps below min_lag after its first step: a window of several intervals)
    [
        (name, rtol)
        for name in sorted(PROBLEMS)
        for rtol in (1e-3, 1e-4, 1e-6)
        if (name, rtol) != ("mixed", 1e-6)
    ],
)
def test_every_step_and_the_landing_go_through_one_call(counted, monkeypatch, py, rtol, name):
    """The first step, the quiet steps, the doublings of the node arrays (from 256 nodes: the
    runs at 1e-6 pass it) and the landing on ``t_end`` (its rejections too) in one call of the
    loop. The run is the Python loop's (:func:`_same`)."""
    _needs(py)
    counted["py"] = py
    fun = _fun(PROBLEMS[name][0], py)
    res = _solve(name, fun, rtol)
    assert res.success
    assert counted["firsts"] == [(res.nsteps, kad.LANDED)], (counted["firsts"], res.nsteps)
    assert counted["steps"] == res.nsteps and counted["calls"] == 1, (counted, res.nsteps)
    assert counted["rejected"] == res.nrejected
    if rtol == 1e-6:
        assert res.nsteps > 256  # (the engine's first arrays hold 256 nodes: doubled in the call)
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        _same(py, res, _solve(name, fun, rtol))


def _same(py, res, plain):
    """The loop's run against the Python loop's: bit for bit through its source as Python, to
    1e-13 compiled (:func:`conftest.assert_close_run`)."""
    (assert_same_run if py else assert_close_run)(res, plain)


@pytest.mark.parametrize("py", [True, False])
def test_doubled_arrays_are_written_by_the_next_call(counted, monkeypatch, py):
    """Full node arrays are doubled by the engine (``_Engine.grow``) between calls, and the loop
    writes the new ones: the engine's arrays hold the whole grid, the Python loop's."""
    _needs(py)
    counted["py"] = py
    grown = []
    grow = adaptive._Engine.grow

    def growing(self):
        grown.append(self.t.size)
        grow(self)

    monkeypatch.setattr(adaptive._Engine, "grow", growing)
    fun = _fun(three, py)
    res = _solve("three", fun, 1e-6)
    assert grown == [256, 512, 1024] and res.nsteps > 1024
    assert counted["calls"] == 1 and counted["steps"] == res.nsteps
    eng = counted["eng"]
    assert eng.t.size == 2048 and np.array_equal(eng.t[: eng.n + 1], res.t)
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        _same(py, res, _solve("three", fun, 1e-6))


@pytest.mark.parametrize("py", [True, False])
@pytest.mark.parametrize(
    ("case", "firsts"),
    [
        ("t_eval", [(0, kad.FIRST)]),  # a first trial lands on 1e-9: Python's selection
        ("first_step", []),  # a given first step: the Python loop's
        ("events", []),  # events: the Python loop's first step (its event test)
        ("not_finite", [(0, kad.FIRST)]),  # a trial's f is NaN: Python's smaller trials
        ("zero_scale", [(0, kad.FIRST)]),  # y_0 = 0 with atol = 0: the array path's step
        ("off_lattice", [(0, kad.FIRST)]),  # t0 = 1e8: the trials' ends rounded off the lattice
    ],
)
def test_uncovered_first_steps_are_handed_back(counted, monkeypatch, py, case, firsts):
    """Where the first step is not the loop's it returns from the first node with nothing changed
    (:data:`kad.FIRST`) or is not asked; the run is the Python loop's bit for bit."""
    _needs(py)
    counted["py"] = py
    if case == "not_finite":
        fun = _fun(cliff, py)

        def run():
            return fode.solve(fun, (0.0, 1.0), [1.0, 0.0], [0.6, 1.0], method="pece", rtol=1e-4)

    elif case == "zero_scale":
        fun = _fun(three, py)

        def run():
            return fode.solve(
                fun, (0.0, 0.5), [0.0, 0.5, -0.2], [1.0, 0.6, 0.6], method="pece", rtol=1e-4, atol=0.0
            )

    elif case == "off_lattice":
        fun = _fun(three, py)

        def run():
            return fode.solve(
                fun, (1e8, 1e8 + 0.5), [1.0, 0.5, -0.2], [1.0, 0.6, 0.6], method="pece", rtol=1e-4
            )

    else:
        fun = _fun(three, py)

        def marked(t, y):
            return y[0] - 0.0

        marked.fode_component = 0  # type: ignore[attr-defined]
        options = {
            "t_eval": {"t_eval": [1e-9, 0.25, 0.5]},
            "first_step": {"first_step": 1e-4},
            "events": {"events": marked},
        }[case]

        def run():
            return _solve("three", fun, 1e-4, **options)

    res = run()
    assert counted["firsts"] == firsts, counted["firsts"]
    if case == "not_finite":  # (the run fails where f is NaN, after its first step)
        assert res.status == -1 and res.nsteps > 0
    else:  # (the later steps: the loop's)
        assert res.success and counted["steps"] > 0.5 * res.nsteps, (counted, res.nsteps)
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        _same(py, res, run())
