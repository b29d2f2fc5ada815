"""The SOE history of the adaptive loop (fode/solvers/history/soe.py) against exact direct sums.

The adaptive loop compresses its far history by a sum of exponentials whose relative kernel
error follows the run's tolerance (:func:`fode.solvers.history.soe.run_kernel_tolerance`: 1e-6
at rtol = atol = 1e-4, 1e-10 at 1e-7); ``history="direct"`` sums every interval exactly (the
same scheme, no SOE). The two runs must take the same steps and agree to a small share of the
tolerance, ``|y_soe - y_direct| <= 1e-4 (atol + rtol |y|)``: measured 1.2e-5 (``relax-a0.5``)
and 4.8e-6 (``forced-ml-a0.7``) at rtol 1e-4, 8.2e-7 and 3.5e-7 at 1e-7, 7.9e-6 on the
multi-order system at 1e-6. A kernel at the run's tolerance itself (``KERNEL_SHARE = 1``) gives
1.7e-3 and 6.6e-4 at 1e-4 (this test fails); the SOE lattice step doubled (half the nodes; the mutation
table of ``benchmarks/bench_core_mutations.py``) gave 1.3e-8 and 6.4e-9 absolute at 1e-7.
"""

from __future__ import annotations

import numpy as np
import pytest

import fode.verification.exact as ex
from fode.solvers.adaptive import solve_adaptive
from fode.solvers.history.soe import run_kernel_tolerance, soe_nodes
from fode.solvers.problem import validate_problem


def _share(soe, direct, tol):
    """The largest ``|y_soe - y_direct|`` against the tolerance scale ``tol (1 + |y|)``."""
    return float(np.max(np.abs(soe.y - direct.y) / (tol + tol * np.abs(direct.y))))


@pytest.mark.parametrize("tol", [1e-4, 1e-7])
@pytest.mark.parametrize("problem", [ex.relaxation(0.5), ex.forced_ml(0.7)], ids=lambda p: p.name)
def test_adaptive_soe_history_agrees_with_direct_sums(problem, tol):
    prob = validate_problem(problem.fun, problem.t_span, problem.y0, problem.alpha)
    kw = dict(rtol=tol, atol=tol, starting_correction=False)  # (the plain rule, whatever the default)
    soe = solve_adaptive(prob, "pece", history="soe", **kw)
    direct = solve_adaptive(prob, "pece", history="direct", **kw)
    # long enough for the far history to be compressed (intervals older than 1e-6 of the span)
    assert soe.nsteps == direct.nsteps > (30 if tol > 1e-5 else 500)
    np.testing.assert_array_equal(soe.t, direct.t)
    assert _share(soe, direct, tol) < 1e-4


def test_kernel_tolerance_follows_the_run_tolerance():
    """A hundredth of ``min(rtol, atol / max(1, |y0|))``, rounded down to an even power of ten,
    within [1e-12, 1e-4]; the kernel then has fewer nodes at loose tolerances."""
    assert [run_kernel_tolerance(r, r, [1.0]) for r in (1e-2, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)] == [
        1e-4,
        1e-6,
        1e-8,
        1e-8,
        1e-10,
        1e-10,
    ]
    assert run_kernel_tolerance(1e-10, 1e-10, [1.0]) == run_kernel_tolerance(1e-13, 1e-13, [1.0]) == 1e-12
    assert run_kernel_tolerance(1e-4, 1e-4, [100.0, 0.0]) == 1e-8  # atol against |y0| = 100
    assert run_kernel_tolerance(1e-4, [1e-4, 1e-9], [0.0, 0.0]) == 1e-12  # the smallest atol
    assert run_kernel_tolerance(0.0, 1e-6, [1.0]) == 1e-8  # (rtol = 0: atol alone)
    assert soe_nodes(1e-6, 1.0, 1e-6).size < soe_nodes(1e-6, 1.0, 1e-12).size / 2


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
    assert _share(soe, direct, 1e-6) < 1e-4
