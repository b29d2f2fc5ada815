"""fode.scenes.packing: seeded random packings in a box, 2-D and 3-D, with no initial overlap,
written as scene files that ``fode run`` reads."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.distance import pdist, squareform

from fode.cli import main
from fode.contact import Fractional
from fode.scenes import read_scene, simulate
from fode.scenes.model import PowerLawOrder, StepOrder
from fode.scenes.packing import packing
from fode.scenes.toml_write import scene_to_toml, write_scene

CASES = [(method, dim) for method in ("lattice", "poured") for dim in (2, 3)]


def _min_gaps(scene):
    """Smallest bead-bead gap and smallest bead-wall gap, from the raw coordinates."""
    x, r = scene.positions, scene.radii
    d = squareform(pdist(x))
    np.fill_diagonal(d, np.inf)
    bead = float(np.min(d - r[:, None] - r[None, :]))
    width = scene.meta["width"]
    below = x - r[:, None]  # distance to the floor and to the walls at 0
    above = width - x[:, :-1] - r[:, None]  # to the walls at `width`
    return bead, float(min(below.min(), above.min()))


@pytest.mark.parametrize(("method", "dim"), CASES)
def test_packing_has_no_initial_overlap(method, dim):
    scene = packing(300, dim=dim, method=method, polydispersity=0.4, seed=7)
    assert scene.n_particles == 300 and scene.dim == dim
    assert len(scene.plates) == 1 + 2 * (dim - 1)
    bead, wall = _min_gaps(scene)
    assert bead > 0.0 and wall > 0.0
    # the plates are the floor and the walls of the box [0, width]^(dim-1) x [0, inf)
    normals = scene.plate_normals
    assert sorted(map(tuple, normals.tolist())) == sorted(
        map(tuple, np.vstack([np.eye(dim), -np.eye(dim)[:-1]]).tolist())
    )
    assert tuple(scene.gravity) == (0.0,) * (dim - 1) + (-9.81,)


@pytest.mark.parametrize(("method", "dim"), CASES)
def test_packing_is_seeded_and_polydisperse(method, dim):
    a = packing(50, dim=dim, method=method, polydispersity=0.25, seed=3)
    b = packing(50, dim=dim, method=method, polydispersity=0.25, seed=3)
    c = packing(50, dim=dim, method=method, polydispersity=0.25, seed=4)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.radii, b.radii)
    assert not np.array_equal(a.positions, c.positions)
    r = a.radii
    assert np.all((r >= 0.75e-3) & (r <= 1.25e-3)) and r.max() - r.min() > 0.25e-3
    # a bead's mass is that of a sphere of density 2500 kg/m^3
    assert np.allclose(a.masses, 2500.0 * 4.0 / 3.0 * math.pi * r**3, rtol=1e-14)
    mono = packing(50, dim=dim, method=method, seed=3)
    assert np.all(mono.radii == 1e-3)


def test_poured_packing_fills_the_asked_volume_fraction():
    scene = packing(400, dim=3, method="poured", volume_fraction=0.2, seed=1)
    x, r, w = scene.positions, scene.radii, scene.meta["width"]
    top = float(np.max(x[:, -1] + r))
    phi = float(np.sum(4.0 / 3.0 * math.pi * r**3)) / (w * w * top)
    assert 0.19 < phi < 0.21  # the cloud reaches (almost) up to the height that gives 0.2


def test_lattice_packing_fills_layers_from_the_floor():
    scene = packing(30, dim=2, method="lattice", jitter=0.0, width=6 * 2.2e-3, seed=0)
    x = scene.positions
    # 6 cells a row of side 2.2 mm: 5 full rows, centres on the cells' centres
    assert np.allclose(np.unique(np.round(x[:, 1] / 2.2e-3 - 0.5, 9)), np.arange(5))
    assert np.allclose(np.unique(np.round(x[:, 0] / 2.2e-3 - 0.5, 9)), np.arange(6))


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"dim": 1}, ["dim", "[2, 3]"]),
        ({"method": "rain"}, ["method", "lattice"]),
        ({"polydispersity": 1.0}, ["polydispersity", "[0, 1)"]),
        ({"jitter": -0.1}, ["jitter", "[0, 1)"]),
        ({"radius": 0.0}, ["radius", "(0, inf)"]),
        ({"volume_fraction": 0.5}, ["volume_fraction", "0.3"]),
        ({"width": 1e-4}, ["width"]),
        ({"seed": 1.5}, ["seed", "integer"]),
        ({"speed": True}, ["speed"]),
    ],
)
def test_packing_bad_input_names_the_parameter(kwargs, words):
    with pytest.raises(ValueError) as err:
        packing(10, **kwargs)
    assert all(w in str(err.value) for w in words)


def test_packing_round_trips_through_a_scene_file(tmp_path):
    scene = packing(40, dim=3, method="poured", polydispersity=0.3, speed=0.1, seed=2)
    back = read_scene(write_scene(scene, tmp_path / "box.toml"))
    assert back.particles == scene.particles and back.plates == scene.plates
    assert back.particle_law == scene.particle_law and back.plate_law == scene.plate_law
    assert tuple(back.gravity) == tuple(scene.gravity) and back.name == scene.name


def test_scene_file_keeps_order_rules_and_settings(tmp_path):
    base = packing(8, dim=2, seed=0)
    from dataclasses import replace

    scene = replace(
        base,
        particle_law=Fractional(50.0, 0.01, StepOrder((0.5,), (0.45, 0.05))),
        plate_law=Fractional(50.0, 0.01, PowerLawOrder(0.026, 0.468)),
        settings={"t_end": 0.01, "record_every": 5, "stop_when_separated": False},
        order_scope="cluster",
    )
    back = read_scene(write_scene(scene, tmp_path / "s.toml"))
    assert back.particle_law == scene.particle_law and back.plate_law == scene.plate_law
    assert back.settings == scene.settings and back.order_scope == "cluster"
    with pytest.raises(ValueError, match="laws.particle.alpha is a callable"):
        scene_to_toml(replace(base, particle_law=Fractional(50.0, 0.01, lambda **kw: 0.1)))


def test_fode_run_reads_a_packing_file(tmp_path, capsys):
    path = write_scene(packing(12, dim=2, method="lattice", seed=5), tmp_path / "box.toml")
    assert main(["run", str(path), "--t-end", "0.002", "--no-progress", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["final_positions"]) == 12


def test_poured_packing_falls_onto_its_floor():
    """A short run of a poured 3-D packing: the beads fall, touch the floor and each other,
    and no onset is missed (the engine stops with an error on a missed onset)."""
    scene = packing(27, dim=3, method="poured", polydispersity=0.2, seed=1, volume_fraction=0.15)
    res = simulate(scene, 0.03, record_every=10**9)
    assert res.status == 0, res.message
    assert any(c.plate and c.j == 0 for c in res.contacts)  # the floor
    assert any(not c.plate for c in res.contacts)
    assert res.energy_error < 1e-2
