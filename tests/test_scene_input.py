"""Scene input: strict TOML types, [simulation] checked at load, bounds, named errors instead
of tracebacks, the work estimate before a run, and scene files' settings carried into Python."""

from __future__ import annotations

import importlib.util
import json
import math
import random
import time
from pathlib import Path

import pytest

from fode.cli import main
from fode.contact import LinearSpringDashpot
from fode.contact.analytic import linear_parameters, walton_braun_parameters
from fode.contact.calibration import calibrate_kuwabara_kono
from fode.scenes import Particle, Plate, Scene, read_scene, simulate
from fode.scenes.simulate import default_step
from fode.scenes.toml_io import MAX_PARTICLES, load_scene_file
from fode.scenes.work_estimate import WorkLimitError, estimate_work
from fode.solvers.stepper import STEPPER_METHODS as METHODS
from fode.solvers.stepper import CaputoStepper

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "fode" / "scenes" / "data"

BASE = """
name = "two beads"
gravity = [-9.81]

[simulation]
t_end = 0.01

[laws.particle]
type = "linear"
k = 5000.0
c = 0.4

[laws.plate]
type = "linear"
k = 5000.0
c = 0.4

[[plates]]
point = [0.0]
normal = [1.0]

[[particles]]
position = [0.0101]
velocity = [-0.2]
radius = 0.01
mass = 0.0042

[[particles]]
position = [0.04]
velocity = [-0.2]
radius = 0.01
mass = 0.0042
"""


def _file(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _refused(tmp_path, text, *words):
    p = _file(tmp_path, text)
    with pytest.raises(ValueError) as info:
        load_scene_file(p)
    msg = str(info.value)
    assert str(p) in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("mass = 0.0042", "mass = true", ["mass", "number", "boolean"]),
        ("t_end = 0.01", "t_end = true", ["t_end", "number", "boolean"]),
        ("gravity = [-9.81]", "gravity = true", ["gravity", "real numbers"]),
        ("radius = 0.01", 'radius = "0.01"', ["radius", "number", "string"]),
        ("mass = 0.0042", 'mass = "0.0042"', ["mass", "number", "string"]),
        ("gravity = [-9.81]", 'gravity = ["-9.81"]', ["gravity", "not booleans or strings"]),
        ("velocity = [-0.2]", "velocity = [true]", ["velocity", "not booleans or strings"]),
        ("t_end = 0.01", 't_end = 0.01\nstop_when_separated = "false"', ["stop_when_separated", "boolean"]),
        ("t_end = 0.01", "t_end = 0.01\nstop_when_separated = 0", ["stop_when_separated", "boolean"]),
        ('name = "two beads"', "name = 5", ["name", "string"]),
        ("normal = [1.0]", 'normal = ["1"]', ["normal", "not booleans or strings"]),
        ("t_end = 0.01", "t_end = 2026-12-20", ["t_end", "number"]),
    ],
)
def test_booleans_and_strings_never_become_numbers(tmp_path, old, new, words):
    assert old in BASE
    _refused(tmp_path, BASE.replace(old, new, 1), *words)


@pytest.mark.parametrize(
    "line, words",
    [
        ("steps_per_contact = 0", ["steps_per_contact", "integer in [1,"]),
        ("steps_per_contact = 2.5", ["steps_per_contact", "integer"]),
        ("steps_per_contact = 1000000000", ["steps_per_contact", "1000000]"]),
        ("steps_per_contact = 1e9", ["steps_per_contact", "integer"]),
        ("record_every = 0", ["record_every", "integer >= 1"]),
        ("record_every = 1.5", ["record_every", "integer"]),
        ('method = "flmm-trap"', ["method", "one of"]),
        ('method = "nope"', ["method", "one of"]),
        ("rtol = 2.0", ["rtol", "1)"]),
        ("rtol = 1e-300", ["rtol", "1e-12"]),
        ('rtol = "1e-4"', ["rtol", "string"]),
        ("atol = 1e-9", ["atol needs rtol"]),
        ("h = 1e-5\nrtol = 1e-4", ["both h", "rtol"]),
        ("h = -1.0", ["h", "> 0"]),
        ("h = nan", ["h", "finite"]),
    ],
)
def test_every_simulation_key_is_checked_at_load(tmp_path, line, words):
    _refused(tmp_path, BASE.replace("t_end = 0.01", f"t_end = 0.01\n{line}", 1), "[simulation]", *words)


@pytest.mark.parametrize("value", ["[0.02, 0.02]", "{x = 1}", "0", "-1.0", "inf"])
def test_t_end_of_the_wrong_shape_is_a_named_error(tmp_path, value):
    _refused(tmp_path, BASE.replace("t_end = 0.01", f"t_end = {value}", 1), "t_end", "number")


def test_the_allowed_methods_are_the_steppers_and_keys_document_them(capsys):
    # every method the file may name is one the scene engine's stepper runs...
    for method in METHODS:
        CaputoStepper(lambda t, y: -y, 0.0, [1.0], [1.0], method=method)
    # ... and --keys lists exactly those
    assert main(["run", "--keys"]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("method ="))
    listed = set(line.split("one of:")[1].replace('"', "").replace(",", " ").split())
    assert listed == set(METHODS)


@pytest.mark.parametrize("method", METHODS)
def test_every_documented_method_runs_from_a_file(tmp_path, method):
    p = _file(tmp_path, BASE.replace("t_end = 0.01", f't_end = 0.002\nmethod = "{method}"', 1))
    assert simulate(read_scene(p)).status == 0


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    assert read_scene(p) == read_scene(_file(tmp_path, BASE, "plain.toml"))


def test_deep_nesting_is_a_named_error_with_its_line(tmp_path):
    deep = "[" * 3000 + "1.0" + "]" * 3000
    msg = _refused(tmp_path, BASE.replace("t_end = 0.01", f"t_end = {deep}", 1), "line 6", "nested")
    assert "recursion" not in msg


def test_sizes_are_bounded_before_anything_is_built(tmp_path):
    column = (
        BASE.split("[[particles]]")[0]
        + "[[columns]]\nn = 1000000\nradius = 0.01\nmass = 0.0042\nvelocity = -0.2\n"
    )
    start = time.perf_counter()
    _refused(tmp_path, column, "columns[0].n", str(MAX_PARTICLES))
    assert time.perf_counter() - start < 30  # (generous: it must not build a million particles)
    _refused(tmp_path, column.replace("n = 1000000", "n = 1e6"), "columns[0].n", "integer")
    many = column.replace("n = 1000000", f"n = {MAX_PARTICLES - 1}") + "".join(
        f"[[particles]]\nposition = [{-1.0 - k}]\nvelocity = [0.0]\nradius = 0.01\nmass = 0.0042\n"
        for k in range(2)
    )
    _refused(tmp_path, many, f"{MAX_PARTICLES + 1} particles", f"at most {MAX_PARTICLES}")


@pytest.mark.parametrize(
    "calibrate, args, word",
    [
        (walton_braun_parameters, (1e-300, 1e-4, 1.4e-5), "e = 1e-300"),
        (walton_braun_parameters, (0.9, 1e-300, 1.4e-5), "contact_time = 1e-300"),
        (walton_braun_parameters, (0.9, 1e300, 1.4e-5), "contact_time = 1e+300"),
        (linear_parameters, (0.9, 1e-300, 1.4e-5), "contact_time = 1e-300"),
        (linear_parameters, (0.9, 1e300, 1.4e-5), "contact_time = 1e+300"),
        (linear_parameters, (0.9, 1e300, 1.4e-5, "force"), "contact_time = 1e+300"),
        (calibrate_kuwabara_kono, (0.8, 1e-300, 0.01, 2.0), "contact_time = 1e-300"),
        (calibrate_kuwabara_kono, (0.8, 1e300, 0.01, 2.0), "contact_time = 1e+300"),
        (calibrate_kuwabara_kono, (1e-300, 1e-3, 0.01, 2.0), "e = 1e-300"),
    ],
)
def test_unrepresentable_calibration_targets_are_named_errors(calibrate, args, word):
    with pytest.raises(ValueError) as info:
        calibrate(*args)
    assert word in str(info.value), str(info.value)


def test_a_calibration_mass_far_from_the_pairs_masses_is_refused(tmp_path):
    text = BASE.replace(
        'type = "linear"\nk = 5000.0\nc = 0.4\n\n[[plates]]',
        'type = "linear"\ne = 0.9\ncontact_time = 1e-4\nmass = 1e-300\n\n[[plates]]',
    )
    _refused(tmp_path, text, "laws.plate.mass", "factor")


def test_velocity_or_gravity_of_1e300_is_a_named_error_not_a_traceback(tmp_path, capsys):
    _refused(
        tmp_path,
        BASE.replace("velocity = [-0.2]", "velocity = [-1e300]", 1),
        "particles[0]",
        "velocity",
        "speed of light",
    )
    _refused(tmp_path, BASE.replace("gravity = [-9.81]", "gravity = [-1e300]", 1), "gravity", "must be below")
    p = _file(tmp_path, BASE.replace("gravity = [-9.81]", "gravity = [-1e300]", 1), "g.toml")
    assert main(["run", str(p), "--no-progress"]) == 2
    assert "gravity" in capsys.readouterr().err


def test_python_scene_api_is_strict_too():
    law = LinearSpringDashpot(5000.0, 0.4)
    with pytest.raises(ValueError, match=r"particles\[0\].mass"):
        Scene([Particle([0.0], [0.0], 0.01, True)], law)
    with pytest.raises(ValueError, match=r"particles\[0\].position"):
        Scene([Particle(["0.1"], [0.0], 0.01, 0.004)], law)


# --------------------------------------------------------------------------- work estimate
def test_the_estimate_counts_steps_bodies_and_contacts():
    # a 1-D column of 10 beads on a plate, h = 1e-4 s to 0.1 s: 1000 steps; at most 9 bead-bead
    # and 10 bead-plate contacts at once: 1000 x (10 + 19) body-steps
    law = LinearSpringDashpot(5000.0, 0.4)
    scene = Scene(
        [Particle([0.01 + 0.03 * k], [0.0], 0.01, 0.004) for k in range(10)],
        law,
        plates=[Plate([0.0], [1.0])],
        plate_law=law,
    )
    est = estimate_work(scene, 0.1, 1e-4)
    assert (est.steps, est.bodies, est.contacts, est.work) == (1000, 10, 19, 29000)
    assert "1e+03 steps" in str(est) and "29000" in str(est).replace("2.9e+04", "29000")


@pytest.mark.parametrize(
    "old, new",
    [
        ("k = 5000.0\nc = 0.4\n\n[[plates]]", "k = 1e300\nc = 0.4\n\n[[plates]]"),
        ("k = 5000.0\nc = 0.4\n\n[[plates]]", "k = 5000.0\nc = 1e300\n\n[[plates]]"),
        ("mass = 0.0042", "mass = 1e-300"),
        ("t_end = 0.01", "t_end = 1e300"),
        ("t_end = 0.01", "t_end = 1e4"),
        ("t_end = 0.01", "t_end = 0.01\nsteps_per_contact = 1000000"),
        ("t_end = 0.01", "t_end = 0.01\nh = 1e-12"),
    ],
)
def test_huge_runs_are_refused_fast_with_the_estimate(tmp_path, capsys, old, new):
    assert old in BASE
    p = _file(tmp_path, BASE.replace(old, new, 1))
    start = time.perf_counter()
    with pytest.raises(ValueError) as info:
        simulate(read_scene(p))
    if "cannot be resolved" not in str(info.value):  # (k = 1e300, mass = 1e-300: the overlap
        # resolution check of fode.scenes.resolution comes first in simulate)
        assert isinstance(info.value, WorkLimitError)
        assert "steps of h =" in str(info.value) and "--yes" in str(info.value)
    assert main(["run", str(p), "--no-progress"]) == 2
    assert "work estimate" in capsys.readouterr().err
    assert time.perf_counter() - start < 30  # refused, not run (generous on a loaded machine)


def test_thousands_of_particles_in_a_tiny_step_are_refused(tmp_path):
    text = (DATA / "fig7_column.toml").read_text().replace("n = 10", "n = 3000")
    with pytest.raises(WorkLimitError, match="3000 bodies"):
        simulate(read_scene(_file(tmp_path, text)))


def test_yes_runs_beyond_the_limit(capsys):
    # fig7_column stops once every bead separates (~3.5 ms): t_end = 1000 s only sets the cap
    assert main(["run", "fig7_column", "--t-end", "1000", "--no-progress"]) == 2
    assert "work estimate" in capsys.readouterr().err
    assert main(["run", "fig7_column", "--t-end", "1000", "--no-progress", "--yes", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["status"] == 1  # separated


def test_a_strongly_overdamped_dashpot_gets_a_stable_default_step():
    # Heun's step is stable for h c / m <= 2; the default keeps h <= m / c, and an overdamped
    # law's resolves its fast decay rate: pi / (50 fast)
    m, k = 0.004, 5000.0
    for c in (0.4, 400.0):
        law = LinearSpringDashpot(k, c)
        scene = Scene([Particle([0.01], [-0.2], 0.01, m)], law, plates=[Plate([0.0], [1.0])], plate_law=law)
        gamma = c / (2 * m)
        if gamma * gamma < k / m:  # lightly damped: t_c / 50 with t_c = pi / omega_d (closed form)
            expected = math.pi / math.sqrt(k / m - gamma**2) / 50
        else:
            expected = math.pi / (gamma + math.sqrt(gamma**2 - k / m)) / 50
            assert expected < m / c
        assert default_step(scene) == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------------- issue 21
SETTINGS = BASE.replace("t_end = 0.01", "t_end = 0.004\nsteps_per_contact = 200\nrecord_every = 3")


def test_read_scene_carries_the_simulation_settings(tmp_path):
    scene = read_scene(_file(tmp_path, SETTINGS))
    assert scene.settings.t_end == 0.004
    assert scene.settings.steps_per_contact == 200 and scene.settings.record_every == 3
    assert scene.settings.h is None and scene.settings.rtol is None


def test_fode_run_and_simulate_read_scene_take_the_same_steps(tmp_path, capsys):
    p = _file(tmp_path, SETTINGS)
    res = simulate(read_scene(p))
    assert main(["run", str(p), "--json", "--no-progress"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["summary"]["nsteps"] == res.nsteps
    assert data["summary"]["h"] == res.h == pytest.approx(default_step(read_scene(p), 200), rel=1e-15)
    assert res.t[-1] == pytest.approx(0.004)
    # the file's steps_per_contact is used: 200 per contact time, not the default 50
    fifty = simulate(read_scene(p), steps_per_contact=50)
    assert fifty.h == pytest.approx(4 * res.h) and fifty.nsteps < res.nsteps


def test_arguments_override_the_files_settings(tmp_path):
    scene = read_scene(_file(tmp_path, SETTINGS))
    res = simulate(scene, 0.002, h=1e-5)
    assert res.t[-1] == pytest.approx(0.002) and res.h == 1e-5
    adaptive = read_scene(_file(tmp_path, BASE.replace("t_end = 0.01", "t_end = 0.004\nh = 1e-5"), "a.toml"))
    assert simulate(adaptive).h == 1e-5
    assert simulate(adaptive, rtol=1e-3).h != 1e-5  # error control drops the file's h


def test_without_t_end_anywhere_simulate_says_where_to_give_it():
    law = LinearSpringDashpot(5000.0, 0.4)
    with pytest.raises(ValueError, match=r"no end time.*\[simulation\] t_end"):
        simulate(Scene([Particle([0.0], [0.0], 0.01, 0.004)], law))
    with pytest.raises(ValueError, match="steps_per_contact"):
        simulate(Scene([Particle([0.0], [0.0], 0.01, 0.004)], law), 0.1, steps_per_contact=0)


# --------------------------------------------------------------------------- fuzzing
def test_fuzzed_scene_files_give_named_errors_only(tmp_path):
    spec = importlib.util.spec_from_file_location("fuzz_scenes", ROOT / "benchmarks" / "fuzz_scenes.py")
    fuzz = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fuzz)
    import tomllib

    bases = {}
    for f in sorted(DATA.glob("*.toml")):
        data = tomllib.loads(f.read_text())
        data["simulation"]["t_end"] = round(data["simulation"]["t_end"] / 10, 12)
        bases[f.stem] = data
    rng = random.Random(2026)
    mutants = [text for text, _, _ in fuzz.issue_cases(bases)]
    mutants += [fuzz.dumps(fuzz.mutate(rng, bases[name])[0]) for name in sorted(bases) * 10]
    outcomes = []
    for i, text in enumerate(mutants):
        p = tmp_path / f"m{i}.toml"
        p.write_text(text)
        outcomes.append(fuzz.run_one(p, 20.0))
    bad = [(mutants[i], o) for i, o in enumerate(outcomes) if o[0] != "named error"]
    assert not bad, bad[:3]


def test_a_fixed_step_beyond_the_damping_stability_limit_is_refused(tmp_path):
    # m = 0.0042 kg on a plate, c = 1e6 kg/s: Heun is stable for h <= 2 m / c = 8.4e-9 s;
    # h = 1e-5 s made the contact chatter (onset, release, ...) for minutes
    text = BASE.replace("k = 5000.0\nc = 0.4\n\n[[plates]]", "k = 5000.0\nc = 1e6\n\n[[plates]]")
    scene = read_scene(_file(tmp_path, text))
    with pytest.raises(
        ValueError, match=r"h = 1e-05 s is beyond the explicit stability limit 2 m / c = 8.4e-09 s"
    ):
        simulate(scene, 0.001, h=1e-5)
    assert default_step(scene) <= 0.0042 / 1e6  # the default stays within it


def test_a_fixed_step_beyond_the_spring_stability_limit_is_refused(tmp_path):
    # one bead, k = 1e12 N/m, m = 0.0042 kg: omega = sqrt(k / m) = 1.54e7 /s, and Heun's step of
    # the spring is stable for h omega <= 2, h <= 2 sqrt(m / k) = 1.3e-7 s; h = 1e-5 s ran to the
    # end with exit 0 and 1.5e8 times the kinetic energy (only a residual warning)
    one_bead = BASE[: BASE.index("[[particles]]", BASE.index("[[particles]]") + 1)]
    text = one_bead.replace("k = 5000.0\nc = 0.4\n\n[[plates]]", "k = 1e12\nc = 0.4\n\n[[plates]]")
    scene = read_scene(_file(tmp_path, text))
    limit = 2 * (0.0042 / 1e12) ** 0.5
    with pytest.raises(
        ValueError, match=r"h = 1e-05 s is beyond the explicit stability limit 2 sqrt\(m / k\)"
    ) as err:
        simulate(scene, 0.001, h=1e-5)
    assert f"{limit:.3g} s" in str(err.value) and "laws.plate" in str(err.value)
    assert default_step(scene) <= limit / 2  # the default stays within it
    # a step well within it (h omega = 0.1) keeps the energy through the contact
    near = read_scene(_file(tmp_path, text.replace("position = [0.0101]", "position = [0.0100001]")))
    res = simulate(near, 1.5e-6, h=0.05 * limit)
    assert res.status == 0 and len(res.contacts) == 1 and res.contacts[0].t_off is not None
    assert abs(res.energy_error) < 1e-2


def test_an_overdamped_linear_law_default_step_resolves_the_fast_rate(tmp_path):
    # m = 1e-6 kg, k = 5000, c = 40: damping ratio 283, fast decay rate ~ c / m = 4e7 /s. The
    # default step was the damping bound m / c (one step per fast decay time): the contact
    # stayed stable but the energy balance was off by 25%; now pi / (50 fast), as in rebound
    text = BASE[: BASE.index("[[particles]]", BASE.index("[[particles]]") + 1)]
    text = text.replace("c = 0.4", "c = 40.0").replace("mass = 0.0042", "mass = 1e-6")
    text = text.replace("position = [0.0101]", "position = [0.0100001]")
    scene = read_scene(_file(tmp_path, text))
    m, c, k = 1e-6, 40.0, 5000.0
    gamma = c / (2 * m)
    fast = gamma + (gamma**2 - k / m) ** 0.5
    assert default_step(scene) == pytest.approx(math.pi / (50 * fast), rel=1e-12)
    res = simulate(scene, 5e-6)
    assert res.status == 0 and len(res.contacts) == 1
    assert abs(res.energy_error) < 1e-3  # (0.25 at the old default step)


def test_a_very_stiff_walton_braun_unloading_is_resolved_or_refused(tmp_path):
    # k_unload = 1e300: the unloading lasts ~sqrt(m / k_unload); the default step resolves it
    # (so the estimate refuses the run), a given h beyond 2 sqrt(m / k_unload) is refused
    text = BASE.replace(
        'type = "linear"\nk = 5000.0\nc = 0.4\n\n[[plates]]',
        'type = "walton-braun"\nk = 5000.0\nk_unload = 1e300\n\n[[plates]]',
    )
    scene = read_scene(_file(tmp_path, text))
    with pytest.raises(WorkLimitError, match="work estimate"):
        simulate(scene)
    with pytest.raises(ValueError, match=r"2 sqrt\(m / k_unload\).*laws.plate"):
        simulate(scene, h=1e-5)
