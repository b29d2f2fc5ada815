"""Mittag-Leffler functions of small order near z = -1 (issue 20: E_1e-3(-1) was 0.479, true
0.499856; E_1e-4(-1) was -0.0635, true 0.49999). Reference: mpmath quadrature of an integral
representation, independent of fode."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ml_negative_quad

from fode.special.mittag_leffler import mittag_leffler, mittag_leffler_derivative


def test_the_reference_agrees_with_closed_forms():
    # a -> 0: 1/(1 + x) to O(a); and the published values of the issue
    assert ml_negative_quad(0.5, 1e-9) == pytest.approx(2 / 3, abs=1e-8)
    assert ml_negative_quad(3.0, 1e-9) == pytest.approx(1 / 4, abs=1e-8)
    assert ml_negative_quad(1.0, 1e-3) == pytest.approx(0.499856, abs=1e-6)


ALPHAS = [1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 0.05, 0.1]
XS = [0.5, 0.9, 0.99, 0.999, 0.9999, 1.0, 1.0001, 1.001, 1.01, 1.1, 2.0]


@pytest.mark.parametrize("a", ALPHAS)
def test_small_orders_near_minus_one_agree_with_mpmath(a):
    x = np.array(XS)
    got = mittag_leffler(-x, a)
    ref = np.array([ml_negative_quad(v, a) for v in XS])
    assert np.max(np.abs(got - ref)) < 1e-14, np.abs(got - ref)


def test_scalar_complex_and_derivative_near_minus_one():
    # the values; complex z on |z| = 1 near -1 agrees with the real-axis limit;
    # d/dz E_a(z) -> 1/(1 - z)^2 = 1/4 at z = -1 as a -> 0 (within O(a))
    assert float(mittag_leffler(-1.0, 1e-4)) == pytest.approx(ml_negative_quad(1.0, 1e-4), abs=1e-14)
    assert float(mittag_leffler(-1.0, 1e-3)) == pytest.approx(ml_negative_quad(1.0, 1e-3), abs=1e-14)
    w = mittag_leffler(-1.0 + 1e-9j, 1e-4)
    assert w.real == pytest.approx(ml_negative_quad(1.0, 1e-4), abs=1e-9)
    assert float(mittag_leffler_derivative(-1.0, 1e-6)) == pytest.approx(0.25, abs=1e-5)


def test_no_floating_point_warning_escapes_at_tiny_orders():
    with np.errstate(all="raise"):
        v = mittag_leffler(np.array([-0.5, -1.0, -2.0, -50.0]), 1e-4)
    assert np.all(np.isfinite(v))
