"""Scenes whose contacts cannot be resolved in float64 positions are refused before the run
(issue 20: a 1-bead scene with k = 1e12, m = 1e-12 kg, v = 1e-9 m/s had a peak overlap of 1e-21
m, below the spacing of its 0.01 m position: no release, energy ratio 0.11 against e^2 = 0.73,
no warning). Reference for the resolvable case: the closed form of the damped linear spring."""

from __future__ import annotations

import math

import pytest

from fode.contact.laws import Fractional, LinearSpringDashpot
from fode.scenes import Particle, Plate, Scene, simulate
from fode.scenes.resolution import expected_peak_overlap


def _bead_on_plate(law, mass, v, radius=0.01):
    # touching at t = 0, moving into the plate at v
    return Scene([Particle([radius], [-v], radius, mass)], law, plates=[Plate([0.0], [1.0])], plate_law=law)


def _linear(e, t_c, m):
    """k, c of a linear contact with restitution e and contact time t_c (release by overlap):
    z = v/w e^(-g t) sin(w t) ends at t_c = pi/w with e = exp(-g t_c)."""
    g, w = -math.log(e) / t_c, math.pi / t_c
    return LinearSpringDashpot(m * (w * w + g * g), 2 * m * g)


@pytest.mark.parametrize("law", [LinearSpringDashpot(1e12, 0.1), Fractional(1e12, 0.1, 0.3)])
def test_a_contact_below_the_resolution_of_the_positions_is_refused_before_the_run(law):
    scene = _bead_on_plate(law, 1e-12, 1e-9)
    assert expected_peak_overlap(law, 1e-12, 1e-9) < 1e-18  # (1e-21 m for the linear law)
    with pytest.raises(ValueError, match="cannot be resolved.*expected peak overlap.*rebound"):
        simulate(scene, 1e-10)


def test_a_resolved_contact_runs_and_gives_the_closed_form_energy_ratio():
    # e = 0.854, t_c = 1e-4 s, m = 4 mg: peak overlap ~ v t_c / pi = 6e-6 m, far above 1e-14 m
    e, t_c, m = 0.854, 1e-4, 4e-6
    scene = _bead_on_plate(_linear(e, t_c, m), m, 0.2)
    r = simulate(scene, 3 * t_c, steps_per_contact=400)
    assert r.status == 0 and r.contacts and r.contacts[0].t_off is not None
    assert r.energy_ratio == pytest.approx(e * e, rel=1e-3)
    assert r.contacts[0].t_off - r.contacts[0].t_on == pytest.approx(t_c, rel=1e-3)
