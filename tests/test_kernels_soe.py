"""fode.solvers.kernels.soe: one interval absorbed into the exponential moments.

Reference: the moments by adaptive quadrature (scipy ``quad``) of
``int_0^h e^(-lam (h - u)) ((1 - u/h) f_left + (u/h) f_right) du`` added to ``e^(-lam h) U``;
the numpy reference and the compiled kernel (skipped without numba) both against it and
against each other to 1e-13.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

import fode.solvers.kernels.soe as ksoe
from fode.solvers.kernels import NO_NUMBA_VARIABLE, numba_enabled
from fode.solvers.kernels.soe import soe_absorb, soe_absorb_numpy

# nodes on both sides of the series branch (lam h < 1e-3) and far into the decay
LAM = np.array([0.0, 1e-6, 1e-3, 0.05, 0.0999, 0.1001, 1.0, 30.0, 700.0, 1e4])
H = 0.01


def _quad_reference(U, lam, h, fl, fr):
    out = np.empty_like(U)
    for i, lm in enumerate(lam):
        a0 = quad(lambda u, lm=lm: math.exp(-lm * (h - u)) * (1 - u / h), 0, h, epsabs=0, epsrel=2e-14)[0]
        a1 = quad(lambda u, lm=lm: math.exp(-lm * (h - u)) * (u / h), 0, h, epsabs=0, epsrel=2e-14)[0]
        out[i] = math.exp(-lm * h) * U[i] + a0 * fl + a1 * fr
    return out


@pytest.fixture
def data():
    rng = np.random.default_rng(17)
    return rng.standard_normal((LAM.size, 3)), rng.standard_normal(3), rng.standard_normal(3)


def test_numpy_reference_against_quadrature(data):
    U, fl, fr = data
    ref = _quad_reference(U, LAM, H, fl, fr)
    got = U.copy()
    soe_absorb_numpy(got, LAM, H, fl, fr)
    assert np.max(np.abs(got - ref)) <= 1e-13 * max(1.0, float(np.max(np.abs(ref))))


@pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")
def test_compiled_against_numpy_and_quadrature(data):
    import numba  # noqa: F401  (soe_absorb compiles only where numba is imported)

    U, fl, fr = data
    ref = U.copy()
    soe_absorb_numpy(ref, LAM, H, fl, fr)
    got = U.copy()
    soe_absorb(got, LAM, H, fl, fr)
    assert np.max(np.abs(got - ref)) <= 1e-13 * max(1.0, float(np.max(np.abs(ref))))
    assert np.max(np.abs(got - _quad_reference(U, LAM, H, fl, fr))) <= 1e-13 * max(
        1.0, float(np.max(np.abs(ref)))
    )


@pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")
def test_compiled_is_used_and_switched_off(data, monkeypatch):
    import numba  # noqa: F401

    U, fl, fr = data
    calls = []
    monkeypatch.setattr(ksoe, "soe_absorb_steps", lambda *a: calls.append(1))
    soe_absorb(U.copy(), LAM, H, fl, fr)
    assert calls == [1]
    monkeypatch.setenv(NO_NUMBA_VARIABLE, "1")
    got = U.copy()
    soe_absorb(got, LAM, H, fl, fr)
    assert calls == [1]  # FODE_NO_NUMBA: numpy
    ref = U.copy()
    soe_absorb_numpy(ref, LAM, H, fl, fr)
    assert np.array_equal(got, ref)


def test_not_contiguous_takes_numpy(data):
    U, fl, fr = data
    big = np.zeros((LAM.size, 6))
    big[:, ::2] = U
    view = big[:, ::2]  # not C-contiguous: updated in place by numpy
    soe_absorb(view, LAM, H, fl, fr)
    ref = U.copy()
    soe_absorb_numpy(ref, LAM, H, fl, fr)
    assert np.max(np.abs(big[:, ::2] - ref)) <= 1e-13 * max(1.0, float(np.max(np.abs(ref))))
    assert np.all(big[:, 1::2] == 0.0)
