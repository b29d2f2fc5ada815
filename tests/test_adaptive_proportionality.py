r"""Tolerance proportionality of adaptive ``fode.solve`` on a problem whose error is pure
quadrature error: :math:`D^a y = t^2`, :math:`y(0) = 0`, exact :math:`y = 2 t^{2+a}/\Gamma(3+a)`.

``f`` does not depend on ``y``, so the error at ``T`` is the sum over the steps of the product
trapezoid's interpolation error, the quantity the step estimate
``f[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3)`` measures exactly here (its constant is the kernel
integral ``int_0^h u^a (h - u) du / Gamma(a)``, checked below by quadrature). With ``rtol = 0``
the controller keeps the weighted estimates at the tolerance, so the achieved error must be a
fixed fraction of ``atol``: at most ``atol`` and at least ``atol / 3``. An estimate constant off
by a factor (``a / Gamma(a+2)``, ``a + 2`` times too large, or ``a / Gamma(a+4)``, ``a + 3``
times too small) moves the error out of that band.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import gamma

import fode


def test_the_estimate_constant_is_the_kernel_integral_of_the_interpolation_error():
    # independent of the solver: int_0^h u^(a-1) u (h - u) du / Gamma(a) = a h^(a+2) / Gamma(a+3)
    for a in (0.3, 0.5, 0.8):
        h = 0.1
        value, _ = quad(
            lambda u, a=a, h=h: u ** (a - 1) * u * (h - u) / gamma(a), 0.0, h, epsabs=1e-16, epsrel=1e-13
        )
        assert value == pytest.approx(a * h ** (a + 2) / gamma(a + 3), rel=1e-10)


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
@pytest.mark.parametrize("a", [0.3, 0.5, 0.8])
def test_achieved_error_is_a_fixed_fraction_of_the_tolerance(a, method):
    def fun(t, y):
        return np.array([t * t])

    for atol in (1e-4, 1e-6):
        # (the plain rule, whatever the default)
        r = fode.solve(
            fun, (0.0, 1.0), [0.0], a, rtol=0.0, atol=atol, method=method, starting_correction=False
        )
        assert r.status == 0
        exact = 2.0 * r.t ** (2.0 + a) / gamma(3.0 + a)
        err = float(np.max(np.abs(r.y[0] - exact)))
        assert atol / 3 <= err <= atol, (atol, err / atol)
