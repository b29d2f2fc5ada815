"""The quiet steps on Python floats of the local-event engine (fode.scenes.local_floats)
against its numpy steps: the same runs, bit for bit; the scenes and steps it leaves to numpy."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fode.contact.laws import Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.scenes.local_events import LocalEventEngine
from fode.scenes.local_floats import MAX_WORK, MAX_WORK_SINGLE, FloatQuietStepper, float_quiet_stepper
from fode.scenes.model import Particle, Plate, Scene
from fode.scenes.packing import packing
from fode.scenes.paper import FIG7, column_scene, switching_scene

H = FIG7["contact_time"] / 50


def _engines(scene, t_end, h=H, **kw):
    """The same run with every step by numpy and with the quiet steps on floats; the steps the
    floats took."""
    runs, taken = [], [0]
    for floats in (False, True):
        eng = LocalEventEngine(scene, h, **kw)
        if floats:
            stepper = eng.quiet = FloatQuietStepper(eng)
            advance = stepper.advance

            def counted(t, advance=advance):
                k = advance(t)
                taken[0] += k
                return k

            stepper.advance = counted  # type: ignore[method-assign]
        else:
            eng.quiet = None
        status = eng.run(t_end)
        runs.append((eng, eng.result(*status, 0.0)))
    return runs, taken[0]


def _assert_identical(runs) -> None:
    (a, ra), (b, rb) = runs
    assert (ra.status, ra.message) == (rb.status, rb.message)
    assert (a.nsteps, a.nfev, a.contact_steps, a.n_builds) == (b.nsteps, b.nfev, b.contact_steps, b.n_builds)
    for p, q in ((ra.t, rb.t), (ra.x, rb.x), (ra.v, rb.v), (a.W, b.W), (a.zmax, b.zmax), (a.lg, b.lg)):
        np.testing.assert_array_equal(p, q)
    for key in ra.energies:
        np.testing.assert_array_equal(ra.energies[key], rb.energies[key])
    assert [(e.t, e.kind, e.contact) for e in a.events] == [(e.t, e.kind, e.contact) for e in b.events]
    assert [(c.t_on, c.t_off, c.work) for c in ra.contacts] == [
        (c.t_on, c.t_off, c.work) for c in rb.contacts
    ]


@pytest.mark.parametrize("law", ["linear", "kuwabara-kono", "fractional", "walton-braun"])
def test_column_floats_equal_numpy(law):
    """Fig. 7's column of 5 beads to 30 contact times (every onset and release of the column):
    the quiet steps on floats give the numpy run bit for bit. Walton-Braun's running maximum
    overlap with the peak of the step's cubic included; fractional contacts (memory columns) are
    left to numpy, their free flights are not."""
    runs, taken = _engines(column_scene(5, law), 30 * FIG7["contact_time"], record_every=7)
    _assert_identical(runs)
    eng = runs[1][0]
    assert len(eng.events) >= 10
    assert taken > (0.5 if law == "fractional" else 0.9) * eng.nsteps


def test_fig5_with_gravity_floats_equal_numpy():
    """Fig. 5's scene (gravity; fractional orders set at each onset and switched across a
    cluster): the same run bit for bit."""
    runs, taken = _engines(switching_scene(), 0.15, h=2e-4)
    _assert_identical(runs)
    assert [e.kind for e in runs[1][0].events].count("order-change") >= 1
    assert taken > 0


def _random_line(seed: int) -> Scene:
    """2-8 beads of random radii between a floor and a ceiling (normal -1), random speeds, the
    particle and plate laws drawn from five (two law groups, Walton-Braun, memory), gravity or not."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    r = rng.uniform(1e-3, 2e-3, n)
    m = 7.8e3 * 4 / 3 * np.pi * r**3
    x = np.cumsum(2 * r + rng.uniform(0, 3e-3, n)) - r
    top = float(x[-1] + r[-1] + rng.uniform(0, 4e-3))
    v = rng.uniform(-1, 1, n)
    laws = [
        LinearSpringDashpot(2e5, 1.0),
        KuwabaraKono(3e8, 40.0),
        WaltonBraun(1e5, 2.5e5),
        Fractional(2e5, 3.0, 0.0),
        Fractional(2e5, 3.0, 0.4),
    ]
    parts = [Particle([float(x[k])], [float(v[k])], float(r[k]), float(m[k])) for k in range(n)]
    return Scene(
        parts,
        laws[rng.integers(len(laws))],
        plates=[Plate([0.0], [1.0]), Plate([top], [-1.0])],
        plate_law=laws[rng.integers(len(laws))],
        gravity=[float(rng.choice([0.0, -9.81, -200.0]))],
    )


@pytest.mark.parametrize("seed", [0, 1, 10, 29])
def test_random_scenes_on_a_line_floats_equal_numpy(seed):
    """Random scenes on a line (two plates, two law groups of Walton-Braun, Kuwabara-Kono, linear
    and fractional laws, gravity): bit for bit."""
    runs, taken = _engines(_random_line(seed), 3e-3, h=2e-6, record_every=13)
    with np.errstate(all="ignore"):
        _assert_identical(runs)
    eng = runs[1][0]
    assert len(eng.events) >= 2 and taken > 0.5 * eng.nsteps


def test_stops_records_and_step_cap_are_kept():
    """``stop_when`` (tested after every step), ``max_steps`` and ``record_every = 1``: the
    float steps stop and record where the numpy steps do."""
    scene = column_scene(3, "linear")
    seen: list[list[float]] = [[], []]

    def stopper(k):
        def stop(t, x, v, nc):
            seen[k % 2].append(t)
            return "touching" if nc >= 2 else None

        return stop

    runs = []
    for k, floats in enumerate((False, True)):
        eng = LocalEventEngine(scene, H, stop_when=stopper(k))
        if not floats:
            eng.quiet = None
        status = eng.run(1e-3)
        runs.append((eng, eng.result(*status, 0.0)))
    _assert_identical(runs)
    assert seen[0] == seen[1] and runs[0][1].message == "touching"
    runs, _ = _engines(scene, 1e-3, max_steps=123)
    _assert_identical(runs)
    assert runs[1][0].nsteps == 123
    runs, taken = _engines(scene, 200 * H, record_every=1)
    _assert_identical(runs)
    assert taken > 100


def test_a_step_that_is_not_finite_is_left_to_the_engine():
    """A step whose new state is not finite is not taken (the engine's numpy step then takes it
    and stops the run with its message); the engine's state is untouched."""
    eng = LocalEventEngine(column_scene(3, "linear"), H, record_every=10**9)
    eng.v[0, 0] = np.inf
    x, v, t = eng.x.copy(), eng.v.copy(), eng.t
    assert FloatQuietStepper(eng).advance(1.0) == 0
    np.testing.assert_array_equal(eng.x, x)
    np.testing.assert_array_equal(eng.v, v)
    assert eng.t == t and eng.nsteps == 0
    with np.errstate(invalid="ignore"):  # (inf - inf in the numpy step)
        status, message = eng.run(1e-4)
    assert status != 0 and "non-finite" in message


class _TwiceStiff(LinearSpringDashpot):
    """A law of another type (its own force): not one the floats compute."""

    def force(self, z, zdot, w=None, max_overlap=None):
        return 2.0 * super().force(z, zdot)


def test_declined_scenes_and_contacts():
    """Off a line no float steps; a contact of a law the floats do not compute, a fractional
    contact with memory and a scene of more than MAX_WORK leave their steps to numpy."""
    box = packing(20, dim=2, method="poured", polydispersity=0.2, volume_fraction=0.2, seed=1)
    assert float_quiet_stepper(LocalEventEngine(box, 1e-5)) is None
    scene = column_scene(3, "linear")
    other = replace(scene, particle_law=_TwiceStiff(scene.particle_law.k, scene.particle_law.c))
    for sc in (other, column_scene(3, "fractional")):
        eng = LocalEventEngine(sc, H)  # (touching at t = 0: 3 contacts)
        assert eng.nc == 3
        assert FloatQuietStepper(eng).advance(1.0) == 0 and eng.nsteps == 0
    big = column_scene(MAX_WORK // 2, "linear")
    eng = LocalEventEngine(big, H)
    assert eng.n + eng.lg.size + 4 * eng.nc > MAX_WORK
    assert FloatQuietStepper(eng).advance(1.0) == 0
    eng = LocalEventEngine(column_scene(3, "linear"), H)
    assert FloatQuietStepper(eng).advance(1.0) > 0
    # a stop tested after every step (one step per call): up to MAX_WORK_SINGLE only
    for stop_when, taken in ((None, True), (lambda t, x, v, nc: None, False)):
        eng = LocalEventEngine(column_scene(12, "linear"), H, stop_when=stop_when)
        assert MAX_WORK_SINGLE < eng.n + eng.lg.size + 4 * eng.nc <= MAX_WORK
        assert (FloatQuietStepper(eng).advance(1.0) > 0) == taken
