"""Tests of fode.studies (convergence, work-precision, problems, peers) and `fode bench`."""

from __future__ import annotations

import argparse
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import erfcx, gamma

from fode.reproduce.work_precision import ratios_markdown, tables_markdown
from fode.studies import ConvergenceTable, convergence, empirical_order, measure_work_precision
from fode.studies.peers import pycaputo_available, solve_pycaputo
from fode.studies.work_precision import (
    WorkPrecisionRow,
    benchmark_problems,
    plot_work_precision,
    ratios_equal_error,
    ratios_equal_n,
)
from fode.verification.exact import diethelm_ford_freed as dff_problem
from fode.verification.exact import relaxation as relaxation_problem


def fractional_euler(fun, t_span, y0, alpha, *, n_steps, method="pi-rect", **_):
    """Private stand-in: explicit product-integration rectangle rule (order 1), O(N^2)."""
    t0, t1 = t_span
    h = (t1 - t0) / n_steps
    t = t0 + h * np.arange(n_steps + 1)
    y = np.empty((len(np.atleast_1d(y0)), n_steps + 1))
    y[:, 0] = y0
    f = np.empty_like(y)
    f[:, 0] = fun(t[0], y[:, 0])
    k = np.arange(n_steps + 1, dtype=float)
    b = (k + 1) ** alpha - k**alpha
    for n in range(n_steps):
        y[:, n + 1] = y[:, 0] + h**alpha / gamma(alpha + 1) * (f[:, : n + 1] @ b[n::-1])
        f[:, n + 1] = fun(t[n + 1], y[:, n + 1])
    return SimpleNamespace(t=t, y=y, status=0, message="done", nfev=n_steps + 1)


# ---------------------------------------------------------------- EOC arithmetic


def test_eoc_recovers_known_order_for_doubling_and_irregular_steps():
    h = 2.0 ** -np.arange(3, 9)
    np.testing.assert_allclose(empirical_order(h, 3.0 * h**1.5), 1.5, rtol=0, atol=1e-12)
    h2 = 1.0 / np.array([10.0, 30.0, 70.0, 200.0])
    np.testing.assert_allclose(empirical_order(h2, 0.2 * h2**2.25), 2.25, rtol=0, atol=1e-12)
    assert empirical_order(h, 3.0 * h**1.5).shape == (h.size - 1,)


def test_eoc_zero_error_is_nan_and_bad_input_raises():
    eoc = empirical_order([0.1, 0.05, 0.025], [1e-3, 0.0, 1e-5])
    assert np.isnan(eoc).all()
    with pytest.raises(ValueError, match="at least 2"):
        empirical_order([0.1], [1e-3])
    with pytest.raises(ValueError, match="errors"):
        empirical_order([0.1, 0.05], [1e-3, np.nan])
    with pytest.raises(ValueError, match="h must"):
        empirical_order([0.1, -0.05], [1e-3, 1e-4])


def test_table_rows_and_markdown():
    table = ConvergenceTable(
        method="x",
        norm="final",
        n_steps=[8, 16, 32],
        h=[1 / 8, 1 / 16, 1 / 32],
        errors=[4e-2, 1e-2, 2.5e-3],
        times=[0.1, 0.2, 0.4],
        problem="p",
    )
    np.testing.assert_allclose(table.eoc, [2.0, 2.0])
    assert table.final_order == pytest.approx(2.0)
    rows = table.to_rows()
    assert rows[0]["eoc"] is None and rows[2]["eoc"] == pytest.approx(2.0)
    md = table.to_markdown()
    assert "error at the final time T" in md and md.count("\n| ") == 4 and "2.000" in md


# ---------------------------------------------------------------- problems (exact references)


def test_relaxation_reference_matches_closed_form_for_half_order():
    # E_{1/2}(-sqrt t) = exp(t) erfc(sqrt t) = erfcx(sqrt t): independent of mpmath
    p = relaxation_problem(0.5)
    assert p.exact_final[0] == pytest.approx(erfcx(1.0), rel=1e-14)
    t = np.array([0.0, 0.25, 0.7])
    np.testing.assert_allclose(p.exact(t)[0], erfcx(np.sqrt(t)), rtol=1e-14)


def test_dff_source_is_the_caputo_derivative_of_the_exact_solution():
    a = 0.5
    p = dff_problem(a)
    assert p.exact_final[0] == pytest.approx(0.25, rel=1e-15)
    t = np.array([0.1, 0.4, 0.9, 1.0])
    y = p.exact(t)[0]

    def caputo_power(b):  # D^a t^b = Gamma(b+1)/Gamma(b+1-a) t^(b-a), b > 0
        return gamma(b + 1) / gamma(b + 1 - a) * t ** (b - a)

    lhs = caputo_power(8.0) - 3 * caputo_power(4 + a / 2) + 2.25 * caputo_power(a)
    rhs = np.array([p.fun(s, np.array([v]))[0] for s, v in zip(t, y, strict=False)])
    np.testing.assert_allclose(rhs, lhs, rtol=1e-12, atol=1e-12)


def test_problem_arguments_are_validated():
    with pytest.raises(ValueError, match="alpha"):
        relaxation_problem(0.0)
    with pytest.raises(ValueError, match="alpha"):
        dff_problem(1.5)
    assert [p.name for p in benchmark_problems()] == ["relax-a0.3", "relax-a0.5", "relax-a0.8", "dff-a0.5"]


# ---------------------------------------------------------------- convergence()


def test_convergence_final_and_max_norm_with_stand_in_solver():
    p = relaxation_problem(0.5)
    steps = (64, 128, 256)
    table = convergence(
        p.fun,
        p.t_span,
        p.y0,
        p.alpha,
        p.exact_final,
        method="pi-rect",
        n_steps=steps,
        solver=fractional_euler,
        problem=p.name,
    )
    # the rectangle rule is first order at T
    assert np.all(np.abs(table.eoc - 1.0) < 0.1), table.to_markdown()
    assert table.times.shape == (3,) and np.all(table.times > 0)
    sol = fractional_euler(p.fun, p.t_span, p.y0, p.alpha, n_steps=64)
    assert table.errors[0] == pytest.approx(abs(sol.y[0, -1] - erfcx(1.0)), rel=1e-12)
    tmax = convergence(
        p.fun, p.t_span, p.y0, p.alpha, p.exact, norm="max", n_steps=(16, 32), solver=fractional_euler
    )
    grid = np.linspace(0, 1, 17)
    sol16 = fractional_euler(p.fun, p.t_span, p.y0, p.alpha, n_steps=16)
    assert tmax.errors[0] == pytest.approx(np.max(np.abs(sol16.y[0] - erfcx(np.sqrt(grid)))), rel=1e-12)
    assert "maximum absolute error over the grid" in tmax.to_markdown()


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"norm": "l2"}, "norm"),
        ({"n_steps": (64, 32)}, "n_steps"),
        ({"n_steps": (64,)}, "n_steps"),
        ({"n_steps": (64, 128.5)}, "n_steps"),
        ({"method": 3}, "method"),
        ({"component": 1.5}, "component"),
        ({"component": 3}, "component"),
        ({"t_span": (1.0, 0.0)}, "t_span"),
    ],
)
def test_convergence_rejects_bad_arguments(kwargs, word):
    p = relaxation_problem(0.5)
    args = {"n_steps": (8, 16), "solver": fractional_euler, **kwargs}
    t_span = args.pop("t_span", p.t_span)
    with pytest.raises(ValueError, match=word):
        convergence(p.fun, t_span, p.y0, p.alpha, p.exact_final, **args)


def test_convergence_max_norm_needs_callable_exact():
    p = relaxation_problem(0.5)
    with pytest.raises(ValueError, match="exact"):
        convergence(
            p.fun,
            p.t_span,
            p.y0,
            p.alpha,
            p.exact_final,
            norm="max",
            n_steps=(8, 16),
            solver=fractional_euler,
        )


# ---------------------------------------------------------------- work-precision helpers


def _rows():
    r = [
        WorkPrecisionRow("p", "pece", n, e, s, n)
        for n, e, s in [(8, 1e-2, 1.0), (16, 1e-3, 2.0), (32, 1e-4, 4.0)]
    ]
    r += [
        WorkPrecisionRow("p", "pycaputo-pece", 8, 1e-3, 20.0, 8),
        WorkPrecisionRow("p", "pycaputo-pece", 16, 1e-6, 40.0, 16),
    ]
    return r


def test_ratios_at_equal_n_and_equal_error():
    rows = _rows()
    eq_n = ratios_equal_n(rows)
    assert [(d["N"], d["ratio"]) for d in eq_n] == [(8, 20.0), (16, 20.0)]
    eq_e = ratios_equal_error(rows, ["pycaputo-pece"], ["pece"])
    assert eq_e[0]["pece"] == pytest.approx(10.0)  # error 1e-3: fode needed 2.0 s
    assert eq_e[1]["pece"] is None  # 1e-6: fode's most accurate run (1e-4) did not reach it
    coarse = ratios_equal_error(
        rows + [WorkPrecisionRow("p", "pycaputo-pece", 2, 0.1, 3.0, 2)], ["pycaputo-pece"], ["pece"]
    )
    assert (
        coarse[0]["N"] == 2
        and coarse[0]["pece"] == pytest.approx(3.0)
        and coarse[0]["lower_bounds"] == ["pece"]
    )
    # between points: log-linear interpolation, error 10^-2.5 -> sqrt(1*2) s
    mid = ratios_equal_error(
        rows + [WorkPrecisionRow("p", "pycaputo-pece", 4, 10**-2.5, 1.0, 4)], ["pycaputo-pece"], ["pece"]
    )
    assert mid[0]["pece"] == pytest.approx(1.0 / math.sqrt(2.0))
    md = ratios_markdown(rows)
    assert "equal N" in md and "equal error" in md and "10.0" in md


def test_work_precision_rows_tables_and_plot(tmp_path):
    problems = [relaxation_problem(0.5), dff_problem(0.5)]
    rows = measure_work_precision(problems, ["pi-rect"], [16, 32], solver=fractional_euler, repeats=2)
    assert [(r.problem, r.N) for r in rows] == [
        ("relax-a0.5", 16),
        ("relax-a0.5", 32),
        ("dff-a0.5", 16),
        ("dff-a0.5", 32),
    ]
    sol = fractional_euler(problems[1].fun, (0, 1), [0.0], 0.5, n_steps=32)
    assert rows[3].error == pytest.approx(abs(sol.y[0, -1] - 0.25), rel=1e-12)
    assert all(r.seconds > 0 and r.nfev == r.N + 1 for r in rows)
    md = tables_markdown(rows, problems)
    assert "**dff-a0.5**" in md and "pi-rect error" in md
    png = plot_work_precision(rows, tmp_path / "wp.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="methods"):
        measure_work_precision(problems, ["nope"], [16])
    with pytest.raises(ValueError, match="n_steps"):
        measure_work_precision(problems, ["pi-rect"], {"pece": [16]})


def test_work_precision_module_is_not_hidden_and_the_old_name_warns():
    import types

    import fode.studies
    from fode.studies import work_precision as wp_module

    # fode.studies.work_precision is the module again; the function has its own name
    assert isinstance(fode.studies.work_precision, types.ModuleType)
    assert wp_module.measure_work_precision is not None and "work_precision" not in fode.studies.__all__
    problems = [relaxation_problem(0.5)]
    kw = {"solver": fractional_euler, "repeats": 1, "warmup": False}
    new = measure_work_precision(problems, ["pi-rect"], [16], **kw)
    for old in (fode.studies.work_precision, wp_module.work_precision):
        with pytest.warns(DeprecationWarning, match="measure_work_precision"):
            rows = old(problems, ["pi-rect"], [16], **kw)
        assert [(r.problem, r.N, r.error) for r in rows] == [(r.problem, r.N, r.error) for r in new]


# ---------------------------------------------------------------- peers


@pytest.mark.skipif(not pycaputo_available(), reason="pycaputo (bench extra) not installed")
def test_pycaputo_adapter_converges_on_relaxation():
    p = relaxation_problem(0.5)
    e = [abs(solve_pycaputo(p, n, "pycaputo-pece").y_final[0] - p.exact_final[0]) for n in (128, 256)]
    assert math.log2(e[0] / e[1]) == pytest.approx(1.5, abs=0.15)  # PECE: order 1 + a at T
    trap = solve_pycaputo(p, 64, "pycaputo-trap")
    assert trap.y_final.shape == (1,) and abs(trap.y_final[0] - p.exact_final[0]) < 1e-3
    assert trap.seconds > 0 and trap.nfev >= 65
    with pytest.raises(ValueError, match="method"):
        solve_pycaputo(p, 8, "pycaputo-l1")


# ---------------------------------------------------------------- the command


def test_bench_command_quick_json(capsys):
    from fode.commands import bench

    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    args = parser.parse_args(["--quick", "--max-log2n", "7", "--peer-max-log2n", "6", "--json"])
    assert bench.run(args) == 0
    payload = json.loads(capsys.readouterr().out)
    assert "final time T" in payload["norm"]
    methods = {r["method"] for r in payload["rows"]}
    assert {"pi-rect", "pece", "pi-trap", "flmm-trap"} <= methods
    assert len({r["problem"] for r in payload["rows"]}) == 4
    assert {r["N"] for r in payload["rows"] if r["method"] == "pece"} == {64, 128}
    if payload["pycaputo"]:
        assert {"pycaputo-pece", "pycaputo-trap"} <= methods and payload["ratios_equal_n"]
        assert {r["N"] for r in payload["rows"] if r["method"] == "pycaputo-pece"} == {64}
    # every error is measured against the mpmath / closed-form reference and is small but nonzero
    assert all(0 < r["error"] < 0.05 for r in payload["rows"])


def test_bench_command_text_output(capsys):
    from fode.cli import main

    assert main(["bench", "--quick", "--max-log2n", "6", "--no-peers"]) == 0
    out = capsys.readouterr().out
    assert "final time T" in out and "**dff-a0.5**" in out and "flmm-trap error" in out


def test_convergence_with_fode_solve_matches_theory():
    # D^0.5 y = -y: product integration gives order 1 + a = 1.5 at T, flmm-trap order 2
    p = relaxation_problem(0.5)
    pece = convergence(p.fun, p.t_span, p.y0, p.alpha, p.exact_final, method="pece", n_steps=(128, 256, 512))
    # the FLMM approaches order 2 from below (EOC 1.86 at N = 256, 1.93 at 1024, 1.97 at 4096)
    flmm = convergence(p.fun, p.t_span, p.y0, p.alpha, p.exact, method="flmm-trap", n_steps=(512, 1024, 2048))
    assert np.all(np.abs(pece.eoc - 1.5) < 0.1), pece.to_markdown()
    assert np.all(np.abs(flmm.eoc - 2.0) < 0.1), flmm.to_markdown()


def test_report_section_quick(tmp_path):
    from fode.reproduce.work_precision import report_section

    md = report_section(tmp_path, quick=True)
    assert "final time T" in md and "work_precision.png" in md
    assert (tmp_path / "work_precision.png").read_bytes()[:4] == b"\x89PNG"
    data = json.loads((tmp_path / "work_precision.json").read_text())
    assert {r["method"] for r in data["rows"]} >= {"pi-rect", "pece", "pi-trap", "flmm-trap"}


def test_one_catalogue_and_no_import_cycle_between_studies_and_verification():
    # fode.studies uses the catalogue of fode.verification; nothing in fode.verification imports
    # fode.studies (read from the sources, so a late import inside a function counts too)
    import ast
    import importlib.util
    from pathlib import Path

    def imported(package):
        root = Path(importlib.util.find_spec(package).submodule_search_locations[0])
        names = set()
        for path in root.glob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module:
                    names.add(node.module)
                elif isinstance(node, ast.Import):
                    names.update(a.name for a in node.names)
        return names

    assert not any(n.startswith("fode.studies") for n in imported("fode.verification"))
    assert "fode.verification.exact" in imported("fode.studies")
    assert importlib.util.find_spec("fode.studies.problems") is None
    from fode.verification.exact import Problem

    assert all(isinstance(p, Problem) for p in benchmark_problems())


def test_no_library_module_imports_fode_reproduce():
    # fode.reproduce (the paper's figures, report sections, Markdown of the benchmarks) uses the
    # library, never the reverse: no module of a library package imports it, read from the
    # sources (a late import inside a function counts too, and so does importlib by name).
    # fode.commands and fode.cli are the command line, which runs the report.
    import ast
    import importlib.util
    from pathlib import Path

    library = [
        "fode.special",
        "fode.solvers",
        "fode.contact",
        "fode.scenes",
        "fode.studies",
        "fode.verification",
    ]
    fode_root = Path(importlib.util.find_spec("fode").submodule_search_locations[0])
    paths = [fode_root / "__init__.py", fode_root / "outputs.py"]
    for package in library:
        root = Path(importlib.util.find_spec(package).submodule_search_locations[0])
        paths += sorted(root.rglob("*.py"))
    assert len(paths) > 30
    offenders = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                names = [node.value] if node.value.startswith("fode.reproduce") else []
            if any(n == "fode.reproduce" or n.startswith("fode.reproduce.") for n in names):
                offenders.append(f"{path.relative_to(fode_root.parent)}:{node.lineno}")
            if (
                isinstance(node, ast.ImportFrom)
                and node.module == "fode"
                and any(a.name == "reproduce" for a in node.names)
            ):
                offenders.append(f"{path.relative_to(fode_root.parent)}:{node.lineno}")
    assert not offenders, offenders
    # the report code left fode.studies: no section writer remains there
    import fode.studies.work_precision as wp

    assert not hasattr(wp, "report_section") and not hasattr(wp, "adaptive_section")


def test_speed_studies_and_their_tables():
    from fode.reproduce.work_precision import scaling_markdown, speed_ratio_markdown
    from fode.studies.speed import scaling, speed_ratio

    table = scaling(6, 7, repeats=1, min_seconds=0.0)
    assert [d["N"] for d in table] == [64, 128] and table[0]["local_exponent"] is None
    # pece on D^0.5 y = -y is order 1.5 at T: the error falls by about 2^1.5 per halving
    assert 2.0 < table[0]["error"] / table[1]["error"] < 3.5
    assert "| 128 |" in scaling_markdown(table)
    d = speed_ratio(log2n=7)
    assert d["N"] == 128 and d["fode_error"] == pytest.approx(table[1]["error"], rel=1e-12)
    assert (d["ratio"] is None) == (not pycaputo_available())
    assert "fode pece" in speed_ratio_markdown(d)


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["bench", "--max-log2n", "40"], "--max-log2n"),  # was a 'failed' manifest after begin()
        (["bench", "--max-log2n", "0"], "--max-log2n"),
        (["bench", "--peer-max-log2n", "17"], "--peer-max-log2n"),
        (["report", "--only", "nosuchsection"], "--only"),  # was an empty report, exit 0
        (["report", "--only", ""], "--only"),  # was every section (the empty word matches all)
    ],
)
def test_bad_flags_are_refused_before_any_output(tmp_path, capsys, argv, flag):
    from fode.cli import main

    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("an earlier run's file\n")
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert flag in err and "error:" in err, err
    assert [p.name for p in out.iterdir()] == ["earlier.txt"]  # no manifest begun, nothing removed
