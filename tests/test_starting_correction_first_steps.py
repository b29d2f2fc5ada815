"""The first K steps of a corrected run (``starting_correction=True``): while the fit takes
the new node (fewer than K nodes, :meth:`.ScalarCorrection.implicit`) it passes through ``f`` at
the step's nodes, so the estimate of ``r = f - fit`` is zero; those steps take the estimate of
``f`` itself. ``D^0.3 y = t^2``, ``y(0) = 0``, exact ``y = 2 t^2.3 / Gamma(3.3)``: ``f`` has no
power below 1, and unchecked first steps (0.01, 0.023, 0.088, 0.41) left the run far above its
tolerance. The float path, the compiled loop's source run as Python and the compiled loop agree."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_same_run, compiled_loop_off, spy_adaptive_loop

import fode
import fode.solvers.kernels.adaptive_scalar as ksc
from fode.solvers.kernels import numba_enabled

A_ORDER = 0.3


def square(t, y):  # D^a y = t^2
    out = np.empty(1)
    out[0] = t * t
    return out


def _exact(t: np.ndarray) -> np.ndarray:
    return 2.0 * t ** (2.0 + A_ORDER) / math.gamma(3.0 + A_ORDER)


def _run(fun, tol: float, method: str = "pece", y0=(0.0,)):
    return fode.solve(
        fun, (0.0, 1.0), list(y0), A_ORDER, method=method, rtol=tol, atol=tol, starting_correction=True
    )


def _err(sol, tol: float) -> float:
    ex = _exact(sol.t)
    return float(np.max(np.abs(sol.y - ex[None, :]) / (tol + tol * np.abs(ex))))


@pytest.fixture
def counted(monkeypatch):
    return spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")


@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_float_path_is_within_tolerance(monkeypatch, tol):
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        sol = _run(square, tol)
    assert sol.success
    assert _err(sol, tol) < 2.0


@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_reference_loop_gives_the_float_path(counted, monkeypatch, tol):
    looped = _run(square, tol)
    assert counted["steps"] >= 0.6 * looped.nsteps, (counted, looped.nsteps)
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        assert_same_run(looped, _run(square, tol))
    assert _err(looped, tol) < 2.0


@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_compiled_loop_gives_the_float_path(counted, monkeypatch, tol):
    if not numba_enabled():
        pytest.skip("numba not installed (the fast extra)")
    import numba

    fun = numba.njit("float64[::1](float64, float64[::1])")(square)
    counted["py"] = False
    looped = _run(fun, tol)
    assert counted["steps"] >= 0.6 * looped.nsteps, (counted, looped.nsteps)
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = _run(fun, tol)
    assert looped.t.shape == plain.t.shape
    np.testing.assert_allclose(looped.t, plain.t, rtol=1e-13, atol=0.0)
    np.testing.assert_allclose(looped.y, plain.y, rtol=1e-13, atol=1e-13 * tol)
    assert _err(looped, tol) < 2.0


@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_array_path_is_within_tolerance(tol):
    """pi-trap and a system (two copies of the equation) take :class:`.StartingCorrection`."""
    sol = _run(square, tol, method="pi-trap")
    assert sol.success and _err(sol, tol) < 2.0
    pair = _run(lambda t, y: np.array([t * t, t * t]), tol, y0=(0.0, 0.0))
    assert pair.success and _err(pair, tol) < 2.0
