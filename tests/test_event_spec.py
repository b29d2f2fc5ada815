"""One event specification (issue 17) for fode.solve and CaputoStepper: scalar functions with
terminal/direction attributes, or one vector function (normalize_events)."""

import math

import numpy as np
import pytest

import fode
from fode.solvers.events import normalize_events
from fode.solvers.stepper import CaputoStepper


def decay(t, y):
    return -y


def halves(t, y):
    return np.array([y[0] - 0.5, y[0] - 0.25])


def half(t, y):
    return y[0] - 0.5


def quarter(t, y):
    return y[0] - 0.25


@pytest.mark.parametrize("kw", [dict(n_steps=400), dict(rtol=1e-8, atol=1e-12)], ids=["uniform", "adaptive"])
def test_solve_takes_one_vector_function(kw):
    # y = exp(-t): the roots of y - 1/2 and y - 1/4 are ln 2 and ln 4
    halves.terminal = [False, True]
    halves.direction = -1.0
    r = fode.solve(decay, (0, 3), [1.0], 1.0, events=halves, **kw)
    assert r.status == 1 and len(r.t_events) == 2
    tol = 5e-5 if "n_steps" in kw else 1e-6  # (order 2 at h = 3/400; error control at 1e-8)
    assert abs(r.t_events[0][0] - math.log(2)) < tol and abs(r.t_events[1][0] - math.log(4)) < tol
    assert r.t[-1] == r.t_events[1][0]
    # the same as the list of scalar functions with the same attributes
    quarter.terminal, quarter.direction = True, -1.0
    half.terminal, half.direction = False, -1.0
    s = fode.solve(decay, (0, 3), [1.0], 1.0, events=[half, quarter], **kw)
    for a, b in zip(r.t_events, s.t_events, strict=True):
        np.testing.assert_array_equal(a, b)


def test_stepper_takes_scalar_functions_with_attributes():
    up = lambda t, y: y[0] - 0.5  # noqa: E731  (crosses downward only)
    up.direction = 1.0
    down = lambda t, y: y[0] - 0.25  # noqa: E731
    down.direction = -1.0
    a = CaputoStepper(decay, 0.0, [1.0], 1.0)
    rep_list = a.advance(3.0, rtol=1e-8, events=[up, down])
    b = CaputoStepper(decay, 0.0, [1.0], 1.0)
    rep_vec = b.advance(3.0, rtol=1e-8, events=halves, direction=[1.0, -1.0])
    assert rep_list.status == rep_vec.status == 1
    assert rep_list.fired.tolist() == rep_vec.fired.tolist() == [1]  # the upward-only one never fires
    assert a.t == b.t and abs(a.t - math.log(4)) < 1e-6
    one = CaputoStepper(decay, 0.0, [1.0], 1.0)
    assert one.advance(3.0, rtol=1e-8, events=down).fired.tolist() == [0]
    assert one.t == a.t


def test_bad_specifications_are_named():
    with pytest.raises(ValueError, match="direction= is for one vector event function"):
        normalize_events([half], direction=-1)
    with pytest.raises(ValueError, match=r"events\[1\] must be a callable"):
        fode.solve(decay, (0, 1), [1.0], 1.0, n_steps=10, events=[half, 3.0])
    with pytest.raises(ValueError, match="events must be a callable"):
        CaputoStepper(decay, 0.0, [1.0], 1.0).step(0.1, events=3.0)
    with pytest.raises(ValueError, match="direction must be a finite"):
        normalize_events(halves, direction=math.nan)
