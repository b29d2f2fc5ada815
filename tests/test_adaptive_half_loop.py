"""The compiled system loop on the halves of orders in (1, 2) (``fode.solvers.kernels.adaptive_small``).

``D^a y = -y + cos 3t`` with ``y'(0) = v0 != 0`` is reduced to the pair ``(y, v)``, ``v`` not
stepped (``fode.solvers.adaptive``, "Orders"). The compiled loop keeps the half's parts of one
step (its window weights, the moments' weights, the weight's power of ``span / h``) for the next
attempt of the same two lengths, forms the commit's ``A0 f_p + A1 f_(p+1)`` by fused
multiply-adds where that is the numpy path's BLAS product (:func:`kad.fused_pair_product`) and
leaves the moments of ``v`` (which no ``pece`` step reads) as they are: the run must still be
the numpy path's bit for bit, with the Python loop's landings on ``t_eval`` and an event in
between. Accuracy: against :func:`fode.verification.exact.relaxation` (mpmath) for ``v0 = 0``.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_same_run, compiled_loop_off, spy_adaptive_loop

import fode
import fode.solvers.kernels.adaptive_small as kad
from fode.solvers.kernels import numba_enabled

needs_numba = pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")


def forced(t, y):  # D^a y = -y + cos 3t
    out = np.empty(1)
    out[0] = -y[0] + np.cos(3.0 * t)
    return out


def _crossing(t, y):
    return y[0]


_crossing.fode_component = 0  # type: ignore[attr-defined]


@pytest.fixture
def counted(monkeypatch):
    return spy_adaptive_loop(monkeypatch, kad, "small_pece_loop")


def _solve(fun, alpha, rtol, **options):
    return fode.solve(fun, (0.0, 6.0), [[1.0], [0.4]], alpha, method="pece", rtol=rtol, atol=1e-9, **options)


@needs_numba
@pytest.mark.parametrize("alpha", [1.3, 1.5, 1.7])
def test_compiled_half_loop_gives_the_numpy_run(counted, monkeypatch, alpha):
    """The compiled loop takes most steps of the half and gives the numpy path's run, with
    ``v0``, ``t_eval`` landings and a marked event (zeros of ``y``) between its calls."""
    import numba

    fun = numba.njit(forced)
    counted["py"] = False
    options = {"t_eval": np.linspace(0.0, 6.0, 5), "events": _crossing}
    looped = _solve(fun, alpha, 1e-8, **options)
    assert looped.success and len(looped.t_events[0]) >= 2
    assert counted["steps"] >= 0.6 * looped.nsteps and counted["calls"] >= 3, (counted, looped.nsteps)
    with compiled_loop_off(monkeypatch, kad, "small_pece_loop"):
        want = _solve(fun, alpha, 1e-8, **options)
    assert_same_run(looped, want)


@needs_numba
def test_compiled_half_loop_is_accurate(counted):
    """``D^1.5 y = -y``, ``y(0) = 1``, ``y'(0) = 0``, in the compiled loop: within 1e-6 of
    ``E_1.5(-t^1.5)`` (mpmath)."""
    import numba

    from fode.verification.exact import relaxation

    @numba.njit
    def relax(t, y):
        return -y

    counted["py"] = False
    res = fode.solve(relax, (0.0, 1.0), [[1.0], [0.0]], 1.5, method="pece", rtol=1e-8, atol=1e-8)
    assert counted["steps"] >= 0.9 * res.nsteps
    exact = relaxation(1.5).exact(res.t)[0]
    assert np.max(np.abs(res.y[0] - exact)) < 1e-6


@needs_numba
def test_compiled_fma_is_fused_and_exact():
    """The loop's ``fma`` rounds ``a b + c`` once: the compiled one (LLVM's ``llvm.fma``) equals
    the exact Python one (fractions) bit for bit, and differs from ``a * b + c`` where the
    product's rounding matters (``c`` close to ``-a b``)."""
    rng = np.random.default_rng(7)
    a = rng.standard_normal(400)
    b = rng.standard_normal(400)
    c = -(a * b) * (1.0 + rng.standard_normal(400) * 1e-9)
    compiled = kad._fma_k.compiled()
    import numba

    @numba.njit
    def many(a, b, c):
        out = np.empty(a.size)
        for i in range(a.size):
            out[i] = compiled(a[i], b[i], c[i])
        return out

    fused = many(a, b, c)
    exact = np.array([kad._fma(x, y, z) for x, y, z in zip(a, b, c, strict=True)])
    assert np.array_equal(fused, exact)
    assert np.count_nonzero(fused != a * b + c) > 100


@needs_numba
def test_pair_product_matches_its_python_source():
    """:func:`kad._pair_product` compiled equals its Python source (the exact ``fma``), and where
    :func:`kad.fused_pair_product` holds, numpy's ``np.dot`` (the numpy path's commit)."""
    rng = np.random.default_rng(11)
    for m in (2, 3, 5):
        A = rng.standard_normal((37, 2)) * np.exp2(rng.integers(-20, 20, (37, 2)))
        F2 = rng.standard_normal((2, m))
        got, ref = np.empty((37, m)), np.empty((37, m))
        kad._pair_product_k.compiled()(A, F2, got)
        kad._pair_product(A, F2, ref)
        assert np.array_equal(got, ref)
        if kad.fused_pair_product():
            assert np.array_equal(got, A @ F2)
