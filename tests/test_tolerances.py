"""One tolerance rule set (fode.solvers.tolerances) on every face: fode.solve, the stepper's
advance and adaptive_step, rebound and scenes' simulate."""

import math

import numpy as np
import pytest

import fode
from fode.contact import LinearSpringDashpot
from fode.contact.rebound import rebound
from fode.scenes.paper import column_scene
from fode.scenes.simulate import simulate
from fode.solvers.stepper import CaputoStepper
from fode.solvers.tolerances import RTOL_MIN, ToleranceError, validate_tolerances


def decay(t, y):
    return -y


def via_solve(**kw):
    return fode.solve(decay, (0.0, 1e-3), [1.0], 0.5, **kw)


def via_advance(**kw):
    return CaputoStepper(decay, 0.0, [1.0], 0.5).advance(1e-3, **kw)


def via_adaptive_step(**kw):
    return CaputoStepper(decay, 0.0, [1.0], 0.5).adaptive_step(1e-3, **kw)


def via_rebound(**kw):
    return rebound(LinearSpringDashpot(5000.0, 0.4), 0.0042, 0.2, **kw)


def via_simulate(**kw):
    return simulate(column_scene(2, "fractional", alpha=0.2), 1e-5, **kw)


FACES = [via_solve, via_advance, via_adaptive_step, via_rebound, via_simulate]
FACE_IDS = ["solve", "advance", "adaptive_step", "rebound", "simulate"]

BAD = [
    (dict(rtol=2.0, atol=1e-9), "rtol"),  # issue 20: rtol = 2 was accepted by fode.solve
    (dict(rtol=1.0, atol=1e-9), "rtol"),
    (dict(rtol=-1e-6, atol=1e-9), "rtol"),
    (dict(rtol=math.nan, atol=1e-9), "rtol"),
    (dict(rtol=math.inf, atol=1e-9), "rtol"),
    (dict(rtol=True, atol=1e-9), "rtol"),
    (dict(rtol="1e-6", atol=1e-9), "rtol"),
    # issue 20: rtol = atol = 1e-300 ran 150 s; refused before any step
    (dict(rtol=1e-300, atol=1e-300), "rtol"),
    (dict(rtol=0.1 * RTOL_MIN, atol=1e-9), "rtol"),
    (dict(rtol=1e-6, atol=-1.0), "atol"),
    (dict(rtol=1e-6, atol=math.nan), "atol"),
    (dict(rtol=1e-6, atol="1e-9"), "atol"),
    (dict(rtol=1e-6, atol=True), "atol"),
    (dict(rtol=0.0, atol=0.0), "both be zero"),
]


@pytest.mark.parametrize("face", FACES, ids=FACE_IDS)
@pytest.mark.parametrize("kw, word", BAD)
def test_every_face_refuses_the_same_tolerances(face, kw, word):
    # (simulate's settings check, fode.scenes.settings, re-raises the rule's message as a
    # ValueError naming the setting)
    with pytest.raises(ValueError if face is via_simulate else ToleranceError, match=word):
        face(**kw)


@pytest.mark.parametrize("face", FACES, ids=FACE_IDS)
def test_every_face_accepts_a_loose_and_a_pure_absolute_tolerance(face):
    assert face(rtol=0.5, atol=1e-3).status >= 0
    assert face(rtol=0.0, atol=1e-3).status >= 0


@pytest.mark.parametrize("face", [via_solve, via_advance, via_adaptive_step], ids=FACE_IDS[:3])
def test_per_component_atol_where_the_components_are_fixed(face):
    assert face(rtol=1e-3, atol=[1e-6]).status == 0
    with pytest.raises(ToleranceError, match=r"atol .*shape \(1,\)"):
        face(rtol=1e-3, atol=[1e-6, 1e-6])


def test_rebound_takes_one_atol_per_component():
    # the error-controlled components of a linear contact are z and zdot (the work is not one)
    res = via_rebound(rtol=1e-3, atol=[1e-9, 1e-6])
    assert res.released
    with pytest.raises(ToleranceError, match="atol"):
        via_rebound(rtol=1e-3, atol=[1e-9, 1e-6, 1e-9])


def test_scene_atol_is_a_scalar():
    # a scene's components come and go with its contacts: one atol for all
    with pytest.raises(ValueError, match=r"atol must be a finite number >= 0"):
        via_simulate(rtol=1e-3, atol=[1e-6, 1e-6])


def test_pure_absolute_tolerance_below_the_floor_of_y0_is_refused():
    # rtol = 0: atol is the only tolerance; 1e-300 against |y0| = 1 cannot be resolved
    with pytest.raises(ToleranceError, match="rtol = 0"):
        via_solve(rtol=0.0, atol=1e-300)
    assert via_solve(rtol=0.0, atol=1e-9).status == 0


def test_rtol_range_ends():
    assert validate_tolerances(RTOL_MIN, 0.0, 1)[0] == RTOL_MIN
    assert validate_tolerances(np.nextafter(1.0, 0.0), 0.0, 1)[0] < 1.0
    with pytest.raises(ToleranceError):
        validate_tolerances(np.nextafter(RTOL_MIN, 0.0), 1.0, 1)
    r, a = validate_tolerances(np.float32(1e-3), np.int64(0), 2)
    assert r == pytest.approx(1e-3) and a.tolist() == [0.0, 0.0]


def test_huge_span_of_an_adaptive_run_is_a_named_error():
    # issue 20: t_span = (0, 1e300) raised OverflowError inside the SOE kernel
    with pytest.raises(ValueError, match="t_span"):
        fode.solve(decay, (0.0, 1e300), [1.0], 0.5)


def test_block_is_refused_in_an_adaptive_run():
    with pytest.raises(ValueError, match="block"):
        fode.solve(decay, (0.0, 1.0), [1.0], 0.5, block=32)
    r = fode.solve(decay, (0.0, 1.0), [1.0], 0.5, n_steps=64, block=32)
    assert r.status == 0
