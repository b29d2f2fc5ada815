"""The adaptive engine's cached setup (``adaptive._order_setup``): what depends only on the
orders, the span and the SOE history is built once per key and shared by the runs of a
process. A shared setup must be the one a fresh build gives for every part of its key, stay
bounded, and be read-only, so that no run can change what a later run reads.
"""

from __future__ import annotations

import numpy as np
import pytest

import fode
from fode.solvers import adaptive
from fode.solvers.adaptive import _Engine, _order_setup, _Reduced
from fode.solvers.problem import validate_problem


def _engine(alpha, y0, span=1.0, **kw):
    prob = validate_problem(lambda t, y: -y, (0.0, span), y0, alpha)
    system = _Reduced(prob, None)
    return _Engine(system, "pece", system.fun(0.0, system.z0), span=span, **kw)


#: engines that differ from the first in one part of the setup's key each
VARIANTS = {
    "base": dict(alpha=[0.5, 0.5], y0=[1.0, 2.0]),
    "alpha": dict(alpha=[0.5, 0.7], y0=[1.0, 2.0]),
    "order 1 vs 2 (same reduced orders)": dict(alpha=[1.0, 0.5], y0=[[1.0, 2.0], [0.0, 0.0]]),
    "order 2": dict(alpha=[2.0, 0.5], y0=[[1.0, 2.0], [0.0, 0.0]]),
    "n (a half order)": dict(alpha=[1.5], y0=[[1.0], [0.0]]),
    "n (a user order)": dict(alpha=[0.5], y0=[1.0]),
    "span": dict(alpha=[0.5, 0.5], y0=[1.0, 2.0], span=3.0),
    "min_lag": dict(alpha=[0.5, 0.5], y0=[1.0, 2.0], min_lag=1e-4),
    "soe_tol": dict(alpha=[0.5, 0.5], y0=[1.0, 2.0], soe_tol=1e-9),
    "history": dict(alpha=[0.5, 0.5], y0=[1.0, 2.0], history="direct"),
}

FIELDS = (
    "one",
    "groups",
    "whole_group",
    "one_mask",
    "gamma_a",
    "q",
    "q_pow",
    "a_single",
    "stiff_gain",
    "secant_gain",
    "floored",
    "start_coef",
    "start_power",
    "lattice_q",
    "kernel",
    "soe_w",
    "min_lag",
)


def _state(eng: _Engine) -> dict:
    """The engine's setup-derived attributes, as comparable plain values."""
    out = {}
    for name in FIELDS:
        v = getattr(eng, name, None)
        if name == "kernel":
            v = None if v is None else (v.tol, v.du, v.k_lo, v.k_hi, v.lam.tolist())
        elif name == "groups":
            v = [(a, idx if isinstance(idx, slice) else idx.tolist(), g1, g2) for a, idx, g1, g2 in v]
        elif name == "soe_w":
            v = [w.tolist() for w in v] if v is not None else None
        elif isinstance(v, np.ndarray):
            v = (v.dtype.str, v.tolist())
        out[name] = v
    return out


def _fresh(kw) -> dict:
    _order_setup.cache_clear()
    return _state(_engine(**kw))


@pytest.mark.parametrize("name", [k for k in VARIANTS if k != "base"])
def test_each_key_part_gives_its_own_setup(name):
    """Warmed with the base engine's setup, an engine that differs in one part of the key gets
    the setup a fresh build gives it (and the base engine, warmed with the variant, its own)."""
    base, variant = VARIANTS["base"], VARIANTS[name]
    want_base, want_variant = _fresh(base), _fresh(variant)
    assert want_base != want_variant  # (the part matters)
    _order_setup.cache_clear()
    _engine(**base)
    assert _state(_engine(**variant)) == want_variant
    assert _state(_engine(**base)) == want_base


@pytest.mark.parametrize(
    "constant", ["_STIFF_LEVEL", "_ACCUMULATION_CAP", "_LATTICE_SPLIT", "COUPLED_BUDGET"]
)
def test_module_constants_are_part_of_the_key(monkeypatch, constant):
    kw = VARIANTS["order 1 vs 2 (same reduced orders)"]
    _order_setup.cache_clear()
    before = _state(_engine(**kw))
    monkeypatch.setattr(adaptive, constant, 0.5 * getattr(adaptive, constant))
    if constant == "_LATTICE_SPLIT":
        monkeypatch.setattr(adaptive, constant, 4)
    changed = _state(_engine(**kw))
    assert changed != before
    assert changed == _fresh(kw)


def test_shared_setup_is_read_only():
    eng = _engine(**VARIANTS["alpha"])
    for arr in (eng.q, eng.stiff_gain, eng.secant_gain, eng.start_coef, eng.floored, *eng.soe_w):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0


def test_cache_is_bounded():
    _order_setup.cache_clear()
    for k in range(3 * adaptive._ORDER_SETUPS):
        _engine(alpha=[0.5], y0=[1.0], span=1.0 + k)
    assert _order_setup.cache_info().currsize <= adaptive._ORDER_SETUPS


@pytest.mark.parametrize("t_span", [(0.0, 1.0), (0.0, 2.0), (1.0, 3.0)])
def test_a_run_after_others_is_the_run_on_a_fresh_cache(t_span):
    """A run's steps and values do not depend on the setups earlier runs left in the cache."""

    def run():
        return fode.solve(lambda t, y: -y, t_span, [[1.0], [0.0]], 1.5, rtol=1e-5, atol=1e-8)

    _order_setup.cache_clear()
    fresh = run()
    for span in [(0.0, 1.0), (0.0, 2.0), (1.0, 3.0), (0.0, 0.5)]:
        fode.solve(lambda t, y: -y, span, [[1.0], [0.0]], 1.5, rtol=1e-5, atol=1e-8)
        fode.solve(lambda t, y: -y, span, [1.0], 0.5, rtol=1e-5, atol=1e-8)
    again = run()
    assert again.nsteps == fresh.nsteps and again.nrejected == fresh.nrejected
    assert np.array_equal(again.t, fresh.t) and np.array_equal(again.y, fresh.y)


# ------------------------------------------------------------------- first-step trials ---
@pytest.mark.parametrize(
    "alpha, y0, method",
    [(0.5, [1.0], "pece"), ([0.5, 0.7], [1.0, 2.0], "pece"), ([0.5, 0.5], [1.0, 2.0], "pi-trap")],
    ids=["scalar", "small system", "array path"],
)
def test_first_node_trials_build_no_factors(monkeypatch, alpha, y0, method):
    """At the first node the exponential moments are all zero, so the first step's trials need
    no SOE factors: only commits (from node 1 on) and later attempts ask for them."""
    seen = []
    real = _Engine._factors

    def spy(self, j, h, *rest, **options):
        seen.append(self.n)
        return real(self, j, h, *rest, **options)

    monkeypatch.setattr(_Engine, "_factors", spy)
    res = fode.solve(lambda t, y: -y, (0.0, 1.0), y0, alpha, method=method, rtol=1e-6, atol=1e-9)
    assert res.success and seen and min(seen) >= 1


@pytest.mark.parametrize(
    "alpha, y0, method",
    [(0.5, [1.0], "pece"), ([0.5, 0.7], [1.0, 2.0], "pece"), ([0.5, 0.5], [1.0, 2.0], "pi-trap")],
    ids=["scalar", "small system", "array path"],
)
def test_last_step_builds_no_absorb_factors(monkeypatch, alpha, y0, method):
    """The run's last step, at t_end, absorbs nothing into the exponential moments: its attempt
    reads ``E = e^(-lam h)`` alone, without the interval's ``A0``, ``A1`` (``absorb_factors``)."""
    absorbed, committed = [], []
    real_factors, real_commit = adaptive.absorb_factors, _Engine.commit

    def factors(lam, h):
        absorbed.append(h)
        return real_factors(lam, h)

    def commit(self, step, absorb=True):
        committed.append(step.h)
        return real_commit(self, step, absorb)

    monkeypatch.setattr(adaptive, "absorb_factors", factors)
    monkeypatch.setattr(_Engine, "commit", commit)
    monkeypatch.setattr(adaptive, "QUIET_STEPS", False)  # (every step through commit: the same run)
    res = fode.solve(lambda t, y: -y, (0.0, 1.0), y0, alpha, method=method, rtol=1e-6, atol=1e-9)
    assert res.success and res.t[-1] == 1.0 and len(committed) == res.nsteps
    assert committed[-1] not in absorbed


def test_reduction_is_shared_and_read_only():
    """The order part of the reduced system (``adaptive._reduction``) is built once per tuple of
    orders and read-only; its values are those of the orders given."""
    a = _Reduced(
        validate_problem(lambda t, y: -y, (0.0, 1.0), [[1.0, 2.0, 3.0], [0.5, 0.0, 0.0]], [1.5, 0.5, 2.0]),
        None,
    )
    b = _Reduced(
        validate_problem(lambda t, y: -y, (0.0, 2.0), [[0.0, 1.0, 1.0], [1.0, 1.0, 1.0]], [1.5, 0.5, 2.0]),
        None,
    )
    assert a.high is b.high and a.alpha is b.alpha
    assert a.high.tolist() == [0, 2] and a.direct.tolist() == [True, False]
    assert a.trap_half.tolist() == [2] and a.trap_v.tolist() == [4]
    assert a.alpha.tolist() == [1.0, 0.5, 1.0, 0.5, 1.0]
    assert a.z0.tolist() == [1.0, 2.0, 3.0, 0.5, 0.0] and b.z0.tolist() == [0.0, 1.0, 1.0, 1.0, 1.0]
    for arr in (a.high, a.direct, a.trap_half, a.trap_v, a.alpha):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0


def test_loop_constants_are_shared_and_bounded():
    """The compiled loops' constant arguments (``adaptive_small._loop_constants``) are one object
    per order setup, whatever the run's initial values, and the process keeps a bounded number."""
    from fode.solvers.kernels import adaptive_small as kad

    first = kad._loop_constants(_engine(alpha=[0.5, 0.7], y0=[1.0, 2.0]))
    assert kad._loop_constants(_engine(alpha=[0.5, 0.7], y0=[3.0, -4.0])) is first
    assert kad._loop_constants(_engine(alpha=[0.5, 0.6], y0=[1.0, 2.0])) is not first
    for k in range(3 * kad._LOOP_CONSTANTS_KEPT):
        kad._loop_constants(_engine(alpha=[0.5], y0=[1.0], span=1.0 + k))
    assert len(kad._LOOP_CONSTANTS) <= kad._LOOP_CONSTANTS_KEPT


def test_adaptive_engine_import_leaves_scipy_signal_out():
    # The adaptive engine imports the starting correction's exponents (fode.solvers.starting_weights);
    # only the uniform FLMMs' weights need scipy.signal (about 0.35 s to import), so importing the
    # engine in a fresh interpreter must not import it.
    import subprocess
    import sys

    code = "import sys, fode.solvers.adaptive; print('scipy.signal' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_first_step_guess_with_zero_scales_is_quiet():
    # A zero tolerance scale (atol = 0 where y0 = 0) under a changing component leaves no room:
    # the guess is 0 (the caller then tries its smallest step), without a division warning; a
    # component that neither changes nor has room does not count (it gave nan before).
    import math
    import warnings

    from fode.solvers.control import first_step_guess

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert first_step_guess(np.array([1.0, -1.0]), np.array([1e-6, 0.0]), 0.5, 1.0) == 0.0
        one = first_step_guess(np.array([2.0]), np.array([1e-6]), 0.5, 1.0)
        both = first_step_guess(np.array([2.0, 0.0]), np.array([1e-6, 0.0]), 0.5, 1.0)
    # f0 h^a / Gamma(1 + a) = 1 % of the scale: h = (0.01 Gamma(1.5) 1e-6 / 2)^2
    assert math.isclose(one, (0.01 * math.gamma(1.5) * 1e-6 / 2.0) ** 2, rel_tol=1e-14)
    assert both == one


#: (rtol, atol, z0) of runs whose kernel tolerances differ (the rule's values 1e-6 ... 1e-12)
KERNEL_CASES = [
    (1e-4, [1e-4], [1.0]),
    (1e-6, [1e-9], [0.5]),
    (1e-4, [1e-4], [100.0]),
    (0.0, [1e-7], [-0.0]),
    (1e-8, [1e-8, 1e-3], [2.0, -3.0]),
    (1e-5, [1e-9] * 9, [1.0] * 9),  # (more components than the remembered kind)
]


def test_remembered_kernel_tolerance_is_the_rule():
    """The run's SOE tolerance (``adaptive._kernel_tolerance``, remembered per (rtol, atol, z0))
    is :func:`.soe.run_kernel_tolerance`'s for each case, on first calls and on repeats in
    another order (a wrong key would return another case's value: they differ)."""
    from fode.solvers.history.soe import run_kernel_tolerance

    cases = [(r, np.array(a), np.array(z)) for r, a, z in KERNEL_CASES]
    rule = [run_kernel_tolerance(r, a, z) for r, a, z in cases]
    assert len(set(rule)) >= 4
    adaptive._kernel_tolerance_of.cache_clear()
    for order in (range(len(cases)), reversed(range(len(cases)))):
        for i in order:
            assert adaptive._kernel_tolerance(*cases[i]) == rule[i], KERNEL_CASES[i]
