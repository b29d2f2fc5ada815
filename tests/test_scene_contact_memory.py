"""A fractional contact's memory is freed at its release: the stepper's memory
(:class:`fode.solvers.history.memory.CaputoMemory`, read here through ``stepper._mem``, the one
private object these tests inspect) holds one column per active fractional contact and none
once every contact has ended, so its size does not grow with the number of contacts a run
has had."""

from __future__ import annotations

import numpy as np
import pytest

from fode.contact import Fractional
from fode.scenes import Particle, Plate, Scene
from fode.scenes.paper import column_laws
from fode.scenes.simulate import SceneEngine, default_step
from tests.test_scene_recording import _scene


def _memory(engine: SceneEngine):
    return engine.st._mem


def _n_memory_contacts(engine: SceneEngine) -> int:
    return int(np.size(engine.C.mem_slots)) if engine.C.n else 0


@pytest.mark.parametrize("history", ["soe", "direct"])
def test_memory_is_empty_after_every_release_over_many_contacts(history):
    """One bead between two plates 1 mm apart, fractional law of order 0.05 (nearly
    elastic): 30 contacts one after the other, each its own memory column from onset to
    release."""
    law = Fractional(5000.0, 0.4, 0.05)
    r, m = 0.01, 0.0042
    scene = Scene(
        [Particle([0.0105], [1.0], r, m)],
        law,
        plates=[Plate([0.0], [1.0]), Plate([0.021], [-1.0])],
        plate_law=law,
    )
    engine = SceneEngine(scene, default_step(scene), record_every=10**9, history=history)
    released, sizes_in_contact = 0, []
    while len(engine.records) < 30:
        assert engine.step(10.0) is None
        mem = _memory(engine)
        assert mem.ncols == _n_memory_contacts(engine) == engine.C.n
        if engine.C.n:
            sizes_in_contact.append(mem.H.nbytes)
        ended = sum(c.t_off is not None for c in engine.records)
        if ended > released and engine.C.n == 0:
            released = ended
            assert mem.ncols == 0 and mem.H.nbytes == 0
            assert engine.st.n_components == 2  # x and v of the bead, no contact component
    assert released >= 29
    # the memory of one contact does not grow from contact to contact (it would hold the
    # earlier contacts' history otherwise): the largest in the last 10 contacts is no larger
    # than in the first 10, to the doubling of its reserved rows
    assert max(sizes_in_contact[-len(sizes_in_contact) // 3 :]) <= 2 * max(
        sizes_in_contact[: len(sizes_in_contact) // 3]
    )


def test_memory_columns_follow_the_active_contacts_of_a_column():
    """30 beads of Fig. 7's size with random speeds over a plate, Fig. 7's fractional law at
    alpha = 0.3:
    about a hundred overlapping onsets and releases; at every step the memory holds exactly
    one column per active contact."""
    base = _scene()
    pp, pw = column_laws("fractional", alpha=0.3)
    scene = Scene(base.particles, pp, plates=base.plates, plate_law=pw)
    engine = SceneEngine(scene, default_step(scene), record_every=10**9)
    most = 0
    while engine.st.t < 3e-3 * (1 - 1e-14):
        assert engine.step(3e-3) is None
        assert _memory(engine).ncols == _n_memory_contacts(engine) == engine.C.n
        most = max(most, engine.C.n)
    ended = sum(c.t_off is not None for c in engine.records)
    assert ended >= 20 and most >= 3
