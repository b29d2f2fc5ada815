"""Rebound of an overdamped linear contact and of steps that do not resolve a contact (issue
20: --k 5000 --c 0.4 --mass 1e-12 --velocity 0.2, damping ratio 2828, printed restitution -1,
contact time 0, released True, 0 steps). References: the closed form of m z'' + c z' + k z = 0,
evaluated with mpmath."""

from __future__ import annotations

import math

import mpmath as mp
import pytest

from fode.cli import main
from fode.contact.laws import LinearSpringDashpot
from fode.contact.rebound import contact_time_scale, rebound

K, C, M, V = 5000.0, 0.4, 1e-12, 0.2


def closed_form():
    """(z_max, e_force, t_force): z = v0 (e^(-s t) - e^(-f t)) / (f - s) with s, f the roots of
    m r^2 - c r + k = 0; the peak at t_p = log(f/s)/(f - s), the force c z' + k z = -m z'' = 0
    at 2 t_p, where e = -z'/v0."""
    with mp.workdps(30):
        g, w2 = mp.mpf(C) / (2 * M), mp.mpf(K) / M
        f = g + mp.sqrt(g * g - w2)
        s = g - mp.sqrt(g * g - w2)
        tp = mp.log(f / s) / (f - s)
        z = V * (mp.exp(-s * tp) - mp.exp(-f * tp)) / (f - s)
        tf = 2 * tp
        zd = V * (-s * mp.exp(-s * tf) + f * mp.exp(-f * tf)) / (f - s)
        return float(z), float(-zd / V), float(tf)


def test_overdamped_contact_never_releases_by_overlap_and_stops_at_the_peak():
    r = rebound(LinearSpringDashpot(K, C), M, V)
    z_max, _, _ = closed_form()
    assert not r.released and r.trapped and r.restitution == 0.0 and math.isinf(r.contact_time)
    assert r.nsteps > 1000 and "overdamped" in r.reason and "2828" in r.reason
    assert r.max_overlap == pytest.approx(z_max, rel=1e-6)
    assert r.overlap.min() >= 0.0


def test_overdamped_contact_without_the_early_stop_still_does_not_release():
    r = rebound(LinearSpringDashpot(K, C), M, V, stop_when_trapped=False)
    assert not r.released and r.restitution == 0.0 and "overdamped" in r.reason
    assert r.overlap[1:].min() > 0.0


def test_overdamped_contact_releases_by_force_with_the_closed_form_restitution():
    _, e, tf = closed_form()
    r = rebound(LinearSpringDashpot(K, C), M, V, release="force")
    assert r.released and r.restitution == pytest.approx(e, rel=1e-4)
    assert r.contact_time == pytest.approx(tf, rel=1e-4)


def test_the_cli_reports_the_overdamped_contact(capsys):
    argv = ["rebound", "--law", "linear", "--k", "5000", "--c", "0.4", "--mass", "1e-12", "--velocity", "0.2"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "overdamped" in out and "-1" not in out.split("restitution")[1].split("\n")[0]


@pytest.mark.parametrize("fraction", [0.9, 0.5, 0.3])
def test_a_step_that_does_not_resolve_the_contact_is_refused_not_a_restitution_above_one(fraction):
    # h of the order of the contact time: the located release gave e = 3.2, 1.7, 1.08
    law = LinearSpringDashpot(K, C)
    h = fraction * contact_time_scale(law, 0.0042, V)
    with pytest.raises(RuntimeError, match="does not resolve the contact"):
        rebound(law, 0.0042, V, h=h)
