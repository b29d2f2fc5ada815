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
