"""fode.solvers.kernels.adaptive_small: the compiled adaptive loop of a small pece system.

The loop's source run as Python (no numba needed) and the numba-compiled loop (skipped without
numba) must give the numpy path's run exactly: the same steps, rejections, evaluations and
events, and the same values (bit for bit: every sum is formed in the same order, the products
with the exponential moments by the same BLAS). That the loop really takes the steps is
checked by counting them (a test that could not fail otherwise). Accuracy itself is checked
against references from other sources: the Mittag-Leffler solution of ``D^0.5 y = -y``
(``erfcx``, scipy) and the rebound's restitution coefficient from
:func:`fode.contact.analytic.analytic_rebound` (mpmath).
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
from conftest import assert_close_run, assert_same_run, compiled_loop_off, forced_three, spy_adaptive_loop
from scipy.special import erfcx

import fode
import fode.solvers.kernels.adaptive_small as kad
from fode.contact import Fractional, LinearSpringDashpot
from fode.contact.analytic import analytic_rebound
from fode.solvers.kernels import numba_enabled

rebound_module = importlib.import_module("fode.contact.rebound")


three = forced_three  # orders 1, 0.6, 0.6: nonlinear, forced


def relax2(t, y):  # D^0.5 y = -y twice (the Mittag-Leffler reference), one of them order 1 too
    out = np.empty(2)
    out[0] = -y[0]
    out[1] = -y[1]
    return out


def rising(t, y):  # D^1.5 y = -y: reduced to y' = v, D^0.5 v = -y (the lift of orders > 1)
    out = np.empty(1)
    out[0] = -y[0]
    return out


def jump(t, y):  # forcing that jumps at t = 0.3 (the jump test's rejections)
    out = np.empty(2)
    out[0] = -y[0] + (1.0 if t < 0.3 else -2.0)
    out[1] = y[0] - y[1]
    return out


def swing(t, y):  # a damped oscillation crossing zero: events on a component
    out = np.empty(2)
    out[0] = y[1]
    out[1] = -20.0 * y[0] - 0.5 * y[1]
    return out


def _crossing(t, y):
    return y[0]


_crossing.fode_component = 0  # type: ignore[attr-defined]
_crossing.direction = -1.0  # type: ignore[attr-defined]


def _energy(t, y):
    return 0.5 * y[0] ** 2 - 0.1 * y[1]


_energy.fode_form = ((0.5, 0, 2), (-0.1, 1, 1))  # type: ignore[attr-defined]

# name: (fun, y0, alpha, t_end, options)
PROBLEMS = {
    "three": (three, [1.0, 0.5, -0.2], [1.0, 0.6, 0.6], 0.5, {}),
    "relax2": (relax2, [1.0, 2.0], [0.5, 0.5], 2.0, {"t_eval": [0.5, 1.0, 2.0]}),
    "rising": (rising, [[1.0], [0.0]], 1.5, 1.0, {}),
    "jump": (jump, [0.0, 0.0], [0.7, 1.0], 0.6, {}),
    "swing": (swing, [1.0, 0.0], [1.0, 0.8], 1.0, {"events": _crossing}),
    "swing-energy": (swing, [1.0, 0.0], [1.0, 0.8], 1.0, {"events": _energy}),
    "swing-order-1": (swing, [1.0, 0.0], [1.0, 1.0], 1.0, {"events": _energy}),
}


#: the tolerances of the runs through the loop's Python source and through the compiled loop
PY_RTOL = 1e-4
COMPILED_RTOL = {"swing": 1e-6, "swing-energy": 1e-6, "swing-order-1": 1e-6}


def _solve(name, fun, rtol):
    _, y0, alpha, t_end, options = PROBLEMS[name]
    return fode.solve(fun, (0.0, t_end), y0, alpha, method="pece", rtol=rtol, atol=1e-8, **options)


@pytest.fixture
def counted(monkeypatch):
    """The system loop :func:`kad.small_pece_loop` spied on (:func:`conftest.spy_adaptive_loop`)."""
    return spy_adaptive_loop(monkeypatch, kad, "small_pece_loop")


def _numpy_run(monkeypatch, name, fun, rtol):
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        return _solve(name, fun, rtol)


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_reference_loop_gives_the_numpy_run(counted, monkeypatch, name):
    """The loop's source run as Python takes most steps and gives the numpy path's run."""
    fun = PROBLEMS[name][0]
    looped = _solve(name, fun, PY_RTOL)
    assert counted["steps"] >= 0.6 * looped.nsteps, (counted, looped.nsteps)
    assert_same_run(looped, _numpy_run(monkeypatch, name, fun, PY_RTOL))


def test_runs_sharing_loop_constants_keep_their_own_values(counted, monkeypatch):
    """Runs on one order setup share the loop's constant arguments (``kad._loop_constants``);
    each keeps its own initial values (``y0``, the ``v0`` of a half y of order 1.5) and ``atol``."""
    for y0, atol in (([[1.0], [0.0]], 1e-8), ([[0.5], [0.8]], 1e-7), ([[1.0], [0.0]], 1e-8)):
        looped = fode.solve(rising, (0.0, 1.0), y0, 1.5, method="pece", rtol=PY_RTOL, atol=atol)
        with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
            want = fode.solve(rising, (0.0, 1.0), y0, 1.5, method="pece", rtol=PY_RTOL, atol=atol)
        assert_same_run(looped, want)
    assert counted["steps"] > 0


def test_half_with_zero_atol_takes_the_loop(counted, monkeypatch):
    """``D^1.5 y = -y``, ``y'(0) = 0``, ``atol = 0``: the v of the half is not stepped and stays 0
    (its tolerance scale 0), which must not send the run off the float paths (v is out of the
    norm); the loop takes most steps, gives the numpy run, and meets the Mittag-Leffler solution
    (``fode.verification.exact``, mpmath)."""
    from fode.verification.exact import relaxation

    looped = fode.solve(rising, (0.0, 1.0), [[1.0], [0.0]], 1.5, method="pece", rtol=1e-6, atol=0.0)
    assert counted["steps"] >= 0.6 * looped.nsteps, (counted, looped.nsteps)
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        want = fode.solve(rising, (0.0, 1.0), [[1.0], [0.0]], 1.5, method="pece", rtol=1e-6, atol=0.0)
    assert_same_run(looped, want)
    exact = relaxation(1.5).exact(looped.t)[0]
    assert np.max(np.abs(looped.y[0] - exact) / np.abs(exact)) < 1e-6


def test_reference_loop_is_accurate(counted):
    """D^0.5 y = -y against the Mittag-Leffler solution y0 E_0.5(-t^0.5) = y0 erfcx(t^0.5) at the
    t_eval times."""
    res = _solve("relax2", relax2, 1e-6)
    assert counted["steps"] > 0.8 * res.nsteps
    exact = erfcx(np.sqrt(res.t))
    assert np.max(np.abs(res.y[0] - exact)) < 2e-6
    assert np.max(np.abs(res.y[1] - 2.0 * exact)) < 4e-6


def test_jump_and_rejections_go_through_the_loop(counted, monkeypatch):
    """The jump case rejects inside the loop and returns to Python at the jump."""
    res = _solve("jump", jump, PY_RTOL)
    assert res.nrejected >= 2 and counted["calls"] >= 2
    assert_same_run(res, _numpy_run(monkeypatch, "jump", jump, PY_RTOL))


def test_wrong_event_mark_takes_the_python_loop(counted):
    """An event marked as a component that it is not leaves every step to the Python loop."""

    def shifted(t, y):
        return y[0] - 0.25

    shifted.fode_component = 0  # type: ignore[attr-defined]
    _, y0, alpha, t_end, _ = PROBLEMS["swing"]
    res = fode.solve(swing, (0.0, t_end), y0, alpha, method="pece", rtol=1e-5, events=shifted)
    assert counted["calls"] == 0 and res.success


def test_capped_lattice_step_rounds_as_python():
    """The loop's lattice snap: Python's ``round`` (half to even) of ``log(h) / q``, and the index
    below where the nearest lattice step exceeds the cap (seeded random steps and caps)."""
    rng = np.random.default_rng(7)
    q = 0.0123
    for h, cap in zip(10.0 ** rng.uniform(-9, 1, 400), 10.0 ** rng.uniform(-9, 1, 400), strict=True):
        h = min(h, cap)  # (the loop's proposals are capped first)
        nearest = round(math.log(h) / q)
        j, hj = kad.capped_lattice_step(h, q, cap)
        assert j == (nearest if math.exp(nearest * q) <= cap else nearest - 1)
        assert hj == math.exp(j * q) and hj <= cap
    for u, even in ((2.5, 2), (3.5, 4), (-2.5, -2), (-3.5, -4)):  # exact halves (q = 1)
        assert math.log(math.exp(u)) == u and kad.capped_lattice_step(math.exp(u), 1.0, math.inf)[0] == even


def _capped_runs(counted, monkeypatch, name, fun, rtol, t_eval=None):
    """``max_step`` through the loop: a free run, then two caps that bind (a third of the free
    run's longest step, and a value 0.7 of the way from one lattice step ``exp(j q)`` to the next
    in ``log h``, where the nearest lattice step of the capped proposal lies above the cap);
    each capped run takes steps in the loop, lands (or hands landings back) only within the cap,
    gives the numpy path's run (bit for bit through the loop's source, to 1e-13 compiled:
    :func:`conftest.assert_close_run`) and keeps every step (the engine's whole grid, ``t_eval``
    or not) within the cap."""
    _, y0, alpha, t_end, options = PROBLEMS[name]
    if t_eval is not None:
        options = {**options, "t_eval": t_eval}

    def run(**kw):
        counted["steps"] = 0
        counted["landings"] = []
        res = fode.solve(fun, (0.0, t_end), y0, alpha, method="pece", rtol=rtol, atol=1e-8, **options, **kw)
        eng = counted["eng"]
        return res, np.diff(eng.t[: eng.n + 1]), eng.lattice_q, counted["steps"]

    _, free_steps, q, _ = run()
    longest = float(np.max(free_steps))
    caps = [longest / 3.0]
    if q is not None:  # (every order 1: no lattice)
        j = math.floor(math.log(longest / 2.0) / q)
        caps.append(math.exp((j + 0.7) * q))
    for cap in caps:
        res, steps, _, looped = run(max_step=cap)
        assert res.success and looped >= 0.6 * res.nsteps, (cap, looped, res.nsteps)
        # the loop lands (or hands a landing back) only where the Python loop lands: within max_step
        assert counted["landings"] and all(gap <= h_max == cap for gap, h_max in counted["landings"])
        assert np.max(steps) <= cap * (1.0 + 1e-12) and np.max(steps) > 0.5 * cap
        if q is not None and cap != caps[0]:  # the lattice step below the cap, not the nearest one
            assert np.max(steps) == pytest.approx(math.exp((j + 0.0) * q), rel=1e-9)
        with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
            plain = fode.solve(
                fun, (0.0, t_end), y0, alpha, method="pece", rtol=rtol, atol=1e-8, max_step=cap, **options
            )
        (assert_same_run if counted["py"] else assert_close_run)(res, plain)


@pytest.mark.parametrize("name", ["three", "relax2", "rising", "jump", "swing-energy", "swing-order-1"])
def test_reference_loop_under_max_step(counted, monkeypatch, name):
    """The loop's source run as Python under ``max_step`` (:func:`_capped_runs`)."""
    _capped_runs(counted, monkeypatch, name, PROBLEMS[name][0], PY_RTOL)


@pytest.mark.parametrize("name", ["relax2", "swing-order-1"])
def test_reference_loop_lands_within_max_step(counted, monkeypatch, name):
    """Many landing times (60 seeded ``t_eval`` times) under ``max_step``: some steps end within
    5 % of a landing time that is farther than the cap, where the Python loop does not land
    (it snaps below the cap); the loop must not hand those back as landings, and the run stays
    the numpy path's (:func:`_capped_runs`)."""
    t_end = PROBLEMS[name][3]
    t_eval = np.sort(np.random.default_rng(3).uniform(0.0, t_end, 60))
    _capped_runs(counted, monkeypatch, name, PROBLEMS[name][0], PY_RTOL, t_eval=t_eval)


# -- compiled (numba) -----------------------------------------------------------------------
needs_numba = pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")


@needs_numba
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_compiled_loop_gives_the_numpy_run(counted, monkeypatch, name):
    """A numba fun: the compiled loop takes most steps and gives the numpy path's run."""
    import numba

    fun = numba.njit(PROBLEMS[name][0])
    counted["py"] = False
    rtol = COMPILED_RTOL.get(name, 1e-7)
    looped = _solve(name, fun, rtol)
    assert counted["steps"] >= 0.6 * looped.nsteps, (counted, looped.nsteps)
    assert_same_run(looped, _numpy_run(monkeypatch, name, fun, rtol))


@needs_numba
@pytest.mark.parametrize("name", ["three", "relax2", "rising", "jump", "swing-energy", "swing-order-1"])
def test_compiled_loop_under_max_step(counted, monkeypatch, name):
    """The compiled loop under ``max_step`` (:func:`_capped_runs`), a numba ``fun``."""
    import numba

    counted["py"] = False
    _capped_runs(counted, monkeypatch, name, numba.njit(PROBLEMS[name][0]), PY_RTOL)


@needs_numba
@pytest.mark.parametrize(
    ("alpha", "gravity"), [(0.2, 9.81), (0.3, 0.0), (0.4, 0.0), (None, 0.0), (None, 9.81)]
)
def test_compiled_rebound(counted, monkeypatch, alpha, gravity):
    """An error-controlled rebound takes its steps in the compiled loop (the law's compiled
    twin), with the numpy path's steps and values, and e within 1e-7 of the Mittag-Leffler
    value (the closed form for the linear law, ``alpha`` None; under gravity it has none)."""
    counted["py"] = False
    law = Fractional(1e5, 10.0, alpha) if alpha is not None else LinearSpringDashpot(1e5, 10.0)
    fast = rebound_module.rebound(law, 0.01, 1.0, gravity=gravity, rtol=1e-8)
    assert counted["steps"] > 0.95 * fast.nsteps
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        plain = rebound_module.rebound(law, 0.01, 1.0, gravity=gravity, rtol=1e-8)
    assert (fast.nsteps, fast.nrejected, fast.nfev) == (plain.nsteps, plain.nrejected, plain.nfev)
    assert fast.restitution == plain.restitution and fast.contact_time == plain.contact_time
    assert np.array_equal(fast.t, plain.t) and np.array_equal(fast.overlap, plain.overlap)
    ref = analytic_rebound(law, 0.01, 1.0, gravity=gravity)
    if ref is not None:
        assert abs(fast.restitution - ref.restitution) < 1e-7


@needs_numba
def test_no_numba_variable_switches_the_loop_off(counted, monkeypatch):
    """FODE_NO_NUMBA=1: every step in the Python loop (the numpy path)."""
    import numba

    counted["py"] = False
    monkeypatch.setenv("FODE_NO_NUMBA", "1")
    res = _solve("three", numba.njit(three), 1e-6)
    assert counted["calls"] == 0 and res.success


def _linear(t, x):
    """``f = A y + b cos(w t)`` of ``x = (y, A row by row, b, w)`` (``m`` from the length of
    ``x``: ``m + m^2 + m + 1``), written once for the numpy path (run as Python) and its compiled
    twin."""
    m = int(round(math.sqrt(x.size)))  # m^2 + 2 m + 1 = (m + 1)^2
    m -= 1
    out = np.empty(m)
    w = x[x.size - 1]
    for i in range(m):
        s = x[m + m * m + i] * math.cos(w * t)
        for k in range(m):
            s += x[m + i * m + k] * x[k]
        out[i] = s
    return out


@needs_numba
@pytest.mark.parametrize("seed", range(12))
def test_compiled_loop_on_random_linear_systems(counted, monkeypatch, seed):
    """Random damped linear systems of 2 to 4 components (orders drawn from 1 and (0.2, 1),
    forcing, tolerances 1e-3 to 1e-7, t_eval, an event on a component) through a compiled twin:
    the numpy path's run bit for bit."""
    import numba

    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 5))
    alpha = np.where(rng.random(m) < 0.3, 1.0, rng.uniform(0.2, 1.0, m))
    A = -np.diag(rng.uniform(0.5, 3.0, m)) + 0.5 * rng.standard_normal((m, m))
    extra = np.concatenate([A.ravel(), rng.standard_normal(m), [rng.uniform(0.5, 6.0)]])
    twin = numba.njit(_linear)

    def fun(t, y):
        return _linear(t, np.concatenate([y, extra]))

    fun.fode_compiled = (twin, extra)  # type: ignore[attr-defined]

    def event(t, y):
        return y[0]

    event.fode_component = 0  # type: ignore[attr-defined]
    rtol = float(10.0 ** -rng.uniform(3, 7))
    y0 = rng.standard_normal(m)
    t_eval = np.sort(rng.uniform(0.0, 2.0, 3))
    counted["py"] = False

    def run():
        return fode.solve(
            fun, (0.0, 2.0), y0, alpha, method="pece", rtol=rtol, atol=1e-9, t_eval=t_eval, events=event
        )

    runs = [run()]
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        runs.append(run())
    assert counted["steps"] > 0.5 * runs[0].nsteps, (counted, runs[0].nsteps)
    assert_same_run(*runs)


# -- the factor tables a thread's runs share ----------------------------------------------------
def _span_moving_k_lo() -> float:
    """A span whose kernel (the engine's: ``min_lag = 1e-6 span``, the kernel tolerance of the
    runs below, rtol 1e-5 and atol 1e-8) has the size of span 1's and another first node."""
    from fode.solvers.history.soe import run_kernel_tolerance, soe_nodes

    tol = run_kernel_tolerance(1e-5, 1e-8, [1.0, 0.5])

    def kernel(span):
        return soe_nodes(1e-6 * span, span * (1.0 + 1e-12) + 1e-6 * span, tol)

    one = kernel(1.0)
    for x in np.linspace(0.1, 3.0, 30):
        span = math.exp(x * one.du)
        if kernel(span).size == one.size and kernel(span).k_lo != one.k_lo:
            return span
    raise AssertionError("no span moves k_lo alone")


@pytest.mark.parametrize("py", [True, pytest.param(False, marks=needs_numba)])
def test_factor_tables_shared_by_a_threads_runs_are_keyed_by_the_kernel(counted, monkeypatch, py):
    """The loops of a thread's runs share factor tables per lattice and kernel
    (:func:`kad._thread_slot_tables`): a run again on its kernel takes the tables it filled, and
    a run after a run whose kernel starts at another node (the same size) is the same run bit for
    bit as on tables of its own (with ``k_lo`` left out of the key it reads the other kernel's
    rows)."""
    import threading

    counted["py"] = py
    fun = relax2
    if not py:
        import numba

        fun = numba.njit(relax2)

    def run(span):
        return fode.solve(fun, (0.0, span), [1.0, 0.5], 0.5, method="pece", rtol=1e-5, atol=1e-8)

    monkeypatch.setattr(kad, "_THREAD", threading.local())
    fresh = run(1.0)
    assert counted["steps"] > 0.5 * fresh.nsteps
    ((E, A, tab_j),) = kad._THREAD.tables.values()
    held = int(np.sum(tab_j != kad._OFF))
    assert_same_run(run(1.0), fresh)
    ((E2, _, tab_j2),) = kad._THREAD.tables.values()
    assert E2 is E and int(np.sum(tab_j2 != kad._OFF)) == held > 10
    monkeypatch.setattr(kad, "_THREAD", threading.local())
    run(_span_moving_k_lo())
    assert_same_run(run(1.0), fresh)
    assert len(kad._THREAD.tables) == 2
