"""FLMM starting weights and the order they give at small orders.

References are independent of the code under test: the convolution weights are the
generating function's coefficients from mpmath binomial series, the exact integral of ``t^gamma``
is the closed form ``Gamma(gamma+1)/Gamma(gamma+1+a) t^(gamma+a)``, and the solutions are
mpmath Mittag-Leffler values or a double series (checked against a Talbot Laplace inversion:
0.269568237880359 for y2(1)).
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

import fode
from fode.solvers.schemes.flmm import cq_bdf2_weights, cq_trapezoid_weights
from fode.solvers.starting_weights import exponent_set, flmm_order, starting_exponents, starting_weights
from fode.verification.reference import mittag_leffler_mp


def mp_coefficients(kind, a, N):
    """Taylor coefficients of ``((1+z)/(2(1-z)))^a`` or ``(3/2 - 2z + z^2/2)^(-a) =
    (3/2)^(-a) (1-z)^(-a) (1-z/3)^(-a)``, products of mpmath binomial series."""
    a = mp.mpf(a)
    u = [mp.binomial(a + k - 1, k) for k in range(N + 1)]  # (1-z)^(-a)
    if kind == "trap":
        v, c = [mp.binomial(a, k) for k in range(N + 1)], mp.mpf(2) ** -a  # (1+z)^a
    else:
        v, c = [u[k] / mp.mpf(3) ** k for k in range(N + 1)], mp.mpf(1.5) ** -a
    return [c * mp.fsum(u[i] * v[n - i] for i in range(n + 1)) for n in range(N + 1)]


CQ = {"trap": cq_trapezoid_weights, "bdf2": cq_bdf2_weights}


def eoc(errs):
    return np.log2(np.asarray(errs[:-1]) / np.asarray(errs[1:]))


@pytest.mark.parametrize("kind", ["trap", "bdf2"])
@pytest.mark.parametrize("a", [0.05, 0.1, 0.2, 0.5])
def test_starting_weights_make_the_rule_exact_for_every_exponent(a, kind):
    # sum_j omega_{n-j} j^g + sum_j w_{n,j} j^g = Gamma(g+1)/Gamma(g+1+a) n^(g+a), summed in
    # mpmath with binomial-series coefficients; rows below and beyond the exactly computed
    # block (128) are both checked. float64 weights can only satisfy it up to the rounding of
    # the terms, eps * sum_j |w_{n,j}| j^g (these sums cancel) and eps n^(g+a) in the far rows.
    N = 300
    exps = starting_exponents(a, kind)
    W = starting_weights(a, CQ[kind](a, N + 1), exps, kind)
    with mp.workdps(40):
        om = mp_coefficients(kind, a, N)
        for _r, g in enumerate(exps):
            gm = mp.mpf(float(g))
            pw = [mp.mpf(j) ** gm if j > 0 else mp.mpf(1 if g == 0 else 0) for j in range(N + 1)]
            exact_c = mp.gamma(gm + 1) / mp.gamma(gm + 1 + a)
            for n in (1, 2, len(exps), 40, 127, 128, 129, 300):
                quad = mp.fsum(om[n - j] * pw[j] for j in range(n + 1))
                start = mp.fsum(mp.mpf(W[n, j]) * pw[j] for j in range(len(exps)))
                exact = exact_c * mp.mpf(n) ** (gm + a)
                scale = 1e-16 * float(mp.fsum(abs(mp.mpf(W[n, j])) * pw[j] for j in range(len(exps))) + exact)
                # exact rows (n < 128): rounding of the result only; float64 rows: the defect's
                # cancellation (a few digits, amplified by ||V^-1|| up to 1e7)
                tol = 50 * scale if n < 128 else 1e3 * scale
                assert abs(float(quad + start - exact)) <= tol, (float(g), n)


def test_exponent_set_is_lubichs_and_the_order_follows_what_is_left_out():
    assert list(exponent_set(0.5)) == [0.0, 0.5, 1.0]  # gamma <= 1, as FLMM2
    assert list(exponent_set([0.25, 0.4])) == [0.0, 0.25, 0.4, 0.5, 0.65, 0.75, 0.8, 0.9, 1.0]
    assert flmm_order(0.1, exponent_set(0.1)) == 2.0
    assert flmm_order(0.1, [0.0, 0.1, 0.2, 0.3]) == pytest.approx(1.4)
    # the chosen sets: all of Lubich's set down to a = 0.15, truncated below
    for a in (0.15, 0.2, 0.25, 0.5, 0.8):
        assert flmm_order(a, starting_exponents(a)) == 2.0
    assert flmm_order(0.1, starting_exponents(0.1)) == pytest.approx(1.6)
    assert flmm_order(0.05, starting_exponents(0.05)) == pytest.approx(1.25)


def relax_errors(a, method, Ns):
    ex = float(mittag_leffler_mp(-1, a, 1, 1, dps=30))
    return [
        abs(fode.solve(lambda t, y: -y, (0, 1), [1.0], a, n_steps=N, method=method).y[0, -1] - ex) for N in Ns
    ]


# measured (flmm-trap, N = 128..512): a = 0.05 EOC 1.16, error(512) 1.1e-10; a = 0.1 1.41, 1.2e-10;
# a = 0.2 1.56-1.61 (rising to 1.75 at 4096; bdf2 1.42-1.52, 2.1e-9), 6.4e-10. With the former cap of 4 exponents:
# 1.13 / 1.2e-9, 1.29 / 6.0e-9, 1.67 / 8.1e-9. The asymptotic orders are 1.25, 1.6 and 2
# (flmm_order); at these N the EOC is still below them.
@pytest.mark.parametrize("method", ["flmm-trap", "flmm-bdf2"])
@pytest.mark.parametrize(
    "a,eoc_band,err_512", [(0.05, (1.1, 1.3), 3e-10), (0.1, (1.35, 1.65), 3e-10), (0.2, (1.35, 2.05), 3e-9)]
)
def test_eoc_at_small_order(method, a, eoc_band, err_512):
    errs = relax_errors(a, method, [128, 256, 512])
    orders = eoc(errs)
    assert np.all((orders > eoc_band[0]) & (orders < eoc_band[1])), orders
    assert errs[-1] < err_512, errs


def system_exact(a=0.25, b=0.4, T=1.0):
    """``D^a y1 = -y1``, ``D^b y2 = y1 - y2``, ``y(0) = (1, 0)``: ``Y2 = Y1 / (p^b + 1)``, so
    ``y2 = sum_{k,l>=0} (-1)^(k+l) t^(ak+b(l+1)) / Gamma(1+ak+b(l+1))``."""
    with mp.workdps(40):
        am, bm, t = mp.mpf(a), mp.mpf(b), mp.mpf(T)
        y2 = mp.mpf(0)
        for k in range(400):
            row = mp.mpf(0)
            for ell in range(400):
                e = am * k + bm * (ell + 1)
                term = t**e * mp.rgamma(1 + e)
                row += (-1) ** (k + ell) * term
                if e > 3 and abs(term) < mp.mpf(10) ** -35:
                    break
            y2 += row
            if am * k > 3 and abs(row) < mp.mpf(10) ** -35:
                break
        return np.array([float(mittag_leffler_mp(-(t**am), a, 1, 1, dps=30)), float(y2)])


def test_system_series_reference():
    assert system_exact()[1] == pytest.approx(0.269568237880359, rel=1e-13)  # Talbot inversion


@pytest.mark.parametrize("method", ["flmm-trap", "flmm-bdf2"])
def test_two_order_system(method):
    # exponents {0, .25, .4, .5, .65, .75} (0.8 left out): order 1.8 at T. Measured at
    # N = 128, 256, 512: y1 errors 1.7e-9, 1.4e-10, 7.6e-11 (trap; they change sign near
    # N = 300, so no clean EOC) and 6.3e-9, 1.4e-9, 2.0e-10 (bdf2), against 9.7e-8, 3.5e-8,
    # 1.2e-8 (EOC 1.43-1.52) with the former 4 exponents; y2 EOC 2.10, 2.29 (trap), 1.79, 1.96
    ex = system_exact()
    errs = []
    for N in (128, 256, 512):
        r = fode.solve(
            lambda t, y: np.array([-y[0], y[0] - y[1]]),
            (0, 1),
            [1.0, 0.0],
            [0.25, 0.4],
            n_steps=N,
            method=method,
        )
        errs.append(np.abs(r.y[:, -1] - ex))
    errs = np.array(errs)
    assert np.all(errs[1:, 0] < 2e-9), errs[:, 0]
    assert np.all(eoc(errs[:, 1]) > 1.7), eoc(errs[:, 1])
    assert math.isclose(flmm_order([0.25, 0.4], starting_exponents([0.25, 0.4])), 1.8)


@pytest.mark.parametrize("method", ["flmm-trap", "flmm-bdf2"])
def test_float64_far_rows_of_the_starting_weights_leave_the_solution_at_rounding_level(method, monkeypatch):
    # rows n >= 128 of the weights are float64 (their defects lose digits to cancellation);
    # computing every row exactly (200-bit integers, mpmath) changes the solution only at the
    # rounding level, so the FLMMs' error on forced-ml-a0.7 is no starting-weight floor
    import fode.solvers.starting_weights as sw
    from fode.verification.exact import forced_ml

    p = forced_ml(0.7)
    N = 512

    def run():
        return fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, n_steps=N).y[0]

    default = run()
    monkeypatch.setattr(sw, "_EXACT_ROWS", N + 1)
    exact_rows = run()
    assert np.max(np.abs(default - exact_rows)) < 1e-13
