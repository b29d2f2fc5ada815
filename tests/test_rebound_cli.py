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
    assert (
        main(
            [
                "rebound",
                "--law",
                "walton-braun",
                "--k",
                "5000",
                "--k-unload",
                "8000",
                "--mass",
                "0.0042",
                "--velocity",
                "0.2",
                "--release",
                "force",
                "--steps",
                "1000",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "restitution" in text and "0.79056" in text  # sqrt(5000/8000) = 0.790569...
    assert png.stat().st_size > 1000


def test_sweep_tabulates_and_plots(capsys, tmp_path):
    png = tmp_path / "sweep.png"
    assert (
        main(
            BASE
            + [
                "--law",
                "fractional",
                "--sweep",
                "alpha=0:0.6:4",
                "--steps",
                "500",
                "--plot",
                str(png),
                "--json",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert [r["alpha"] for r in rows] == pytest.approx([0.0, 0.2, 0.4, 0.6])
    assert [r["released"] for r in rows] == [True, True, True, False]  # critical order ~ 0.4009
    for r in rows[:3]:
        assert r["restitution"] == pytest.approx(r["analytic"]["restitution"], rel=1e-3)
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(
    "argv, word",
    [
        (["--law", "fractional", "--alpha", "1.5"], "alpha"),
        (["--law", "walton-braun"], "k_unload"),
        (["--law", "fractional", "--alpha", "0.3", "--sweep", "beta=0:1:3"], "sweep"),
    ],
)
def test_bad_input_exit_status(argv, word, capsys):
    assert main(BASE + argv) == 2
    assert word in capsys.readouterr().err


def test_unknown_law_and_release_rejected(capsys):
    with pytest.raises(SystemExit):
        main(BASE + ["--law", "hertz"])
    with pytest.raises(SystemExit):
        main(BASE + ["--law", "linear", "--release", "gap"])
    assert (
        main(["rebound", "--law", "linear", "--k", "1", "--c", "1", "--mass", "-1", "--velocity", "1"]) == 2
    )
    assert "mass" in capsys.readouterr().err


# ---------------------------------------------------------------- messages, no-release reasons
def test_missing_law_parameter_names_the_flag(capsys):
    assert (
        main(BASE[:3] + ["--mass", "0.0042", "--velocity", "0.2", "--law", "fractional", "--alpha", "0.3"])
        == 2
    )
    assert "--c" in capsys.readouterr().err
    assert main(BASE + ["--law", "walton-braun"]) == 2
    assert "--k-unload" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--law", "linear", "--alpha", "0.3"], "--alpha"),
        (["--law", "fractional", "--alpha", "0.3", "--k-unload", "8000"], "--k-unload"),
        (["--law", "linear", "--sweep", "alpha=0:0.5:3"], "--sweep alpha"),
    ],
)
def test_ignored_options_are_errors(argv, flag, capsys):
    assert main(BASE + argv) == 2
    err = capsys.readouterr().err
    assert flag in err and "not used" in err


def test_titles_and_axis_units():
    from fode.commands.rebound import UNITS, law_title

    title = law_title(
        "fractional",
        {"k": 5000.0, "c": 0.4, "alpha": 0.3, "mass": 0.0042, "velocity": 0.2, "gravity": 9.81},
        "overlap",
    )
    for part in ("alpha = 0.3", "k = 5000 N/m", "c = 0.4 kg/s", "g = 9.81 m/s^2"):
        assert part in title
    assert "[m/s^2]" in UNITS["gravity"] and "[-]" in UNITS["alpha"]


def test_help_of_rebound_shows_the_explanation():
    import pydoc

    import fode.contact

    text = pydoc.render_doc(fode.contact.rebound)
    assert "multi-order Caputo system" in text and "No release" in text
    assert "DESIGN" not in text


def test_critical_order_unloaded_matches_the_mpmath_analysis():
    from fode.contact import Fractional
    from fode.contact.analytic import critical_alpha
    from fode.contact.rebound import critical_order

    # fast Mittag-Leffler + bisection on the order against the mpmath series + brentq
    assert critical_order(Fractional(5000.0, 0.4, 0.5), 0.0042, 0.2) == pytest.approx(
        critical_alpha(), abs=2e-6
    )


def test_cohesive_contact_stops_early_and_says_why(capsys):
    assert main(BASE + ["--law", "fractional", "--alpha", "0.45", "--steps", "500", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["released"] is False and out["trapped"] is True
    assert "above the critical order 0.40" in out["reason"]
    assert out["critical_order"] == pytest.approx(0.4009, abs=1e-4)


@pytest.mark.parametrize(
    "law, gravity, v0",
    [
        ("fractional", 9.81, 0.2),  # trough with a positive overlap
        ("linear", 9.81, 0.02),  # overdamped under load: the energy criterion
    ],
)
def test_early_stop_agrees_with_the_full_run(law, gravity, v0):
    from fode.contact import Fractional, LinearSpringDashpot
    from fode.contact.rebound import contact_time_scale, rebound

    c = Fractional(5000.0, 0.4, 0.6) if law == "fractional" else LinearSpringDashpot(5000.0, 40.0)
    h = contact_time_scale(c, 0.0042, v0) / 600
    short = rebound(c, 0.0042, v0, gravity=gravity, h=h)
    full = rebound(c, 0.0042, v0, gravity=gravity, h=h, stop_when_trapped=False)
    assert short.trapped and not short.released and not full.released
    assert short.nsteps < full.nsteps / 2
    after = full.t >= short.t[-1]
    assert float(full.overlap[after].min()) > 0  # it indeed never came back to zero
    if law == "fractional":  # the stop is at the overlap's minimum over the whole run after it
        assert float(full.overlap[after].min()) >= short.overlap[-1] * (1 - 1e-3)
    if law == "fractional":
        assert "above the critical order" in short.reason


# ---------------------------------------------------------------- trapped contacts, energy names
def test_sweep_shows_trapped_contacts_as_trapped(capsys):
    # no load: above the critical order 0.4009 the contact never releases, so it has no e
    assert main(BASE + ["--law", "fractional", "--sweep", "alpha=0.3:0.6:2", "--steps", "300"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    released = next(r for r in rows if r and r[0] == "0.3")
    trapped = next(r for r in rows if r and r[0] == "0.6")
    assert float(released[1]) == pytest.approx(
        fractional_rebound(5000.0, 0.4, 0.3, 0.0042, 0.2).restitution, rel=1e-3
    )
    assert trapped[1:5] == ["none", "(trapped)", "none", "(trapped)"] and trapped[-1] == "False"
    assert any(r[:2] == ["critical", "order"] and r[2] == "0.400885:" for r in rows)


def test_sweep_json_has_no_restitution_for_a_trapped_contact(capsys):
    assert main(BASE + ["--law", "fractional", "--sweep", "alpha=0.3:0.6:2", "--steps", "300", "--json"]) == 0
    low, high = json.loads(capsys.readouterr().out)
    assert low["restitution"] > 0 and low["restitution_reason"] is None
    assert high["restitution"] is None and high["restitution_reason"] == "none (trapped)"
    assert high["analytic"]["restitution"] is None and high["energy_dissipated"] is None
    assert high["contact_work"] > 0


def test_sweep_plot_marks_trapped_points_and_the_critical_order():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from fode.contact.rebound_plot import TRAPPED_STYLE, draw_critical_order, draw_sweep

    fig, (a1, a2) = plt.subplots(1, 2)
    x, e, tc = [0.2, 0.4, 0.5, 0.6], [0.59, 0.02, None, None], [4e-3, 8e-3, None, None]
    released = [True, True, False, False]
    draw_sweep(a1, a2, x, e, tc, released, label="exact", exact=True)
    draw_sweep(a1, a2, x, e, tc, released, label="fode")
    draw_critical_order((a1, a2), 0.4009)
    curve, points, trapped = a1.get_lines()[:3]
    assert np.isnan(curve.get_ydata()[2:]).all()  # the curve stops where the contact is trapped
    assert list(points.get_xdata()) == [0.2, 0.4]
    assert trapped.get_marker() == TRAPPED_STYLE["marker"] and trapped.get_linestyle() == "None"
    assert list(trapped.get_xdata()) == [0.5, 0.6] and "never releases" in trapped.get_label()
    assert any(list(ln.get_xdata()) == [0.4009, 0.4009] for ln in a2.get_lines())
    plt.close(fig)


def test_single_run_names_the_energy_for_what_it_is(capsys):
    assert main(BASE + ["--law", "fractional", "--alpha", "0.3", "--steps", "2000"]) == 0
    text = capsys.readouterr().out
    row = next(line.split() for line in text.splitlines() if line.startswith("dissipated (J)"))
    e = fractional_rebound(5000.0, 0.4, 0.3, 0.0042, 0.2).restitution
    lost = 0.5 * 0.0042 * 0.2**2 * (1 - e * e)  # the kinetic energy the rebound lost
    assert float(row[2]) == pytest.approx(lost, rel=1e-5) and float(row[3]) == pytest.approx(lost, rel=1e-12)
    assert "(work of the contact force)" not in text
    assert main(BASE + ["--law", "fractional", "--alpha", "0.6", "--steps", "300"]) == 0
    text = capsys.readouterr().out
    assert "work (J)" in text and "dissipated + stored in the fractional memory" in text
    assert "dissipated (J)" not in text


LINEAR = ["rebound", "--law", "linear", "--k", "5000", "--c", "0.4", "--mass", "0.0042", "--velocity", "0.2"]


@pytest.mark.parametrize(
    "extra, word",
    [
        # found by benchmarks/fuzz_cli.py (seed 20); each was a traceback or a silent run
        (["--steps", "200", "--mass", "0"], "mass"),  # ZeroDivisionError in the time scale
        (["--steps", "200", "--mass", "inf"], "mass"),
        (["--steps", "200", "--mass", "-1"], "mass"),  # 'math domain error'
        (["--c", "1e300"], "damping ratio"),  # ZeroDivisionError: k / c underflows
        (["--mass", "1e-300"], "damping ratio"),
        (["--velocity", "1e300"], "velocity"),  # RuntimeError traceback: fun(t0, y0) not finite
        (["--sweep", ""], "--sweep"),  # was a single run
        (["--gravity", "1e300"], "--gravity"),  # the message named only h and t_span
        (["--plot", "loop.txt"], ".png"),
    ],
)
def test_bad_values_are_named_errors(extra, word, capsys):
    argv = list(LINEAR)
    for flag, value in zip(extra[::2], extra[1::2], strict=True):
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert word in err and "Traceback" not in err, err
