"""The mpmath Mittag-Leffler reference: closed forms, agreement of its three routes, inputs."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

from fode.verification import reference as ref
from fode.verification.reference import mittag_leffler_mp, mittag_leffler_ref


def _rel(a, b):
    return float(abs(a - b) / abs(b))


# z is taken as the exact binary number it is, so the closed forms use mp(z) as well
@pytest.mark.parametrize("z", [0.5, -3.0, 10.0, -40.0, -100.0, 3 + 4j, -20 + 1j, -0.7j])
def test_e1_is_exp(z):
    with mp.workdps(40):
        assert _rel(mittag_leffler_mp(z, 1), mp.exp(mp.mpmathify(z))) < 1e-29


@pytest.mark.parametrize("x", [0.3, 5.0, 9.9, 31.0, 70.0])
def test_e2_cos_cosh_sinc(x):
    with mp.workdps(40):
        zn = mp.mpf(-x * x)
        r = mp.sqrt(-zn)
        assert _rel(mittag_leffler_mp(-x * x, 2), mp.cos(r)) < 1e-28
        assert _rel(mittag_leffler_mp(x * x, 2), mp.cosh(r)) < 1e-29
        assert _rel(mittag_leffler_mp(-x * x, 2, 2), mp.sin(r) / r) < 1e-28


@pytest.mark.parametrize("z", [0.5, -3.0, 5.0, -10.0, -60.0, 2 + 3j, -9.5 + 0.5j, 8j, -30j, 100j, -100.0])
def test_e_half_is_exp_erfc(z):
    with mp.workdps(40):
        zz = mp.mpmathify(z)
        assert _rel(mittag_leffler_mp(z, 0.5), mp.exp(zz**2) * mp.erfc(-zz)) < 1e-29


def test_dps_is_honoured():
    with mp.workdps(70):
        v = mittag_leffler_mp(-50.0, 1, dps=60)
        assert _rel(v, mp.exp(-50)) < 1e-59


@pytest.mark.parametrize(
    "z,alpha,beta",
    [
        (-100.0, 0.9, 2.9),
        (30 + 40j, 0.8, 0.1),
        (-4.0, 0.3, 1.0),
    ],
)
def test_asymptotic_and_quadrature_agree_with_series(z, alpha, beta):
    """Three independent routes at points where each of them applies (R = |z|^(1/alpha) ~ 100-170)."""
    with mp.workdps(50):
        z, a, b, g = mp.mpmathify(z), mp.mpf(alpha), mp.mpf(beta), mp.mpf(1)
        s = ref._series(z, a, b, g, 30)[0]
        asym = ref._asymptotic(z, a, b, 30)
        q = ref._quad(z, a, b, g, 30)
        assert asym is not None
        assert _rel(asym, s) < 1e-29
        assert _rel(q, s) < 1e-29


@pytest.mark.parametrize("z,alpha,beta", [(100j, 0.5, 2.5), (50 * np.exp(0.35j * np.pi), 0.35, 1.2)])
def test_pole_on_the_cut_asymptotic_agrees_with_quadrature(z, alpha, beta):
    """arg z = alpha pi puts a pole on the branch cut; the bound switches to a rotated Hankel contour."""
    with mp.workdps(50):
        z, a, b = mp.mpmathify(complex(z)), mp.mpf(alpha), mp.mpf(beta)
        asym = ref._asymptotic(z, a, b, 30)
        q = ref._quad(z, a, b, mp.mpf(1), 30)
        assert asym is not None
        assert _rel(asym, q) < 1e-29


def test_prabhakar_quadrature_agrees_with_series():
    with mp.workdps(50):
        for z, a, b, g in [(-20 + 3j, 0.7, 0.4, 0.6), (-5.0, 0.9, 2.5, 3.5)]:
            z, a, b, g = mp.mpmathify(z), mp.mpf(a), mp.mpf(b), mp.mpf(g)
            assert _rel(ref._quad(z, a, b, g, 30), ref._series(z, a, b, g, 30)[0]) < 1e-29


def test_prabhakar_gamma_two_is_derivative():
    # from the series: d/dz E_{a,b-a}(z) = E^2_{a,b}(z); mpmath differentiates numerically
    with mp.workdps(40):
        a, b, z = mp.mpf("0.6"), mp.mpf("1.7"), mp.mpf("-2.5")
        d = mp.diff(lambda t: mittag_leffler_mp(t, a, b - a, dps=100), z)
        assert _rel(mittag_leffler_mp(z, a, b, 2, dps=30), d) < 1e-25


def test_vectorised_ref_dtypes_and_values():
    x = np.array([-1.0, 0.0, 2.0])
    r = mittag_leffler_ref(x, 1.0)
    assert r.dtype == np.float64 and np.allclose(r, np.exp(x), rtol=1e-15, atol=0)
    c = mittag_leffler_ref(np.array([1j, -2 + 0j]), 2.0)
    assert c.dtype == np.complex128
    assert np.allclose(c, np.cos(np.sqrt(-np.array([1j, -2 + 0j]))), rtol=1e-15)
    assert mittag_leffler_ref(np.zeros((2, 3)), 0.5, 3.0).shape == (2, 3)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"alpha": 0}, "alpha"),
        ({"alpha": -1}, "alpha"),
        ({"alpha": 1j}, "alpha"),
        ({"alpha": 1, "beta": float("nan")}, "beta"),
        ({"alpha": 1, "gamma": 1 + 1j}, "gamma"),
        ({"alpha": 1, "dps": 2}, "dps"),
    ],
)
def test_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=name):
        mittag_leffler_mp(0.5, **kwargs)


def test_bad_z():
    with pytest.raises(ValueError, match="z"):
        mittag_leffler_mp(float("inf"), 1)
    with pytest.raises(ValueError, match="z_array"):
        mittag_leffler_ref(np.array(["a"]), 1)
