"""CaputoStepper at orders in (1, 2] (issue 17), by the reduction D^a y = D^(a-1) y', against
Mittag-Leffler solutions summed in mpmath."""

import math

import mpmath as mp
import pytest

from fode.solvers.stepper import CaputoStepper


def ml(z: float, a: float, b: float = 1.0) -> float:
    """E_{a,b}(z) by its power series in mpmath at 40 digits (|z| <= 2 here)."""
    with mp.workdps(40):
        return float(mp.nsum(lambda k: mp.mpf(z) ** k / mp.gamma(a * k + b), [0, mp.inf]))


def exact(t: float, a: float = 1.5, dy0: float = 0.0) -> float:
    # D^a y = -y, y(0) = 1, y'(0) = dy0: y = E_a(-t^a) + dy0 t E_{a,2}(-t^a)
    z = -(t**a)
    return ml(z, a) + dy0 * t * ml(z, a, 2.0)


def test_reference_value():
    # E_1.5(-1) = 0.396629365318... (verification.exact.relaxation's docstring)
    assert abs(ml(-1.0, 1.5) - 0.396629365318) < 1e-12


@pytest.mark.parametrize(
    "method, order, err_400", [("pece", 1.5, 5e-6), ("pi-trap", 1.5, 3e-5), ("pi-rect", 1.0, 1e-3)]
)
def test_order_1_5_uniform_steps_converge_to_mittag_leffler(method, order, err_400):
    ref = exact(1.0, dy0=0.5)
    errs = []
    for n in (100, 200, 400):
        st = CaputoStepper(lambda t, y: -y, 0.0, [[1.0], [0.5]], 1.5, method=method)
        for _ in range(n):
            st.step(1.0 / n)
        assert st.y.shape == (1,) and st.alpha.tolist() == [1.5]
        errs.append(abs(float(st.y[0]) - ref))
    assert errs[-1] < err_400
    # the order of product integration on the order-0.5 part (1 + 0.5; pi-rect 1); measured
    # 1.65, 1.53 and 1.01 between N = 200 and 400
    eoc = math.log2(errs[1] / errs[2])
    assert order - 0.1 < eoc < order + 0.25, errs


def test_order_1_5_error_control_converges():
    seen = []

    def fun(t, y):
        seen.append(y.shape)
        return -y

    errs = []
    for rtol, dy_tol in ((1e-6, 5e-5), (1e-8, 3e-6)):  # (measured 2.1e-5 and 1.35e-6)
        st = CaputoStepper(fun, 0.0, [[1.0], [0.0]], 1.5)
        rep = st.advance(1.0, rtol=rtol, atol=1e-3 * rtol)
        assert rep.status == 0 and st.t == 1.0
        errs.append(abs(float(st.y[0]) - exact(1.0)))
        # y' = -t^0.5 E_{1.5,1.5}(-t^1.5)
        assert abs(float(st.dy[0]) + ml(-1.0, 1.5, 1.5)) < dy_tol
    assert set(seen) == {(1,)}  # fun sees the user's components only
    # the stepper controls the local error: the error at T is 28 rtol at 1e-6, 180 rtol at 1e-8
    assert errs[0] < 5e-5 and errs[1] < errs[0] / 10


def test_mixed_orders_and_components_added_later():
    # component 0: order 0.5 (D^0.5 u = -u), added later: order 1.5 (D^1.5 w = -w)
    st = CaputoStepper(lambda t, y: -y, 0.0, [1.0], 0.5, history="direct")
    st.advance(0.5, rtol=1e-8, atol=1e-11)
    with pytest.raises(ValueError, match="dy0"):
        st.add_component(1.0, 1.5)
    i = st.add_component(1.0, 1.5, dy0=0.25)
    assert i == 1 and st.alpha.tolist() == [0.5, 1.5] and st.y.shape == (2,)
    assert st.lower_terminal.tolist() == [0.0, 0.5]
    st.advance(1.5, rtol=1e-8, atol=[1e-11, 1e-11])
    assert abs(float(st.y[0]) - ml(-(1.5**0.5), 0.5)) < 1e-5
    assert abs(float(st.y[1]) - exact(1.0, dy0=0.25)) < 1e-5  # its memory starts at 0.5
    st.remove_components([0])
    assert st.alpha.tolist() == [1.5] and st.y.shape == (1,)
    y1 = float(st.y[0])
    st.advance(1.6, rtol=1e-8, atol=1e-11)
    assert abs(float(st.y[0]) - exact(1.1, dy0=0.25)) < 1e-5 and y1 != float(st.y[0])


def test_order_above_1_needs_the_derivative():
    with pytest.raises(ValueError, match=r"y'\(t0\)"):
        CaputoStepper(lambda t, y: -y, 0.0, [1.0], 1.5)
    with pytest.raises(ValueError, match="alpha"):
        CaputoStepper(lambda t, y: -y, 0.0, [[1.0], [0.0]], 2.5)
