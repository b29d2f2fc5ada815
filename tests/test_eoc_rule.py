"""The EOC rule of ``fode verify`` (floor, bands per method, cancellation exemptions), and that a
perturbed method makes ``fode verify`` and ``fode report`` exit non-zero."""

from __future__ import annotations

import io
from contextlib import redirect_stdout

import numpy as np
import pytest

import fode.solvers.schemes.flmm as flmm
from fode.cli import main
from fode.reproduce import verification as report
from fode.verification import exact as ex
from fode.verification.eoc_rule import ERROR_FLOOR, LOWER_BAND, UPPER_BAND, judge_eoc

N = [64, 128, 256, 512]


def _order_p(p, c=1.0):
    return [c * n**-p for n in N]


def test_errors_below_the_floor_are_not_judged_and_the_floor_is_stated():
    errors = _order_p(2.0, 1e-3)[:3] + [1e-13]  # the last one is at rounding level
    r = judge_eoc(N, errors, 2.0, "flmm-trap")
    assert r["floor"] == ERROR_FLOOR and r["judged"] == [0, 1, 2]
    assert r["eoc"] == pytest.approx(2.0) and r["passed"]
    # the floor scales with |y(T)|
    assert judge_eoc(N, errors, 2.0, "flmm-trap", scale=1e3)["floor"] == pytest.approx(1e3 * ERROR_FLOOR)
    # fewer than two grids above the floor: nothing to judge, a failure
    r = judge_eoc(N, [1e-6, 1e-13, 1e-14, 1e-15], 2.0, "flmm-trap")
    assert r["eoc"] is None and not r["passed"]


def test_band_is_lower_0_1_and_upper_per_method():
    assert LOWER_BAND == 0.1 and UPPER_BAND["pi-rect"] == 0.1 and UPPER_BAND["flmm-trap"] == 0.3
    assert judge_eoc(N, _order_p(1.91), 2.0, "flmm-trap")["passed"]
    assert not judge_eoc(N, _order_p(1.89), 2.0, "flmm-trap")["passed"]
    assert judge_eoc(N, _order_p(2.29), 2.0, "flmm-trap")["passed"]
    assert not judge_eoc(N, _order_p(2.31), 2.0, "flmm-trap")["passed"]
    # pi-rect's band above theory is 0.1: a claimed order 1 where the method gives 1.2 fails
    assert not judge_eoc(N, _order_p(1.2), 1.0, "pi-rect")["passed"]
    # a problem may state its own upper band
    assert judge_eoc(N, _order_p(1.2), 1.0, "pi-rect", upper=0.25)["passed"]


def test_exempt_row_is_judged_by_the_grid_average_with_the_lower_band_only():
    # error crossing zero between the last two grids: the local EOC is meaningless (0.1 here)
    errors = [1.5e-6, 2.7e-7, 5.4e-11, 5.0e-11]
    assert not judge_eoc(N, errors, 2.0, "flmm-trap")["passed"]
    r = judge_eoc(N, errors, 2.0, "flmm-trap", exemption="cancellation")
    assert r["rule"] == "grid average" and r["band"][1] is None and r["passed"]
    assert r["eoc"] == pytest.approx(np.log(1.5e-6 / 5.0e-11) / np.log(8.0))
    # a lost order still fails an exempt row
    assert not judge_eoc(N, _order_p(1.7), 2.0, "flmm-trap", exemption="cancellation")["passed"]


def test_catalogue_states_its_exemptions():
    cat = {p.name: p for p in ex.catalogue()}
    for name in ("relax-a0.3", "forced-ml-a0.7"):
        assert set(cat[name].eoc_exemptions) == {"flmm-trap", "flmm-bdf2"}
        assert "cancellation" in cat[name].eoc_exemptions["flmm-trap"]
    assert not any(p.eoc_exemptions for n, p in cat.items() if n not in ("relax-a0.3", "forced-ml-a0.7"))


def _perturbed_cq_weights(alpha, n):
    w = flmm.cq_trapezoid_weights(alpha, n)
    w[1] *= 1.001  # an inconsistent rule: order 0 in the limit
    return w


@pytest.fixture
def small_verification(monkeypatch):
    """``fode verify`` on forced-ml-a0.7 (an exempt FLMM row) and relax-a0.5 with flmm-trap only;
    the sympy part (17 s, tested in its own file) is skipped."""
    full = ex.catalogue
    monkeypatch.setattr(
        ex, "catalogue", lambda: [p for p in full() if p.name in ("forced-ml-a0.7", "relax-a0.5")]
    )
    monkeypatch.setattr(ex, "METHODS", ("flmm-trap",))
    monkeypatch.setattr(report, "symbolic_results", lambda: {"passed": True, "checks": [], "seconds": 0.0})
    monkeypatch.setattr(
        report,
        "exact_solution_results",
        lambda quick: {"passed": True, "rows": [], "seconds": 0.0, "tolerance": 1e-12},
    )


def _run(argv):
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = main(argv)
    return rc, buf.getvalue()


def test_a_perturbed_weight_makes_verify_exit_nonzero(small_verification, monkeypatch):
    rc, out = _run(["verify", "--quick"])
    assert rc == 0, out
    monkeypatch.setattr(flmm.FLMMTrapezoid, "cq_weights", staticmethod(_perturbed_cq_weights))
    rc, out = _run(["verify", "--quick"])
    assert rc == 1
    assert "| forced-ml-a0.7 | flmm-trap |" in out and "FAIL (exempt)" in out
    assert "| relax-a0.5 | flmm-trap |" in out and "verification FAIL" in out


def test_a_perturbed_weight_makes_report_exit_nonzero(small_verification, monkeypatch, tmp_path):
    monkeypatch.setattr(flmm.FLMMTrapezoid, "cq_weights", staticmethod(_perturbed_cq_weights))
    rc, out = _run(["report", "--quick", "--only", "Verification", "--out", str(tmp_path)])
    assert rc == 1 and "FAILED" in out
    index = (tmp_path / "index.md").read_text()
    assert "1 section(s) failed" in index and "**Overall: FAIL**" in index
