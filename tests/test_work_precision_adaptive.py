"""Adaptive work-precision study: the tolerance-proportionality table measures what it claims.

Errors are measured against exact solutions (scipy's ``erfcx`` closed form of E_{1/2}(-sqrt t),
checked here against the catalogue's mpmath values), never against the solver's own estimate.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

from fode.verification import exact as ex

wp = importlib.import_module("fode.studies.work_precision")


def test_closed_forms_match_the_mpmath_catalogue():
    t = np.array([0.0, 0.01, 0.37, 1.0])
    for problem in (ex.relaxation(0.5), ex.diethelm_ford_freed(0.5), ex.diethelm_ford_freed(0.3)):
        assert np.max(np.abs(problem.closed_form(t) - problem.exact(t))) < 1e-14
    assert ex.relaxation(0.3).closed_form is None and ex.relaxation(0.5, lam=-2.0).closed_form is None


def test_proportionality_quick_range_against_exact():
    problem = ex.relaxation(0.5)
    rtols = (1e-3, 1e-4, 1e-5)
    rows = wp.adaptive_sweep([problem], ("pi-trap",), rtols)
    table = wp.proportionality(rows)
    assert [d["rtol"] for d in table] == list(rtols)
    errs = [d["error_max"] for d in table]
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False)), errs
    slope = np.polyfit(np.log10(rtols), np.log10(errs), 1)[0]
    assert 0.7 <= slope <= 1.3, (errs, slope)
    assert all(e < 10 * r for e, r in zip(errs, rtols, strict=False)), errs
    # the grid max-norm includes the final point
    assert all(d["error_final"] <= d["error_max"] for d in table)
    from fode.reproduce.work_precision import proportionality_markdown

    md = proportionality_markdown(rows)
    assert "| relax-a0.5 | pi-trap | 1e-03 |" in md and "fitted slope" in md


def _row(rtol, err, method="pece"):
    return wp.AdaptiveRow("p", method, rtol, None if rtol is None else rtol * 1e-3, 10, 0, err, err, 0.1, 11)


def test_local_slope_and_ratio_by_hand():
    rows = [_row(1e-4, 1e-6), _row(1e-2, 1e-3), _row(1e-3, 1e-4), _row(None, 5.0)]
    table = wp.proportionality(rows)
    assert [d["rtol"] for d in table] == [1e-2, 1e-3, 1e-4]  # uniform row left out, sorted
    assert table[0]["slope"] is None
    assert math.isclose(table[1]["slope"], 1.0) and math.isclose(table[2]["slope"], 2.0)
    assert math.isclose(table[2]["ratio"], 1e-2)


def test_plot_writes_png(tmp_path):
    rows = [_row(None, 1e-3), _row(1e-3, 1e-4), _row(1e-4, 1e-5), _row(1e-3, 2e-4, "pi-trap")]
    path = wp.plot_adaptive(rows, tmp_path / "wp.png")
    assert path.stat().st_size > 1000


@pytest.mark.parametrize(
    "kw, word",
    [
        (dict(), "exactly one"),
        (dict(rtol=1e-3, n_steps=8), "exactly one"),
        (dict(rtol=2.0), "rtol"),
        (dict(rtol=1e-3, method="flmm-trap"), "method"),
    ],
)
def test_bad_input(kw, word):
    kw.setdefault("method", "pece")
    with pytest.raises(ValueError, match=word):
        wp.run_adaptive(ex.relaxation(0.5), **kw)
