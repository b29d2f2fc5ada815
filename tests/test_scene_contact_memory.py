"""A fractional contact's memory is freed at its release: the stepper's memory
(:class:`fode.solvers.history.memory.CaputoMemory`, read here through ``stepper._mem``, the one
private object these tests inspect) holds one column per active fractional contact and none
once every contact has ended, so its size does not grow with the number of contacts a run
has had."""

from __future__ import annotations

import numpy as np
import pytest
from test_scene_recording import _scene

from fode.contact import Fractional
from fode.scenes import Particle, Plate, Scene
from fode.scenes.paper import column_laws
from fode.scenes.simulate import SceneEngine, default_step


def _memory(engine: SceneEngine):
    return engine.st._mem


def _storage_bytes(mem) -> int:
    """Bytes of the memory's history storage (``H`` may be a view of a wider buffer kept
    for new columns)."""
    return int((mem.H.base if mem.H.base is not None else mem.H).nbytes)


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
    released, sizes_in_contact, storage_at_release = 0, [], []
    while len(engine.records) < 30:
        assert engine.step(10.0) is None
        mem = _memory(engine)
        assert mem.ncols == _n_memory_contacts(engine) == engine.C.n
        if engine.C.n:
            sizes_in_contact.append(mem.H.nbytes)
        ended = sum(c.t_off is not None for c in engine.records)
        if ended > released and engine.C.n == 0:
            released = ended
            assert mem.ncols == 0 and mem.H.nbytes == 0  # (no live column)
            assert engine.st.n_components == 2  # x and v of the bead, no contact component
            storage_at_release.append(_storage_bytes(mem))
    assert released >= 29
    # the storage kept for new columns does not grow from contact to contact either
    third = len(storage_at_release) // 3
    assert max(storage_at_release[-third:]) <= max(storage_at_release[:third])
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


def _run_local(scene, probe, t_end: float):
    """Drive :class:`fode.scenes.local_events.LocalEventEngine` (the engine of large scenes)
    with ``probe(engine, n_active)`` after every step; returns the engine."""
    from fode.scenes.local_events import LocalEventEngine

    holder: dict = {}

    def stop_when(t, x, v, n_active):
        return probe(holder["engine"], n_active)

    holder["engine"] = engine = LocalEventEngine(
        scene, default_step(scene), record_every=10**9, stop_when=stop_when
    )
    engine.run(t_end)
    return engine


def test_local_event_engine_memory_stays_bounded_over_many_contacts():
    """Local contact events (the engine ``simulate`` takes for large scenes) keep memory
    columns in a pool: a contact takes a spare column (zero history) at its onset, and the
    columns of released contacts are freed in batches. Three beads bouncing between two plates
    (order 0.005, nearly elastic): over 120 releases the memory never holds many more columns
    than a batch, far fewer than the contacts it has seen, and at every step one live column
    per active contact."""
    law = Fractional(5000.0, 0.4, 0.005)
    r, gap = 0.01, 0.001
    xs = [gap + r + k * (2 * r + gap) for k in range(3)]
    scene = Scene(
        [Particle([x], [(-1.0) ** k], r, 0.0042) for k, x in enumerate(xs)],
        law,
        plates=[Plate([0.0], [1.0]), Plate([xs[-1] + r + gap], [-1.0])],
        plate_law=law,
    )
    ncols, nbytes = [], []

    def probe(engine, n_active):
        assert int(np.sum(engine.ccol >= 0)) == n_active <= engine.mem.ncols
        ncols.append(engine.mem.ncols)
        nbytes.append(_storage_bytes(engine.mem))
        return "done" if sum(c.t_off is not None for c in engine.records) >= 120 else None

    engine = _run_local(scene, probe, 10.0)
    released = sum(c.t_off is not None for c in engine.records)
    assert released == 120
    # without freeing, the memory would hold one column per contact seen (>= 120)
    assert max(ncols) < 0.7 * released
    assert any(b < a for a, b in zip(ncols, ncols[1:], strict=False))  # columns were freed
    half = len(nbytes) // 2
    assert max(nbytes[half:]) <= max(nbytes[:half])


def test_local_event_engine_memory_follows_the_active_contacts_of_a_column():
    base = _scene()
    pp, pw = column_laws("fractional", alpha=0.3)
    scene = Scene(base.particles, pp, plates=base.plates, plate_law=pw)
    seen = {"most": 0}

    def probe(engine, n_active):
        assert int(np.sum(engine.ccol >= 0)) == n_active <= engine.mem.ncols
        seen["most"] = max(seen["most"], n_active)
        return None

    engine = _run_local(scene, probe, 3e-3)
    assert sum(c.t_off is not None for c in engine.records) >= 20 and seen["most"] >= 3
