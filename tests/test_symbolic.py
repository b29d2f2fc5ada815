"""sympy checks of fode.verification.symbolic: they pass, and a wrong identity fails."""

from __future__ import annotations

import pytest
import sympy as sp

from fode.verification.symbolic import (
    caputo,
    check_identity,
    fractional_integral,
    is_zero,
    riemann_liouville,
    run_symbolic_checks,
    s,
    t,
    transition_sum,
    tstar,
)


@pytest.fixture(scope="module")
def checks():
    return run_symbolic_checks()


def test_every_symbolic_check_passes(checks):
    failed = [c for c in checks if not c["passed"]]
    assert not failed, failed
    names = " ".join(c["name"] for c in checks)
    for topic in ("Eq. (13)", "n=1", "n=2", "power rule", "contact phase", "oscillator", "velocity"):
        assert topic in names
    assert all(set(c) == {"name", "passed", "detail"} for c in checks)


def test_wrong_power_rule_fails():
    a, b = sp.symbols("a b", positive=True)
    rl = sp.diff(fractional_integral(s**b, s, 1 - a), s)
    wrong = sp.gamma(b + 1) / sp.gamma(b - a) * s ** (b - a)  # Gamma(b-a) instead of Gamma(b+1-a)
    pts = [{a: sp.Rational(1, 3), b: sp.Rational(5, 2), s: sp.Rational(7, 5)}]
    res = check_identity("wrong power rule", rl, wrong, pts)
    assert not res["passed"]
    assert "does NOT simplify" in res["detail"]
    right = sp.gamma(b + 1) / sp.gamma(b + 1 - a) * s ** (b - a)
    assert check_identity("right power rule", rl, right, pts)["passed"]


def test_transition_without_the_derivative_term_fails():
    """For n = 2 Eq. (13) needs the l = 1 term f'(t*) (t-t*)^(1-a)/Gamma(2-a); drop it and the
    check must fail on f = t^2 with t* != 0."""
    alpha = sp.Rational(3, 2)
    f = t**2
    lhs = riemann_liouville(f, alpha)
    full = transition_sum(f, alpha) + caputo(f, alpha)
    missing = (t - tstar) ** (-alpha) / sp.gamma(1 - alpha) * f.subs(t, tstar) + caputo(f, alpha)
    pts = [{tstar: sp.Rational(1, 2), t: sp.Rational(3, 2)}]
    assert check_identity("Eq. 13", lhs, full, pts)["passed"]
    assert not check_identity("Eq. 13 without l=1", lhs, missing, pts)["passed"]


def test_closed_forms_independent_of_the_engine():
    # RL of a constant: t^(-1/2)/Gamma(1/2) = 1/sqrt(pi t); RL of t^(1/2) of order 1/2: sqrt(pi)/2
    half = sp.Rational(1, 2)
    assert is_zero(riemann_liouville(sp.Integer(1), half, lower=0) - 1 / sp.sqrt(sp.pi * t))
    assert is_zero(riemann_liouville(sp.sqrt(t), half, lower=0) - sp.sqrt(sp.pi) / 2)
    # Caputo of a constant is zero; Caputo of t of order 3/2 is zero (second derivative vanishes)
    assert caputo(sp.Integer(5), sp.Rational(1, 3)) == 0
    assert caputo(3 * t + 1, sp.Rational(3, 2)) == 0


def test_is_zero_rejects_nonzero():
    assert not is_zero(sp.gamma(sp.Rational(1, 3)) - 3 * sp.gamma(sp.Rational(4, 3)) + sp.Rational(1, 10**30))
    assert is_zero(sp.gamma(sp.Rational(-1, 3)) + 3 * sp.gamma(sp.Rational(2, 3)))


def test_bad_input_raises():
    with pytest.raises(ValueError, match="alpha"):
        riemann_liouville(t, 1)
    with pytest.raises(ValueError, match="unsupported term"):
        fractional_integral(sp.log(s + 1), s, sp.Rational(1, 2))
    with pytest.raises(ValueError, match="order"):
        fractional_integral(s, s, -1)
    with pytest.raises(ValueError, match="exponent"):
        fractional_integral(s ** sp.Rational(-3, 2), s, sp.Rational(1, 2))
