"""Contact laws, their calibration and the analytic rebound references (no fode solver here).

References are independent of the code under test: scipy's solve_ivp on the ordinary
contact ODEs, closed forms (sin, cos, exp, Hertz's Gamma-function contact time) and the
Volterra identity of the Mittag-Leffler solution evaluated by mpmath quadrature.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fode.contact import (
    Fractional,
    KuwabaraKono,
    LinearSpringDashpot,
    WaltonBraun,
    law_from_name,
)
from fode.contact.analytic import (
    critical_alpha,
    fractional_dimensionless,
    fractional_rebound,
    linear_rebound,
    linear_trajectory,
    mittag_leffler_series,
    walton_braun_contact_time,
)
from fode.contact.calibration import (
    calibrate_kuwabara_kono,
    kuwabara_kono_dimensionless,
    kuwabara_kono_rebound,
)

M = 0.0042  # the paper's particle mass (kg)


# ----------------------------------------------------------------------------- forces


def test_force_formulas_vectorised():
    z = np.array([0.0, 1e-4, 2e-4, 3e-4])
    zd = np.array([0.2, 0.1, -0.1, -0.3])
    lin = LinearSpringDashpot(5000.0, 0.4)
    np.testing.assert_allclose(lin.force(z, zd), 0.4 * zd + 5000.0 * z, rtol=1e-15)
    kk = KuwabaraKono(1e6, 30.0)
    np.testing.assert_allclose(kk.force(z, zd), 30.0 * zd * z**0.5 + 1e6 * z**1.5, rtol=1e-14)
    assert kk.force(-1e-4, 0.0) < 0  # Eq. 8 keeps sign(z)
    assert lin.memory_order is None and kk.memory_order is None
    assert not lin.tracks_max_overlap and lin.at_onset(0.2, 3) is lin


def test_walton_braun_hysteresis():
    wb = WaltonBraun(1000.0, 4000.0)
    assert wb.e == pytest.approx(0.5, rel=1e-15) and wb.tracks_max_overlap
    zm = 2e-3
    zp = zm * (1 - 1000.0 / 4000.0)
    assert float(wb.plastic_overlap(zm)) == pytest.approx(zp)
    # loading above the running maximum, unloading below it, continuous at z = max_overlap
    assert float(wb.force(3e-3, 0.1, max_overlap=zm)) == pytest.approx(3.0)
    assert float(wb.force(zm, 0.0, max_overlap=zm)) == pytest.approx(1000.0 * zm)
    assert float(wb.force(zm * (1 - 1e-12), 0.0, max_overlap=zm)) == pytest.approx(1000.0 * zm, rel=1e-9)
    assert float(wb.force(1.8e-3, -0.1, max_overlap=zm)) == pytest.approx(4000.0 * (1.8e-3 - zp))
    # never tensile below the plastic overlap
    assert float(wb.force(0.5 * zp, -0.1, max_overlap=zm)) == 0.0
    np.testing.assert_allclose(wb.force(np.array([1e-3, 2e-3])), [1.0, 2.0])  # first loading


def test_fractional_limits_and_memory():
    k, c = 5000.0, 0.4
    z, zd, w = np.array([1e-4, 2e-4]), np.array([0.1, -0.2]), np.array([3e-3, -1e-3])
    spring, dashpot = Fractional(k, c, 0.0), Fractional(k, c, 1.0)
    assert spring.memory_order is None and dashpot.memory_order is None
    np.testing.assert_array_equal(spring.force(z, zd), k * z)
    np.testing.assert_array_equal(dashpot.force(z, zd), c * zd)
    f = Fractional(k, c, 0.3)
    assert f.memory_order == pytest.approx(0.7)
    assert f.stiffness_factor == pytest.approx(c**0.3 * k**0.7, rel=1e-15)
    np.testing.assert_allclose(f.force(z, zd, w=w), c**0.3 * k**0.7 * w, rtol=1e-15)
    with pytest.raises(ValueError, match="w"):
        f.force(z, zd)


def test_variable_order_resolved_at_onset():
    law = Fractional(
        5000.0, 0.4, lambda impact_velocity, cluster_size: min(0.9, 0.1 * cluster_size + impact_velocity)
    )
    with pytest.raises(ValueError, match="at_onset"):
        _ = law.memory_order
    fixed = law.at_onset(0.2, 3)
    assert fixed.alpha == pytest.approx(0.5) and fixed.memory_order == pytest.approx(0.5)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Fractional(1.0, 1.0, lambda **kw: 1.5).at_onset(0.2, 1)


@pytest.mark.parametrize(
    "make, word",
    [
        (lambda: LinearSpringDashpot(-1.0, 0.1), "k"),
        (lambda: LinearSpringDashpot(1.0, -0.1), "c"),
        (lambda: KuwabaraKono(0.0, 0.1), "k"),
        (lambda: WaltonBraun(1.0, 0.5), "k_unload"),
        (lambda: Fractional(1.0, 1.0, 1.2), "alpha"),
        (lambda: Fractional(1.0, 1.0, -0.1), "alpha"),
        (lambda: Fractional(1.0, 1.0, float("nan")), "alpha"),
        (lambda: Fractional(1.0, 0.0, 0.5), "c"),
        (lambda: law_from_name("hertz", k=1.0, c=1.0), "law"),
        (lambda: law_from_name("walton-braun", k=1.0), "k_unload"),
        (lambda: LinearSpringDashpot.from_restitution(0.8, 1e-3, -M), "mass"),
        (lambda: LinearSpringDashpot.from_restitution(1.5, 1e-3, M), "e"),
        (lambda: LinearSpringDashpot(1.0, 0.1).restitution(M, release="gap"), "release"),
        (lambda: linear_rebound(1.0, 0.1, M, velocity=0.0), "velocity"),
        (lambda: calibrate_kuwabara_kono(0.8, 1e-3, M, velocity=-0.2), "velocity"),
    ],
)
def test_bad_input_names_the_parameter(make, word):
    with pytest.raises(ValueError, match=word):
        make()


# ------------------------------------------------------------------------ linear law


def _ode_rebound(force, mass, v0, release, t_end):
    """Independent reference: solve_ivp (DOP853, rtol 1e-12) with a located release event."""

    def rhs(t, y):
        return [y[1], -force(y[0], y[1]) / mass]

    ev = (lambda t, y: y[0]) if release == "overlap" else (lambda t, y: force(y[0], y[1]))
    ev.terminal, ev.direction = True, -1
    s = solve_ivp(rhs, (0.0, t_end), [0.0, v0], method="DOP853", rtol=1e-12, atol=1e-20, events=ev)
    return -s.y_events[0][0][1] / v0, s.t_events[0][0]


@pytest.mark.parametrize("release", ["overlap", "force"])
@pytest.mark.parametrize("k, c", [(5000.0, 0.4), (5000.0, 4.0), (1.0, 0.2)])
def test_linear_closed_forms_match_ode(k, c, release):
    ref_e, ref_t = _ode_rebound(lambda z, v: c * v + k * z, M if k > 1 else 1.0, 0.2, release, 1e3)
    r = linear_rebound(k, c, M if k > 1 else 1.0, 0.2, release)
    assert r.released
    assert r.restitution == pytest.approx(ref_e, rel=1e-9)
    assert r.contact_time == pytest.approx(ref_t, rel=1e-9)


def test_linear_force_release_overdamped_and_overlap_never():
    k, c, m = 1.0, 5.0, 1.0  # gamma = 2.5 > omega0 = 1
    r = linear_rebound(k, c, m, 1.0, "force")
    ref_e, ref_t = _ode_rebound(lambda z, v: c * v + k * z, m, 1.0, "force", 100.0)
    assert r.restitution == pytest.approx(ref_e, rel=1e-9) and r.contact_time == pytest.approx(
        ref_t, rel=1e-9
    )
    never = linear_rebound(k, c, m, 1.0, "overlap")
    assert not never.released and never.restitution == 0.0 and math.isinf(never.contact_time)


@pytest.mark.parametrize("release", ["overlap", "force"])
@pytest.mark.parametrize("e", [0.95, 0.5, 0.1])
def test_linear_from_restitution_round_trip(e, release):
    law = LinearSpringDashpot.from_restitution(e, 2e-3, M, release=release)
    assert law.restitution(M, release) == pytest.approx(e, rel=1e-12)
    assert law.contact_time(M, release) == pytest.approx(2e-3, rel=1e-12)


def test_linear_trajectory_with_gravity_matches_ode():
    k, c, m, v0, g = 50.0, 0.05, M, 0.3, 9.81
    t = np.linspace(0.0, 0.05, 7)
    s = solve_ivp(
        lambda t, y: [y[1], g - (c * y[1] + k * y[0]) / m],
        (0, 0.05),
        [0, v0],
        t_eval=t,
        rtol=1e-12,
        atol=1e-16,
        method="DOP853",
    )
    z, zd = linear_trajectory(k, c, m, v0, t, gravity=g)
    np.testing.assert_allclose(z, s.y[0], rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(zd, s.y[1], rtol=1e-8, atol=1e-12)


# --------------------------------------------------------------------- Walton-Braun law


@pytest.mark.parametrize("release", ["overlap", "force"])
def test_walton_braun_time_and_inverse(release):
    k, ku = 1000.0, 2500.0
    e = math.sqrt(k / ku)
    # reference: piecewise solve_ivp (loading to the peak, unloading to z_p, free flight)
    s1 = solve_ivp(
        lambda t, y: [y[1], -k * y[0] / M],
        (0, 1),
        [0, 0.2],
        rtol=1e-12,
        atol=1e-18,
        method="DOP853",
        events=lambda t, y: y[1],
    )
    zm = s1.y_events[0][0][0]
    zp = zm * (1 - k / ku)

    def ev(t, y):
        return y[0] - zp

    ev.terminal = True
    s2 = solve_ivp(
        lambda t, y: [y[1], -ku * (y[0] - zp) / M],
        (0, 1),
        [zm, 0.0],
        rtol=1e-12,
        atol=1e-18,
        method="DOP853",
        events=ev,
    )
    v = s2.y_events[0][0][1]
    t_ref = s1.t_events[0][0] + s2.t_events[0][0] + (zp / -v if release == "overlap" else 0.0)
    assert -v / 0.2 == pytest.approx(e, rel=1e-9)
    assert walton_braun_contact_time(k, ku, M, release) == pytest.approx(t_ref, rel=1e-9)
    law = WaltonBraun.from_restitution(e, t_ref, M, release=release)
    assert law.k == pytest.approx(k, rel=1e-9) and law.k_unload == pytest.approx(ku, rel=1e-9)


# ------------------------------------------------------------------ Kuwabara-Kono law


def test_kuwabara_kono_hertz_limit():
    # undamped Hertz: s_c = 2 zeta_max sqrt(pi) Gamma(7/5) / Gamma(9/10), zeta_max = (5/4)^(2/5)
    zmax = 1.25**0.4
    s_c = 2 * zmax * math.sqrt(math.pi) * math.gamma(1.4) / math.gamma(0.9)
    r = kuwabara_kono_dimensionless(0.0)
    assert r.contact_time == pytest.approx(s_c, rel=1e-9)
    assert r.max_overlap == pytest.approx(zmax, rel=1e-9)
    assert r.restitution == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("release", ["overlap", "force"])
def test_kuwabara_kono_calibration(release):
    law = calibrate_kuwabara_kono(0.6, 1e-3, M, 0.2, release=release)
    r = kuwabara_kono_rebound(law.k, law.c, M, 0.2, release)
    assert r.restitution == pytest.approx(0.6, rel=1e-9) and r.contact_time == pytest.approx(1e-3, rel=1e-9)
    # independent: the dimensional ODE with solve_ivp
    ref_e, ref_t = _ode_rebound(lambda z, v: float(law.force(z, v)), M, 0.2, release, 1.0)
    assert ref_e == pytest.approx(0.6, rel=1e-7) and ref_t == pytest.approx(1e-3, rel=1e-7)


# ------------------------------------------------------------------- fractional law


def test_mittag_leffler_series_exact_cases():
    for x in (0.3, 2.0, 7.5, 20.0):
        assert mittag_leffler_series(-x * x, 2.0, 2.0) == pytest.approx(math.sin(x) / x, abs=1e-15)
        assert mittag_leffler_series(-x * x, 2.0, 1.0) == pytest.approx(math.cos(x), abs=1e-15)
        assert mittag_leffler_series(-x, 1.0, 1.0) == pytest.approx(math.exp(-x), rel=1e-13, abs=1e-300)
        assert mittag_leffler_series(-x, 1.0, 2.0) == pytest.approx((1 - math.exp(-x)) / x, rel=1e-14)


def test_mittag_leffler_series_against_pymittagleffler():
    ml = pytest.importorskip("pymittagleffler")
    for g, b in ((1.7, 2.0), (1.3, 1.0), (1.55, 1.55)):
        for x in (0.5, 4.0, 15.0):
            ref = complex(np.asarray(ml.mittag_leffler(-x + 0j, g, b))).real
            assert mittag_leffler_series(-x, g, b) == pytest.approx(ref, rel=1e-10, abs=1e-13)


def test_fractional_solution_satisfies_volterra_identity():
    """z'' = -D^a z with z(0)=0, z'(0)=1 gives z'(t) + I^(2-a)[z'](t) = 1 (mpmath quadrature)."""
    a = 0.35
    g = 2 - a

    def dz(s):
        return mittag_leffler_series(-(float(s) ** g), g, 1.0)

    for t in (0.7, 2.5):
        integral = mpmath.quad(lambda s, t=t: (t - s) ** (1 - a) * dz(s), [0, t]) / mpmath.gamma(2 - a)
        assert dz(t) + float(integral) == pytest.approx(1.0, abs=1e-12)


def test_fractional_limits_and_monotone_restitution():
    spring = fractional_dimensionless(0.0)
    assert spring.contact_time == pytest.approx(math.pi, rel=1e-14) and spring.restitution == pytest.approx(
        1.0, rel=1e-14
    )
    es = [fractional_dimensionless(a).restitution for a in (0.0, 0.1, 0.2, 0.3)]
    assert all(x > y for x, y in zip(es, es[1:], strict=False)) and all(0 < x <= 1 for x in es)
    assert not fractional_dimensionless(1.0).released
    # force release: contact ends at the first zero of E_{g,g}; it exists beyond the critical order
    f = fractional_dimensionless(0.6, release="force")
    assert f.released and 0 < f.restitution < 1


def test_critical_order_brackets_release():
    ac = critical_alpha()
    assert 0.3 < ac < 0.5
    below, above = fractional_dimensionless(ac - 1e-3), fractional_dimensionless(ac + 1e-3)
    assert below.released and 0 < below.restitution < 0.05
    assert not above.released


def test_fractional_rebound_scaling():
    k, c, a, v0 = 5000.0, 0.4, 0.3, 0.2
    r = fractional_rebound(k, c, a, M, v0)
    d = fractional_dimensionless(a)
    T = (c**a * k ** (1 - a) / M) ** (-1 / (2 - a))
    assert r.contact_time == pytest.approx(d.contact_time * T, rel=1e-14)
    assert r.restitution == d.restitution
    assert r.max_overlap == pytest.approx(d.max_overlap * v0 * T, rel=1e-14)


def test_mittag_leffler_series_against_verification_reference():
    ref_mod = pytest.importorskip("fode.verification.reference")
    for g, b in ((1.7, 2.0), (1.3, 1.0), (1.6, 1.6), (1.9, 3.0)):
        for x in (0.5, 4.0, 15.0, 30.0):
            ref = float(ref_mod.mittag_leffler_mp(-x, g, b, dps=30))
            assert mittag_leffler_series(-x, g, b) == pytest.approx(ref, rel=1e-13, abs=1e-16)
