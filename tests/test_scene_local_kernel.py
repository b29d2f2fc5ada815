"""The compiled quiet steps of the local-event engine (fode.scenes.local_kernel) against its
numpy steps: the same run, with events, to rounding; the scenes it declines."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, replace

import numpy as np
import pytest

from fode.contact.laws import Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.scenes import simulate
from fode.scenes.local_events import LocalEventEngine, _cubic_argmin, _hermite
from fode.scenes.local_kernel import (
    KUWABARA_KONO,
    LINEAR,
    MEMORY,
    WALTON_BRAUN,
    QuietStepper,
    _forces,
    _peak,
    law_code,
)
from fode.scenes.packing import packing
from fode.scenes.paper import FIG7, column_scene, switching_scene

needs_numba = pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba not installed")

H = FIG7["contact_time"] / 50


def _run(scene, t_end, monkeypatch, numba_on: bool, **kw):
    monkeypatch.setenv("FODE_NO_NUMBA", "0" if numba_on else "1")
    return simulate(scene, t_end, h=kw.pop("h", H), max_work=None, events="local", **kw)


def _assert_same(a, b, rel: float) -> None:
    """Two runs agree: step counts, the recorded times and states, energies, events."""
    assert (a.status, a.nsteps, a.nfev, a.contact_steps) == (b.status, b.nsteps, b.nfev, b.contact_steps)
    np.testing.assert_array_equal(a.t, b.t)
    for p, q in ((a.x, b.x), (a.v, b.v)):
        assert np.abs(p - q).max() <= rel * np.abs(p).max()
    for key in ("kinetic", "elastic", "work", "total"):
        assert np.abs(a.energies[key] - b.energies[key]).max() <= rel * np.abs(a.energies["total"]).max()
    assert [(e.kind, e.contact) for e in a.events] == [(e.kind, e.contact) for e in b.events]
    assert max(abs(e.t - f.t) for e, f in zip(a.events, b.events, strict=True)) <= rel * a.t[-1]


def test_law_codes_and_forces_are_the_laws_own():
    rng = np.random.default_rng(3)
    z, zd, w = rng.normal(size=50) * 1e-4, rng.normal(size=50), rng.normal(size=50) * 1e-3
    z[:3] = 0.0
    for law, code in (
        (LinearSpringDashpot(2e5, 3.0), LINEAR),
        (KuwabaraKono(3e8, 40.0), KUWABARA_KONO),
        (Fractional(2e5, 3.0, 0.0), LINEAR),
        (Fractional(2e5, 3.0, 1.0), LINEAR),
        (Fractional(2e5, 3.0, 0.3), MEMORY),
        (WaltonBraun(1e5, 2.5e5), WALTON_BRAUN),
    ):
        c, k, damp = law_code(law)
        assert c == code
        P = np.empty(z.size)
        zmax = np.abs(z) * rng.uniform(0.5, 1.5, size=z.size)  # (loading and unloading)
        _forces(z, zd, w, zmax, np.full(z.size, c), np.full(z.size, k), np.full(z.size, damp), P)
        np.testing.assert_array_equal(P, law.force(z, zd, w=w, max_overlap=zmax))  # the same values
    assert law_code(Fractional(2e5, 3.0, lambda **kw: 0.3)) is None  # (only its contacts' laws)


@needs_numba
@pytest.mark.parametrize("law", ["linear", "kuwabara-kono", "fractional", "walton-braun"])
def test_column_compiled_equals_numpy(law, monkeypatch):
    """Fig. 7's column of 5 beads to 30 contact times (every onset and release of the column):
    the compiled quiet steps give the numpy run (on a line: the same arithmetic, bit for bit).
    Fractional contacts (memory: one compiled step per call, the memory's node between calls)
    and Walton-Braun's (the running maximum overlap, with the peak of the step's cubic)
    included."""
    scene = column_scene(5, law)
    t_end = 30 * FIG7["contact_time"]
    taken = []
    advance = QuietStepper.advance

    def counted(self, t_end):
        taken.append(advance(self, t_end))
        return taken[-1]

    a = _run(scene, t_end, monkeypatch, False, record_every=7)
    monkeypatch.setattr(QuietStepper, "advance", counted)
    b = _run(scene, t_end, monkeypatch, True, record_every=7)
    assert len(a.events) >= 10
    assert sum(taken) > 0.9 * b.nsteps
    _assert_same(a, b, 0.0)


@needs_numba
@pytest.mark.parametrize("alpha", [None, 0.3])
def test_box_3d_compiled_equals_numpy(alpha, monkeypatch):
    """A poured 3-D box of 40 beads settling (onsets and releases against beads, floor and
    walls), linear and fractional: the compiled run agrees with the numpy run to rounding (the
    dot products sum in another order than numpy's einsum)."""
    scene = packing(40, dim=3, method="poured", polydispersity=0.2, volume_fraction=0.2, seed=2)
    if alpha is not None:
        pl, wl = scene.particle_law, scene.plate_law
        scene = replace(
            scene, particle_law=Fractional(pl.k, pl.c, alpha), plate_law=Fractional(wl.k, wl.c, alpha)
        )
    a = _run(scene, 0.02, monkeypatch, False, record_every=25, h=2e-5)
    b = _run(scene, 0.02, monkeypatch, True, record_every=25, h=2e-5)
    assert sum(e.kind == "onset" for e in a.events) >= 5
    _assert_same(a, b, 1e-11)


@needs_numba
def test_stops_record_and_step_cap_are_kept(monkeypatch):
    """``stop_when`` (tested after every step), ``max_steps`` and ``record_every = 1``: the
    compiled run stops and records where the numpy run does."""
    scene = column_scene(3, "linear")
    seen: list[list[float]] = [[], []]

    def stopper(k):
        def stop(t, x, v, nc):
            seen[k].append(t)
            return "touching" if nc >= 2 else None

        return stop

    a = _run(scene, 1e-3, monkeypatch, False, stop_when=stopper(0))
    b = _run(scene, 1e-3, monkeypatch, True, stop_when=stopper(1))
    assert a.message == b.message and a.nsteps == b.nsteps
    assert seen[0] == seen[1]
    a = _run(scene, 1e-3, monkeypatch, False, max_steps=123)
    b = _run(scene, 1e-3, monkeypatch, True, max_steps=123)
    assert (a.status, a.message, a.nsteps) == (b.status, b.message, b.nsteps) and a.nsteps == 123
    a = _run(scene, 200 * H, monkeypatch, False, record_every=1)
    b = _run(scene, 200 * H, monkeypatch, True, record_every=1)
    _assert_same(a, b, 1e-13)


@needs_numba
def test_python_source_equals_compiled(monkeypatch):
    """The kernel's source run as plain Python (the reference) and compiled: the same steps."""
    monkeypatch.setenv("FODE_NO_NUMBA", "0")
    scene = column_scene(3, "linear")
    runs = []
    for compiled in (False, True):
        eng = LocalEventEngine(scene, H, record_every=10**9)
        eng.quiet = QuietStepper(eng, compiled=compiled)
        eng.run(12 * FIG7["contact_time"])
        runs.append(eng)
    a, b = runs
    assert a.nsteps == b.nsteps and len(a.events) == len(b.events) >= 4
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.v, b.v)
    np.testing.assert_array_equal(a.W, b.W)


@dataclass(frozen=True)
class _TwiceStiff(LinearSpringDashpot):
    """A law of another type (its own force): not the kernel's."""

    def force(self, z, zdot, w=None, max_overlap=None):
        return 2.0 * super().force(z, zdot)


def test_declined_contacts_take_the_numpy_steps(monkeypatch):
    """The kernel declines contacts whose law is not of one of its exact types, and
    FODE_NO_NUMBA=1 switches it off (a scene on a line then takes its quiet steps on floats,
    fode.scenes.local_floats)."""
    monkeypatch.setenv("FODE_NO_NUMBA", "1")
    assert not isinstance(LocalEventEngine(column_scene(3, "linear"), H).quiet, QuietStepper)
    scene = column_scene(3, "linear")
    other = replace(scene, particle_law=_TwiceStiff(scene.particle_law.k, scene.particle_law.c))
    for sc, declined in ((scene, False), (column_scene(3, "walton-braun"), False), (other, True)):
        eng = LocalEventEngine(sc, H)  # (touching at t = 0: 3 contacts)
        assert eng.nc == 3
        assert (QuietStepper(eng, compiled=False)._law_arrays() is None) == declined


def test_peak_is_the_engines():
    """The Walton-Braun peak of the step's cubic: the engine's vectorised formula, bit for bit."""
    rng = np.random.default_rng(5)
    h = 2e-6
    z0, z1 = rng.uniform(0, 1e-5, 200), rng.uniform(0, 1e-5, 200)
    zd0, zd1 = rng.uniform(0, 1.0, 200), -rng.uniform(0, 1.0, 200)
    zd0[:5] = 0.0  # (degenerate cubics: no interior turn, or a = 0)
    g = (-z0, -zd0, -z1, -zd1)
    ref = -_hermite(*g, h, _cubic_argmin(*g, h))[0]
    got = np.array([_peak(*args, h) for args in zip(z0, zd0, z1, zd1, strict=True)])
    np.testing.assert_array_equal(got, ref)
    assert np.all(got >= np.maximum(z0, z1))


@needs_numba
def test_fig5_order_switching_compiled_equals_numpy(monkeypatch):
    """Fig. 5's scene (fractional orders set at each onset and switched across a cluster, in
    place): the compiled run gives the numpy run's events and states, to rounding (x within
    1e-16 m here: numpy's vectorised power may differ from the scalar one in the last bit)."""
    scene = switching_scene()
    a = _run(scene, 0.15, monkeypatch, False, h=None)
    b = _run(scene, 0.15, monkeypatch, True, h=None)
    assert [e.kind for e in a.events].count("order-change") >= 1
    _assert_same(a, b, 1e-13)


@pytest.mark.parametrize("law", ["linear", "fractional"])
def test_python_source_equals_numpy_steps(law):
    """The kernel's source run as plain Python (no numba needed) against the engine's numpy
    steps, on Fig. 7's column of 4 beads through its onsets and releases: bit for bit."""
    scene = column_scene(4, law)
    runs = []
    for python_source in (False, True):
        eng = LocalEventEngine(scene, H, record_every=10**9)
        eng.quiet = QuietStepper(eng, compiled=False) if python_source else None
        eng.run(16 * FIG7["contact_time"])
        runs.append(eng)
    a, b = runs
    assert (a.nsteps, a.nfev, a.contact_steps) == (b.nsteps, b.nfev, b.contact_steps)
    assert [(e.t, e.kind) for e in a.events] == [(e.t, e.kind) for e in b.events]
    assert len(a.events) >= 6
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.v, b.v)
    np.testing.assert_array_equal(a.W, b.W)


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
def test_a_step_that_is_not_finite_is_left_to_the_engine(compiled):
    """A step whose new state is not finite is not taken (the engine's numpy step then takes it
    and stops the run with its message); the engine's state is untouched."""
    eng = LocalEventEngine(column_scene(3, "linear"), H, record_every=10**9)
    eng.v[0, 0] = np.inf
    x, v, t = eng.x.copy(), eng.v.copy(), eng.t
    with np.errstate(invalid="ignore"):  # (inf - inf in the Python source's numpy scalars)
        assert QuietStepper(eng, compiled=compiled).advance(1.0) == 0
    np.testing.assert_array_equal(eng.x, x)
    np.testing.assert_array_equal(eng.v, v)
    assert eng.t == t and eng.nsteps == 0
