"""Local contact events (fode.scenes.local_events): event-time order of the pair-local location,
a contact opening and closing inside one step, two contacts of one bead in one step, and local
against global events on the paper's small scenes (Figs. 5 and 7)."""

import importlib
import math

import numpy as np
import pytest

from fode.contact.laws import LinearSpringDashpot
from fode.scenes.local_events import hermite_root, partial_interval_memory
from fode.scenes.model import Particle, Scene
from fode.scenes.paper import column_scene, switching_scene
from fode.scenes.settings import SimulationSettings
from fode.scenes.simulate import simulate

sim_module = importlib.import_module("fode.scenes.simulate")


def _approach(t, b, v, R):
    """Gap ``sqrt(b^2 + (v t)^2) - R`` of two spheres passing at impact parameter ``b`` (closest
    at t = 0) and its rate."""
    d = np.sqrt(b * b + (v * t) ** 2)
    return d - R, v * v * t / d


def test_hermite_root_event_time_order_four():
    # the gap of a 3-D oblique approach is not a polynomial; the cubic Hermite's root is
    # O(h^4) from its exact root t* = -sqrt(R^2 - b^2) / v (closed form)
    b, v, R = 0.6, 1.0, 1.0
    t_star = -math.sqrt(R * R - b * b) / v
    errors = []
    hs = [0.4 / 2**k for k in range(5)]
    for h in hs:
        t0 = t_star - 0.37 * h  # the root at 37 % of the step
        g0, d0 = _approach(t0, b, v, R)
        g1, d1 = _approach(t0 + h, b, v, R)
        s, _ = hermite_root(np.array([g0]), np.array([d0]), np.array([g1]), np.array([d1]), h)
        errors.append(abs(t0 + s[0] - t_star))
    eoc = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(eoc > 3.7), eoc


def test_hermite_root_finds_a_dip_inside_the_step():
    # both ends positive, the minimum below 0: the first root is the entry into the overlap
    b, v, R, h = 0.999, 1.0, 1.0, 0.2
    t_in = -math.sqrt(R * R - b * b) / v
    g0, d0 = _approach(-0.1, b, v, R)
    g1, d1 = _approach(0.1, b, v, R)
    assert g0 > 0 and g1 > 0
    s, rate = hermite_root(np.array([g0]), np.array([d0]), np.array([g1]), np.array([d1]), h)
    # the cubic's own first root, from numpy.roots of its monomial coefficients in u = s / h
    coeffs = [2 * g0 + h * d0 - 2 * g1 + h * d1, -3 * g0 - 2 * h * d0 + 3 * g1 - h * d1, h * d0, g0]
    roots = np.roots(coeffs)
    real = np.sort(roots[(np.abs(roots.imag) < 1e-12) & (roots.real > 0) & (roots.real < 1)].real)
    assert abs(s[0] - h * real[0]) < 1e-14
    assert abs(-0.1 + s[0] - t_in) < 1e-2 * abs(t_in)  # (the cubic's interpolation error)
    assert rate[0] < 0


def test_partial_interval_memory_closed_form():
    # against a direct quadrature of the Riemann-Liouville integral (scipy.integrate.quad,
    # with the algebraic weight of the kernel)
    from scipy.integrate import quad

    A, B, b, ts, t1, t = 0.7, -3.0, 0.35, 0.1, 0.13, 0.2
    ref = quad(lambda u: A + B * (u - ts), ts, t1, weight="alg", wvar=(0.0, b - 1.0))
    # quad's "alg" weight is (u - ts)^0 (t1 - u)^(b-1): shift to the kernel (t - u)^(b-1)
    direct = quad(lambda u: (t - u) ** (b - 1.0) * (A + B * (u - ts)), ts, t1, epsabs=1e-14)[0] / math.gamma(
        b
    )
    got = partial_interval_memory(A, B, b, t - ts, t - t1)
    assert ref[0] != 0.0
    assert abs(got - direct) < 1e-12


def _head_on(events, h, gap=1e-4):
    """Two beads 1-D, the second at rest; the first approaches at 0.5 m/s; exact onset gap/v."""
    law = LinearSpringDashpot(5000.0, 0.4)
    parts = [Particle([0.0], [0.5], 0.01, 0.0042), Particle([0.02 + gap], [0.0], 0.01, 0.0042)]
    scene = Scene(parts, law, gravity=[0.0])
    return simulate(scene, 0.012, h=h, events=events, record_every=10**9)


def test_release_time_order_and_local_matches_global():
    # release of a linear contact at t* + pi / omega_d (closed form, reduced mass m / 2)
    m_red, k, c = 0.0021, 5000.0, 0.4
    gamma = c / (2 * m_red)
    t_release = 1e-4 / 0.5 + math.pi / math.sqrt(k / m_red - gamma * gamma)
    err = {}
    for events in ("local", "global"):
        err[events] = []
        for h in (4e-5, 2e-5, 1e-5):
            res = _head_on(events, h)
            (c0,) = res.contacts
            assert abs(c0.t_on - 2e-4) < 1e-12  # free flight: exact in the step's cubic
            err[events].append(abs(c0.t_off - t_release))
    eoc = np.log2(np.array(err["local"][:-1]) / np.array(err["local"][1:]))
    assert np.all(eoc > 1.7), (eoc, err)
    assert err["local"][-1] < 3 * err["global"][-1] + 1e-9


def test_contact_opening_and_closing_inside_one_step():
    # two beads in 3-D passing so close that they touch for ~1/5 of a step: one contact,
    # onset and release in the same step, at the free-flight times (the force of a 1e-10 m
    # overlap changes them by far less than the tolerance); momentum conserved
    R, v, h = 0.01, 1.0, 2e-5
    b = 2 * R - 1e-10
    half = math.sqrt((2 * R) ** 2 - b * b) / v  # the overlap lasts 2 half = ~2e-5 * 0.2
    t_mid = 0.5 * h + 7 * h  # closest approach inside the 8th step
    law = LinearSpringDashpot(5000.0, 0.4)
    parts = [
        Particle([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], R, 0.0042),
        Particle([-v * t_mid, b, 0.0], [v, 0.0, 0.0], R, 0.0042),
    ]
    res = simulate(Scene(parts, law, gravity=[0.0, 0.0, 0.0]), 20 * h, h=h, events="local")
    (c0,) = res.contacts
    assert c0.t_off is not None
    assert int(c0.t_on // h) == int(c0.t_off // h) == 7
    assert abs(c0.t_on - (t_mid - half)) < 1e-3 * half
    assert abs(c0.t_off - (t_mid + half)) < 1e-3 * half
    p = np.einsum("i,tik->tk", [0.0042, 0.0042], res.v)
    assert np.max(np.abs(p - p[0])) < 1e-15
    assert c0.work != 0.0  # the contact acted: its force was applied to the pair


def test_two_contacts_of_one_bead_in_one_step():
    # a bead at rest hit from both sides at once: both onsets at the exact gap / speed (one
    # step), the middle bead stays at rest by symmetry, and the run agrees with the global one
    law = LinearSpringDashpot(5000.0, 0.4)
    gap, v, R, h = 1.3e-4, 0.5, 0.01, 4e-5
    parts = [
        Particle([-2 * R - gap], [v], R, 0.0042),
        Particle([0.0], [0.0], R, 0.0042),
        Particle([2 * R + gap], [-v], R, 0.0042),
    ]
    scene = Scene(parts, law, gravity=[0.0])
    loc = simulate(scene, 0.01, h=h, events="local")
    glo = simulate(scene, 0.01, h=h, events="global")
    first = sorted(loc.contacts, key=lambda c: c.t_on)[:2]
    assert all(abs(c.t_on - gap / v) < 1e-13 for c in first)
    assert int(first[0].t_on // h) == int(first[1].t_on // h)
    assert np.max(np.abs(loc.v[:, 1, 0])) < 1e-12
    assert np.allclose(loc.v[-1], glo.v[-1], rtol=0, atol=2e-3 * v)
    assert abs(loc.energy_ratio - glo.energy_ratio) < 1e-3


def test_a_gap_closed_by_another_pairs_correction_opens_in_the_same_step():
    # A hits B mid-step; the onset correction moves B (by ~k v s^3 / 6m ~ 8e-10 m over the rest
    # of the step) into C, which rests 2e-10 m away (10x the touch tolerance): the B-C onset is
    # found in the same step by the second pass, not left as an overlap that the next step
    # took for a missed onset (the run stopped with status -1 before)
    law = LinearSpringDashpot(5000.0, 0.4)
    R, m, v, h = 0.01, 0.0042, 0.5, 4e-5
    gap = 1.5 * h * v  # A-B onset in the middle of the second step
    parts = [
        Particle([-2 * R - gap], [v], R, m),
        Particle([0.0], [0.0], R, m),
        Particle([2 * R + 2e-10], [0.0], R, m),
    ]
    scene = Scene(parts, law, gravity=[0.0])
    loc = simulate(scene, 0.004, h=h, events="local")
    glo = simulate(scene, 0.004, h=h, events="global")
    assert loc.status == glo.status == 0, loc.message
    on_loc = {(c.i, c.j): c.t_on for c in loc.contacts if c.t_on < 2 * h}
    on_glo = {(c.i, c.j): c.t_on for c in glo.contacts if c.t_on < 2 * h}
    assert set(on_loc) == set(on_glo) == {(0, 1), (1, 2)}
    assert int(on_loc[(0, 1)] // h) == int(on_loc[(1, 2)] // h) == 1
    assert abs(on_loc[(1, 2)] - on_glo[(1, 2)]) < 0.1 * h
    assert np.allclose(loc.v[-1], glo.v[-1], rtol=0, atol=5e-3 * v)


@pytest.mark.parametrize("law", ["linear", "kuwabara-kono", "walton-braun", "fractional"])
def test_fig7_column_local_matches_global(law):
    # the Fig. 7 column of 5 beads: the energy ratio of local events within 1e-4 of the
    # global re-take at the same step (checked up to np = 50 in the report)
    scene = column_scene(5, law)
    ratios = {}
    for events in ("global", "local"):
        res = simulate(
            scene, 2e-3, steps_per_contact=50, stop_when_separated=True, events=events, max_work=None
        )
        assert res.status == 1
        ratios[events] = res.energy_ratio
    assert abs(ratios["local"] - ratios["global"]) < 1e-4


def test_fig5_event_times_local_matches_global():
    # order switching in a cluster (Fig. 5): the same events, at times within 1e-6 s
    scene = switching_scene()
    glo = simulate(scene, 0.15, events="global")
    loc = simulate(scene, 0.15, events="local")
    assert [e.kind for e in glo.events] == [e.kind for e in loc.events]
    assert "order-change" in [e.kind for e in loc.events]
    dt = np.abs(np.array([e.t for e in glo.events]) - np.array([e.t for e in loc.events]))
    assert np.max(dt) < 1e-6


def test_events_setting_and_its_errors():
    assert SimulationSettings.from_table({"events": "local"}).events == "local"
    with pytest.raises(ValueError, match="events must be one of"):
        SimulationSettings.from_table({"events": "fast"})
    scene = column_scene(3, "linear")
    with pytest.raises(ValueError, match="events='local' takes fixed steps"):
        simulate(scene, 1e-3, rtol=1e-6, events="local")
    with pytest.raises(ValueError, match="events must be one of"):
        simulate(scene, 1e-3, events="nearest")
    big = column_scene(sim_module.LOCAL_EVENTS_FROM + 1, "linear")
    assert sim_module.event_mode(big, {"events": "auto", "method": "pece", "rtol": None}) == "local"
    assert sim_module.event_mode(scene, {"events": "auto", "method": "pece", "rtol": None}) == "global"


def test_plate_settling_box_energy_ledger_closes():
    # beads poured in a 3-D box (neighbour list with skin, many onsets and releases per
    # step): the ledger E_kin + E_grav + W stays at E(0) to the scheme's accuracy
    from fode.scenes.packing import packing

    scene = packing(40, dim=3, seed=3, polydispersity=0.2, method="poured")
    res = simulate(scene, 0.05, events="local", record_every=50, max_work=None)
    assert res.status == 0
    assert len(res.contacts) > 10
    E = res.energies["total"]
    assert np.max(np.abs(E - E[0])) < 2e-3 * abs(res.energies["kinetic"].max() + 1e-12)


def test_fode_run_events_flag_agrees_with_simulate(capsys):
    # `fode run --events MODE` runs the engine simulate(events=MODE) runs (final states equal),
    # and a bad value is refused naming the flag and the allowed values, as simulate does
    import json
    from pathlib import Path

    from fode.cli import main
    from fode.scenes.toml_io import read_scene

    f = str(Path(__file__).resolve().parents[1] / "fode/scenes/data/fig7_column.toml")
    scene = read_scene(f)
    final = {}
    for mode in ("local", "global"):
        assert main(["run", f, "--t-end", "2e-3", "--events", mode, "--json"]) == 0
        final[mode] = np.array(json.loads(capsys.readouterr().out)["final_positions"], dtype=float)
        res = simulate(scene, 2e-3, events=mode)
        np.testing.assert_allclose(final[mode], res.x[-1], rtol=1e-12, atol=0)
    assert not np.array_equal(final["local"], final["global"])  # (the two engines differ)
    assert main(["run", f, "--t-end", "2e-3", "--events", "sideways"]) == 2
    err = capsys.readouterr().err
    assert "--events" in err and "'auto', 'global', 'local'" in err and "sideways" in err
    with pytest.raises(ValueError, match="events must be one of 'auto', 'global', 'local'"):
        simulate(scene, 2e-3, events="sideways")
    assert main(["run", f, "--t-end", "2e-3", "--events", "local", "--rtol", "1e-4"]) == 2
    assert "events='local'" in capsys.readouterr().err


def test_sparse_force_scatter_equals_the_bincount(monkeypatch):
    # the forces summed per body by the sparse matrix (many contacts) and by the bincount
    # (few) are the same numbers bit for bit, and both the plain sum over the contacts
    from fode.scenes import local_events
    from fode.scenes.packing import packing

    scene = packing(
        300, dim=3, method="lattice", spacing=1.02, jitter=0.5, polydispersity=0.2, speed=0.2, seed=7
    )
    engine = local_events.LocalEventEngine(scene, sim_module.default_step(scene), record_every=10**9)
    engine.run(150 * engine.h)
    P, nv = engine.P, engine.nv
    assert engine.nc >= 50 and engine.cplate.any() and (~engine.cplate).any()
    monkeypatch.setattr(local_events, "SPARSE_SCATTER_FROM", 10**9)
    dense = engine.accelerations(P, nv)
    monkeypatch.setattr(local_events, "SPARSE_SCATTER_FROM", 1)
    monkeypatch.setattr(local_events, "SPARSE_SCATTER_AFTER", 0)  # (built at the first sum)
    engine._scatter = None
    sparse = engine.accelerations(P, nv)
    assert engine._scatter is not None
    np.testing.assert_array_equal(sparse, dense)
    F = np.zeros((engine.n, engine.d))
    for k in range(engine.nc):
        i, j = engine.ci[k], engine.cj[k]
        if engine.cplate[k]:
            F[i] += P[k] * nv[k]
        else:
            F[i] -= P[k] * nv[k]
            F[j] += P[k] * nv[k]
    np.testing.assert_allclose(
        sparse, F / engine.m[:, None] + engine.grav, rtol=1e-12, atol=1e-12 * np.abs(F).max()
    )


def test_sparse_scatter_once_the_contacts_last_gives_the_bincount_run(monkeypatch):
    # the sparse form is built only for contacts that outlast a step's two sums; a run that
    # switches between the two forms step by step is the all-bincount run, bit for bit
    from fode.scenes import local_events
    from fode.scenes.packing import packing

    scene = packing(40, dim=3, method="poured", polydispersity=0.2, volume_fraction=0.2, seed=2)
    runs, built = [], []
    real_build = local_events.LocalEventEngine.scatter_matrix

    def counted(self):
        built.append(self.nsteps)
        return real_build(self)

    monkeypatch.setattr(local_events.LocalEventEngine, "scatter_matrix", counted)
    for threshold in (10**9, 3):
        monkeypatch.setattr(local_events, "SPARSE_SCATTER_FROM", threshold)
        engine = local_events.LocalEventEngine(scene, 2e-5, record_every=10**9)
        engine.quiet = None  # (every step by numpy)
        engine.run(0.02)
        runs.append(engine)
    assert built and len(built) < runs[1].nsteps  # (some steps, not each)
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    np.testing.assert_array_equal(runs[0].v, runs[1].v)
    np.testing.assert_array_equal(runs[0].W, runs[1].W)


def test_memory_now_equals_the_contacts_memory_from_scratch():
    # w = c(t) + w~ of every contact of a cohesive box, as the engine keeps it (c(t) computed once
    # per time, the Gamma values per law group) against each contact's own terms with its own
    # Gamma(b + 1), Gamma(b + 2), at the step's time and at another one
    from dataclasses import replace

    from scipy.special import gamma

    from fode.contact.laws import Fractional
    from fode.scenes import local_events
    from fode.scenes.packing import packing

    scene = packing(
        300, dim=3, method="lattice", spacing=1.02, jitter=0.5, polydispersity=0.2, speed=0.2, seed=7
    )
    pl, wl = scene.particle_law, scene.plate_law
    scene = replace(scene, particle_law=Fractional(pl.k, pl.c, 0.3), plate_law=Fractional(wl.k, wl.c, 0.6))
    engine = local_events.LocalEventEngine(scene, sim_module.default_step(scene), record_every=10**9)
    engine.run(150 * engine.h)
    assert engine.nc >= 50 and len(set(engine.border.tolist())) == 2 and (engine.ccol >= 0).all()
    b = engine.border
    for t in (engine.t, engine.t + 0.3 * engine.h, engine.t):
        c = partial_interval_memory(
            engine.c_A, engine.c_B, b, t - engine.c_ts, t - engine.c_t1, (gamma(b + 1.0), gamma(b + 2.0))
        )
        np.testing.assert_array_equal(engine.memory_now(t, engine.wt), engine.wt[engine.ccol] + c)


def test_hermite_root_python_float_loop_equals_the_numpy_loop(monkeypatch):
    # a few roots take the Newton loop on Python floats: the same numbers as the numpy loop,
    # for crossings and dips (grazes), and a start where the cubic's rate is 0
    from fode.scenes import local_events

    rng = np.random.default_rng(5)
    h = 1e-5
    g0 = rng.uniform(1e-7, 1e-6, 6)
    d0 = -rng.uniform(0.05, 0.5, 6)
    g1 = np.where(np.arange(6) % 2 == 0, -rng.uniform(1e-8, 1e-7, 6), 1e-9)
    d1 = np.where(np.arange(6) % 2 == 0, d0, rng.uniform(0.01, 0.5, 6))
    g0[5], d0[5], g1[5], d1[5] = 1e-7, 0.0, -1e-7, 0.0  # (zero rate at the start)
    out = {}
    for few in (0, 8):
        monkeypatch.setattr(local_events, "FEW_ROOTS", few)
        out[few] = local_events.hermite_root(g0, d0, g1, d1, h)
    for a, b in zip(out[0], out[8], strict=True):
        np.testing.assert_array_equal(a, b)
    s = out[8][0]
    assert np.all((s > 0) & (s <= h))


def test_hermite_root_on_floats_equals_numpy_per_entry_steps_and_flat_starts(monkeypatch):
    # a length of step per entry (the release of a graze), a secant start 0 / 0 (no gap at either
    # end), a start at 0 overlap and a dip with a flat end: the float path gives numpy's numbers
    from fode.scenes import local_events

    rng = np.random.default_rng(11)
    h = rng.uniform(2e-6, 1e-5, 7)
    g0 = np.array([0.0, 0.0, 3e-7, 2e-7, 5e-7, 1e-7, 4e-7])
    d0 = np.array([-0.2, 0.0, -0.3, -0.1, -0.4, -0.05, -0.2])
    g1 = np.array([-1e-7, 0.0, -2e-7, 1e-9, -1e-8, 2e-9, -4e-7])
    d1 = np.array([-0.2, 0.0, 0.1, 0.0, -0.4, 0.3, 0.0])
    out = {}
    for few in (0, 8):
        monkeypatch.setattr(local_events, "FEW_ROOTS", few)
        out[few] = [local_events.hermite_root(g0, d0, g1, d1, hh) for hh in (h, 4e-6)]
    for a, b in zip(out[0], out[8], strict=True):
        for p, q in zip(a, b, strict=True):
            np.testing.assert_array_equal(p, q)


def test_dot_rows_on_a_line_is_einsums_sum():
    # one coordinate: the product plus einsum's 0 (a product -0.0 comes out as +0.0)
    from fode.scenes.local_events import _dot_rows

    a = np.array([[-1.0], [2.0], [0.0], [-3.0], [np.inf]])
    b = np.array([[0.0], [3.0], [-5.0], [-0.5], [1.0]])
    ref = np.einsum("ck,ck->c", a, b)
    got = _dot_rows(a, b)
    np.testing.assert_array_equal(got, ref)
    assert not np.signbit(got[:3]).any() and np.signbit(a[0, 0] * b[0, 0])


def test_geometry_of_some_contacts_on_a_line_equals_the_geometry_of_all():
    # the event path's geometry of chosen contacts (a line: on the coordinate vectors) against
    # the step's geometry of every contact (signs of dx), in a column with a plate contact
    from fode.scenes.local_events import LocalEventEngine

    eng = LocalEventEngine(column_scene(5, "linear"), 2e-6)
    eng.quiet = None
    while not (eng.nc >= 3 and eng.cplate.any() and (~eng.cplate).any()):
        eng.step()
        assert eng.nsteps < 20_000
    eng.x = eng.x + 1e-9 * np.arange(eng.n)[:, None]  # (a state that is no step's)
    full = eng.geometry(eng.x, eng.v)
    for ks in (np.arange(eng.nc), np.arange(eng.nc)[::-2], (~eng.cplate).nonzero()[0]):
        part = eng.geometry_of(ks, eng.x, eng.v)
        for p, q in zip(part, full, strict=True):
            np.testing.assert_array_equal(p, q[ks])
