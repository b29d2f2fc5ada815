"""`fode verify`: exit status, JSON output, report files, and that failures are reported."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import pytest

from fode.cli import main
from fode.reproduce import verification as report
from fode.verification import exact as ex


def _run(argv):
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = main(argv)
    return rc, buf.getvalue()


def test_verify_quick_json_out(tmp_path):
    rc, out = _run(["verify", "--quick", "--json", "--out", str(tmp_path)])
    data = json.loads(out)
    failed = {k: v for k, v in data.items() if isinstance(v, dict) and not v.get("passed")}
    assert rc == 0, failed
    assert data["passed"] is True and data["quick"] is True
    assert data["ml_accuracy"]["rows"] and all(r["passed"] for r in data["ml_accuracy"]["rows"])
    assert all(c["passed"] for c in data["symbolic"]["checks"])
    problems = {r["problem"] for r in data["eoc"]["rows"]}
    methods = {r["method"] for r in data["eoc"]["rows"]}
    assert problems == {p.name for p in ex.catalogue()}
    assert methods == set(ex.METHODS)
    for name in ("verification.md", "verification.json", "verification_eoc.png"):
        assert (tmp_path / name).stat().st_size > 0
    md = (tmp_path / "verification.md").read_text()
    assert "EOC" in md and "verification_eoc.png" in md
    # the text format works on the same (JSON round-tripped) results
    text = report.format_text(data)
    assert "sympy checks: PASS" in text and "| dff-a0.5 | pece |" in text


def test_failure_gives_nonzero_exit(monkeypatch):
    fake = {"passed": False, "quick": True, "eoc": {"rows": []}}
    monkeypatch.setattr(report, "run_verification", lambda quick=False: fake)
    rc, out = _run(["verify", "--quick", "--json"])
    assert rc == 1 and json.loads(out)["passed"] is False


def test_eoc_below_theory_fails():
    # a real run judged against a too-high theory: pi-rect is order 1, claim 2
    p = ex.relaxation(0.5)
    p.expected_order = dict(p.expected_order, **{"pi-rect": 2.0})
    p.n_steps_quick = (64, 128, 256)
    res = report.eoc_results(True, problems=[p], methods=["pi-rect"])
    assert res["passed"] is False
    row = res["rows"][0]
    assert row["eoc"] == pytest.approx(1.0, abs=0.05) and row["passed"] is False


def test_to_jsonable_has_no_nan():
    out = json.dumps(report.to_jsonable({"a": float("nan"), "b": [1, 2.5, float("inf")]}), allow_nan=False)
    assert json.loads(out) == {"a": None, "b": [1, 2.5, None]}


def _eoc_row(method, errors, *, passed=True, exemption=None, judged=None, error=None):
    return {
        "problem": "p",
        "method": method,
        "expected": 2.0,
        "n_steps": [64, 128, 256, 512],
        "errors": errors,
        "signed_errors": errors,
        "eoc": 2.0,
        "judged": list(range(len(errors or []))) if judged is None else judged,
        "exemption": exemption,
        "passed": passed,
        "error": error,
    }


def test_eoc_plot_names_exempt_failed_and_floor_rows(tmp_path):
    import matplotlib.pyplot as plt

    errors = [1e-4, 2.5e-5, 6.25e-6, 1.6e-6]
    rows = [
        _eoc_row("pece", errors),
        _eoc_row("flmm-trap", errors, exemption="cancellation"),
        _eoc_row("pi-rect", errors, passed=False),
        _eoc_row("pi-trap", None, passed=False, error="RuntimeError: stopped"),
        _eoc_row("flmm-bdf2", errors[:3] + [1e-13], judged=[0, 1, 2]),
    ]
    assert [report.row_status(r) for r in rows] == ["pass", "exempt", "fail", "no result", "pass"]
    fig = report.draw_eoc({"rows": rows, "floor": 1e-12})
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "pece  2.00 / 2.00"
    assert labels[1].endswith("exempt") and labels[2].endswith("FAIL") and "no result" in labels[3]
    assert "FAIL: pi-rect, pi-trap" in ax.get_title() and "3 of 5 rows pass" in fig._suptitle.get_text()
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert lines[labels[1]].get_markerfacecolor() == "none" and lines[labels[1]].get_linestyle() == "--"
    assert lines[labels[0]].get_markerfacecolor() != "none"
    # the failed row's points carry red crosses, the floor is drawn where a point reaches it
    assert any(ln.get_marker() == "X" and ln.get_color() == "red" for ln in ax.get_lines())
    assert any("floor 1e-12" in t.get_text() for t in ax.texts)
    plt.close(fig)
    path = report.plot_eoc({"rows": rows, "floor": 1e-12}, tmp_path / "eoc.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
