"""rebound(..., rtol=, atol=): error-controlled contacts against the Mittag-Leffler and
closed-form values."""

import pytest

from fode.contact import Fractional, LinearSpringDashpot
from fode.contact.analytic import analytic_rebound
from fode.contact.rebound import rebound

M, V = 0.0042, 0.2  # the paper's particle mass (kg) and impact speed (m/s)
K, C = 5000.0, 0.4  # the paper's k (N/m) and c (kg/s)


def rel(a, b):
    return abs(a / b - 1.0)


@pytest.mark.parametrize("law", [Fractional(K, C, 0.1), Fractional(K, C, 0.3)], ids=["a0.1", "a0.3"])
def test_loose_tolerance_is_met(law):
    ref = analytic_rebound(law, M, V)
    res = rebound(law, M, V, rtol=1e-4)
    assert res.released and res.rtol == 1e-4 and res.h is None
    assert rel(res.restitution, ref.restitution) < 1e-3
    assert rel(res.contact_time, ref.contact_time) < 1e-3
    assert res.nsteps < 2000  # the fixed default takes about 8000


def test_tighter_tolerance_is_more_accurate():
    law = Fractional(K, C, 0.38)
    ref = analytic_rebound(law, M, V)
    e4 = rebound(law, M, V, rtol=1e-4)
    e6 = rebound(law, M, V, rtol=1e-6)
    err4 = rel(e4.contact_time, ref.contact_time)
    err6 = rel(e6.contact_time, ref.contact_time)
    assert err6 < 1e-5 and err6 < err4
    assert rel(e6.restitution, ref.restitution) < 1e-4


@pytest.mark.slow
@pytest.mark.parametrize(
    "law, g",
    [
        (Fractional(K, C, 0.1), 0.0),
        (Fractional(K, C, 0.3), 0.0),
        (Fractional(K, C, 0.38), 0.0),
        (Fractional(K, C, 0.3), 9.81),
        (LinearSpringDashpot(K, C), 0.0),
    ],
)
def test_rtol_1e8_agrees_to_1e7(law, g):
    ref = analytic_rebound(law, M, V, gravity=g)
    res = rebound(law, M, V, gravity=g, rtol=1e-8)
    assert rel(res.restitution, ref.restitution) < 1e-7
    assert rel(res.contact_time, ref.contact_time) < 1e-7


@pytest.mark.parametrize(
    "alpha",
    [pytest.param(0.2, marks=pytest.mark.slow), pytest.param(0.3, marks=pytest.mark.slow), 0.4],
)
def test_rtol_1e8_restitution_within_1e7_of_mittag_leffler(alpha):
    """Issue 17's rebound target (benchmarks/bench_adaptive_rebound.py): at rtol = 1e-8 the
    restitution lies within 1e-7 of the Mittag-Leffler value (mpmath), and the work, which is
    not error-controlled (the trapezoid rule of P zdot over the accepted steps), within
    1e-7 m v^2 of the energy balance m v^2 (1 - e^2) / 2 of that value."""
    law, m, v = Fractional(1.0e5, 10.0, alpha), 0.01, 1.0
    ref = analytic_rebound(law, m, v)
    res = rebound(law, m, v, rtol=1e-8)
    assert res.released and res.h is None
    assert abs(res.restitution - ref.restitution) < 1e-7
    assert abs(res.energy_dissipated - 0.5 * m * v * v * (1.0 - ref.restitution**2)) < 1e-7 * m * v * v


def test_float_system_path_agrees_with_the_array_path(monkeypatch):
    """The adaptive loop takes the steps of a small pece system in float arithmetic
    (adaptive._Engine._attempt_small); with it switched off the array path must give the same
    steps, the same number of evaluations (the same corrector start and passes) and the same
    values to rounding."""
    import numpy as np

    import fode
    import fode.solvers.adaptive as adaptive

    def runs():
        r1 = rebound(Fractional(1.0e5, 10.0, 0.3), 0.01, 1.0, rtol=1e-6)
        r2 = fode.solve(
            lambda t, y: np.array([-y[0] + 0.5 * y[1] * y[2], -y[1] + np.sin(t), 0.1 * y[0]]),
            (0.0, 3.0),
            [1.0, 0.5, 0.2],
            [0.3, 1.0, 0.7],
            rtol=1e-6,
            atol=1e-9,
        )
        r3 = fode.solve(lambda t, y: -2.0 * y, (0.0, 2.0), [[1.0], [0.0]], 1.5, rtol=1e-6, atol=1e-9)
        return [
            ((r1.nsteps, r1.nfev), np.array([r1.restitution, r1.contact_time])),
            ((r2.nsteps, r2.nfev), r2.y),
            ((r3.nsteps, r3.nfev), r3.y),
        ]

    floats = runs()
    monkeypatch.setattr(adaptive, "_SMALL_SYSTEM", 0)
    arrays = runs()
    for (n_f, y_f), (n_a, y_a) in zip(floats, arrays, strict=True):
        assert n_f == n_a
        assert np.allclose(y_f, y_a, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("alpha, gravity", [(0.1, 0.0), (0.3, 0.0), (0.3, 9.81), (0.4, 0.0), (0.5, 0.0)])
def test_release_overlap_time_against_mittag_leffler(alpha, gravity):
    """release_overlap_time (the span of an error-controlled fractional rebound) against the
    contact time of the Mittag-Leffler solution by mpmath (analytic_rebound): within 2e-3
    relative (a grid of spacing 0.25, interpolated), inf where the contact never releases."""
    import math

    from fode.contact.rebound import _fractional_scales, release_overlap_time

    law = Fractional(1.0e5, 10.0, alpha)
    ref = analytic_rebound(law, 0.01, 1.0, gravity=gravity)
    T, G = _fractional_scales(law, 0.01, 1.0, gravity, alpha)
    tau_c = release_overlap_time(alpha, G)
    if ref.released:
        assert abs(tau_c * T / ref.contact_time - 1.0) < 2e-3
    else:
        assert tau_c == math.inf


@pytest.mark.parametrize("alpha, gravity", [(0.42, 0.0), (0.5, 0.0), (0.5, 9.81)])
def test_release_overlap_time_of_a_trapped_contact(alpha, gravity):
    """With trapped, release_overlap_time gives where a contact that never releases stops: the
    first minimum of the Mittag-Leffler overlap after its peak, where the rate by mpmath
    (analytic._zdot_hat) turns from negative to positive (to 1e-3 in tau)."""
    import math

    from fode.contact.analytic import _zdot_hat
    from fode.contact.rebound import _fractional_scales, release_overlap_time

    T, G = _fractional_scales(Fractional(1.0e5, 10.0, alpha), 0.01, 1.0, gravity, alpha)
    assert release_overlap_time(alpha, G) == math.inf
    tau = release_overlap_time(alpha, G, trapped=True)
    assert 1.0 < tau < math.inf
    assert _zdot_hat(tau - 1e-3, 2.0 - alpha, G) < 0.0 < _zdot_hat(tau + 1e-3, 2.0 - alpha, G)


def test_trough_overlap_is_remembered(monkeypatch):
    """trough_overlap (asked by every rebound under gravity) evaluates the Mittag-Leffler
    solution once per arguments: a second call makes no evaluation and gives the same value."""
    import fode.special.mittag_leffler as fast
    from fode.contact.rebound import trough_overlap

    trough_overlap.cache_clear()
    calls = []
    real = fast.mittag_leffler
    monkeypatch.setattr(fast, "mittag_leffler", lambda *a, **k: calls.append(1) or real(*a, **k))
    first = trough_overlap(0.45, 0.1)
    made = len(calls)
    assert made > 0 and trough_overlap(0.45, 0.1) == first and len(calls) == made
    trough_overlap.cache_clear()


def test_span_of_a_fractional_rebound(monkeypatch):
    """An error-controlled fractional rebound is solved up to ADAPTIVE_SPAN times its
    Mittag-Leffler contact time, where the solver spends its error budget, not up to t_max
    (4 contact-time scales): fewer steps, e still within the tolerance of the mpmath value; a
    span too short to release is solved again up to t_max (the same contact, the counts of
    both solves)."""
    import importlib

    rb = importlib.import_module("fode.contact.rebound")  # (the module; fode.contact.rebound is the function)
    law, m, v = Fractional(1.0e5, 10.0, 0.3), 0.01, 1.0
    ref = analytic_rebound(law, m, v)
    spanned = rebound(law, m, v, rtol=1e-6)
    full = rebound(law, m, v, rtol=1e-6, t_max=4.0 * rb.contact_time_scale(law, m, v))
    assert spanned.nsteps < 0.85 * full.nsteps
    assert abs(spanned.restitution - ref.restitution) < 1e-6
    monkeypatch.setattr(rb, "ADAPTIVE_SPAN", 0.5)  # (ends before the release)
    again = rebound(law, m, v, rtol=1e-6)
    assert again.released and (again.restitution, again.contact_time) == (full.restitution, full.contact_time)
    assert again.nsteps > full.nsteps and again.nfev > full.nfev


def test_span_of_a_trapped_fractional_rebound():
    """A fractional contact that never releases (a = 0.5, unloaded) is solved up to
    ADAPTIVE_SPAN times the time of its stop at the first minimum of the overlap, not up to
    t_max: fewer steps, the same stop, its overlap within the tolerance of mpmath's trough."""
    from fode.contact.analytic import _first_trough
    from fode.contact.rebound import _fractional_scales, contact_time_scale

    law, m, v = Fractional(1.0e5, 10.0, 0.5), 0.01, 1.0
    res = rebound(law, m, v, rtol=1e-6)
    full = rebound(law, m, v, rtol=1e-6, t_max=4.0 * contact_time_scale(law, m, v))
    assert res.trapped and full.trapped and not res.released
    assert res.nsteps < 0.92 * full.nsteps
    T, _ = _fractional_scales(law, m, v, 0.0, 0.5)
    assert abs(res.overlap[-1] - _first_trough(0.5) * v * T) < 1e-6 * v * T


def test_t_eval_is_refused():
    # output times in place of the steps gave contact_time = t_eval[-1] and a wrong e, silently
    with pytest.raises(ValueError, match="t_eval"):
        rebound(Fractional(K, C, 0.3), M, V, rtol=1e-6, t_eval=[0.0, 1e-3])


def test_h_and_rtol_together_is_an_error():
    with pytest.raises(ValueError, match="h.*rtol"):
        rebound(Fractional(K, C, 0.3), M, V, h=1e-6, rtol=1e-6)


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(rtol=-1.0), "rtol"),
        (dict(rtol=float("nan")), "rtol"),
        (dict(rtol=1e-6, atol=[1e-9, 1e-9]), "atol"),
        (dict(rtol=1e-6, atol=[1e-9, 1e-9, 1e-9, 1e-9]), "atol"),
        (dict(rtol=1e-6, atol=-1.0), "atol"),
    ],
)
def test_bad_tolerances_name_the_parameter(kw, name):
    with pytest.raises(ValueError, match=name):
        rebound(Fractional(K, C, 0.3), M, V, **kw)


def test_atol_alone_turns_on_error_control():
    res = rebound(LinearSpringDashpot(K, C), M, V, atol=1e-9)
    ref = analytic_rebound(LinearSpringDashpot(K, C), M, V)
    assert res.rtol == 1e-6 and res.h is None
    assert rel(res.contact_time, ref.contact_time) < 1e-4


BASE = [
    "rebound",
    "--law",
    "fractional",
    "--k",
    "5000",
    "--c",
    "0.4",
    "--alpha",
    "0.3",
    "--mass",
    "0.0042",
    "--velocity",
    "0.2",
]


def test_cli_rtol(capsys):
    import json

    from fode.cli import main

    assert main(BASE + ["--rtol", "1e-5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = analytic_rebound(Fractional(K, C, 0.3), M, V)
    assert out["rtol"] == 1e-5 and out["h"] is None
    assert rel(out["contact_time"], ref.contact_time) < 1e-4


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--rtol", "1e-5", "--steps", "100"], ["--steps", "--rtol"]),
        (["--rtol", "-1"], ["--rtol"]),
        (["--atol", "-1"], ["--atol"]),
    ],
)
def test_cli_bad_tolerance_flags(capsys, extra, words):
    from fode.cli import main

    assert main(BASE + extra) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words)
