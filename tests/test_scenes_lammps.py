"""fode.scenes.lammps / ``fode export lammps``: the LAMMPS input of a scene, its structure,
the errors for what LAMMPS cannot represent, and (where the lammps wheel is installed) the
column's energy ratio against LAMMPS."""

from __future__ import annotations

import importlib.util
import math
import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fode.cli import main
from fode.contact import Fractional, KuwabaraKono, WaltonBraun
from fode.scenes import Plate, simulate
from fode.scenes.lammps import export_lammps, lammps_steps
from fode.scenes.packing import packing
from fode.scenes.paper import column_scene


def _data_rows(text: str, section: str) -> np.ndarray:
    block = text.split(section, 1)[1].strip().split("\n\n", 1)[0]
    return np.array([[float(v) for v in line.split()] for line in block.splitlines()])


def _commands(text: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.setdefault(word, []).append(rest)
    return out


def test_column_input_has_the_scene_laws_step_and_atoms(tmp_path):
    scene = column_scene(10, "linear")
    inp, data = export_lammps(scene, tmp_path / "col", t_end=5e-3, h=2e-6)
    assert inp == tmp_path / "col.in" and data == tmp_path / "col.data"
    cmd = _commands(inp.read_text())
    assert cmd["units"] == ["si"] and cmd["atom_style"] == ["sphere"] and cmd["read_data"] == ["col.data"]
    assert cmd["boundary"] == ["m f f"]  # 1-D column along x, embedded in 3-D
    assert cmd["timestep"] == ["2e-06"] and cmd["run"] == ["2500"]
    pp, pw = scene.particle_law, scene.plate_law
    k, c = (float(v) for v in cmd["pair_coeff"][0].split()[3:5])
    assert cmd["pair_coeff"][0].split()[2] == "hooke" and (k, c) == (pp.k, pp.c)
    assert "damping velocity" in cmd["pair_coeff"][0]  # F = k z + c zdot, not mass-scaled
    (wall,) = cmd["fix"][1:]
    assert wall.split()[:3] == ["plate0", "all", "wall/gran"] and wall.endswith("xplane 0.0 NULL")
    assert wall.split()[3:5] == ["granular", "hooke"]
    assert [float(v) for v in wall.split()[5:7]] == [pw.k, pw.c]
    assert "gravity" not in " ".join(cmd["fix"])  # the Fig. 7 column has no gravity
    text = data.read_text()
    assert "10 atoms" in text
    atoms, vel = _data_rows(text, "Atoms # sphere"), _data_rows(text, "Velocities")
    assert np.array_equal(atoms[:, 0], np.arange(1, 11)) and np.all(atoms[:, 1] == 1)
    assert np.array_equal(atoms[:, 2], 2 * scene.radii)
    # LAMMPS's mass of a sphere, 4/3 pi r^3 rho, is the bead's mass
    assert np.allclose(4 / 3 * math.pi * scene.radii**3 * atoms[:, 3], scene.masses, rtol=1e-15, atol=0)
    assert np.array_equal(atoms[:, 4], scene.positions[:, 0]) and np.all(atoms[:, 5:] == 0)
    assert np.array_equal(vel[:, 1], scene.velocities[:, 0]) and np.all(vel[:, 2:] == 0)


def test_box_input_has_walls_floor_and_gravity(tmp_path):
    scene = packing(20, dim=3, seed=1)
    inp, _ = export_lammps(scene, tmp_path / "box.in", t_end=0.01)
    cmd = _commands(inp.read_text())
    walls = [f.split() for f in cmd["fix"] if "wall/gran" in f]
    planes = sorted(" ".join(w[-3:]) for w in walls)
    width = repr(scene.meta["width"])
    assert planes == sorted(
        [
            "zplane 0.0 NULL",
            "xplane 0.0 NULL",
            f"xplane NULL {width}",
            "yplane 0.0 NULL",
            f"yplane NULL {width}",
        ]
    )
    (grav,) = [f for f in cmd["fix"] if " gravity " in f]
    assert grav.split()[3:] == ["9.81", "vector", "0.0", "0.0", "-1.0"]
    from fode.scenes.simulate import default_step

    h = default_step(scene)
    assert cmd["timestep"] == [repr(h)] and cmd["run"] == [str(lammps_steps(0.01, h))]
    assert lammps_steps(0.01, 0.001) == 10 and lammps_steps(0.0105, 0.001) == 11


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"particle_law": Fractional(5000.0, 0.4, 0.3)}, ["laws.particle", "fractional", "LAMMPS"]),
        ({"plate_law": WaltonBraun(5000.0, 8000.0)}, ["laws.plate", "walton-braun", "LAMMPS"]),
        ({"plate_law": KuwabaraKono(5000.0, 0.4)}, ["laws.plate", "kuwabara-kono"]),
        ({"release": "force"}, ["release", "force", "LAMMPS"]),
        ({"plates": [Plate([0.0, 0.0], [1.0, 1.0])]}, ["plates[0]", "coordinate axis"]),
    ],
)
def test_what_lammps_cannot_represent_is_an_error_naming_it(tmp_path, change, words):
    base = packing(4, dim=2, seed=0)
    with pytest.raises(ValueError) as err:
        export_lammps(replace(base, **change), tmp_path / "x.in", t_end=0.01)
    assert all(w in str(err.value) for w in words), str(err.value)
    assert not list(tmp_path.iterdir())  # nothing written


def test_error_controlled_scene_needs_h(tmp_path):
    scene = replace(column_scene(3, "linear"), settings={"t_end": 0.001, "rtol": 1e-6})
    with pytest.raises(ValueError, match="error control.*give h"):
        export_lammps(scene, tmp_path / "x.in")
    inp, _ = export_lammps(scene, tmp_path / "x.in", h=1e-6)  # an h drops the scene's rtol
    assert _commands(inp.read_text())["run"] == ["1000"]


def test_fode_export_lammps_command(tmp_path, capsys):
    from fode.scenes.toml_write import write_scene

    path = write_scene(packing(6, dim=2, seed=2), tmp_path / "box.toml")
    assert main(["export", "lammps", str(path), "--out", str(tmp_path / "o"), "--t-end", "0.01"]) == 0
    out = capsys.readouterr().out
    assert f"fode export: wrote {tmp_path / 'o' / 'box.in'}" in out and (tmp_path / "o" / "box.data").exists()
    assert main(["export", "lammps", "fig6_planar", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "fode export: error: laws.particle is the 'fractional' law" in err


def _lammps_binary():
    spec = importlib.util.find_spec("lammps")
    if spec is None or spec.origin is None:
        return None
    lmp = Path(spec.origin).parent / "lmp"
    return lmp if lmp.exists() else None


@pytest.mark.skipif(_lammps_binary() is None, reason="the lammps wheel is not installed (extra 'lammps')")
def test_column_energy_ratio_agrees_with_lammps(tmp_path):
    """The same linear column in LAMMPS (velocity Verlet, contacts inside its steps) and in
    fode (located contact events): kinetic energy ratios within 5e-4 (the issue measured
    1.7e-4 at np = 10), final centre of mass within 1e-4."""
    scene = column_scene(10, "linear")
    inp, _ = export_lammps(scene, tmp_path / "col.in", t_end=5e-3, h=2e-6)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "LD_LIBRARY_PATH": str(Path(sys.prefix) / "lib")}
    out = subprocess.run(
        [str(_lammps_binary()), "-in", inp.name, "-log", "none"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout[-2000:]
    block = re.split(r"Step\s+Time\s+c_ke_trans\s+v_com", out.stdout)[1].split("Loop time")[0]
    rows = np.array([[float(v) for v in line.split()] for line in block.strip().splitlines()])
    res = simulate(scene, 5e-3, h=2e-6, record_every=10**9)
    assert rows[0, 2] == pytest.approx(res.energies["kinetic"][0], rel=1e-14)
    fode_ratio = res.energies["kinetic"][-1] / res.energies["kinetic"][0]
    assert fode_ratio == pytest.approx(rows[-1, 2] / rows[0, 2], rel=5e-4)
    com = float(np.mean(res.x[-1, :, 0]))
    assert com == pytest.approx(rows[-1, 3], rel=1e-4)
