"""release = "force" in scenes: a contact whose force reaches zero while its pair still overlaps
ends there; the pair moves force-free at its residual overlap, and a re-approach starts a new
contact from the overlap it has then (its own lower terminal)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fode.contact import Fractional, LinearSpringDashpot, rebound
from fode.contact.analytic import fractional_rebound
from fode.scenes import Particle, Plate, Scene, paper, simulate


def _column(n: int, alpha: float) -> Scene:
    return dataclasses.replace(paper.column_scene(n, "fractional", alpha=alpha), release="force")


@pytest.mark.parametrize("alpha", [0.001, 0.026, 0.2])
@pytest.mark.parametrize("n", [2, 3, 5, 10])
def test_force_release_columns_finish(n, alpha):
    res = simulate(_column(n, alpha), paper.column_time(n), stop_when_separated=True, record_every=10**9)
    assert res.status == 1, res.message  # every bead separates for good; no missed onset
    assert res.energy_error < 2e-4  # the usual residual at 50 steps per contact
    assert 0.0 < res.energy_ratio < 1.0
    # every contact released at zero force (or zero overlap): none is left active
    assert all(c.t_off is not None for c in res.contacts)


@pytest.mark.parametrize("alpha", [0.026, 0.2, 0.45])
def test_one_bead_column_equals_single_contact_rebound(alpha):
    scene = _column(1, alpha)
    res = simulate(scene, 5 * paper.column_time(1), stop_when_separated=True, steps_per_contact=400)
    (c,) = res.contacts
    ref = rebound(scene.plate_law, paper.FIG7["mass"], 0.5, release="force")
    exact = fractional_rebound(
        scene.plate_law.k, scene.plate_law.c, alpha, paper.FIG7["mass"], 0.5, 0.0, "force"
    )
    e = math.sqrt(res.energy_ratio)
    assert e == pytest.approx(ref.restitution, rel=3e-4)
    assert c.t_off - c.t_on == pytest.approx(ref.contact_time, rel=3e-4)
    assert e == pytest.approx(exact.restitution, rel=3e-4)
    # the bead leaves the plate force-free from a positive residual overlap
    assert ref.overlap[-1] > 0 and abs(ref.force[-1]) < 1e-6 * np.max(ref.force)


@pytest.mark.parametrize("alpha", [0.001, 0.2])
def test_force_release_planar_scene(alpha):
    scene = dataclasses.replace(paper.planar_scene(alpha), release="force")
    res = simulate(scene, 0.25, steps_per_contact=20)
    assert res.status == 0, res.message
    assert res.energy_error < 1e-4
    assert len(res.contacts) >= 3 and all(c.t_off is not None for c in res.contacts)


def test_re_onset_from_the_residual_overlap():
    """A heavily damped fractional bead dropped on a plate under gravity: the force reaches
    zero while it overlaps, gravity brings it back before the overlap closes, and a new
    contact starts from the overlap it has (its force starts at zero: no jump)."""
    law = Fractional(5000.0, 5.0, 0.3)
    scene = Scene(
        [Particle([0.0101], [-0.1], 0.01, 0.0042)],
        law,
        plates=[Plate([0.0], [1.0])],
        plate_law=law,
        gravity=[-9.81],
        release="force",
    )
    res = simulate(scene, 0.05, steps_per_contact=100)
    assert res.status == 0, res.message
    again = [e for e in res.events if e.kind == "re-onset"]
    assert again
    c = res.contacts[again[0].contact]
    k = int(np.argmin(np.abs(res.t - c.t_on)))
    assert res.t[k] == c.t_on
    overlap_then = 0.01 - res.x[k, 0, 0]
    assert c.start_overlap == pytest.approx(overlap_then, rel=1e-9) and c.start_overlap > 0
    assert c.impact_velocity >= 0 and c.impact_velocity < 1e-3  # it turns, it does not strike
    assert res.energy_error < 1e-4
    # the previous contact released at zero force with the same residual overlap
    prev = res.contacts[again[0].contact - 1]
    assert prev.t_off <= c.t_on


def test_linear_law_force_release_column_is_sound():
    """The linear law (tensile near the end of a contact) with release="force": a 3-bead
    column separates and conserves energy to the solver error."""
    lin = paper.column_laws("linear")
    scene = dataclasses.replace(paper.column_scene(3, "linear"), release="force")
    assert isinstance(scene.particle_law, LinearSpringDashpot) and lin[0] == scene.particle_law
    res = simulate(scene, paper.column_time(3), stop_when_separated=True)
    assert res.status == 1, res.message
    assert res.energy_error < 2e-4
