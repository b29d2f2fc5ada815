"""simulate(scene, t_end, rtol=): error-controlled scene stepping."""

import pytest

from fode.scenes.paper import column_scene, column_time
from fode.scenes.simulate import default_step, simulate


def test_rtol_reaches_the_fine_fixed_step_energy_ratio():
    scene = column_scene(2, "fractional", alpha=0.2)
    t_end = column_time(2)
    fine = simulate(scene, t_end, h=default_step(scene, 400))
    res = simulate(scene, t_end, rtol=1e-5)
    assert res.status == 0 and len(res.contacts) == len(fine.contacts)
    assert abs(res.energy_ratio - fine.energy_ratio) < 1e-4


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(rtol=-1.0), "rtol"),
        (dict(rtol=2.0), "rtol"),
        (dict(atol=1e-9), "rtol"),
        (dict(rtol=1e-5, atol=-1.0), "atol"),
    ],
)
def test_bad_tolerances_name_the_parameter(kw, name):
    with pytest.raises(ValueError, match=name):
        simulate(column_scene(2, "fractional", alpha=0.2), 1e-3, **kw)


def test_fode_run_rtol_flags(capsys):
    from pathlib import Path

    from fode.cli import main

    f = str(Path(__file__).resolve().parents[1] / "fode/scenes/data/fig7_column.toml")
    assert main(["run", f, "--t-end", "2e-4", "--rtol", "1e-4"]) == 0
    capsys.readouterr()
    assert main(["run", f, "--t-end", "2e-4", "--rtol", "1e-4", "--h", "1e-6"]) == 2
    err = capsys.readouterr().err
    assert "--h" in err and "--rtol" in err
    assert main(["run", f, "--t-end", "2e-4", "--rtol", "3"]) == 2
    assert "--rtol" in capsys.readouterr().err


def test_toml_simulation_rtol_key(tmp_path, capsys):
    from pathlib import Path

    from fode.scenes.toml_io import load_scene_file

    src = Path(__file__).resolve().parents[1] / "fode/scenes/data/fig7_column.toml"
    text = src.read_text().replace("[simulation]", "[simulation]\nrtol = 1e-4", 1)
    p = tmp_path / "col.toml"
    p.write_text(text)
    _, sim = load_scene_file(p)
    assert sim["rtol"] == 1e-4
