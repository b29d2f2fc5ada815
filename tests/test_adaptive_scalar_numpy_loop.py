"""The quiet steps of a one-component run on the numpy path (``fode.solvers.adaptive._Engine.
_quiet_scalar``: ``pece`` or ``pi-rect``, no starting correction, no events, no compiled loop) give
the same runs, bit for bit and step by step, as the Python loop taking every step
(``QUIET_STEPS = False``: ``_Engine._attempt_scalar`` and ``commit``)."""

from __future__ import annotations
import __future__

import inspect
import textwrap

import numpy as np
import pytest

import fode
from fode.solvers import adaptive as ad
from fode.solvers.control import PIController
from fode.verification import exact as ex


@pytest.fixture(autouse=True)
def _numpy_path(monkeypatch):
    monkeypatch.setenv("FODE_NO_NUMBA", "1")


def _relax(a=0.5, method="pece", **options):
    p = ex.relaxation(a)
    return fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, **options)


def _forced(a=0.7, jump=False, events=None, **options):
    def fun(t, y):
        return -y + ((1.0 if t < 0.3 else -2.0) if jump else np.cos(3.0 * t))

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


def _recorded(m) -> tuple[list, dict]:
    """The controller's inputs, step by step (each accepted and rejected step's length and error
    norm), and the steps _quiet_scalar takes and those it hands back (rejected)."""
    seen: list = []
    loop = {"steps": 0, "held": 0}
    accept, reject, run = PIController.accept, PIController.reject, ad._Engine._quiet_scalar

    def accepting(self, h, err):
        seen.append(("a", h, err))
        return accept(self, h, err)

    def rejecting(self, h, err, order=None):
        seen.append(("r", h, err))
        return reject(self, h, err, order)

    def running(self, *args):
        n = self.n
        out = run(self, *args)
        loop["steps"] += self.n - n
        loop["held"] += out[1] is not None
        return out

    m.setattr(PIController, "accept", accepting)
    m.setattr(PIController, "reject", rejecting)
    m.setattr(ad._Engine, "_quiet_scalar", running)
    return seen, loop


def _general(monkeypatch, solve, options) -> tuple[object, list]:
    """The run with every step in solve_adaptive's loop (no quiet loop)."""
    with monkeypatch.context() as m:
        m.setattr(ad, "QUIET_STEPS", False)
        seen, _ = _recorded(m)
        m.setattr(ad._Engine, "_quiet_scalar", None)  # (never reached without QUIET_STEPS)
        res = solve(**options)
    return res, seen


def _same(fast, want) -> None:
    for key in ("status", "nsteps", "nrejected", "nfev"):
        assert getattr(fast, key) == getattr(want, key), key
    assert np.array_equal(fast.t, want.t) and np.array_equal(fast.y, want.y)
    if want.t_events is not None:
        for a, b in zip(fast.t_events, want.t_events, strict=True):
            assert np.array_equal(a, b)


@pytest.mark.parametrize(("solve", "options"), CASES)
def test_scalar_loop_gives_the_general_run_step_by_step(monkeypatch, solve, options):
    """Every case's run and every step's length and error norm equal those of the run without
    the loop; the loop takes most steps where it applies (no event), and in
    the run with a jump (rejections) hands the steps it rejects to the Python loop."""
    with monkeypatch.context() as m:
        seen, loop = _recorded(m)
        fast = solve(**options)
    want, seen_want = _general(monkeypatch, solve, options)
    _same(fast, want)
    assert seen == seen_want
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
        seen, loop = _recorded(m)
        fast = _relax(**options)
    want, seen_want = _general(monkeypatch, _relax, options)
    _same(fast, want)
    assert seen == seen_want and loop["steps"] == 0


def _edited(cls, name: str, old: str, new: str):
    """``cls.name`` compiled from its source with ``old`` replaced by ``new`` (once at least)."""
    src = textwrap.dedent(inspect.getsource(getattr(cls, name)))
    assert old in src, old
    space = dict(vars(ad))
    flags = __future__.annotations.compiler_flag
    exec(compile(src.replace(old, new), f"<edited {name}>", "exec", flags=flags, dont_inherit=True), space)
    return space[name]


@pytest.mark.parametrize(
    ("old", "new"),
    [
        # the loop's usual commit: the moments' decay rounded once more
        ("U *= fac[3][0]", "U *= fac[3][0] * (1.0 + 2.0**-52)"),
        # the loop's usual commit: the last interval's f kept as the one before it
        ("self._s_fprev, self._s_h, self._s_j = self._s_f, hj, j", "self._s_h, self._s_j = hj, j"),
        # the loop's node: the history clock's offset after the step dropped
        ("self.clock = offset", "self.clock = 0.0"),
        # the loop's usual commit: the interval leaving the window read one node late
        ("dot(F[n - 2 : n, 0], out=tmp)", "dot(F[n - 1 : n + 1, 0], out=tmp)"),
    ],
)
def test_a_perturbed_operation_is_seen(monkeypatch, old, new):
    """The comparison above sees one operation of the loop done otherwise: the steps' lengths
    or error norms (or the run) then differ."""
    options = {"rtol": 1e-6, "atol": 1e-6, "t_eval": [0.1, 0.35, 0.6, 1.0], "max_step": 0.004}
    want, seen_want = _general(monkeypatch, _relax, options)
    with monkeypatch.context() as m:
        m.setattr(ad._Engine, "_quiet_scalar", _edited(ad._Engine, "_quiet_scalar", old, new))
        seen, loop = _recorded(m)
        fast = _relax(**options)
    assert loop["steps"] > 0
    assert seen != seen_want or not np.array_equal(fast.y, want.y)
