"""Scene summaries: energies against closed forms, the KE ratio only where defined, strict
JSON (no Infinity/NaN) for the 6-bead drop and Fig. 5, warnings, the sweep table."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from fode.cli import main
from fode.contact import LinearSpringDashpot
from fode.scenes.model import Particle, Plate, Scene
from fode.scenes.simulate import simulate
from fode.scenes.summary import ENERGY_RESIDUAL_WARN, json_safe, scene_summary, summary_warnings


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
    scene = SimpleNamespace(label=lambda i: "b1", plates=[SimpleNamespace(name="floor")])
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
    assert all(r["kinetic_ratio"] is None and r["dissipated"] > 0 for r in data["rows"])
