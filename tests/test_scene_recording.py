"""What a scene run stores: the states ``record_every`` asks for (and the first and the last),
never the states of the steps with events (their times are in the contact table)."""

from __future__ import annotations

import numpy as np
import pytest

from fode.scenes import Particle, Plate, Scene, simulate
from fode.scenes.paper import FIG7, column_laws

T_END = 3e-3


def _scene():
    """30 spaced beads with random (seeded) speeds over a plate, Fig. 7's linear law: a
    hundred onsets and releases in 3 ms (1500 steps)."""
    pp, pw = column_laws("linear")
    r, m = FIG7["radius"], FIG7["mass"]
    speed = np.random.default_rng(3).uniform(-0.5, 0.5, 30)
    beads = [Particle([r * (2.2 * k + 1.2)], [float(s)], r, m) for k, s in enumerate(speed)]
    return Scene(beads, pp, plates=[Plate([0.0], [1.0])], plate_law=pw)


@pytest.mark.parametrize("events", ["global", "local"])
@pytest.mark.parametrize("every", [1, 7, 50, 10**9])
def test_stored_states_follow_record_every(every, events):
    res = simulate(_scene(), T_END, record_every=every, events=events)
    assert res.status == 0
    n = res.nsteps
    # step 0 (the initial state), every k-th step, and the last step when k does not divide n
    expected = 1 + n // every + (1 if n % every else 0)
    assert len(res.t) == expected == res.x.shape[0] == res.v.shape[0]
    assert len(res.energies["kinetic"]) == expected
    assert res.t[0] == 0.0 and res.t[-1] == pytest.approx(T_END, rel=1e-12)
    # the run had events, fewer stored states than events once decimated
    assert sum(ev.kind == "onset" for ev in res.events) >= 25
    assert sum(ev.kind == "release" for ev in res.events) >= 25
    if every >= 50:
        assert len(res.t) < len(res.events)


def test_decimated_states_are_rows_of_the_full_record():
    """The same steps are taken whatever record_every is: the states kept with k = 7 are rows
    0, 7, 14, ... of the run that keeps every step, and the contact tables are identical."""
    full = simulate(_scene(), T_END, record_every=1)
    dec = simulate(_scene(), T_END, record_every=7)
    assert full.nsteps == dec.nsteps and len(full.t) == full.nsteps + 1
    rows = np.r_[np.arange(0, full.nsteps + 1, 7), full.nsteps]
    rows = np.unique(rows)
    assert np.array_equal(dec.t, full.t[rows])
    assert np.array_equal(dec.x, full.x[rows]) and np.array_equal(dec.v, full.v[rows])
    assert [c.as_dict() for c in dec.contacts] == [c.as_dict() for c in full.contacts]
    assert [ev.as_dict() for ev in dec.events] == [ev.as_dict() for ev in full.events]
    # a located event ends its (shortened) step: with k = 7 only the events whose step number
    # is a multiple of 7 are stored times (about one in 7), not every event as before
    times = np.array([ev.t for ev in dec.events if ev.kind in ("onset", "release")])
    assert times.size >= 50 and np.isin(times, dec.t).mean() < 0.4
