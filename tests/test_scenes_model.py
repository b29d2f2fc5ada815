"""Scene model, TOML reading and validation messages, neighbour search against brute force."""

import itertools
from pathlib import Path

import numpy as np
import pytest

from fode.contact import Fractional, LinearSpringDashpot, WaltonBraun
from fode.scenes import Particle, Plate, PowerLawOrder, Scene, StepOrder, particle_pairs, plate_pairs
from fode.scenes.toml_io import load_scene_file, read_scene

DATA = Path(__file__).resolve().parents[1] / "fode" / "scenes" / "data"
LAW = LinearSpringDashpot(5000.0, 0.4)

GOOD = """
name = "two beads"
gravity = [-9.81]
[simulation]
t_end = 0.1
[laws.particle]
type = "fractional"
k = 5000.0
c = 0.4
alpha = {by = "impact_velocity", thresholds = [0.5], values = [0.45, 0.05]}
[laws.plate]
type = "linear"
e = 0.9
contact_time = 1e-3
mass = 0.0042
[[plates]]
point = [0.0]
normal = [2.0]
[[particles]]
position = [0.02]
velocity = [-0.2]
radius = 0.01
mass = 0.0042
[[particles]]
position = [0.05]
velocity = [0.0]
radius = 0.01
mass = 0.0042
"""


def _write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_file(tmp_path):
    scene, sim = load_scene_file(_write(tmp_path, GOOD))
    assert scene.name == "two beads" and scene.n_particles == 2 and scene.dim == 1
    assert sim == {"t_end": 0.1}
    assert scene.plates[0].normal == (1.0,)  # normalised
    assert isinstance(scene.particle_law, Fractional)
    assert scene.particle_law.at_onset(0.3, 1).alpha == 0.45
    assert scene.particle_law.at_onset(0.7, 1).alpha == 0.05
    # linear law from (e, t_c, m): closed form gamma = -ln e / t_c, omega = pi / t_c
    gamma, omega = -np.log(0.9) / 1e-3, np.pi / 1e-3
    assert scene.plate_law.k == pytest.approx(0.0042 * (omega**2 + gamma**2), rel=1e-12)
    assert scene.plate_law.c == pytest.approx(2 * 0.0042 * gamma, rel=1e-12)


@pytest.mark.parametrize("path", sorted(DATA.glob("*.toml")), ids=lambda p: p.name)
def test_shipped_scenes_load(path):
    scene = read_scene(path)
    assert scene.n_particles >= 3


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            lambda t: t.replace(
                "radius = 0.01\nmass = 0.0042\n[[particles]]", "radius = -0.01\nmass = 0.0042\n[[particles]]"
            ),
            r"particles\[0\]\.radius must be finite and in \(0, inf\)",
        ),
        (
            lambda t: t.replace("mass = 0.0042\n[[particles]]", "mas = 0.0042\n[[particles]]"),
            r"particles\[0\]: unknown key\(s\) \['mas'\]",
        ),
        (
            lambda t: t.replace("position = [0.05]", "position = [0.025]"),
            r"particles\[0\] and particles\[1\] overlap at t = 0 by 0.015",
        ),
        (
            lambda t: t.replace("position = [0.02]", "position = [0.005]"),
            r"particles\[0\] overlaps plates\[0\]",
        ),
        (lambda t: t.replace('type = "linear"', 'type = "lineer"'), r"laws.plate.type must be one of"),
        (
            lambda t: t.replace("[laws.plate]\ntype", "[laws.plates]\ntype"),
            r"\[laws\]: unknown key\(s\) \['plates'\]",
        ),
        (lambda t: t.replace("k = 5000.0\n", ""), r"laws.particle: a 'fractional' law needs either"),
        (
            lambda t: t.replace("values = [0.45, 0.05]", "values = [0.45, 1.5]"),
            r"laws.particle.alpha: StepOrder values must be orders in \[0, 1\]",
        ),
        (
            lambda t: t.replace("position = [0.05]", "position = [0.05, 0.0]"),
            r"particles\[1\]\.position must have 1 component",
        ),
        (
            lambda t: t.replace("normal = [2.0]", "normal = [0.0]"),
            r"plates\[0\]\.normal must be a non-zero vector",
        ),
        (lambda t: t.replace("e = 0.9", "e = 1.9"), r"laws.plate: e \(restitution\) must be in"),
        (lambda t: t.replace("gravity = [-9.81]", 'gravity = "down"'), r"gravity must be"),
        (lambda t: t + "\ncolour = 'red'\n", r"unknown key\(s\) \['colour'\]"),
        (lambda t: t.replace("[simulation]\nt_end", "[simulation]\nt_stop"), r"\[simulation\]: unknown"),
        (
            lambda t: t.replace("velocity = [0.0]", "velocity = [nan]"),
            r"particles\[1\]\.velocity must be finite",
        ),
        (lambda t: t.replace("t_end = 0.1\n", "t_end = 0.1\n[[["), r"invalid TOML"),
    ],
)
def test_bad_files_rejected_with_clear_messages(tmp_path, edit, message):
    path = _write(tmp_path, edit(GOOD))
    with pytest.raises(ValueError, match=message) as info:
        load_scene_file(path)
    assert str(path) in str(info.value)


def test_missing_laws_and_particles(tmp_path):
    with pytest.raises(ValueError, match=r"\[laws.plate\] is required"):
        start = GOOD.index("[laws.plate]")
        load_scene_file(_write(tmp_path, GOOD[:start] + GOOD[GOOD.index("[[plates]]") :]))
    with pytest.raises(ValueError, match="no particles"):
        load_scene_file(_write(tmp_path, 'name = "x"\n[laws.particle]\ntype = "linear"\nk = 1.0\nc = 0.0\n'))
    with pytest.raises(ValueError, match="cannot read scene file"):
        load_scene_file(tmp_path / "nope.toml")


def test_column_generator(tmp_path):
    text = """
[laws.particle]
type = "walton-braun"
k = 100.0
k_unload = 200.0
[laws.plate]
type = "walton-braun"
k = 100.0
k_unload = 200.0
[[plates]]
point = [0.0]
normal = [1.0]
[[columns]]
n = 3
radius = 0.5
mass = 1.0
velocity = -1.0
bottom = 0.25
gap = 0.1
"""
    scene = read_scene(_write(tmp_path, text))
    np.testing.assert_allclose(scene.positions[:, 0], [0.75, 1.85, 2.95])
    assert isinstance(scene.particle_law, WaltonBraun)


def test_scene_validation_in_python():
    p = Particle([0.0, 0.0], [0.0, 0.0], 0.01, 1.0)
    with pytest.raises(ValueError, match=r"particles\[1\] \(b\)\.position must have 2"):
        Scene([p, Particle([0.1], [0.0], 0.01, 1.0, name="b")], LAW)
    with pytest.raises(ValueError, match="plate_law must be"):
        Scene([p], LAW, plates=[Plate([0.0, -1.0], [0.0, 1.0])])
    with pytest.raises(ValueError, match="release must be"):
        Scene([p], LAW, release="never")
    with pytest.raises(ValueError, match="particle_law must be"):
        Scene([p], "linear")
    # touching (gap 0 up to round-off) is allowed
    Scene([Particle([0.1], [0.0], 0.05, 1.0), Particle([0.2], [0.0], 0.05, 1.0)], LAW)


def test_order_rules():
    rule = StepOrder((0.5, 1.0), (0.4, 0.2, 0.1))
    assert [rule(impact_velocity=v) for v in (0.1, 0.5, -0.7, 2.0)] == [0.4, 0.2, 0.2, 0.1]
    pw = PowerLawOrder(0.026, 0.468)
    assert pw(cluster_size=10) == pytest.approx(0.026 * 10**0.468, rel=1e-15)
    assert PowerLawOrder(0.5, 2.0, cap=0.9)(cluster_size=10) == 0.9
    with pytest.raises(ValueError, match="ascending"):
        StepOrder((1.0, 0.5), (0.1, 0.2, 0.3))
    with pytest.raises(ValueError, match="PowerLawOrder.A"):
        PowerLawOrder(2.0, 0.5)


def _brute(x, r, margin):
    out = []
    for i, j in itertools.combinations(range(len(r)), 2):
        gap = np.linalg.norm(x[j] - x[i]) - r[i] - r[j]
        if gap < margin:
            out.append((i, j, gap))
    return out


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("seed", range(4))
def test_neighbour_search_equals_brute_force(dim, seed):
    rng = np.random.default_rng(seed)
    n = 60
    x = rng.uniform(0, 1.0, size=(n, dim)) * (n / 10 if dim == 1 else 1.0)
    r = rng.uniform(0.005, 0.04, size=n)
    for margin in (0.0, 0.01, 0.1):
        i, j, gap = particle_pairs(x, r, margin)
        ref = _brute(x, r, margin)
        assert list(zip(i.tolist(), j.tolist(), strict=False)) == [(a, b) for a, b, _ in ref]
        np.testing.assert_allclose(gap, [g for _, _, g in ref], rtol=0, atol=1e-15)


def test_plate_pairs():
    x = np.array([[0.0, 0.05], [0.3, 0.011], [0.5, 0.5]])
    r = np.array([0.01, 0.01, 0.01])
    i, p, gap = plate_pairs(x, r, [[0.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [-1.0, 0.0]], 0.5)
    assert list(zip(i.tolist(), p.tolist(), strict=False)) == [(0, 0), (1, 0), (2, 0), (2, 1)]
    np.testing.assert_allclose(gap, [0.04, 0.001, 0.49, 0.49], atol=1e-15)
