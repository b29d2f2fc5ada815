"""The SOE history of the adaptive loop (fode/solvers/history/soe.py) against exact direct sums.

The adaptive loop compresses its far history by a sum of exponentials with relative kernel
error 1e-12; ``history="direct"`` sums every interval exactly (the same scheme, no SOE). The two
runs must take the same steps and agree to about that kernel error times the solution's size:
measured 3.4e-15 (``relax-a0.5``) and 2.9e-15 (``forced-ml-a0.7``) at rtol = atol = 1e-7, against
1.3e-8 and 6.4e-9 with the SOE lattice step doubled (half the nodes; the mutation table of
``benchmarks/bench_core_mutations.py``, which no default adaptive test caught before).
"""

from __future__ import annotations

import numpy as np
import pytest

import fode.verification.exact as ex
from fode.solvers.adaptive import solve_adaptive
from fode.solvers.problem import validate_problem


@pytest.mark.parametrize("problem", [ex.relaxation(0.5), ex.forced_ml(0.7)], ids=lambda p: p.name)
def test_adaptive_soe_history_agrees_with_direct_sums(problem):
    prob = validate_problem(problem.fun, problem.t_span, problem.y0, problem.alpha)
    soe = solve_adaptive(prob, "pece", rtol=1e-7, atol=1e-7, history="soe")
    direct = solve_adaptive(prob, "pece", rtol=1e-7, atol=1e-7, history="direct")
    assert soe.nsteps == direct.nsteps > 500  # long enough for the far history to be compressed
    assert np.max(np.abs(soe.y - direct.y)) < 1e-11


def test_small_pece_system_with_direct_sums():
    """A pece system of a few components (the engine's float path for small systems) with
    ``history="direct"``, which has no exponential moments; it used to fail with
    ``AttributeError: U``."""
    p = ex.multi_order_system()
    prob = validate_problem(p.fun, p.t_span, p.y0, p.alpha)
    soe = solve_adaptive(prob, "pece", rtol=1e-6, atol=1e-6, history="soe")
    direct = solve_adaptive(prob, "pece", rtol=1e-6, atol=1e-6, history="direct")
    assert soe.success and direct.success
    assert soe.nsteps == direct.nsteps > 100
    assert np.max(np.abs(soe.y - direct.y)) < 1e-11
