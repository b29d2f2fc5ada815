"""`fode run`: shipped scenes by name, --keys, scope in --help, body names, TOML messages,
trajectories CSV, progress in simulated time, the interrupted run (SIGINT)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fode.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_list_and_run_by_name(capsys):
    assert main(["run", "--list"]) == 0
    text = capsys.readouterr().out
    assert "six_beads" in text and "fig6_planar" in text and "Paper Fig. 6" in text
    assert main(["run", "fig6_planar", "--t-end", "0.005", "--no-progress"]) == 0
    assert "fig6 four discs" in capsys.readouterr().out
    assert main(["run", "no_such_scene"]) == 2
    assert "fode run --list" in capsys.readouterr().err


def test_keys_document_every_simulation_key(capsys):
    assert main(["run", "--keys"]) == 0
    text = capsys.readouterr().out
    from fode.scenes.toml_io import _COLUMN, _PARTICLE, _PLATE, _SIM, _TOP

    for key in _SIM | _TOP | _PARTICLE | _PLATE | _COLUMN:
        assert f"{key} =" in text or f"[{key}" in text or f"[[{key}" in text, key


def test_help_states_the_scope_and_points_to_the_keys(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    assert "no friction" in text and "no rotation" in text and "fode run --keys" in text
    assert "[[particles]]" in text  # the minimal example


def test_contact_table_uses_the_toml_names(capsys):
    assert main(["run", "six_beads", "--t-end", "0.07", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "b1-floor" in text and "plate0" not in text and "(floor, left wall, right wall)" in text


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


LAWS = '[laws.particle]\ntype = "linear"\nk = 1.0\nc = 0.1\n'


def test_columns_in_a_2d_scene_say_columns_are_1d(tmp_path, capsys):
    path = _write(
        tmp_path,
        "gravity = [0.0, -9.81]\n" + LAWS + '[laws.plate]\ntype = "linear"\n'
        "k = 1.0\nc = 0.1\n[[plates]]\npoint = [0.0, 0.0]\nnormal = [0.0, 1.0]\n"
        "[[columns]]\nn = 3\nradius = 0.01\nmass = 0.001\nvelocity = -0.1\n",
    )
    assert main(["run", path, "--t-end", "1"]) == 2
    err = capsys.readouterr().err
    assert "columns[0]" in err and "1-D" in err and "2-D" in err and "[[particles]]" in err


def test_three_component_position_is_a_position_error(tmp_path, capsys):
    part = "[[particles]]\nposition = {}\nvelocity = [0.0, 0.0]\nradius = 0.01\nmass = 0.001\n"
    path = _write(
        tmp_path,
        "gravity = [0.0, -9.81]\n" + LAWS + part.format("[0.0, 0.1, 0.0]") + part.format("[0.1, 0.1]"),
    )
    assert main(["run", path, "--t-end", "1"]) == 2
    err = capsys.readouterr().err
    assert "particles[0].position must have 2 component" in err and "velocity" not in err


def test_bad_step_names_the_flag(capsys):
    assert main(["run", "fig5_switching", "--h", "-1"]) == 2
    assert "--h" in capsys.readouterr().err


def test_ignored_plot_with_sweep_is_an_error(capsys):
    assert main(["run", "six_beads", "--sweep", "alpha=0.1", "--plot", "x.png"]) == 2
    assert "--plot is not used with --sweep" in capsys.readouterr().err


def test_out_writes_decimated_trajectories(tmp_path, capsys):
    scene = (ROOT / "fode/scenes/data/fig5_switching.toml").read_text()
    rows = {}
    for every in (1, 10):
        path = tmp_path / f"f{every}.toml"
        path.write_text(scene.replace("t_end = 0.12", f"t_end = 0.02\nrecord_every = {every}"))
        out = tmp_path / f"out{every}"
        assert main(["run", str(path), "--out", str(out), "--no-progress", "--json"]) == 0
        data = json.loads(capsys.readouterr().out)
        with (out / f"f{every}_trajectories.csv").open() as fh:
            table = list(csv.reader(fh))
        assert table[0] == ["t", "x[bead1]", "vx[bead1]", "x[bead2]", "vx[bead2]", "x[bead3]", "vx[bead3]"]
        assert float(table[-1][0]) == pytest.approx(0.02)
        assert [float(v) for v in table[-1][1::2]] == pytest.approx(
            [p[0] for p in data["final_positions"]], rel=1e-15
        )
        assert (out / f"f{every}_contacts.csv").exists() and (out / f"f{every}.json").exists()
        rows[every] = len(table) - 1
    assert rows[10] < rows[1] / 5  # about one row in 10 is kept (and the last)


def test_progress_bar_counts_simulated_time_in_readable_units(capsys):
    from fode.commands.run_scene import _progress
    from fode.scenes.plot import format_time
    from fode.scenes.toml_io import load_scene_file

    assert format_time(0.0123, 0.25) == "12.30 ms" and format_time(2.5) == "2.500 s"
    scene, _ = load_scene_file(ROOT / "fode/scenes/data/fig5_switching.toml")
    from fode.scenes.simulate import simulate

    tracker = {"t": None}
    with _progress(True, tracker):
        simulate(scene, 0.01, progress=True)
    err = capsys.readouterr().err
    # the engine's bar counts simulated time in a unit chosen from t_end (here ms)
    assert "t = " in err and "/ 10 ms" in err, err[-300:]
    assert tracker["t"] == pytest.approx(0.01)


def test_plot_of_the_six_bead_scene(tmp_path, capsys):
    png = tmp_path / "six.png"
    assert main(["run", "six_beads", "--t-end", "0.07", "--plot", str(png), "--no-progress"]) == 0
    assert png.stat().st_size > 20000


def test_interrupted_run_keeps_a_marked_partial_output(tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fode.cli",
            "run",
            "six_beads",
            "--t-end",
            "20",
            "--yes",  # a long run (beyond the work limit), interrupted below
            "--out",
            str(out),
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    try:
        line = proc.stderr.readline()  # printed just before the simulation starts
        assert "simulating" in line
        time.sleep(1.5)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr.lower()
    data = json.loads((out / "six_beads.json").read_text())
    assert data["summary"]["interrupted"] is True
    assert "interrupted" in stdout.lower()


@pytest.mark.parametrize("source", ["readme", "help"])
def test_minimal_examples_run(source, tmp_path, capsys):
    import re

    from fode.commands.run_scene import SCOPE

    if source == "readme":
        text = re.findall(r"```toml\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)[0]
    else:
        block = SCOPE.split("one bead dropped on a plate):\n\n")[1].split("\n\n")[0]
        text = "\n".join(line[4:] for line in block.splitlines())
    path = tmp_path / "one.toml"
    path.write_text(text)
    assert main(["run", str(path), "--t-end", "0.08", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "one bead" in out and "dissipated by the contacts" in out


@pytest.mark.parametrize(
    "argv, word",
    [
        # found by benchmarks/fuzz_cli.py (seed 20): each was accepted and ignored
        (["--sweep", ""], "--sweep"),
        (["--scheduler", "tcp://127.0.0.1:1"], "--sweep"),
        (["--workers", "2"], "--sweep"),
        (["--plot", "x.txt"], ".png"),  # was a PNG written under a .txt name
    ],
)
def test_flags_that_would_be_ignored_are_errors(argv, word, capsys):
    assert main(["run", "six_beads", "--t-end", "0.001", *argv]) == 2
    assert word in capsys.readouterr().err
