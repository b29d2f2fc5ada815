"""The unrolled float path of small pece systems (``fode.solvers.adaptive._unrolled_small``):
order-1 components and at most one fractional group (a rebound's contact phase, the contact
system), whose usual steps it takes, give the same runs bit for bit as the general float path
(``_Engine._attempt_small`` and ``commit``), here switched on by leaving ``_m_unrolled`` unset.
The numpy path throughout (``FODE_NO_NUMBA=1``: the compiled loops would take the quiet steps)."""

from __future__ import annotations

import numpy as np
import pytest

import fode
from fode.contact import Fractional, LinearSpringDashpot
from fode.contact.rebound import rebound
from fode.solvers import adaptive as ad
from fode.verification import exact as ex


@pytest.fixture(autouse=True)
def _numpy_path(monkeypatch):
    monkeypatch.setenv("FODE_NO_NUMBA", "1")


def _counted(monkeypatch) -> dict:
    """Count the steps the unrolled path takes (wrapping the function each engine binds)."""
    calls = {"steps": 0}
    make = ad._unrolled_small

    def counting(*key):
        step = make(*key)
        calls["twin"] = key[1]  # (whether fun's float twin is called, FLOAT_TWIN)

        def run(*args):
            calls["steps"] += 1
            return step(*args)

        return run

    monkeypatch.setattr(ad, "_unrolled_small", counting)
    return calls


def _without(monkeypatch) -> None:
    """The general float path: engines built without the unrolled step."""
    init = ad._Engine.__init__

    def without(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self._m_unrolled = None

    monkeypatch.setattr(ad._Engine, "__init__", without)


def _contact_system(**options):
    p = next(q for q in ex.catalogue() if q.name == "contact-system-a0.5")
    return fode.solve(p.fun, p.t_span, p.y0, p.alpha, method="pece", **options)


def _same_solve(fast, want) -> None:
    for key in ("status", "nsteps", "nrejected", "nfev"):
        assert getattr(fast, key) == getattr(want, key), key
    assert np.array_equal(fast.t, want.t) and np.array_equal(fast.y, want.y)
    for a, b in zip(fast.t_events or [], want.t_events or [], strict=True):
        assert np.array_equal(a, b)
    for a, b in zip(fast.y_events or [], want.y_events or [], strict=True):
        assert np.array_equal(a, b)


def _event(t, y):
    return y[0] - 0.05  # (z crosses 0.05 once on [0, 1])


CONTACT_CASES = [
    {"rtol": 1e-6, "atol": 1e-6},
    {"rtol": 1e-8, "atol": 1e-8, "t_eval": np.linspace(0.0, 1.0, 7)},
    {"rtol": 1e-5, "atol": 1e-7, "events": _event, "corrector_iterations": 1},
]


@pytest.mark.parametrize("options", CONTACT_CASES)
def test_contact_system_unrolled_gives_the_general_run(monkeypatch, options):
    """``z' = v``, ``v' = (F - K w)/m``, ``D^0.5 w = v`` (catalogue): the unrolled path takes
    nearly every step, and the run (nodes, values, counts, events, ``t_eval`` landings) is the
    general float path's, bit for bit."""
    with monkeypatch.context() as m:
        calls = _counted(m)
        fast = _contact_system(**options)
    assert fast.status == 0 and fast.nrejected > 0 and not calls["twin"]
    assert calls["steps"] > 0.9 * fast.nsteps, (calls, fast.nsteps)
    with monkeypatch.context() as m:
        _without(m)
        want = _contact_system(**options)
    _same_solve(fast, want)
    if "events" in options:
        assert len(fast.t_events[0]) == 1


def _same_rebound(fast, want) -> None:
    for key in ("restitution", "contact_time", "max_overlap", "status", "nsteps", "nrejected", "nfev"):
        assert getattr(fast, key) == getattr(want, key), key
    for key in ("t", "overlap", "overlap_rate", "force"):
        assert np.array_equal(getattr(fast, key), getattr(want, key)), key


@pytest.mark.parametrize(
    ("law", "gravity", "rtol"),
    [
        (Fractional(1e5, 10.0, 0.3), 0.0, 1e-8),
        (Fractional(1e5, 10.0, 0.2), 9.81, 1e-6),
        (LinearSpringDashpot(1e5, 10.0), 9.81, 1e-7),
    ],
)
def test_rebound_unrolled_gives_the_general_run(monkeypatch, law, gravity, rtol):
    """The error-controlled rebound (contact phase ``(z, zdot, w)`` of orders ``(1, 1, 1 - a)``,
    or ``(z, zdot)`` of the linear law; its release and peak events; ``fun``'s float twin in place
    of ``fun``, ``FLOAT_TWIN``): the unrolled path takes
    nearly every step, with rejections among them (the fractional ones), and the result is the general float path's,
    bit for bit."""
    with monkeypatch.context() as m:
        calls = _counted(m)
        fast = rebound(law, 0.01, 1.0, gravity=gravity, rtol=rtol)
    assert fast.released and calls["steps"] > 0.9 * fast.nsteps, (calls, fast.nsteps)
    assert calls["twin"]  # (the rebound's fun carries its float twin)
    assert fast.nrejected > 0 or isinstance(law, LinearSpringDashpot)  # (the linear run rejects none)
    with monkeypatch.context() as m:
        _without(m)
        want = rebound(law, 0.01, 1.0, gravity=gravity, rtol=rtol)
    _same_rebound(fast, want)


def _step_by_step(monkeypatch) -> dict:
    """Take every step the unrolled path takes on the general path too, from the same state,
    and record where the two differ (``y``, ``f``, the estimate, the scales, the norm, ``nfev``);
    the run goes on with the general path's step."""
    seen: dict = {"compared": 0, "differ": []}
    attempt = ad._Engine.attempt

    def both(self, T, j=None, h=None):
        unrolled = self._m_unrolled
        if unrolled is None:
            return attempt(self, T, j, h)
        self._m_unrolled = None
        nfev = self.stats.nfev
        want = attempt(self, T, j, h)
        used = self.stats.nfev - nfev
        ran = []

        def marked(*args):
            ran.append(True)
            return unrolled(*args)

        self._m_unrolled = marked
        got = attempt(self, T, j, h)
        self._m_unrolled = unrolled
        if ran:
            seen["compared"] += 1
            same = (
                got.err == want.err
                and got.est == want.est
                and got.lists == want.lists
                and got.ok == want.ok
                and np.array_equal(got.f, want.f)
                and self.stats.nfev - nfev == 2 * used
            )
            if not same:
                seen["differ"].append(self.n)
        self.stats.nfev = nfev + used
        return want

    monkeypatch.setattr(ad._Engine, "attempt", both)
    monkeypatch.setattr(ad, "QUIET_STEPS", False)  # (every step through attempt)
    return seen


@pytest.mark.parametrize("options", CONTACT_CASES[:1])
def test_each_unrolled_step_is_the_general_step(monkeypatch, options):
    """Step by step (not only the run, whose lattice snap of ``h`` hides most changes of the
    estimate): every step of the unrolled path equals the general path's from the same state."""
    with monkeypatch.context() as m:
        seen = _step_by_step(m)
        res = _contact_system(**options)
    assert seen["compared"] > 0.9 * res.nsteps and not seen["differ"], (seen["compared"], seen["differ"][:5])
    with monkeypatch.context() as m:
        seen = _step_by_step(m)
        res = rebound(Fractional(1e5, 10.0, 0.3), 0.01, 1.0, gravity=9.81, rtol=1e-7)
    assert seen["compared"] > 0.9 * res.nsteps and not seen["differ"], (seen["compared"], seen["differ"][:5])


@pytest.mark.parametrize(
    ("old", "new"),
    [
        # the estimate's divided difference, regrouped (one rounding moved)
        ("(g{c} - f{c} - (f{c} - p{c}) * r)", "(g{c} - (f{c} + (f{c} - p{c}) * r))"),
        # the group's window weight of f_(n-1), its + 0.0 of _attempt_small dropped, and m1 regrouped
        ("((h + hprev) * d0 / a - d1 / a1)", "((h + hprev) * (d0 / a) - d1 / a1)"),
        # the corrector's start: the extrapolation's product regrouped
        ("y{c} += c{c} * (f{c} - p{c}) * r", "y{c} += c{c} * ((f{c} - p{c}) * r)"),
    ],
)
def test_a_perturbed_operation_is_seen(monkeypatch, old, new):
    """The step-by-step comparison sees one float operation of the unrolled step done otherwise
    (its source edited before it is compiled): steps then differ (a few only, where the moved
    rounding reaches ``y``, ``f`` or the estimate)."""
    make = ad._unrolled_small.__wrapped__  # (uncached: the edited step is this test's alone)
    compile_ = compile
    edited = {"n": 0}

    def compiling(source, *args, **kwargs):
        lines = source.split("\n")
        for i, line in enumerate(lines):
            for c in range(8):
                target = old.format(c=c)
                if target in line:
                    lines[i] = line.replace(target, new.format(c=c))
                    edited["n"] += 1
        return compile_("\n".join(lines), *args, **kwargs)

    with monkeypatch.context() as m:
        m.setattr(ad, "compile", compiling, raising=False)
        m.setattr(ad, "_unrolled_small", make)
        seen = _step_by_step(m)
        rebound(Fractional(1e5, 10.0, 0.3), 0.01, 1.0, rtol=1e-7)
    assert edited["n"] > 0 and seen["compared"] > 0
    assert seen["differ"], seen["compared"]


def _attempts_counted(monkeypatch) -> dict:
    """Count the steps the driver's loop attempts itself (``_Engine.attempt``)."""
    calls = {"attempts": 0}
    attempt = ad._Engine.attempt

    def counting(self, *args, **kwargs):
        calls["attempts"] += 1
        return attempt(self, *args, **kwargs)

    monkeypatch.setattr(ad._Engine, "attempt", counting)
    return calls


@pytest.mark.parametrize(
    ("law", "gravity", "rtol"),
    [
        (Fractional(1e5, 10.0, 0.3), 0.0, 1e-8),
        (Fractional(1e5, 10.0, 0.2), 9.81, 1e-7),
        (LinearSpringDashpot(1e5, 10.0), 9.81, 1e-7),
    ],
)
def test_quiet_steps_give_the_loop_run(monkeypatch, law, gravity, rtol):
    """The numpy path's quiet steps (``_Engine._quiet_small``: the unrolled steps accepted with no
    event near, committed and controlled outside ``solve_adaptive``'s loop) take nearly every
    step of the rebound (its release and peak events marked components), and the run is the one
    of the loop taking each step itself (``QUIET_STEPS = False``) and of the general float path,
    bit for bit: the release located (e, the contact time), the nodes, the counts. (The linear
    law's energy event is a form, not a component: the loop takes each of its steps.)"""
    with monkeypatch.context() as m:
        calls = _attempts_counted(m)
        fast = rebound(law, 0.01, 1.0, gravity=gravity, rtol=rtol)
    assert fast.released
    if isinstance(law, LinearSpringDashpot):
        assert calls["attempts"] > fast.nsteps
    else:
        assert calls["attempts"] < 0.1 * fast.nsteps, (calls, fast.nsteps)
    with monkeypatch.context() as m:
        calls = _attempts_counted(m)
        m.setattr(ad, "QUIET_STEPS", False)
        loop = rebound(law, 0.01, 1.0, gravity=gravity, rtol=rtol)
    assert calls["attempts"] > fast.nsteps
    _same_rebound(fast, loop)
    with monkeypatch.context() as m:
        _without(m)
        want = rebound(law, 0.01, 1.0, gravity=gravity, rtol=rtol)
    _same_rebound(fast, want)


@pytest.mark.parametrize("options", CONTACT_CASES)
def test_quiet_steps_of_the_contact_system(monkeypatch, options):
    """The contact system (catalogue; rejections, ``t_eval`` landings; an event that is not a
    marked component, which leaves every step to the loop): with and without the quiet steps,
    the same run bit for bit."""
    with monkeypatch.context() as m:
        calls = _attempts_counted(m)
        fast = _contact_system(**options)
    if "events" in options:  # (not marked: the loop takes each step)
        assert calls["attempts"] > fast.nsteps
    else:
        assert calls["attempts"] < 0.5 * fast.nsteps, (calls, fast.nsteps)
    with monkeypatch.context() as m:
        m.setattr(ad, "QUIET_STEPS", False)
        loop = _contact_system(**options)
    _same_solve(fast, loop)


@pytest.mark.parametrize("options", [{"rtol": 1e-8}, {"rtol": 1e-6, "t_eval": np.linspace(0.0, 6.0, 5)}])
def test_quiet_steps_without_a_lattice(monkeypatch, options):
    """Order-1 components alone (``z' = v``, ``v' = -z``: no fractional group, no lattice, the
    step ``t_n + h``): the quiet steps take nearly every step, and the run is the loop's and the
    general float path's, bit for bit; ``z = cos t`` to the tolerance's order."""

    def solve():
        return fode.solve(
            lambda t, y: np.array([y[1], -y[0]]), (0.0, 6.0), [1.0, 0.0], [1.0, 1.0], method="pece", **options
        )

    with monkeypatch.context() as m:
        calls = _attempts_counted(m)
        fast = solve()
    assert fast.status == 0 and calls["attempts"] < 0.2 * fast.nsteps, (calls, fast.nsteps)
    assert abs(fast.y[0, -1] - np.cos(6.0)) < 1e3 * options["rtol"]
    with monkeypatch.context() as m:
        m.setattr(ad, "QUIET_STEPS", False)
        loop = solve()
    _same_solve(fast, loop)
    with monkeypatch.context() as m:
        _without(m)
        want = solve()
    _same_solve(fast, want)
