"""The quiet steps of a one-component run with the starting correction on the numpy path
(``fode.solvers.adaptive._Engine._quiet_corrected``: ``pece``, the fit explicit or folded, no
events, no compiled loop) give the same runs, bit for bit and step by step, as the Python loop
taking every step (``QUIET_STEPS = False``: ``_Engine._attempt_scalar`` and ``commit``); the
correction's written-out solve and sums (``starting_correction.scaled_normal_solver``,
``sums_update``) are :func:`~fode.solvers.starting_correction.solve_normal`'s and
``ScalarCorrection.commit``'s operations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import (
    StepLimit,
    assert_loop_gives_general,
    assert_same_run,
    edited_method,
    general_run,
    record_controller,
)

import fode
from fode.solvers import adaptive as ad
from fode.solvers import starting_correction as sc
from fode.verification import exact as ex


@pytest.fixture(autouse=True)
def _numpy_path(monkeypatch):
    monkeypatch.setenv("FODE_NO_NUMBA", "1")


def _catalogue(name="relax-a0.3", **options):
    p = ex.get_problem(name)
    return fode.solve(p.fun, p.t_span, p.y0, p.alpha, method="pece", **options)


def _forced(a=0.5, jump=False, **options):
    def fun(t, y):
        return -y + ((1.0 if t < 0.3 else -2.0) if jump else np.sin(2.0 * t))

    return fode.solve(fun, (0.0, 2.0), [1.0], a, method="pece", **options)


def _crossing(t, y):
    return y[0] - 0.5


ON, AUTO = {"starting_correction": True}, {"starting_correction": "auto"}
CASES = [
    (_catalogue, {"rtol": 1e-7, "atol": 1e-7, **ON}),
    (_catalogue, {"rtol": 1e-4, "atol": 1e-4, **AUTO}),
    (_catalogue, {"name": "relax-a0.5", "rtol": 1e-8, "atol": 1e-8, **AUTO}),
    (_catalogue, {"name": "relax-a0.8", "rtol": 1e-6, "atol": 1e-6, "t_eval": [0.25, 0.5, 1.0], **ON}),
    (_catalogue, {"name": "forced-ml-a0.7", "rtol": 1e-7, "atol": 1e-9, "max_step": 0.02, **AUTO}),
    (_catalogue, {"name": "forced-poly-a0.4", "rtol": 1e-6, "atol": 1e-6, **ON}),
    (_catalogue, {"name": "dff-a0.5", "rtol": 1e-6, "atol": 1e-6, **AUTO}),  # (auto stops)
    (_catalogue, {"name": "dff-a0.5", "rtol": 1e-6, "atol": 1e-6, **ON}),
    (_forced, {"a": 0.15, "rtol": 1e-7, "atol": 1e-7, **ON}),  # (K = 7 powers)
    (_forced, {"rtol": 1e-7, "atol": 1e-7, "corrector_iterations": 1, **ON}),
    (_forced, {"jump": True, "rtol": 1e-7, "atol": 1e-9, **ON}),  # (rejections)
    (_forced, {"rtol": 1e-6, "atol": 1e-6, "events": _crossing, **ON}),
]


def _general(monkeypatch, solve, options) -> tuple[object, list]:
    """The run with every step in solve_adaptive's loop (no quiet loop)."""
    return general_run(monkeypatch, "_quiet_corrected", solve, options)


@pytest.mark.parametrize(("solve", "options"), CASES)
def test_corrected_loop_gives_the_general_run_step_by_step(monkeypatch, solve, options):
    """Every case's run and every step's length and error norm equal those of the run without
    the loop; the loop takes most steps of a corrected run without events (none with events, few
    where "auto" stops the correction: the plain loop takes on), and in the run with a jump hands
    the steps it rejects to the Python loop."""
    fast, loop = assert_loop_gives_general(monkeypatch, "_quiet_corrected", _general, solve, options)
    if "events" in options:
        assert loop["steps"] == 0
    elif options.get("name") == "dff-a0.5" and options["starting_correction"] == "auto":
        assert 0 < loop["steps"] < 10, loop
    else:
        assert loop["steps"] > 0.7 * fast.nsteps, (loop, fast.nsteps)
    if options.get("jump"):
        assert fast.nrejected > 2 and loop["held"] > 0, (fast.nrejected, loop)


def test_the_loop_takes_explicit_and_folded_steps(monkeypatch):
    """On relax-a0.3 at 1e-7 the loop takes steps of an explicit fit (before the fold) and of
    the folded run, and folds the run itself (through ``commit``)."""
    phases = {"explicit": 0, "folded": 0}
    real = ad._Engine._scalar_correction

    def spying(self, *args):
        out = real(self, *args)
        if out[2][0] in phases:
            phases[out[2][0]] += 1
        return out

    monkeypatch.setattr(ad._Engine, "_scalar_correction", spying)
    with monkeypatch.context() as m:
        _, loop = record_controller(m, "_quiet_corrected")
        res = _catalogue(rtol=1e-7, atol=1e-7, starting_correction=True)
    assert phases["explicit"] > 40 and phases["folded"] > 40, phases
    assert loop["steps"] > res.nsteps - 10, (loop, res.nsteps)


@pytest.mark.parametrize(
    ("old", "new", "options"),
    [
        # the node's powers and sums: f read as y
        ("corr.commit(n, T, f)", "corr.commit(n, T, y)", ON),
        # the powers' moments: the node before the last one's powers
        ("corr.absorb_usual(fac_p[1], E, n)", "corr.absorb_usual(fac_p[1], E, n - 1)", ON),
        # a folded run's p at the new node not kept
        ("corr.folded_commit(s_T)", "None", ON),
        # the step that is due to fold committed by the loop, without the fold
        ("corr.fold_due(n, s_T)", "False", ON),
        # "auto"'s stop left to a later commit
        ("or corr.state[6]", "or False", AUTO),
        # the usual commit: the moments' decay rounded once more
        ("U *= E", "U *= E * (1.0 + 2.0**-52)", ON),
    ],
)
def test_a_perturbed_operation_is_seen(monkeypatch, old, new, options):
    """The comparison above sees one operation of the loop done otherwise: the steps' lengths
    or error norms (or the run) then differ. A perturbed run that takes more steps than the
    unperturbed one differs by that alone, and is stopped there (:class:`conftest.StepLimit`:
    reading ``y`` for ``f`` shrank the steps to a 6-minute run); an unperturbed loop cannot take
    more steps than the run without it."""
    kw = {"rtol": 1e-7, "atol": 1e-7, "t_eval": [0.1, 0.35, 0.6, 1.0], **options}
    solve = _catalogue if options is ON else (lambda **o: _catalogue("dff-a0.5", **o))
    want, seen_want = _general(monkeypatch, solve, kw)
    with monkeypatch.context() as m:
        m.setattr(ad._Engine, "_quiet_corrected", edited_method(ad._Engine, "_quiet_corrected", old, new))
        seen, loop = record_controller(m, "_quiet_corrected", limit=len(seen_want) + 10)
        try:
            fast = solve(**kw)
        except StepLimit:
            assert len(seen) > len(seen_want)
            return
    assert loop["steps"] > 0
    assert seen != seen_want or not np.array_equal(fast.y, want.y)


def test_without_the_loop_the_run_is_unchanged(monkeypatch):
    """``QUIET_STEPS = False`` (the switch of every quiet loop) leaves a corrected run to the
    Python loop: the same run, and the quiet loop never called."""
    kw = {"rtol": 1e-6, "atol": 1e-6, **ON}
    with monkeypatch.context() as m:
        seen, loop = record_controller(m, "_quiet_corrected")
        m.setattr(ad, "QUIET_STEPS", False)
        off = _catalogue(**kw)
    assert loop["steps"] == 0 and seen
    assert_same_run(off, _catalogue(**kw))


def _reference_fit(G, b, d, n):
    """:meth:`.ScalarCorrection.coefficients`' solve as it was written: the scaled system,
    :func:`.solve_normal`, the scaled solution."""
    W = [[G[i * n + j] * d[i] * d[j] for j in range(n)] + [b[i] * d[i]] for i in range(n)]
    sc.solve_normal(W, n)
    return [W[i][n] * d[i] for i in range(n)]


def _same_floats(x, y) -> bool:
    return all(
        (p == q and math.copysign(1.0, p) == math.copysign(1.0, q)) or (p != p and q != q)
        for p, q in zip(x, y, strict=True)
    )


def test_the_written_out_solve_is_solve_normal():
    """``scaled_normal_solver(n)`` gives :func:`.solve_normal`'s solution bit for bit (zeros'
    signs included) on random systems of 1 to 9 unknowns: symmetric positive definite ones (the
    fit's), general ones (pivots), sparse ones (skipped zero factors) and ones of a few values
    (ties among the pivots' candidates), and raises where it divides by zero."""
    rng = np.random.default_rng(17)
    checked = raised = 0
    for trial in range(4000):
        n = 1 + trial % 9
        A = rng.standard_normal((n, n))
        kind = trial // 9 % 4
        if kind == 1:
            A = A @ A.T
        elif kind == 2:
            A[rng.random((n, n)) < 0.5] = 0.0
        elif kind == 3:
            A = np.round(A)
            A[A == 0.0] = -0.0
        G, b = A.ravel().tolist(), rng.standard_normal(n).tolist()
        d = (0.1 + 3.0 * rng.random(n)).tolist()
        try:
            want = _reference_fit(G, b, d, n)
        except ZeroDivisionError:
            with pytest.raises(ZeroDivisionError):
                sc.scaled_normal_solver(n)(G, b, d)
            raised += 1
            continue
        assert _same_floats(sc.scaled_normal_solver(n)(G, b, d), want), (n, G, b, d)
        checked += 1
    assert checked > 3000 and raised > 10, (checked, raised)


def test_the_written_out_sums_are_the_commits():
    """``sums_update(K)`` adds a node's ``phi phi^T`` and ``phi (f - f_0)`` to the running sums
    in :meth:`.ScalarCorrection.commit`'s (and the compiled loop's) operations."""
    rng = np.random.default_rng(5)
    for K in range(1, 9):
        g, r, phi = (
            rng.standard_normal(K * K).tolist(),
            rng.standard_normal(K).tolist(),
            rng.random(K).tolist(),
        )
        df = float(rng.standard_normal())
        g_new, r_new = sc.sums_update(K)(g, r, phi, df)
        assert g_new == [g[i * K + j] + phi[i] * phi[j] for i in range(K) for j in range(K)]
        assert r_new == [r[i] + phi[i] * df for i in range(K)]
