"""Multiparticle simulation: closed-form rebounds, energy balance per law, touching starts,
contact intervals against located events, the alpha = 0.9 stack, 2-D/3-D against 1-D."""

import math

import numpy as np
import pytest

from fode.contact import Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.contact.analytic import fractional_rebound
from fode.scenes import Particle, Plate, Scene, simulate
from fode.scenes.paper import column_scene, stack_scene
from fode.scenes.simulate import RELEASE_EPS
from fode.scenes.summary import contact_label

M, R, K, C = 0.0042, 0.01, 5000.0, 0.4


def _drop(law, gap=1e-4, v=-0.2, gravity=None):
    return Scene(
        [Particle([R + gap], [v], R, M)], law, plates=[Plate([0.0], [1.0])], plate_law=law, gravity=gravity
    )


def _linear_closed_form(k, c, m):
    gamma = c / (2 * m)
    omega = math.sqrt(k / m - gamma**2)
    return math.exp(-gamma * math.pi / omega), math.pi / omega


def test_linear_rebound_matches_damped_oscillator():
    """Against e = exp(-gamma pi / omega), t_c = pi / omega; the error falls as h^2."""
    law = LinearSpringDashpot(K, C)
    e, tc = _linear_closed_form(K, C, M)
    errs = []
    for nh in (100, 200):
        res = simulate(_drop(law), 0.5e-3 + tc * 1.05, h=tc / nh)
        (c,) = res.contacts
        assert c.t_on == pytest.approx(1e-4 / 0.2, rel=1e-12)
        errs.append((abs((c.t_off - c.t_on) / tc - 1), abs(res.v[-1, 0, 0] / 0.2 / e - 1)))
    assert errs[1][0] < 5e-5 and errs[1][1] < 2e-5
    assert errs[0][0] / errs[1][0] > 3.5 and errs[0][1] / errs[1][1] > 3.0


@pytest.mark.parametrize("alpha", [0.05, 0.3])
def test_fractional_rebound_matches_mittag_leffler(alpha):
    """Against the exact Mittag-Leffler solution (mpmath series in fode.contact.analytic)."""
    law = Fractional(K, C, alpha)
    ref = fractional_rebound(K, C, alpha, M, 0.2)
    errs = []
    for nh in (100, 200):
        res = simulate(_drop(law), 0.5e-3 + 1.05 * ref.contact_time, h=ref.contact_time / nh)
        (c,) = res.contacts
        errs.append(
            (abs((c.t_off - c.t_on) / ref.contact_time - 1), abs(res.v[-1, 0, 0] / 0.2 - ref.restitution))
        )
    assert errs[1][0] < 3e-4 and errs[1][1] < 2e-4
    assert errs[0][0] / errs[1][0] > 2.8 and errs[0][1] / errs[1][1] > 2.8


def test_touching_start_memory_starts_at_zero():
    """A bead touching the plate at t = 0: its contact (and memory) starts at t = 0, and the
    rebound equals that of the same bead arriving from a gap (onset located later)."""
    alpha = 0.3
    law = Fractional(K, C, alpha)
    ref = fractional_rebound(K, C, alpha, M, 0.2)
    h = ref.contact_time / 200
    res = simulate(_drop(law, gap=0.0), 1.05 * ref.contact_time, h=h)
    (c,) = res.contacts
    assert c.t_on == 0.0 and res.events[0].kind == "start"
    assert c.t_off == pytest.approx(ref.contact_time, rel=3e-4)
    assert res.v[-1, 0, 0] / 0.2 == pytest.approx(ref.restitution, abs=2e-4)
    late = simulate(_drop(law, gap=1e-4), 0.5e-3 + 1.05 * ref.contact_time, h=h)
    assert late.contacts[0].t_off - late.contacts[0].t_on == pytest.approx(c.t_off, rel=1e-9)


def test_touching_column_starts_all_contacts_and_never_flickers():
    # Fig. 4 stack: beads touching (l = 0), falling together under gravity onto the plate
    res = simulate(stack_scene(0.3, 0.0), 0.05)  # before the impact (t ~ 0.062 s)
    assert [contact_label(res.scene, c) for c in res.contacts] == [
        "bead1-bead2",
        "bead2-bead3",
        "bead3-bead4",
    ]
    assert all(c.t_on == 0.0 and c.t_off is None and c.cluster_size == 4 for c in res.contacts)
    assert all(ev.kind == "start" for ev in res.events)


def _stack_two(law, plate_law=None):
    parts = [Particle([0.012], [-0.3], R, M), Particle([0.0325], [-0.6], R, M)]
    return Scene(parts, law, plates=[Plate([0.0], [1.0])], plate_law=plate_law or law, gravity=[-9.81])


LAWS = {
    "linear": LinearSpringDashpot(K, C),
    "kuwabara-kono": KuwabaraKono(2.0e6, 60.0),
    "walton-braun": WaltonBraun(K, 2.0 * K),
    "fractional": Fractional(K, C, 0.3),
}


@pytest.mark.parametrize("name", list(LAWS))
def test_energy_balance_closes_to_solver_accuracy(name):
    """E_kin + E_grav + sum of contact work = E(0); the residual falls with h (order 2)."""
    law = LAWS[name]
    errs = []
    for spc in (40, 80):
        res = simulate(_stack_two(law), 0.04, steps_per_contact=spc)
        assert res.status == 0 and len(res.contacts) >= 3
        errs.append(res.energy_error)
    assert errs[0] < 1e-3
    assert errs[1] < errs[0] / 2.5  # second order would give 4
    # released contacts: dissipated energy is positive and at most what was absorbed
    released = [c for c in res.contacts if c.t_off is not None]
    assert released and all(0 < c.dissipated <= c.work * (1 + 1e-9) + 1e-15 for c in released)


def test_contact_intervals_match_located_events():
    res = simulate(stack_scene(0.01, 5e-4), 0.25)
    assert res.status == 0 and len(res.contacts) >= 6
    t_of = {}
    for ev in res.events:
        t_of.setdefault((ev.contact, ev.kind), ev.t)
    x = res.x[:, :, 0]
    r = res.scene.radii
    for k, c in enumerate(res.contacts):
        assert t_of[(k, "onset")] == c.t_on
        row = np.flatnonzero(res.t == c.t_on)[0]  # record_every = 1 keeps every step
        gap = (x[row, c.i] - r[c.i]) if c.plate else (x[row, c.j] - x[row, c.i] - r[c.i] - r[c.j])
        assert abs(gap) < 1e-12 * r[c.i]  # onset located where the gap is zero
        if c.t_off is not None:
            assert t_of[(k, "release")] == c.t_off and c.t_off > c.t_on
            row = np.flatnonzero(res.t == c.t_off)[0]
            gap = (x[row, c.i] - r[c.i]) if c.plate else (x[row, c.j] - x[row, c.i] - r[c.i] - r[c.j])
            eps = RELEASE_EPS * (r[c.i] + (0 if c.plate else r[c.j]))
            assert gap == pytest.approx(eps, abs=1e-12 * r[c.i])
    # between onset and release the same pair never has a second open interval
    for k, c in enumerate(res.contacts):
        for c2 in res.contacts[k + 1 :]:
            if (c2.i, c2.j, c2.plate) == (c.i, c.j, c.plate):
                assert c.t_off is not None and c2.t_on >= c.t_off


def test_alpha_09_stack_ends_clustered():
    """Fig. 4 at alpha = 0.9: after the impact the beads stay clustered on the plate (no
    contact ever releases) and the motion relative to the cluster dies out."""
    sc = stack_scene(0.9, 0.0)
    res = simulate(sc, 0.3)
    assert res.status == 0
    assert all(c.t_off is None for c in res.contacts)
    assert {(c.i, c.j, c.plate) for c in res.contacts} >= {
        (0, 0, True),
        (0, 1, False),
        (1, 2, False),
        (2, 3, False),
    }
    v = res.v[-1, :, 0]
    m = sc.masses
    rel_ke = 0.5 * np.sum(m * (v - np.average(v, weights=m)) ** 2)
    ke0 = sc.kinetic_energy()
    assert rel_ke < 1e-6 * ke0
    # the cluster as a whole is nearly at rest too (it creeps into the plate: z ~ t^alpha
    # under a constant load, the springpot's creep)
    assert res.energies["kinetic"][-1] < 0.05 * ke0


def test_energy_ratio_single_bead_column():
    """np = 1 of Fig. 7 with the linear law: the ratio is e^2 of the bead-plate law."""
    res = simulate(column_scene(1, "linear"), 1e-3, stop_when_separated=True)
    assert res.status == 1
    assert res.energy_ratio == pytest.approx(0.949**2, rel=1e-4)


def _embed(scene1d, axis):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    parts = [
        Particle(p.position[0] * axis, p.velocity[0] * axis, p.radius, p.mass) for p in scene1d.particles
    ]
    plates = [Plate(pl.point[0] * axis, pl.normal[0] * axis) for pl in scene1d.plates]
    return Scene(
        parts,
        scene1d.particle_law,
        plates=plates,
        plate_law=scene1d.plate_law,
        gravity=scene1d.gravity[0] * axis,
    ), axis


@pytest.mark.parametrize("axis", [(0.0, 1.0), (1.0, 2.0, 2.0)])
def test_2d_3d_scene_along_one_axis_equals_1d(axis):
    s1 = stack_scene(0.3, 5e-4)
    s2, ax = _embed(s1, axis)
    r1 = simulate(s1, 0.09, h=4e-5)
    r2 = simulate(s2, 0.09, h=4e-5)
    assert [(c.i, c.j, c.plate) for c in r1.contacts] == [(c.i, c.j, c.plate) for c in r2.contacts]
    for c1, c2 in zip(r1.contacts, r2.contacts, strict=False):
        assert c2.t_on == pytest.approx(c1.t_on, abs=1e-12)
        assert (c1.t_off is None) == (c2.t_off is None)
    proj = r2.x[-1] @ ax
    np.testing.assert_allclose(proj, r1.x[-1, :, 0], atol=1e-9)
    off_axis = r2.x[-1] - proj[:, None] * ax[None, :]
    assert np.max(np.abs(off_axis)) < 1e-12


def test_bad_arguments():
    sc = _drop(LinearSpringDashpot(K, C))
    with pytest.raises(ValueError, match="t_end"):
        simulate(sc, -1.0)
    with pytest.raises(ValueError, match="h must"):
        simulate(sc, 1.0, h=0.0)
    with pytest.raises(ValueError, match="scene"):
        simulate("scene.toml", 1.0)
