"""The back-off of the compiled adaptive loops, and the reason a run of them reports.

After calls that took no step (a run that returns before every step: here an event value that
stays at 0, so every step may hold a root), :class:`~fode.solvers.kernels.adaptive_small.SmallPeceLoop`
leaves the next steps to the Python loop without calling the loop
(:data:`~fode.solvers.kernels.adaptive_small.MAX_BACKOFF`). Its ``reason`` must then say so
(``SKIPPED``), not repeat the last call's reason; after a call it is the loop's own. The loops'
source runs as Python (no numba needed).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_same_run, compiled_loop_off

import fode
import fode.solvers.kernels.adaptive_scalar as ksc
import fode.solvers.kernels.adaptive_small as kad


def pair(t, y):  # D^0.5 y0 = -y0, y1 = 0 throughout
    out = np.empty(2)
    out[0] = -y[0]
    out[1] = 0.0 * y[1]
    return out


def single(t, y):
    out = np.empty(1)
    out[0] = -y[0]
    return out


def _stays_zero(t, y):  # an event value that is 0 at every node: every step may hold a root
    return 0.0 * y[0]


_stays_zero.fode_form = ((0.0, 0, 1),)  # type: ignore[attr-defined]


def _spied(monkeypatch, module, factory):
    """``module.factory``'s loops (their source as Python), each run logged as ``(called,
    reason, the loop's own reason slot)``."""
    log: list[tuple[bool, int, int]] = []
    make = getattr(module, factory)

    def spying(eng, specs, py=False):
        loop = make(eng, specs, py=True)
        if loop is None:
            return None
        run, call = loop.run, loop._call
        called = []

        def calling(*args):
            called.append(True)
            return call(*args)

        def logged(*args):
            called.clear()
            out = run(*args)
            log.append((bool(called), loop.reason, int(loop.ist[kad._I_REASON])))
            return out

        loop._call, loop.run = calling, logged
        return loop

    monkeypatch.setattr(module, factory, spying)
    return log


@pytest.mark.parametrize(
    ("module", "factory", "fun", "y0"),
    [(kad, "small_pece_loop", pair, [1.0, 0.0]), (ksc, "scalar_pece_loop", single, [1.0])],
)
def test_a_skipped_run_reports_skipped(monkeypatch, module, factory, fun, y0):
    """Every run that made no call of the loop reports ``SKIPPED`` (there are such runs: the
    back-off after the calls that returned for the event), every run that did reports the
    loop's reason (never ``SKIPPED``), and the run is the Python loop's."""
    log = _spied(monkeypatch, module, factory)
    alpha = [0.5] * len(y0)
    res = fode.solve(fun, (0.0, 1.0), y0, alpha, rtol=1e-5, events=_stays_zero)
    skipped = [reason for called, reason, _ in log if not called]
    assert res.success and len(skipped) > 20 and set(skipped) == {kad.SKIPPED}
    assert all(reason == own != kad.SKIPPED for called, reason, own in log if called)
    assert any(reason == kad.EVENT for called, reason, _ in log if called)
    with compiled_loop_off(monkeypatch, module, factory):
        assert_same_run(res, fode.solve(fun, (0.0, 1.0), y0, alpha, rtol=1e-5, events=_stays_zero))


def test_a_corrected_one_component_run_without_a_call_reports_skipped(monkeypatch):
    """The corrected one-component loop (``starting_correction``) backs off as the plain one:
    after the calls that returned for the event, the runs that make no call report ``SKIPPED``,
    and the run is the Python loop's. (Its windows of several intervals, which once left runs
    without a call, are the loop's own since the corrected loop takes them.)"""
    log = _spied(monkeypatch, ksc, "scalar_pece_loop")
    kw = dict(rtol=1e-5, events=_stays_zero, starting_correction=True)
    res = fode.solve(single, (0.0, 1.0), [1.0], 0.5, **kw)
    skipped = [reason for called, reason, _ in log if not called]
    assert res.success and len(skipped) > 20 and set(skipped) == {kad.SKIPPED}
    assert all(reason == own != kad.SKIPPED for called, reason, own in log if called)
    with compiled_loop_off(monkeypatch, ksc, "scalar_pece_loop"):
        assert_same_run(res, fode.solve(single, (0.0, 1.0), [1.0], 0.5, **kw))
