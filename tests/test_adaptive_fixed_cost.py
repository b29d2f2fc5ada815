"""The adaptive run's set-up shortcuts: what an engine takes from its cached setup
(``adaptive._order_setup``: the halves' v columns, the components the norm keeps, the groups a
component reads, the lattice indices the shared table must cover) is what the run's own values
give, and the first-step guess in floats (``control.first_step_guess_floats``) is the array
rule's. Runs with other tolerances and orders in one process leave a run as a fresh process
gives it, bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import fode
from fode.solvers.adaptive import _Engine, _order_setup, _Reduced
from fode.solvers.control import first_step_guess, first_step_guess_floats
from fode.solvers.problem import validate_problem

CASES = {
    "scalar": dict(alpha=[0.5], y0=[1.0]),
    "lone half": dict(alpha=[1.5], y0=[[1.0], [0.3]]),
    "two halves": dict(alpha=[1.5, 1.3], y0=[[1.0, 2.0], [0.0, 0.1]]),
    "half and order 2": dict(alpha=[1.5, 2.0], y0=[[1.0, 2.0], [0.0, 0.1]]),
    "rebound-like": dict(alpha=[1.0, 0.6], y0=[[1.0, 0.0], [0.0, 0.0]]),
    "mixed": dict(alpha=[0.5, 0.7, 1.0], y0=[1.0, 2.0, 3.0]),
    "order 1": dict(alpha=[1.0, 1.0], y0=[1.0, 2.0]),
    "direct": dict(alpha=[0.5, 1.5], y0=[[1.0, 2.0], [0.0, 0.2]], history="direct"),
}


def _engine(alpha, y0, span=2.0, **kw):
    prob = validate_problem(lambda t, y: -y, (0.0, span), y0, alpha)
    system = _Reduced(prob, None)
    return _Engine(system, "pece", system.fun(0.0, system.z0), span=span, **kw)


@pytest.mark.parametrize("name", sorted(CASES))
def test_engine_set_up_from_the_setup_is_the_runs_own(name):
    """Each shortcut against the expression a run would evaluate itself (the rule)."""
    _order_setup.cache_clear()
    eng = _engine(**CASES[name])
    setup = eng.setup
    m = eng.sys.m
    expect_v = np.flatnonzero(~eng.norm_mask) if eng.halves else np.empty(0, dtype=np.intp)
    assert eng.half_v.dtype == np.intp and eng.half_v.tolist() == expect_v.tolist()
    if eng.small:
        dropped = eng._m_dropped
        kept = [c for c in range(m) if not dropped[c]] if eng.halves else None
        assert (None if eng._m_kept is None else list(eng._m_kept)) == kept
        needed = [
            any(gc == g and not dropped[c] for c, gc in enumerate(eng._m_group))
            for g in range(len(eng.groups))
        ]
        assert list(eng._m_needed) == needed
    if eng.kernel is None:
        assert setup.cover is None
    else:
        q = eng.lattice_q
        assert setup.cover == (round(math.log(eng.min_lag) / q), round(math.log(eng.span) / q))
        table = eng.lattice_table
        for j in setup.cover:  # (covered: a second cover of these steps adds nothing)
            assert not table.cover_step(eng.kernel.k_lo, eng.kernel.size, j)


def test_guess_in_floats_is_the_array_rule():
    """``(0.01 Gamma(1 + a) / max |f0| / scale)^(1 / a)``, by numpy on arrays (the rule) and in
    floats, over random values; a zero or negative scale is left to the array rule (None)."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        k = int(rng.integers(1, 9))
        f0 = rng.standard_normal(k) * 10.0 ** rng.uniform(-8, 8, k)
        if rng.random() < 0.2:
            f0[: int(rng.integers(1, k + 1))] = 0.0
        scale = 10.0 ** rng.uniform(-12, 2, k)
        a = float(rng.uniform(0.0005, 1.0))
        span = float(10.0 ** rng.uniform(-3, 3))
        d1 = float(np.max(np.abs(f0) / scale))
        a_eff = max(a, 1e-3)
        rule = span * 1e-6 if d1 == 0 else (0.01 * math.gamma(1 + a_eff) / d1) ** (1.0 / a_eff)
        got = first_step_guess_floats(f0.tolist(), scale.tolist(), a, span)
        assert got == rule and first_step_guess(f0, scale, a, span) == rule
    assert first_step_guess_floats([1.0, 0.0], [1.0, 0.0], 0.5, 1.0) is None
    assert first_step_guess_floats([1.0], [-1.0], 0.5, 1.0) is None
    assert (
        first_step_guess(np.array([1.0, 0.0]), np.array([1.0, 0.0]), 0.5, 1.0)
        == (0.01 * math.gamma(1.5)) ** 2
    )


#: runs of the catalogue (problem, rtol = atol), in an order that changes setups between them
RUNS = [("relax-a1.5", 1e-4), ("relax-a0.5", 1e-5), ("relax-a1.5", 1e-6), ("forced-poly-a0.4", 1e-4)]
RUNS += [("relax-a0.5", 1e-4), ("relax-a1.5", 1e-4)]


def _digest(name: str, tol: float) -> str:
    from fode.verification import exact as ex

    p = next(p for p in ex.catalogue() if p.name == name)
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method="pece", rtol=tol, atol=tol)
    parts = [r.t.tobytes(), r.y.tobytes(), repr((r.nsteps, r.nrejected, r.nfev, r.status)).encode()]
    return hashlib.sha256(b"".join(parts)).hexdigest()


def _fresh_digest(name: str, tol: float) -> str:
    code = (
        "import sys, json; sys.path.insert(0, sys.argv[1]); import test_adaptive_fixed_cost as t; "
        "print(json.dumps(t._digest(sys.argv[2], float(sys.argv[3]))))"
    )
    here = os.path.dirname(os.path.abspath(__file__))
    # (run from the tests' folder: from the repository's root, its source folder ``fode`` would
    # shadow the installed package, which alone maps ``fode.verification``)
    out = subprocess.run(
        [sys.executable, "-c", code, here, name, repr(tol)], capture_output=True, text=True, cwd=here
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_runs_after_others_are_fresh_process_runs():
    """Each run of :data:`RUNS`, taken in turn in this process (the setups, kernels, tables and
    guesses of the runs before it cached), is the run a fresh process takes."""
    here = [_digest(name, tol) for name, tol in RUNS]
    assert here[0] == here[-1]  # (the same run after the others)
    for (name, tol), d in zip(RUNS, here, strict=True):
        assert d == _fresh_digest(name, tol), (name, tol)
