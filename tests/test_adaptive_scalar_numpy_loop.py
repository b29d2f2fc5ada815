"""The quiet steps of a one-component run on the numpy path (``fode.solvers.adaptive._Engine.
_quiet_scalar``: ``pece`` or ``pi-rect``, no starting correction, no events, no compiled loop) give
the same runs, bit for bit and step by step, as the Python loop taking every step
(``QUIET_STEPS = False``: ``_Engine._attempt_scalar`` and ``commit``)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_loop_gives_general, assert_same_run, edited_method, general_run, record_controller

import fode
from fode.solvers import adaptive as ad
from fode.verification import exact as ex


@pytest.fixture(autouse=True)
def _numpy_path(monkeypatch):
    monkeypatch.setenv("FODE_NO_NUMBA", "1")


def _relax(a=0.5, method="pece", **options):
    # (the plain rule: the quiet loop takes no corrected run, whatever the default)
    if method == "pece":
        options.setdefault("starting_correction", False)
    p = ex.relaxation(a)
    return fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, **options)


def _forced(a=0.7, jump=False, events=None, **options):
    def fun(t, y):
        return -y + ((1.0 if t < 0.3 else -2.0) if jump else np.cos(3.0 * t))

    options.setdefault("starting_correction", False)  # (the plain rule, as _relax)
    return fode.solve(fun, (0.0, 1.0), [0.2], a, method="pece", events=events, **options)


def _crossing(t, y):
    return y[0] - 0.3


CASES = [
    (_relax, {"rtol": 1e-4, "atol": 1e-4}),
    (_relax, {"rtol": 1e-7, "atol": 1e-7}),
    (_relax, {"a": 0.8, "rtol": 1e-6, "atol": 1e-6, "t_eval": [0.25, 0.5, 1.0]}),
    (_relax, {"a": 0.4, "method": "pi-rect", "rtol": 1e-5, "atol": 1e-5}),
    (_forced, {"rtol": 1e-6, "atol": 1e-9, "corrector_iterations": 1}),
    (_forced, {"a": 0.5, "jump": True, "rtol": 1e-6, "atol": 1e-9}),
    (_forced, {"rtol": 1e-6, "atol": 0.0, "max_step": 0.01}),
    (_forced, {"a": 0.6, "rtol": 1e-6, "atol": 1e-9, "events": _crossing}),
    (_forced, {"a": 0.3, "rtol": 1e-8, "atol": 1e-8}),
]


def _general(monkeypatch, solve, options) -> tuple[object, list]:
    """The run with every step in solve_adaptive's loop (no quiet loop)."""
    return general_run(monkeypatch, "_quiet_scalar", solve, options)


@pytest.mark.parametrize(("solve", "options"), CASES)
def test_scalar_loop_gives_the_general_run_step_by_step(monkeypatch, solve, options):
    """Every case's run and every step's length and error norm equal those of the run without
    the loop; the loop takes most steps where it applies (no event), and in
    the run with a jump (rejections) hands the steps it rejects to the Python loop."""
    fast, loop = assert_loop_gives_general(monkeypatch, "_quiet_scalar", _general, solve, options)
    if "events" in options:
        assert loop["steps"] == 0
    else:
        assert loop["steps"] > 0.7 * fast.nsteps, (loop, fast.nsteps)
    if options.get("jump"):
        assert fast.nrejected > 2 and loop["held"] > 0, (fast.nrejected, loop)


def test_a_corrected_run_is_left_to_the_loop(monkeypatch):
    """A run with the starting correction takes no step in the quiet loop, and is unchanged."""
    options = {"rtol": 1e-6, "atol": 1e-6, "starting_correction": True}
    with monkeypatch.context() as m:
        seen, loop = record_controller(m, "_quiet_scalar")
        fast = _relax(**options)
    want, seen_want = _general(monkeypatch, _relax, options)
    assert_same_run(fast, want)
    assert seen == seen_want and loop["steps"] == 0


@pytest.mark.parametrize(
    ("name", "old", "new"),
    [
        # the loop's usual commit: the moments' decay rounded once more
        ("_quiet_scalar", "U *= fac[3][0]", "U *= fac[3][0] * (1.0 + 2.0**-52)"),
        # the loop's usual commit: the last interval's f kept as the one before it
        (
            "_quiet_scalar",
            "self._s_fprev, self._s_h, self._s_j = self._s_f, hj, j",
            "self._s_h, self._s_j = hj, j",
        ),
        # the loop's node (_quiet_node, shared with _quiet_lone): the clock's offset after the step dropped
        ("_quiet_node", "self.clock = offset", "self.clock = 0.0"),
        # the loop's usual commit: the interval leaving the window read one node late
        ("_quiet_scalar", "dot(F[n - 2 : n, 0], out=tmp)", "dot(F[n - 1 : n + 1, 0], out=tmp)"),
        # the loop's target (_quiet_target, shared): the step's end read off a clock at 0
        ("_quiet_target", "clock_step(t, self.clock, hj)", "clock_step(t, 0.0, hj)"),
    ],
)
def test_a_perturbed_operation_is_seen(monkeypatch, name, old, new):
    """The comparison above sees one operation of the loop done otherwise: the steps' lengths
    or error norms (or the run) then differ."""
    options = {"rtol": 1e-6, "atol": 1e-6, "t_eval": [0.1, 0.35, 0.6, 1.0], "max_step": 0.004}
    want, seen_want = _general(monkeypatch, _relax, options)
    with monkeypatch.context() as m:
        m.setattr(ad._Engine, name, edited_method(ad._Engine, name, old, new))
        seen, loop = record_controller(m, "_quiet_scalar")
        fast = _relax(**options)
    assert loop["steps"] > 0
    assert seen != seen_want or not np.array_equal(fast.y, want.y)
