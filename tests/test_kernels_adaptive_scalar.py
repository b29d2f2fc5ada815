"""fode.solvers.kernels.adaptive_scalar: the compiled adaptive loop of a one-component pece run.

The loop's source run as Python (no numba needed) and the numba-compiled loop (skipped without
numba) must give the Python scalar path's run (``_Engine._attempt_scalar``, its commit and the
PI controller) exactly: the same steps, rejections, evaluations, status and events, and the same
values bit for bit. That the loop really takes the steps (and rejections) is checked by counting
them. Accuracy is checked against the Mittag-Leffler solution of ``D^0.5 y = -y``,
``E_0.5(-t^0.5) = erfcx(t^0.5)`` (scipy).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from conftest import assert_close_run, assert_same_run, compiled_loop_off, spy_adaptive_loop
from scipy.special import erfcx

import fode
import fode.solvers.kernels.adaptive_scalar as ksc
import fode.solvers.kernels.adaptive_small as kad
from fode.solvers.kernels import numba_enabled


def relax(t, y):  # D^a y = -y: y0 E_a(-t^a)
    out = np.empty(1)
    out[0] = -y[0]
    return out


def forced(t, y):  # smooth forcing, nonlinear
    out = np.empty(1)
    out[0] = -y[0] - 0.5 * y[0] ** 3 + math.sin(3.0 * t) + t
    return out


def wave(t, y):  # a forced relaxation that crosses zero (events, rejections at loose tolerances)
    out = np.empty(1)
    out[0] = -2.0 * y[0] + math.cos(8.0 * t)
    return out


def kick(t, y):  # forcing that jumps at t = 0.4 (the jump test's hand-back)
    out = np.empty(1)
    out[0] = -y[0] + (1.0 if t < 0.4 else -3.0)
    return out


def _zero(t, y):
    return y[0]


_zero.fode_component = 0  # type: ignore[attr-defined]
_zero.terminal = True  # type: ignore[attr-defined]
_zero.direction = -1.0  # type: ignore[attr-defined]


# name: (fun, y0, alpha, t_end, options); rtol of the runs through the Python source, of the
# compiled runs
PROBLEMS = {
    "relax-a0.3": (relax, 1.0, 0.3, 2.0, {}),
    "relax-a0.5": (relax, 1.0, 0.5, 1.0, {}),
    "relax-a0.8": (relax, 2.0, 0.8, 4.0, {}),
    "forced": (forced, 0.5, 0.6, 3.0, {}),
    "t_eval": (forced, 0.5, 0.6, 3.0, {"t_eval": [0.25, 0.5, 1.7, 3.0]}),
    "order-1": (forced, 0.5, 1.0, 3.0, {"t_eval": [1.0, 3.0]}),
    "terminal-event": (wave, 1.0, 0.7, 5.0, {"events": _zero}),
    "rejections": (wave, 1.0, 0.7, 5.0, {"rtol": 1e-3, "atol": 1e-6}),
    "jump": (kick, 0.0, 0.6, 1.0, {}),
}
PY_RTOL = 1e-5
COMPILED_RTOL = 1e-8


def _solve(name, fun, rtol):
    _, y0, alpha, t_end, options = PROBLEMS[name]
    # (the plain rule unless a case asks for the correction, whatever the default)
    options = {"rtol": rtol, "atol": 1e-9, "starting_correction": False} | options
    return fode.solve(fun, (0.0, t_end), [y0], alpha, method="pece", **options)


@pytest.fixture
def counted(monkeypatch):
    """The one-component loop :func:`ksc.scalar_pece_loop` spied on (:func:`conftest.spy_adaptive_loop`)."""
    return spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")


def _python_run(monkeypatch, name, fun, rtol):
    """The Python scalar path (no compiled loop)."""
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        return _solve(name, fun, rtol)


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_reference_loop_gives_the_python_run(counted, monkeypatch, name):
    """The loop's source run as Python takes most steps and gives the scalar path's run."""
    fun = PROBLEMS[name][0]
    looped = _solve(name, fun, PY_RTOL)
    assert counted["steps"] >= 0.6 * looped.nsteps, (counted, looped.nsteps)
    assert_same_run(looped, _python_run(monkeypatch, name, fun, PY_RTOL))


def test_reference_loop_is_accurate(counted):
    """D^0.5 y = -y against y0 E_0.5(-t^0.5) = y0 erfcx(t^0.5) on the whole grid."""
    res = _solve("relax-a0.5", relax, 1e-6)
    assert counted["steps"] > 0.9 * res.nsteps
    assert np.max(np.abs(res.y[0] - erfcx(np.sqrt(res.t)))) < 2e-6


def test_rejections_and_events_go_through_the_loop(counted, monkeypatch):
    """The loose run rejects inside the loop; the terminal event stops the run where the Python
    path stops it (the loop hands the step with the root back)."""
    res = _solve("rejections", wave, PY_RTOL)
    assert counted["rejected"] >= 1 and res.nrejected >= counted["rejected"]
    counted["steps"] = 0
    res = _solve("terminal-event", wave, PY_RTOL)
    assert res.status == 1 and counted["steps"] > 0.6 * res.nsteps
    assert res.t[-1] == res.t_events[0][0] and abs(res.y[0, -1]) < 1e-12


def test_unmarked_event_takes_the_python_loop(counted):
    """An event without a mark leaves every step to Python."""

    def unmarked(t, y):
        return y[0]

    res = fode.solve(wave, (0.0, 5.0), [1.0], 0.7, method="pece", rtol=1e-5, events=unmarked)
    assert counted["calls"] == 0 and res.success


def _capped_runs(counted, monkeypatch, name, fun, rtol):
    """``max_step`` a third of the free run's longest step: the capped run takes most steps in
    the loop, keeps every step within the cap (the engine's whole grid) and is the Python
    path's run bit for bit."""
    _, y0, alpha, t_end, _ = PROBLEMS[name]

    def run(**kw):
        return fode.solve(fun, (0.0, t_end), [y0], alpha, method="pece", rtol=rtol, atol=1e-9, **kw)

    cap = float(np.max(np.diff(run().t))) / 3.0
    counted["steps"] = 0
    capped = run(max_step=cap)
    assert capped.success and counted["steps"] >= 0.8 * capped.nsteps
    steps = np.diff(capped.t)
    assert np.max(steps) <= cap * (1.0 + 1e-12) and np.max(steps) > 0.5 * cap
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = run(max_step=cap)
    assert_same_run(capped, plain)


@pytest.mark.parametrize("name", ["relax-a0.5", "forced", "order-1"])
def test_reference_loop_under_max_step(counted, monkeypatch, name):
    """The loop's source run as Python under ``max_step`` (:func:`_capped_runs`)."""
    _capped_runs(counted, monkeypatch, name, PROBLEMS[name][0], PY_RTOL)


def test_other_methods_take_the_python_loop(counted):
    """pi-rect and pi-trap runs of one component never enter the loop."""
    for method in ("pi-rect", "pi-trap"):
        res = fode.solve(relax, (0.0, 1.0), [1.0], 0.5, method=method, rtol=1e-5)
        assert res.success
    assert counted["calls"] == 0


# -- compiled (numba) -----------------------------------------------------------------------
needs_numba = pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")


def _njit(fun):
    import numba

    return numba.njit("float64[::1](float64, float64[::1])")(fun)


@needs_numba
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_compiled_loop_gives_the_python_run(counted, monkeypatch, name):
    """A numba fun: the compiled loop takes most steps and gives the scalar path's run."""
    fun = _njit(PROBLEMS[name][0])
    counted["py"] = False
    looped = _solve(name, fun, COMPILED_RTOL)
    assert counted["steps"] >= 0.8 * looped.nsteps, (counted, looped.nsteps)
    if name == "rejections":
        assert counted["rejected"] >= 1
    assert_same_run(looped, _python_run(monkeypatch, name, fun, COMPILED_RTOL))


@needs_numba
@pytest.mark.parametrize("name", ["relax-a0.5", "forced", "order-1"])
def test_compiled_loop_under_max_step(counted, monkeypatch, name):
    """The compiled loop under ``max_step`` (:func:`_capped_runs`), a numba ``fun``."""
    counted["py"] = False
    _capped_runs(counted, monkeypatch, name, _njit(PROBLEMS[name][0]), 1e-7)


@needs_numba
def test_compiled_loop_is_accurate(counted):
    """D^0.5 y = -y at rtol 1e-8: erfcx(t^0.5) on the whole grid, almost every step compiled."""
    counted["py"] = False
    res = _solve("relax-a0.5", _njit(relax), 1e-8)
    assert counted["steps"] > 0.99 * res.nsteps
    assert np.max(np.abs(res.y[0] - erfcx(np.sqrt(res.t)))) < 2e-8


def _window_runs(counted, monkeypatch, fun, rtol):
    """relax-a0.3 at ``rtol``: its first steps are shorter than ``min_lag`` (a window of several
    intervals, absorbed by the Python loop between calls, :data:`ksc.ABSORB`); the loop takes
    every step, the landing on ``t_end`` too (and the first one: :meth:`ksc.ScalarPeceLoop.first`,
    its row missing from the lattice table, which grows, and the trials taken again), and the
    run is the Python path's (bit for bit through the loop's source, to 1e-13 compiled: the
    landing's exponentials are the C library's). Returns the run and the engine."""
    res = _solve("relax-a0.3", fun, rtol)
    eng = counted["eng"]
    lag = 1e-6 * 2.0  # (the run's min_lag before any narrowing: 1e-6 of the span)
    assert np.sum(np.diff(res.t) < lag) >= 4  # (the window held several intervals)
    assert counted["steps"] == res.nsteps, (counted, res.nsteps)
    plain = _python_run(monkeypatch, "relax-a0.3", fun, rtol)
    assert_close_run(res, plain) if not counted["py"] else assert_same_run(res, plain)
    assert np.max(np.abs(res.y - plain.y)) <= 1e-13  # (the brief's measure)
    return res, eng


@pytest.mark.parametrize("rtol", [1e-4, 1e-8])
def test_reference_loop_takes_the_window_of_several_intervals(counted, monkeypatch, rtol):
    """:func:`_window_runs` through the loop's Python source; at rtol 1e-8 the window is
    narrowed too (``min_lag`` shortened between calls, the kernel widened)."""
    _, eng = _window_runs(counted, monkeypatch, relax, rtol)
    assert eng.min_lag < 1e-6 * 2.0 or rtol > 1e-8


@needs_numba
@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8])
def test_compiled_loop_takes_the_window_of_several_intervals(counted, monkeypatch, rtol):
    """:func:`_window_runs` through the compiled loop."""
    counted["py"] = False
    _, eng = _window_runs(counted, monkeypatch, _njit(relax), rtol)
    assert eng.min_lag < 1e-6 * 2.0 or rtol > 1e-8


@pytest.mark.parametrize("py", [True, False])
@pytest.mark.parametrize(
    ("options", "python_steps", "in_loop"),
    [
        ({}, 0, True),  # every step, the landing on t_end too
        ({"t_eval": [1e-9, 0.5, 1.0]}, 1, False),  # a first trial lands on 1e-9 (Python); 0.5, 1.0 the loop's
        ({"first_step": 1e-4}, 1, None),  # a given first step: the Python loop's
        ({"starting_correction": True}, 1, True),  # the corrected loop: all but the landing
    ],
)
def test_the_first_step_goes_through_the_loop(counted, monkeypatch, py, options, python_steps, in_loop):
    """The loop takes the first step (its trial steps, :meth:`ksc.ScalarPeceLoop.first`) where
    the Python loop would select it with no landing and no off-lattice trial; elsewhere it
    hands it back untouched. Either way the run is the Python path's (bit for bit through the
    loop's source, to 1e-13 compiled: :func:`conftest.assert_close_run`)."""
    if not py and not numba_enabled():
        pytest.skip("numba not installed (the fast extra)")
    fun = relax if py else _njit(relax)
    counted["py"] = py
    calls = []
    first = ksc.ScalarPeceLoop.first

    def spying(self, *args):
        out = first(self, *args)
        calls.append((self.steps, self.reason))
        return out

    monkeypatch.setattr(ksc.ScalarPeceLoop, "first", spying)

    def run():  # (the plain rule but in the corrected case, whatever the default)
        kw = {"starting_correction": False} | options
        return fode.solve(fun, (0.0, 1.0), [1.0], 0.5, method="pece", rtol=1e-6, atol=1e-9, **kw)

    res = run()
    if python_steps is not None:
        assert counted["steps"] == res.nsteps - python_steps, (counted, res.nsteps)
    assert (calls[0][0] > 0) == in_loop if calls else in_loop is None
    if in_loop is False:
        assert calls == [(0, ksc.FIRST)]
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        (assert_same_run if py else assert_close_run)(res, run())


def test_window_constant_is_the_engines():
    """The loop's window bound is the engine's (one constant)."""
    from fode.solvers import adaptive

    assert adaptive._WINDOW_MAX == ksc.WINDOW_MAX == 4


@needs_numba
def test_compiled_twin_takes_the_loop(counted, monkeypatch):
    """A plain fun with a compiled twin (the parameter rides along in the argument)."""
    import numba

    @numba.njit("float64[::1](float64, float64[::1])")
    def twin(t, x):
        out = np.empty(1)
        out[0] = -x[1] * x[0]
        return out

    def fun(t, y):
        return np.array([-1.5 * y[0]])

    fun.fode_compiled = (twin, np.array([1.5]))  # type: ignore[attr-defined]
    counted["py"] = False
    runs = [fode.solve(fun, (0.0, 2.0), [1.0], 0.4, method="pece", rtol=1e-7)]
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        runs.append(fode.solve(fun, (0.0, 2.0), [1.0], 0.4, method="pece", rtol=1e-7))
    assert counted["steps"] > 0.9 * runs[0].nsteps
    assert_same_run(*runs)


@needs_numba
def test_no_numba_variable_switches_the_loop_off(counted, monkeypatch):
    """FODE_NO_NUMBA=1: every step in the Python loop."""
    counted["py"] = False
    monkeypatch.setenv("FODE_NO_NUMBA", "1")
    res = _solve("relax-a0.5", _njit(relax), 1e-6)
    assert counted["calls"] == 0 and res.success


def _scalar_law(t, x):
    """``f = -k y + c y^2 + b cos(w t)`` of ``x = (y, k, c, b, w)``, written once for the Python
    path (run as Python) and its compiled twin."""
    out = np.empty(1)
    y = x[0]
    out[0] = -x[1] * y + x[2] * y * y + x[3] * math.cos(x[4] * t)
    return out


def _random_runs(monkeypatch, seed, twin, counted, digits=8.0):
    """A seeded one-component problem (order in (0.2, 1), or 1; damping, a small quadratic
    term, forcing; rtol 1e-3 to 10^-digits; t_eval; a marked event on y) run through the loop
    and through the Python path."""
    rng = np.random.default_rng(seed)
    alpha = 1.0 if rng.random() < 0.2 else float(rng.uniform(0.2, 1.0))
    extra = np.array(
        [rng.uniform(0.5, 4.0), rng.uniform(-0.3, 0.3), rng.standard_normal(), rng.uniform(0.5, 8.0)]
    )

    def fun(t, y):
        return _scalar_law(t, np.concatenate([y, extra]))

    fun.fode_compiled = (twin, extra)  # type: ignore[attr-defined]
    rtol = float(10.0 ** -rng.uniform(3, digits))
    y0 = [float(rng.standard_normal())]
    t_eval = np.sort(rng.uniform(0.0, 3.0, 3))
    opts = {
        "rtol": rtol,
        "atol": 1e-9,
        "t_eval": t_eval,
        "events": _zero_crossing,
        "starting_correction": False,
    }
    runs = [fode.solve(fun, (0.0, 3.0), y0, alpha, method="pece", **opts)]
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        runs.append(fode.solve(fun, (0.0, 3.0), y0, alpha, method="pece", **opts))
    # (a step whose rejections look like a jump of f leaves the steps to Python until past it)
    assert counted["steps"] > 0.25 * runs[0].nsteps, (counted, runs[0].nsteps, alpha, rtol)
    (assert_same_run if counted["py"] else assert_close_run)(*runs)  # (compiled: the landings' exp)
    return runs[0], counted["rejected"]


def _zero_crossing(t, y):
    return y[0]


_zero_crossing.fode_component = 0  # type: ignore[attr-defined]


@pytest.mark.parametrize("seed", range(4))
def test_reference_loop_on_random_problems(counted, monkeypatch, seed):
    """:func:`_random_runs` through the loop's Python source."""
    _random_runs(monkeypatch, seed, _scalar_law, counted, digits=6.0)


@needs_numba
@pytest.mark.parametrize("seed", range(16))
def test_compiled_loop_on_random_problems(counted, monkeypatch, seed):
    """:func:`_random_runs` through the compiled loop (one compiled twin for every seed)."""
    counted["py"] = False
    _random_runs(monkeypatch, seed, _compiled_law(), counted)


@functools.cache
def _compiled_law():
    return _njit(_scalar_law)


def test_arguments_are_checked_before_the_unchecked_call(counted, monkeypatch):
    """The compiled overload is called without numba's type checks only with C-contiguous
    arrays of the signature's types: a strided, int or 2-D array where the loop wants another
    sends the call through the dispatcher."""
    seen = {}
    make = ksc.ScalarPeceLoop._arguments

    def grab(self, eng, memory):
        seen["args"] = make(self, eng, memory)
        return seen["args"]

    monkeypatch.setattr(ksc.ScalarPeceLoop, "_arguments", grab)
    _solve("relax-a0.5", relax, 1e-4)
    args, kinds = list(seen["args"]), ksc.ScalarPeceLoop.kinds
    assert len(args) == len(kinds) and kad.as_signed(tuple(args), kinds)
    for i, bad in (
        (1, np.arange(20.0)[::2]),
        (3, np.zeros(10)),
        (4, np.zeros(10)),
        (2, np.zeros(10, dtype=np.int64)),
    ):
        wrong = list(args)
        wrong[i] = bad
        assert not kad.as_signed(tuple(wrong), kinds), i


@needs_numba
def test_a_call_with_the_last_signed_arrays_is_not_checked_again(counted, monkeypatch):
    """A loop called again on the arrays :func:`kad.as_signed` passed for its last call skips
    the check; a call with a new array (the node arrays doubled, the window narrowed) is checked
    again. relax-a0.3 at rtol 1e-8 calls the loop again after each absorb and each doubling."""
    log: list = []
    check, make = kad.as_signed, ksc.ScalarPeceLoop._arguments

    def counting(args, kinds):
        log[-1][1] = True
        return check(args, kinds)

    def arguments(self, eng, memory):
        args = make(self, eng, memory)
        log.append([args, False])
        return args

    monkeypatch.setattr(kad, "as_signed", counting)
    monkeypatch.setattr(ksc.ScalarPeceLoop, "_arguments", arguments)
    counted["py"] = False
    res = _solve("relax-a0.3", _njit(relax), 1e-8)
    assert res.success and log[0][1]
    pairs = zip(log[1:], log[:-1], strict=True)
    changed = [any(a is not b for a, b in zip(new, old, strict=True)) for (new, _), (old, _) in pairs]
    assert [checked for _, checked in log[1:]] == changed
    assert changed.count(False) >= 2 and changed.count(True) >= 4


def test_signed_constants_keep_their_kind():
    """A constant array the loops pass (:func:`kad.signed_constant`) passes :func:`kad.as_signed`
    without a look only where its own kind is asked for; only C-contiguous float or int arrays
    can be registered."""
    f1 = kad._NO_EVENTS[3]  # (a registered f8 1-D constant)
    f8, i8 = np.dtype(np.float64), np.dtype(np.int64)
    assert kad.as_signed((f1,), ((f8, 1),))
    assert not kad.as_signed((f1,), ((i8, 1),)) and not kad.as_signed((f1,), ((f8, 2),))
    for bad in (np.arange(10.0)[::2], np.zeros(3, dtype=bool), [0.0]):
        with pytest.raises(ValueError, match="signed constants"):
            kad.signed_constant(bad)  # type: ignore[arg-type]


def test_a_signed_constant_is_held_so_its_id_is_never_reused(monkeypatch):
    """A registered array outlives every other reference to it: were it freed, a new array
    (a strided view, say, which the compiled loops must never receive as C-contiguous) could take
    its ``id`` and pass :func:`kad.as_signed` unchecked."""
    import gc
    import weakref

    monkeypatch.setattr(kad, "_SIGNED_CONSTANTS", {})
    monkeypatch.setattr(kad, "_SIGNED_HELD", [])
    a = kad.signed_constant(np.zeros(8))
    alive = weakref.ref(a)
    del a
    gc.collect()
    assert alive() is not None and id(alive()) in kad._SIGNED_CONSTANTS
