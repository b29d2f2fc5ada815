"""The exact-solution catalogue: every exact solution satisfies its own equation."""

from __future__ import annotations

import dataclasses

import mpmath as mp
import numpy as np
import pytest
import scipy.integrate
import scipy.special

from fode.verification import exact as ex
from fode.verification.exact import METHODS, Problem, catalogue, volterra_residual

CATALOGUE = catalogue()


def _ml_series(z, alpha, beta=1, dps=40):
    """Private power series of E_{alpha,beta}(z) (fine for |z| <= 2): independent of the reference."""
    with mp.workdps(dps):
        z, alpha, beta = mp.mpf(z), mp.mpf(alpha), mp.mpf(beta)
        return mp.nsum(lambda k: z**k * mp.rgamma(alpha * k + beta), [0, mp.inf])


def test_catalogue_has_every_problem_family_with_unique_names():
    names = [p.name for p in CATALOGUE]
    assert len(set(names)) == len(names)
    for prefix in (
        "relax-a0.3",
        "relax-a1.5",
        "forced-",
        "dff-a0.5",
        "multi-order",
        "contact-system",
        "contact-oscillator",
    ):
        assert any(n.startswith(prefix) for n in names), prefix
    for p in CATALOGUE:
        assert set(p.expected_order) == set(METHODS)
        assert p.note
        assert p.n_steps[-1] > p.n_steps[0] and p.n_steps_quick[-1] > p.n_steps_quick[0]


@pytest.mark.parametrize("problem", CATALOGUE, ids=lambda p: p.name)
def test_exact_solution_satisfies_volterra_form(problem: Problem):
    T = problem.t_span[1]
    y = problem.exact(np.array([0.0, T / 2, T]))
    assert y.shape == (problem.n, 3) and np.all(np.isfinite(y))
    orders = problem.orders
    y0 = np.atleast_2d(problem.y0) if np.ndim(problem.y0) == 2 else np.asarray(problem.y0)[None, :]
    assert y0.shape[0] == (2 if orders.max() > 1 else 1)
    np.testing.assert_allclose(y[:, 0], y0[0], atol=1e-15)
    assert volterra_residual(problem, [T / 2, T]) < 1e-12


def test_volterra_residual_detects_a_wrong_equation():
    p = ex.contact_system(0.5)
    wrong = dataclasses.replace(p, fun=lambda t, y: p.fun(t, y) + np.array([0.0, 0.0, 1e-3]), _cache={})
    assert volterra_residual(wrong, [1.0]) > 1e-4
    q = ex.relaxation(0.8)
    wrong = dataclasses.replace(
        q, exact_point=lambda t: [q.exact_point(t)[0] * (1 + mp.mpf("1e-6"))], _cache={}
    )
    assert volterra_residual(wrong, [1.0]) > 1e-8


def test_relaxation_half_closed_form():
    """E_{1/2}(-t^(1/2)) = exp(t) erfc(sqrt(t)) = erfcx(sqrt(t))."""
    t = np.array([0.0, 0.1, 0.5, 1.0])
    np.testing.assert_allclose(ex.relaxation(0.5).exact(t)[0], scipy.special.erfcx(np.sqrt(t)), rtol=1e-14)


def test_reference_values_against_a_private_series():
    T = mp.mpf(1)
    assert abs(ex.relaxation(0.8).exact_final[0] - float(_ml_series(-1, 0.8))) < 1e-15
    assert abs(ex.relaxation(1.5).exact_final[0] - float(_ml_series(-1, 1.5))) < 1e-15
    # contact phase z(T) = v0 T E_{g,2}(-lam T^g) + (F/m) T^2 E_{g,3}(-lam T^g), g = 1.5, lam = 1
    z = 1.0 * T * _ml_series(-1, 1.5, 2) + 0.5 * T**2 * _ml_series(-1, 1.5, 3)
    assert abs(ex.contact_oscillator(0.5).exact_final[0] - float(z)) < 1e-15
    y = ex.forced_ml(0.7).exact_final[0]
    assert abs(y - float(_ml_series(-2, 0.7) + _ml_series(-2, 0.7, 1.7))) < 1e-15


def test_multi_order_second_component_by_solve_ivp():
    """y2' = y1 - y2 with the exact y1: an order-1 problem for scipy's solve_ivp."""
    p = ex.multi_order_system(0.6)

    def y1(t):
        return float(ex._ml(-(mp.mpf(t) ** 0.6), 0.6, 1))

    sol = scipy.integrate.solve_ivp(
        lambda t, y: [y1(t) - y[0]],
        (0.0, 1.0),
        [0.0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        t_eval=[0.5, 1.0],
    )
    np.testing.assert_allclose(sol.y[0], p.exact(np.array([0.5, 1.0]))[1], rtol=1e-9)


def test_contact_system_and_oscillator_share_z():
    t = np.array([0.3, 1.0])
    zs = ex.contact_system(0.5).exact(t)
    zo = ex.contact_oscillator(0.5).exact(t)
    np.testing.assert_allclose(zs[0], zo[0], rtol=1e-15)
    # z' = v: finite-difference derivative of z against the closed-form v
    zsys = ex.contact_system(0.5)
    with mp.workdps(30):  # the reference gives 30 digits: a fixed step, error ~ h^2 + 1e-30/h
        dz = mp.diff(lambda s: zsys.exact_point(s)[0], mp.mpf("0.7"), h=mp.mpf("1e-9"))
    assert abs(float(dz) - zsys.exact(np.array([0.7]))[1, 0]) < 1e-13


def test_bad_input():
    with pytest.raises(ValueError, match="alpha"):
        ex.relaxation(1.0)
    with pytest.raises(ValueError, match="alpha"):
        ex.forced_polynomial(1.2)
    with pytest.raises(ValueError, match="m and K"):
        ex.contact_system(0.5, m=-1.0)
    with pytest.raises(ValueError, match="t_span"):
        ex.relaxation(0.5).exact(np.array([2.0]))
    with pytest.raises(ValueError, match="name"):
        ex.get_problem("nope")
