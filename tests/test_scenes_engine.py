"""The scene engine's parts: Ctrl-C returns the partial result, readable progress, no import
cycle between the contact laws and their analytic references."""

from __future__ import annotations

import ast
import os
import signal
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from fode.contact import Fractional
from fode.scenes import Particle, Scene, simulate
from fode.scenes.results import STATUS_INTERRUPTED


@dataclass(frozen=True)
class _SigintAtOnset:
    """An order rule that sends SIGINT to this process at its ``at``-th call (an onset, with
    ``h`` given so that no step-size estimate calls it): the signal arrives at a known point
    of the run, inside the step loop."""

    at: int
    times: int = 1
    calls: list = None  # mutable counter shared by the frozen instance
    signum: int = signal.SIGINT

    def __call__(self, impact_velocity: float = 0.0, cluster_size: int = 1) -> float:
        self.calls.append(impact_velocity)
        if len(self.calls) == self.at:
            for _ in range(self.times):
                os.kill(os.getpid(), self.signum)
        return 0.2


def _three_beads(rule) -> Scene:
    law = Fractional(5000.0, 0.4, rule)
    parts = [
        Particle([0.0], [0.0], 0.01, 0.0042, "a"),
        Particle([0.03], [-0.5], 0.01, 0.0042, "b"),
        Particle([0.08], [-1.0], 0.01, 0.0042, "c"),
    ]
    return Scene(parts, law, name="three")


@pytest.fixture
def terminal_sigint():
    """SIGINT as on a terminal: a run started as a background job of a non-interactive shell
    (``cmd &``) inherits SIGINT ignored, so the handler simulate gives back is SIG_IGN there;
    these tests are about Ctrl-C from a terminal."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


@pytest.mark.usefixtures("terminal_sigint")
def test_ctrl_c_returns_the_partial_result_marked_interrupted():
    rule = _SigintAtOnset(at=2, calls=[])
    res = simulate(_three_beads(rule), 1.0, h=2e-5)
    assert res.status == STATUS_INTERRUPTED and res.interrupted and not res.success
    assert "interrupted" in res.message
    # stopped right after the step of the second onset, far before t_end, nothing lost
    second_onset = [e.t for e in res.events if e.kind == "onset"][1]
    assert res.t[-1] == pytest.approx(second_onset, abs=2 * res.h)
    assert res.t[-1] < 0.5
    assert len(res.t) == res.x.shape[0] == res.v.shape[0] == len(res.energies["total"])
    assert len(res.contacts) == 2 and all(c.t_off is None for c in res.contacts[1:])
    assert res.energy_error < 1e-3
    assert res.summary()["status"] == STATUS_INTERRUPTED
    # the handler is given back
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.usefixtures("terminal_sigint")
def test_a_second_ctrl_c_still_returns_the_partial_result():
    # (two SIGINTs in the same step: the engine used to raise KeyboardInterrupt and return
    # nothing, so fode run --out wrote only a stub JSON)
    rule = _SigintAtOnset(at=1, times=2, calls=[])
    res = simulate(_three_beads(rule), 1.0, h=2e-5)
    assert res.status == STATUS_INTERRUPTED and res.interrupted
    assert "Ctrl-C (SIGINT) twice" in res.message, res.message
    assert res.t[-1] < 0.5 and len(res.t) == res.x.shape[0] and len(res.contacts) == 1
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.usefixtures("terminal_sigint")
def test_sigterm_is_named_in_the_message():
    rule = _SigintAtOnset(at=1, calls=[], signum=signal.SIGTERM)
    before = signal.getsignal(signal.SIGTERM)
    res = simulate(_three_beads(rule), 1.0, h=2e-5)
    assert res.status == STATUS_INTERRUPTED and "SIGTERM" in res.message
    assert "Ctrl-C" not in res.message, res.message
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.usefixtures("terminal_sigint")
def test_a_third_signal_raises_at_once():
    rule = _SigintAtOnset(at=1, times=3, calls=[])
    with pytest.raises(KeyboardInterrupt):
        simulate(_three_beads(rule), 1.0, h=2e-5)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_uninterrupted_run_is_not_marked():
    res = simulate(_three_beads(lambda **kw: 0.2), 0.05)
    assert res.status == 0 and not res.interrupted and res.success


def test_progress_bar_shows_simulated_time_with_units(capsys):
    simulate(_three_beads(lambda **kw: 0.2), 0.05, progress=True)
    err = capsys.readouterr().err
    assert "t = " in err and " ms / 50 ms" in err, err[-300:]
    simulate(
        _three_beads(lambda **kw: 0.2), 1.0, h=1e-3, progress=True
    )  # (0.01 is past the stability limit 1.3e-3 s)
    err = capsys.readouterr().err
    assert " s / 1 s" in err and "1.0/1" not in err, err[-300:]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_no_import_cycle_between_laws_and_analytic():
    import fode.contact.analytic as analytic
    import fode.contact.laws as laws

    assert "fode.contact.laws" not in _imports(Path(analytic.__file__))
    assert "fode.contact.checks" in _imports(Path(laws.__file__))
    # the re-exported checks are the same functions
    from fode.contact import checks

    assert laws.check_positive is checks.check_positive is analytic.check_positive


def test_analytic_rebound_dispatch_by_law_name():
    from fode.contact import LinearSpringDashpot, WaltonBraun
    from fode.contact.analytic import analytic_rebound, linear_rebound

    lin = LinearSpringDashpot(5000.0, 0.4)
    ref = analytic_rebound(lin, 0.0042, 0.2)
    assert ref.restitution == linear_rebound(5000.0, 0.4, 0.0042, 0.2).restitution
    wb = analytic_rebound(WaltonBraun(5000.0, 8000.0), 0.0042, 0.2)
    assert wb.restitution == pytest.approx(np.sqrt(5000.0 / 8000.0), rel=1e-12)
    frac = analytic_rebound(Fractional(5000.0, 0.4, 0.2), 0.0042, 0.2)
    assert 0 < frac.restitution < 1
