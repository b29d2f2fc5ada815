"""The ``fode rebound`` command: JSON keys, agreement with the analytic reference, sweeps, errors."""
from __future__ import annotations

import json

import pytest

from fode.cli import main
from fode.contact.analytic import fractional_rebound

BASE = ["rebound", "--k", "5000", "--c", "0.4", "--mass", "0.0042", "--velocity", "0.2"]


def test_json_single_fractional(capsys):
    assert main(BASE + ["--law", "fractional", "--alpha", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("restitution", "contact_time", "max_overlap", "released", "analytic"):
        assert key in out
    ref = fractional_rebound(5000.0, 0.4, 0.3, 0.0042, 0.2)
    assert out["released"] is True
    assert out["restitution"] == pytest.approx(ref.restitution, rel=1e-6)
    assert out["contact_time"] == pytest.approx(ref.contact_time, rel=1e-6)
    assert out["analytic"]["restitution"] == pytest.approx(ref.restitution, rel=1e-15)
    assert abs(out["difference"]["restitution"]) < 1e-6 * ref.restitution


def test_text_output_and_loop_plot(capsys, tmp_path):
    png = tmp_path / "loop.png"
    assert main(["rebound", "--law", "walton-braun", "--k", "5000", "--k-unload", "8000", "--mass", "0.0042",
                 "--velocity", "0.2", "--release", "force", "--steps", "1000", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "restitution" in text and "0.79056" in text  # sqrt(5000/8000) = 0.790569...
    assert png.stat().st_size > 1000


def test_sweep_tabulates_and_plots(capsys, tmp_path):
    png = tmp_path / "sweep.png"
    assert main(BASE + ["--law", "fractional", "--sweep", "alpha=0:0.6:4", "--steps", "500",
                        "--plot", str(png), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["alpha"] for r in rows] == pytest.approx([0.0, 0.2, 0.4, 0.6])
    assert [r["released"] for r in rows] == [True, True, True, False]  # critical order ~ 0.4009
    for r in rows[:3]:
        assert r["restitution"] == pytest.approx(r["analytic"]["restitution"], rel=1e-3)
    assert png.stat().st_size > 1000


@pytest.mark.parametrize("argv, word", [
    (["--law", "fractional", "--alpha", "1.5"], "alpha"),
    (["--law", "walton-braun"], "k_unload"),
    (["--law", "fractional", "--alpha", "0.3", "--sweep", "beta=0:1:3"], "sweep"),
])
def test_bad_input_exit_status(argv, word, capsys):
    assert main(BASE + argv) == 2
    assert word in capsys.readouterr().err


def test_unknown_law_and_release_rejected(capsys):
    with pytest.raises(SystemExit):
        main(BASE + ["--law", "hertz"])
    with pytest.raises(SystemExit):
        main(BASE + ["--law", "linear", "--release", "gap"])
    assert main(["rebound", "--law", "linear", "--k", "1", "--c", "1", "--mass", "-1", "--velocity", "1"]) == 2
    assert "mass" in capsys.readouterr().err
