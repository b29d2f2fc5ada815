"""Scene summaries: energies against closed forms, the KE ratio only where defined, strict
JSON (no Infinity/NaN) for the 6-bead drop and Fig. 5, warnings, the sweep table; one summary
for Python (``SceneResult.summary()``), ``fode run`` and ``fode run --json``; the work of
fractional contacts named for what it holds."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fode.cli import main
from fode.contact import Fractional, LinearSpringDashpot
from fode.contact.analytic import fractional_rebound
from fode.scenes.model import Particle, Plate, Scene
from fode.scenes.simulate import simulate
from fode.scenes.summary import (
    ENERGY_RESIDUAL_WARN,
    NO_KINETIC_RATIO,
    json_safe,
    scene_summary,
    summary_warnings,
)
from fode.scenes.toml_io import read_scene

SIX_BEADS = Path(__file__).resolve().parents[1] / "fode" / "scenes" / "data" / "six_beads.toml"

COLUMN_20 = """\
name = "column of 20 fractional beads"
[simulation]
t_end = 0.0015
h = 2e-6
[laws.particle]
type = "fractional"
e = 0.949
contact_time = 1e-4
mass = 7.07e-6
alpha = 0.3
[laws.plate]
type = "fractional"
e = 0.949
contact_time = 1e-4
mass = 1.414e-5
alpha = 0.3
[[plates]]
name = "plate"
point = [0.0]
normal = [1.0]
[[columns]]
n = 20
radius = 1.5e-3
mass = 1.414e-5
velocity = -0.5
"""


def strict_loads(text: str):
    def reject(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=reject)


def test_strict_parser_rejects_infinity():
    with pytest.raises(ValueError):
        strict_loads('{"a": Infinity}')
    with pytest.raises(ValueError):
        strict_loads("[NaN]")


def test_free_fall_energies_against_closed_form():
    g, m, t = 9.81, 0.003, 0.05
    scene = Scene([Particle([0.5], [0.0], 0.01, m)], LinearSpringDashpot(5000.0, 0.4), gravity=[-g])
    s = scene_summary(simulate(scene, t, h=1e-3))
    assert s["kinetic_start"] == 0.0
    assert s["kinetic_end"] == pytest.approx(0.5 * m * (g * t) ** 2, rel=1e-10)
    assert s["gravity_start"] == pytest.approx(m * g * 0.5, rel=1e-12)  # -m g.x with g = -9.81
    assert s["mechanical_end"] == pytest.approx(s["mechanical_start"], rel=1e-10)
    assert abs(s["dissipated"]) < 1e-15 and s["residual_relative"] < 1e-8
    assert s["kinetic_ratio"] is None and "zero" in s["kinetic_ratio_reason"]


def test_kinetic_ratio_where_defined():
    scene = Scene([Particle([0.0], [0.3], 0.01, 0.002)], LinearSpringDashpot(5000.0, 0.4))
    s = scene_summary(simulate(scene, 0.01))
    assert s["kinetic_ratio"] == pytest.approx(1.0, rel=1e-12) and s["kinetic_ratio_reason"] is None


def test_bead_on_plate_dissipation_matches_the_lost_mechanical_energy():
    # one linear rebound, no gravity: dissipated = m v0^2 (1 - e^2) / 2 with e = exp(-gamma pi/w)
    m, v0, k, c = 0.0042, 0.2, 5000.0, 0.4
    scene = Scene(
        [Particle([0.011], [-v0], 0.01, m)],
        LinearSpringDashpot(k, c),
        plates=[Plate([0.0], [1.0])],
        plate_law=LinearSpringDashpot(k, c),
    )
    res = simulate(scene, 0.01, h=7e-6)  # 400 steps per contact
    s = scene_summary(res)
    gam, w = c / (2 * m), math.sqrt(k / m - (c / (2 * m)) ** 2)
    e = math.exp(-gam * math.pi / w)
    assert s["dissipated"] == pytest.approx(0.5 * m * v0**2 * (1 - e * e), rel=1e-4)
    assert s["kinetic_ratio"] == pytest.approx(e * e, rel=1e-4)
    assert s["residual_relative"] < 1e-4 and not summary_warnings(res)


def test_coarse_step_warns_about_the_residual():
    m, k, c = 0.0042, 5000.0, 0.4
    scene = Scene(
        [Particle([0.011], [-0.2], 0.01, m)],
        LinearSpringDashpot(k, c),
        plates=[Plate([0.0], [1.0])],
        plate_law=LinearSpringDashpot(k, c),
    )
    res = simulate(scene, 0.02, h=1.5e-3)  # about 2 steps per contact
    s = scene_summary(res)
    assert s["residual_relative"] > ENERGY_RESIDUAL_WARN
    assert any("energy-balance residual" in w and "--h" in w for w in s["warnings"])


def test_negative_dissipation_warns():
    e = {k: np.zeros(2) for k in ("kinetic", "gravity", "elastic", "work", "dissipated")}
    e["kinetic"] = np.array([1.0, 1.0])
    contact = SimpleNamespace(i=0, j=0, plate=True, dissipated=-1e-3)
    scene = SimpleNamespace(label=lambda i, plate=False: "floor" if plate else "b1")
    res = SimpleNamespace(energies=e, contacts=[contact], warnings=[], h=1e-3, scene=scene)
    warns = summary_warnings(res)
    assert any("b1-floor" in w and "< 0" in w for w in warns)


def test_json_safe_replaces_non_finite_with_null_and_says_where():
    out = json_safe({"a": math.inf, "b": [1.0, np.float64(math.nan)], "c": np.arange(2)})
    text = json.dumps(out, allow_nan=False)
    data = strict_loads(text)
    assert data["a"] is None and data["b"] == [1.0, None] and data["c"] == [0, 1]
    assert len(data["non_finite"]) == 2 and "a" in data["non_finite"][0]


@pytest.mark.parametrize("scene, t_end", [("six_beads", "0.07"), ("fig5_switching", "0.03")])
def test_run_json_is_strict_and_has_the_summary(scene, t_end, capsys):
    assert main(["run", scene, "--t-end", t_end, "--json", "--no-progress"]) == 0
    data = strict_loads(capsys.readouterr().out)
    assert "non_finite" not in data  # every value was finite or a deliberate null
    s = data["summary"]
    for key in (
        "mechanical_start",
        "mechanical_end",
        "dissipated",
        "residual_relative",
        "kinetic_ratio",
        "kinetic_ratio_reason",
    ):
        assert key in s
    if scene == "six_beads":
        # at rest at t = 0: E_mech(0) = sum m g y_i from the file's positions
        ys = [0.03, 0.03, 0.03, 0.058, 0.058, 0.062]
        assert s["mechanical_start"] == pytest.approx(0.0042 * 9.81 * sum(ys), rel=1e-12)
        assert s["kinetic_ratio"] is None and s["kinetic_ratio_reason"]
        assert {c["body_j"] for c in data["contacts"]} == {"floor"}
    else:
        k0 = 0.5 * 0.0042 * (0.3**2 + 1.2**2)
        assert s["kinetic_start"] == pytest.approx(k0, rel=1e-12)
        assert s["kinetic_ratio"] == pytest.approx(s["kinetic_end"] / k0, rel=1e-12)


def test_sweep_table_has_meaningful_columns(tmp_path, capsys):
    assert (
        main(
            [
                "run",
                "six_beads",
                "--t-end",
                "0.066",
                "--sweep",
                "alpha=0.1,0.5",
                "--workers",
                "1",
                "--out",
                str(tmp_path),
                "--no-progress",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    head = text.splitlines()[0]
    for col in ("E_mech(0) [J]", "E_mech(end) [J]", "dissipated [J]", "KE ratio", "residual"):
        assert col in head
    assert "inf" not in text and "KE ratio -: the initial kinetic energy is zero" in text
    data = strict_loads((tmp_path / "six_beads_sweep.json").read_text())
    assert [r["alpha"] for r in data["rows"]] == [0.1, 0.5]
    # t = 0.066 s: the three floor contacts (onset 0.0639 s) are still active, so their work
    # is fractional-memory work, none of it yet called dissipated
    assert all(r["kinetic_ratio"] is None and r["work_active_fractional"] > 0 for r in data["rows"])
    assert all(r["dissipated"] == 0.0 and r["n_active_fractional_at_end"] == 3 for r in data["rows"])
    assert "frac. work [J]" in head


def _without_wall_time(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "wall_time_s"}


@pytest.mark.parametrize("which", ["six_beads", "column_20"])
def test_python_and_fode_run_give_the_same_summary(which, tmp_path, capsys):
    if which == "six_beads":
        path, t_end, h = SIX_BEADS, 0.07, 5e-5
    else:
        path, t_end, h = tmp_path / "column20.toml", 0.0015, 2e-6
        path.write_text(COLUMN_20)
    res = simulate(read_scene(path), t_end, h=h)
    py = res.summary()
    args = ["run", str(path), "--t-end", str(t_end), "--h", str(h), "--no-progress"]
    assert main([*args, "--json"]) == 0
    data = strict_loads(capsys.readouterr().out)
    assert _without_wall_time(data["summary"]) == _without_wall_time(json_safe(py))
    assert [c["pair"] for c in data["contacts"]] == [c["pair"] for c in res.contact_rows()]
    assert main(args) == 0
    text = capsys.readouterr().out
    for c in res.contact_rows():
        assert c["pair"] in text
    if which == "six_beads":  # at rest at t = 0
        assert py["kinetic_ratio"] is None and res.energy_ratio is None
        assert py["kinetic_ratio_reason"] == data["summary"]["kinetic_ratio_reason"] == NO_KINETIC_RATIO
        assert f"kinetic-energy ratio: none; {NO_KINETIC_RATIO}" in text
        assert {c["pair"] for c in data["contacts"]} == {"b1-floor", "b2-floor", "b3-floor"}
    else:
        k0 = 20 * 0.5 * 1.414e-5 * 0.5**2
        assert py["kinetic_start"] == pytest.approx(k0, rel=1e-12)
        assert py["kinetic_ratio"] == pytest.approx(py["kinetic_end"] / k0, rel=1e-12)
        assert "column0-plate" in {c["pair"] for c in data["contacts"]}
        assert f"{py['kinetic_ratio']:.6g}" in text
    assert "inf" not in text and "Infinity" not in json.dumps(data)


def test_fractional_work_during_a_contact_is_not_called_dissipated():
    # one fractional bead on a plate, no gravity. During the contact the law's work is the
    # kinetic energy lost (dissipated + stored in the memory, not separable): the summary
    # calls none of it dissipated. After the release all of it is dissipated, and equals
    # m v0^2 (1 - e^2) / 2 with e from the Mittag-Leffler solution (mpmath).
    k, c, alpha, m, v0 = 5000.0, 0.4, 0.3, 0.0042, 0.2
    law = Fractional(k, c, alpha)
    scene = Scene([Particle([0.01], [-v0], 0.01, m)], law, plates=[Plate([0.0], [1.0])], plate_law=law)
    ref = fractional_rebound(k, c, alpha, m, v0)
    h = ref.contact_time / 400
    mid = simulate(scene, 0.5 * ref.contact_time, h=h).summary()
    assert mid["dissipated"] == 0.0 and mid["n_active_fractional_at_end"] == 1
    lost = mid["kinetic_start"] - mid["kinetic_end"]
    assert mid["work_active_fractional"] == pytest.approx(lost, rel=1e-6)
    assert mid["absorbed"] == mid["dissipated"] + mid["work_active_fractional"]
    assert any("stored in the fractional memory" in n for n in mid["notes"])
    end = simulate(scene, 1.2 * ref.contact_time, h=h).summary()
    assert end["work_active_fractional"] == 0.0 and end["n_active_fractional_at_end"] == 0
    assert end["dissipated"] == pytest.approx(0.5 * m * v0**2 * (1 - ref.restitution**2), rel=1e-3)


def test_one_d_output_without_gravity_has_no_gravity_row(capsys, tmp_path):
    path = tmp_path / "column20.toml"
    path.write_text(COLUMN_20.replace("t_end = 0.0015", "t_end = 0.0002"))
    assert main(["run", str(path), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "gravity potential" not in text and " -0 " not in text
    assert "work of the 20 fractional contact(s) still active" in text


def test_bodies_and_contacts_have_one_naming():
    from fode.scenes.summary import body_label, contact_label

    law = LinearSpringDashpot(5000.0, 0.4)
    plates = [Plate([0.0], [1.0], name="floor"), Plate([0.1], [-1.0])]
    scene = Scene(
        [Particle([0.05], [0.0], 0.01, 0.0042, name="bead"), Particle([0.08], [0.0], 0.01, 0.0042)],
        law,
        plates=plates,
        plate_law=law,
    )
    assert [scene.label(0), scene.label(1), scene.label(0, plate=True), scene.label(1, plate=True)] == [
        "bead",
        "particles[1]",
        "floor",
        "plates[1]",
    ]
    assert body_label(scene, 1, plate=True) == "plates[1]"
    assert contact_label(scene, SimpleNamespace(i=0, j=0, plate=True)) == "bead-floor"
    assert contact_label(scene, SimpleNamespace(i=0, j=1, plate=False)) == "bead-particles[1]"
    with pytest.raises(ValueError, match="bead overlaps floor at t = 0"):
        Scene([Particle([0.005], [0.0], 0.01, 0.0042, name="bead")], law, plates=plates[:1], plate_law=law)
