"""The quiet steps of a lone half on the numpy path (``fode.solvers.adaptive._Engine._quiet_lone``:
one user component of an order in (1, 2), ``pece``, no events, no compiled loop) give the same runs,
bit for bit and step by step, as the Python loop's general float path (``_Engine._attempt_small``
and ``commit``, switched on here by leaving ``_m_lone`` unset, which also leaves the loop out)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_loop_gives_general, edited_method, record_controller

import fode
from fode.solvers import adaptive as ad
from fode.verification import exact as ex


@pytest.fixture(autouse=True)
def _numpy_path(monkeypatch):
    monkeypatch.setenv("FODE_NO_NUMBA", "1")


def _relax(**options):
    p = ex.relaxation(1.5)
    return fode.solve(p.fun, p.t_span, p.y0, p.alpha, method="pece", **options)


def _forced(a=1.7, y0=((0.2,), (1.0,)), jump=False, **options):
    def fun(t, y):
        return -y + ((1.0 if t < 0.3 else -2.0) if jump else np.cos(3.0 * t))

    return fode.solve(fun, (0.0, 1.0), [list(r) for r in y0], a, method="pece", **options)


CASES = [
    (_relax, {"rtol": 1e-4, "atol": 1e-4}),
    (_relax, {"rtol": 1e-7, "atol": 1e-7}),
    (_forced, {"rtol": 1e-6, "atol": 1e-9, "t_eval": [0.25, 0.5, 1.0]}),
    (_forced, {"a": 1.3, "y0": ((1.0,), (-0.5,)), "rtol": 1e-6, "atol": 1e-9, "corrector_iterations": 1}),
    (_forced, {"a": 1.5, "y0": ((0.0,), (0.0,)), "jump": True, "rtol": 1e-6, "atol": 1e-9}),
    (_forced, {"rtol": 1e-6, "atol": 0.0, "max_step": 0.01}),
]


def _general(monkeypatch, solve, options) -> tuple[object, list]:
    """The run on the general float path: no ``_m_lone``, so neither the lone step nor its loop."""
    init = ad._Engine.__init__

    def without(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self._m_lone = None

    with monkeypatch.context() as m:
        m.setattr(ad._Engine, "__init__", without)
        seen, _ = record_controller(m, "_quiet_lone")
        m.setattr(ad._Engine, "_quiet_lone", None)  # (never reached without _m_lone)
        res = solve(**options)
    return res, seen


@pytest.mark.parametrize(("solve", "options"), CASES)
def test_lone_half_loop_gives_the_general_run_step_by_step(monkeypatch, solve, options):
    """Every case's run and every step's length and error norm equal the general path's; the
    loop takes most steps, and in the run with a jump (rejections) hands the steps it rejects
    to the Python loop (which takes them on: the same evaluations, counted once)."""
    fast, loop = assert_loop_gives_general(monkeypatch, "_quiet_lone", _general, solve, options)
    assert loop["steps"] > 0.8 * fast.nsteps, (loop, fast.nsteps)
    if options.get("jump"):
        assert fast.nrejected > 2 and loop["held"] > 0, (fast.nrejected, loop)


@pytest.mark.parametrize(
    ("cls", "name", "old", "new"),
    [
        # the estimate's divided difference, regrouped (one rounding moved)
        (ad._Engine, "_lone_step", "(u - f_n - d * r) * ce", "(u - (f_n + d * r)) * ce"),
        # the half's weight of the estimate: its start-layer law's quotient regrouped
        (ad._Engine, "_lone_step", "hcoef * (T - self.t0) ** hpw / h", "hcoef / h * (T - self.t0) ** hpw"),
        # the loop's usual commit: the moments' decay rounded once more
        (ad._Engine, "_quiet_lone", "U *= wide", "U *= wide * (1.0 + 2.0**-52)"),
    ],
)
def test_a_perturbed_operation_is_seen(monkeypatch, cls, name, old, new):
    """The comparison above sees one float operation of the lone step or of its loop's commit
    done otherwise: the steps' error norms (or the run) then differ."""
    want, seen_want = _general(monkeypatch, _relax, {"rtol": 1e-7, "atol": 1e-7})
    with monkeypatch.context() as m:
        m.setattr(cls, name, edited_method(cls, name, old, new))
        seen, loop = record_controller(m, "_quiet_lone")
        fast = _relax(rtol=1e-7, atol=1e-7)
    assert loop["steps"] > 0
    assert seen != seen_want or not np.array_equal(fast.y, want.y)
