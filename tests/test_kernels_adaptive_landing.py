"""The compiled adaptive loops take the landing step on ``t_end`` and ``t_eval`` themselves.

The landing is off the step lattice: its factors ``e^(-lam h)``, ``A0``, ``A1`` are computed in
the loop by :func:`fode.solvers.history.soe.absorb_row` (the series and closed forms of
:func:`~fode.solvers.history.soe.absorb_factors`, one source). Checked here: that row against
``absorb_factors`` (bit for bit as Python) and against mpmath (compiled too); that the loops
take the landings (their calls return :data:`kad.LANDED`; every step is the loop's) on ``t_end``,
on ``t_eval`` times, under ``max_step`` and through rejections, and hand back the landings they
must (one shorter than ``min_lag``, and with marked events every one but ``t_end``'s); and that
each run is the Python loop's: bit for bit through the loops' source as Python, to 1e-13
compiled (:func:`conftest.assert_close_run`: the compiled exponentials are the C library's).
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from conftest import (
    assert_close_run,
    assert_same_run,
    compiled_loop_off,
    loop_rhs,
    needs_numba,
    spy_adaptive_loop,
)

import fode
import fode.solvers.kernels.adaptive_scalar as ksc
import fode.solvers.kernels.adaptive_small as kad
from fode.solvers.history.soe import absorb_factors, absorb_row, soe_nodes


def wave(t, y):  # a forced relaxation that crosses zero
    out = np.empty(1)
    out[0] = -2.0 * y[0] + math.cos(8.0 * t)
    return out


def rising(t, y):  # D^1.5 y = -y: a system of two (y' = v, D^0.5 v = -y), the system loop
    out = np.empty(1)
    out[0] = -y[0]
    return out


def pair(t, y):  # a forced pair of order 0.6 (the system loop)
    out = np.empty(2)
    out[0] = -y[0] + 0.5 * y[1]
    out[1] = -0.3 * y[1] + math.sin(3.0 * t)
    return out


def _crossing(t, y):
    return y[0]


_crossing.fode_component = 0  # type: ignore[attr-defined]

# name: (fun, y0, alpha, t_end, loop module and factory)
PROBLEMS = {
    "scalar": (wave, [1.0], 0.7, 3.0, ksc, "scalar_pece_loop"),
    "half": (rising, [[1.0], [0.0]], 1.5, 3.0, kad, "small_pece_loop"),
    "pair": (pair, [1.0, 0.5], 0.6, 3.0, kad, "small_pece_loop"),
}
# case: (options, landings handed back to the Python loop, or None where not counted)
CASES = {
    "t_end": ({}, 0),
    "t_eval": ({"t_eval": [0.3, 1.1, 2.0, 3.0]}, 0),
    "max_step": ({"max_step": 0.05, "t_eval": [0.77, 3.0]}, 0),
    # (1e-10 after the 1.0 landing: shorter than min_lag, the Python loop's)
    "short": ({"t_eval": [1.0, 1.0 + 1e-10, 3.0]}, 1),
    # (marked events: the t_eval landings are the Python loop's, t_end's the loop's)
    "events": ({"t_eval": [0.3, 1.1, 3.0], "events": _crossing}, 2),
}


_needs, _fun = needs_numba, loop_rhs


def test_absorb_row_is_absorb_factors_as_python():
    """Run as Python, the row is ``absorb_factors``' arrays bit for bit (both branches: ``z``
    on either side of the series' bound, and the tail's ``lam = 0``)."""
    lam = soe_nodes(1e-6, 10.0, tol=1e-8).lam
    for h in (1e-7, 3.3e-4, 0.01, 0.37, 2.5):
        E, A = np.empty(lam.size), np.empty(2 * lam.size)
        absorb_row(lam, h, E, A)
        E0, A0, A1 = absorb_factors(lam, h)
        assert np.array_equal(E, E0) and np.array_equal(A[0::2], A0) and np.array_equal(A[1::2], A1)


def _mp_factors(lam, h):
    """``e^(-z)``, ``A0 = h (phi1 - phi2)``, ``A1 = h phi2`` at 80 digits (mpmath)."""
    mpmath.mp.dps = 80  # (z - 1 + e^-z at z ~ 1e-12: 24 digits cancel)
    out = []
    for x in lam:
        z = mpmath.mpf(float(x)) * mpmath.mpf(h)
        if z == 0:
            p1, p2 = mpmath.mpf(1), mpmath.mpf(1) / 2
        else:
            p1 = -mpmath.expm1(-z) / z
            p2 = (z - 1 + mpmath.exp(-z)) / z**2
        out.append((float(mpmath.exp(-z)), float(h * (p1 - p2)), float(h * p2)))
    return np.array(out).T


@pytest.mark.parametrize("py", [True, False])
def test_absorb_row_against_mpmath(py):
    """The row (as Python, and the compiled twin the loops inline) against mpmath: ``E`` to a
    few ulps (and the rounding of ``z``), ``A0``, ``A1`` to 1e-12 (and the cancellation of ``A0``) (the closed form's cancellation near the series' bound)."""
    _needs(py)
    row = absorb_row if py else kad.absorb_row_k
    lam = np.ascontiguousarray(soe_nodes(1e-6, 10.0, tol=1e-8).lam)
    for h in (1e-7, 3.3e-4, 0.01, 0.37, 2.5):
        E, A = np.empty(lam.size), np.empty(2 * lam.size)
        row(lam, h, E, A)
        ref = _mp_factors(lam, h)
        # (z = lam h is rounded: e^-z moves by z ulps; it underflows for large z)
        assert np.all(np.abs(E - ref[0]) <= (1e-15 + 2.3e-16 * lam * h) * ref[0] + 1e-280)
        # (A0 = h phi1 - A1 cancels terms of size h phi1 = A0 + A1 for large z)
        for got, want in ((A[0::2], ref[1]), (A[1::2], ref[2])):
            assert np.all(np.abs(got - want) <= 1e-12 * want + 1e-15 * (ref[1] + ref[2]))


def _spy_reasons(monkeypatch, module):
    """The reasons the loop's outermost ``run`` returned for, in order."""
    reasons: list = []
    cls = ksc.ScalarPeceLoop if module is ksc else kad.SmallPeceLoop
    run = cls.run

    def spying(self, *args):
        out = run(self, *args)
        if type(self) is cls:
            reasons.append(self.reason)
        return out

    monkeypatch.setattr(cls, "run", spying)
    return reasons


@pytest.mark.parametrize("py", [True, False])
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_the_loop_takes_the_landings(monkeypatch, py, name, case):
    """Every landing is the loop's but those it must hand back (:data:`CASES`), each one it takes
    ending a call (``LANDED``), and without events or short landings so is every step (but for
    the pair, whose first steps are shorter than ``min_lag``: the Python loop's); the run is the
    Python loop's."""
    _needs(py)
    fun, y0, alpha, t_end, module, factory = PROBLEMS[name]
    options, handed_back = CASES[case]
    counted = spy_adaptive_loop(monkeypatch, module, factory)
    counted["py"] = py
    reasons = _spy_reasons(monkeypatch, module)
    f = _fun(fun, py)

    def run():
        return fode.solve(
            f,
            (0.0, t_end),
            y0,
            alpha,
            method="pece",
            rtol=1e-5,
            atol=1e-8,
            starting_correction=False,
            **options,
        )

    res = run()
    assert res.success
    stops = len(options.get("t_eval", [t_end]))
    assert reasons.count(kad.LANDED) == stops - handed_back, reasons
    assert reasons.count(kad.LANDING) == handed_back, reasons
    if name != "pair" and not handed_back:
        assert counted["steps"] == res.nsteps, (counted, res.nsteps)
    assert reasons[-1] == kad.LANDED  # (t_end's, in every case)
    if "max_step" in options:  # (every step, the landings too, within the cap)
        assert np.max(np.diff(counted["eng"].t[: res.nsteps + 1])) <= options["max_step"] * (1 + 1e-12)
    with compiled_loop_off(monkeypatch, module, factory):
        plain = run()
    (assert_same_run if py else assert_close_run)(res, plain)
    if "t_eval" in options:
        assert np.array_equal(res.t, np.asarray(options["t_eval"]))


@pytest.mark.parametrize("py", [True, False])
def test_a_rejected_landing_is_retried_in_the_loop(monkeypatch, py):
    """At a loose tolerance the landings on closely spaced ``t_eval`` times are rejected (the
    stops are far apart against the steps the controller asks): the loop retries them itself,
    every step and rejection is the loop's, and the run is the Python loop's."""
    _needs(py)
    counted = spy_adaptive_loop(monkeypatch, ksc, "scalar_pece_loop")
    counted["py"] = py
    reasons = _spy_reasons(monkeypatch, ksc)
    f = _fun(wave, py)
    t_eval = np.linspace(0.0, 5.0, 41)[1:]

    def run():
        return fode.solve(
            f,
            (0.0, 5.0),
            [1.0],
            0.7,
            method="pece",
            rtol=1e-3,
            atol=1e-6,
            t_eval=t_eval,
            starting_correction=False,
        )

    res = run()
    assert res.success and res.nrejected >= 1
    assert counted["steps"] == res.nsteps and counted["rejected"] == res.nrejected
    assert reasons.count(kad.LANDED) == t_eval.size
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        plain = run()
    (assert_same_run if py else assert_close_run)(res, plain)
