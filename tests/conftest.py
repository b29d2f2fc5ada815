"""Shared test helpers: independent references (mpmath) for the solver tests, and the
hypothesis profiles.

Hypothesis profiles (no deadline in any: no test may pass or fail on timing):

* ``ci``: derandomized (the same examples on every run), no example database, loaded when
  the environment variable ``CI`` is set (``.ci/run`` sets it);
* ``dev`` (default otherwise): random exploration, a new draw on every run;
* ``explore``: random, 20 times the examples: ``pytest --hypothesis-profile=explore``.

Each property test states its budget as ``n_examples(n)``: ``n`` in ``ci`` and ``dev``, 20 n in
``explore``. Cases that must always run are ``@example``s.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os

import numpy as np
from hypothesis import settings

_BASE = 100  # a profile's max_examples relative to this scales every test's budget
settings.register_profile(
    "ci", derandomize=True, database=None, max_examples=_BASE, deadline=None, print_blob=True
)
settings.register_profile("dev", max_examples=_BASE, deadline=None)
settings.register_profile("explore", max_examples=20 * _BASE, deadline=None)
# --hypothesis-profile (applied by hypothesis' plugin after this import) overrides this choice
settings.load_profile("ci" if os.environ.get("CI") else "dev")


def n_examples(n: int) -> int:
    """A property test's number of examples, ``n`` scaled by the loaded profile."""
    return max(1, n * settings.default.max_examples // _BASE)


def assert_same_run(r1, r2) -> None:
    """Two :class:`fode.FodeResult` of the same run, bit for bit: status, message, the counts
    (nsteps, nrejected, nfev), the grid, the values and the events (for the compiled loops against
    the Python loop they mirror)."""
    counts = ("status", "message", "nsteps", "nrejected", "nfev")
    assert [getattr(r1, k) for k in counts] == [getattr(r2, k) for k in counts]
    assert np.array_equal(r1.t, r2.t) and np.array_equal(r1.y, r2.y)
    assert (r1.t_events is None) == (r2.t_events is None)
    if r1.t_events is not None:
        for a, b in zip(r1.t_events, r2.t_events, strict=True):
            assert np.array_equal(a, b)
        for a, b in zip(r1.y_events, r2.y_events, strict=True):
            assert np.array_equal(a, b)


def assert_close_run(r1, r2, rtol: float = 1e-13) -> None:
    """Two :class:`fode.FodeResult` of the same run to ``rtol``, relative to the second run's
    largest ``|t|`` (the grid, the events' times) and largest ``|y|`` (the values, the events'
    values); the status and the counts exactly. For a compiled loop against the Python loop
    where the loop takes a landing step, whose off-lattice factors are the C library's
    ``exp``/``expm1`` (numpy's may differ in the last bit)."""
    counts = ("status", "message", "nsteps", "nrejected", "nfev")
    assert [getattr(r1, k) for k in counts] == [getattr(r2, k) for k in counts]
    t_scale = float(np.max(np.abs(r2.t))) if r2.t.size else 1.0
    y_scale = float(np.max(np.abs(r2.y))) if r2.y.size else 1.0

    def close(a, b, scale):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape
        if a.size:
            assert float(np.max(np.abs(a - b))) <= rtol * scale, (float(np.max(np.abs(a - b))), scale)

    close(r1.t, r2.t, t_scale)
    close(r1.y, r2.y, y_scale)
    assert (r1.t_events is None) == (r2.t_events is None)
    if r1.t_events is not None:
        for a, b in zip(r1.t_events, r2.t_events, strict=True):
            close(a, b, t_scale)
        for a, b in zip(r1.y_events, r2.y_events, strict=True):
            close(a, b, y_scale)


@contextlib.contextmanager
def compiled_loop_off(monkeypatch, module, factory: str):
    """Within the block, ``fode.solve``'s compiled adaptive loops are off (numba switched off for
    them, ``module.factory`` makes no loop): the Python loop takes every step, the reference the
    loops are compared with."""
    from fode.solvers.kernels import adaptive_small

    with monkeypatch.context() as m:
        m.setattr(adaptive_small, "ENABLED", False)
        m.setattr(module, factory, lambda eng, specs, py=False: None)
        yield


def spy_adaptive_loop(monkeypatch, module, factory: str) -> dict:
    """Route ``fode.solve``'s compiled adaptive loop through a spy: ``module.factory`` (such as
    ``adaptive_small.small_pece_loop``) is replaced by a factory whose loops run their source as
    Python while ``state["py"]`` is true (compiled otherwise). The returned ``state`` counts the
    steps and rejections the loop takes and its calls, keeps the engine (``eng``) and, for each call
    that returned before a landing (not one the back-off skipped), the distance to that landing
    time and the longest step (``landings``; for a call that took the landing itself,
    ``LANDED``, the landing step's length and the longest step)."""
    from fode.solvers.kernels import adaptive_small

    state: dict = {"py": True, "steps": 0, "rejected": 0, "calls": 0, "landings": []}
    make = getattr(module, factory)

    def spying(eng, specs, py=False):
        state["eng"] = eng
        loop = make(eng, specs, py=state["py"])
        if loop is None:
            return None
        run = loop.run

        def counting(eng, ctrl, h_next, stop, streak, h_max):
            out = run(eng, ctrl, h_next, stop, streak, h_max)
            state["steps"] += loop.steps
            state["rejected"] += out[1]
            state["calls"] += 1
            if loop.reason == adaptive_small.LANDING:  # (SKIPPED where the back-off made no call)
                state["landings"].append((stop - eng.t_now, h_max))
            elif loop.reason == adaptive_small.LANDED:
                state["landings"].append((float(eng.L[eng.n - 1]), h_max))
            return out

        loop.run = counting
        return loop

    monkeypatch.setattr(module, factory, spying)
    return state


@functools.cache
def ml_ref(z: float, alpha: float, beta: float = 1.0, dps: int = 30) -> float:
    """E_{alpha,beta}(z) from the mpmath reference (independent of fode's fast code)."""
    from fode.verification.reference import mittag_leffler_mp

    return float(mittag_leffler_mp(z, alpha, beta, 1, dps=dps))


def eoc(errors) -> np.ndarray:
    """Empirical orders for step halving."""
    e = np.asarray(errors, dtype=float)
    return np.log2(e[:-1] / e[1:])


def ml_negative_quad(x: float, a: float) -> float:
    """E_a(-x), 0 < a <= 0.1, x > 0: mpmath quadrature of
    E_a(-x) = sin(a pi)/(a pi) int_0^inf exp(-(u x)^(1/a)) / (u^2 + 2 u cos(a pi) + 1) du,
    from E_a(-t^a) = int_0^inf e^(-r t) K_a(r) dr with K_a(r) = r^(a-1) sin(a pi) / (pi (r^(2a)
    + 2 r^a cos(a pi) + 1)) (Gorenflo-Mainardi) and u = r^a. exp(-(u x)^(1/a)) is a step of
    width ~ a at u = 1/x, resolved by breakpoints; beyond (1 + 60 a)/x it is below exp(-e^50)."""
    # (u x)^(1/a) amplifies the working precision's relative error by 1/a: 20 digits beyond it
    import mpmath as mp

    with mp.workdps(20 + math.ceil(-math.log10(a))):
        x, a = mp.mpf(x), mp.mpf(a)
        c, inv, uc = mp.cos(a * mp.pi), 1 / a, 1 / x
        pts = [0, uc * (1 - 8 * a), uc * (1 - a), uc, uc * (1 + a), uc * (1 + 8 * a), uc * (1 + 60 * a)]
        val = mp.quad(lambda u: mp.exp(-((u * x) ** inv)) / (u * u + 2 * u * c + 1), pts)
        return float(mp.sin(a * mp.pi) / (a * mp.pi) * val)


class StepLimit(Exception):
    """Raised by :func:`record_controller`'s controller past its ``limit`` of recorded steps."""


def record_controller(m, loop_name: str, limit: int | None = None) -> tuple[list, dict]:
    """Under the monkeypatch context ``m``: the adaptive controller's inputs step by step (each
    accepted and rejected step's length and error norm, ``("a" | "r", h, err)``) and the steps
    that the engine's quiet loop ``_Engine.<loop_name>`` takes and those it hands back
    (``{"steps": ..., "held": ...}``), for the numpy path's quiet loops against the Python loop.
    With ``limit``, the run stops with :class:`StepLimit` once it has recorded more steps (a
    perturbed run that shrinks its steps need not run to its end to differ)."""
    from fode.solvers import adaptive as ad
    from fode.solvers.control import PIController

    seen: list = []
    loop = {"steps": 0, "held": 0}
    accept, reject, run = PIController.accept, PIController.reject, getattr(ad._Engine, loop_name)

    def check() -> None:
        if limit is not None and len(seen) > limit:
            raise StepLimit(f"more than {limit} steps")

    def accepting(self, h, err):
        seen.append(("a", h, err))
        check()
        return accept(self, h, err)

    def rejecting(self, h, err, order=None):
        seen.append(("r", h, err))
        check()
        return reject(self, h, err, order)

    def running(self, *args):
        n = self.n
        out = run(self, *args)
        loop["steps"] += self.n - n
        loop["held"] += out[-1] is not None
        return out

    m.setattr(PIController, "accept", accepting)
    m.setattr(PIController, "reject", rejecting)
    m.setattr(ad._Engine, loop_name, running)
    return seen, loop


def general_run(monkeypatch, loop_name: str, solve, options: dict) -> tuple[object, list]:
    """The run ``solve(**options)`` with every step in solve_adaptive's loop (``QUIET_STEPS``
    off, the quiet loop ``_Engine.<loop_name>`` never reached) and its controller's inputs
    (:func:`record_controller`)."""
    from fode.solvers import adaptive as ad

    with monkeypatch.context() as m:
        m.setattr(ad, "QUIET_STEPS", False)
        seen, _ = record_controller(m, loop_name)
        m.setattr(ad._Engine, loop_name, None)  # (never reached without QUIET_STEPS)
        res = solve(**options)
    return res, seen


def edited_method(cls, name: str, old: str, new: str):
    """``cls.name`` (a method of a class of ``fode.solvers.adaptive``) compiled from its source
    with ``old`` replaced by ``new`` (present at least once): a perturbed operation."""
    import __future__

    import inspect
    import textwrap

    from fode.solvers import adaptive as ad

    src = textwrap.dedent(inspect.getsource(getattr(cls, name)))
    assert old in src, old
    space = dict(vars(ad))
    flags = __future__.annotations.compiler_flag
    exec(compile(src.replace(old, new), f"<edited {name}>", "exec", flags=flags, dont_inherit=True), space)
    return space[name]


def forced_three(t, y):
    """A nonlinear, forced three-component right-hand side (orders 1, 0.6, 0.6 in the compiled
    adaptive loops' tests; a numba function compiles it unchanged)."""
    out = np.empty(3)
    out[0] = -y[0] + 0.5 * y[1]
    out[1] = -y[1] * y[0] + np.cos(3.0 * t)
    out[2] = y[1] - y[2] ** 3
    return out


def assert_loop_gives_general(monkeypatch, loop_name: str, general, solve, options: dict):
    """The run ``solve(**options)`` with the quiet loop ``_Engine.<loop_name>`` against
    ``general(monkeypatch, solve, options)`` (the run without it, and its controller's inputs):
    the same run bit for bit and the same length and error norm at every accepted and rejected
    step (:func:`record_controller`); returns the run and the loop's counts."""
    with monkeypatch.context() as m:
        seen, loop = record_controller(m, loop_name)
        fast = solve(**options)
    want, seen_want = general(monkeypatch, solve, options)
    assert_same_run(fast, want)
    assert seen == seen_want
    return fast, loop


def needs_numba(py: bool) -> None:
    """Skip a compiled-loop case (``py`` False) where numba (the fast extra) is not installed;
    the cases that run the loop's source as Python run everywhere."""
    import pytest

    from fode.solvers.kernels.jit import numba_enabled

    if not py and not numba_enabled():
        pytest.skip("numba not installed (the fast extra)")


def loop_rhs(fun, py: bool):
    """``fun`` as a loop test passes it: itself where the loop's source runs as Python (``py``),
    else compiled by numba with the rhs signature the compiled loops take."""
    if py:
        return fun
    import numba

    return numba.njit("float64[::1](float64, float64[::1])")(fun)
