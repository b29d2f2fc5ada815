"""CaputoStepper with every product-integration scheme (issue 17): pece, pi-trap, pi-rect."""

import math

import numpy as np
import pytest

import fode
from fode.scenes.paper import column_scene, column_time
from fode.scenes.simulate import default_step, simulate
from fode.solvers.stepper import STEPPER_METHODS, CaputoStepper
from fode.special.mittag_leffler import mittag_leffler


def forced(t, y):
    return -y + np.sin(t)


@pytest.mark.parametrize("method", ["pi-trap", "pi-rect"])
@pytest.mark.parametrize("history", ["direct", "soe"])
def test_uniform_steps_reproduce_fode_solve(method, history):
    # the same product-integration rule on the same uniform grid: only rounding (direct
    # history) or the exponential sum's 1e-10 relative kernel error (soe) may differ
    ref = fode.solve(forced, (0, 1), [1.0], 0.6, n_steps=100, method=method)
    st = CaputoStepper(forced, 0.0, [1.0], 0.6, method=method, history=history)
    ys = [1.0]
    for _ in range(100):
        st.step(0.01)
        ys.append(float(st.y[0]))
    tol = 1e-14 if history == "direct" else 1e-12
    assert np.max(np.abs(np.array(ys) - ref.y[0])) < tol


@pytest.mark.parametrize("method, order", [("pece", 1.6), ("pi-trap", 1.6), ("pi-rect", 1.0)])
def test_uniform_order_at_T_against_mittag_leffler(method, order):
    # D^0.6 y = -y, y(0) = 1: y = E_0.6(-t^0.6); product integration has order 1 + a at T
    # (pi-rect: 1)
    exact = float(mittag_leffler(-1.0, 0.6))
    errs = []
    for n in (50, 100, 200):
        st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.6, method=method)
        for _ in range(n):
            st.step(1.0 / n)
        errs.append(abs(float(st.y[0]) - exact))
    eoc = math.log2(errs[1] / errs[2])
    assert abs(eoc - order) < 0.15, errs


@pytest.mark.parametrize("method", STEPPER_METHODS)
def test_error_control_meets_the_tolerance(method):
    exact = float(mittag_leffler(-1.0, 0.6))
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.6, method=method)
    rep = st.advance(1.0, rtol=1e-5, atol=1e-8)
    assert rep.status == 0 and st.t == 1.0
    assert abs(float(st.y[0]) - exact) < 2e-4


def test_pi_trap_takes_a_jacobian_and_counts_it():
    st = CaputoStepper(lambda t, y: -50.0 * y, 0.0, [1.0], 0.8, method="pi-trap", jac=lambda t, y: [[-50.0]])
    st.step(0.1)
    assert st.njev >= 1 and np.isfinite(st.y[0])
    with pytest.raises(ValueError, match="pi-trap"):
        CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.5, method="pece", jac=lambda t, y: [[-1.0]])
    with pytest.raises(ValueError, match="method must be one of pece, pi-trap, pi-rect"):
        CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.5, method="flmm-trap")


def test_scene_with_pi_trap_agrees_with_a_fine_pece_run():
    # issue 17: simulate(method="pi-trap") failed at run time
    scene = column_scene(2, "fractional", alpha=0.2)
    t_end = column_time(2)
    trap = simulate(scene, t_end, h=default_step(scene, 100), method="pi-trap")
    fine = simulate(scene, t_end, h=default_step(scene, 300), method="pece")
    assert trap.status == 0 and len(trap.contacts) == len(fine.contacts) == 2
    # pece at 100 steps per contact is 3.6e-5 from pece at 400
    assert abs(trap.energy_ratio - fine.energy_ratio) < 1.5e-4
