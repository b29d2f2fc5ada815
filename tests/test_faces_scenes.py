"""Scenes on every stepper scheme (issue 17, "what it must show": ``simulate(scene, t_end,
method="pi-trap")``).

A bead dropped on a plate with the fractional contact law has an exact rebound: the
Mittag-Leffler solution of the contact phase, summed by mpmath in
:func:`fode.contact.analytic.fractional_rebound` (not the solvers' code). The contact is an
equation of order ``2 - a`` for the overlap, which the stepper reduces to order ``1 - a``
(:mod:`fode.solvers.stepper`): pece and pi-trap then have order ``1 + (1 - a) = 2 - a`` in the
restitution coefficient, pi-rect 1.
"""

from __future__ import annotations

import pytest

from fode.contact import Fractional
from fode.contact.analytic import fractional_rebound
from fode.scenes import Particle, Plate, Scene, simulate
from fode.scenes.paper import column_scene, column_time
from fode.scenes.simulate import default_step
from fode.solvers.stepper import STEPPER_METHODS
from fode.verification.eoc_rule import judge_eoc

M, R, K, C, V = 0.0042, 0.01, 5000.0, 0.4, 0.2
ALPHA = 0.3
GAP = 1e-4


def drop() -> Scene:
    law = Fractional(K, C, ALPHA)
    return Scene([Particle([R + GAP], [-V], R, M)], law, plates=[Plate([0.0], [1.0])], plate_law=law)


REF = fractional_rebound(K, C, ALPHA, M, V)
T_END = GAP / V + 1.05 * REF.contact_time


def restitution_error(method: str, **steps) -> float:
    res = simulate(drop(), T_END, method=method, **steps)
    assert res.status == 0 and res.success, res.message
    (contact,) = res.contacts
    assert contact.t_on == pytest.approx(GAP / V, rel=1e-12)
    return float(res.v[-1, 0, 0]) / V - REF.restitution


def scheme_order(method: str) -> float:
    return 1.0 if method == "pi-rect" else 2.0 - ALPHA


@pytest.mark.parametrize("method", STEPPER_METHODS)
def test_fixed_step_rebound_of_every_scheme_against_mittag_leffler(method):
    n_per_contact = (100, 200)
    errs = [abs(restitution_error(method, h=REF.contact_time / n)) for n in n_per_contact]
    # measured at 200 steps per contact: pece 1.05e-4, pi-trap 8.9e-5, pi-rect 2.0e-2;
    # EOC 1.71, 1.76, 1.03
    assert errs[-1] < (3e-2 if method == "pi-rect" else 2e-4), errs
    verdict = judge_eoc(n_per_contact, errs, scheme_order(method), method, scale=REF.restitution)
    assert verdict["passed"], (verdict, errs)


def test_pi_trap_scene_agrees_with_pece_within_the_methods_error():
    # the two schemes on the same grid: their restitution coefficients differ by at most the
    # sum of their errors against the exact value (measured: 1.07e-3 and 1.03e-3 at 50 steps
    # per contact, both below it; they differ by 4e-5 there)
    for n in (50, 200):
        h = REF.contact_time / n
        e_pece, e_trap = restitution_error("pece", h=h), restitution_error("pi-trap", h=h)
        assert abs(e_trap - e_pece) <= abs(e_trap) + abs(e_pece)
        assert abs(e_trap) < 2e-3 and abs(e_pece) < 2e-3


def test_two_bead_column_pi_trap_and_pece_at_one_step():
    # the Fig. 7 column of two beads: the same contacts (count, order) and the same energy
    # ratio within the two schemes' error (pece at 100 steps per contact is 3.6e-5 from pece at
    # 400, tests/test_stepper_schemes.py)
    scene = column_scene(2, "fractional", alpha=0.2)
    h = default_step(scene, 100)
    trap = simulate(scene, column_time(2), h=h, method="pi-trap")
    pece = simulate(scene, column_time(2), h=h, method="pece")
    assert trap.status == pece.status == 0
    assert [(c.i, c.j, c.plate) for c in trap.contacts] == [(c.i, c.j, c.plate) for c in pece.contacts]
    assert len(trap.contacts) == 2
    # measured: energy ratios 2.7e-5 apart, releases 3.6e-8 and 1.0e-7 apart (contacts last
    # ~3.1e-4 s, h = 1.46e-6 s)
    assert abs(trap.energy_ratio - pece.energy_ratio) < 2e-4
    for ct, cp in zip(trap.contacts, pece.contacts, strict=True):
        assert abs(ct.t_on - cp.t_on) < 1e-2 * h
        assert abs(ct.t_off - cp.t_off) < 1e-3 * (cp.t_off - cp.t_on)


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_adaptive_rebound_of_pece_and_pi_trap_against_mittag_leffler(method):
    # error control through the scene engine (CaputoStepper.adaptive_step): measured |e error|
    # at rtol 1e-4 and 1e-6: pece 2.0e-5, 7.1e-7; pi-trap 1.6e-4, 6.8e-6 (per-step control:
    # the error grows relative to rtol, tests/test_faces.py)
    errs = []
    for rtol in (1e-4, 1e-6):
        errs.append(abs(restitution_error(method, rtol=rtol, atol=1e-3 * rtol)))
        assert errs[-1] < 10 * rtol, (rtol, errs)
    assert errs[1] < errs[0] / 10, errs
