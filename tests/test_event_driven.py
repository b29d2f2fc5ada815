"""Event-driven 1-D column against hand-checkable cases (closed-form binary collisions)."""

import math

import numpy as np
import pytest

from fode.scenes.event_driven import binary_collision, event_driven_column


def test_binary_collision_closed_form():
    # m1 = 1, m2 = 2, u1 = 1, u2 = -0.5, e = 0.8: du = 1.8 * 1.5 / 3 = 0.9
    u1, u2 = binary_collision(1.0, -0.5, 1.0, 2.0, 0.8)
    assert u1 == pytest.approx(-0.8, abs=1e-15)
    assert u2 == pytest.approx(0.4, abs=1e-15)


def test_two_free_particles_time_and_velocities():
    # gap 0.1 - 0.01 - 0.02 = 0.07 closing at 1.5 m/s: collision at t = 0.07 / 1.5
    res = event_driven_column([0.0, 0.1], [1.0, -0.5], [0.01, 0.02], [1.0, 2.0], 0.8, plate=None, record=True)
    assert res.status == "separated" and res.n_collisions == 1
    assert res.collisions[0][0] == pytest.approx(0.07 / 1.5, rel=1e-14)
    np.testing.assert_allclose(res.velocities, [-0.8, 0.4], atol=1e-15)
    assert res.energy_ratio == pytest.approx((0.5 * 0.64 + 0.16) / (0.5 + 0.25), rel=1e-14)


def test_three_particles_hit_touching_pair_sequential_order():
    # bead 1 at v = 1 onto the touching pair (2, 3) at rest, equal masses, e = 1/2.
    # 1-2: (0.25, 0.75, 0); 2-3: (0.25, 0.1875, 0.5625); 1-2 again: rel 0.0625 ->
    # (0.203125, 0.234375, 0.5625); then everything separates (3 collisions).
    res = event_driven_column([0.0, 0.5, 0.7], [1.0, 0.0, 0.0], 0.1, 1.0, 0.5, plate=None, record=True)
    assert res.n_collisions == 3
    assert [c[1:] for c in res.collisions] == [(0, 1), (1, 2), (0, 1)]
    np.testing.assert_allclose(res.velocities, [0.203125, 0.234375, 0.5625], atol=1e-15)


def test_newtons_cradle_elastic():
    res = event_driven_column([0.0, 0.5, 0.7, 0.9], [1.0, 0.0, 0.0, 0.0], 0.1, 1.0, 1.0, plate=None)
    np.testing.assert_allclose(res.velocities, [0.0, 0.0, 0.0, 1.0], atol=1e-15)
    assert res.energy_ratio == pytest.approx(1.0, rel=1e-14)


def test_touching_column_on_plate_elastic():
    # two touching beads at -1 m/s, the lowest touching the plate, e = 1: plate (1, -1),
    # exchange (-1, 1), plate (1, 1): 3 collisions, both leave at +1
    res = event_driven_column([0.1, 0.3], [-1.0, -1.0], 0.1, 1.0, 1.0, plate=0.0, record=True)
    assert [c[1:] for c in res.collisions] == [(0, -1), (0, 1), (0, -1)]
    np.testing.assert_allclose(res.velocities, [1.0, 1.0], atol=1e-15)


def _sweep_reference(u, e, tol):
    """Independent loop: the documented order (plate, then pairs upwards) on a touching
    two-bead column until nothing approaches faster than tol."""
    u = list(u)
    count = 0
    while True:
        hit = False
        if u[0] < -tol:
            u[0] = -e * u[0]
            count += 1
            hit = True
        if u[0] - u[1] > tol:
            s = (1 + e) * (u[0] - u[1]) / 2
            u[0] -= s
            u[1] += s
            count += 1
            hit = True
        if not hit:
            return u, count


def test_touching_column_zero_time_sequence():
    e = 0.9
    res = event_driven_column([0.1, 0.3], [-1.0, -1.0], 0.1, 1.0, e, plate=0.0)
    ref, count = _sweep_reference([-1.0, -1.0], e, 1e-10)
    np.testing.assert_allclose(res.velocities, ref, atol=1e-14)
    assert res.status == "separated" and res.n_collisions == count
    assert res.collapse_time is None


def test_zero_time_collapse_in_long_touching_column_is_reported():
    # a long touching column with small e: the zero-time sequence does not end; it is cut at
    # the collapse speed, reported, and the run still ends
    n = 10
    res = event_driven_column(0.1 + 0.2 * np.arange(n), -np.ones(n), 0.1, 1.0, 0.5, plate=0.0)
    assert res.status == "separated"
    assert res.collapse_time is not None and res.collapse_pairs
    # the whole column comes to rest on the plate (total collapse): speeds at round-off
    assert np.all(np.abs(res.velocities) < 1e-12)
    assert res.energy_ratio < 1e-20


def test_single_bead_ratio_is_e_squared():
    res = event_driven_column([0.0015], [-0.5], 0.0015, 1.414e-5, 0.949, plate=0.0)
    assert res.energy_ratio == pytest.approx(0.949**2, rel=1e-14)


def test_bouncing_ball_inelastic_collapse_time():
    # dropped from 0.1 m above contact: first impact at t1 = v1/g, then bounces of duration
    # 2 e^k v1 / g: collapse at t1 + 2 v1 e / (g (1 - e))
    g, e, h = 9.81, 0.9, 0.1
    res = event_driven_column([0.01 + h], [0.0], 0.01, 1.0, e, plate=0.0, gravity=-g, t_end=10.0)
    v1 = math.sqrt(2 * g * h)
    expected = v1 / g + 2 * v1 * e / (g * (1 - e))
    assert res.status == "collapse"
    assert res.collapse_time == pytest.approx(expected, rel=1e-8)
    assert res.n_collisions < 1000


def test_bad_input_rejected():
    with pytest.raises(ValueError, match="overlap"):
        event_driven_column([0.0, 0.05], [0.0, 0.0], 0.03, 1.0, 0.9, plate=None)
    with pytest.raises(ValueError, match=r"e \(restitution\)"):
        event_driven_column([0.1], [-1.0], 0.01, 1.0, 1.5)
    with pytest.raises(ValueError, match="t_end"):
        event_driven_column([0.1], [-1.0], 0.01, 1.0, 0.5, gravity=-9.81)
    with pytest.raises(ValueError, match="radii"):
        event_driven_column([0.1], [-1.0], -0.01, 1.0, 0.5)
