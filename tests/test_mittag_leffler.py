"""fode.special.mittag_leffler against the mpmath reference, closed forms and identities."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from conftest import n_examples
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import erfcx, rgamma, wofz

from fode.special.mittag_leffler import mittag_leffler, mittag_leffler_derivative
from fode.verification.ml_accuracy import TARGET, accuracy_summary, error_tolerance
from fode.verification.reference import mittag_leffler_mp, mittag_leffler_ref

EPS = np.finfo(float).eps


def _scaled(e, ref):
    with np.errstate(invalid="ignore"):  # inf - inf where both overflow; such points are masked
        return np.abs(e - ref) / (1.0 + np.abs(ref))


# ------------------------------------------------------------------ against the reference


def test_accuracy_summary_quick_passes():
    rows = accuracy_summary(quick=True)
    assert [r["alpha_band"] for r in rows] == ["[0.1, 0.5)", "[0.5, 1.0)", "[1.0, 1.5)", "[1.5, 1.9]"]
    for r in rows:
        assert r["n_points"] > 50
        assert r["passed"], r
        assert r["worst_ratio_to_tolerance"] <= 1.0


def _relative_condition(z, alpha, beta, E):
    """|z E'(z) / E(z)| from the mpmath reference, by z E'_{a,b} = (E_{a,b-1} - (b-1) E_{a,b}) / a."""
    Em1 = mittag_leffler_ref(z, alpha, beta - 1.0, dps=20)
    return np.abs((Em1 - (beta - 1.0) * E) / (alpha * E))


_E_AA_XFAIL = pytest.mark.xfail(
    strict=True,
    reason=(
        "known defect of fode.special.mittag_leffler, reported, not fixed here: E_{a,a}(-x) and exp = E_1(-x) "
        "lose relative accuracy in their decaying tails (E_{0.1,0.1}(-100): 2.5e-12; E_{0.5,0.5}(-77.7): 4.5e-14; "
        "E_1(-50) = 8.0e-18 for 1.9e-22)"
    ),
)
_NEG_AXIS = [
    pytest.param(a, b, marks=_E_AA_XFAIL) if a == b else (a, b)
    for a in (0.1, 0.35, 0.6, 0.95, 1.0, 1.3, 1.6, 1.9)
    for b in (0.1, 1.0, 2.2, 3.0)
]
_NEG_AXIS += [pytest.param(a, a, marks=_E_AA_XFAIL) for a in (0.2, 0.5, 0.8)]


@pytest.mark.parametrize("alpha,beta", _NEG_AXIS)
def test_negative_real_axis_meets_target(alpha, beta):
    """Relaxation arguments z in [-100, 0). For 0 < a <= 1 and b >= a, E_{a,b}(-x) is completely
    monotone (positive: Schneider 1996), so its small tail values (E_{0.5,0.5}(-80) = 4.4e-5)
    are meaningful and the error is relative: at most 1e-14 (1 + kappa), kappa = |z E'/E| the
    relative condition number. Elsewhere E has zeros on the axis: the scaled error
    |E - E_ref| / (1 + |E_ref|) <= 1e-14."""
    z = -np.array([1e-3, 0.2, 0.9, 1.7, 4.0, 11.0, 27.0, 50.0, 77.7, 80.0, 100.0])
    ref = mittag_leffler_ref(z, alpha, beta, dps=20)
    val = mittag_leffler(z, alpha, beta)
    assert val.dtype == np.float64
    if alpha <= 1.0 and beta >= alpha:
        assert np.all(ref > 0)
        rel = np.abs(val - ref) / ref
        tol = TARGET * (1.0 + _relative_condition(z, alpha, beta, ref))
        assert np.all(rel <= tol), (z[np.argmax(rel / tol)], np.max(rel / tol))
    else:
        assert np.max(_scaled(val, ref)) <= TARGET


@pytest.mark.parametrize("alpha", [0.2, 0.7, 1.2, 1.8])
def test_complex_grid_within_documented_bound(alpha):
    rng = np.random.default_rng(int(alpha * 10))
    r = 100.0 * rng.random(40) ** 2
    z = r * np.exp(1j * rng.uniform(-np.pi, np.pi, 40))
    for beta in (0.3, 1.5, 2.8):
        ref = mittag_leffler_ref(z, alpha, beta, dps=20)
        fin = np.abs(ref) < 1e300
        err = _scaled(mittag_leffler(z, alpha, beta), ref)[fin]
        tol = error_tolerance(z, alpha, beta, ref)[fin]
        assert np.all(err <= tol), (beta, np.max(err / tol))


@pytest.mark.parametrize("alpha,beta", [(2.0, 0.5), (2.3, 1.0), (3.5, 2.5)])
def test_orders_above_two(alpha, beta):
    z = np.array([-50.0, -3.0, 0.7, 8.0, 2 + 9j, -30 - 4j])
    ref = mittag_leffler_ref(z, alpha, beta, dps=20)
    assert np.max(_scaled(mittag_leffler(z, alpha, beta), ref)) <= 5e-14


# ------------------------------------------------------------------ closed forms


def test_closed_forms():
    x = np.linspace(-60, 30, 301)
    assert np.max(np.abs(mittag_leffler(x, 1.0) - np.exp(x)) / (1 + np.exp(x))) < 2e-14
    t = np.linspace(0, 10, 201)
    assert np.max(np.abs(mittag_leffler(-(t**2), 2.0) - np.cos(t))) < 1e-14
    assert np.max(np.abs(mittag_leffler(t**2, 2.0) - np.cosh(t)) / np.cosh(t)) < 1e-14
    sinc = np.where(t > 0, np.sin(t) / np.where(t > 0, t, 1.0), 1.0)
    assert np.max(np.abs(mittag_leffler(-(t**2), 2.0, 2.0) - sinc)) < 1e-14
    # E_{1/2}(z) = exp(z^2) erfc(-z) = erfcx(-z) (real) = w(-i z) (complex, Faddeeva)
    xr = np.linspace(-50, 5, 221)
    ref = erfcx(-xr)
    assert np.max(np.abs(mittag_leffler(xr, 0.5) - ref) / (1 + ref)) < 1e-14
    zc = np.array([1 + 1j, -3 + 0.5j, -8 - 4j, 5j, -20 + 20j])
    ref = wofz(-1j * zc)
    assert np.max(_scaled(mittag_leffler(zc, 0.5), ref)) < 1e-14


def test_zero_and_small_arguments():
    assert mittag_leffler(0.0, 0.7, 2.5) == pytest.approx(float(rgamma(2.5)), rel=1e-15)
    assert mittag_leffler(0.0, 0.7, -1.0) == 0.0  # 1/Gamma(-1)
    z = np.array([1e-300, -1e-12, 1e-8j])
    np.testing.assert_allclose(mittag_leffler(z, 1.0), np.exp(z), rtol=1e-15)


# ------------------------------------------------------------------ identities (hypothesis)

alphas = st.floats(0.1, 1.9)
betas = st.floats(0.1, 3.0)
moduli = st.floats(0.0, 40.0)
angles = st.floats(-math.pi, math.pi)


def _identity_tol(z, alpha, *values):
    R = abs(z) ** (1.0 / alpha)
    return 64 * EPS * (1.0 + R / alpha) * (1.0 + sum(abs(v) for v in values))


@settings(max_examples=n_examples(60))
@given(alphas, betas, moduli, angles)
def test_recurrence(alpha, beta, r, phi):
    """E_{a,b}(z) = 1/Gamma(b) + z E_{a,a+b}(z)."""
    z = r * complex(math.cos(phi), math.sin(phi))
    if abs(z) ** (1.0 / alpha) > 600:  # overflow range
        return
    e1 = mittag_leffler(z, alpha, beta)
    e2 = mittag_leffler(z, alpha, alpha + beta)
    assert abs(e1 - (rgamma(beta) + z * e2)) <= _identity_tol(z, alpha, e1, z * e2)


@settings(max_examples=n_examples(40))
@given(st.floats(0.1, 0.95), betas, moduli, angles)
def test_duplication(alpha, beta, r, phi):
    """E_{2a,b}(z^2) = (E_{a,b}(z) + E_{a,b}(-z)) / 2."""
    z = r * complex(math.cos(phi), math.sin(phi))
    if abs(z) ** (1.0 / alpha) > 600:
        return
    ep, em = mittag_leffler(np.array([z, -z]), alpha, beta)
    lhs = mittag_leffler(z * z, 2 * alpha, beta)
    assert abs(lhs - (ep + em) / 2) <= _identity_tol(z, alpha, ep, em)


@settings(max_examples=n_examples(30))
@given(alphas, betas, moduli, angles)
def test_conjugate_symmetry_and_real_axis(alpha, beta, r, phi):
    z = r * complex(math.cos(phi), math.sin(phi))
    if abs(z) ** (1.0 / alpha) > 600:
        return
    e, ec = mittag_leffler(np.array([z, z.conjugate()]), alpha, beta)
    assert abs(ec - e.conjugate()) <= _identity_tol(z, alpha, e)
    x = -r
    assert mittag_leffler(x, alpha, beta) == pytest.approx(
        mittag_leffler(complex(x), alpha, beta).real, rel=1e-13, abs=1e-15
    )


# ------------------------------------------------------------------ derivative


@pytest.mark.parametrize("alpha", [0.1, 0.4, 0.8, 1.3, 1.9])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_derivative_is_prabhakar(alpha, k):
    """d^k/dz^k E_{a,b}(z) = k! E^{k+1}_{a,b+a k}(z), the right side from the mpmath series."""
    beta = 1.3
    z = np.array([-0.3, 0.8, -2.0, -9.0, -40.0, -100.0, 3 + 4j, -1 + 0.2j, 20j])
    z = z[np.abs(z) ** (1 / alpha) < 150]
    ref = np.array(
        [
            complex(
                math.factorial(k) * mittag_leffler_mp(complex(zi), alpha, beta + alpha * k, k + 1, dps=20)
            )
            for zi in z
        ]
    )
    val = mittag_leffler_derivative(z, alpha, beta, k)
    assert np.max(_scaled(val, ref)) < 2e-13
    # the three-parameter function with integer gamma goes the same way
    pr = mittag_leffler(z, alpha, beta + alpha * k, gamma=k + 1) * math.factorial(k)
    assert np.max(_scaled(pr, ref)) < 2e-13


@pytest.mark.parametrize("g", [1.05, 1.3, 1.5, 1.75, 1.95])
def test_contact_release_identity(g):
    """d/ds [s E_{g,2}(-s^g)] = E_{g,1}(-s^g): by the chain rule with the derivative, and by
    central differences of s E_{g,2}(-s^g) alone."""
    s = np.linspace(0.05, 12.0, 240)
    z = -(s**g)
    e1 = mittag_leffler(z, g, 1.0)
    chain = mittag_leffler(z, g, 2.0) + g * z * mittag_leffler_derivative(z, g, 2.0)
    assert np.max(np.abs(chain - e1)) < 1e-14 * 10
    h = 1e-4
    f = lambda t: t * mittag_leffler(-(t**g), g, 2.0)  # noqa: E731
    fd = (f(s + h) - f(s - h)) / (2 * h)
    assert np.max(np.abs(fd - e1)) < 1e-8


def test_derivative_k0_and_first_derivative_of_exp():
    z = np.array([-3.0, 0.5, 2.0])
    np.testing.assert_allclose(mittag_leffler_derivative(z, 1.0, 1.0, 0), np.exp(z), rtol=4e-15)
    np.testing.assert_allclose(mittag_leffler_derivative(z, 1.0, 1.0, 2), np.exp(z), rtol=1e-14)
    # d/dz cos(sqrt(-z)) = sin(sqrt(-z)) / (2 sqrt(-z)) for z < 0
    x = np.linspace(0.5, 20, 40)
    np.testing.assert_allclose(
        mittag_leffler_derivative(-(x**2), 2.0), np.sin(x) / (2 * x), rtol=0, atol=1e-14
    )


# ------------------------------------------------------------------ Prabhakar, non-integer gamma


@pytest.mark.parametrize("alpha,beta,gamma", [(0.5, 1.0, 0.5), (0.7, 2.0, 2.5), (0.3, 0.4, 1.7)])
def test_prabhakar_noninteger_gamma(alpha, beta, gamma):
    z = np.array([-0.5, -3.0, -30.0, -100.0, -50 + 10j, -5 - 2j, 0.01 + 0.3j])
    ref = np.array([complex(mittag_leffler_mp(complex(zi), alpha, beta, gamma, dps=20)) for zi in z])
    assert np.max(_scaled(mittag_leffler(z, alpha, beta, gamma), ref)) < 1e-14


def test_prabhakar_noninteger_gamma_outside_region_raises():
    with pytest.raises(ValueError, match="gamma"):
        mittag_leffler(5.0, 0.5, 1.0, 0.5)
    with pytest.raises(ValueError, match="gamma"):
        mittag_leffler(-5.0, 1.5, 1.0, 0.5)


# ------------------------------------------------------------------ interface


def test_dtypes_scalars_and_broadcasting():
    assert isinstance(mittag_leffler(-1.0, 0.5), float)
    assert isinstance(mittag_leffler(-1.0 + 0j, 0.5), complex)
    assert mittag_leffler(np.array([-1, 2]), 0.9).dtype == np.float64  # integer z
    z = np.linspace(-20, 5, 6)[:, None]
    a = np.array([0.3, 0.8, 1.4, 1.9])
    b = np.array([[1.0], [2.0], [0.5], [1.0], [2.5], [1.0]])
    out = mittag_leffler(z, a, b)
    assert out.shape == (6, 4)
    for i in range(6):
        for j in range(4):
            assert out[i, j] == mittag_leffler(z[i, 0], a[j], b[i, 0])


def test_overflow_is_inf_not_nan():
    assert mittag_leffler(100.0, 0.1) == np.inf
    v = mittag_leffler(np.array([100.0 + 1j]), 0.1)
    assert not np.isnan(v.real).any()


@pytest.mark.parametrize(
    "call,name",
    [
        (lambda: mittag_leffler(1.0, 0.0), "alpha"),
        (lambda: mittag_leffler(1.0, -0.5), "alpha"),
        (lambda: mittag_leffler(1.0, 1 + 1j), "alpha"),
        (lambda: mittag_leffler(1.0, np.nan), "alpha"),
        (lambda: mittag_leffler(1.0, 0.5, np.inf), "beta"),
        (lambda: mittag_leffler(1.0, 0.5, 1.0, 0.0), "gamma"),
        (lambda: mittag_leffler(1.0, 0.5, 1.0, -1.0), "gamma"),
        (lambda: mittag_leffler(np.nan, 0.5), "z"),
        (lambda: mittag_leffler(np.array([1.0, np.inf]), 0.5), "z"),
        (lambda: mittag_leffler("x", 0.5), "z"),
        (lambda: mittag_leffler_derivative(1.0, 0.5, 1.0, -1), "k"),
        (lambda: mittag_leffler_derivative(1.0, 0.5, 1.0, 1.5), "k"),
        (lambda: mittag_leffler_derivative(1.0, 0.0), "alpha"),
    ],
)
def test_bad_input(call, name):
    with pytest.raises(ValueError, match=name):
        call()


@pytest.mark.slow
@pytest.mark.parametrize("quick", [False])
def test_accuracy_summary_full(quick):
    for r in accuracy_summary(quick=quick):
        assert r["passed"], r


def test_reference_and_fast_agree_on_mp_inputs():
    with mp.workdps(30):
        v = mittag_leffler_mp(-2.5, 0.8, 1.1)
    assert abs(float(v) - mittag_leffler(-2.5, 0.8, 1.1)) < 1e-15
