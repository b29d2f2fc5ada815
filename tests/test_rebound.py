"""Numerical single-contact rebounds (fode.solve) against the analytic references.

The references (fode.contact.analytic, fode.contact.calibration) are independent of the
fractional solver: closed forms, the Mittag-Leffler solution summed in mpmath, and scipy's
solve_ivp for the Kuwabara-Kono ODE (they are themselves checked in test_contact_laws.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import n_examples
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fode.contact import Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.contact.analytic import analytic_rebound, linear_loaded_rebound
from fode.contact.calibration import kuwabara_kono_rebound
from fode.contact.rebound import contact_time_scale, rebound

M, V = 0.0042, 0.2  # the paper's particle mass (kg) and impact speed (m/s)
K, C = 5000.0, 0.4  # the paper's k (N/m) and c (kg/s)

CASES = [
    (LinearSpringDashpot(K, C), 0.0),
    (LinearSpringDashpot(K, 4.0), 0.0),
    (LinearSpringDashpot(K, C), 9.81),
    (WaltonBraun(K, 8000.0), 0.0),
    (Fractional(K, C, 0.0), 0.0),
    (Fractional(K, C, 0.05), 0.0),
    (Fractional(K, C, 0.2), 0.0),
    (Fractional(K, C, 0.3), 0.0),
    (Fractional(K, C, 0.3), 9.81),
]


def _ids(case):
    law, g = case
    return f"{law.name}-{getattr(law, 'alpha', getattr(law, 'c', ''))}-g{g}"


@pytest.mark.parametrize("release", ["overlap", "force"])
@pytest.mark.parametrize("case", CASES, ids=[_ids(c) for c in CASES])
def test_default_settings_match_analytic_to_1e6(case, release):
    law, g = case
    ref = analytic_rebound(law, M, V, gravity=g, release=release)
    r = rebound(law, M, V, gravity=g, release=release)
    assert ref.released and r.released and r.status == 1
    assert r.restitution == pytest.approx(ref.restitution, rel=1e-6)
    assert r.contact_time == pytest.approx(ref.contact_time, rel=1e-6)
    assert r.max_overlap == pytest.approx(ref.max_overlap, rel=1e-6)
    assert abs(r.overlap[-1]) < 1e-12 * ref.max_overlap or release == "force"


@pytest.mark.parametrize("release", ["overlap", "force"])
def test_kuwabara_kono_matches_solve_ivp(release):
    law = KuwabaraKono(5.87e6, 351.0)
    ref = kuwabara_kono_rebound(law.k, law.c, M, V, release)
    r = rebound(law, M, V, release=release)
    assert r.restitution == pytest.approx(ref.restitution, rel=1e-6)
    assert r.contact_time == pytest.approx(ref.contact_time, rel=1e-6)
    assert r.max_overlap == pytest.approx(ref.max_overlap, rel=1e-6)


def test_loaded_fractional_spring_equals_loaded_linear_spring():
    # two independent closed forms: the ML solution at a = 0 and the oscillator trajectory
    a = analytic_rebound(Fractional(K, C, 0.0), M, V, gravity=9.81)
    b = linear_loaded_rebound(K, 0.0, M, V, 9.81)
    assert a.contact_time == pytest.approx(b.contact_time, rel=1e-10)
    assert a.restitution == pytest.approx(b.restitution, rel=1e-10)


def _fit_order(hs, errs):
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


@pytest.mark.parametrize(
    "law, expected",
    [
        (Fractional(K, C, 0.3), 1.7),  # PECE: order 1 + (memory order 1 - a) = 2 - a
        (Fractional(K, C, 0.1), 1.9),
        (LinearSpringDashpot(K, C), 2.0),
    ],
)
def test_contact_time_converges_at_scheme_order(law, expected):
    ref = analytic_rebound(law, M, V)
    scale = contact_time_scale(law, M, V)
    hs = scale / np.array([500.0, 1000.0, 2000.0, 4000.0])
    errs = [abs(rebound(law, M, V, h=h).contact_time / ref.contact_time - 1) for h in hs]
    eoc = _fit_order(hs, errs)
    assert abs(eoc - expected) < 0.12, (eoc, errs)


@pytest.mark.parametrize(
    "law, g",
    [
        (Fractional(K, C, 0.3), 0.0),
        (Fractional(K, C, 0.2), 9.81),
        (LinearSpringDashpot(K, C), 0.0),
        (WaltonBraun(K, 8000.0), 0.0),
        (KuwabaraKono(5.87e6, 351.0), 0.0),
    ],
)
def test_work_of_contact_force_equals_energy_lost(law, g):
    e0 = 0.5 * M * V**2
    scale = contact_time_scale(law, M, V)
    gaps = []
    for n in (500, 4000):
        r = rebound(law, M, V, gravity=g, h=scale / n)
        gaps.append(abs(r.energy_dissipated - r.kinetic_energy_lost) / e0)
    assert gaps[1] < 1e-6
    # shrinks by more than 5 over 8x smaller steps (order 2 expected; the constant depends
    # on where the release falls in a step): solver accuracy, not a model gap
    assert gaps[1] < gaps[0] / 5


def test_both_release_criteria_differ_as_expected():
    law = Fractional(K, C, 0.3)
    ov, fo = rebound(law, M, V, release="overlap"), rebound(law, M, V, release="force")
    assert fo.contact_time < ov.contact_time  # the force turns attractive before the gap opens
    assert fo.restitution > ov.restitution  # attraction after the force zero brakes the particle
    assert abs(fo.force[-1]) < 1e-9 * np.max(fo.force)
    assert np.min(ov.force) < 0  # tensile fractional force before the overlap closes


def test_cohesive_contact_never_releases():
    law = Fractional(K, C, 0.6)  # above the critical order (about 0.4009)
    r = rebound(law, M, V, h=contact_time_scale(law, M, V) / 500)
    assert not r.released and r.restitution == 0.0 and math.isinf(r.contact_time)
    assert r.status == 0 and r.message


def test_variable_order_and_series():
    law = Fractional(K, C, lambda impact_velocity, cluster_size: 0.5 * impact_velocity + 0.1 * cluster_size)
    r = rebound(law, M, V, cluster_size=2, h=1e-6)
    assert r.law.alpha == pytest.approx(0.3)
    np.testing.assert_allclose(r.force, r.law.stiffness_factor * r.memory, rtol=1e-15)
    assert np.all(np.diff(r.t) > 0) and r.overlap[0] == 0.0 and r.overlap_rate[0] == V


@settings(max_examples=n_examples(10))
@given(alpha=st.floats(0.0, 1.0), release=st.sampled_from(["overlap", "force"]))
def test_fractional_never_restitutes_more_than_one(alpha, release):
    law = Fractional(K, C, alpha)
    scale = contact_time_scale(law, M, V)
    r = rebound(law, M, V, release=release, h=scale / 2000, t_max=3 * scale)
    # e <= 1 up to the solver's energy error (Heun-type growth ~ (h w)^4 per step at a = 0)
    assert 0.0 <= r.restitution <= 1.0 + 1e-8


@settings(max_examples=n_examples(6))
@given(e=st.floats(0.05, 1.0), law_kind=st.sampled_from(["linear", "walton-braun"]))
@example(e=1.0, law_kind="linear")  # the undamped spring: the largest energy error, always run
@example(e=1.0, law_kind="walton-braun")
def test_classical_laws_never_restitute_more_than_one(e, law_kind):
    if law_kind == "linear":
        law = LinearSpringDashpot.from_restitution(e, 1e-3, M)
    else:
        law = WaltonBraun.from_restitution(e, 1e-3, M)
    h = 1e-3 / 1000
    r = rebound(law, M, V, h=h)
    # Classical laws are integer-order ODEs: PECE is Heun's method, whose amplification on the
    # oscillator z'' = -w^2 z has |G|^2 = 1 + (h w)^4 / 4 per step. Over the t_c / h steps of
    # the contact the energy grows by at most (t_c / h) (h w)^4 / 4, and e = sqrt(energy ratio)
    # by half that. At e = 1 (c = 0, t_c = pi / w) this is pi (h w)^3 / 8 = 1.2176e-8 at
    # h w = pi 1e-3, and PECE returns e - 1 = 1.2176e-8: the bound is its leading term, so the
    # margin is 5% for the higher-order terms (relative size h w = 3e-3)
    w = math.sqrt((law.k if law_kind == "linear" else law.k_unload) / M)
    tol = 1.05 * (r.contact_time / h) * (h * w) ** 4 / 8
    assert 0.0 <= r.restitution <= 1.0 + tol, (r.restitution - 1.0, tol)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(mass=0.0), "mass"),
        (dict(mass=-1.0), "mass"),
        (dict(velocity=0.0), "velocity"),
        (dict(velocity=-0.2), "velocity"),
        (dict(release="gap"), "release"),
        (dict(gravity=-9.81), "gravity"),
        (dict(h=-1e-6), "h"),
    ],
)
def test_bad_input(kwargs, word):
    args = dict(mass=M, velocity=V)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        rebound(Fractional(K, C, 0.3), **args)
    with pytest.raises(ValueError, match="law"):
        rebound("fractional", M, V)
