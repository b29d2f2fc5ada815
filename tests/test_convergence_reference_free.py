"""Reference-free convergence studies (successive, Richardson, finer run), the untimed warm-up,
and ``fode convergence FILE.py:FUNCTION`` on a user's problem file."""

from __future__ import annotations

import csv
import importlib
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import erfcx

import fode
from fode.cli import main
from fode.studies.convergence import ConvergenceStudy, ConvergenceTable, convergence
from fode.verification.exact import relaxation as relaxation_problem

T = 1.0
conv_module = importlib.import_module("fode.studies.convergence")  # the module, not the function


def synthetic_solver(p=(1.5, 3.0), C=(1.0, 1.0)):
    """A stand-in whose error is known exactly: y_N(t) = sin(20 t) + C_i h^p_i (1 + t) per component.

    sin(20 t) makes a comparison of misaligned grid points O(1) wrong."""
    calls = []

    def solver(fun, t_span, y0, alpha, *, n_steps, method, **_):
        calls.append(n_steps)
        t0, t1 = t_span
        h = (t1 - t0) / n_steps
        t = t0 + h * np.arange(n_steps + 1)
        y = np.stack([np.sin(20 * t) + c * h**q * (1 + t) for q, c in zip(p, C, strict=False)])
        return SimpleNamespace(t=t, y=y, status=0, message="done")

    solver.calls = calls
    return solver


def _fun(t, y):
    return -y


# ---------------------------------------------------------------- the arithmetic, exactly


def test_successive_differences_give_the_exact_order_of_a_known_error():
    solver = synthetic_solver()
    steps = (8, 16, 32, 64)
    for norm in ("final", "max"):
        tab = convergence(
            _fun,
            (0.0, T),
            [1.0, 1.0],
            0.5,
            method="x",
            n_steps=steps,
            norm=norm,
            reference="successive",
            solver=solver,
        )
        # component 0 (order 1.5) dominates the max over components
        np.testing.assert_allclose(tab.eoc, 1.5, rtol=0, atol=1e-9)
        h = T / np.array(steps[:-1])
        np.testing.assert_allclose(tab.errors, h**1.5 * (1 - 2**-1.5) * (1 + T), rtol=1e-9)
        assert tab.against == ["N=16", "N=32", "N=64"] and list(tab.n_steps) == [8, 16, 32]
        only1 = convergence(
            _fun,
            (0.0, T),
            [1.0, 1.0],
            0.5,
            method="x",
            n_steps=steps,
            norm=norm,
            reference="successive",
            component=1,
            solver=solver,
        )
        np.testing.assert_allclose(only1.eoc, 3.0, rtol=0, atol=1e-9)


def test_richardson_and_finer_reference_recover_a_known_error():
    solver = synthetic_solver(p=(2.0,), C=(0.3,))
    steps = (8, 16, 32, 64)
    h = T / np.array(steps)
    study = convergence(
        _fun,
        (0.0, T),
        [1.0],
        0.5,
        method="x",
        n_steps=steps,
        norm="max",
        reference=["richardson", "finest"],
        reference_n_steps=512,
        solver=solver,
    )
    rich, fine = study.table("x", "richardson"), study.table("x", "finest")
    # a pure h^2 error: the extrapolation is the exact solution, errors are exactly 0.3 h^2 (1 + T)
    np.testing.assert_allclose(rich.errors, 0.3 * h[:-1] ** 2 * (1 + T), rtol=1e-9)
    assert "p = 2.000 estimated" in rich.to_markdown()
    np.testing.assert_allclose(fine.errors, 0.3 * (h**2 - (T / 512) ** 2) * (1 + T), rtol=1e-9)
    assert "N = 512" in fine.to_markdown() and fine.against[0] == "N=512"


# ---------------------------------------------------------------- against an exact solution


@pytest.mark.parametrize("method, theory", [("pi-rect", 1.0), ("pece", 1.5), ("flmm-trap", 2.0)])
def test_reference_free_eoc_agrees_with_exact_eoc(method, theory):
    p = relaxation_problem(0.5)
    # the FLMM (starting exponents 0, 0.5, 1) approaches order 2 slowly: EOC 1.90 (exact) and
    # 1.84 (successive) at N = 256 -> 512, 1.95 and 1.93 at 1024 -> 2048
    steps = (256, 512, 1024, 2048) if method.startswith("flmm") else (64, 128, 256, 512)
    study = convergence(p, method=method, n_steps=steps, reference=["exact", "successive", "richardson"])
    exact, succ, rich = (study.table(method, r) for r in ("exact", "successive", "richardson"))
    assert abs(succ.final_order - exact.final_order) < 0.05, study.to_markdown()
    assert abs(exact.final_order - theory) < 0.1 and abs(succ.final_order - theory) < 0.1
    # the differences are |y_N(T) - y_2N(T)| of independent fode.solve runs
    y = [fode.solve(p.fun, p.t_span, p.y0, p.alpha, n_steps=n, method=method).y[0, -1] for n in steps]
    # (to rounding of y ~ 0.4: the FLMM's cached starting weights may round differently per call)
    np.testing.assert_allclose(succ.errors, np.abs(np.diff(y)), rtol=1e-12, atol=1e-14)
    # Richardson estimates the true error of the coarser runs to within 10 %
    np.testing.assert_allclose(rich.errors, exact.errors[:-1], rtol=0.1)


def test_problem_objects_dicts_and_reference_choice():
    p = relaxation_problem(0.5)
    as_dict = {
        "fun": p.fun,
        "t_span": p.t_span,
        "y0": p.y0,
        "alpha": p.alpha,
        "exact": lambda t: erfcx(np.sqrt(t)),
        "name": "relax",
    }
    tab = convergence(as_dict, n_steps=(32, 64))
    assert isinstance(tab, ConvergenceTable) and tab.reference == "exact" and tab.problem == "relax"
    ref = abs(fode.solve(p.fun, p.t_span, p.y0, 0.5, n_steps=32).y[0, -1] - erfcx(1.0))
    assert tab.errors[0] == pytest.approx(ref, rel=1e-12)
    as_dict.pop("exact")
    free = convergence(as_dict, n_steps=(32, 64, 128))  # no exact: successive by default
    assert free.reference == "successive" and "no reference solution" in free.to_markdown()
    both = convergence(p, methods=["pece", "pi-rect"], n_steps=(32, 64, 128))
    assert isinstance(both, ConvergenceStudy) and [t.method for t in both] == ["pece", "pi-rect"]


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"reference": "exact"}, "exact solution"),
        ({"reference": "bogus"}, "reference"),
        ({"n_steps": (64, 128)}, "at least 3"),
        ({"n_steps": (64, 128, 512)}, "constant integer factor"),
        ({"reference": "finest", "reference_n_steps": 100}, "reference_n_steps"),
        ({"reference": "finest", "reference_n_steps": 1000, "norm": "max"}, "multiple"),
        ({"reference": "richardson", "order": -1.0}, "order"),
    ],
)
def test_reference_free_rejects_bad_arguments(kwargs, word):
    args = {"n_steps": (64, 128, 256), "solver": synthetic_solver(), "method": "x", **kwargs}
    with pytest.raises(ValueError, match=word):
        convergence(_fun, (0.0, T), [1.0, 1.0], 0.5, **args)


def test_problem_and_loose_arguments_together_is_an_error():
    with pytest.raises(ValueError, match="either"):
        convergence(relaxation_problem(0.5), (0.0, 1.0), n_steps=(8, 16))
    with pytest.raises(ValueError, match="unknown key.*'exact_solution'"):
        convergence({"fun": _fun, "t_span": (0, 1), "y0": [1.0], "alpha": 0.5, "exact_solution": 1})


# ---------------------------------------------------------------- warm-up excluded from the times


def test_warmup_run_is_untimed_and_stated(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr(conv_module, "_clock", lambda: clock[0])
    inner = synthetic_solver()

    def solver(*args, n_steps, **kw):  # first call costs 100 "s" (warm-up), then n/8 "s"
        clock[0] += 100.0 if not inner.calls else n_steps / 8
        return inner(*args, n_steps=n_steps, **kw)

    tab = convergence(
        _fun,
        (0.0, T),
        [1.0, 1.0],
        0.5,
        method="x",
        n_steps=(8, 16, 32),
        reference="successive",
        solver=solver,
    )
    assert inner.calls == [8, 8, 16, 32]
    np.testing.assert_array_equal(tab.times, [1.0, 2.0])
    assert "excluding one untimed warm-up run at N = 8" in tab.to_markdown()
    inner.calls.clear()
    cold = convergence(
        _fun,
        (0.0, T),
        [1.0, 1.0],
        0.5,
        method="x",
        n_steps=(8, 16, 32),
        reference="successive",
        solver=solver,
        warmup=False,
    )
    np.testing.assert_array_equal(cold.times, [100.0, 2.0])
    assert "first row includes one-time warm-up" in cold.to_markdown()


# ---------------------------------------------------------------- the command on a user's file

USER_FILE = """
import numpy as np
from scipy.special import erfcx

def problem():
    return {"fun": lambda t, y: -y, "t_span": (0.0, 1.0), "y0": [1.0], "alpha": 0.5,
            "exact": lambda t: erfcx(np.sqrt(t)), "name": "relax-user"}

def no_exact():
    d = problem()
    del d["exact"]
    d["name"] = "free"
    return d
"""


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_runs_a_user_file_and_writes_csv_png_md(tmp_path, capsys):
    user = tmp_path / "user_problem.py"
    user.write_text(USER_FILE)
    out = tmp_path / "out"
    rc = main(
        [
            "convergence",
            f"{user}:problem",
            "--methods",
            "pece,pi-rect",
            "--n-min",
            "64",
            "--n-max",
            "512",
            "--reference",
            "exact,successive",
            "--out",
            str(out),
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "reference `successive`" in text and "against the exact solution" in text and "warm-up" in text
    rows = _read_csv(out / "relax-user.csv")
    assert {(r["method"], r["reference"]) for r in rows} == {
        ("pece", "exact"),
        ("pece", "successive"),
        ("pi-rect", "exact"),
        ("pi-rect", "successive"),
    }
    last = {
        (r["method"], r["reference"]): float(r["eoc"]) for r in rows if r["N"] in ("256", "512") and r["eoc"]
    }
    assert abs(last[("pece", "exact")] - 1.5) < 0.1 and abs(last[("pece", "successive")] - 1.5) < 0.1
    assert abs(last[("pi-rect", "successive")] - 1.0) < 0.1
    exact_err = [float(r["error"]) for r in rows if r["reference"] == "exact" and r["method"] == "pece"]
    y64 = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, n_steps=64).y[0, -1]
    assert exact_err[0] == pytest.approx(abs(y64 - erfcx(1.0)), rel=1e-12)
    assert (out / "relax-user.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| pece | successive |" in (out / "relax-user.md").read_text()


def test_cli_without_exact_is_reference_free(tmp_path, capsys):
    user = tmp_path / "user_problem.py"
    user.write_text(USER_FILE)
    assert main(["convergence", f"{user}:no_exact", "--n-steps", "32,64,128", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "no reference solution" in text and "N=128" in text
    assert {r["reference"] for r in _read_csv(tmp_path / "free.csv")} == {"successive"}


BAD_FILES = [
    ("", "nope:problem", "neither a file nor an importable module"),
    ("", "{dir}/missing.py:problem", "no such file"),
    ("def other():\n    return {}\n", "{file}:problem", "has no function 'problem'; it defines other"),
    ("def problem():\n    return [1, 2]\n", "{file}", "returned list, not a dict"),
    ("def problem():\n    return None\n", "{file}:problem", "returned NoneType"),
    ("def problem():\n    return {'fun': abs, 't_span': (0, 1), 'y0': [1.0]}\n", "{file}", "lacks 'alpha'"),
    (
        "def problem():\n    return {'fun': abs, 't_span': (0, 1), 'y0': [1.0], 'alpha': 0.5, 'exact': 2}\n",
        "{file}",
        "'exact' must be a callable",
    ),
    (
        "def problem():\n    return {'fun': abs, 't_span': (0, 1), 'y0': [1.0], 'alpha': 0.5, 'y_exact': 2}\n",
        "{file}",
        "unknown key(s) 'y_exact'",
    ),
    (
        "def problem():\n    return {'fun': 3, 't_span': (0, 1), 'y0': [1.0], 'alpha': 0.5}\n",
        "{file}",
        "'fun' must be callable",
    ),
    ("def problem(a):\n    return {}\n", "{file}", "calling"),
    ("import numpy as np\n\nx = 1 / 0\n", "{file}", "ZeroDivisionError: division by zero (line 3)"),
    ("problem = 3\n", "{file}", "is a int, not a function"),
]


@pytest.mark.parametrize("source, spec, message", BAD_FILES)
def test_cli_bad_user_files_give_clear_errors(tmp_path, capsys, source, spec, message):
    user = tmp_path / "bad.py"
    user.write_text(source)
    rc = main(["convergence", spec.format(file=user, dir=tmp_path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and message in err, err
    assert not (tmp_path / "o").exists()


def test_cli_bad_flags_name_the_flag(tmp_path, capsys):
    user = tmp_path / "user_problem.py"
    user.write_text(USER_FILE)
    assert main(["convergence", str(user), "--methods", "rk4", "--out", str(tmp_path)]) == 2
    assert "--methods" in capsys.readouterr().err
    assert main(["convergence", str(user), "--n-min", "64", "--n-max", "100", "--out", str(tmp_path)]) == 2
    assert "--n-max" in capsys.readouterr().err
    assert main(["convergence", str(user), "--reference", "best", "--out", str(tmp_path)]) == 2
    assert "--reference: reference must be one of" in capsys.readouterr().err
    assert main(["convergence", str(user), "--component", "4", "--out", str(tmp_path)]) == 2
    assert "--component: component must be in [0, 1)" in capsys.readouterr().err
    assert (
        main(
            [
                "convergence",
                str(user),
                "--n-steps",
                "64,128,512",
                "--reference",
                "successive",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "--n-steps" in err and "constant integer factor" in err
    assert main(["convergence", str(user), "--n-steps", "", "--out", str(tmp_path)]) == 2  # was ignored
    assert "--n-steps" in capsys.readouterr().err
    big = "99999999999999999999"
    assert main(["convergence", str(user), "--n-max", big, "--out", str(tmp_path)]) == 2  # OverflowError
    assert "--n-max must be at most" in capsys.readouterr().err
    argv = ["convergence", str(user), "--reference", "finest", "--reference-n", big, "--out", str(tmp_path)]
    assert main(argv) == 2  # was named as --n-steps
    assert "--reference-n must be at most" in capsys.readouterr().err
    # every bad flag is refused before the output set is begun: no manifest, no file removed
    assert not list(tmp_path.glob("*.manifest.json")), list(tmp_path.iterdir())
