"""One result vocabulary (issue 17): nsteps, nrejected, nfev, status/success/message and a
meaningful h on FodeResult, StepReport, ReboundResult and SceneResult; the old names warn."""

import numpy as np
import pytest

import fode
from fode.contact import Fractional, LinearSpringDashpot
from fode.contact.rebound import rebound
from fode.scenes.paper import column_scene
from fode.scenes.simulate import simulate
from fode.solvers.stepper import CaputoStepper


def decay(t, y):
    return -y


def test_adaptive_fode_result_has_no_nan_step():
    r = fode.solve(decay, (0, 1), [1.0], 0.5, rtol=1e-4)
    assert r.h is None and r.success and r.status == 0
    assert r.nsteps == len(r.t) - 1 and r.nrejected >= 0 and r.nfev > 2 * r.nsteps
    u = fode.solve(decay, (0, 1), [1.0], 0.5, n_steps=8)
    assert u.h == 0.125 and u.nrejected == 0


def test_step_report_names_and_deprecated_aliases():
    st = CaputoStepper(decay, 0.0, [1.0], 0.5)
    rep = st.advance(0.5, rtol=1e-4, atol=1e-8)
    assert rep.status == 0 and rep.success and rep.nsteps == st.nsteps > 0
    assert rep.nfev == st.nfev  # every evaluation, f(t0) included, happened in this call
    with pytest.warns(DeprecationWarning, match="nsteps"):
        assert rep.n_steps == rep.nsteps
    with pytest.warns(DeprecationWarning, match="nrejected"):
        assert rep.n_rejected == rep.nrejected
    with pytest.warns(DeprecationWarning, match="CaputoStepper.nsteps"):
        assert st.n_steps == st.nsteps


def test_an_event_gives_status_1_on_every_stepper_call():
    def g(t, y):
        return y - 0.5

    for call in ("step", "advance", "adaptive_step"):
        st = CaputoStepper(decay, 0.0, [1.0], 1.0)
        if call == "step":
            rep = st.step(0.01, events=g)
            while rep.status == 0:
                rep = st.step(0.01, events=g)
        elif call == "advance":
            rep = st.advance(2.0, rtol=1e-6, events=g)
        else:
            rep = st.adaptive_step(2.0, rtol=1e-6, events=g, max_step=2.0)
            while rep.status == 0:
                rep = st.adaptive_step(2.0, rtol=1e-6, events=g)
        assert rep.status == 1 and rep.success and rep.fired.tolist() == [0], call
        # the root of e^-t = 0.5 (order 1), to the scheme's accuracy at this step
        assert abs(st.t - np.log(2.0)) < 1e-4, call
        assert rep.nfev > 0 and rep.nsteps == (1 if call != "advance" else st.nsteps)


def test_rebound_result_vocabulary():
    law = Fractional(5000.0, 0.4, 0.3)
    res = rebound(law, 0.0042, 0.2, rtol=1e-4)
    assert res.released and res.status == 1 and res.success
    assert res.h is None and res.rtol == 1e-4  # (was 0.0)
    assert res.nsteps > 0 and res.nrejected >= 0 and res.nfev > res.nsteps
    fixed = rebound(LinearSpringDashpot(5000.0, 0.4), 0.0042, 0.2)
    assert fixed.success and fixed.h > 0 and fixed.nrejected == 0 and fixed.nfev > fixed.nsteps
    d = res.as_dict()
    assert (
        d["success"] is True and d["h"] is None and d["nrejected"] == res.nrejected and d["nfev"] == res.nfev
    )


def test_scene_result_vocabulary():
    scene = column_scene(2, "fractional", alpha=0.2)
    res = simulate(scene, 2e-4, rtol=1e-4)
    assert res.success and res.nsteps > 0 and res.nrejected >= 0 and res.nfev > res.nsteps
    with pytest.warns(DeprecationWarning, match="nsteps"):
        assert res.n_steps == res.nsteps
    s = res.summary()
    assert s["nsteps"] == res.nsteps and s["nrejected"] == res.nrejected and "n_steps" not in s
    fixed = simulate(scene, 2e-4)
    assert fixed.nrejected == 0
